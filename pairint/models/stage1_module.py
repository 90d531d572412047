"""Stage 1 LightningModule: pair features -> P(interacting), focal loss, AdamW, torchmetrics."""

from __future__ import annotations

import torch
from torch import nn
from torchmetrics.classification import BinaryAveragePrecision, BinaryF1Score

from pairint.models.base_module import PairintModule
from pairint.models.calibration import Calibration
from pairint.models.losses import FocalLoss
from pairint.models.predictors import Stage1Inference, legacy_stage1_net


class Stage1Module(Stage1Inference, PairintModule):
    """Wraps an injected Stage 1 network (a registered ``nn.Module``: pair features (B, D) -> logits (B, 2),
    with ``in_dim`` and ``set_standardisation``); its build config is saved as the ``net`` hyper-parameter so
    that pairint.models.checkpoints can rebuild it.

    ``Stage1Module(in_dim=..., hidden_dims=..., dropout=...)`` without ``net`` builds the default network from
    those (the pre-registry signature, kept for old checkpoints and old callers). Inference (forward,
    raw_proba, predict_proba) is Stage1Inference's, as the runtime's Stage1Predictor has it."""

    def __init__(
        self,
        net: nn.Module | None = None,
        lr: float = 1e-3,
        weight_decay: float = 1e-4,
        gamma: float = 2.0,
        class_weights: list[float] | None = None,
        feature_names: list[str] | None = None,
        scheduler: str = "none",
        max_epochs: int = 1,
        **legacy_net_args,
    ):
        super().__init__()
        if net is None:
            net = legacy_stage1_net(**legacy_net_args)
        elif legacy_net_args:
            raise TypeError(f"Stage1Module: pass the network's arguments to the network, not {sorted(legacy_net_args)}")
        self.save_hyperparameters(ignore=["net", "legacy_net_args"])
        self._adopt_network(net, legacy_net_args)
        self.loss = FocalLoss(gamma, torch.tensor(class_weights, dtype=torch.float32) if class_weights else None)
        self.val_ap = BinaryAveragePrecision()
        self.val_f1 = BinaryF1Score()
        # chosen after training (on val, or out of fold) and stored with the checkpoint; the threshold applies
        # to calibrated probabilities
        self.threshold = 0.5
        self.calibration = Calibration()

    def training_step(self, batch, _):
        x, y = batch
        loss = self.loss(self(x), y)
        self.log("train/loss", loss, on_step=False, on_epoch=True, prog_bar=True, sync_dist=True)
        return loss

    def validation_step(self, batch, _):
        x, y = batch
        logits = self(x)
        p = torch.softmax(logits, -1)[:, 1]
        self.val_ap.update(p, y)
        self.val_f1.update(p, y)
        self.log("val/loss", self.loss(logits, y), on_step=False, on_epoch=True, sync_dist=True)

    def on_validation_epoch_end(self):
        self.log("val/ap", self.val_ap.compute(), prog_bar=True)
        self.log("val/f1", self.val_f1.compute())
        self.val_ap.reset()
        self.val_f1.reset()
