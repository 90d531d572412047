"""``pairint bench``: measured per-stage latency and end-to-end FPS on the robot-sized workload.

The workload (:mod:`pairint.bench.workloads`) is ``width`` x ``height`` frames (648x486, the paper's robot
camera) with ``persons`` boxes each (10, so 45 pairs): PETS 2009 vtest.avi frames resized with their CVML
boxes scaled, the 10 lowest ids kept and missing persons padded with jittered copies of present ones; or the
demo scenes; or (``source=synthetic``) a moving random texture with moving boxes. Every row is the median (and
90th percentile) over ``frames`` frames after ``warmup`` frames. Torch and OpenCV threads are pinned from conf
(``threads``).

Rows (:mod:`pairint.bench.cases`, registered in the order they run; ``cases=[...]`` runs a subset): dense flow
for each backend x working scale (ego-motion compensation included), the Stage 1 and Stage 2 features, Stage 1
(+ grouping) on 45 pairs and on 100 persons (4,950 pairs), Stage 2 without and with an appearance backbone,
the HOG detector, the tracker, and the whole :class:`pairint.inference.pipeline.Pipeline` step (boxes given)
in the default configuration: ``end_to_end_fps`` = 1000 / its median milliseconds. Models are the configured
checkpoints when they exist, else untrained modules of the configured architecture (timing does not depend on
the weights; the output says which). :mod:`pairint.bench.runner` runs the cases and writes ``bench.json``.
"""

from __future__ import annotations

import importlib

# name -> submodule, imported on first use (PEP 562): `--check` reads pairint.bench.settings without torch
_EXPORTS = {
    "CASES": "cases", "BenchContext": "cases", "bench_case": "cases",
    "bench_command": "runner", "format_table": "runner", "machine_info": "runner", "run_bench": "runner",
    "row": "timing", "timed_ms": "timing",
    "WORKLOADS": "workloads", "Workload": "workloads", "bench_workload": "workloads", "padded_persons": "workloads",
    "workload": "workloads",
}
__all__ = ["CASES", "WORKLOADS", "BenchContext", "Workload", "bench_case", "bench_command", "bench_workload",
           "format_table", "machine_info", "padded_persons", "row", "run_bench", "timed_ms", "workload"]


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'pairint.bench' has no attribute {name!r}")
    return getattr(importlib.import_module(f"pairint.bench.{_EXPORTS[name]}"), name)
