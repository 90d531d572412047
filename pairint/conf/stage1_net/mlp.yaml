# @package model.net
# The paper's Stage 1 network: learnable feature reweighting, then a small MLP (7 -> 32 -> 16 -> 2). Trains
# best with optim.lr=1e-3.
_target_: pairint.models.components.reweight_mlp.Stage1Net
in_dim: ???       # from the table
hidden_dims: [32, 16]
dropout: 0.1
