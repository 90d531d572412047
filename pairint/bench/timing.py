"""Timing one callable over the workload's frames, and the table row it becomes."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def timed_ms(fn: Callable[[int], object], frames: int, warmup: int) -> np.ndarray:
    """Milliseconds of ``fn(i)`` for i = 0 .. warmup + frames - 1, warm-up calls left out."""
    out = np.empty(frames)
    for i in range(warmup + frames):
        t = time.perf_counter()
        fn(i)
        if i >= warmup:
            out[i - warmup] = (time.perf_counter() - t) * 1e3
    return out


def row(name: str, ms: np.ndarray, note: str = "") -> dict:
    """A ``bench.json`` row: median, 90th percentile and mean milliseconds, and the FPS of the median."""
    med = float(np.median(ms))
    return {"name": name, "median_ms": med, "p90_ms": float(np.percentile(ms, 90)), "mean_ms": float(ms.mean()),
            "fps": 1000.0 / med if med > 0 else None, "frames": int(len(ms)), "note": note}
