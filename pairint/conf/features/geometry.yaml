# Stage 2 feature set "geometry" (paper Table I ablation axis): `pairint train stage2 features=geometry`
defaults:
  - stage2
  - _self_
set: geometry
