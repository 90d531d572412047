# Several datasets trained on at once: each component is a dataset of conf/data/ with its settings laid over
# (root, ...); scenes are named COMPONENT/SCENE and a split is the union of the components' splits.
# `weight` is the dataset's share of Stage 1's training draws (class-balanced within each dataset); `stage2_weight`
# (unset: none) its share of Stage 2's. Without them Stage 2 draws each dataset in proportion to its typed pairs,
# class-balanced over the whole mix: the demo's 96 scenes then outweigh CAVIAR's 8 typed clips, as the shipped
# Stage 2 was trained.
# Add jrdb / cad / eth_ucy components when their folders are given, e.g.
#   'data.components.jrdb={weight: 1.0, root: /data/jrdb}'
name: mix
reader: mix
root: .
obtain: "the components' own folders (see their conf/data/*.yaml)"
has_frames: false   # the union: Stage 2 uses box-track motion, which every component has
panoramic: false
fps: 25.0
labelled: true
components:
  demo: {weight: 1.0, stage2_weight: null}
  caviar: {weight: 1.0, stage2_weight: null, root: ../shared/data/caviar}
split: val
stage2_batch_size: 256   # Stage 2's fit.batch_size: the demo's 96 training scenes are most of the mix
