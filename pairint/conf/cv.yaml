# `pairint cv stage2 [data=caviar data.root=DIR features=motion] [key=value ...]`: leave-one-scene-out cross-validation of Stage 2 over the dev scenes
# (data.splits.train + data.splits.val). Every dev scene with typed pairs is the test fold once (or, with cv.folds=K,
# each of K folds of whole scenes); the other dev scenes train (early stopping on data.splits.val less the test
# fold); predictions are pooled, then scored.
defaults:
  - stage2
  - _self_
out: runs/cv
cv:
  scenes: null        # the scenes held out; null = every dev scene with typed interacting pairs
  folds: null         # null: each of them is a test fold (leave one scene out) | K: K folds of whole scenes, dealt
                      # in a random order (the demo's 102 dev scenes: cv.folds=6 trains 6 models, not 102)
  fold_seed: 0        # the random order the scenes are dealt into the K folds
  seeds: [42]
  refit: true         # then train on every dev scene for the folds' median best epoch count: out/final/best.ckpt
  run_name: null      # MLflow name of the parent run (default cv-stage2-<data>-<features.set>)
  metafile: results/metafile.yaml   # pooled scores go into the README's results table (null: do not record)
  command: null       # the command line to show beside them (null: the invocation itself)
