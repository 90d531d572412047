# Stage 2 feature set "motion" (paper Table I ablation axis): `pairint train stage2 features=motion`
defaults:
  - stage2
  - _self_
set: motion
