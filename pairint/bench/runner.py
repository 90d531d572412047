"""Running the registered bench cases (:mod:`pairint.bench.cases`) into ``bench.json`` and its table."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import cv2
import numpy as np
import scipy
import torch
from omegaconf import DictConfig, OmegaConf

from pairint.bench.cases import CASES, BenchContext, selected_cases
from pairint.bench.workloads import bench_workload
from pairint.bench.settings import BENCH_RANGES, BENCH_SETTINGS
from pairint.config import check_ranges
from pairint.inference.infer import set_threads
from pairint.io import atomic_write_json, output_dir

# conf/bench.yaml's own numeric and enumerated keys (on top of conf/infer.yaml's), checked before any timing

# report keys a case fills in (ctx.summary); null when that case was not among ``cases``
SUMMARY_KEYS = ("end_to_end_fps", "end_to_end_fps_mean", "end_to_end_ms_median", "end_to_end_stage_ms_median",
                "stage1_crowd_ms_median")


def machine_info() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"cpu_model": cpu, "load_average_1m_5m_15m": load, "cpu_cores": os.cpu_count(), "cpu_cores_usable": usable,
            "torch_threads": torch.get_num_threads(), "cv2_threads": cv2.getNumThreads(),
            "platform": platform.platform(), "python": sys.version.split()[0], "torch": torch.__version__,
            "opencv": cv2.__version__, "numpy": np.__version__, "scipy": scipy.__version__}


def run_bench(cfg: DictConfig) -> dict:
    """Every selected case's rows (see :mod:`pairint.bench`) as a dict ready for ``bench.json``."""
    names = selected_cases(cfg)  # a bad ``cases`` fails before the workload is read
    ctx = BenchContext(cfg, bench_workload(cfg))
    rows: list[dict] = []
    for name in names:
        rows += CASES[name](ctx)
    pipe = ctx.pipeline  # the models and the default config are reported whichever cases ran
    stage1, s1_note = ctx.stage1
    stage2, s2_note = ctx.stage2
    return {
        **{k: ctx.summary.get(k) for k in SUMMARY_KEYS},
        "rows": rows,
        "workload": {"source": ctx.workload.source, "width": ctx.width, "height": ctx.height, "persons": ctx.persons,
                     "pairs": int(len(ctx.ia)), "frames": ctx.frames, "warmup": ctx.warmup,
                     "distinct_images": len(ctx.workload.images), "fps": ctx.fps},
        "models": {"stage1": s1_note, "stage2": s2_note, "stage1_threshold": pipe.threshold},
        "default_config": {"flow": pipe.flow_config, "stage1_features": stage1.extra["config"]["features"],
                           "stage2_features": stage2.extra["config"]["features"]},
    }


def format_table(report: dict) -> str:
    lines = [f"pairint bench: {report['workload']['source']}, {report['workload']['persons']} persons "
             f"({report['workload']['pairs']} pairs) per frame",
             f"machine: {report['machine']['cpu_model']}, {report['machine']['cpu_cores_usable']} cores, "
             f"torch threads {report['machine']['torch_threads']}, cv2 threads {report['machine']['cv2_threads']}, "
             f"load average at start {_load(report['machine']['load_average_at_start'])}, "
             f"at end {_load(report['machine']['load_average_1m_5m_15m'])}",
             "", f"{'stage':<62} {'median ms':>10} {'p90 ms':>8} {'fps':>8} {'frames':>6}  note", "-" * 120]
    for r in report["rows"]:
        fps = f"{r['fps']:.0f}" if r["fps"] else "-"
        lines.append(f"{r['name']:<62} {r['median_ms']:>10.3f} {r['p90_ms']:>8.3f} {fps:>8} {r['frames']:>6}  {r['note']}")
    if report["end_to_end_fps"] is not None:  # the end_to_end case ran
        lines += ["", f"end-to-end FPS (default config, boxes given): {report['end_to_end_fps']:.1f} "
                  f"(median {report['end_to_end_ms_median']:.2f} ms; mean-based {report['end_to_end_fps_mean']:.1f})",
                  "end-to-end breakdown (median ms): " + ", ".join(
                      f"{k} {v:.3f}" for k, v in report["end_to_end_stage_ms_median"].items())]
    return "\n".join(lines)


def _load(values) -> str:
    return "/".join(f"{v:.1f}" for v in values) if values else "n/a"


def bench_command(cfg: DictConfig) -> str:
    """``pairint bench``: run, write ``out/bench.json``, return the table."""
    check_ranges(cfg, BENCH_RANGES, where=BENCH_SETTINGS)
    output_dir(cfg.out, "out", create=False)  # checked before the timings, written after them
    before = set_threads(cfg.threads)
    try:
        load_before = machine_info()["load_average_1m_5m_15m"]  # other work on the machine skews timings
        report = run_bench(cfg)
        report["machine"] = machine_info()
        report["machine"]["load_average_at_start"] = load_before
        report["config"] = OmegaConf.to_container(cfg, resolve=True)
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])
    out = Path(cfg.out)
    atomic_write_json(out / "bench.json", report)
    return format_table(report) + f"\nwrote {out / 'bench.json'}"
