# Callbacks built from config (the best / last ModelCheckpoints are pairint's own, under out/checkpoints).
# Callbacks that are live objects (a sweep's pruner) are passed to train_stage1 / train_stage2 as arguments.
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: ???            # the stage's validation metric, filled in by the task (val/ap, val/macro_f1)
  mode: max
  patience: 8
