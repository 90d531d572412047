"""The paper's Table I grid: Stage 2 over feature sets x backbones x seeds, scored on one split, written as a
markdown table (mean +- std over seeds, params, FLOPs) with every run in MLflow under one parent run."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from pairint.config import load_config
from pairint.io import atomic_write_json, atomic_write_text
from pairint.tasks.metafile import Entry, update_metafile
from pairint.tasks.stage2 import evaluate_stage2, train_stage2
from pairint.training.mlflow_logging import parent_run

log = logging.getLogger(__name__)
METRICS = ("accuracy", "mpca", "macro_f1")


def ablation_rows(cfg: DictConfig) -> list[tuple[str, str]]:
    """(backbone, feature set) rows; with a backbone also the appearance-only row (feature set none)."""
    rows = []
    for bb in cfg.backbones:
        sets = [str(s) for s in cfg.feature_sets]
        if str(bb) != "none" and cfg.appearance_only:
            sets = ["none", *sets]
        rows += [(str(bb), fs) for fs in sets]
    return rows


def run_config(cfg: DictConfig, backbone: str, feature_set: str, seed: int, out: Path) -> DictConfig:
    features = "both" if feature_set == "none" else feature_set
    run = load_config("stage2", [f"backbone={backbone}", f"features={features}", f"seed={seed}",
                                 f"out={out}", *[str(o) for o in cfg.stage2_overrides]])
    run.data = cfg.data  # the ablation's dataset, as composed (root and splits included)
    run.features.set = feature_set
    run.data.split = str(cfg.split)
    return run


def run_ablation(cfg: DictConfig) -> str:
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config("stage2", [str(o) for o in cfg.stage2_overrides])
    results: dict[tuple[str, str], list[dict]] = {}
    with parent_run(base, f"ablation-{cfg.data.name}", {"kind": "ablation"}) as (client, parent_id):
        for backbone, fs in ablation_rows(cfg):
            for seed in cfg.seeds:
                run_dir = out / f"{backbone}-{fs}-seed{seed}"
                run = run_config(cfg, backbone, fs, int(seed), run_dir)
                val = train_stage2(run, parent_run_id=parent_id)
                run.checkpoint = str(run_dir / "best.ckpt")
                run.out = str(run_dir / "eval")
                test = evaluate_stage2(run)
                test["mlflow_run_id"] = val.get("mlflow_run_id")
                results.setdefault((backbone, fs), []).append(test)
        table = ablation_table(results, str(cfg.split))
        md = out / "ablation.md"
        atomic_write_text(md, table)
        atomic_write_json(out / "ablation.json", {f"{b}|{f}": r for (b, f), r in results.items()})
        if client is not None:
            client.log_artifact(parent_id, str(md))
    update_metafile(Path(cfg.metafile), [
        Entry(name=f"stage2-{b}-{f}", config=f"conf/stage2.yaml backbone={b} features.set={f} data={cfg.data.name}",
              params=int(r[0]["params"]), flops=int(r[0]["flops_per_pair"]),
              metrics={m: round(float(np.mean([x[m] for x in r])), 4) for m in METRICS},
              split=f"{cfg.data.name}:{cfg.split}", mlflow_run=str(r[0].get("mlflow_run_id")),
              command=str(cfg.get("command") or f"pairint ablation data={cfg.data.name}"))
        for (b, f), r in results.items()])
    return table


def ablation_table(results: dict[tuple[str, str], list[dict]], split: str) -> str:
    head = ("| appearance | geometry | motion | params | FLOPs/pair | " + " | ".join(METRICS) +
            " | seeds |\n|---|---|---|---|---|" + "---|" * len(METRICS) + "---|\n")
    lines = []
    for (bb, fs), runs in results.items():
        geo = "✓" if fs in ("geometry", "both") else ""
        mot = "✓" if fs in ("motion", "both") else ""
        app = bb if bb != "none" else ""
        cells = []
        for m in METRICS:
            v = np.array([r[m] for r in runs], dtype=float)
            cells.append(f"{100 * v.mean():.1f} ± {100 * v.std():.1f}")
        lines.append(f"| {app} | {geo} | {mot} | {runs[0]['params']:,} | {runs[0]['flops_per_pair']:,} | "
                     + " | ".join(cells) + f" | {len(runs)} |")
    return f"Stage 2 on the {split} split (mean ± std over seeds, %):\n\n" + head + "\n".join(lines) + "\n"
