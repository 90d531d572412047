"""Untrained but well-formed Stage 1 / Stage 2 checkpoints, written in seconds (no training): what the runtime
tests need to drive Pipeline and `pairint infer`, and the base the hostile checkpoint cases start from."""

from __future__ import annotations

from pathlib import Path

import torch

from pairint.config import load_config, resolved
from pairint.features.pair_features import Stage1Featurizer, Stage2Featurizer
from pairint.models.base_module import PairintModule
from pairint.models.predictors import CHECKPOINT_FORMAT
from pairint.models.stage1_module import Stage1Module
from pairint.models.stage2_module import Stage2Module


def _save(model: PairintModule, extra: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    ckpt = {"state_dict": model.state_dict(), "hyper_parameters": dict(model.hparams), "epoch": 0,
            "pairint": {**extra, "kind": model.KIND, "format": CHECKPOINT_FORMAT}}
    torch.save(ckpt, path)
    return path


def write_stage1(path: Path, overrides: list[str] | None = None, feature_names: list[str] | None = None) -> Path:
    cfg = load_config("stage1", ["data=demo", *(overrides or [])])
    names = Stage1Featurizer(cfg.features, cfg.get("motion_features")).names
    names = names if feature_names is None else feature_names
    torch.manual_seed(0)
    model = Stage1Module(in_dim=len(names), feature_names=names)
    extra = {"config": resolved(cfg), "feature_names": names, "threshold": 0.5,
             "temporal": {"window_s": 0.0, "thresholds": {0.0: 0.5}}}
    return _save(model, extra, path)


def write_stage2(path: Path, overrides: list[str] | None = None) -> Path:
    cfg = load_config("stage2", ["data=demo", "backbone=none", *(overrides or [])])
    names = Stage2Featurizer(cfg.features, cfg.flow).names
    torch.manual_seed(0)
    model = Stage2Module(spatial_dim=len(names), feature_names=names)
    return _save(model, {"config": resolved(cfg), "feature_names": names}, path)
