"""A network's fixed input standardisation: training-set mean / std buffers, saved with the checkpoint."""

from __future__ import annotations

import torch
from torch import nn

MIN_SPREAD = 1e-6


def standardisation_scale(std: torch.Tensor) -> torch.Tensor:
    """``std`` for (x - mean) / std, with a column that never varied in training given an infinite scale.

    Such a column (every training camera failed the ground-plane check, say) carried no information the
    network could learn from, and its weights never moved from their initial values; dividing a new
    dataset's values by a tiny spread would blow them up to 1e6 and feed that through untrained weights.
    An infinite scale maps every finite value to 0, which is what training saw."""
    return torch.where(std > MIN_SPREAD, std, torch.full_like(std, float("inf")))


class InputStandardisation(nn.Module):
    """Base of every network that standardises its (B, dim) input by fixed training-set statistics."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def set_standardisation(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.mean.copy_(mean)
        self.std.copy_(standardisation_scale(std))

    def standardised(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std
