"""The cross-domain matrix (``pairint transfer stage1``): Stage 1 trained on each source dataset and scored on
every target dataset, with pair precision / recall / F1 / AP, group membership accuracy, group F1 and the
calibration error, as a markdown matrix, JSON, MLflow runs (one parent, a child per source) and metafile rows.
``pairint transfer stage2`` does the same for the interaction types (accuracy, MPCA, macro F1) on box-track
motion, the features every dataset has.

A model trained on one camera is only worth shipping if it also works on the others: this is how the default
feature set and model are chosen, never by one dataset's val split.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from pairint.config import ConfigError, check_override, conf_dir, load_config, parsed_override
from pairint.data.readers.mix import components
from pairint.features.tables import stage1_table, stage2_table
from pairint.io import atomic_write_json, atomic_write_text
from pairint.models.checkpoints import load_stage1, load_stage2
from pairint.models.components.registry import registered_class
from pairint.tasks.cv import selects_out_of_fold, train_stage1_as_selected
from pairint.tasks.metafile import Entry, person_cues_tag, update_metafile
from pairint.tasks.metrics import GroupEvaluator
from pairint.tasks.stage1 import configured_grouping, stage1_report
from pairint.tasks.stage2 import classification_report, train_stage2, typed
from pairint.training.mlflow_logging import parent_run

log = logging.getLogger(__name__)
MATRIX_KEYS = ("pair_precision", "pair_recall", "pair_f1", "pair_ap", "membership_accuracy", "group_f1",
               "calibration_error")
STAGE2_KEYS = ("accuracy", "mpca", "macro_f1")


def dataset_config(cfg: DictConfig, name: str) -> DictConfig:
    """The ``data`` group of dataset ``name`` (conf/data/NAME.yaml) with the configured root; the run's own
    ``data`` where it is that dataset, so that its overrides (``data.generator.*``, splits) hold."""
    data = (copy.deepcopy(cfg.data) if str(cfg.data.get("name")) == name
            else load_config("stage1", [f"data={name}"]).data)
    if name == "mix":  # its components' roots follow the configured ones
        for component in data.components:
            if (cfg.roots or {}).get(component):
                data.components[component].root = str(cfg.roots[component])
    if (cfg.roots or {}).get(name):
        data.root = str(cfg.roots[name])
    return data


def trained_datasets(cfg: DictConfig, source: str) -> set[str]:
    """The datasets a source trains on: itself, or a mix's components."""
    data = dataset_config(cfg, source)
    return {source, *(components(data) if data.get("reader") == "mix" else ())}


def target_split(cfg: DictConfig, source: str, target: str, refits_on_dev: bool = False) -> str:
    """A dataset the source trained on (itself, or a component of a mix) is scored on its held-out split, so
    no cell scores scenes the model was fitted on; any other target on all its scenes. ``refits_on_dev``: the
    source selected out of fold (``selection=cv``) and then trained on every dev scene, val included, so an
    in-domain split of train or val is refused (ValueError): its cell would score the model's training data."""
    if target in trained_datasets(cfg, source):
        split = str((cfg.in_domain_split or {}).get(target, "val"))
        if refits_on_dev and split in ("train", "val", "dev", "all"):
            raise ValueError(f"{source} -> {target}: a selection=cv source refits on every dev scene, so {target}'s "
                             f"{split} split is its training data; its out-of-fold scores are in {source}/cv.json "
                             f"(or set in_domain_split.{target}=test where {target} has a test split)")
        return split
    return "all"


def target_config(cfg: DictConfig, model, target: str, feature_keys: tuple[str, ...]) -> DictConfig:
    """The run's config on target's data, with the feature sections the checkpoint was trained with."""
    trained = OmegaConf.create(model.extra.get("config", {}))
    tcfg = copy.deepcopy(cfg)
    tcfg.data = dataset_config(cfg, target)
    for key in feature_keys:
        if key in trained:
            tcfg[key] = trained[key]
    return tcfg


def score_target(cfg: DictConfig, model, target: str, split: str) -> dict:
    """The checkpoint's metrics on one target split, features computed as at training time."""
    tcfg = target_config(cfg, model, target, ("features", "motion_features"))
    table = stage1_table(tcfg, split)
    ev = GroupEvaluator(table.frame_keys(), table.track_a, table.track_b, table.interacting)
    report = stage1_report(model, table, ev, tcfg)
    scores = {k: report[k] for k in (*MATRIX_KEYS, "calibration_error_raw", "n_pairs", "n_frames")} | {"split": split}
    if "offline_centered" in report:  # recorded video: a centred window beside the causal scores (transfer.json)
        scores["offline_centered"] = {k: report["offline_centered"][k] for k in MATRIX_KEYS
                                      if k in report["offline_centered"]}
    return scores


def source_config(cfg: DictConfig, source: str, out: Path) -> DictConfig:
    """The training config of one source: its data group, its extra overrides, its own out folder."""
    run = copy.deepcopy(cfg)
    run.data = dataset_config(cfg, source)
    for ov in (cfg.source_overrides or {}).get(source) or []:
        # typed as on the command line: render=false is False, join_split_s=[1.5,8] a list, null None (they
        # were the strings 'false', '[1.5,8]' and 'null')
        parsed = parsed_override(str(ov), f"source_overrides.{source}")
        if parsed.is_delete() or parsed.is_add() or (conf_dir() / parsed.key_or_group).is_dir():
            # a group choice (features=motion) or ~key / +key would need Hydra's composition, which the
            # source's config is past: say so rather than set the name of a group as its value
            raise ConfigError(f"source_overrides.{source}: {ov!r}: only key=value settings of keys the config has "
                              "are taken here, not group choices, ~ or +")
        check_override(run, parsed.key_or_group, parsed.value(), f"source_overrides.{source}: {ov}")
        OmegaConf.update(run, parsed.key_or_group, parsed.value(), merge=False)
    run.out = str(out / source)
    run.mlflow.run_name = f"transfer-{source}"
    return run


@dataclass(frozen=True)
class MatrixSpec:
    """What differs between the Stage 1 and Stage 2 matrices: how a source is trained, loaded and scored,
    which metrics the matrix holds, and how it is written out."""

    stage: int
    keys: tuple[str, ...]
    train: Callable[..., dict]
    load: Callable[[Path], object]
    score: Callable[[DictConfig, object, str, str], dict]
    title: str  # the markdown matrix's first line, ``{feature_set}`` filled in
    cell_keys: tuple[str, ...]  # the metrics of a cell, in order


def run_matrix(cfg: DictConfig, spec: MatrixSpec) -> dict:
    """Train on each source, score every target (``spec``), write transfer.json / transfer.md, MLflow runs
    (one parent, a child per source) and metafile rows."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    sources, targets = [str(s) for s in cfg.sources], [str(t) for t in cfg.targets]
    matrix: dict[str, dict[str, dict]] = {}
    entries = []
    with parent_run(cfg, f"transfer-stage{spec.stage}-{cfg.features.set}",
                    {"kind": "transfer", "stage": spec.stage, "features": cfg.features.set}) as (client, parent_id):
        for source in sources:
            run_cfg = source_config(cfg, source, out)
            # rows of sources trained otherwise must not replace the default rows
            tag = (person_cues_tag(run_cfg.features, run_cfg.data.get("has_frames", True)) if spec.stage == 2
                   else stage1_variant_tag(run_cfg))
            row_set = str(run_cfg.features.set)  # as given: training resolves an `auto` in place
            metrics = spec.train(run_cfg, parent_run_id=parent_id)
            model = spec.load(out / source / "best.ckpt")
            matrix[source] = {}
            for target in targets:
                try:
                    split = target_split(cfg, source, target, refits_on_dev=selects_out_of_fold(run_cfg))
                except ValueError as exc:  # no held-out scenes of its own left to score
                    log.warning("transfer stage%d %s", spec.stage, exc)
                    matrix[source][target] = {"error": str(exc)[:300], "split": "none held out"}
                    continue
                try:
                    matrix[source][target] = spec.score(cfg, model, target, split)
                except (FileNotFoundError, ValueError) as exc:  # a target without what this feature set needs
                    log.warning("transfer stage%d %s -> %s: not scored (%s)", spec.stage, source, target, exc)
                    matrix[source][target] = {"error": str(exc).splitlines()[0][:200], "split": split}
                    continue
                if client is not None and metrics.get("mlflow_run_id"):
                    for k in spec.keys:
                        client.log_metric(metrics["mlflow_run_id"], f"transfer/{target}/{k}",
                                          float(matrix[source][target][k]))
                entries.append(Entry(
                    name=f"stage{spec.stage}-{row_set}{tag}-{source}-to-{target}",
                    config=str(out / source / "config.yaml"),
                    params=int(metrics.get("params", 0)), flops=int(metrics.get("flops_per_pair", 0)),
                    metrics={k: round(float(matrix[source][target][k]), 4) for k in spec.keys},
                    split=f"{target}:{split}", mlflow_run=str(metrics.get("mlflow_run_id", "")),
                    command=str(cfg.command or f"pairint transfer stage{spec.stage}")))
        result = {"features": OmegaConf.to_container(cfg.features, resolve=True), "matrix": matrix,
                  "mlflow_run_id": parent_id}
        atomic_write_json(out / "transfer.json", result)
        atomic_write_text(out / "transfer.md", matrix_markdown(matrix, sources, targets, spec, str(cfg.features.set)))
        if client is not None:
            for f in ("transfer.json", "transfer.md"):
                client.log_artifact(parent_id, str(out / f))
    if cfg.get("metafile") and entries:
        update_metafile(Path(cfg.metafile), entries)
    return result


def stage1_variant_tag(run_cfg: DictConfig) -> str:
    """What sets a Stage 1 source's rows apart from the default ones (its network, grouping, selection), so
    that a variant matrix does not replace the default rows of the metafile: "" for the defaults."""
    net, default_net = (str(c.model.net.get("_target_", "")) for c in (run_cfg, load_config("stage1", [])))
    return "".join((
        "" if net == default_net else f"-{registered_class(net, 'model.net').network_name}",
        "" if configured_grouping(run_cfg) == "components" else f"-{configured_grouping(run_cfg)}",
        "-cv-selected" if selects_out_of_fold(run_cfg) else ""))


def run_transfer(cfg: DictConfig) -> dict:
    """The Stage 1 matrix: pair precision / recall / F1 / AP, membership accuracy, group F1, ECE."""
    return run_matrix(cfg, MatrixSpec(
        1, MATRIX_KEYS, train_stage1_as_selected, load_stage1, score_target,
        "Stage 1 cross-domain matrix, features.set={feature_set}: pair F1 / membership accuracy / calibration "
        "error (ECE)", ("pair_f1", "membership_accuracy", "calibration_error")))


def score_stage2_target(cfg: DictConfig, model, target: str, split: str) -> dict:
    """Stage 2's type scores on one target's typed together pairs, features computed as at training time."""
    tcfg = target_config(cfg, model, target, ("features", "flow"))
    table = typed(stage2_table(tcfg, split, None))
    if len(table) == 0:
        raise ValueError(f"data={target} split={split}: no typed together pairs")
    report = classification_report(model, table)
    return {k: report[k] for k in STAGE2_KEYS} | {"split": split, "n_pairs": int(len(table))}


def run_transfer_stage2(cfg: DictConfig) -> dict:
    """The Stage 2 matrix: accuracy / MPCA / macro F1 per source (rows) and target (columns)."""
    return run_matrix(cfg, MatrixSpec(
        2, STAGE2_KEYS, train_stage2, load_stage2, score_stage2_target,
        "Stage 2 cross-domain matrix, features.set={feature_set} (box-track motion): accuracy / MPCA / macro F1 "
        "over the typed together pairs", STAGE2_KEYS))


def matrix_markdown(matrix: dict, sources: list[str], targets: list[str], spec: MatrixSpec, feature_set: str) -> str:
    """One row per source, one column per target: the spec's cell metrics (and the split)."""
    lines = [spec.title.format(feature_set=feature_set)
             + "; a dataset the source trained on (the diagonal, a mix's components) is scored on its held-out "
             "split (test; val where the dataset has no test split, which is also the split the model was "
             "selected and calibrated on), every other one on all its scenes.", "",
             "| trained on \\ scored on | " + " | ".join(targets) + " |", "|---|" + "---|" * len(targets)]
    for s in sources:
        cells = []
        for t in targets:
            m = matrix[s][t]
            cells.append("n/a" if "error" in m else
                         " / ".join(f"{m[k]:.3f}" for k in spec.cell_keys) + f" ({m['split']})")
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
