# `pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'`: train Stage 2 on each source
# dataset and score it on every target's typed together pairs (accuracy, MPCA, macro F1). The features are
# box-track motion (features=motion features.motion=track), the one kind every dataset has, so a model
# trained on video frames can be scored on CAVIAR's boxes and back. A source is trained as `pairint train
# stage2 data=SOURCE` would; a dataset the source trained on (itself, a mix's components) is scored on its
# held-out split (in_domain_split), any other target on all its scenes.
defaults:
  - stage2
  - override features: motion
  - _self_
features:
  motion: track
  person_motion:
    enabled: true   # as the shipped model (make pretrained, with its 2 s speed and the ratio), the same
                    # columns for every source
    relative_aspect: true   # as the shipped model too (make pretrained)
out: runs/transfer-stage2
sources: [demo, caviar, mix]
targets: [demo, caviar]
roots: {demo: null, caviar: null, jrdb: null, cad: null, mix: null}   # data.root per dataset where not its conf default
in_domain_split: {demo: test, caviar: val, mix: val}
source_overrides: {demo: [], caviar: [], jrdb: [], cad: [], mix: []}   # extra data overrides per source
metafile: results/metafile.yaml
command: null                # the command line to record beside the rows (null: the invocation itself)
