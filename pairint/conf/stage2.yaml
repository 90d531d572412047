# Stage 2: interaction type of each interacting pair (walking / standing / sitting together).
# `pairint train stage2 [backbone=none|mobilenetv3|...] [features=auto|both|geometry|motion] out=DIR`
# `pairint evaluate stage2 checkpoint=DIR/best.ckpt [data=caviar data.root=DIR data.split=all] out=DIR`
# Flow: DIS at half scale by default (the fast path the benchmark times; no accuracy cost on the demo scenes);
# the paper's setting is `flow=farneback flow.scale=1` (full-size Farneback, ~15x slower per frame).
defaults:
  - data: demo
  - features: auto           # both with frames, motion (track only) without (conf/features/auto.yaml)
  - flow: dis
  - backbone: none
  - trainer: default
  - callbacks: default
  - logger: mlflow
  - mlflow: default
  - cache: default
  - _self_

stage: 2
seed: 42
out: runs/stage2
checkpoint: null            # for `pairint evaluate stage2 checkpoint=...` (a best.ckpt, or `pretrained`: the shipped model)
stage1_checkpoint: null     # Stage 1 model for end-to-end group activity (predicted groups)
resume: false

features:
  motion: auto              # auto (flow if data.has_frames else track) | flow (dense optical flow) | track (box tracks) | both

model:
  # the LightningModule, built by hydra.utils.instantiate with its network (model.net, or model.relation_net
  # with a backbone) and the arguments known only from the data (class weights, feature names, trained
  # classes) injected; its training settings follow the optim / loss / augment keys unless set here
  _target_: pairint.models.stage2_module.Stage2Module
  lr: ${optim.lr}
  weight_decay: ${optim.weight_decay}
  scheduler: ${optim.scheduler}
  max_epochs: ${trainer.max_epochs}
  gamma: ${loss.gamma}
  hflip: ${augment.hflip}
  ground_dropout: ${augment.ground_dropout}
  # Registered networks (pairint.models.components.NETWORKS); the sizes marked ??? come from the tables.
  net:                           # backbone=none: geometric-motion features only
    _target_: pairint.models.components.relation_net.GeometricMotionMLP
    in_dim: ???
    hidden_dims: [256, 128]
    n_classes: 3
    dropout: 0.3
  relation_net:                  # with a backbone: both persons' appearance + geometric-motion features
    _target_: pairint.models.components.relation_net.RelationNet
    person_dim: ???
    spatial_dim: ???
    hidden_dims: [512, 256, 128] # R = 4 * hd[0]/2 + hd[0]/4 = 1152 (paper)
    n_classes: 3
    dropout: 0.3

loss:
  gamma: 2.0
  class_weights: balanced

optim:
  lr: 1.0e-4                # paper: AdamW, fixed lr 1e-4, weight decay 1e-5
  weight_decay: 1.0e-5
  scheduler: none           # none | cosine

sampler:
  weighted: true

temporal:
  window_s: 0.5             # >0: type probabilities averaged over the pair's last window_s seconds (causal); 0 = per
                            # frame. Chosen on pooled out-of-fold predictions, seeds 42 / 59 / 108 (docs/results.md, "The demo
                            # scenes"): the demo's 6-fold cv over 102 scenes, macro F1 0 s 0.753, 0.5 s 0.767, 1 s 0.769
                            # (toward / away walking F1 0.559, 0.581, 0.586); CAVIAR leave-one-scene-out 0 s 0.867,
                            # 0.5 s 0.865, 1 s 0.865 (longer averages lag behind type changes: 2 s 0.841). The
                            # shipped box-track model stays per frame (`make pretrained`: its mix cv, 0.554 vs 0.552)
  centered: false           # offline only (recorded video): average over window_s / 2 on either side, future
                            # frames included (scored with it); the streaming pipeline always stays causal
  offline_window_s: 1.0     # evaluation and cv also report a centred window of this length beside the causal
                            # scores ("offline_centered"); 0: not reported

augment:
  hflip: 0.5                # probability of mirroring a sample (crops mirrored; geometry/motion are mirror-invariant)
  ground_dropout: 0.25      # probability of showing a sample as a camera whose boxes fail the ground-plane check
                            # (person_motion.ground_check: ground speed, looming and ground_plane_valid 0), so a
                            # model trained where the check passes still types pairs where it fails (CAVIAR)

trainer:                  # conf/trainer/default.yaml: Lightning Trainer arguments
  max_epochs: 60

fit:
  # a dataset may set its own (data.stage2_batch_size, as a DataModule's batch size): the demo's 96 training
  # scenes take 256, so an epoch is as many steps as 24 scenes took at 64; CAVIAR's few pairs keep 64, which
  # scored 1-2 points above 256 in its leave-one-scene-out (docs/results.md)
  batch_size: ${oc.select:data.stage2_batch_size,64}
  keep: best              # best: the checkpoint with the best val score | last: the final epoch (a refit
                          # on train + val for a fixed number of epochs, as `pairint cv stage2 cv.refit=true`)

callbacks:
  early_stopping:
    patience: 15


mlflow:
  experiment: pairint-stage2
