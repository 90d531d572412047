"""Per-person motion cues that see walking in every direction, and their symmetric pair terms (Stage 2).

A person walking along the optical axis barely moves in the image: its box centre stays put and the flow
inside its box is small, so box-centre velocity and mean flow read "standing". These cues do not:

* ``ground_speed_mps``: speed of the foot point on the ground plane, in m/s. Ground positions come from
  :class:`~pairint.features.ground_plane.GroundPlaneEstimator` (fitted online on the scene's own boxes,
  people assumed ``body_height_m`` tall), so one metre toward the camera counts as much as one metre
  across it. Least-squares slope over the last ``window_s`` seconds of the track. With ``odometry`` and the
  camera's pose per frame (``ego_pose``: a robot's odometry), positions are moved into the odometry frame
  first, so a robot driving or turning past standing people does not see them walk.
* ``looming_per_s`` and ``abs_looming_per_s``: d log(box height) / dt (1/s), > 0 approaching. Unit-free:
  the same for any image size, person scale or focal length.
* ``limb_lower_hps`` / ``limb_upper_hps`` (needs frames): mean flow inside the lower / upper half of the box
  after removing the box's own motion (translation: the median flow of the torso region; scale change:
  the box height ratio to the same track's previous box, about the box centre, or with ``limb_scale: flow``
  read from the flow of the head and torso, about the torso's centre), in box heights per second. Box
  heights jitter a few per cent a frame, so their ratio fills the box with scale "motion" about as large
  as a walker's legs; the flow's does not (docs/results.md, "The demo scenes", for why ``box`` stays the default).
  Legs swing, torsos do not: walking shows in the lower half whatever the heading.
* ``limb_periodicity``: the largest normalised autocorrelation of the lower-half limb motion over the last
  ``window_s`` seconds at lags between ``period_s`` (a step takes about half a second), 0 when too short.
* ``ground_speed_long_mps`` (``long_window_s`` > 0): the ground speed over a longer window. Box noise that
  wanders over about a second moves a far person's depth estimate like a slow walk over 1 s, and averages out
  over 2 s; the 1 s speed stays for stop-and-go.
* ``ground_speed_se_mps`` and ``ground_speed_long_se_mps`` (``speed_error: se``): each ground speed's
  standard error from its least-squares residuals; ``ground_speed_snr`` and ``ground_speed_long_snr``
  (``snr``): the speed over it, the error floored at ``snr_floor_mps``. Far from a low camera, box noise
  moves the depth estimate by metres and its slope reads as a walk; the error says how far a model can
  trust the speed.

* ``relative_aspect`` (``relative_aspect: true``): the person's box aspect, log(h / w) averaged over the last
  ``window_s``, less the ``aspect_quantile`` of every whole box of the scene over the last ``aspect_memory_s``
  seconds. People who stand or walk are the scene's tallest boxes and a sitting person's is squatter, in every
  camera: a camera looking down squashes everyone's boxes alike, so the difference says sitting where the box
  aspect itself says which camera. Motion alone cannot tell a still standing person from a sitting one.
  With ``ground_check`` it is 0 where people are not seen upright (a camera looking down on them).

Each cue becomes three symmetric pair columns (min, max, |difference| of the two persons' values):
PERSON_MOTION_FEATURE_NAMES (track cues), LONG_SPEED_FEATURE_NAMES, the speed errors' (SPEED_SE_FEATURE_NAMES,
LONG_SPEED_SE_FEATURE_NAMES or the SNR ones) and LIMB_FEATURE_NAMES (flow cues). The track cues a config
computes are ``PersonMotionConfig.track_cue_names``, given by ``PersonMotionTracker.track_values``.
Cues of a track with too little history are 0. With ``ground_check`` one more column, ``ground_plane_valid``,
says whether the scene's boxes follow the ground-plane law at all (a camera looking straight down gives boxes
that do not), ground speed is 0 where they do not, and looming 0 where people are not seen upright (boxes
wider than tall): a model then never reads noise as speed. With ``camera_check`` a further column,
``camera_still``, says whether the camera stands still (the background's motion in the flow,
:func:`~pairint.features.flow.camera_motion`): ground speeds measured from a driving robot are relative to it,
so standing people seem to walk at its speed.
Everything is per second; nothing depends on the frame rate, image size or person scale.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from pairint.config import OneOf, Range, build_section, plain, setting
from pairint.data.schema import TIME_EPS_S, checked_ego_pose, checked_focal_px
from pairint.features.choices import resolved_auto
from pairint.features.flow import FlowField, box_rects
from pairint.features.ground_plane import GroundPlaneEstimator, whole_in_view

PERSON_TRACK_CUES: tuple[str, ...] = ("ground_speed_mps", "looming_per_s", "abs_looming_per_s")
PERSON_LIMB_CUES: tuple[str, ...] = ("limb_lower_hps", "limb_upper_hps", "limb_periodicity")
RELATIVE_ASPECT_CUE = "relative_aspect"
PAIR_STATS: tuple[str, ...] = ("min", "max", "absdiff")


def pair_cue_names(cues) -> tuple[str, ...]:
    return tuple(f"{cue}_{stat}" for cue in cues for stat in PAIR_STATS)


PERSON_MOTION_FEATURE_NAMES: tuple[str, ...] = pair_cue_names(PERSON_TRACK_CUES)
# ground speed over the longer window (long_window_s): box noise that wanders over about a second reads as
# walking at a low camera's depths over 1 s, and averages out over 2 s; the 1 s speed stays for stop-and-go
LONG_SPEED_CUE = "ground_speed_long_mps"
LONG_SPEED_FEATURE_NAMES: tuple[str, ...] = pair_cue_names((LONG_SPEED_CUE,))
# speed_error -> the cues of the ground speeds' errors (over window_s, long_window_s) and the tracker method
# giving them. se: the standard error in m/s (far from a low camera a box's noise moves the depth estimate by
# metres, and a slope of noise reads as a walk: its error tells a model how far to trust the speed); snr: each
# speed over its error, a unit-free significance a network reads without dividing
SPEED_ERROR_CUES: dict[str, tuple[tuple[str, str], str]] = {
    "se": (("ground_speed_se_mps", "ground_speed_long_se_mps"), "speed_errors"),
    "snr": (("ground_speed_snr", "ground_speed_long_snr"), "speed_snr")}
SPEED_SE_FEATURE_NAMES, LONG_SPEED_SE_FEATURE_NAMES = (pair_cue_names((cue,)) for cue in SPEED_ERROR_CUES["se"][0])
SPEED_SNR_FEATURE_NAMES, LONG_SPEED_SNR_FEATURE_NAMES = (pair_cue_names((cue,)) for cue in SPEED_ERROR_CUES["snr"][0])
SNR_CAP = 20.0  # the largest speed-over-error ratio
# pitch_jitter: the lag of each reading (half a period of a 2 Hz wobble; within a factor 2 at 1-3 Hz), how long
# readings are kept, and how many it takes before the foot rows are trusted less
PITCH_LAG_S = 0.25
PITCH_MEMORY_S = 10.0
PITCH_MIN_READINGS = 5
# every track-cue column the ground-plane check governs (zeroed where it fails; augment.ground_dropout drops them)
GROUND_CHECKED_FEATURE_NAMES: tuple[str, ...] = (*PERSON_MOTION_FEATURE_NAMES, *LONG_SPEED_FEATURE_NAMES,
                                                 *SPEED_SE_FEATURE_NAMES, *LONG_SPEED_SE_FEATURE_NAMES,
                                                 *SPEED_SNR_FEATURE_NAMES, *LONG_SPEED_SNR_FEATURE_NAMES)
LIMB_FEATURE_NAMES: tuple[str, ...] = pair_cue_names(PERSON_LIMB_CUES)
RELATIVE_ASPECT_FEATURE_NAMES: tuple[str, ...] = pair_cue_names((RELATIVE_ASPECT_CUE,))
GROUND_VALID_FEATURE = "ground_plane_valid"  # 1: the scene's boxes follow the ground-plane law (ground_check)
CAMERA_STILL_FEATURE = "camera_still"  # 1: the camera is not seen to move (camera_check)


@dataclass(frozen=True)
class PersonMotionConfig:
    """Parsed ``person_motion`` section of the Stage 2 features config (conf/features/stage2.yaml); every
    key has a default, so a partial section is fine."""

    enabled: bool = True
    window_s: float = setting(1.0, check=Range(0, open_lo=True))
    # > 0: one more cue, ground speed over this longer window (LONG_SPEED_FEATURE_NAMES); 0: off, as in
    # checkpoints written before it existed
    long_window_s: float = setting(0.0, check=Range(0))
    # columns of the ground speeds' errors (over window_s, and long_window_s where on), from the least-squares
    # residuals: "se" the standard error in m/s (SPEED_SE_FEATURE_NAMES, LONG_SPEED_SE_FEATURE_NAMES), "snr"
    # the speed over it (SPEED_SNR_FEATURE_NAMES, LONG_SPEED_SNR_FEATURE_NAMES), "none" (older checkpoints)
    speed_error: str = setting("none", check=OneOf("none", "se", "snr"))
    # snr's error floor (m/s): a speed is divided by at least this. Smooth boxes (ground truth interpolated
    # between key frames, a tracker's filter) have ~0 residuals, and with a 1 mm/s floor (checkpoints written
    # before the key) a person standing still at 0.05 m/s then reads 20, like a confident walk
    snr_floor_mps: float = setting(1e-3, check=Range(0, open_lo=True))
    body_height_m: float = setting(1.7, check=Range(0, open_lo=True))
    hfov_deg: float = setting(60.0, check=Range(0, 180, open_lo=True, open_hi=True))
    min_samples: int = setting(3, check=Range(2, integer=True))
    min_span_s: float = 0.3
    max_speed_mps: float = setting(5.0, check=Range(0, open_lo=True))
    refit_s: float = 1.0
    forget_s: float = 2.0
    period_s: tuple[float, float] = setting((0.25, 0.75), ordered=True)
    torso_rows: tuple[float, float] = setting((0.15, 0.5), ordered=True)
    stride: int = setting(2, check=Range(1, integer=True))
    clamp: tuple[float, float] = setting((-10.0, 10.0), ordered=True)
    # the ground plane's reliability as a pair column (ground_plane_valid), ground speed 0 where it is
    # unreliable and looming 0 where people are not seen upright (GroundPlaneEstimator.reliable / upright);
    # off in checkpoints written before it existed
    ground_check: bool = False
    # with ground_check, one more pair column, camera_still: 0 while the camera moves, i.e. while the median
    # over the last window_s of the background's image motion (flow.camera_motion, image heights per second,
    # measured on the frames) is above still_camera_hps. Positions from a moving camera are relative to it,
    # so a robot driving past standing people sees them walk; the column tells a model when to trust ground
    # speed. 1 without frames (nothing says the camera moves). Off in older checkpoints.
    camera_check: bool = False
    still_camera_hps: float = setting(0.02, check=Range(0, open_lo=True))
    # how limb motion removes the box's own scale change: "box" from the box height's ratio to the track's
    # previous box (the default, and checkpoints written before the key), "flow" from the flow inside the box
    # (the slope of the per-row median vertical flow), "none" leaves it in. A detector's or annotator's box
    # heights jitter by a few per cent a frame, and "box" turns that jitter into limb motion
    limb_scale: str = setting("box", check=OneOf("box", "flow", "none"))
    # ground positions moved into the odometry frame where frames carry the camera's pose (Frame.ego_pose):
    # ground speed is then over the ground, not relative to a driving or turning robot. Off in older checkpoints
    odometry: bool = False
    # the camera's own focal length where frames carry one (Frame.focal_px: a calibrated camera's intrinsics)
    # instead of the hfov_deg prior. Boxes do not determine it, and depth scales with it: a 90-degree lens read
    # as 60 degrees puts people 1.7 times too far, so on a driving robot a standing person's depth changes 1.7
    # times as fast as the odometry says, which reads as walking. Off in older checkpoints
    intrinsics: bool = False
    # estimate how much the camera pitches (a robot rolling over uneven ground) from the boxes themselves and
    # trust the foot rows that much less (GroundPlaneEstimator.pitch_jitter_px2): pitching shifts every foot row
    # alike and leaves box heights, so it moves depths read from the foot row, and their slope reads as
    # walking. Off in older checkpoints
    pitch_jitter: bool = False
    # one more cue, relative_aspect (RELATIVE_ASPECT_FEATURE_NAMES): the box aspect against the scene's upright
    # people (the aspect_quantile of every whole box over the last aspect_memory_s). Off in older checkpoints
    relative_aspect: bool = False
    aspect_memory_s: float = setting(30.0, check=Range(0, open_lo=True))
    aspect_quantile: float = setting(0.8, check=Range(0, 1))

    @property
    def track_cue_names(self) -> tuple[str, ...]:
        """The per-person cues :meth:`PersonMotionTracker.track_values` gives, in its column order: the track
        cues, the long-window speed where long_window_s is on, the speed errors where speed_error is."""
        cues = [*PERSON_TRACK_CUES, *((LONG_SPEED_CUE,) if self.long_window_s > 0 else ())]
        if self.speed_error != "none":
            cues += SPEED_ERROR_CUES[self.speed_error][0][:2 if self.long_window_s > 0 else 1]
        if self.relative_aspect:
            cues.append(RELATIVE_ASPECT_CUE)
        return tuple(cues)

    @classmethod
    def from_config(cls, cfg, where: str = "features") -> PersonMotionConfig:
        """From the section itself or a config holding it under ``person_motion`` (``where``: that config's
        dotted key, named in errors)."""
        if isinstance(cfg, PersonMotionConfig):
            return cfg
        c = plain(cfg) if cfg is not None else {}
        section = resolved_auto({"person_motion": dict(c.get("person_motion", c) or {})})["person_motion"]
        return build_section(cls, section, f"{where}.person_motion")


def symmetric_pair_terms(values: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
    """(M, 3 K) min, max and |difference| of each of K per-person cues (N, K) over pairs (ia[k], ib[k]):
    the same for (a, b) and (b, a)."""
    v = np.asarray(values, dtype=np.float64)
    va, vb = v[ia], v[ib]
    out = np.stack([np.minimum(va, vb), np.maximum(va, vb), np.abs(va - vb)], axis=2)  # (M, K, 3)
    return out.reshape(len(ia), -1)


def _group_median(values: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """(n_groups,) np.median of ``values`` within each ``group`` label (NaN: an empty group or one holding a
    NaN, as np.median gives)."""
    out = np.full(n_groups, np.nan)
    if len(values) == 0:
        return out
    order = np.lexsort((values, group))
    v, g = values[order], group[order]
    counts = np.bincount(g, minlength=n_groups)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    have = counts > 0
    lo = starts[have] + (counts[have] - 1) // 2
    hi = starts[have] + counts[have] // 2
    out[have] = (v[lo] + v[hi]) / 2.0
    nan_groups = np.bincount(g, weights=np.isnan(v), minlength=n_groups) > 0
    out[nan_groups] = np.nan
    return out


def limb_motion(field: FlowField | None, boxes: np.ndarray, prev_heights: np.ndarray, dt: float,
                cfg) -> np.ndarray:
    """(N, 2) lower- and upper-half limb motion of each box in box heights per second (see module doc).

    ``prev_heights`` (N,): the same track's box height in the previous frame, read with ``limb_scale: box``
    only (NaN: unknown, no scale change removed). No flow or dt <= 0: zeros. Vectorised over persons: every
    box's strided pixels are gathered at once through flat index grids, the torso medians and half means taken
    per box label."""
    c = PersonMotionConfig.from_config(cfg)
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    n = len(b)
    out = np.zeros((n, 2))
    if field is None or not (math.isfinite(dt) and dt > 0) or n == 0:
        return out
    flow, scale = field.flow, field.scale
    rects = box_rects(b, scale, field.shape)
    st = c.stride
    prev_h = np.full(n, np.nan)
    ph_in = np.asarray(prev_heights, dtype=np.float64).reshape(-1)[:n]
    prev_h[:len(ph_in)] = ph_in
    x1, y1, x2, y2 = rects.T
    ok = (y2 - y1 >= 4) & (x2 - x1 >= 2)
    nr = np.where(ok, -((y1 - y2) // st), 0)  # len(range(y1, y2, st))
    nc = np.where(ok, -((x1 - x2) // st), 0)
    npix = nr * nc
    total = int(npix.sum())
    if total == 0:
        return out
    pid = np.repeat(np.arange(n), npix)
    offsets = np.concatenate(([0], np.cumsum(npix)[:-1]))
    j = np.arange(total) - offsets[pid]
    ncp = nc[pid]
    r_loc, c_loc = j // ncp, j % ncp
    row_i = y1[pid] + st * r_loc
    col_i = x1[pid] + st * c_loc
    f = flow[row_i, col_i].astype(np.float64)  # (P, 2)
    rows, cols = row_i.astype(np.float64), col_i.astype(np.float64)
    h_work = b[:, 3] * scale
    top = b[:, 1] * scale
    hden = np.maximum(h_work, 1e-9)
    rel = (rows - top[pid]) / hden[pid]  # 0 at the head, 1 at the feet
    a = ncp // 4
    central = (c_loc >= a) & (c_loc < np.maximum(a + 1, 3 * ncp // 4))
    in_torso = (rel >= c.torso_rows[0]) & (rel < c.torso_rows[1]) & central
    tp = pid[in_torso]
    tx = _group_median(f[in_torso, 0], tp, n)
    ty = _group_median(f[in_torso, 1], tp, n)
    has_torso = np.bincount(tp, minlength=n) > 0
    if c.limb_scale == "flow":
        # head to hips: legs heading toward or away from the camera swing up and down the image
        s = _flow_scale(f[:, 1], pid, r_loc, nr, central & (rel < 0.5), y1, st)
    elif c.limb_scale == "box":
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(np.isfinite(prev_h) & (prev_h > 0), np.log(b[:, 3] / np.where(prev_h > 0, prev_h, 1.0)), 0.0)
    else:
        s = np.zeros(n)
    if c.limb_scale == "box":  # the box centre, as in older checkpoints
        cy = top + h_work / 2.0
        cx = (b[:, 0] + b[:, 2] / 2.0) * scale
    else:  # the torso's median flow is the flow at its median pixel (of the part in the image), so scale about it
        cy = _group_median(rows[in_torso], tp, n)
        cx = _group_median(cols[in_torso], tp, n)
    sp = s[pid]
    pred_x = tx[pid] + sp * (cols - cx[pid])
    pred_y = ty[pid] + sp * (rows - cy[pid])
    resid = np.hypot(f[:, 0] - pred_x, f[:, 1] - pred_y)
    unit = hden * dt
    lower = rel >= 0.5
    for col, half in ((0, lower), (1, ~lower)):
        cnt = np.bincount(pid[half], minlength=n)
        tot = np.bincount(pid[half], weights=resid[half], minlength=n)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[:, col] = np.where(cnt > 0, tot / np.maximum(cnt, 1) / unit, 0.0)
    out[~(ok & has_torso)] = 0.0
    lo, hi = c.clamp
    return np.clip(np.nan_to_num(out, nan=0.0, posinf=hi, neginf=lo), lo, hi)


def _flow_scale(fy: np.ndarray, pid: np.ndarray, r_loc: np.ndarray, nr: np.ndarray, use: np.ndarray,
                y1: np.ndarray, stride: int, min_rows: int = 4) -> np.ndarray:
    """(N,) each box's scale change over the frame pair, read from the flow: the least-squares slope of the
    median vertical flow of each of its rows (over the pixels ``use`` picks) against the row. A body that
    grows by a factor 1 + s about any point has vertical flow s * row + const, whatever its box's jitter.
    0 for a box with fewer than ``min_rows`` rows of picked pixels (a person a few working pixels tall: no
    scale change removed). ``fy``, ``pid``, ``r_loc``, ``use`` are per gathered pixel, ``nr`` and ``y1`` per
    box (as in :func:`limb_motion`)."""
    n = len(nr)
    row_start = np.concatenate(([0], np.cumsum(nr)[:-1]))
    n_rows = int(nr.sum())
    med = _group_median(fy[use], (row_start[pid] + r_loc)[use], n_rows)
    box_of_row = np.repeat(np.arange(n), nr)
    y = (y1[box_of_row] + stride * (np.arange(n_rows) - row_start[box_of_row])).astype(np.float64)
    use = np.isfinite(med)
    bp, y, v = box_of_row[use], y[use], med[use]
    cnt = np.bincount(bp, minlength=n)
    safe = np.maximum(cnt, 1)
    yc = y - (np.bincount(bp, weights=y, minlength=n) / safe)[bp]
    vc = v - (np.bincount(bp, weights=v, minlength=n) / safe)[bp]
    sxx = np.bincount(bp, weights=yc * yc, minlength=n)
    sxy = np.bincount(bp, weights=yc * vc, minlength=n)
    ok = (cnt >= min_rows) & (sxx > 0)
    return np.where(ok, sxy / np.where(ok, sxx, 1.0), 0.0)


class PersonMotionTracker:
    """Streaming per-track history for the person cues: call :meth:`update` once per frame, then
    :meth:`track_cues` / :meth:`limb_cues` for the persons of that frame (in the order of its ids).

    Keeps each track's last ``window_s`` seconds (``long_window_s`` where longer) of (time, foot centre u,
    foot row, box height, lower / upper limb motion, the camera's ego pose x, y, yaw or NaN) and a per-scene
    :class:`GroundPlaneEstimator` (boxes fed every ``refit_s`` seconds of scene time, so the robust fit runs
    about once a second, not every frame). Ground speeds are taken from the window's samples mapped with the
    current fit, so a fit that moves does not look like motion.
    """

    def __init__(self, cfg) -> None:
        self.cfg = PersonMotionConfig.from_config(cfg)
        self._keep_s = max(self.cfg.window_s, self.cfg.long_window_s)  # how long track samples are kept
        self.reset()

    def reset(self) -> None:
        c = self.cfg
        self.ground = GroundPlaneEstimator(body_height_m=c.body_height_m, hfov_deg=c.hfov_deg)
        self._tracks: dict[int, deque] = {}
        self._pending: list[np.ndarray] = []
        self._last_fit: float | None = None
        self._size: tuple[float, float, bool] | None = None
        self._now: float | None = None
        self._ids: list[int] = []
        self._stacked = None  # (now, ids) -> _stacked_tracks' arrays for this frame
        self._ground_cache = None  # their ground positions, once asked for
        self._fits: dict = {}  # window span -> _slopes' (speed, looming, speed error) of those stacked tracks
        self._camera: deque = deque()  # (time, camera motion in image heights / s) over the last window_s
        self._pitch: deque = deque()  # (time, one frame's estimate of the pitch shift's lagged variance, px^2)
        self._size_since = -math.inf  # when the image size last changed
        # (time, that frame's log(h / w) of every whole box) over aspect_memory_s: one array a frame, as a
        # crowd over 30 s holds tens of thousands of boxes
        self._scene_aspects: deque = deque()
        self._aspects: dict[int, deque] = {}  # track -> (time, log(h / w)) over window_s

    def previous_heights(self, ids, before: float, at: float | None = None) -> np.ndarray:
        """(N,) each track's box height at its last stored frame earlier than ``before`` (the time of the frame
        whose limb motion is measured: called before or after that frame's :meth:`update`; NaN: none).
        ``at``: the time of the image the flow was computed from; a track whose last frame before is another
        (a missed detection in between) gets NaN, as its height change spans more than the flow's step."""
        ids = np.asarray(ids).reshape(-1).tolist()
        out = np.full(len(ids), np.nan)
        for k, tid in enumerate(ids):
            for sample in reversed(self._tracks.get(int(tid)) or ()):
                if sample[0] < before:
                    if at is None or abs(sample[0] - at) <= TIME_EPS_S:
                        out[k] = sample[3]
                    break
        return out

    def update(self, time: float, ids, boxes, width: float, height: float, limb: np.ndarray | None = None,
               panoramic: bool = False, ego_pose=None, focal_px: float | None = None) -> None:
        """One frame's boxes of tracks ``ids``; ``panoramic``: a 360-degree cylindrical image (the ground plane
        then uses f = width / 2 pi and azimuths, not a pinhole camera); ``ego_pose``: the camera's (x, y, yaw)
        on the ground from odometry (:data:`pairint.data.schema.EGO_POSE_DOC`), None where unknown;
        ``focal_px``: the camera's focal length in pixels (read with ``intrinsics`` on; None: the hfov_deg
        prior)."""
        time = float(time)
        if self._now is not None and time < self._now:
            raise ValueError(f"person motion: time went backwards ({time} < {self._now}); reset() for a new scene")
        if not (width and height and width > 0 and height > 0):
            raise ValueError(f"person motion: the image size is needed for the ground plane, got {width} x {height}")
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        ids = [int(t) for t in np.asarray(ids).reshape(-1)]
        if len(ids) != len(b):
            raise ValueError(f"person motion: {len(ids)} track ids for {len(b)} boxes")
        # no limb values: NaN, left out of the window means (0 would read as a person standing still)
        lm = np.full((len(b), 2), np.nan) if limb is None else np.asarray(limb, dtype=np.float64).reshape(len(b), 2)
        pose = ((math.nan,) * 3 if ego_pose is None or not self.cfg.odometry else
                checked_ego_pose(ego_pose, "person motion: ego_pose"))
        if (float(width), float(height), bool(panoramic)) != self._size:
            self._size = (float(width), float(height), bool(panoramic))
            self._last_fit = None
            self._pitch.clear()
            self._size_since = time  # samples from before are in another image's pixels:
            self._tracks.clear()     # read with the new image's ground plane, a box rescaled would read as a walk
            self._pending.clear()
            self._scene_aspects.clear()  # another camera's boxes
            self._aspects.clear()
        focal = (checked_focal_px(focal_px, "person motion") if self.cfg.intrinsics and focal_px is not None
                 else None)
        if self.ground.set_focal_px(focal):  # a new camera (the focal length is fixed within a scene): refit now
            self._last_fit = None
        self._now = time
        self._ids = ids
        self._stacked = None
        if len(b):
            self._pending.append(b)
        # up to rounding: a refit every refit_s must not slip a frame on the last bit of the frame times
        if self._last_fit is None or time - self._last_fit >= self.cfg.refit_s - TIME_EPS_S:
            batch = np.concatenate(self._pending) if self._pending else np.zeros((0, 4))
            self.ground.update(batch, width, height, bool(panoramic))
            self._pending.clear()
            self._last_fit = time
        if self.cfg.pitch_jitter:
            self._add_pitch_reading(time, ids, b, float(height))  # on this frame's fit, before its samples join
            self.ground.pitch_jitter_px2 = self._pitch_variance()
        for tid, (x, y, w, h), (lo, up) in zip(ids, b.tolist(), lm.tolist()):
            tr = self._tracks.setdefault(tid, deque())
            if tr and tr[-1][0] == time:
                tr.pop()
            tr.append((time, x + w / 2.0, y + h, h, lo, up, *pose))
            while tr and tr[0][0] < time - self._keep_s - TIME_EPS_S:
                tr.popleft()
        for tid in [t for t, tr in self._tracks.items() if tr[-1][0] < time - self.cfg.forget_s - TIME_EPS_S]:
            del self._tracks[tid]
        if self.cfg.relative_aspect:
            self._add_aspects(time, ids, b, float(height))
        while self._camera and self._camera[0][0] < time - self.cfg.window_s - TIME_EPS_S:
            self._camera.popleft()  # camera readings leave the window with the track samples, read or not

    def _add_aspects(self, time: float, ids: list[int], boxes: np.ndarray, height: float) -> None:
        """This frame's box aspects: each track's own (over window_s), and the scene's whole boxes (a box cut by
        the image's top or bottom border is squatter than its person) over aspect_memory_s."""
        c = self.cfg
        with np.errstate(divide="ignore", invalid="ignore"):
            aspect = np.log(boxes[:, 3] / boxes[:, 2]) if len(boxes) else np.zeros(0)
        whole = whole_in_view(boxes[:, 1], boxes[:, 1] + boxes[:, 3], height) if len(boxes) else np.zeros(0, bool)
        finite = np.isfinite(aspect)
        for tid, a, ok in zip(ids, aspect.tolist(), finite.tolist()):
            if not ok:
                continue
            tr = self._aspects.setdefault(tid, deque())
            if tr and tr[-1][0] == time:
                tr.pop()
            tr.append((time, a))
            while tr and tr[0][0] < time - c.window_s - TIME_EPS_S:
                tr.popleft()
        if self._scene_aspects and self._scene_aspects[-1][0] == time:
            self._scene_aspects.pop()  # the same frame again: its boxes replace the earlier call's
        self._scene_aspects.append((time, aspect[finite & whole]))
        while self._scene_aspects and self._scene_aspects[0][0] < time - c.aspect_memory_s - TIME_EPS_S:
            self._scene_aspects.popleft()
        for tid in [t for t in self._aspects if t not in self._tracks]:
            del self._aspects[tid]  # forgotten with its track

    def relative_aspects(self, ids) -> np.ndarray:
        """(N, 1) each person's mean log(h / w) over window_s less the scene's aspect_quantile (see the module
        doc); 0 for a person without a sample, before the scene has a whole box, and with ``ground_check``
        where people are not seen upright."""
        ids = [int(t) for t in np.asarray(ids).reshape(-1).tolist()]
        out = np.zeros((len(ids), 1))
        # seen from above (ground_check: most boxes wider than tall) no one looks upright, and a standing
        # person's round box is squatter than a walker's, stretched along the stride: no reference to hold to
        seen = np.concatenate([a for _, a in self._scene_aspects]) if self._scene_aspects else np.zeros(0)
        if len(seen) == 0 or (self.cfg.ground_check and not self.ground.upright):
            return out
        upright = float(np.quantile(seen, self.cfg.aspect_quantile))
        for k, tid in enumerate(ids):
            tr = self._aspects.get(tid)
            if tr:
                out[k, 0] = sum(a for _, a in tr) / len(tr) - upright
        lo, hi = self.cfg.clamp
        return np.clip(out, lo, hi)

    def _add_pitch_reading(self, time: float, ids: list[int], boxes: np.ndarray, height: float) -> None:
        """One frame's reading of the camera's pitch jitter. A person moving over the ground keeps to the law
        h = slope (foot row - horizon), so each track's change of (foot row - h / slope) since PITCH_LAG_S ago
        is box noise plus the shift pitching gave every foot row. Box noise differs from person to person and
        the shift is common, so the mean product of two persons' changes estimates the variance of the shift's
        change over the lag, whatever the noise: 0 on a still camera. For a pitch swinging at frequency f that
        is 2 (1 - cos(2 pi f lag)) times the shift's own variance: 2 at 1 and 3 Hz, 4 at 2 Hz."""
        while self._pitch and self._pitch[0][0] < time - PITCH_MEMORY_S - TIME_EPS_S:
            self._pitch.popleft()  # old readings leave whether or not this frame adds one
        fit = self.ground.fit
        if fit is None or fit.from_prior or len(boxes) < 2:
            return
        changes = []
        for tid, (_, y, _, h) in zip(ids, boxes.tolist()):
            past = next((sm for sm in reversed(self._tracks.get(tid) or ()) if sm[0] <= time - PITCH_LAG_S + TIME_EPS_S), None)
            if past is None or past[0] < max(time - 2.0 * PITCH_LAG_S - TIME_EPS_S, self._size_since):
                continue
            if not (whole_in_view(y, y + h, height) and whole_in_view(past[2] - past[3], past[2], height)):
                continue  # cut by the border, now or then
            changes.append((y + h - past[2]) - (h - past[3]) / fit.slope)
        if len(changes) >= 2:
            d = np.asarray(changes)
            self._pitch.append((time, float((d.sum() ** 2 - (d * d).sum()) / (len(d) * (len(d) - 1)))))

    def _pitch_variance(self) -> float:
        """The pitch shift's variance (px^2) from the readings of the last PITCH_MEMORY_S: their mean less two
        standard errors (box noise alone must not read as pitch), halved (each reading is of the change over
        the lag: this gives the shift's variance at 1 and 3 Hz and twice it at 2 Hz, erring toward trusting the
        foot rows less); 0 with fewer than PITCH_MIN_READINGS."""
        if len(self._pitch) < PITCH_MIN_READINGS:
            return 0.0
        v = np.fromiter((r for _, r in self._pitch), dtype=np.float64)
        return max(0.0, float(v.mean() - 2.0 * v.std() / math.sqrt(len(v)))) / 2.0

    def set_camera_motion(self, value: float) -> None:
        """This frame's camera motion (:func:`pairint.features.flow.camera_motion`, image heights per second;
        NaN: unknown, left out)."""
        if self._now is None:
            raise ValueError("person motion: set_camera_motion() before the first update()")
        if np.isfinite(value):
            self._camera.append((self._now, float(value)))

    @property
    def camera_still(self) -> bool:
        """False while the camera is seen to move (camera_check): the median of its readings over the last
        window_s is above still_camera_hps. True without a reading there (boxes alone: nothing says it moves)."""
        if not (self.cfg.camera_check and self._camera):
            return True
        return float(np.median([v for _, v in self._camera])) <= self.cfg.still_camera_hps

    def set_limb(self, ids, limb: np.ndarray) -> None:
        """Store this frame's (N, 2) limb motion of ``ids`` (computed after :meth:`update`, once the frame's
        flow exists); frames without it stay NaN and are left out of the window means."""
        self._stacked = None  # the limb values of this frame's samples change
        lm = np.asarray(limb, dtype=np.float64).reshape(-1, 2)
        for tid, (lo, up) in zip(np.asarray(ids).reshape(-1).tolist(), lm.tolist()):
            tr = self._tracks.get(int(tid))
            if tr and tr[-1][0] == self._now:
                tr[-1] = (*tr[-1][:4], lo, up, *tr[-1][6:])

    def _stacked_tracks(self, ids):
        """Every kept sample of the tracks ``ids`` stacked: (S, 9) samples, (S,) person index of each (in
        order, each person's samples in time order), (N,) sample counts. Stacked once per frame and ids: the
        track cues, the long-window speed and the limb cues of a frame all read it."""
        ids = [int(t) for t in np.asarray(ids).reshape(-1).tolist()]
        key = (self._now, tuple(ids))
        if self._stacked is not None and self._stacked[0] == key:
            return self._stacked[1]
        samples: list = []
        counts = np.zeros(len(ids), dtype=np.int64)
        for k, tid in enumerate(ids):
            tr = self._tracks.get(tid)
            if tr:
                samples.extend(tr)
                counts[k] = len(tr)
        w = np.asarray(samples, dtype=np.float64).reshape(-1, 9)
        stacked = (w, np.repeat(np.arange(len(ids)), counts), counts)
        self._stacked = (key, stacked)
        self._ground_cache = None
        self._fits = {}
        return stacked

    def _stacked_ground(self, ids) -> np.ndarray:
        """(S, 2) ground positions (the camera's ground frame, current fit) of :meth:`_stacked_tracks`' samples,
        mapped once per frame and shared by the 1 s and the long window."""
        w = self._stacked_tracks(ids)[0]
        if self._ground_cache is None:
            # boxes rebuilt from (u, foot row, height): ground_positions uses only those
            boxes = np.stack([w[:, 1], w[:, 2] - w[:, 3], np.zeros(len(w)), w[:, 3]], axis=1)
            self._ground_cache = self.ground.ground_positions(boxes)
        return self._ground_cache

    def _stacked_windows(self, ids, window_s: float | None = None):
        """The last ``window_s`` seconds (default: the config's window_s; each window ends at its track's last
        sample, as update() trims) of the tracks ``ids`` stacked: (S, 9) samples, (S,) person index of each,
        (N,) sample counts (0: too little history, min_samples / min_span_s), and the (S_all,) mask that picked
        them out of :meth:`_stacked_tracks`."""
        c = self.cfg
        span = c.window_s if window_s is None else window_s
        w, pid, counts = self._stacked_tracks(ids)
        n = len(counts)
        if len(w) == 0:
            return w, pid, np.zeros(n, dtype=np.int64), np.zeros(0, dtype=bool)
        ends = np.cumsum(counts)
        have = counts > 0
        last = np.zeros(n)
        last[have] = w[ends[have] - 1, 0]
        keep = w[:, 0] >= last[pid] - span - TIME_EPS_S
        kept = np.bincount(pid[keep], minlength=n)
        # a track's samples are in time order, so the kept ones are its last `kept`: the first starts there
        first = np.full(n, np.inf)
        some = kept > 0
        first[some] = w[ends[some] - kept[some], 0]
        ok = (kept >= c.min_samples) & (last - first >= c.min_span_s - TIME_EPS_S)  # up to rounding, as TrackHistory
        sel = keep & ok[pid]
        return w[sel], pid[sel], np.where(ok, kept, 0), sel

    def track_cues(self, ids) -> np.ndarray:
        """(N, 3) ground speed (m/s), signed and absolute looming (1/s), PERSON_TRACK_CUES order: least-squares
        slopes over each window, batched over persons."""
        c = self.cfg
        speed, loom, _ = self._fit(ids, c.window_s)
        out = np.zeros((len(speed), len(PERSON_TRACK_CUES)))
        out[:, 0] = speed
        out[:, 1] = loom
        out[:, 2] = np.abs(loom)
        if c.ground_check and not self.ground.upright:
            out[:, 1:] = 0.0  # seen from above, box height is not the person's: its change is not looming
        lo, hi = c.clamp
        return np.clip(np.nan_to_num(out, nan=0.0, posinf=hi, neginf=lo), lo, hi)

    def track_values(self, ids) -> np.ndarray:
        """(N, K) every track cue the config computes, ``cfg.track_cue_names`` in order (the Stage 2 pair
        columns are their symmetric terms)."""
        blocks = [self.track_cues(ids)]
        if self.cfg.long_window_s > 0:
            blocks.append(self.long_speed(ids))
        if self.cfg.speed_error != "none":
            blocks.append(getattr(self, SPEED_ERROR_CUES[self.cfg.speed_error][1])(ids))
        if self.cfg.relative_aspect:
            blocks.append(self.relative_aspects(ids))
        return np.hstack(blocks)

    def long_speed(self, ids) -> np.ndarray:
        """(N, 1) ground speed (m/s) over the last ``long_window_s`` seconds (LONG_SPEED_FEATURE_NAMES' cue);
        zeros while it is off (0)."""
        c = self.cfg
        n = len(np.asarray(ids).reshape(-1))
        if not c.long_window_s > 0:
            return np.zeros((n, 1))
        lo, hi = c.clamp
        return np.clip(np.nan_to_num(self._fit(ids, c.long_window_s)[0], nan=0.0), lo, hi)[:, None]

    def speed_errors(self, ids) -> np.ndarray:
        """(N, 1) the standard error (m/s) of the ground speed over window_s, (N, 2) with the one over
        long_window_s beside it where that is on (SPEED_SE_FEATURE_NAMES, LONG_SPEED_SE_FEATURE_NAMES); 0 where
        a track is too short or the ground check fails."""
        cap = self.cfg.max_speed_mps
        out = np.stack([self._fit(ids, span)[2] for span in self._speed_spans()], axis=1)
        return np.clip(np.nan_to_num(out, nan=0.0, posinf=cap), 0.0, cap)

    def speed_snr(self, ids) -> np.ndarray:
        """(N, 1) or (N, 2) as :meth:`speed_errors`: each ground speed over its standard error (floored at
        snr_floor_mps), capped at SNR_CAP; 0 where a track is too short or the ground check fails."""
        fits = [self._fit(ids, span) for span in self._speed_spans()]
        ratio = np.stack([speed / np.maximum(se, self.cfg.snr_floor_mps) for speed, _, se in fits], axis=1)
        return np.clip(np.nan_to_num(ratio, nan=0.0, posinf=SNR_CAP), 0.0, SNR_CAP)

    def _speed_spans(self) -> tuple[float, ...]:
        c = self.cfg
        return (c.window_s, c.long_window_s) if c.long_window_s > 0 else (c.window_s,)

    def _fit(self, ids, span: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_slopes` over the last ``span`` seconds of the tracks ``ids``, once per frame and span (the
        track cues, the long speed and the speed errors read the same fits); zeros for an empty window."""
        self._stacked_tracks(ids)  # drops the fits of another frame or other ids
        if span not in self._fits:
            w, pid, counts, sel = self._stacked_windows(ids, span)
            if len(w) == 0:
                self._fits[span] = (np.zeros(len(counts)),) * 3
            else:
                self._fits[span] = self._slopes(w, pid, counts, self._stacked_ground(ids)[sel])
        return self._fits[span]

    def _slopes(self, w: np.ndarray, pid: np.ndarray, counts: np.ndarray,
                g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per person of stacked windows (samples ``w``, their ground positions ``g`` in the camera's frame):
        ground speed (m/s, capped; 0 where the ground check fails), looming (1/s), least-squares slopes
        batched over persons, and the speed's standard error (m/s: the residual spread about both ground axes'
        lines, per axis, over the spread of the times; 0 with fewer than 3 samples or where the ground check
        fails)."""
        c = self.cfg
        n = len(counts)
        cnt = np.maximum(counts, 1)
        if c.odometry:
            g = self._over_the_ground(g, w[:, 6:9], pid, n)

        def centred(v):
            return v - (np.bincount(pid, weights=v, minlength=n) / cnt)[pid]

        t = centred(w[:, 0])
        denom = np.bincount(pid, weights=t**2, minlength=n)
        gx, gz = centred(g[:, 0]), centred(g[:, 1])
        slope = [np.bincount(pid, weights=t * v, minlength=n) for v in (gx, gz, centred(np.log(w[:, 3])))]
        have = (counts > 0) & (denom > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            vx, vz, loom = (np.where(have, s / np.where(have, denom, 1.0), 0.0) for s in slope)
        speed = np.where(have, np.minimum(np.hypot(vx, vz), c.max_speed_mps), 0.0)
        rss = np.bincount(pid, weights=(gx - vx[pid] * t) ** 2 + (gz - vz[pid] * t) ** 2, minlength=n)
        fitted = have & (counts >= 3)  # a line through 2 samples leaves no residual to measure the noise by
        with np.errstate(divide="ignore", invalid="ignore"):
            se = np.where(fitted, np.sqrt(rss / (2.0 * np.maximum(counts - 2, 1)) / np.where(fitted, denom, 1.0)), 0.0)
        if c.ground_check and not self.ground.reliable:
            speed = se = np.zeros(n)  # metres of a law the boxes do not follow (see ground_plane_valid)
        return speed, loom, se

    def _over_the_ground(self, g: np.ndarray, pose: np.ndarray, pid: np.ndarray, n: int) -> np.ndarray:
        """Ground positions (S, 2) in the camera's ground frame moved into the odometry frame with each sample's
        camera pose (S, 3), for the persons all of whose window samples have one (the others keep the camera
        frame: a window half in each would read a jump as speed)."""
        known = np.isfinite(pose).all(axis=1)
        whole = np.bincount(pid, weights=(~known).astype(np.float64), minlength=n) == 0
        use = known & whole[pid]
        if not use.any():
            return g
        if self._size is not None and self._size[2]:  # panorama: ground_positions gives (-forward, -right)
            right, fwd = -g[:, 1], -g[:, 0]
        else:
            right, fwd = g[:, 0], g[:, 1]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        # REP 103: forward is (cos yaw, sin yaw), right is (sin yaw, -cos yaw)
        world = np.stack([pose[:, 0] + fwd * c + right * s, pose[:, 1] + fwd * s - right * c], axis=1)
        return np.where(use[:, None], world, g)

    def limb_cues(self, ids) -> np.ndarray:
        """(N, 3) lower / upper limb motion (h/s, mean over the window) and the lower half's periodicity."""
        c = self.cfg
        w, pid, counts, _ = self._stacked_windows(ids)
        n = len(counts)
        out = np.zeros((n, len(PERSON_LIMB_CUES)))
        if len(w) == 0:
            return out
        known = np.isfinite(w[:, 4])
        kp = pid[known]
        nk = np.bincount(kp, minlength=n)
        have = nk > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            for col in (0, 1):
                s = np.bincount(kp, weights=w[known, 4 + col], minlength=n)
                out[:, col] = np.where(have, s / np.maximum(nk, 1), 0.0)
        out[:, 2] = batched_periodicity(w[known, 0], w[known, 4], kp, n, c.period_s)
        return out


def periodicity(times: np.ndarray, values: np.ndarray, period_s: tuple[float, float]) -> float:
    """Largest normalised autocorrelation (0..1) of ``values`` at lags between period_s[0] and period_s[1]
    seconds (in samples, from the median sampling interval); 0 with fewer than 5 samples, a flat series or
    no lag in range."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) < 5:
        return 0.0
    dt = float(np.median(np.diff(times)))
    if not dt > 0:
        return 0.0
    v = v - v.mean()
    var = float((v**2).sum())
    if var <= 1e-12:
        return 0.0
    lags = range(max(1, int(round(period_s[0] / dt))), min(len(v) - 2, int(round(period_s[1] / dt))) + 1)
    best = 0.0
    for lag in lags:
        r = float((v[:-lag] * v[lag:]).sum()) / var * len(v) / (len(v) - lag)
        best = max(best, r)
    return float(np.clip(best, 0.0, 1.0))


def batched_periodicity(times: np.ndarray, values: np.ndarray, group: np.ndarray, n_groups: int,
                        period_s: tuple[float, float]) -> np.ndarray:
    """(n_groups,) :func:`periodicity` of each group's samples (``group``: sorted labels, each group's samples
    in time order), batched: the series padded with zeros into rows and every lag taken for all rows at once."""
    out = np.zeros(n_groups)
    v = np.asarray(values, dtype=np.float64)
    g = np.asarray(group, dtype=np.int64)
    if len(v) == 0:
        return out
    n = np.bincount(g, minlength=n_groups)
    starts = np.concatenate(([0], np.cumsum(n)[:-1]))
    pos = np.arange(len(v)) - starts[g]
    width = int(n.max())
    if width < 5:
        return out
    tm = np.full((n_groups, width), np.nan)
    tm[g, pos] = times
    # median sampling interval per row: the diffs sorted with +inf padding, the middle one(s) picked
    d = np.diff(tm, axis=1)
    d = np.sort(np.where(np.isnan(d), np.inf, d), axis=1)
    m = np.maximum(n - 1, 1)
    r = np.arange(n_groups)
    dt = (d[r, np.minimum((m - 1) // 2, width - 2)] + d[r, np.minimum(m // 2, width - 2)]) / 2.0
    vm = np.zeros((n_groups, width))
    vm[g, pos] = v
    mean = vm.sum(axis=1) / np.maximum(n, 1)
    vm[g, pos] = v - mean[g]
    var = (vm**2).sum(axis=1)
    ok = (n >= 5) & (dt > 0) & (var > 1e-12)
    if not ok.any():
        return out
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lo = np.maximum(1.0, np.round(period_s[0] / np.where(ok, dt, 1.0)))
        hi = np.minimum(n - 2.0, np.round(period_s[1] / np.where(ok, dt, 1.0)))
    best = np.zeros(n_groups)
    top = int(min(width - 2, np.max(np.where(ok, hi, 0.0))))
    for lag in range(int(np.min(lo[ok])), top + 1):
        use = ok & (lag >= lo) & (lag <= hi)
        if not use.any():
            continue
        s = (vm[:, :-lag] * vm[:, lag:]).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            rr = s / np.where(use, var, 1.0) * n / np.where(use, n - lag, 1)
        best = np.where(use, np.maximum(best, rr), best)
    return np.clip(np.where(ok, best, 0.0), 0.0, 1.0)
