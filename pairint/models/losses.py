"""Focal loss (Lin et al.) with optional per-class weights."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


class FocalLoss(nn.Module):
    """mean(alpha_y * (1 - p_y)^gamma * CE). ``alpha`` None = uniform."""

    def __init__(self, gamma: float = 2.0, alpha: torch.Tensor | None = None):
        super().__init__()
        self.gamma = float(gamma)
        self.register_buffer("alpha", alpha if alpha is not None else torch.ones(0))

    def forward(self, logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        logp = F.log_softmax(logits, dim=-1)
        logp_y = logp.gather(1, target[:, None]).squeeze(1)
        # clamp: (1 - p)^gamma has an infinite slope at p = 1 when gamma < 1
        loss = -((1 - logp_y.exp()).clamp_min(1e-12) ** self.gamma) * logp_y
        if self.alpha.numel():
            loss = loss * self.alpha[target]
        return loss.mean()


def balanced_class_weights(labels: np.ndarray, n_classes: int, sampler_balances: bool) -> torch.Tensor:
    """alpha_c = N / (C * N_c) over the distribution the loss actually sees: uniform when a class-balanced
    sampler already evens out the classes (weighting twice would over-correct)."""
    if sampler_balances:
        return torch.ones(n_classes)
    counts = np.bincount(np.asarray(labels, dtype=np.int64), minlength=n_classes).astype(np.float64)
    w = np.where(counts > 0, counts.sum() / (n_classes * np.maximum(counts, 1)), 0.0)
    return torch.tensor(w / w.max(), dtype=torch.float32)
