# Stage 2 default feature set: `both` (box geometry + motion) where the dataset has frames (data.has_frames),
# `motion` (track motion only) where it has boxes alone -- on CAVIAR box geometry identifies the clip rather
# than the interaction (docs/results.md, "CAVIAR walking vs standing"). Resolved when a run starts; name
# features=both|geometry|motion to choose.
defaults:
  - stage2
  - _self_
set: auto
