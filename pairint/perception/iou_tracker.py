"""Person tracking for boxes without identities (detector output): IoU matching with the Hungarian
algorithm (scipy's linear_sum_assignment) against constant-velocity predictions.

Each track keeps its last box and a smoothed velocity of the box centre and size, per second. Every frame
the tracks are moved by their velocity (times the seconds since they were last matched), detections are
assigned to them maximising total IoU, and a pair is accepted at IoU >= ``min_iou`` or with a centre within
``max_center_jump`` box heights of the prediction (any track: it is what lets a track too young to have a
velocity catch a fast walker; kept for all, as limiting it to young tracks traded fewer id changes for more
broken tracks on the demo's boxes). A new track is
*tentative* until it has been matched ``confirm_hits`` frames in a row; a tentative track that misses a
frame is dropped, a confirmed one once it has gone unmatched for more than ``max_coast_s`` seconds (time,
not frames: the same setting holds at 7 fps and at 30). Only confirmed tracks
matched in the current frame are reported, so ids are given out at confirmation (no id is wasted on a
one-frame false detection). Memory is bounded by ``max_tracks``: coasting tracks are forgotten first, and a
frame with more detections than ``max_tracks`` is an error (``invalid="error"``) or, with ``invalid="skip"``,
its detections past the first ``max_tracks`` are left out, counted and logged, never cut without a word.
On a 360-degree panorama (``period``: its width) a person walking across the seam keeps its track: overlaps,
centre jumps and velocities are taken the short way round.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from pairint.config import Range, build_section, setting
from pairint.data.panorama import wrapped_offset
from pairint.data.schema import TIME_EPS_S, DataError, invalid_policy

log = logging.getLogger(__name__)


def _checked_boxes(boxes, what: str = "boxes") -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64)
    if b.size == 0:
        return np.zeros((0, 4), dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"{what} must be an (N, 4) array of x, y, w, h, got shape {b.shape}")
    if not np.isfinite(b).all():
        raise ValueError(f"{what} contain a non-finite value")
    if (b[:, 2] <= 0).any() or (b[:, 3] <= 0).any():
        raise ValueError(f"{what} contain a box with zero or negative width/height")
    return b


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) intersection over union of x, y, w, h boxes."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    ax1, ay1, ax2, ay2 = a[:, 0:1], a[:, 1:2], a[:, 0:1] + a[:, 2:3], a[:, 1:2] + a[:, 3:4]
    bx1, by1, bx2, by2 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    iw = np.clip(np.minimum(ax2, bx2) - np.maximum(ax1, bx1), 0, None)
    ih = np.clip(np.minimum(ay2, by2) - np.maximum(ay1, by1), 0, None)
    inter = iw * ih
    union = (a[:, 2:3] * a[:, 3:4]) + (b[:, 2] * b[:, 3]) - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


MIN_VELOCITY_DT = 0.005  # seconds: frames closer than this update a track's box, not its velocity


@dataclass
class _Track:
    track_id: int | None  # None while tentative
    state: np.ndarray  # cx, cy, w, h
    velocity: np.ndarray  # per second, same order
    seen_at: float  # time of the last match, seconds
    hits: int = 1
    misses: int = 0  # frames since the last match

    def predicted_box(self, time: float) -> np.ndarray:
        cx, cy, w, h = self.state + self.velocity * (time - self.seen_at)
        w, h = max(w, 1e-3), max(h, 1e-3)
        return np.array([cx - w / 2, cy - h / 2, w, h])


def _state(box: np.ndarray) -> np.ndarray:
    x, y, w, h = box
    return np.array([x + w / 2, y + h / 2, w, h], dtype=np.float64)


@dataclass(frozen=True)
class TrackerConfig:
    """The ``pipeline.tracker`` section of conf/infer.yaml (see :class:`IouTracker`)."""

    min_iou: float = setting(check=Range(0, 1, open_lo=True, required=True))
    confirm_hits: int = setting(check=Range(1, integer=True, required=True))
    max_coast_s: float = setting(check=Range(0, required=True))
    velocity_smoothing_s: float = setting(check=Range(0, required=True))
    max_tracks: int = setting(check=Range(1, integer=True, required=True))
    max_center_jump: float = setting(0.0, check=Range(0))


class IouTracker:
    """Online multi-person tracker: ``update(boxes, time, period)`` once per frame returns the confirmed track ids.

    Parameters come from ``conf/infer.yaml`` (``tracker:``): ``min_iou``, ``confirm_hits``, ``max_coast_s``,
    ``velocity_smoothing_s`` (the time constant of the velocity's running average, seconds: a measurement
    dt seconds after the last weighs 1 - exp(-dt / velocity_smoothing_s), so the average forgets at the same
    rate at any frame rate; 0: the newest measurement alone), ``max_tracks`` and
    ``max_center_jump`` (a detection whose centre is within this many box heights of a track's predicted
    centre may match it even below ``min_iou``; 0: IoU only).
    """

    def __init__(self, min_iou: float, confirm_hits: int, max_coast_s: float, velocity_smoothing_s: float,
                 max_tracks: int, max_center_jump: float = 0.0, invalid: str = "error", skips=None) -> None:
        if not 0 < min_iou <= 1:
            raise ValueError(f"tracker.min_iou must be in (0, 1], got {min_iou}")
        if confirm_hits < 1 or not max_coast_s >= 0 or max_tracks < 1:
            raise ValueError("tracker needs confirm_hits >= 1, max_coast_s >= 0 and max_tracks >= 1")
        if not velocity_smoothing_s >= 0:
            raise ValueError(f"tracker.velocity_smoothing_s must be >= 0, got {velocity_smoothing_s}")
        self.min_iou = float(min_iou)
        self.confirm_hits = int(confirm_hits)
        self.max_coast_s = float(max_coast_s)
        self.smoothing_s = float(velocity_smoothing_s)
        self.max_tracks = int(max_tracks)
        if max_center_jump < 0:
            raise ValueError(f"tracker.max_center_jump must be >= 0, got {max_center_jump}")
        self.max_jump = float(max_center_jump)
        self.invalid = invalid_policy(invalid, "pipeline.invalid")
        self.skips = skips  # add(reason, record), e.g. the pipeline's counter; else counted in self.dropped
        self.dropped = 0  # detections left out because a frame held more than max_tracks (invalid="skip")
        self._next_id = 1  # not reset: see reset()
        self.reset()

    @classmethod
    def from_config(cls, cfg, invalid: str = "error", skips=None, where: str = "pipeline.tracker") -> IouTracker:
        """From the ``tracker`` section (keys, types and ranges checked by :class:`TrackerConfig`)."""
        c = build_section(TrackerConfig, cfg, where)
        return cls(**dataclasses.asdict(c), invalid=invalid, skips=skips)

    def reset(self) -> None:
        """Forget every track (a new sequence). Ids go on counting: one tracker never gives an id out twice,
        so whatever keys on ids (a planner, a log) cannot merge a person before the reset with one after."""
        self._tracks: list[_Track] = []
        self._time: float | None = None

    def __len__(self) -> int:
        """Tracks held (tentative and confirmed, coasting included): bounded by ``max_tracks``."""
        return len(self._tracks)

    def update(self, boxes, time: float, period: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Feed one frame's detections (N, 4 x, y, w, h) seen at ``time`` (seconds, after the previous frame's;
        reset() for a new sequence); ``period``: a 360-degree panorama's width (pairint.data.panorama.seam_period),
        None for an ordinary camera. Returns ``(track_ids, index)``: the ids of the confirmed tracks matched in
        this frame and, for each, the row of ``boxes`` it was matched to."""
        time = float(time)
        if not np.isfinite(time) or (self._time is not None and time <= self._time):
            raise ValueError(f"tracker: frame time {time!r} is not after the previous frame's ({self._time}); "
                             "reset() for a new sequence")
        det = _checked_boxes(boxes, "detections")
        if len(det) > self.max_tracks:
            detail = (f"{len(det)} detections in one frame but tracker.max_tracks={self.max_tracks}")
            if self.invalid == "error":
                raise DataError(f"{detail}: raise tracker.max_tracks, or set pipeline.invalid=skip to track the "
                                f"first {self.max_tracks} and count the rest")
            n_left = len(det) - self.max_tracks
            if self.dropped == 0 and self.skips is None:
                log.warning("tracker: %s: left out the last %d (counted in IouTracker.dropped)", detail, n_left)
            self.dropped += n_left
            if self.skips is not None:
                for _ in range(n_left):
                    self.skips.add("detections past tracker.max_tracks", detail)
            det = det[: self.max_tracks]  # rows past the cap are never matched: the returned index stays valid
        # candidates: the tracks seen in the previous frame, and those coasting for at most max_coast_s by now
        # (a coasting track's prediction, stretched over a longer gap, must not claim someone else)
        tracks = [t for t in self._tracks if t.seen_at == self._time or time - t.seen_at <= self.max_coast_s + TIME_EPS_S]
        matched_det = np.full(len(det), -1, dtype=np.int64)
        if tracks and len(det):
            pred = np.stack([t.predicted_box(time) for t in tracks])
            iou = iou_matrix(pred, det)
            if period is not None:  # the same box one turn round either way: a walker crossing the seam
                for turn in (-period, period):
                    iou = np.maximum(iou, iou_matrix(pred + np.array([turn, 0.0, 0.0, 0.0]), det))
            # centre distance in predicted box heights: lets a young track (no velocity yet) catch a fast
            # walker whose boxes barely overlap from frame to frame
            pc = pred[:, :2] + pred[:, 2:] / 2
            dc = det[:, :2] + det[:, 2:] / 2
            jump = np.hypot(wrapped_offset(pc[:, None, 0], dc[None, :, 0], period),
                            pc[:, None, 1] - dc[None, :, 1]) / pred[:, 3:4]
            gated = (iou >= self.min_iou) | (jump <= self.max_jump)
            score = np.where(gated, iou + 1e-3 * np.clip(1 - jump, 0, 1), -1.0)
            rows, cols = linear_sum_assignment(score, maximize=True)
            for r, c in zip(rows, cols):
                if gated[r, c]:
                    matched_det[c] = r
        matched_tracks = set(int(r) for r in matched_det if r >= 0)
        survivors: list[_Track] = []
        for k, t in enumerate(tracks):
            if k in matched_tracks:
                survivors.append(t)
                continue
            t.misses += 1
            # a tentative track must be seen in consecutive frames; a confirmed one may coast for max_coast_s
            if t.track_id is not None and time - t.seen_at <= self.max_coast_s + TIME_EPS_S:
                survivors.append(t)
        for c, r in enumerate(matched_det):
            if r >= 0:
                self._correct(tracks[r], det[c], time, period)
        det_of = {id(tracks[r]): c for c, r in enumerate(matched_det) if r >= 0}
        new = []
        for c in np.flatnonzero(matched_det < 0):
            t = _Track(None, _state(det[c]), np.zeros(4), time)
            det_of[id(t)] = int(c)
            new.append(t)
        self._tracks = survivors + new
        for t in self._tracks:
            if t.track_id is None and t.hits >= self.confirm_hits:
                t.track_id = self._next_id
                self._next_id += 1
        self._cap()
        self._time = time
        seen = [(det_of[id(t)], t.track_id) for t in self._tracks if t.track_id is not None and t.misses == 0]
        seen.sort()
        index = np.asarray([c for c, _ in seen], dtype=np.int64)
        ids = np.asarray([tid for _, tid in seen], dtype=np.int64)
        return ids, index

    def _correct(self, t: _Track, box: np.ndarray, time: float, period: float | None) -> None:
        s = _state(box)
        dt = time - t.seen_at
        if dt >= MIN_VELOCITY_DT:  # two frames a millisecond apart would turn a pixel of jitter into 1000 px/s
            moved = s - t.state
            moved[0] = wrapped_offset(s[0], t.state[0], period)
            measured = moved / dt
            weight = 1.0 if self.smoothing_s == 0 or t.hits <= 1 else -math.expm1(-dt / self.smoothing_s)
            t.velocity = weight * measured + (1 - weight) * t.velocity
        t.state = s
        t.seen_at = time
        t.hits += 1
        t.misses = 0

    def _cap(self) -> None:
        """Keep at most ``max_tracks``: drop the tracks missed longest, then the youngest tentative ones."""
        if len(self._tracks) <= self.max_tracks:
            return
        ranked = sorted(self._tracks, key=lambda t: (t.misses, t.track_id is None, -t.hits))
        self._tracks = ranked[: self.max_tracks]
