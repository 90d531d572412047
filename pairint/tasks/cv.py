"""Leave-one-scene-out cross-validation over the dev scenes (``data.splits`` train + val; Stage 1: its own
training split, ``stage1_train``, + val), for both stages; with ``cv.folds=K``, K folds of whole scenes instead
(:func:`holdout_folds`), for datasets with many scenes (the demo's 102 dev scenes).

The dev table is the union of the train and val tables, each read from the cache a training run wrote for
that split, so cross-validation after ``pairint train`` computes no features again.

Stage 1 (:func:`cross_validate_stage1`, ``pairint cv stage1`` = ``pairint train stage1 selection=cv``): every
dev scene is the test fold once; the calibration and the thresholds are chosen on the pooled out-of-fold
predictions (not on a handful of val clips), the calibration error is reported before and after (the "after"
cross-fitted: each fold calibrated by a map fitted on the other folds), and the model that ships is a refit
on every dev scene for the folds' median best epoch count, carrying the out-of-fold calibration and threshold.

Stage 2 (:func:`cross_validate_stage2`):

Small datasets make a fixed val split a poor estimate of held-out scores: CAVIAR's 20 dev clips hold 8
typed pairs, one per clip, so 2 val clips are 2 pairs. Here every dev scene with typed pairs is the test
fold once; the model trains on the other dev scenes (early stopping on ``data.splits.val`` less the test
scene) and its predictions on the test scene are pooled over folds before scoring, so the pooled macro F1
weighs every pair-frame once, as a held-out evaluation would.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Sequence
from pathlib import Path

import mlflow
import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict

from pairint.data.pair_table import PairTable
from pairint.data.readers import STAGE1_TRAIN_SPLIT, split_scene_names
from pairint.features.tables import resolve_motion, stage1_table, stage2_table
from pairint.io import atomic_write, atomic_write_json, atomic_write_text
from pairint.progress import Progress, plural_count, status
from pairint.models.checkpoints import load_stage2
from pairint.models.temporal_smoothing import offline_window_s
from pairint.tasks.calibration import cross_fitted, fit_calibration
from pairint.tasks.metrics import GroupEvaluator, expected_calibration_error, pair_scores
from pairint.tasks.stage1 import (configured_grouping, finish_stage1, fit_stage1, grouped, smoothed,
                                  standardised_logistic, train_stage1, window_threshold)
from pairint.tasks.stage2 import smoothed_type_probabilities, stage2_probabilities, train_stage2, type_scores, typed
from pairint.tasks.metafile import Entry, person_cues_tag, update_metafile
from pairint.training.mlflow_logging import parent_run, tracking_uri

log = logging.getLogger(__name__)


def dev_scene_names(data_cfg: DictConfig, train_split: str = "train") -> list[str]:
    """The dev scenes: ``train_split`` (Stage 1: its own, STAGE1_TRAIN_SPLIT) then val."""
    try:
        names = [*split_scene_names(data_cfg, train_split), *split_scene_names(data_cfg, "val")]
    except KeyError as exc:
        raise KeyError(f"data={data_cfg.name}: cross-validation needs data.splits.train and data.splits.val "
                       f"({exc})") from exc
    if len(set(names)) != len(names):
        raise ValueError(f"data={data_cfg.name}: a scene is in both data.splits.train and data.splits.val")
    return names


def fold_splits(data_cfg: DictConfig, test_scenes) -> dict[str, list[str]]:
    """Train, val and test scene names of the Stage 2 fold that holds out ``test_scenes`` (a name or a list):
    :func:`holdout_splits` over the dataset's dev scenes, refusing a fold that leaves no configured val scene
    for early stopping (Stage 1's folds take the first other dev scene instead)."""
    test = [test_scenes] if isinstance(test_scenes, str) else [str(s) for s in test_scenes]
    val = split_scene_names(data_cfg, "val")  # a mix: its components' val
    if not [s for s in val if s not in test]:
        raise ValueError(f"data={data_cfg.name}: holding out {', '.join(test)} leaves data.splits.val empty; "
                         "cross-validation needs a val scene outside every test fold for early stopping")
    return holdout_splits(dev_scene_names(data_cfg), test, val)


def give_splits(data_cfg: DictConfig) -> None:
    """An empty ``data.splits`` where the dataset has none (a mix: its components hold them), for the folds
    to write their splits into."""
    if data_cfg.get("splits") is None:
        with open_dict(data_cfg):
            data_cfg.splits = {}


def holdout_folds(scenes: list[str], n_folds, seed: int = 0) -> dict[str, list[str]]:
    """The test folds over ``scenes``, by name: one per scene (leave-one-scene-out) when ``n_folds`` is None,
    else ``n_folds`` folds of whole scenes, dealt in a random order drawn from ``seed`` (so camera profiles
    that follow the scene index spread over the folds), sizes differing by at most one, each fold's scenes in
    their given order."""
    if n_folds is None:
        return {s: [s] for s in scenes}
    try:
        k = int(n_folds)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"cv.folds must be null (leave one scene out) or a number of folds, got {n_folds!r}") from exc
    if not 2 <= k <= len(scenes):
        raise ValueError(f"cv.folds={k}: needs 2 <= K <= {len(scenes)} (the dev scenes that can be held out)")
    order = np.random.default_rng(int(seed)).permutation(len(scenes))
    chunks = [sorted(c.tolist()) for c in np.array_split(order, k)]
    return {f"fold{i + 1}of{k}": [scenes[j] for j in chunk] for i, chunk in enumerate(chunks)}


def dev_table(cfg: DictConfig, table_fn, train_split: str = "train") -> PairTable:
    """The dev scenes' table: ``train_split``'s and val's tables (each from the cache of that split) joined."""
    return PairTable.concat([table_fn(cfg, train_split), table_fn(cfg, "val")])


def cv_config(cfg: DictConfig) -> tuple[int | None, int]:
    """(cv.folds, cv.fold_seed) of a run's config; (None, 0) where it has no cv section."""
    section = cfg.get("cv") or {}
    folds = section.get("folds")
    return (None if folds in (None, "null") else folds), int(section.get("fold_seed", 0) or 0)


def fold_groups(table, folds: dict[str, list[str]]) -> np.ndarray:
    """(N,) the index of the test fold each row's scene is in (-1: in none)."""
    index = {name: i for i, name in enumerate(table.scene_names)}
    by_scene = np.full(len(table.scene_names), -1)
    for k, scenes in enumerate(folds.values()):
        for s in scenes:
            if s in index:
                by_scene[index[s]] = k
    return by_scene[table.scene]


def selects_out_of_fold(cfg: DictConfig) -> bool:
    """Whether a Stage 1 run calibrates and thresholds out of fold (``selection=cv``) rather than on val."""
    return str(cfg.get("selection", "val")) == "cv"


def train_stage1_as_selected(cfg: DictConfig, parent_run_id: str | None = None) -> dict:
    """Stage 1 as `pairint train stage1` trains it: ``selection=cv`` calibrates and thresholds out of fold over
    the dev scenes, then refits on all of them (under its own MLflow parent run); ``val`` on the val split."""
    if selects_out_of_fold(cfg):
        return cross_validate_stage1(cfg)
    return train_stage1(cfg, parent_run_id=parent_run_id)


def cross_validate_stage1(cfg: DictConfig) -> dict:
    """Leave-one-scene-out Stage 1 over every dev scene with pairs; pooled out-of-fold scores in out/cv.json,
    the refit model in out/best.ckpt (calibrated and thresholded out of fold)."""
    if str(cfg.trainer.strategy).startswith("ddp") or int(cfg.trainer.devices) != 1:
        raise ValueError("cross-validation trains its folds one after another in one process: use "
                         "trainer.devices=1 and the default trainer.strategy")
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    dev = dev_scene_names(cfg.data, STAGE1_TRAIN_SPLIT)
    val = split_scene_names(cfg.data, "val")
    give_splits(cfg.data)
    table = dev_table(cfg, stage1_table, STAGE1_TRAIN_SPLIT)
    with_pairs = table.scenes_with_rows(dev)
    if len(with_pairs) < 3:
        raise ValueError(f"data={cfg.data.name}: cross-validation needs >= 3 dev scenes with pairs, has {len(with_pairs)}")
    folds = holdout_folds(with_pairs, *cv_config(cfg))

    def subset(names: list[str]):
        return table.subset(table.scene_rows(names))

    raw = np.full(len(table), np.nan)
    epochs, per_fold = [], {}
    tags = {"kind": "cv", "stage": 1, "data": cfg.data.name, "features": cfg.features.set}
    # one line per fold (its pairs, the best epoch, ETA) between the folds' epoch lines
    done = Progress("cv stage1", total=len(folds), unit="fold", interval_s=0, quiet_s=0, lines=True, done_line=False)
    with parent_run(cfg, f"cv-stage1-{cfg.data.name}-{cfg.features.set}", tags) as (client, parent_id), done:
        for fold_name, held_out in folds.items():
            status(f"[cv stage1] fold {done.n + 1}/{len(folds)} ({fold_name}): training on the other dev scenes")
            splits = holdout_splits(dev, held_out, val)
            fold = copy.deepcopy(cfg)
            fold.out, fold.mlflow.run_name = str(out / "folds" / fold_name), f"cv-stage1-{cfg.data.name}-{fold_name}"
            for name, scenes in splits.items():
                fold.data.splits[name] = scenes
            trains_on_every_scene(fold)
            fitted = fit_stage1(fold, tables=lambda split, s=splits: subset(s[split]), parent_run_id=parent_id,
                                early_stopping_only=True)  # calibrated and thresholded out of fold
            _, model, _, _, _ = fitted
            epochs.append(int(model.extra.get("epoch") or 0) + 1)
            rows = table.scene_rows(held_out)
            raw[rows] = model.raw_proba(table.x[rows])
            per_fold[fold_name] = {"n_pairs": int(rows.sum()), "n_positive": int(table.interacting[rows].sum())}
            if len(held_out) > 1:
                per_fold[fold_name]["scenes"] = held_out
            done.update(1, note=f"{fold_name}: {int(rows.sum())} held-out pairs, best epoch {epochs[-1]}")
        status(f"[cv stage1] refit on all {len(dev)} dev scenes for {plural_count(int(np.median(epochs)), 'epoch')}")
        # the model that ships: every dev scene, the folds' median epoch count, no early stopping
        final = copy.deepcopy(cfg)
        final.data.splits.train = final.data.splits.val = dev
        trains_on_every_scene(final)
        fixed_epochs(final, int(np.median(epochs)))
        final.fit.keep = "last"
        final.mlflow.run_name = f"cv-stage1-{cfg.data.name}-final"
        trainer, model, logger, train, _ = fit_stage1(final, tables=lambda split: table, parent_run_id=parent_id)
        groups = fold_groups(table, folds)
        report = pooled_stage1_report(cfg, table, raw, groups, "the network")
        # the same protocol for a logistic regression on the same features: the reference a model must beat
        report["baselines"] = {"logistic_regression": pooled_stage1_report(
            cfg, table, logistic_out_of_fold(table, groups), groups, "the logistic regression")}
        report.update(split=f"{protocol(folds)} (pooled out of fold)",
                      folds=per_fold, refit_epochs=int(np.median(epochs)), mlflow_parent_run_id=parent_id)
        metrics = finish_stage1(final, trainer, model, logger, train, table, raw, "cv", report=report)
        atomic_write_json(out / "cv.json", metrics)
        if client is not None:
            for k in ("pair_f1", "membership_accuracy", "pair_ap", "calibration_error", "calibration_error_raw"):
                client.log_metric(parent_id, f"cv/{k}", float(metrics[k]))
            client.log_artifact(parent_id, str(out / "cv.json"))
    return metrics


def protocol(folds: dict[str, list[str]]) -> str:
    """How the folds hold scenes out, in words (for reports and the metafile)."""
    n = sum(len(v) for v in folds.values())
    if all(len(v) == 1 for v in folds.values()):
        return f"leave-one-scene-out over {n} dev scenes"
    return f"{len(folds)} folds of whole scenes over {n} dev scenes"


def logistic_out_of_fold(table, groups: np.ndarray | None = None) -> np.ndarray:
    """P(together) of each row from a class-balanced logistic regression fitted on the other folds
    (``groups``: each row's fold; default: its scene)."""
    groups = table.scene if groups is None else groups
    out = np.zeros(len(table))
    for s in np.unique(groups):
        rest = groups != s
        mean, std, lr = standardised_logistic(table.x[rest], table.interacting[rest], max_iter=3000)
        out[~rest] = lr.predict_proba((table.x[~rest] - mean) / std)[:, 1]
    return out


def holdout_splits(dev: list[str], test_scenes: list[str], val: list[str]) -> dict[str, list[str]]:
    """Train / val / test of the fold holding out ``test_scenes``: early stopping on the configured val scenes
    outside the fold (or, when none is left, on the first other dev scene)."""
    rest = [s for s in dev if s not in test_scenes]
    fold_val = [s for s in val if s not in test_scenes] or rest[:1]
    return {"train": [s for s in rest if s not in fold_val], "val": fold_val, "test": list(test_scenes)}


def out_of_fold_decisions(cfg: DictConfig, table, raw: np.ndarray, groups: np.ndarray,
                          windows: Sequence[tuple[float | None, bool]] = ((None, False),), model: str = "the model"
                          ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """(calibrated, [(smoothed, together) per window]) of each row: calibrated by a map fitted on the other
    folds, smoothed over each of ``windows`` ((seconds, centered) pairs; None: ``temporal.window_s``; centered:
    offline, future frames too), grouped as ``grouping`` says and thresholded by a threshold chosen on the
    other folds, whose own probabilities are calibrated among those folds only (nested): no map or threshold a
    row is decided by was fitted on its own fold's predictions or labels (the other folds' predictions come
    from models that trained on this fold, as in any pooled out-of-fold scheme). The nested calibrations, the costly part, are fitted once per fold for all the windows."""
    method = str(cfg.calibration.method)
    y = table.interacting
    prob = cross_fitted(raw, y, groups, method)
    windows = [(float(cfg.temporal.window_s) if w is None else float(w), bool(c)) for w, c in windows]
    grouping = configured_grouping(cfg)
    results = [(smoothed(table, prob, w, c), np.zeros(len(table), dtype=bool)) for w, c in windows]
    grouped_probs = [grouped(table, smoothed_prob, grouping) for smoothed_prob, _ in results]
    # minutes on CAVIAR's 20 clips after the last fold's epochs: a line every few seconds, not silence
    folds = np.unique(groups)
    with Progress(f"cv stage1: {model}'s thresholds out of fold", total=len(folds), unit="fold") as bar:
        for s in folds:
            rest = groups != s
            sub = table.subset(rest)
            sub_ev = GroupEvaluator(sub.frame_keys(), sub.track_a, sub.track_b, sub.interacting)
            # the pooled cross-fitted probabilities would carry this fold's labels into every other fold's map
            nested = (cross_fitted(raw[rest], y[rest], groups[rest], method) if len(np.unique(groups[rest])) > 1
                      else fit_calibration(raw[rest], y[rest], method)(raw[rest]))  # one other fold: nothing held out
            for (w, c), (_, decided), linked in zip(windows, results, grouped_probs):
                decided[~rest] = linked[~rest] >= window_threshold(nested, sub, sub_ev, cfg, w, c)
            bar.update()
    return prob, results


def trains_on_every_scene(cfg: DictConfig) -> None:
    """A fold's or the refit's config trains Stage 1 on all of its train split (cv hands it those rows), so its
    saved config must not say the first data.stage1_train_scenes of them (as the demo's does)."""
    if cfg.data.get("stage1_train_scenes") is not None:
        cfg.data.stage1_train_scenes = None


def pooled_stage1_report(cfg: DictConfig, table, raw: np.ndarray, groups: np.ndarray | None = None,
                         model: str = "the model") -> dict:
    """Scores of the pooled out-of-fold decisions (:func:`out_of_fold_decisions`): no map or threshold was
    fitted on the predictions or labels of the fold it decides. ``groups``: each row's fold (default: its scene, as leave-one-scene-out)."""
    method = str(cfg.calibration.method)
    y = table.interacting
    groups = table.scene if groups is None else groups
    window_s = float(cfg.temporal.window_s)
    ev = GroupEvaluator(table.frame_keys(), table.track_a, table.track_b, table.interacting)

    def decision_scores(smoothed_prob: np.ndarray, decided: np.ndarray) -> dict:
        return {**pair_scores(decided.astype(np.float64), y, 0.5, ranking=smoothed_prob), **ev.scores(decided),
                **ev.correctness(decided)}

    offline_s = offline_window_s(cfg.get("temporal"))
    # recorded video: a centred window too, its thresholds nested the same way
    windows = [(window_s, False), *([(offline_s, True)] if offline_s > 0 else [])]
    prob, decisions = out_of_fold_decisions(cfg, table, raw, groups, windows, model)
    report = decision_scores(*decisions[0])
    report["calibration_error"] = expected_calibration_error(prob, y)
    report["calibration_error_raw"] = expected_calibration_error(raw, y)
    report["calibration_method"] = method
    report["window_s"] = window_s
    report["n_pairs"], report["n_frames"] = int(len(table)), int(len(ev.frames))
    if offline_s > 0:
        report["offline_centered"] = {**decision_scores(*decisions[1]), "window_s": offline_s, "centered": True}
    return report


def cross_validate_stage2(cfg: DictConfig) -> dict:
    if str(cfg.trainer.strategy).startswith("ddp") or int(cfg.trainer.devices) != 1:
        raise ValueError("pairint cv trains its folds one after another in one process: use trainer.devices=1 "
                         "and the default trainer.strategy (split the folds across machines with cv.scenes instead)")
    resolve_motion(cfg)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    dev = dev_scene_names(cfg.data)
    give_splits(cfg.data)
    table = typed(dev_table(cfg, stage2_table))
    with_types = table.scenes_with_rows(dev)
    held_out = [str(s) for s in cfg.cv.scenes] if cfg.cv.scenes else with_types
    unknown = sorted(set(held_out) - set(dev))
    if unknown:
        raise ValueError(f"cv.scenes: {unknown} are not dev scenes of data={cfg.data.name} (train + val)")
    folds = holdout_folds(held_out, *cv_config(cfg))

    def subset(names: list[str]):
        return table.subset(table.scene_rows(names))

    for scene, fold_scenes in folds.items():  # every fold's splits, before the first one trains (no copies)
        if not table.scene_rows(fold_splits(cfg.data, fold_scenes)["test"]).any():
            raise ValueError(f"cv.scenes: scene {scene} has no typed interacting pairs to test on")

    seeds = [int(s) for s in cfg.cv.seeds]
    runs, epochs = {}, []
    window_s = float(cfg.temporal.window_s)
    centered = bool(cfg.temporal.get("centered", False))  # a model that averages over a centred window (offline)
    offline_s = offline_window_s(cfg.temporal)
    raw_by_seed: dict[int, list[np.ndarray]] = {}  # per seed, the folds' unsmoothed probabilities (ensemble)
    tags = {"kind": "cv", "stage": 2, "data": cfg.data.name, "features": cfg.features.set,
            "motion": cfg.features.motion, "backbone": cfg.backbone.name}
    # one line per fold (its accuracy, the mean so far, ETA) between the folds' epoch lines
    done = Progress("cv stage2", total=len(seeds) * len(folds), unit="fold", interval_s=0, quiet_s=0, lines=True,
                    done_line=False)
    accuracies: list[float] = []
    with parent_run(cfg, cfg.cv.run_name or f"cv-stage2-{cfg.data.name}-{cfg.features.set}", tags) as (client, parent_id), \
            done:
        for seed in seeds:
            probs, targets, per_fold, centred = [], [], {}, []
            for scene, fold_scenes in folds.items():
                status(f"[cv stage2] fold {done.n + 1}/{done.total} ({scene}, seed {seed}): training on the other "
                       "dev scenes")
                splits = fold_splits(cfg.data, fold_scenes)
                test = subset(splits["test"])
                fold = copy.deepcopy(cfg)
                fold.seed, fold.out, fold.stage1_checkpoint = seed, str(out / f"seed{seed}" / scene), None
                fold.mlflow.run_name = f"cv-{cfg.data.name}-{scene}-seed{seed}"
                for name, scenes in splits.items():  # so the fold's saved config says what it trained on
                    fold.data.splits[name] = scenes
                fold_metrics = train_stage2(fold, tables=lambda split, s=splits: subset(s[split]), parent_run_id=parent_id)
                epochs.append(int(fold_metrics["best_epoch"]))
                model = load_stage2(Path(fold.out) / "best.ckpt")
                # scored as `pairint evaluate stage2` scores: with the model's own temporal window
                raw = stage2_probabilities(model, test)
                raw_by_seed.setdefault(seed, []).append(raw)
                p = smoothed_type_probabilities(test, raw, window_s, centered)
                if offline_s > 0:  # offline (recorded video): a centred window, future frames included
                    centred.append(smoothed_type_probabilities(test, raw, offline_s, centered=True))
                probs.append(p)
                targets.append(test.type)
                per_fold[scene] = {"n_pairs": int(len(test)), "accuracy": float((p.argmax(1) == test.type).mean())}
                if len(fold_scenes) > 1:
                    per_fold[scene]["scenes"] = fold_scenes
                accuracies.append(per_fold[scene]["accuracy"])
                done.update(1, note=f"{scene} seed {seed}: accuracy {accuracies[-1]:.3f} (best epoch {epochs[-1]}); "
                                    f"mean so far {np.mean(accuracies):.3f}, best fold {max(accuracies):.3f}")
            pooled = type_scores(np.concatenate(probs), np.concatenate(targets), model.hparams.n_classes)
            runs[seed] = {"pooled": pooled, "folds": per_fold}
            if centred:
                runs[seed]["pooled_centered"] = type_scores(np.concatenate(centred), np.concatenate(targets),
                                                            model.hparams.n_classes)
        summary = cv_summary(runs)
        if offline_s > 0:
            summary.update(cv_summary(runs, "pooled_centered", "centered_"))
        tests = [subset(v) for v in folds.values()]
        if len(seeds) > 1:  # the seeds' models averaged (probabilities), fold by fold
            ens = [np.mean([raw_by_seed[s][i] for s in seeds], axis=0) for i in range(len(folds))]
            target = np.concatenate([t.type for t in tests])
            n = ens[0].shape[1]
            ensemble = {"pooled": type_scores(np.concatenate([smoothed_type_probabilities(t, e, window_s, centered)
                                                              for t, e in zip(tests, ens)]), target, n)}
            if offline_s > 0:
                ensemble["pooled_centered"] = type_scores(np.concatenate(
                    [smoothed_type_probabilities(t, e, offline_s, centered=True) for t, e in zip(tests, ens)]), target, n)
            summary.update({f"ensemble_{k}": float(v["macro_f1"]) for k, v in
                            (("macro_f1", ensemble["pooled"]), ("centered_macro_f1", ensemble.get("pooled_centered")))
                            if v is not None})
        else:
            ensemble = None
        write_out_of_fold(out / "out_of_fold.npz", tests, raw_by_seed)
        result = {"data": str(cfg.data.name), "features": OmegaConf.to_container(cfg.features, resolve=True),
                  "folds": list(folds), "fold_scenes": folds, "protocol": protocol(folds), "seeds": seeds,
                  "summary": summary, "runs": runs, "ensemble": ensemble, "window_s": window_s, "centered": centered,
                  "offline_centered_window_s": offline_s, "mlflow_run_id": parent_id}
        if cfg.cv.refit:
            status(f"[cv stage2] refit on all {len(dev)} dev scenes for {plural_count(int(np.median(epochs)), 'epoch')}")
            result["final"] = refit_on_dev(cfg, dev, subset(dev), int(np.median(epochs)), out / "final", parent_id)
        atomic_write_json(out / "cv.json", result)
        atomic_write_text(out / "cv.md", cv_table(runs, list(folds), protocol(folds)))
        if client is not None:
            for k, v in summary.items():
                client.log_metric(parent_id, f"cv/{k}", v)
            for f in ("cv.json", "cv.md"):
                client.log_artifact(parent_id, str(out / f))
    if cfg.cv.get("metafile"):
        update_metafile(Path(cfg.cv.metafile), key="cv.metafile", entries=[Entry(
            name=(f"stage2-{cfg.data.name}-{cfg.backbone.name}-{cfg.features.set}-{cfg.features.motion}"
                  f"{person_cues_tag(cfg.features, cfg.data.get('has_frames', True))}-cv"),
            config=f"conf/cv.yaml data={cfg.data.name} features.set={cfg.features.set} "
                   f"features.motion={cfg.features.motion} backbone={cfg.backbone.name}",
            params=int(fold_metrics.get("params", 0)), flops=int(fold_metrics.get("flops_per_pair", 0)),
            metrics={k: round(summary[f"{k}_mean"], 4) for k in ("accuracy", "mpca", "macro_f1")},
            split=f"{cfg.data.name}:{protocol(folds)} ({len(folds)} folds, {len(seeds)} seeds)",
            mlflow_run=str(parent_id or ""), command=str(cfg.cv.get("command") or "pairint cv stage2"))])
    return result


def fixed_epochs(cfg: DictConfig, n_epochs: int) -> None:
    """A refit trains exactly ``n_epochs``: early stopping (where configured; ``callbacks.early_stopping=null``
    turns it off) is given that patience, so it cannot stop sooner."""
    cfg.trainer.max_epochs = n_epochs
    if cfg.callbacks.get("early_stopping") is not None:
        cfg.callbacks.early_stopping.patience = n_epochs


def refit_on_dev(cfg: DictConfig, dev: list[str], table, n_epochs: int, out: Path, parent_id) -> dict:
    """The model to ship: trained on every dev scene for the folds' median best epoch count, no early
    stopping (its val scores are on its own training data, and metrics.json says so)."""
    final = copy.deepcopy(cfg)
    final.out, final.stage1_checkpoint = str(out), None
    final.seed = int(cfg.cv.seeds[0])
    final.data.splits.train = final.data.splits.val = dev
    fixed_epochs(final, n_epochs)
    final.fit.keep = "last"
    final.mlflow.run_name = f"cv-{cfg.data.name}-final"
    metrics = train_stage2(final, tables=lambda split: table, parent_run_id=parent_id)
    metrics["split"] = "dev scenes = training data (not an estimate; see cv.json)"
    atomic_write_json(out / "metrics.json", metrics)
    if metrics.get("mlflow_run_id"):  # replace the run's copy, which still says "val"
        client = mlflow.MlflowClient(tracking_uri(cfg))
        client.log_artifact(metrics["mlflow_run_id"], str(out / "metrics.json"))
        # its best_val/* metrics score its own training scenes: say so where runs are compared
        client.set_tag(metrics["mlflow_run_id"], "split", metrics["split"])
    return {"checkpoint": str(out / "best.ckpt"), "epochs": n_epochs, "scenes": dev}


def cv_summary(runs: dict[int, dict], which: str = "pooled", prefix: str = "") -> dict[str, float]:
    """Mean, std and spread (max - min) over seeds of the pooled scores (``which``: pooled | pooled_centered)."""
    out = {}
    for key in ("accuracy", "mpca", "macro_f1"):
        v = np.array([r[which][key] for r in runs.values() if which in r], dtype=float)
        if len(v) == 0:
            continue
        out[f"{prefix}{key}_mean"], out[f"{prefix}{key}_std"] = float(v.mean()), float(v.std())
        out[f"{prefix}{key}_spread"] = float(v.max() - v.min())
    return out


def write_out_of_fold(path: Path, tests: list, raw_by_seed: dict[int, list[np.ndarray]]) -> None:
    """The pooled out-of-fold predictions, for error analysis: per row (fold by fold) its scene name, time,
    track ids and true type, and each seed's unsmoothed type probabilities (``probabilities``: seeds x rows x
    classes, ``seeds`` in the same order)."""
    seeds = sorted(raw_by_seed)
    arrays = {
        "scene": np.concatenate([np.asarray(t.scene_names, dtype=str)[t.scene] for t in tests]),
        "time": np.concatenate([t.extras["time"] for t in tests]),
        "track_a": np.concatenate([t.track_a for t in tests]), "track_b": np.concatenate([t.track_b for t in tests]),
        "type": np.concatenate([t.type for t in tests]),
        "seeds": np.asarray(seeds),
        "probabilities": np.stack([np.concatenate(raw_by_seed[s]) for s in seeds]),
    }
    atomic_write(path, lambda p: np.savez(p, **arrays))


def cv_table(runs: dict[int, dict], folds: list[str], how: str = "leave-one-scene-out") -> str:
    """Markdown: per-fold accuracy and the pooled scores, one row per seed."""
    head = "| seed | " + " | ".join(folds) + " | pooled accuracy | pooled MPCA | pooled macro F1 |\n"
    head += "|---|" + "---|" * (len(folds) + 3) + "\n"
    lines = []
    for seed, r in runs.items():
        cells = [f"{100 * r['folds'][f]['accuracy']:.1f}" for f in folds]
        p = r["pooled"]
        lines.append(f"| {seed} | " + " | ".join(cells) +
                     f" | {100 * p['accuracy']:.1f} | {100 * p['mpca']:.1f} | {100 * p['macro_f1']:.1f} |")
        if "pooled_centered" in r:
            c = r["pooled_centered"]
            lines.append(f"| {seed} offline (centred) | " + " | ".join("" for _ in folds) +
                         f" | {100 * c['accuracy']:.1f} | {100 * c['mpca']:.1f} | {100 * c['macro_f1']:.1f} |")
    return (f"Cross-validation, {how} (per-fold accuracy and pooled scores, %):\n\n"
            + head + "\n".join(lines) + "\n")
