# `pairint transfer stage1 'sources=[demo,caviar]' 'targets=[demo,caviar,eth_ucy]'`: train Stage 1 on each source
# dataset and score it on every target: the cross-domain matrix (what a robot meets: scenes and cameras it
# never saw). A source is trained as `pairint train stage1 data=SOURCE` would (its own train/val splits);
# a dataset the source trained on (itself, a mix's components) is scored on its held-out split (in_domain_split),
# any other target on all its scenes.
defaults:
  - stage1
  - _self_
out: runs/transfer
sources: [demo, caviar]
targets: [demo, caviar, eth_ucy]
roots: {demo: null, caviar: null, eth_ucy: null, jrdb: null, cad: null, mix: null}   # data.root per dataset where not its conf default
in_domain_split: {demo: test, caviar: val, eth_ucy: test, mix: val}
source_overrides: {demo: [], caviar: [], eth_ucy: [], jrdb: [], cad: [], mix: []}   # extra data overrides per source, e.g. demo: [data.stage1_train_scenes=null]
metafile: results/metafile.yaml
command: null                # the command line to record beside the rows (null: the invocation itself)
