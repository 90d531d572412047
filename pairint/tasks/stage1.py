"""Stage 1 end to end: cached 7-D pair tables -> Stage1Module training with MLflow -> threshold chosen on val
for membership accuracy -> groups, metrics and baselines."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import ConfusionMatrixDisplay, PrecisionRecallDisplay

from pairint.config import resolved, save_config
from pairint.data.grouping import check_grouping, grouping_probabilities, stored_grouping
from pairint.data.pair_table import PairTable
from pairint.data.readers import STAGE1_TRAIN_SPLIT
from pairint.features.geometry import STAGE1_FEATURE_NAMES
from pairint.features.tables import stage1_table
from pairint.io import atomic_write_json
from pairint.progress import status
from pairint.models.checkpoints import load_stage1, stage1_cost
from pairint.models.components import build_network
from pairint.models.losses import balanced_class_weights
from pairint.models.predictors import Stage1Inference
from pairint.models.stage1_module import Stage1Module
from pairint.models.temporal_smoothing import causal_pair_smoothing, centered_pair_smoothing, offline_window_s
from pairint.tasks.calibration import cross_fitted, fit_calibration
from pairint.tasks.metrics import GroupEvaluator, best_threshold, expected_calibration_error, pair_scores
from pairint.training.datamodules import Stage1DataModule, mix_weights
from pairint.training.mlflow_logging import log_artifacts, log_metrics, mlflow_logger
from pairint.training.trainer import build_module, fit_best, flat_metrics, save_final_checkpoint

matplotlib.use("Agg")  # plots are written to files, never shown


log = logging.getLogger(__name__)


# -------------------------------------------------------------------------------------------- baselines
# the column the distance baseline thresholds: the first of these a table has (a box cue before metres, which
# are constant where a camera's boxes fail the ground-plane check)
DISTANCE_FEATURES = ("center_dist_norm", "log_center_dist_over_height", "ground_distance_m")
# baselines fitted before the columns were named read the paper's distance column (and its 7 columns, the
# first of every table then: the logistic regression takes as many columns as it has coefficients)
LEGACY_DISTANCE_COLUMN = STAGE1_FEATURE_NAMES.index("center_dist_norm")


def closeness(distance: np.ndarray) -> np.ndarray:
    """A score in (0, 1) falling with the distance, so that one ">= threshold" rule serves every predictor;
    a logistic of minus the distance, since a log-distance cue is negative for people closer than a box."""
    return 1.0 / (1.0 + np.exp(np.clip(np.asarray(distance, dtype=np.float64), -50.0, 50.0)))


def distance_column(feature_names: list[str]) -> int | None:
    """Index of the column the distance baseline thresholds, or None where the feature set has no distance."""
    return next((feature_names.index(n) for n in DISTANCE_FEATURES if n in feature_names), None)


def standardised_logistic(x: np.ndarray, y: np.ndarray, max_iter: int) -> tuple[np.ndarray, np.ndarray, LogisticRegression]:
    """(mean, std, model): a class-balanced logistic regression on features standardised by their training
    statistics, the linear reference every Stage 1 model is scored beside."""
    mean, std = x.mean(0), x.std(0) + 1e-6
    return mean, std, LogisticRegression(max_iter=max_iter, class_weight="balanced").fit((x - mean) / std, y)


class Baselines:
    """Classical references scored in the same evaluation: all singletons, a distance threshold (the feature
    set's distance column, tuned on val) and a logistic regression on the model's own columns (trained on
    train, threshold on val)."""

    def __init__(self, state: dict):
        self.state = state

    @classmethod
    def fit(cls, train: PairTable, val: PairTable, val_eval: GroupEvaluator, cfg: DictConfig) -> Baselines:
        column = distance_column(list(train.feature_names))
        state: dict = {"distance_column": column, "distance_threshold": None}
        if column is not None:
            d_val = val.x[:, column]
            pos = d_val[val.interacting == 1]
            qs = np.linspace(0.02, 0.999, int(cfg.baselines.distance_candidates))
            cand = np.unique(np.quantile(pos, qs)) if len(pos) else np.array([np.median(d_val)])
            cand_scores = closeness(cand)
            t_score, _ = best_threshold(val_eval, closeness(d_val), val.interacting, cand_scores,
                                        cfg.threshold.objective)
            state["distance_threshold"] = float(cand[np.argmin(np.abs(cand_scores - t_score))])
        mean, std, lr = standardised_logistic(train.x, train.interacting, max_iter=2000)
        state["logreg"] = {"coef": lr.coef_[0].tolist(), "intercept": float(lr.intercept_[0]),
                           "mean": mean.tolist(), "std": std.tolist()}
        state["logreg"]["grouping"] = configured_grouping(cfg)  # grouped as the model is, for a fair comparison
        fitted = cls(state)
        p_val = fitted.logreg_grouped(val, fitted.logreg_proba(val.x))
        state["logreg"]["threshold"], _ = best_threshold(val_eval, p_val, val.interacting, cfg.threshold.grid,
                                                         cfg.threshold.objective)
        return cls(state)

    def logreg_proba(self, x: np.ndarray) -> np.ndarray:
        s = self.state["logreg"]
        x = x[:, :len(s["coef"])]
        z = ((x - np.asarray(s["mean"])) / np.asarray(s["std"])) @ np.asarray(s["coef"]) + s["intercept"]
        return 1.0 / (1.0 + np.exp(-z))

    def logreg_grouped(self, table: PairTable, proba: np.ndarray) -> np.ndarray:
        """The logistic regression's per-frame probabilities ``proba`` of ``table``, grouped as the model it was
        fitted beside."""
        return grouped(table, proba, stored_grouping(self.state["logreg"]))

    def scores(self, table: PairTable, ev: GroupEvaluator) -> dict[str, dict]:
        y = table.interacting
        zero = np.zeros(len(table), dtype=bool)
        out = {"singletons": {**pair_scores(zero.astype(float), y, 0.5), **ev.scores(zero), "threshold": None}}
        out["singletons"]["pair_ap"] = float("nan")
        column = self.state.get("distance_column", LEGACY_DISTANCE_COLUMN)
        if column is not None:
            d = table.x[:, column]
            t = self.state["distance_threshold"]
            # a distance rule with connected components, whatever the model's grouping: the classical reference
            out["distance"] = {**pair_scores((d <= t).astype(float), y, 0.5), **ev.scores(d <= t), "threshold": t,
                               "feature": table.feature_names[column]}
            out["distance"]["pair_ap"] = pair_scores(closeness(d), y, 0.5)["pair_ap"] if y.any() else float("nan")
        proba = self.logreg_proba(table.x)
        decided = self.logreg_grouped(table, proba) >= self.state["logreg"]["threshold"]
        out["logistic_regression"] = {**pair_scores(decided.astype(np.float64), y, 0.5, ranking=proba),
                                      **ev.scores(decided), "threshold": self.state["logreg"]["threshold"]}
        return out


# ---------------------------------------------------------------------------------------------- train
def stage1_probabilities(model: Stage1Inference, table: PairTable) -> np.ndarray:
    return model.predict_proba(table.x)


def smoothed(table: PairTable, prob: np.ndarray, window_s: float, centered: bool = False) -> np.ndarray:
    """A pair's probability averaged over its last ``window_s`` seconds (causal, as a robot sees it), or over
    ``window_s / 2`` on either side (``centered``: recorded video only, future frames used)."""
    smooth = centered_pair_smoothing if centered else causal_pair_smoothing
    return smooth(table.scene, table.extras["time"], table.track_a, table.track_b, prob, window_s)


def grouped(table: PairTable, prob: np.ndarray, grouping: str) -> np.ndarray:
    """``prob`` as the threshold sees it: with ``grouping: average`` each frame's average linkage
    (:func:`pairint.data.grouping.grouping_probabilities`: a pair at or above the threshold is then a pair in
    one group); with ``components`` unchanged."""
    return grouping_probabilities(table.frame_keys(), table.track_a, table.track_b, prob, grouping)


def decision_probabilities(table: PairTable, prob: np.ndarray, window_s: float, centered: bool = False,
                           grouping: str = "components") -> np.ndarray:
    """What the threshold is applied to: :func:`smoothed`, then :func:`grouped`."""
    return grouped(table, smoothed(table, prob, window_s, centered), grouping)


def use_trained_features(cfg: DictConfig, model: Stage1Inference) -> DictConfig:
    """``cfg`` with the feature sections the Stage 1 ``model`` was trained with (a checkpoint's features are
    computed as at training time, whatever the defaults say now)."""
    trained = OmegaConf.create(model.extra.get("config", {}))
    for key in ("features", "motion_features"):
        if key in trained:
            cfg[key] = trained[key]
    return cfg


def configured_grouping(cfg: DictConfig) -> str:
    return check_grouping(str(cfg.get("grouping") or "components"))


def window_threshold(model_prob: np.ndarray, table: PairTable, ev: GroupEvaluator, cfg: DictConfig,
                     window_s: float, centered: bool = False) -> float:
    """The threshold chosen on ``table`` for the probabilities smoothed over one window (and grouped as
    ``grouping`` says)."""
    return best_threshold(ev, decision_probabilities(table, model_prob, window_s, centered, configured_grouping(cfg)),
                          table.interacting, cfg.threshold.grid, cfg.threshold.objective)[0]


def temporal_thresholds(model_prob: np.ndarray, table: PairTable, ev: GroupEvaluator, cfg: DictConfig) -> dict:
    """Threshold chosen on val for each temporal window (seconds; 0 = per frame)."""
    windows = sorted({0.0, float(cfg.temporal.window_s), *[float(w) for w in cfg.temporal.report_windows_s]})
    return {w: window_threshold(model_prob, table, ev, cfg, w) for w in windows}


def offline_scores(table: PairTable, prob: np.ndarray, ev: GroupEvaluator, window_s: float, threshold: float,
                   grouping: str = "components") -> dict:
    """Scores of the probabilities smoothed over a centred window (recorded video): beside the causal ones."""
    ps = smoothed(table, prob, window_s, centered=True)
    decided = grouped(table, ps, grouping) >= threshold
    return {**pair_scores(decided.astype(np.float64), table.interacting, 0.5, ranking=ps), **ev.scores(decided),
            **ev.correctness(decided),
            "threshold": threshold, "window_s": window_s, "centered": True}


def train_stage1(cfg: DictConfig, tables=None, callbacks=None, parent_run_id: str | None = None) -> dict:
    """Train, keep the best checkpoint by val AP, then calibrate and choose the threshold on val.
    ``tables(split) -> PairTable`` replaces the cached per-split tables (cross-validation passes subsets);
    ``callbacks``: live Lightning callbacks added to the configured ones (a sweep's pruner); ``parent_run_id``:
    the MLflow run this one is a child of. This ignores ``selection``: :func:`pairint.tasks.cv.train_stage1_as_selected`
    (what `pairint train stage1` and the transfer matrix call) reads it."""
    trainer, model, logger, train, val = fit_stage1(cfg, tables, callbacks, parent_run_id)
    if model is None:  # DDP: rank 0 alone picks the threshold, writes files and logs; the others join its
        save_final_checkpoint(trainer, None, Path(cfg.out) / "best.ckpt")  # checkpoint write (one barrier)
        return {}
    return finish_stage1(cfg, trainer, model, logger, train, val, model.raw_proba(val.x), "val")


def fit_stage1(cfg: DictConfig, tables=None, callbacks=None, parent_run_id: str | None = None,
               early_stopping_only: bool = False):
    """(trainer, best model, logger, train table, val table); the model is None on DDP ranks other than 0.
    ``early_stopping_only``: the val split only picks the epoch (a cross-validation fold, calibrated and
    thresholded out of fold), so a val split of one class is a warning, not an error."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(int(cfg.seed), workers=True)
    dataset_weights = mix_weights(cfg, stage=1)
    # Stage 1 trains on its own training split (the train split, or the first data.stage1_train_scenes of it)
    dm = Stage1DataModule(tables or (lambda split: stage1_table(cfg, STAGE1_TRAIN_SPLIT if split == "train" else split)),
                          batch_size=int(cfg.fit.batch_size),
                          weighted_sampling=bool(cfg.sampler.weighted), seed=int(cfg.seed), dataset_weights=dataset_weights)
    dm.setup()
    train, val = dm.table("train"), dm.table("val")
    one_class = [name for name, t in (("train", train), ("val", val))
                 if len(t) == 0 or t.interacting.min() == t.interacting.max()]
    if one_class == ["val"] and len(val) and early_stopping_only:
        log.warning("data=%s: val split %s has one class (%d pairs, %d positive): every epoch scores alike and the "
                    "first is kept", cfg.data.name, list(cfg.data.splits.val), len(val), int(val.interacting.sum()))
    elif one_class:  # a val split of one class scores every epoch alike (AP 0) and leaves nothing to calibrate on
        raise ValueError(f"data={cfg.data.name}: the train/val splits need positive and negative pairs; "
                         f"{' and '.join(one_class)} {'have' if len(one_class) > 1 else 'has'} one class or none "
                         f"(train {len(train)} pairs, {int(train.interacting.sum())} positive; val {len(val)} "
                         f"pairs, {int(val.interacting.sum())} positive)")
    weights = (balanced_class_weights(train.interacting, 2, bool(cfg.sampler.weighted)).tolist()
               if cfg.loss.class_weights == "balanced" else None)
    net = build_network(cfg.model.net, "model.net", in_dim=train.x.shape[1])
    net.set_standardisation(torch.as_tensor(train.x.mean(0)), torch.as_tensor(train.x.std(0)))
    model = build_module(cfg.model, Stage1Module, net, class_weights=weights, feature_names=train.feature_names)
    logger = mlflow_logger(cfg, cfg.mlflow.run_name or f"stage1-{cfg.data.name}",
                           tags={"stage": 1, "data": cfg.data.name, "features": cfg.features.set},
                           parent_run_id=parent_run_id)
    trainer, best = fit_best(cfg, out, model, dm, logger, monitor="val/ap", callbacks=callbacks)
    return trainer, best, logger, train, val


def finish_stage1(cfg: DictConfig, trainer, model: Stage1Module, logger, train: PairTable, selection: PairTable,
                  selection_raw: np.ndarray, selection_name: str, report: dict | None = None) -> dict:
    """Calibrate (``calibration.method``) and choose the thresholds of every temporal window on the selection
    table's held-out raw probabilities, fit the baselines, write best.ckpt / config.yaml / metrics.json / plots
    and log them. ``report`` replaces the metrics scored on the selection table (cross-validation passes
    its pooled out-of-fold scores)."""
    out = Path(cfg.out)
    # several seconds on a busy machine after the last epoch line: say what they are for
    status(f"[stage1] calibrating ({cfg.calibration.method}), choosing the thresholds and fitting the baselines "
           f"on {selection_name}")
    model.calibration = fit_calibration(selection_raw, selection.interacting, str(cfg.calibration.method))
    p_sel = model.calibration(selection_raw)
    ev = GroupEvaluator(selection.frame_keys(), selection.track_a, selection.track_b, selection.interacting)
    thresholds = temporal_thresholds(p_sel, selection, ev, cfg)
    window_s = float(cfg.temporal.window_s)
    model.threshold = thresholds[window_s]  # the threshold of the configured (smoothed) probabilities
    baselines = Baselines.fit(train, selection, ev, cfg)
    # the thresholds belong to the grouping they were chosen with: the pipeline groups as they were chosen
    temporal = {"window_s": window_s, "thresholds": thresholds, "grouping": configured_grouping(cfg)}
    offline_s = offline_window_s(cfg.get("temporal"))
    if offline_s > 0:  # recorded video: a centred window's own threshold, for evaluate's offline scores
        temporal["offline"] = {"window_s": offline_s,
                               "threshold": window_threshold(p_sel, selection, ev, cfg, offline_s, centered=True)}
    model.extra = {"baselines": baselines.state, "temporal": temporal,
                   "config": resolved(cfg), "feature_names": train.feature_names, "epoch": model.extra.get("epoch"),
                   "selection": selection_name}
    final = out / "best.ckpt"
    save_final_checkpoint(trainer, model, final)
    save_config(cfg, out / "config.yaml")
    if report is None:
        metrics = stage1_report(model, selection, ev, cfg, probabilities=p_sel)
        # the map was fitted on these rows: its error here is ~0 by construction (isotonic exactly), so the error
        # reported is each val scene's under a map fitted on the other val scenes
        metrics["calibration_error_fitted_rows"] = metrics["calibration_error"]
        metrics["calibration_error"] = (expected_calibration_error(cross_fitted(
            selection_raw, selection.interacting, selection.scene, str(cfg.calibration.method)), selection.interacting)
            if len(np.unique(selection.scene)) > 1 else float("nan"))  # one val scene: no honest estimate
        metrics["calibration_error_protocol"] = "each val scene calibrated by a map fitted on the other val scenes"
    else:  # pooled out-of-fold scores: say which threshold and grouping the refit ships with
        metrics = report
        metrics.setdefault("threshold", model.threshold)
        metrics.setdefault("grouping", configured_grouping(cfg))
    metrics.update(split=metrics.get("split", selection_name), world_size=trainer.world_size,
                   calibration=model.calibration.to_dict(), **stage1_cost(model))
    atomic_write_json(out / "metrics.json", metrics)
    # the decisions the model makes: its window's probabilities, grouped as its threshold was chosen
    plots = stage1_plots(decision_probabilities(selection, p_sel, window_s, grouping=configured_grouping(cfg)),
                         selection.interacting, model.threshold, out)
    if logger is not None:
        log_metrics(logger, flat_metrics(metrics), prefix=f"best_{selection_name}/")
        log_artifacts(logger, [final, out / "config.yaml", out / "metrics.json", *plots])
        metrics["mlflow_run_id"] = logger.run_id
        atomic_write_json(out / "metrics.json", metrics)
    return metrics


def stage1_plots(prob: np.ndarray, target: np.ndarray, threshold: float, out: Path) -> list[Path]:
    """Precision-recall curve and confusion matrix at the chosen threshold, as PNGs."""
    paths = []
    fig, ax = plt.subplots(figsize=(4.5, 4))
    PrecisionRecallDisplay.from_predictions(target, prob, ax=ax, name="Stage 1")
    ax.set_title("Stage 1 pairs (val)")
    p = out / "pr_curve.png"
    fig.savefig(p, dpi=100, bbox_inches="tight")
    plt.close(fig)
    paths.append(p)
    fig, ax = plt.subplots(figsize=(4, 4))
    ConfusionMatrixDisplay.from_predictions(target, (prob >= threshold).astype(int), ax=ax,
                                            display_labels=["apart", "together"], colorbar=False)
    ax.set_title(f"threshold {threshold:.2f}")
    p = out / "confusion_matrix.png"
    fig.savefig(p, dpi=100, bbox_inches="tight")
    plt.close(fig)
    paths.append(p)
    return paths


# ------------------------------------------------------------------------------------------- evaluate
def stage1_report(model: Stage1Inference, table: PairTable, ev: GroupEvaluator, cfg: DictConfig,
                  probabilities: np.ndarray | None = None) -> dict:
    """Model metrics (its configured temporal window, threshold chosen on val or out of fold), the per-frame
    model and the other temporal windows beside it, calibration error before and after calibration, and the
    baselines, on one table. ``probabilities``: the calibrated ones when already at hand."""
    y = table.interacting
    raw = model.raw_proba(table.x)
    prob = model.calibration(raw) if probabilities is None else probabilities
    temporal_cfg = model.extra.get("temporal", {"window_s": 0.0, "thresholds": {0.0: model.threshold}})
    grouping = stored_grouping(temporal_cfg, "the checkpoint's grouping")
    variants, decided = {}, {}
    for w, tw in sorted((float(k), float(v)) for k, v in temporal_cfg["thresholds"].items()):
        ps = smoothed(table, prob, w)
        decided[w] = grouped(table, ps, grouping) >= tw
        # precision / recall / F1 of the pairs decided together (under average linkage: in one group), AP of
        # the pairs' own probabilities
        variants[w] = {**pair_scores(decided[w].astype(np.float64), y, 0.5, ranking=ps), **ev.scores(decided[w]),
                       "threshold": tw, "window_s": w}
    report = dict(variants[float(temporal_cfg["window_s"])])
    report.update(ev.correctness(decided[report["window_s"]]), grouping=grouping)
    report.update(n_frames=len(ev.frames), n_pairs=int(len(table)), n_persons=int(ev.n_persons))
    report["per_frame"] = variants[0.0]
    report["calibration_error"] = expected_calibration_error(prob, y)
    report["calibration_error_raw"] = expected_calibration_error(raw, y)
    report["temporal"] = {f"window_{w:g}s": v for w, v in variants.items() if w > 0}
    if temporal_cfg.get("offline"):
        offline = temporal_cfg["offline"]
        report["offline_centered"] = offline_scores(table, prob, ev, float(offline["window_s"]), float(offline["threshold"]),
                                                    grouping)
    report["baselines"] = Baselines(model.extra["baselines"]).scores(table, ev) if "baselines" in model.extra else {}
    return report


def evaluate_stage1(cfg: DictConfig) -> dict:
    if not cfg.checkpoint:
        raise ValueError("pairint evaluate stage1 needs checkpoint=PATH/best.ckpt")
    model = load_stage1(cfg.checkpoint)
    stored = (model.extra.get("temporal") or {}).get("offline")
    if stored and abs(offline_window_s(cfg.get("temporal")) - float(stored["window_s"])) > 1e-9:
        # its threshold was chosen for the stored window on the training data's val split: nothing to choose it here
        log.warning("temporal.offline_window_s=%g is a training setting: evaluate reports the checkpoint's offline "
                    "window (%g s) with the threshold chosen for it", offline_window_s(cfg.get("temporal")),
                    float(stored["window_s"]))
    ckpt_grouping = stored_grouping(model.extra.get("temporal") or {}, "the checkpoint's grouping")
    if configured_grouping(cfg) != ckpt_grouping:
        # its thresholds were chosen for the grouping it was trained with: grouping otherwise would need new ones
        log.warning("grouping=%s is a training setting: evaluate groups as the checkpoint was trained (%s), with "
                    "the thresholds chosen for that; train with grouping=%s to score it", configured_grouping(cfg),
                    ckpt_grouping, configured_grouping(cfg))
    use_trained_features(cfg, model)  # features exactly as at training time; the data (and its split) are the user's
    split = str(cfg.data.get("split") or "test")
    table = stage1_table(cfg, split)
    ev = GroupEvaluator(table.frame_keys(), table.track_a, table.track_b, table.interacting)
    metrics = stage1_report(model, table, ev, cfg)
    metrics.update(split=split, data=str(cfg.data.name), checkpoint=str(cfg.checkpoint))
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
