"""Stage 2 end to end: cached geometric-motion (+ appearance) pair tables -> Stage2Module training with
MLflow -> accuracy, MPCA, macro F1, FLOPs, and group activity over Stage 1's predicted groups."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from sklearn.metrics import ConfusionMatrixDisplay
from torch.utils.flop_counter import FlopCounterMode

from pairint.config import load_config, resolved, save_config
from pairint.data.pair_table import PairTable
from pairint.data.schema import INTERACTION_TYPES
from pairint.features.appearance import backbone_flops, build_backbone
from pairint.features.tables import has_backbone, resolve_motion, stage1_table, stage2_table
from pairint.io import atomic_write_json
from pairint.models.checkpoints import load_stage1, load_stage2
from pairint.data.grouping import connected_groups, majority_type, stored_grouping
from pairint.models.components import build_network
from pairint.models.losses import balanced_class_weights
from pairint.models.predictors import Stage2Inference
from pairint.models.stage2_module import Stage2Module, classification_metrics
from pairint.models.temporal_smoothing import causal_pair_smoothing, centered_pair_smoothing, offline_window_s
from pairint.tasks.metrics import GroupEvaluator, matched_groups
from pairint.tasks.stage1 import decision_probabilities, stage1_probabilities, use_trained_features
from pairint.training.datamodules import PairTableDataModule, mix_weights
from pairint.training.mlflow_logging import log_artifacts, log_metrics, mlflow_logger
from pairint.training.trainer import build_module, fit_best, flat_metrics, save_final_checkpoint

matplotlib.use("Agg")  # plots are written to files, never shown


log = logging.getLogger(__name__)


def typed(table: PairTable) -> PairTable:
    """Rows Stage 2 learns from: interacting pairs with one of the three types."""
    return table.subset(table.type >= 0)


def table_tensors(table: PairTable) -> tuple[torch.Tensor, ...]:
    spatial = torch.as_tensor(table.x, dtype=torch.float32)
    if "pa" in table.extras:
        app, flip = table.persons["app"], table.persons["app_flip"]
        pa, pb = table.extras["pa"].astype(np.int64), table.extras["pb"].astype(np.int64)
        return (spatial, torch.as_tensor(app[pa]), torch.as_tensor(app[pb]),
                torch.as_tensor(flip[pa]), torch.as_tensor(flip[pb]))
    empty = torch.zeros(len(table), 0)
    return spatial, empty, empty, empty, empty


# ---------------------------------------------------------------------------------------------- train
def train_stage2(cfg: DictConfig, tables=None, callbacks=None, parent_run_id: str | None = None) -> dict:
    """Train, keep the best checkpoint by val macro F1, score it on val. ``tables(split) -> PairTable``
    replaces the cached per-split tables (cross-validation passes subsets of one table); ``callbacks``: live
    Lightning callbacks added to the configured ones; ``parent_run_id``: the MLflow parent run."""
    resolve_motion(cfg)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(int(cfg.seed), workers=True)
    backbone = None
    if has_backbone(cfg):
        backbone = build_backbone(cfg.backbone)
    table_fn = tables or (lambda split: stage2_table(cfg, split, backbone))
    dm = PairTableDataModule(lambda split: typed(table_fn(split)), table_tensors,
                             lambda t: t.type, batch_size=int(cfg.fit.batch_size),
                             weighted_sampling=bool(cfg.sampler.weighted), seed=int(cfg.seed),
                             dataset_weights=mix_weights(cfg, stage=2))
    dm.setup()
    train, val = dm.table("train"), dm.table("val")
    if len(train) == 0 or len(val) == 0:
        raise ValueError(f"data={cfg.data.name}: Stage 2 needs typed interacting pairs in train and val "
                         f"(train {len(train)}, val {len(val)})")
    val_types = np.unique(val.type)
    if len(val_types) < 2 <= len(np.unique(train.type)):  # a leave-one-clip-out fold may hold one: said, not refused
        log.warning("data=%s: the val split holds %s pairs only (%d): the best epoch is chosen by one class's F1, "
                    "not by telling the types apart", cfg.data.name, INTERACTION_TYPES[int(val_types[0])], len(val))
    n_classes = len(INTERACTION_TYPES)
    weights = (balanced_class_weights(train.type, n_classes, bool(cfg.sampler.weighted)).tolist()
               if cfg.loss.class_weights == "balanced" else None)
    person_dim = int(train.persons["app"].shape[1]) if "app" in train.persons else 0
    if person_dim:
        net = build_network(cfg.model.relation_net, "model.relation_net", person_dim=person_dim,
                            spatial_dim=train.x.shape[1])
    else:
        net = build_network(cfg.model.net, "model.net", in_dim=train.x.shape[1])
    model = build_module(cfg.model, Stage2Module, net, class_weights=weights, feature_names=train.feature_names,
                         trained_classes=sorted(int(c) for c in np.unique(train.type)))
    if train.x.shape[1]:
        model.set_standardisation(torch.as_tensor(train.x.mean(0)), torch.as_tensor(train.x.std(0)))
    tags = {"stage": 2, "data": cfg.data.name, "backbone": cfg.backbone.name, "features": cfg.features.set,
            "motion": cfg.features.motion, "seed": cfg.seed}
    if backbone is not None:
        tags["weights"] = backbone.weights_source
        if backbone.weights_source == "random":
            tags["random_weights"] = "true"  # not a pretrained result: say so wherever the run is shown
    logger = mlflow_logger(cfg, cfg.mlflow.run_name or f"stage2-{cfg.data.name}-{cfg.backbone.name}-{cfg.features.set}",
                           tags=tags, parent_run_id=parent_run_id)
    trainer, best = fit_best(cfg, out, model, dm, logger, monitor="val/macro_f1", callbacks=callbacks)
    final = out / "best.ckpt"
    if best is None:  # DDP: rank 0 alone writes files and logs; the others join its checkpoint write
        save_final_checkpoint(trainer, None, final)
        return {}
    best.extra = {"config": resolved(cfg), "feature_names": train.feature_names, "epoch": best.extra.get("epoch"),
                  "cost": model_cost(best, backbone), "weights_source": getattr(backbone, "weights_source", None)}
    save_final_checkpoint(trainer, best, final)
    save_config(cfg, out / "config.yaml")
    metrics = classification_report(best, val)
    # best_epoch counts from 1, as the per-epoch lines do (best.extra["epoch"] is Lightning's 0-based index)
    metrics.update(split="val", world_size=trainer.world_size, best_epoch=int(best.extra["epoch"]) + 1,
                   **best.extra["cost"])
    if cfg.get("stage1_checkpoint"):
        metrics["group_activity"] = group_activity(cfg, best, "val", backbone)
    plots = [confusion_plot(np.asarray(metrics["confusion_matrix"]), out / "confusion_matrix.png")]
    atomic_write_json(out / "metrics.json", metrics)
    if logger is not None:
        log_metrics(logger, flat_metrics({k: v for k, v in metrics.items() if k != "confusion_matrix"}), prefix="best_val/")
        log_artifacts(logger, [final, out / "config.yaml", out / "metrics.json", *plots])
        metrics["mlflow_run_id"] = logger.run_id
        atomic_write_json(out / "metrics.json", metrics)
    return metrics


# ------------------------------------------------------------------------------------------- metrics
def stage2_probabilities(model: Stage2Inference, table: PairTable) -> np.ndarray:
    spatial, a, b, _, _ = table_tensors(table)
    out = []
    for i in range(0, len(table), 8192):
        s = slice(i, i + 8192)
        out.append(model.predict_proba(spatial[s], a[s], b[s]).numpy())
    return np.concatenate(out) if out else np.zeros((0, model.hparams.n_classes), np.float32)


def smoothed_type_probabilities(table: PairTable, prob: np.ndarray, window_s: float,
                                centered: bool = False) -> np.ndarray:
    """Each class probability averaged over the pair's last ``window_s`` seconds (causal): walking or
    standing is a property of a stretch of time, not of one frame. ``centered`` (offline, recorded video
    only: ``temporal.centered=true``): over ``window_s / 2`` seconds on either side, future frames included."""
    if window_s <= 0 or len(prob) == 0:
        return prob
    smooth = centered_pair_smoothing if centered else causal_pair_smoothing
    return smooth(table.scene, table.extras["time"], table.track_a, table.track_b, prob, window_s)  # every class at once


def classification_report(model: Stage2Inference, table: PairTable, window_s: float | None = None,
                          centered: bool | None = None) -> dict:
    """accuracy, MPCA, macro F1 (torchmetrics), per-class precision / recall / F1 and the confusion matrix,
    with type probabilities smoothed over the model's temporal window; the per-frame scores beside them."""
    temporal = model.extra.get("config", {}).get("temporal", {})
    if window_s is None:
        window_s = float(temporal.get("window_s", 0.0))
    if centered is None:
        centered = bool(temporal.get("centered", False))
    prob = stage2_probabilities(model, table)
    m = type_scores(smoothed_type_probabilities(table, prob, window_s, centered), table.type, model.hparams.n_classes)
    m["window_s"], m["centered"] = window_s, centered
    if window_s > 0:
        m["per_frame"] = type_scores(prob, table.type, model.hparams.n_classes)
    offline_s = offline_window_s(temporal)
    if offline_s > 0:  # recorded video: a centred window (future frames), beside the causal scores
        m["offline_centered"] = type_scores(smoothed_type_probabilities(table, prob, offline_s, centered=True),
                                            table.type, model.hparams.n_classes)
        m["offline_centered"]["window_s"] = offline_s
    return m


def type_scores(prob: np.ndarray, target: np.ndarray, n: int) -> dict:
    from torchmetrics.functional.classification import (  # noqa: PLC0415
        multiclass_confusion_matrix, multiclass_f1_score, multiclass_precision, multiclass_recall)

    pred = torch.as_tensor(prob.argmax(1) if len(prob) else np.zeros(0, np.int64))
    y = torch.as_tensor(target, dtype=torch.long)
    m = {k: float(v) for k, v in classification_metrics(n)(pred, y).items()}
    per = {
        "precision": multiclass_precision(pred, y, n, average=None).tolist(),
        "recall": multiclass_recall(pred, y, n, average=None).tolist(),
        "f1": multiclass_f1_score(pred, y, n, average=None).tolist(),
    }
    m["per_class"] = {name: {k: per[k][i] for k in per} | {"support": int((y == i).sum())}
                      for i, name in enumerate(INTERACTION_TYPES)}
    m["confusion_matrix"] = multiclass_confusion_matrix(pred, y, n).tolist()
    m["n_pairs"] = int(len(target))
    return m


def model_cost(model: Stage2Inference, backbone) -> dict:
    """Trainable parameters and FLOPs per pair (torch.utils.flop_counter: a multiply-add counts 2), backbone
    included (two crops per pair)."""
    model.eval()
    spatial = torch.zeros(1, model.spatial_dim)
    app = torch.zeros(1, model.person_dim)
    with FlopCounterMode(display=False) as fc:
        model(spatial, app, app)
    head = int(fc.get_total_flops())
    bb = 0
    if backbone is not None:
        bb = int(backbone_flops(backbone))
    return {"params": int(sum(p.numel() for p in model.parameters())),
            "backbone_params": int(sum(p.numel() for p in backbone.parameters())) if backbone is not None else 0,
            "flops_head": head, "flops_backbone_per_crop": bb, "flops_per_pair": head + 2 * bb}


def confusion_plot(cm: np.ndarray, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(4.2, 4))
    ConfusionMatrixDisplay(cm, display_labels=list(INTERACTION_TYPES)).plot(ax=ax, colorbar=False)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def group_activity(cfg: DictConfig, model: Stage2Inference, split: str, backbone=None) -> dict:
    """Group activity by majority vote of Stage 2 pair types, over the groups PREDICTED by Stage 1 (end to
    end; a true group counts as right only if a predicted group matches it at IoU >= 0.5 and gets its type)
    and over the true groups (Stage 2 alone)."""
    s1 = load_stage1(cfg.stage1_checkpoint, key="stage1_checkpoint")
    s1_cfg = load_config("stage1", [])
    s1_cfg.data, s1_cfg.cache = cfg.data, cfg.cache
    use_trained_features(s1_cfg, s1)
    t1 = stage1_table(s1_cfg, split)
    # decided as the Stage 1 model decides: over its window, grouped as its threshold was chosen
    temporal = s1.extra.get("temporal") or {}
    p1 = decision_probabilities(t1, stage1_probabilities(s1, t1), float(temporal.get("window_s", 0.0)),
                                grouping=stored_grouping(temporal, "stage1_checkpoint: its grouping"))
    t2 = stage2_table(cfg, split, backbone)
    # typed as the model types, over its window (the pipeline votes with the same smoothed types)
    temporal2 = model.extra.get("config", {}).get("temporal", {})
    prob2 = (smoothed_type_probabilities(t2, stage2_probabilities(model, t2), float(temporal2.get("window_s", 0.0)),
                                         bool(temporal2.get("centered", False)))
             if len(t2) else np.zeros((0, int(model.hparams.n_classes))))
    pred2 = prob2.argmax(1)
    key1 = {(t1.scene_names[s], f, a, b): i for i, (s, f, a, b) in
            enumerate(zip(t1.scene.tolist(), t1.frame.tolist(), t1.track_a.tolist(), t1.track_b.tolist()))}
    rows1 = np.array([key1.get((t2.scene_names[s], f, a, b), -1) for s, f, a, b in
                      zip(t2.scene.tolist(), t2.frame.tolist(), t2.track_a.tolist(), t2.track_b.tolist())])
    if (rows1 < 0).any():
        raise ValueError("Stage 1 and Stage 2 tables disagree on the pairs of a frame; rebuild the caches")
    edge = p1[rows1] >= s1.threshold
    e2e_right = gt_right = n_true = 0
    for idx, persons, true in GroupEvaluator(t2.frame_keys(), t2.track_a, t2.track_b, t2.interacting).frames:
        ta, tb = t2.track_a[idx], t2.track_b[idx]
        pos = t2.interacting[idx] == 1
        true_groups = [g for g in true if len(g) >= 2]
        pred_groups = [g for g in connected_groups(persons, zip(ta[edge[idx]].tolist(), tb[edge[idx]].tolist())) if len(g) >= 2]

        def vote(group, mask, ta=ta, tb=tb, idx=idx):
            inside = np.array([a in group and b in group for a, b in zip(ta.tolist(), tb.tolist())]) & mask
            return majority_type(pred2[idx][inside].tolist(), prob2[idx][inside])  # ties as the Pipeline breaks them

        pred_types = [vote(g, edge[idx]) for g in pred_groups]
        for g in true_groups:
            inside = np.array([a in g and b in g for a, b in zip(ta.tolist(), tb.tolist())])
            true_type = majority_type(t2.type[idx][inside & (t2.type[idx] >= 0)].tolist())
            if true_type is None:
                continue
            n_true += 1
            gt_right += int(vote(g, pos) == true_type)
            best = [k for k, pg in enumerate(pred_groups) if matched_groups([pg], [g]) == 1]
            e2e_right += int(any(pred_types[k] == true_type for k in best))
    return {"accuracy_predicted_groups": e2e_right / max(n_true, 1),
            "accuracy_true_groups": gt_right / max(n_true, 1), "n_groups": n_true,
            "stage1_threshold": s1.threshold}


# ------------------------------------------------------------------------------------------- evaluate
def evaluate_stage2(cfg: DictConfig) -> dict:
    if not cfg.checkpoint:
        raise ValueError("pairint evaluate stage2 needs checkpoint=PATH/best.ckpt")
    model = load_stage2(cfg.checkpoint)
    trained = OmegaConf.create(model.extra.get("config", {}))
    for key in ("features", "flow", "backbone"):  # computed exactly as at training time
        if key in trained:
            cfg[key] = trained[key]
    if not cfg.get("stage1_checkpoint") and trained.get("stage1_checkpoint"):
        cfg.stage1_checkpoint = trained.stage1_checkpoint
    backbone = None
    if has_backbone(cfg):
        backbone = build_backbone(cfg.backbone)
    split = str(cfg.data.get("split") or "test")
    table = typed(stage2_table(cfg, split, backbone))
    if not len(table):
        raise ValueError(f"data.split={split}: no typed interacting pair to score in data={cfg.data.name} "
                         f"(root {cfg.data.get('root')}); pick a split whose scenes have typed pairs")
    stored = bool((model.extra.get("config", {}).get("temporal") or {}).get("centered", False))
    asked = bool((cfg.get("temporal") or {}).get("centered", False))
    if asked and not stored:  # the window is the checkpoint's, so is its placement (as training and transfer score it)
        log.warning("temporal.centered=true is a training setting: evaluate averages over the checkpoint's causal "
                    "window; its offline_centered scores are the centred ones")
    metrics = classification_report(model, table)
    metrics.update(split=split, data=str(cfg.data.name), checkpoint=str(cfg.checkpoint), **model.extra.get("cost", {}))
    if cfg.get("stage1_checkpoint"):
        metrics["group_activity"] = group_activity(cfg, model, split, backbone)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    confusion_plot(np.asarray(metrics["confusion_matrix"]), out / "confusion_matrix.png")
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
