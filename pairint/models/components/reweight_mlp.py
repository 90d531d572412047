"""Stage 1 network: learnable feature reweighting T(g) = (g + b) * s * w followed by a small MLP."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from pairint.models.components.registry import register_network
from pairint.models.components.standardise import InputStandardisation


class FeatureReweighting(InputStandardisation):
    """T(g) = (g + b) * s * w with b = 0, s = w = 1 at start (paper eq. 1). Inputs may first be standardised
    with fixed training-set statistics (buffers, saved with the checkpoint)."""

    def __init__(self, dim: int):
        super().__init__(dim)
        self.b = nn.Parameter(torch.zeros(dim))
        self.s = nn.Parameter(torch.ones(dim))
        self.w = nn.Parameter(torch.ones(dim))

    def forward(self, g: torch.Tensor) -> torch.Tensor:
        return (self.standardised(g) + self.b) * self.s * self.w

    def importance(self) -> torch.Tensor:
        """|s * w|: the scale each feature ends up with (s and w are redundant; only the product matters)."""
        return (self.s * self.w).abs().detach()


def mlp(in_dim: int, hidden_dims: Sequence[int], out_dim: int, dropout: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden_dims:
        layers += [nn.Linear(d, h), nn.ReLU(), nn.Dropout(dropout)]
        d = h
    layers.append(nn.Linear(d, out_dim))
    net = nn.Sequential(*layers)
    for m in net:
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
    return net


@register_network("stage1_mlp")
class Stage1Net(nn.Module):
    """Pair features (B, D) -> logits (B, 2) for not-interacting / interacting. Default 7 -> 32 -> 16 -> 2."""

    def __init__(self, in_dim: int = 7, hidden_dims: Sequence[int] = (32, 16), dropout: float = 0.1):
        super().__init__()
        self.in_dim = in_dim
        self.reweight = FeatureReweighting(in_dim)
        self.classifier = mlp(in_dim, list(hidden_dims), 2, dropout)

    def set_standardisation(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.reweight.set_standardisation(mean, std)

    def forward(self, g: torch.Tensor) -> torch.Tensor:
        return self.classifier(self.reweight(g))
