# Stage 2 search space (`pairint sweep stage2`, or sweep=stage2). Format: see conf/sweep/stage1.yaml.
target: stage2
objective: macro_f1              # val metrics.json key maximised
direction: maximize
monitor: val/macro_f1            # Lightning metric reported each validation epoch to the pruner
params:
  features: {type: categorical, choices: [geometry, motion, both], group: true}   # conf/features/<choice>.yaml
  backbone: {type: categorical, choices: [none], group: true}
  # appearance trials run a CNN over every person crop (slow on CPU); add backbones explicitly:
  # backbone: {type: categorical, choices: [none, efficientnet_lite0], group: true}
  model.net.hidden_dims: {type: categorical, choices: [[128, 64], [256, 128], [512, 256]]}   # no-backbone MLP
  # model.relation_net.hidden_dims: {type: categorical, choices: [[512, 256, 128], [256, 128, 64]]}  # with a backbone
  model.net.dropout: {type: float, low: 0.0, high: 0.5}
  optim.lr: {type: float, low: 1.0e-5, high: 1.0e-3, log: true}
  loss.gamma: {type: float, low: 1.0, high: 4.0}   # focal; 0 < gamma < 1 gives NaN gradients (FocalLoss)
