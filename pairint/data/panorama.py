"""The seam of a 360-degree panorama: the horizontal period and the short way round it. Every horizontal
offset of two boxes, or of one track between frames, goes through here (features and the tracker alike)."""

from __future__ import annotations

import numpy as np


def seam_period(width: float | None, panoramic: bool) -> float | None:
    """The horizontal period of a 360-degree panorama (its width), None for an ordinary camera."""
    if not panoramic:
        return None
    if width is None or not width > 0:
        raise ValueError("a panoramic frame needs its width for the wrap-around distance")
    return float(width)


def wrapped_offset(x_to, x_from, period: float | None) -> np.ndarray:
    """``x_to - x_from``, the short way round the seam of a panorama ``period`` pixels wide (None: the plain
    difference). Every horizontal offset of two boxes, or of one track between frames, goes through here."""
    d = np.asarray(x_to, dtype=np.float64) - np.asarray(x_from, dtype=np.float64)
    return d if period is None else d - period * np.round(d / period)
