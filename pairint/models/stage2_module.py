"""Stage 2 LightningModule: interaction type of a pair from geometric-motion features, optionally with the
two persons' frozen appearance features (relation network)."""

from __future__ import annotations

import torch
from torchmetrics import MetricCollection
from torchmetrics.classification import MulticlassAccuracy, MulticlassF1Score

from pairint.data.schema import INTERACTION_TYPES
from pairint.models.base_module import PairintModule
from pairint.models.components.relation_net import GeometricMotionMLP, RelationNet
from pairint.models.losses import FocalLoss


def classification_metrics(n_classes: int) -> MetricCollection:
    return MetricCollection({
        "accuracy": MulticlassAccuracy(n_classes, average="micro"),
        "mpca": MulticlassAccuracy(n_classes, average="macro"),  # mean per-class accuracy (recall)
        "macro_f1": MulticlassF1Score(n_classes, average="macro"),
    })


class Stage2Module(PairintModule):
    """Batches are (spatial, app_a, app_b, app_a_flipped, app_b_flipped, y); the appearance tensors have width
    0 when there is no backbone."""

    KIND = "stage2"

    def __init__(
        self,
        spatial_dim: int,
        person_dim: int = 0,
        hidden_dims: tuple[int, ...] = (512, 256, 128),
        mlp_hidden_dims: tuple[int, ...] = (256, 128),
        dropout: float = 0.3,
        lr: float = 1e-4,
        weight_decay: float = 1e-5,
        gamma: float = 2.0,
        class_weights: list[float] | None = None,
        hflip: float = 0.5,
        scheduler: str = "none",
        max_epochs: int = 1,
        n_classes: int = len(INTERACTION_TYPES),
        feature_names: list[str] | None = None,
        trained_classes: list[int] | None = None,
    ):
        super().__init__()
        self.save_hyperparameters()
        if trained_classes is not None:  # a class with no training example is never predicted (CAVIAR: no sitting)
            mask = torch.zeros(n_classes, dtype=torch.bool)
            mask[list(trained_classes)] = True
            self.register_buffer("class_mask", mask)
        if person_dim > 0:
            self.net = RelationNet(person_dim, spatial_dim, hidden_dims, n_classes, dropout)
            self.register_buffer("mean", torch.zeros(spatial_dim))
            self.register_buffer("std", torch.ones(spatial_dim))
        else:
            if spatial_dim == 0:
                raise ValueError("Stage 2 needs geometric-motion features, appearance features, or both")
            self.net = GeometricMotionMLP(spatial_dim, mlp_hidden_dims, n_classes, dropout)
        self.loss = FocalLoss(gamma, torch.tensor(class_weights, dtype=torch.float32) if class_weights else None)
        self.val_metrics = classification_metrics(n_classes).clone(prefix="val/")

    def on_load_checkpoint(self, checkpoint):
        super().on_load_checkpoint(checkpoint)
        if hasattr(self, "class_mask"):  # resuming from a file written before the mask existed
            checkpoint["state_dict"].setdefault("class_mask", self.class_mask.clone())

    def set_standardisation(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        if isinstance(self.net, GeometricMotionMLP):
            self.net.set_standardisation(mean, std)
        else:
            self.mean.copy_(mean)
            self.std.copy_(std.clamp_min(1e-6))

    def forward(self, spatial, app_a=None, app_b=None):
        if isinstance(self.net, GeometricMotionMLP):
            logits = self.net(spatial)
        else:
            s = (spatial - self.mean) / self.std if spatial.shape[1] else None
            logits = self.net(app_a, app_b, s)
        if hasattr(self, "class_mask"):  # finite, so the focal loss's one-hot products stay 0, not NaN
            logits = logits.masked_fill(~self.class_mask, -1e9)
        return logits

    @torch.inference_mode()
    def predict_proba(self, spatial, app_a=None, app_b=None) -> torch.Tensor:
        self.eval()
        return torch.softmax(self(spatial, app_a, app_b), -1)

    def training_step(self, batch, _):
        spatial, a, b, af, bf, y = batch
        # random horizontal flip: mirrored crops' features replace the crops' (geometry and motion features
        # are mirror-invariant, so they stay as they are)
        flip = torch.rand(a.shape[0], 1, device=a.device) < self.hparams.hflip
        if a.shape[1]:
            a, b = torch.where(flip, af, a), torch.where(flip, bf, b)
        loss = self.loss(self(spatial, a, b), y)
        self.log("train/loss", loss, on_step=False, on_epoch=True, prog_bar=True, sync_dist=True)
        return loss

    def validation_step(self, batch, _):
        spatial, a, b, _, _, y = batch
        logits = self(spatial, a, b)
        self.val_metrics.update(logits.argmax(-1), y)
        self.log("val/loss", self.loss(logits, y), on_step=False, on_epoch=True, sync_dist=True)

    def on_validation_epoch_end(self):
        self.log_dict(self.val_metrics.compute(), prog_bar=True)
        self.val_metrics.reset()
