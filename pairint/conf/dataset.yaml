# `pairint data stats|demo data=NAME data.root=DIR`
defaults:
  - data: demo
  - _self_
splits: null      # which splits to report; null = every split in conf (or 'all' when the dataset has none)
force: false      # `pairint data demo force=true` regenerates
