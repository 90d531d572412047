"""The two stages as a robot runs them: plain ``nn.Module`` predictors rebuilt from a checkpoint (the network,
its calibration and threshold, the training config), with no Lightning or torchmetrics, which only training
needs. The LightningModules (stage1_module, stage2_module) take their inference methods from the same mixins,
so a model being trained and the same model loaded for the runtime compute the same numbers."""

from __future__ import annotations

import numpy as np
import torch
from scipy.special import expit
from torch import nn

from pairint.data.schema import INTERACTION_TYPES
from pairint.models.calibration import Calibration
from pairint.models.components.registry import network_config
from pairint.models.components.relation_net import GeometricMotionMLP, RelationNet
from pairint.models.components.reweight_mlp import Stage1Net

CHECKPOINT_FORMAT = 1  # pairint's checkpoint format version, recorded in every checkpoint and checked on load
# state-dict entries that only training holds (the focal loss's class weights): a predictor has no loss
TRAINING_ONLY_STATE = ("loss.",)


class Hyperparameters(dict):
    """A checkpoint's hyper-parameters, readable as attributes (``hparams.n_classes``) as Lightning's are."""

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


class CheckpointExtras:
    """pairint's entries of a checkpoint (``checkpoint["pairint"]``: threshold, calibration, the resolved config,
    baselines, ...) held as ``self.extra``; ``kind`` and ``format`` are the file's, not the model's."""

    KIND = ""  # "stage1" / "stage2": recorded in every checkpoint and checked on load

    def adopt_extras(self, stored: dict | None) -> None:
        self.extra = {k: v for k, v in (stored or {}).items() if k not in ("kind", "format")}

    def stored_extras(self) -> dict:
        """What :meth:`adopt_extras` reads back: ``checkpoint["pairint"]`` as every checkpoint file holds it."""
        return {**self.extra, "kind": self.KIND, "format": CHECKPOINT_FORMAT}

    def checkpoint(self) -> dict:
        """This model as a checkpoint dict (weights, hyper-parameters, pairint's entries) that
        pairint.models.checkpoints loads back."""
        return {"state_dict": self.state_dict(), "hyper_parameters": dict(self.hparams), "pairint": self.stored_extras()}


# ------------------------------------------------------------------------------------------------ stage 1
def legacy_stage1_net(in_dim: int = 7, hidden_dims=(32, 16), dropout: float = 0.1) -> nn.Module:
    """The network of a checkpoint written before networks were injected (hparams in_dim / hidden_dims /
    dropout, no ``net``)."""
    return Stage1Net(int(in_dim), tuple(hidden_dims), float(dropout))


STAGE1_LEGACY_NET_ARGS = ("in_dim", "hidden_dims", "dropout")


class Stage1Inference(CheckpointExtras):
    """Stage 1's inference over ``self.net`` (pair features (B, D) -> logits (B, 2)) and ``self.calibration``."""

    KIND = "stage1"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    @torch.inference_mode()
    def raw_proba(self, x) -> np.ndarray:
        """The network's own P(together), before calibration: the float64 sigmoid of its log-odds, the numbers the
        Pipeline calibrates (a float32 softmax rounds P near 1 to other values, or to 1)."""
        self.eval()
        return expit(self.together_logits(x))

    def together_logits(self, x) -> np.ndarray:
        """(B,) float64 log-odds of P(together) (the two logits' difference: softmax of two is its sigmoid),
        before calibration. The module must be in eval mode (predict_proba puts it there)."""
        with torch.inference_mode():
            logits = self.net(torch.as_tensor(np.ascontiguousarray(x, dtype=np.float32))).numpy()
        return logits[:, 1].astype(np.float64) - logits[:, 0]

    def predict_proba(self, x) -> np.ndarray:
        """Calibrated P(together) of each row of pair features (the probability the threshold applies to)."""
        self.eval()
        return self.calibration.from_logits(self.together_logits(x))

    def adopt_extras(self, stored: dict | None) -> None:
        super().adopt_extras(stored)
        # chosen after training (on val, or out of fold); the threshold applies to calibrated probabilities
        self.threshold = float(self.extra.pop("threshold", 0.5))
        if not 0.0 <= self.threshold <= 1.0:  # (NaN too) a threshold no probability could meet, or every one
            raise ValueError(f"threshold={self.threshold}: must be a probability in [0, 1]")
        self.calibration = Calibration.from_dict(self.extra.pop("calibration", None))

    def stored_extras(self) -> dict:
        return {**super().stored_extras(), "threshold": self.threshold, "calibration": self.calibration.to_dict()}


class Stage1Predictor(Stage1Inference, nn.Module):
    """A Stage 1 model for inference: its network, calibration, threshold and extras, as loaded by
    :func:`pairint.models.checkpoints.load_stage1`."""

    def __init__(self, net: nn.Module, hparams: dict | None = None, extras: dict | None = None):
        nn.Module.__init__(self)
        self.net = net
        self.hparams = Hyperparameters({**(hparams or {}), "net": network_config(net)})
        self.adopt_extras(extras)

    @staticmethod
    def network_from_legacy(hparams: dict) -> nn.Module:
        """The network of a file without a ``net`` config, its arguments taken out of ``hparams``."""
        return legacy_stage1_net(**{k: hparams.pop(k) for k in STAGE1_LEGACY_NET_ARGS if k in hparams})


# ------------------------------------------------------------------------------------------------ stage 2
def legacy_stage2_net(spatial_dim: int, person_dim: int = 0, hidden_dims=(512, 256, 128),
                      mlp_hidden_dims=(256, 128), dropout: float = 0.3,
                      n_classes: int = len(INTERACTION_TYPES)) -> nn.Module:
    """The network of a checkpoint written before networks were injected (hparams spatial_dim / person_dim /
    hidden_dims / mlp_hidden_dims / dropout, no ``net``): the relation network with a backbone, else the MLP."""
    if int(person_dim) > 0:
        return RelationNet(int(person_dim), int(spatial_dim), tuple(hidden_dims), int(n_classes), float(dropout))
    return GeometricMotionMLP(int(spatial_dim), tuple(mlp_hidden_dims), int(n_classes), float(dropout))


STAGE2_LEGACY_NET_ARGS = ("spatial_dim", "person_dim", "hidden_dims", "mlp_hidden_dims", "dropout")


def upgraded_stage2_state(state: dict) -> dict:
    """``state`` with older relation-net files' standardisation (kept in the module then) moved into the net."""
    for name in ("mean", "std"):
        if name in state and f"net.{name}" not in state:
            state[f"net.{name}"] = state.pop(name)
    return state


def class_mask(n_classes: int, trained_classes) -> torch.Tensor:
    """True for the classes seen in training: a class with no training example is never predicted (CAVIAR
    has no sitting)."""
    mask = torch.zeros(n_classes, dtype=torch.bool)
    mask[list(trained_classes)] = True
    return mask


class Stage2Inference(CheckpointExtras):
    """Stage 2's inference over ``self.net`` (``net(spatial, app_a, app_b) -> logits``) and, when the model
    was trained on fewer classes than it has, ``self.class_mask``."""

    KIND = "stage2"

    @property
    def spatial_dim(self) -> int:
        return int(self.net.spatial_dim)

    @property
    def person_dim(self) -> int:
        return int(self.net.person_dim)

    def forward(self, spatial, app_a=None, app_b=None):
        if app_a is None:
            app_a = app_b = spatial.new_zeros(spatial.shape[0], 0)
        logits = self.net(spatial, app_a, app_b)
        if hasattr(self, "class_mask"):  # finite, so the focal loss's one-hot products stay 0, not NaN; within
            # the logits' own range (float16 under 16-mixed precision ends at -65504)
            logits = logits.masked_fill(~self.class_mask, max(-1e9, torch.finfo(logits.dtype).min / 2))
        return logits

    @torch.inference_mode()
    def predict_proba(self, spatial, app_a=None, app_b=None) -> torch.Tensor:
        self.eval()
        return torch.softmax(self(spatial, app_a, app_b), -1)


class Stage2Predictor(Stage2Inference, nn.Module):
    """A Stage 2 model for inference: its network, class mask and extras, as loaded by
    :func:`pairint.models.checkpoints.load_stage2`."""

    def __init__(self, net: nn.Module, hparams: dict | None = None, extras: dict | None = None):
        nn.Module.__init__(self)
        hparams = dict(hparams or {})
        n_classes = int(hparams.setdefault("n_classes", int(net.n_classes)))
        if int(net.n_classes) != n_classes:
            raise ValueError(f"the network has {net.n_classes} classes, the model {n_classes}")
        self.net = net
        self.hparams = Hyperparameters({**hparams, "net": network_config(net)})
        if hparams.get("trained_classes") is not None:
            self.register_buffer("class_mask", class_mask(n_classes, hparams["trained_classes"]))
        self.adopt_extras(extras)

    @staticmethod
    def network_from_legacy(hparams: dict) -> nn.Module:
        """The network of a file without a ``net`` config, its arguments taken out of ``hparams``."""
        args = {k: hparams.pop(k) for k in STAGE2_LEGACY_NET_ARGS if k in hparams}
        return legacy_stage2_net(n_classes=int(hparams.get("n_classes", len(INTERACTION_TYPES))), **args)


PREDICTORS: dict[str, type[nn.Module]] = {"stage1": Stage1Predictor, "stage2": Stage2Predictor}
