# Stage 1 search space (`pairint sweep stage1`, or sweep=stage1). Each params key is a stage-1 config key:
#   {type: float|int, low, high, log: false, step: null} or {type: categorical, choices: [...]} (choices may
#   be lists); group: true marks a Hydra config-group choice (conf/<key>/<choice>.yaml) that is applied when
#   the trial's config is composed.
target: stage1
objective: membership_accuracy   # val metrics.json key maximised (scored at the trial's temporal.window_s)
direction: maximize
monitor: val/ap                  # Lightning metric reported each validation epoch to the pruner
params:
  # the default network (stage1_net=additive); for stage1_net=mlp search model.net.hidden_dims
  # ({type: categorical, choices: [[16, 8], [32, 16], [64, 32]]}) and model.net.dropout instead
  model.net.knots: {type: int, low: 3, high: 9}
  model.net.clamp: {type: float, low: 2.0, high: 4.0}
  optim.lr: {type: float, low: 1.0e-3, high: 3.0e-2, log: true}
  optim.weight_decay: {type: float, low: 1.0e-6, high: 1.0e-3, log: true}
  loss.gamma: {type: float, low: 1.0, high: 4.0}   # focal; 0 < gamma < 1 gives NaN gradients (FocalLoss)
  # Threshold policy, off: the threshold is chosen on val for `membership_accuracy`, the sweep's objective;
  # with sweep.objective=pair_f1, a categorical choice of the two (below) would let the policy follow it.
  # threshold.objective: {type: categorical, choices: [membership_accuracy, pair_f1]}
  temporal.window_s: {type: categorical, choices: [0.0, 0.3, 0.6, 1.0, 2.0]}   # causal smoothing (s); 0 = per frame
