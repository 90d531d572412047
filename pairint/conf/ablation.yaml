# `pairint ablation data=NAME out=DIR`: the paper's Table I grid (appearance x motion x geometry, seeds).
defaults:
  - data: demo
  - _self_
out: runs/ablation
seeds: [42, 59, 108]
backbones: [none]                       # add e.g. efficientnet_lite0 (offline weights), mobilenetv3, resnet18
feature_sets: [geometry, motion, both]  # geometric-motion rows; with a backbone also "none" = appearance only
appearance_only: true                   # with a backbone: also the appearance-only row (features.set=none)
flows:                                  # flow settings of the rows with motion (geometry / appearance only: once,
  - {backend: dis, scale: 0.5}          # with the first): the default fast path ...
  - {backend: farneback, scale: 1.0}    # ... and the paper's full-size Farneback
split: test                             # the split every run is scored on
stage2_overrides: []                    # key=value applied to every Stage 2 run, e.g. ["trainer.max_epochs=40"]
metafile: results/metafile.yaml         # entries for the README's results table
command: null                           # the command line to record beside them (null: the invocation itself)
