"""The paper's Table I grid: Stage 2 over feature sets x backbones x seeds, scored on one split, written as a
markdown table (mean +- std over seeds, params, FLOPs) with every run in MLflow under one parent run."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pairint.config import load_config
from pairint.io import atomic_write_json, atomic_write_text
from pairint.progress import Progress, status
from pairint.tasks.metafile import Entry, person_cues_tag, update_metafile
from pairint.tasks.stage2 import evaluate_stage2, train_stage2
from pairint.training.mlflow_logging import parent_run

log = logging.getLogger(__name__)
METRICS = ("accuracy", "mpca", "macro_f1")


def flow_settings(cfg: DictConfig) -> list[tuple[str, float]]:
    """(backend, scale) of every ``flows`` entry; none given: conf/stage2.yaml's default flow alone."""
    flows = cfg.get("flows") or []
    out = []
    for i, f in enumerate(flows):
        if "backend" not in f or "scale" not in f:
            raise ValueError(f"ablation flows[{i}]: expected {{backend: dis|farneback, scale: S}}, got {f!r}")
        out.append((str(f.backend), float(f.scale)))
    return out or [(None, None)]


def flow_label(backend, scale) -> str:
    return "" if backend is None else f"{backend} x{scale:g}"


def ablation_rows(cfg: DictConfig) -> list[tuple[str, str, str]]:
    """(backbone, feature set, flow label) rows; with a backbone also the appearance-only row (feature set
    none). Rows with motion run once per ``flows`` entry; rows without it once (flow does not change them)."""
    rows = []
    flows = [flow_label(*f) for f in flow_settings(cfg)]
    for bb in cfg.backbones:
        sets = [str(s) for s in cfg.feature_sets]
        if str(bb) != "none" and cfg.appearance_only:
            sets = ["none", *sets]
        for fs in sets:
            rows += [(str(bb), fs, fl) for fl in (flows if fs in ("motion", "both") else flows[:1])]
    return rows


def run_config(cfg: DictConfig, backbone: str, feature_set: str, seed: int, out: Path,
               flow: str = "") -> DictConfig:
    features = "both" if feature_set == "none" else feature_set
    flow_ov = []
    if flow:
        backend, scale = flow.split(" x")
        flow_ov = [f"flow={backend}", f"flow.scale={float(scale)}"]
    run = load_config("stage2", [f"backbone={backbone}", f"features={features}", f"seed={seed}",
                                 f"out={out}", *flow_ov, *[str(o) for o in cfg.stage2_overrides]])
    run.data = cfg.data  # the ablation's dataset, as composed (root and splits included)
    run.features.set = feature_set
    run.data.split = str(cfg.split)
    return run


def run_ablation(cfg: DictConfig) -> str:
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config("stage2", [str(o) for o in cfg.stage2_overrides])
    base_features = OmegaConf.to_container(base.features, resolve=True)  # as run_config's, less the set
    results: dict[tuple[str, str, str], list[dict]] = {}
    cells = [(backbone, fs, flow, int(seed)) for backbone, fs, flow in ablation_rows(cfg) for seed in cfg.seeds]
    best_name, best_f1 = None, -1.0
    # one line per run (its score, the best so far, ETA) between the runs' epoch lines
    done = Progress("ablation", total=len(cells), unit="run", interval_s=0, quiet_s=0, lines=True, done_line=False)
    with parent_run(base, f"ablation-{cfg.data.name}", {"kind": "ablation"}) as (client, parent_id), done:
        for backbone, fs, flow, seed in cells:
            tag = f"-{flow.replace(' ', '')}" if flow and fs in ("motion", "both") else ""
            run_dir = out / f"{backbone}-{fs}{tag}-seed{seed}"
            status(f"[ablation] run {done.n + 1}/{len(cells)}: {run_dir.name}")
            run = run_config(cfg, backbone, fs, seed, run_dir, flow)
            val = train_stage2(run, parent_run_id=parent_id)
            run.checkpoint = str(run_dir / "best.ckpt")
            run.out = str(run_dir / "eval")
            test = evaluate_stage2(run)
            test["mlflow_run_id"] = val.get("mlflow_run_id")
            results.setdefault((backbone, fs, flow), []).append(test)
            if float(test["macro_f1"]) > best_f1:
                best_name, best_f1 = run_dir.name, float(test["macro_f1"])
            done.update(1, note=f"{run_dir.name}: {cfg.split} macro F1 {float(test['macro_f1']):.3f}; "
                                f"best {best_name} {best_f1:.3f}")
        table = ablation_table(results, str(cfg.split))
        md = out / "ablation.md"
        atomic_write_text(md, table)
        atomic_write_json(out / "ablation.json", {f"{b}|{f}|{fl}": r for (b, f, fl), r in results.items()})
        if client is not None:
            client.log_artifact(parent_id, str(md))
    if not cfg.get("metafile"):  # metafile=null: a trial run leaves the tracked table as it is
        return table
    update_metafile(Path(cfg.metafile), [
        Entry(name=row_name(cfg, b, f, fl, base_features),
              config=f"conf/stage2.yaml backbone={b} features.set={f} data={cfg.data.name}" + _flow_args(f, fl),
              params=int(r[0]["params"]), flops=int(r[0]["flops_per_pair"]),
              metrics={m: round(float(np.mean([x[m] for x in r])), 4) for m in METRICS},
              split=f"{cfg.data.name}:{cfg.split}", mlflow_run=str(r[0].get("mlflow_run_id")),
              command=str(cfg.get("command") or f"pairint ablation data={cfg.data.name}"),
              notes=seeds_note(cfg.seeds) if len(r) > 1 else "")
        for (b, f, fl), r in results.items()])
    return table


def seeds_note(seeds) -> str:
    """A row's metrics are the seeds' mean while its MLflow run is the first seed's: the table says so."""
    return f"mean over seeds {'/'.join(str(s) for s in seeds)}; MLflow run of seed {seeds[0]}"


def row_name(cfg: DictConfig, backbone: str, feature_set: str, flow: str, base_features: dict) -> str:
    """The metafile name of one cell of the grid: backbone, feature set, person cues, flow where the grid
    has several, and the dataset where it is not the demo (whose rows keep their names; another dataset's must
    not replace them)."""
    return (f"stage2-{backbone}-{feature_set}"
            + person_cues_tag({**base_features, "set": feature_set}, bool(cfg.data.get("has_frames", True)))
            + _flow_suffix(feature_set, flow, len(flow_settings(cfg)))
            + ("" if str(cfg.data.name) == "demo" else f"-{cfg.data.name}"))


def _flow_suffix(feature_set: str, flow: str, n_flows: int) -> str:
    """Metafile names say which flow a motion row used when the ablation compares several."""
    if not flow or feature_set not in ("motion", "both") or n_flows < 2:
        return ""
    return "-" + flow.replace(" x", "").replace(".", "")


def _flow_args(feature_set: str, flow: str) -> str:
    if not flow or feature_set not in ("motion", "both"):
        return ""
    backend, scale = flow.split(" x")
    return f" flow={backend} flow.scale={scale}"


def ablation_table(results: dict[tuple[str, str, str], list[dict]], split: str) -> str:
    head = ("| appearance | geometry | motion | flow | params | FLOPs/pair | " + " | ".join(METRICS) +
            " | seeds |\n|---|---|---|---|---|---|" + "---|" * len(METRICS) + "---|\n")
    lines = []
    for (bb, fs, flow), runs in results.items():
        geo = "✓" if fs in ("geometry", "both") else ""
        mot = "✓" if fs in ("motion", "both") else ""
        app = bb if bb != "none" else ""
        cells = []
        for m in METRICS:
            v = np.array([r[m] for r in runs], dtype=float)
            cells.append(f"{100 * v.mean():.1f} ± {100 * v.std():.1f}")
        fl = flow if mot else ""
        lines.append(f"| {app} | {geo} | {mot} | {fl} | {runs[0]['params']:,} | {runs[0]['flops_per_pair']:,} | "
                     + " | ".join(cells) + f" | {len(runs)} |")
    return f"Stage 2 on the {split} split (mean ± std over seeds, %):\n\n" + head + "\n".join(lines) + "\n"
