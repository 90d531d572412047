"""Small input files for the runtime's tests: a textured video whose content moves (so optical flow has
something to follow) and a MOT track file of two persons walking across it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def write_video(path: Path, n_frames: int, size=(96, 72)) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, size)
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
    for i in range(n_frames):
        writer.write(np.roll(base, i, axis=1))
    writer.release()
    return path


def write_mot(path: Path, n_frames: int, first_frame: int = 1) -> Path:
    rows = [f"{i},{k},{5 + 30 * k + i % 50 * 0.2:.1f},10,18,40,1" for i in range(first_frame, first_frame + n_frames)
            for k in (1, 2)]
    path.write_text("\n".join(rows) + "\n")
    return path
