# Stage 1: pair interaction detection + grouping.  `pairint train stage1 [data=caviar data.root=DIR] [features.set=geometry] out=DIR`
# `pairint evaluate stage1 checkpoint=DIR/best.ckpt [data=caviar data.root=DIR data.split=all] out=DIR`
# `pairint cv stage1 data=caviar data.root=DIR [cv.folds=K] out=DIR` (= train stage1 selection=cv)
defaults:
  - data: demo
  - stage1_net: additive       # the network, at model.net (conf/stage1_net)
  - features@motion_features: stage2   # track-motion settings shared with Stage 2 (used by geometry+track)
  - trainer: default
  - callbacks: default
  - logger: mlflow
  - mlflow: default
  - cache: default
  - _self_

stage: 1
seed: 42
out: runs/stage1
checkpoint: null          # for `pairint evaluate stage1 checkpoint=...` (a best.ckpt, or `pretrained`: the shipped model)
resume: false             # continue from out/checkpoints/last.ckpt (same data and model: checked; an epoch's checkpoint resumes to the weights of an uninterrupted run)

features:
  set: scale_free         # registered sets (pairint.features.pair_features.STAGE1_FEATURE_SETS): geometry (the paper's 7-D), geometry+track, scale_free (box heights, per second; chosen by CAVIAR leave-one-scene-out, README), ground, scale_free+ground
  # track cues added by geometry+track (null = all of pairint.features.motion.TRACK_FEATURE_NAMES). The
  # velocity difference alone transfers best across CAVIAR clips: mean speed / closing rate describe the
  # clip's traffic rather than togetherness (measured on the CAVIAR val split when the track cues came in; those figures were not kept).
  track_columns: [track_velocity_diff]
  # box cues of the scale_free sets (pairint.features.scale_free.BOX_FEATURES): distances in log box heights
  # and widths (a camera looking down shortens boxes), foot and height differences, vertical overlap, and the
  # boxes' aspect, which tells the network how the camera looks at the people
  box_columns: [log_center_dist_over_height, log_center_dist_over_width, foot_diff_over_height, abs_log_height_ratio, v_overlap, log_aspect]
  # the ground sets (ground, scale_free+ground) place each foot point on a ground plane fitted online to the
  # scene's boxes (pairint.features.ground_plane), as Stage 2's person cues do (features.person_motion there)
  body_height_m: 1.7        # assumed body height (metres come out in its units)
  hfov_deg: 60.0            # focal-length prior where the boxes do not fix it (depth scales with it); a
                            # panorama's focal length is its width / 2 pi, whatever this says
  velocity_window_s: 1.0    # ground velocities: least-squares slope over this window
  velocity_min_span_s: 0.3  # and 0 until a track's samples span this long (one frame's box jitter is no speed)
  # time_close_s: seconds the two have stayed closer than close_m (ground sets) or close_heights mean box
  # heights (box sets), capped at time_close_cap_s
  close_m: 2.0
  exclude: []              # cues of the set left out by name (an ablation), e.g. [heading_alignment]
  still_count: false        # a column counting the pair's still persons (0, 1, 2) beside heading_alignment
  approach: false           # the image-motion sets: how fast the pair closes in (box heights / s) and how squarely both
                            # head at each other (facing_min). Opt-in: the shipped mix loses the demo with it (docs/results.md)
  close_heights: 1.5
  time_close_cap_s: 10.0
  time_close_gap_s: 1.0     # a close pair missing from the frames keeps its run if seen close again within this long;
                            # longer than the frame interval (every run restarts each frame otherwise, with a warning)

model:
  # the LightningModule, built by hydra.utils.instantiate with its network (model.net, built first) and the
  # arguments known only from the data (class weights, feature names) injected; its training settings
  # follow the optim / loss keys unless set here
  _target_: pairint.models.stage1_module.Stage1Module
  lr: ${optim.lr}
  weight_decay: ${optim.weight_decay}
  scheduler: ${optim.scheduler}
  max_epochs: ${trainer.max_epochs}
  gamma: ${loss.gamma}
  # net: the network, from the stage1_net group (conf/stage1_net: additive, the default, or mlp); any network
  # in pairint.models.components.NETWORKS can be named by model.net._target_

loss:
  gamma: 2.0
  class_weights: balanced # balanced (N / (C N_c) over what the loss sees) | none

optim:
  lr: 1.0e-2              # for the additive network; stage1_net=mlp trains best with 1e-3
  weight_decay: 1.0e-4
  scheduler: none         # none | cosine

sampler:
  weighted: true          # class-balanced WeightedRandomSampler

trainer:                  # conf/trainer/default.yaml: Lightning Trainer arguments
  max_epochs: 40

fit:
  batch_size: 1024
  keep: best              # best: the checkpoint with the best val score | last: the final epoch (a refit
                          # on train + val for a fixed number of epochs, as `pairint cv stage2 cv.refit=true`)

callbacks:
  early_stopping:
    patience: 8

selection: val            # val: calibrate and choose the threshold on data.splits.val | cv: out of fold over
                          # every dev scene (leave-one-scene-out), then refit on all of them (see README)
cv:                       # with selection=cv (`pairint cv stage1`)
  folds: null             # null: leave one scene out | K: K folds of whole scenes (for datasets with many scenes)
  fold_seed: 0            # the random order the scenes are dealt into the K folds

calibration:
  method: platt           # platt | temperature | isotonic | none: fitted on held-out predictions (val or out of fold)

# how pairs at or above the threshold become groups: components (the paper's connected components, where one
# pair links two groups) | average (average linkage within each frame: a group takes a newcomer only while the
# mean probability between them stays at or above the threshold; better in crowds, less precise on few people:
# docs/results.md's cross-domain section has both). The thresholds are chosen for it and stored with it: evaluate,
# infer and the Pipeline group as the checkpoint was trained, whatever this key says then (evaluate says so).
grouping: components      # how groups form: components (the paper) | average (average linkage per frame)

threshold:
  objective: membership_accuracy   # chosen on val: membership_accuracy | pair_f1
  grid: [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.97, 0.98, 0.99]

temporal:
  # causal mean of a pair's probability over the last window_s seconds of the same two tracks (0 = per
  # frame); its threshold is chosen on val. The per-frame model is always reported beside it.
  window_s: 0.6
  report_windows_s: [0.2, 1.0, 2.0]
  offline_window_s: 4.0     # training, cv and transfer also report a centred window of this length beside the
                            # causal scores ("offline_centered": recorded video, future frames used, its own
                            # threshold, kept in the checkpoint: evaluate reports the checkpoint's window); 0:
                            # not reported. The robot's pipeline always stays causal. CAVIAR
                            # leave-one-scene-out, seed 42: 2 s 0.838, 4 s 0.854, 8 s 0.790 (causal 0.822; docs/results.md)

baselines:
  distance_candidates: 60   # thresholds tried on val for the distance baseline (quantiles of the distance)


mlflow:
  experiment: pairint-stage1
