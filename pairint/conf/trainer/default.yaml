# The Lightning Trainer, built with hydra.utils.instantiate(cfg.trainer, callbacks=..., logger=...): every key
# is a Trainer argument (override any: trainer.max_epochs=2, trainer.devices=2, trainer.precision=16-mixed).
# pairint's own training keys are elsewhere: fit.batch_size, fit.keep, callbacks.early_stopping.patience.
_target_: lightning.pytorch.Trainer
max_epochs: 40
accelerator: cpu
devices: 1
strategy: auto
deterministic: true
enable_progress_bar: false
enable_model_summary: false
limit_train_batches: 1.0
log_every_n_steps: 10
num_sanity_val_steps: 0
