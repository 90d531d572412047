"""What both stages' LightningModules share: AdamW (+ optional cosine schedule) and pairint's extras
(threshold, baselines, resolved config, cost) stored inside the checkpoint."""

from __future__ import annotations

import lightning as L
import torch
from torch import nn

from pairint.models.components.registry import network_config
from pairint.models.predictors import CheckpointExtras


class PairintModule(CheckpointExtras, L.LightningModule):
    """Subclasses call ``save_hyperparameters()`` with lr, weight_decay, scheduler and max_epochs, and take
    their inference methods from a mixin of pairint.models.predictors (listed first)."""


    def __init__(self):
        super().__init__()
        self.extra: dict = {}

    def _adopt_network(self, net: nn.Module, legacy_net_args: dict) -> None:
        """Hold ``net`` and record its build config as ``hparams.net`` (rebuilt from it on load, registered
        networks only) in place of the old per-network keyword arguments. Call after save_hyperparameters."""
        for key in legacy_net_args:
            self.hparams.pop(key, None)
        self.hparams["net"] = network_config(net)
        self.net = net

    def configure_optimizers(self):
        opt = torch.optim.AdamW(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        if self.hparams.scheduler == "cosine":
            sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, self.hparams.max_epochs), eta_min=1e-6)
            return {"optimizer": opt, "lr_scheduler": sched}
        if self.hparams.scheduler != "none":
            raise ValueError(f"optim.scheduler={self.hparams.scheduler!r}: expected none or cosine")
        return opt

    def on_save_checkpoint(self, checkpoint):
        checkpoint["pairint"] = self.stored_extras()

    def on_load_checkpoint(self, checkpoint):
        self.adopt_extras(checkpoint.get("pairint"))
