# Optuna search over one stage: `pairint sweep stage1|stage2 n_trials=N [sweep=NAME] [key=value ...]`.
# A key=value whose top-level key is defined here (or `sweep`) configures the sweep; every other one goes
# to the stage config of each trial (data=..., data.root=..., trainer.max_epochs=...). `out` is the sweep's:
# trial n trains into <out>/trial_<n>/.
defaults:
  - sweep: null            # search space conf/sweep/<NAME>.yaml; null: the target's (stage1 | stage2)
  - _self_

n_trials: 20               # trials THIS process adds to the study (each worker on a shared storage adds n_trials)
timeout_s: null            # start no new trial after this many seconds
study_name: null           # null: <sweep>-<data.name>, e.g. stage1-demo. Same name + storage = same study (resumed)
storage: sqlite:///mlruns/optuna.db   # any SQLAlchemy URL (postgresql://user@host/db ...) for workers on several machines
heartbeat_s: 60            # running trials beat this often; a trial silent for grace_s (dead worker) is marked FAIL
grace_s: 300
max_failures_in_a_row: 3   # a trial that raises (e.g. diverged to NaN) is marked FAIL and the sweep goes on; this
                           # many failures in a row stop the worker with the last error (1: at the first)
out: null                  # trials, report and best_config.yaml; null: runs/sweeps/<study_name>

search:                    # the Optuna sampler (`sampler.*` is the stage's class-balanced data sampler)
  sampler: tpe             # tpe | random
  seed: null               # a fixed seed repeats a one-worker sweep; workers sharing a seed propose the same trials
  n_startup_trials: 5      # tpe: random trials before the density model is used
  constant_liar: true      # tpe: running trials count as "bad" so parallel workers spread out

pruner: median             # median | hyperband | threshold | none (on the stage's monitored val metric, per epoch)
pruners:
  median:                  # prune below the median of earlier trials at the same epoch
    n_startup_trials: 2
    n_warmup_steps: 1      # epochs reported before a trial may be pruned
    interval_steps: 1
  hyperband:
    min_resource: 1        # epochs
    max_resource: auto     # auto: the most epochs a trial reported; or an int
    reduction_factor: 3
  threshold:               # prune a trial whose metric falls below `lower` (e.g. a useless learning rate)
    lower: 0.0
    n_warmup_steps: 0
