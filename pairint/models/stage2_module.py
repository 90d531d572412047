"""Stage 2 LightningModule: interaction type of a pair from geometric-motion features, optionally with the
two persons' frozen appearance features (relation network)."""

from __future__ import annotations

import torch
from torch import nn
from torchmetrics import MetricCollection
from torchmetrics.classification import MulticlassAccuracy, MulticlassF1Score, MulticlassStatScores

from pairint.data.schema import INTERACTION_TYPES
from pairint.features.person_motion import GROUND_CHECKED_FEATURE_NAMES, GROUND_VALID_FEATURE
from pairint.models.base_module import PairintModule
from pairint.models.losses import FocalLoss
from pairint.models.predictors import (STAGE2_LEGACY_NET_ARGS, Stage2Inference, class_mask, legacy_stage2_net,
                                       upgraded_stage2_state)


class MeanPerClassAccuracy(MulticlassStatScores):
    """Mean per-class accuracy (recall) over the classes present in the truth, as balanced accuracy is: a
    class predicted but never true has no recall to average (torchmetrics' macro accuracy counts it as 0)."""

    def __init__(self, num_classes: int) -> None:
        super().__init__(num_classes, average=None)

    def compute(self) -> torch.Tensor:
        tp, _, _, fn = self._final_state()
        support = tp + fn
        return (tp.float() / support.clamp(min=1))[support > 0].mean()


def classification_metrics(n_classes: int) -> MetricCollection:
    return MetricCollection({
        "accuracy": MulticlassAccuracy(n_classes, average="micro"),
        "mpca": MeanPerClassAccuracy(n_classes),
        "macro_f1": MulticlassF1Score(n_classes, average="macro"),
    })


class Stage2Module(Stage2Inference, PairintModule):
    """Wraps an injected Stage 2 network (registered; ``net(spatial, app_a, app_b) -> logits``, with
    ``spatial_dim``, ``person_dim``, ``n_classes`` and ``set_standardisation``). Batches are (spatial, app_a,
    app_b, app_a_flipped, app_b_flipped, y); the appearance tensors have width 0 when there is no backbone.

    Without ``net``, the pre-registry keywords (spatial_dim, person_dim, hidden_dims, mlp_hidden_dims,
    dropout) build the default network (old checkpoints and old callers). Inference (forward with the class
    mask, predict_proba) is Stage2Inference's, as the runtime's Stage2Predictor has it."""

    def __init__(
        self,
        net: nn.Module | None = None,
        lr: float = 1e-4,
        weight_decay: float = 1e-5,
        gamma: float = 2.0,
        class_weights: list[float] | None = None,
        hflip: float = 0.5,
        ground_dropout: float = 0.0,
        scheduler: str = "none",
        max_epochs: int = 1,
        n_classes: int = len(INTERACTION_TYPES),
        feature_names: list[str] | None = None,
        trained_classes: list[int] | None = None,
        **legacy_net_args,
    ):
        super().__init__()
        unknown = sorted(set(legacy_net_args) - set(STAGE2_LEGACY_NET_ARGS))
        if unknown or (net is not None and legacy_net_args):
            raise TypeError(f"Stage2Module: unexpected arguments {sorted(legacy_net_args)} (network arguments "
                            "belong to the network)")
        if net is None:
            net = legacy_stage2_net(n_classes=n_classes, **legacy_net_args)
        if int(net.n_classes) != n_classes:
            raise ValueError(f"Stage2Module: the network has {net.n_classes} classes, the module {n_classes}")
        self.save_hyperparameters(ignore=["net", "legacy_net_args"])
        self._adopt_network(net, legacy_net_args)
        if trained_classes is not None:
            self.register_buffer("class_mask", class_mask(n_classes, trained_classes))
        self.loss = FocalLoss(gamma, torch.tensor(class_weights, dtype=torch.float32) if class_weights else None)
        self.val_metrics = classification_metrics(n_classes).clone(prefix="val/")
        # the columns a failed ground-plane check zeroes (pairint.features.person_motion), present with ground_check
        names = list(feature_names or [])
        cols = [names.index(n) for n in (*GROUND_CHECKED_FEATURE_NAMES, GROUND_VALID_FEATURE) if n in names]
        self.register_buffer("ground_columns", torch.tensor(cols if GROUND_VALID_FEATURE in names else [],
                                                            dtype=torch.long), persistent=False)

    def on_load_checkpoint(self, checkpoint):
        super().on_load_checkpoint(checkpoint)
        state = checkpoint["state_dict"]
        if hasattr(self, "class_mask"):  # resuming from a file written before the mask existed
            state.setdefault("class_mask", self.class_mask.clone())
        upgraded_stage2_state(state)

    def set_standardisation(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.net.set_standardisation(mean, std)

    def training_step(self, batch, _):
        spatial, a, b, af, bf, y = batch
        # random horizontal flip: mirrored crops' features replace the crops' (geometry and motion features
        # are mirror-invariant, so they stay as they are)
        flip = torch.rand(a.shape[0], 1, device=a.device) < self.hparams.hflip
        if a.shape[1]:
            a, b = torch.where(flip, af, a), torch.where(flip, bf, b)
        if self.hparams.ground_dropout > 0 and len(self.ground_columns):
            # a camera whose boxes fail the ground-plane check (CAVIAR's, looking straight down) gives these
            # columns as 0; seeing that in training teaches the network to fall back on the image motion
            drop = torch.rand(spatial.shape[0], 1, device=spatial.device) < self.hparams.ground_dropout
            cols = self.ground_columns
            spatial = spatial.clone()
            spatial[:, cols] = torch.where(drop, torch.zeros_like(spatial[:, cols]), spatial[:, cols])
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
