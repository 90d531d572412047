# No appearance: geometric/motion features only (paper Table I rows without a backbone).
name: none
library: null
model: null
pretrained: false
weights: null
feature_dim: 0
relation_hidden_dims: null  # the no-backbone variant is a separate MLP (reference notes §4.2)
