# Stage 1: pair interaction detection + grouping.  `pairint train stage1 key=value ...`
defaults:
  - data: demo
  - features@motion_features: stage2   # track-motion settings shared with Stage 2 (used by geometry+track)
  - _self_

stage: 1
seed: 42
out: runs/stage1
checkpoint: null          # for `pairint evaluate stage1 checkpoint=...`
resume: false             # continue from out/checkpoints/last.ckpt when it exists

features:
  set: geometry           # geometry (the paper's 7-D) | geometry+track (plus track-motion cues, beyond the paper)

model:
  hidden_dims: [32, 16]
  dropout: 0.1

loss:
  gamma: 2.0
  class_weights: balanced # balanced (N / (C N_c) over what the loss sees) | none

optim:
  lr: 1.0e-3
  weight_decay: 1.0e-4
  scheduler: none         # none | cosine

sampler:
  weighted: true          # class-balanced WeightedRandomSampler

trainer:
  max_epochs: 20
  batch_size: 512
  patience: 5
  accelerator: cpu
  devices: 1
  strategy: auto
  deterministic: true
  enable_progress_bar: false
  limit_train_batches: 1.0

threshold:
  objective: membership_accuracy   # chosen on val: membership_accuracy | pair_f1
  grid: [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95]

temporal:
  window: 1               # frames of the same two tracks averaged (causal); 1 = per frame only
  report_windows: [5, 15] # also reported beside the per-frame model

baselines:
  distance_candidates: 60   # thresholds tried on val for the distance baseline (quantiles of the distance)

cache:
  dir: data/cache
  shards: 1
  shard: null             # I/N: build only shard I of N (parallel workers); shards merge on load

mlflow:
  enabled: true
  tracking_uri: sqlite:///mlruns/mlflow.db
  artifact_location: mlruns/artifacts
  experiment: pairint-stage1
  run_name: null
