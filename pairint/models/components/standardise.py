"""The scale of a network's fixed input standardisation."""

from __future__ import annotations

import torch

MIN_SPREAD = 1e-6


def standardisation_scale(std: torch.Tensor) -> torch.Tensor:
    """``std`` for (x - mean) / std, with a column that never varied in training given an infinite scale.

    Such a column (every training camera failed the ground-plane check, say) carried no information the
    network could learn from, and its weights never moved from their initial values; dividing a new
    dataset's values by a tiny spread would blow them up to 1e6 and feed that through untrained weights.
    An infinite scale maps every finite value to 0, which is what training saw."""
    return torch.where(std > MIN_SPREAD, std, torch.full_like(std, float("inf")))
