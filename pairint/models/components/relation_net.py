"""Stage 2 networks: the paper's relation network (appearance + geometric-motion) and the no-backbone
geometric-motion MLP."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from pairint.models.components.registry import register_network
from pairint.models.components.standardise import InputStandardisation


class ResidualBlock(nn.Module):
    """Dropout(SiLU(BN(Linear(x)))) + Linear(x): a residual MLP block with a projection shortcut."""

    def __init__(self, in_dim: int, out_dim: int, dropout: float):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(in_dim, out_dim), nn.BatchNorm1d(out_dim), nn.SiLU(), nn.Dropout(dropout))
        self.shortcut = nn.Linear(in_dim, out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.shortcut(x)


def residual_head(in_dim: int, hidden_dims: Sequence[int], n_classes: int, dropout: float) -> nn.Sequential:
    blocks: list[nn.Module] = []
    d = in_dim
    for h in hidden_dims:
        blocks.append(ResidualBlock(d, h, dropout))
        d = h
    blocks.append(nn.Linear(d, n_classes))
    return nn.Sequential(*blocks)


def kaiming_init(module: nn.Module) -> None:
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            nn.init.zeros_(m.bias)


# Every Stage 2 network takes (spatial (B, S), app_a (B, P), app_b (B, P)) -> logits (B, n_classes); the
# appearance tensors have width 0 without a backbone.
@register_network("relation_net")
class RelationNet(InputStandardisation):
    """Relation network over two persons' frozen appearance features and the pair's geometric-motion vector.

    PersonEnc (shared by A and B): Linear(P, pe) -> BN -> SiLU -> Dropout -> Linear(pe, pe) -> BN -> SiLU, with
    pe = hd[0] // 2; it is trained, so it is the learned projection of the backbone feature. SpatialEnc:
    Linear(S, se) -> BN -> SiLU -> Dropout(p/2), se = max(8, hd[0] // 4).
    R = [max(eA, eB), min(eA, eB), |eA - eB|, eA * eB, s]: the paper's concat(eA, eB, ...) with the first two
    slots ordered elementwise, so that f(A, B) == f(B, A) exactly at the same width (hd [512, 256, 128]:
    4 * 256 + 128 = 1152 as in the paper). Then residual blocks over hd and a linear classifier.
    """

    def __init__(self, person_dim: int, spatial_dim: int, hidden_dims: Sequence[int] = (512, 256, 128),
                 n_classes: int = 3, dropout: float = 0.3):
        super().__init__(spatial_dim)
        hd = list(hidden_dims)
        pe = hd[0] // 2
        se = max(8, hd[0] // 4)
        self.person_dim, self.spatial_dim, self.n_classes = person_dim, spatial_dim, n_classes
        self.person_enc = nn.Sequential(
            nn.Linear(person_dim, pe), nn.BatchNorm1d(pe), nn.SiLU(), nn.Dropout(dropout),
            nn.Linear(pe, pe), nn.BatchNorm1d(pe), nn.SiLU(),
        )
        self.spatial_enc = (
            nn.Sequential(nn.Linear(spatial_dim, se), nn.BatchNorm1d(se), nn.SiLU(), nn.Dropout(dropout / 2))
            if spatial_dim > 0 else None
        )
        self.relation_dim = 4 * pe + (se if spatial_dim > 0 else 0)
        self.head = residual_head(self.relation_dim, hd, n_classes, dropout)
        kaiming_init(self)

    def forward(self, spatial: torch.Tensor, app_a: torch.Tensor, app_b: torch.Tensor) -> torch.Tensor:
        n = app_a.shape[0]
        e = self.person_enc(torch.cat([app_a, app_b], 0))  # one pass: identical BN statistics for A and B
        ea, eb = e[:n], e[n:]
        parts = [torch.maximum(ea, eb), torch.minimum(ea, eb), (ea - eb).abs(), ea * eb]
        if self.spatial_enc is not None:
            parts.append(self.spatial_enc(self.standardised(spatial)))
        return self.head(torch.cat(parts, 1))


@register_network("geometric_motion_mlp")
class GeometricMotionMLP(InputStandardisation):
    """No-backbone Stage 2: geometric-motion features -> residual blocks (default 256, 128) -> classes."""

    def __init__(self, in_dim: int, hidden_dims: Sequence[int] = (256, 128), n_classes: int = 3, dropout: float = 0.3):
        super().__init__(in_dim)
        if in_dim <= 0:
            raise ValueError("Stage 2 needs geometric-motion features, appearance features, or both")
        self.spatial_dim, self.person_dim, self.n_classes = in_dim, 0, n_classes
        self.head = residual_head(in_dim, list(hidden_dims), n_classes, dropout)
        kaiming_init(self)

    def forward(self, spatial: torch.Tensor, app_a: torch.Tensor | None = None,
                app_b: torch.Tensor | None = None) -> torch.Tensor:
        return self.head(self.standardised(spatial))
