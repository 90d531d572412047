# Stage 2 feature set "both" (paper Table I ablation axis): `pairint train stage2 features=both`
defaults:
  - stage2
  - _self_
set: both
