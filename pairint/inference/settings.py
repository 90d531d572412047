"""The ranges of `pairint infer`'s and the Pipeline's settings, in a module without torch or OpenCV, so the
command line checks them before it loads either (``pairint infer max_frames=abc`` answers at once)."""

from __future__ import annotations

import dataclasses

from pairint.config import OneOf, Range, check_ranges
from pairint.perception.iou_tracker import TrackerConfig

# The Pipeline's settings and their ranges (checked when a Pipeline is built; `pairint infer` checks the same
# keys under ``pipeline.`` before it loads torch).
TRACKER_RANGES = {f.name: f.metadata["check"] for f in dataclasses.fields(TrackerConfig)}  # declared once, there
PIPELINE_RANGES = {
    "threshold": Range(0, 1),
    "smoothing_s": Range(0, 3600),
    "type_smoothing_s": Range(0, 3600),
    "min_group_size": Range(2, integer=True, required=True),
    "group_memory_s": Range(0, required=True),
    "image_width": Range(1, integer=True),
    "image_height": Range(1, integer=True),
    "focal_px": Range(0, open_lo=True),
    "fps": Range(0, 10_000, open_lo=True),
    "invalid": OneOf("error", "skip"),
    "box_margin": Range(0, 1000),
    "restart_after_s": Range(0, open_lo=True),
    "flow.scale": Range(0, 4, open_lo=True),
    **{f"tracker.{k}": v for k, v in TRACKER_RANGES.items()},
}


# conf/infer.yaml's numeric and enumerated keys, checked before torch loads (conf/bench.yaml adds its own)
INFER_RANGES = {
    "start_frame": Range(0, integer=True, required=True),
    "max_frames": Range(1, integer=True),
    "fps": Range(0, 10_000, open_lo=True),
    "boxes_min_confidence": Range(),
    "track": OneOf("auto", "always"),
    "video_segment_frames": Range(1, integer=True, required=True),
    "threads.torch": Range(0, 1024, integer=True),
    "threads.cv2": Range(0, 1024, integer=True),
    "viz.thickness": Range(1, 100, integer=True),
    "viz.font_scale": Range(0, 100, open_lo=True),
    "viz.group_padding": Range(0, 10),
    "offline.window_s": Range(0, 3600, open_lo=True),
    "offline.threshold": Range(0, 1),
    "offline.type_window_s": Range(0, 3600),
    **{f"pipeline.{k}": v for k, v in PIPELINE_RANGES.items() if k != "flow.scale"},
    "flow.scale": Range(0, 4, open_lo=True),
}
# where a bad value came from, for the message
INFER_SETTINGS = "pairint infer's settings (conf/infer.yaml and the command line)"


def check_infer_settings(cfg) -> None:
    """``pairint infer``'s settings in range, and none that it would not read (the command line checks them
    before torch loads, :func:`pairint.inference.infer.infer_command` again for callers of the API)."""
    check_ranges(cfg, INFER_RANGES, where=INFER_SETTINGS)
    if (cfg.get("pipeline") or {}).get("fps") is not None:  # infer gives step() each frame's time
        raise ValueError(f"pipeline.fps={cfg.pipeline.fps}: pairint infer times frames by their position and fps= "
                         "(else the box file's config, else the video header); set fps=... instead")
