"""Stage 1 pair cues that do not change with image size, resolution or person scale.

Everything in pixels is divided by a box height (the one length every person box carries at the person's
own scale), motion is per second, and ground cues are in metres / m/s. So scaling every box and the image
by any factor, or translating the scene, leaves every value unchanged; swapping a and b too (every cue
is symmetric).

:func:`scale_free_pair_features` is vectorised over index pairs (ia[k], ib[k]) of one frame's boxes;
:class:`TimeClose` is the small streaming helper behind the "how long have they stayed close" cue.
"""

from __future__ import annotations

import logging
from collections.abc import Hashable, Sequence
from typing import NamedTuple

import numpy as np

from pairint.data.panorama import seam_period, wrapped_offset
from pairint.data.schema import TIME_EPS_S
from pairint.features.geometry import horizontal_center_distance

log = logging.getLogger(__name__)
_WARNED_GAPS: set[float] = set()  # TimeClose gaps already warned about: once per process, not once per scene
SPARSE_STEPS = 3  # TimeClose warns after this many frame steps in a row longer than its gap

# Every cue this module can produce, in column order. Columns whose inputs are not given are left out.
SCALE_FREE_FEATURE_NAMES: tuple[str, ...] = (
    "gap_over_height",            # horizontal gap between the boxes (negative when they overlap) / mean height
    "center_dist_over_height",    # centre distance / mean height
    "log_center_dist_over_height",  # log(centre distance / mean height + LOG_FLOOR)
    "log_center_dist_over_width",   # log(centre distance / mean width + LOG_FLOOR)
    "foot_diff_over_height",      # |bottom edge a - bottom edge b| / mean height: a depth-difference cue
    "abs_log_height_ratio",       # |log(h_a / h_b)|: another depth-difference cue
    "v_overlap",                  # vertical intersection of the boxes / the smaller height
    "log_aspect",                 # mean of log(h / w) of the two boxes: the view (upright ~1, from overhead < 0)
    "log_nn_ratio",               # log of the pair's distance over the larger of its two persons' nearest-neighbour
                                  # distances (in mean box heights): 0 when one is the other's nearest neighbour,
                                  # > 0 when both have someone closer; relative, so it adapts to the crowd's density.
                                  # It reads every box of the frame: detections a tracker has not confirmed yet
                                  # are not in the stream's frames but are in the labelled ones
    "velocity_diff_heights_per_s",  # |v_a - v_b| of the image velocities, in box heights per second
    "heading_alignment",          # cosine between the two motion directions; 0 when either is still
    "still_count",                # how many of the two are still (0, 1, 2): tells a still pair's 0 alignment
                                  # from two walkers crossing at right angles, which an additive network cannot
    "closing_heights_per_s",      # how fast the two approach each other (their distance's rate of fall), mean box
                                  # heights per second; < 0 when they part
    "facing_min",                 # the smaller of the two cosines between a person's motion and the direction to the
                                  # other (0 for a still person): two walking up to each other read ~1, a passer-by
                                  # heading at someone who walks on reads ~0
    "ground_distance_m",          # distance of the ground positions, metres
    "ground_velocity_diff_mps",   # |v_a - v_b| on the ground, m/s
    "time_close_s",               # seconds the two have stayed close (TimeClose), capped
)
BOX_FEATURES = SCALE_FREE_FEATURE_NAMES[:9]
# The box cues of checkpoints written before the log / aspect cues existed (features.box_columns unset).
LEGACY_BOX_FEATURES = ("gap_over_height", "center_dist_over_height", "foot_diff_over_height",
                       "abs_log_height_ratio", "v_overlap")
# Distances in log units: a camera looking down shortens boxes and stretches every distance in box heights
# by a factor, which the log turns into a shift a linear layer can absorb; the floor keeps touching pairs finite.
LOG_FLOOR = 0.05
EPS = 1e-9


class NamedFeatures(NamedTuple):
    """(M, K) float64 values with their K column names (a subset of SCALE_FREE_FEATURE_NAMES, in order)."""

    values: np.ndarray
    names: tuple[str, ...]

    def column(self, name: str) -> np.ndarray:
        if name not in self.names:
            raise KeyError(f"feature {name!r} not computed (have {list(self.names)})")
        return self.values[:, self.names.index(name)]


def heading_alignment(vel_a: np.ndarray, vel_b: np.ndarray, still_speed: float) -> np.ndarray:
    """Cosine of the angle between the two velocity vectors (M, 2); 0 where either speed <= still_speed
    (a standing person has no heading, and noise on a tiny velocity would give a random cosine)."""
    vel_a, vel_b = np.asarray(vel_a, dtype=np.float64), np.asarray(vel_b, dtype=np.float64)
    sa, sb = np.linalg.norm(vel_a, axis=1), np.linalg.norm(vel_b, axis=1)
    moving = (sa > still_speed) & (sb > still_speed)
    cos = np.einsum("ij,ij->i", vel_a, vel_b) / np.maximum(sa * sb, EPS)
    return np.where(moving, np.clip(cos, -1.0, 1.0), 0.0)


def still_count(vel_a: np.ndarray, vel_b: np.ndarray, still_speed: float) -> np.ndarray:
    """How many of the two persons of each pair move at or below ``still_speed`` (0, 1 or 2)."""
    slow_a = np.linalg.norm(np.asarray(vel_a, dtype=np.float64), axis=1) <= still_speed
    slow_b = np.linalg.norm(np.asarray(vel_b, dtype=np.float64), axis=1) <= still_speed
    return slow_a.astype(np.float64) + slow_b


def approach_cues(a_to_b: np.ndarray, vel_a: np.ndarray, vel_b: np.ndarray, heading_a: np.ndarray,
                  heading_b: np.ndarray, still_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """(closing rate, facing min) of pairs (M rows): the rate at which their distance falls, from b's offset
    from a and the velocities (M, 2) in one unit (mean box heights and mean box heights per second, or metres
    and m/s); and min(cos(heading_a, b - a), cos(heading_b, a - b)), where a heading (M, 2) at or below
    ``still_speed`` gives 0 (a still person has no heading). The headings may be in each person's own unit (a
    cosine does not change with a positive scale), so ``still_speed`` judges stillness as
    :func:`heading_alignment` does."""
    rel = np.asarray(a_to_b, dtype=np.float64)
    unit = rel / np.maximum(np.linalg.norm(rel, axis=1), EPS)[:, None]
    closing = np.einsum("ij,ij->i", np.asarray(vel_a, dtype=np.float64) - np.asarray(vel_b, dtype=np.float64), unit)

    def facing(heading, toward):
        heading = np.asarray(heading, dtype=np.float64)
        speed = np.linalg.norm(heading, axis=1)
        cos = np.einsum("ij,ij->i", heading, toward) / np.maximum(speed, EPS)
        return np.where(speed > still_speed, np.clip(cos, -1.0, 1.0), 0.0)

    return closing, np.minimum(facing(heading_a, unit), facing(heading_b, -unit))


def _log_nn_ratio(boxes: np.ndarray, ia: np.ndarray, ib: np.ndarray, pair_dist: np.ndarray, width: float | None,
                  panoramic: bool) -> np.ndarray:
    """log((d_ab + f) / (max(nn_a, nn_b) + f)) with d in mean box heights and nn_x the distance from x to the
    nearest other person of the frame (all N boxes, not only the pairs asked for); f = LOG_FLOOR."""
    n = len(boxes)
    if n < 2 or len(ia) == 0:
        return np.zeros(len(ia))
    cx, cy, h = boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2, boxes[:, 3]
    dx = horizontal_center_distance(cx[:, None], cx[None, :], width, panoramic)
    d = np.hypot(dx, cy[:, None] - cy[None, :]) / ((h[:, None] + h[None, :]) / 2)
    np.fill_diagonal(d, np.inf)
    nn = d.min(axis=1)
    return np.log(pair_dist + LOG_FLOOR) - np.log(np.maximum(nn[ia], nn[ib]) + LOG_FLOOR)


def scale_free_pair_features(
    boxes: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    *,
    width: float | None = None,
    panoramic: bool = False,
    velocities_hps: np.ndarray | None = None,
    ground: np.ndarray | None = None,
    ground_velocities: np.ndarray | None = None,
    time_close_s: np.ndarray | None = None,
    still_heights_per_s: float = 0.1,
    still_mps: float = 0.2,
) -> NamedFeatures:
    """Scale-free cues of the pairs (ia[k], ib[k]).

    ``boxes`` (N, 4) x, y, w, h in pixels (x, y top-left), or None when only ground inputs are given;
    ``velocities_hps`` (N, 2) image velocities in box heights per second (a person's pixel velocity over
    its own box height); ``ground`` (N, 2) metres and ``ground_velocities`` (N, 2) m/s; ``time_close_s``
    (M,) from :class:`TimeClose`. ``width`` is needed only for a panorama (the short way round the seam).
    The heading comes from the ground velocities when given, else from the image velocities.
    """
    ia, ib = np.asarray(ia, dtype=np.int64), np.asarray(ib, dtype=np.int64)
    if ia.shape != ib.shape or ia.ndim != 1:
        raise ValueError(f"ia and ib must be 1-D and of one length, got shapes {ia.shape} and {ib.shape}")
    cols: dict[str, np.ndarray] = {}
    if boxes is not None:
        boxes = np.asarray(boxes, dtype=np.float64)
        if boxes.ndim != 2 or boxes.shape[1] != 4:
            raise ValueError(f"boxes must be (N, 4) x, y, w, h, got shape {boxes.shape}")
        if len(boxes) and np.any(boxes[:, 2:] <= 0):
            raise ValueError("boxes must have positive heights and widths")
        a, b = boxes[ia], boxes[ib]
        xa, ya, wa, ha = a.T
        xb, yb, wb, hb = b.T
        mean_h = (ha + hb) / 2
        # a's horizontal offset from b, the short way round a panorama's seam; its size is every distance's
        sdx = wrapped_offset(xa + wa / 2, xb + wb / 2, seam_period(width, panoramic))
        dx = np.abs(sdx)
        dy = (ya + ha / 2) - (yb + hb / 2)
        v_inter = np.maximum(0.0, np.minimum(ya + ha, yb + hb) - np.maximum(ya, yb))
        cols["gap_over_height"] = (dx - (wa + wb) / 2) / mean_h
        dist = np.hypot(dx, dy)
        cols["center_dist_over_height"] = dist / mean_h
        cols["log_center_dist_over_height"] = np.log(dist / mean_h + LOG_FLOOR)
        cols["log_center_dist_over_width"] = np.log(dist / ((wa + wb) / 2) + LOG_FLOOR)
        cols["foot_diff_over_height"] = np.abs((ya + ha) - (yb + hb)) / mean_h
        cols["abs_log_height_ratio"] = np.abs(np.log(ha / hb))
        cols["v_overlap"] = v_inter / np.minimum(ha, hb)
        cols["log_aspect"] = (np.log(ha / wa) + np.log(hb / wb)) / 2
        cols["log_nn_ratio"] = _log_nn_ratio(boxes, ia, ib, dist / mean_h, width, panoramic)
    if velocities_hps is not None:
        vel = np.asarray(velocities_hps, dtype=np.float64)
        cols["velocity_diff_heights_per_s"] = np.linalg.norm(vel[ia] - vel[ib], axis=1)
    if ground_velocities is not None:
        gvel = np.asarray(ground_velocities, dtype=np.float64)
        cols["heading_alignment"] = heading_alignment(gvel[ia], gvel[ib], still_mps)
        cols["still_count"] = still_count(gvel[ia], gvel[ib], still_mps)
    elif velocities_hps is not None:
        cols["heading_alignment"] = heading_alignment(vel[ia], vel[ib], still_heights_per_s)
        cols["still_count"] = still_count(vel[ia], vel[ib], still_heights_per_s)
    if velocities_hps is not None and boxes is not None:
        # b's offset from a in mean box heights. The image velocities are in each track's own heights per
        # second (its mean height over the velocity window): times the current height gives pixels per second,
        # close enough where a height changes slowly
        a_to_b = -np.stack([sdx, dy], axis=1) / mean_h[:, None]
        cols["closing_heights_per_s"], cols["facing_min"] = approach_cues(
            a_to_b, vel[ia] * (ha / mean_h)[:, None], vel[ib] * (hb / mean_h)[:, None], vel[ia], vel[ib],
            still_heights_per_s)
    if ground is not None:
        g = np.asarray(ground, dtype=np.float64)
        cols["ground_distance_m"] = np.linalg.norm(g[ia] - g[ib], axis=1)
    if ground_velocities is not None:
        cols["ground_velocity_diff_mps"] = np.linalg.norm(gvel[ia] - gvel[ib], axis=1)
    if time_close_s is not None:
        tc = np.asarray(time_close_s, dtype=np.float64)
        if tc.shape != ia.shape:
            raise ValueError(f"time_close_s must have one value per pair ({ia.shape}), got {tc.shape}")
        cols["time_close_s"] = tc
    if not cols:
        raise ValueError("nothing to compute: give boxes and/or ground inputs")
    names = tuple(n for n in SCALE_FREE_FEATURE_NAMES if n in cols)
    values = np.stack([cols[n] for n in names], axis=1) if len(ia) else np.zeros((0, len(names)))
    return NamedFeatures(values, names)


class TimeClose:
    """Streaming "how long have these two stayed close": per unordered pair key, the seconds since the
    start of its current run of close frames, capped at ``cap_s``.

    ``update(time, keys, close)`` takes the pairs present in one frame with a boolean "close now" (the
    caller decides what close means: within k metres, or within k mean box heights) and returns, per
    pair, ``time - run start`` while close (0 on the first close frame) and 0 when not close. A pair
    missing from a frame keeps its run if it reappears within ``max_gap_s`` (a missed detection), and
    loses it otherwise. Times must not go backwards. Frames further apart than ``max_gap_s`` restart every
    run, so the cue stays 0: SPARSE_STEPS such steps in a row are warned about, once per process and gap (a
    single long step is a stretch without pairs, not sparse frames).
    """

    def __init__(self, cap_s: float = 10.0, max_gap_s: float = 1.0) -> None:
        if cap_s <= 0 or max_gap_s < 0:
            raise ValueError(f"cap_s must be > 0 and max_gap_s >= 0, got {cap_s}, {max_gap_s}")
        self.cap_s, self.max_gap_s = float(cap_s), float(max_gap_s)
        self._run_start: dict[Hashable, float] = {}
        self._last_seen: dict[Hashable, float] = {}
        self._time = -np.inf
        self._long_steps = 0  # updates in a row further apart than max_gap_s

    def update(self, time: float, keys: Sequence[Hashable], close: np.ndarray) -> np.ndarray:
        time = float(time)
        if time < self._time:
            raise ValueError(f"TimeClose: time went backwards ({time} after {self._time})")
        # one long step is a stretch without pairs; several in a row are frames sparser than the gap
        self._long_steps = self._long_steps + 1 if time - self._time > self.max_gap_s + TIME_EPS_S else 0
        if self._long_steps >= SPARSE_STEPS and self.max_gap_s not in _WARNED_GAPS:
            _WARNED_GAPS.add(self.max_gap_s)
            log.warning("time close: frames %.3g s apart, more than its gap of %.3g s (features.time_close_gap_s): "
                        "close runs restart at every frame", time - self._time, self.max_gap_s)
        self._time = time
        close = np.asarray(close, dtype=bool)
        if len(keys) != len(close):
            raise ValueError(f"TimeClose: {len(keys)} keys but {len(close)} close flags")
        out = np.zeros(len(keys), dtype=np.float64)
        for k, (key, is_close) in enumerate(zip(keys, close.tolist())):
            if not is_close:
                self._run_start.pop(key, None)
                self._last_seen.pop(key, None)
                continue
            last = self._last_seen.get(key)
            if key not in self._run_start or last is None or time - last > self.max_gap_s + TIME_EPS_S:
                self._run_start[key] = time
            self._last_seen[key] = time
            out[k] = min(time - self._run_start[key], self.cap_s)
        self._forget(time)
        return out

    def _forget(self, time: float) -> None:
        """Drop runs not seen for longer than max_gap_s, so memory stays bounded over a long stream."""
        stale = [k for k, t in self._last_seen.items() if time - t > self.max_gap_s + TIME_EPS_S]
        for k in stale:
            del self._last_seen[k]
            self._run_start.pop(k, None)
