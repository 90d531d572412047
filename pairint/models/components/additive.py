"""Stage 1 network for cameras it never saw: a generalised additive model over the pair features.

Each feature gets its own learned 1-D shape function, piecewise linear in the standardised value between
evenly spaced knots and constant beyond the outer ones, and the logit is their sum. Two properties make it
carry over where an MLP does not: no feature interactions to fit to one camera's layout, and no extrapolation
(a value past the knots scores as the last knot does), so a distribution shift in one feature moves the
logit by a bounded amount. Chosen against the MLP by the cross-domain matrix (README)."""

from __future__ import annotations

import torch
from torch import nn

from pairint.models.components.registry import register_network
from pairint.models.components.standardise import InputStandardisation


@register_network("stage1_additive")
class Stage1Additive(InputStandardisation):
    """Pair features (B, D) -> logits (B, 2) for not-interacting / interacting; ``logit = bias + sum_i f_i(z_i)``
    with ``z`` the features standardised by training-set statistics (buffers) and clamped to ``[-clamp, clamp]``,
    each ``f_i`` a sum of ``knots`` hat functions (a linear interpolation of its values at the knots)."""

    def __init__(self, in_dim: int = 7, knots: int = 5, clamp: float = 3.0):
        if knots < 2 or clamp <= 0:
            raise ValueError(f"stage1_additive: need knots >= 2 and clamp > 0, got knots={knots}, clamp={clamp}")
        super().__init__(in_dim)
        self.in_dim = in_dim
        self.clamp = float(clamp)
        self.register_buffer("knots", torch.linspace(-self.clamp, self.clamp, knots))
        self.spacing = 2 * self.clamp / (knots - 1)
        # zeros: every shape function starts flat, so the untrained model says 0.5 for every pair
        self.values = nn.Parameter(torch.zeros(in_dim, knots))
        self.bias = nn.Parameter(torch.zeros(()))

    def _hats(self, g: torch.Tensor) -> torch.Tensor:
        """(K, B, D) hat-function weights of each standardised, clamped feature; each (b, d) column sums to 1.
        Knots lead: broadcasting over a contiguous (B, D) block is twice as fast on a CPU as over a trailing K."""
        z = self.standardised(g).clamp(-self.clamp, self.clamp)
        return (1 - (z.unsqueeze(0) - self.knots.view(-1, 1, 1)).abs() / self.spacing).clamp_min(0)

    def shape_terms(self, g: torch.Tensor) -> torch.Tensor:
        """(B, D) contribution of each feature to the logit."""
        return torch.einsum("kbd,dk->bd", self._hats(g), self.values)

    def forward(self, g: torch.Tensor) -> torch.Tensor:
        # one contraction over knots and features (the multiply-adds torch's FLOP counter sees)
        logit = self.bias + torch.einsum("kbd,kd->b", self._hats(g), self.values.t())
        return torch.stack([torch.zeros_like(logit), logit], dim=-1)  # softmax -> sigmoid(logit)
