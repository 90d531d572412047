"""``pairint bench`` settings' ranges (conf/bench.yaml), importable without torch: ``--check`` says a bad value
before the bench loads anything."""

from __future__ import annotations

from pairint.config import OneOf, Range
from pairint.inference.settings import INFER_RANGES

BENCH_SETTINGS = "conf/bench.yaml"
BENCH_RANGES = {
    **INFER_RANGES,
    "source": OneOf("auto", "vtest", "demo", "synthetic"),
    "width": Range(16, 16384, integer=True, required=True),
    "height": Range(16, 16384, integer=True, required=True),
    "persons": Range(1, 10_000, integer=True, required=True),
    "jitter": Range(0, 10, required=True),
    "seed": Range(integer=True),
    "frames": Range(1, integer=True, required=True),
    "warmup": Range(0, integer=True, required=True),
    "max_images": Range(2, integer=True, required=True),
    "detector_frames": Range(1, integer=True, required=True),
    "backbone_frames": Range(1, integer=True, required=True),
    "crowd_persons": Range(2, 100_000, integer=True, required=True),
    "flow_grid.scales": Range(0, 4, open_lo=True),
}
