"""Stage 1: the 7-D geometric pair vector (reference notes §1.2), vectorised over all pairs of a frame.

The formulas and output order are the paper code's; image width/height and the panorama wrap come from the
frame (wrap only for 360-degree panoramas, never for ordinary cameras). Epsilons are placed symmetrically so
that f(A, B) == f(B, A) exactly.
"""

from __future__ import annotations

import numpy as np

from pairint.data.panorama import seam_period, wrapped_offset

STAGE1_FEATURE_NAMES: tuple[str, ...] = (
    "horizontal_gap_norm",
    "height_ratio",
    "ground_distance",
    "v_overlap",
    "area_ratio",
    "center_dist_norm",
    "vertical_gap",
)
EPS = 1e-6


def horizontal_center_distance(cx_a: np.ndarray, cx_b: np.ndarray, width: float, panoramic: bool) -> np.ndarray:
    """|cxA - cxB|, the short way round the seam for a panorama."""
    return np.abs(wrapped_offset(cx_a, cx_b, seam_period(width, panoramic)))


def stage1_pair_features(
    boxes: np.ndarray, ia: np.ndarray, ib: np.ndarray, width: float, height: float, panoramic: bool
) -> np.ndarray:
    """(M, 7) float32 features of the pairs (ia[k], ib[k]) of ``boxes`` (N, 4: x, y, w, h in pixels)."""
    boxes = np.asarray(boxes, dtype=np.float64)
    a, b = boxes[ia], boxes[ib]
    xa, ya, wa, ha = a.T
    xb, yb, wb, hb = b.T
    cxa, cya = xa + wa / 2, ya + ha / 2
    cxb, cyb = xb + wb / 2, yb + hb / 2
    dx = horizontal_center_distance(cxa, cxb, width, panoramic)
    dy = cya - cyb
    area_a, area_b = wa * ha, wb * hb
    v_inter = np.maximum(0.0, np.minimum(ya + ha, yb + hb) - np.maximum(ya, yb))
    out = np.stack(
        [
            (dx - (wa + wb) / 2) / width,
            np.minimum(ha, hb) / (np.maximum(ha, hb) + EPS),
            dx / width,
            v_inter / (np.minimum(ha, hb) + EPS),
            np.minimum(area_a, area_b) / (np.maximum(area_a, area_b) + EPS),
            np.sqrt(dx**2 + dy**2) / np.sqrt(area_a + area_b + EPS),
            np.abs(dy) / height,
        ],
        axis=1,
    )
    return out.astype(np.float32)


def normalised_center_distance(
    boxes: np.ndarray, ia: np.ndarray, ib: np.ndarray, width: float, panoramic: bool
) -> np.ndarray:
    """Centre distance over mean box height: the scale-free distance of the distance-threshold baseline."""
    boxes = np.asarray(boxes, dtype=np.float64)
    a, b = boxes[ia], boxes[ib]
    dx = horizontal_center_distance(a[:, 0] + a[:, 2] / 2, b[:, 0] + b[:, 2] / 2, width, panoramic)
    dy = (a[:, 1] + a[:, 3] / 2) - (b[:, 1] + b[:, 3] / 2)
    return np.sqrt(dx**2 + dy**2) / ((a[:, 3] + b[:, 3]) / 2)


STAGE2_BOX_FEATURE_NAMES: tuple[str, ...] = (
    "dist_over_height", "dist_over_width", "aspect_ratio", "relative_height", "relative_bottom",
)


def stage2_box_features(boxes: np.ndarray, ia: np.ndarray, ib: np.ndarray, image_height: float,
                        eps: float = 1e-5, clamp: tuple[float, float] = (-10.0, 10.0),
                        period: float | None = None) -> np.ndarray:
    """(M, 5) box-only terms of the Stage 2 10-D vector (its positions 0, 1, 5, 6, 7): centre distance over
    mean height and over mean width, mean aspect h/w, mean height and mean bottom over image height. They need
    no pixels, so they serve datasets without frames (CAVIAR) and the geometry-only ablation. ``period``: a
    panorama's width (distances the short way round the seam)."""
    boxes = np.asarray(boxes, dtype=np.float64)
    a, b = boxes[ia], boxes[ib]
    dist = np.hypot(wrapped_offset(a[:, 0] + a[:, 2] / 2, b[:, 0] + b[:, 2] / 2, period),
                    (a[:, 1] + a[:, 3] / 2) - (b[:, 1] + b[:, 3] / 2))
    mh = np.maximum((a[:, 3] + b[:, 3]) / 2, eps)
    mw = np.maximum((a[:, 2] + b[:, 2]) / 2, eps)
    aspect = (a[:, 3] / np.maximum(a[:, 2], eps) + b[:, 3] / np.maximum(b[:, 2], eps)) / 2
    hi = max(float(image_height), eps)
    bottom = ((a[:, 1] + a[:, 3]) + (b[:, 1] + b[:, 3])) / 2
    out = np.stack([dist / mh, dist / mw, aspect, mh / hi, bottom / hi], 1)
    return np.clip(out, *clamp).astype(np.float32)
