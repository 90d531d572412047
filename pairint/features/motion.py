"""Stage 2 geometric-motion pair features (the paper's 10-D vector) and track-motion cues.

The 10-D vector keeps the reference code's order (reference notes §2.7) but is built as the paper intends
and in units that transfer across cameras and frame rates:

====  ===================  ==================================================================================
 pos  name                 definition (A, B: the two boxes; union: the pixel union of their masks)
====  ===================  ==================================================================================
 0    dist_h               centre distance / mean height
 1    dist_w               centre distance / mean width
 2    flow_mean            mean flow magnitude over the union, in mean box heights per second (h/s)
 3    flow_std             population std of that magnitude, h/s
 4    vertical_dominance   mean|fy| / max(mean|fx|, eps) over the union (eps in h/s), clamped
 5    aspect_ratio         mean of h/w
 6    rel_height           mean height / image height
 7    rel_bottom           mean box bottom / image height
 8    direction            mean resultant length R of the flow direction over union pixels faster than
                           ``direction.min_speed`` h/s (0 with too few such pixels)
 9    synchrony            similarity of A's and B's OWN flow mean, flow std, aspect ratio and vertical
                           dominance: prod_k (1 - clip(|a_k - b_k| / norm_k, 0, 1)) ** w_k (§2.6)
====  ===================  ==================================================================================

The reference divided flow by box area (px per px^2, ~1e-4) per frame pair, so its values depended on the
camera, the resolution and the frame rate, and it computed synchrony from two identical vectors, so it was
always 1.0. Here flow is divided by box height (working pixels) and by dt, so features 2 and 3 and the
moving-pixel threshold of 8 are per second and per body size; synchrony compares per-person statistics
(box A alone vs box B alone). Every feature is symmetric in A and B by construction: f(A, B) == f(B, A) bitwise.

No valid flow (no previous frame, dt <= 0) gives motion statistics of 0, i.e. the pair looks static;
empty boxes (outside the image) give 0 flow statistics. Nothing is ever NaN.

Track motion (beyond the paper): :class:`TrackHistory` keeps a short window of each track's box centre
and gives least-squares velocities in box heights per second; :func:`pair_track_features` turns them into
symmetric pair cues. It serves offline cache building (iterate a scene's frames) and online inference
(frame by frame) alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pairint.config import OneOf, Range, build_section, plain, setting
from pairint.features.flow import BoxFlowStats, FlowField
from pairint.data.panorama import wrapped_offset
from pairint.data.schema import TIME_EPS_S
from pairint.features.geometry import stage2_box_features
from pairint.features.choices import resolved_auto
from pairint.features.person_motion import PersonMotionConfig

FEATURE_NAMES: tuple[str, ...] = (
    "dist_h",
    "dist_w",
    "flow_mean",
    "flow_std",
    "vertical_dominance",
    "aspect_ratio",
    "rel_height",
    "rel_bottom",
    "direction",
    "synchrony",
)
FEATURE_SETS: dict[str, list[int]] = {
    "geometry": [0, 1, 5, 6, 7],
    "motion": [2, 3, 4, 8, 9],
    "both": list(range(10)),
}
PERSON_STAT_NAMES: tuple[str, ...] = (
    "speed_mean",
    "speed_std",
    "abs_vx",
    "abs_vy",
    "vx",
    "vy",
    "vertical_dominance",
    "direction",
    "aspect_ratio",
)
TRACK_FEATURE_NAMES: tuple[str, ...] = (
    "track_mean_speed",
    "track_speed_diff",
    "track_speed_ratio",
    "track_heading_cos",
    "track_velocity_diff",
    "track_closing_rate",
    "track_valid",
)
_SYNC_KEYS = ("flow_mean", "flow_std", "aspect", "vertical_dominance")


@dataclass(frozen=True)
class TrackConfig:
    """Parsed ``track`` section of ``conf/features/stage2.yaml``: :meth:`from_config` takes the section
    itself or any config holding it under ``track`` (so Stage 1 can use track motion alone)."""

    window_s: float = setting(check=Range(0, open_lo=True))
    max_samples: int = setting(check=Range(2, integer=True))
    max_tracks: int = setting(check=Range(1, integer=True))
    forget_s: float = setting()
    min_samples: int = setting(check=Range(2, integer=True))
    min_span_s: float = setting()
    static_speed: float = setting()
    clamp: tuple[float, float] = setting(check=Range(), ordered=True)

    @classmethod
    def from_config(cls, cfg, where: str = "features") -> TrackConfig:
        """``where``: the dotted key of the config holding ``track`` (named in errors)."""
        if isinstance(cfg, TrackConfig):
            return cfg
        if isinstance(cfg, Stage2FeatureConfig):
            return cfg.track
        c = plain(cfg)
        return build_section(cls, plain(c["track"]) if "track" in c else c, f"{where}.track")


@dataclass(frozen=True)
class _VerticalDominance:
    eps: float
    max: float


@dataclass(frozen=True)
class _Direction:
    min_speed: float
    min_pixels: int
    min_fraction: float
    level_ratio: float = setting(check=Range(1, open_lo=True))
    stride: int = setting()


@dataclass(frozen=True)
class _SyncWeights:  # one per cue of _SYNC_KEYS, in that order
    flow_mean: float = setting(check=Range(0))
    flow_std: float = setting(check=Range(0))
    aspect: float = setting(check=Range(0))
    vertical_dominance: float = setting(check=Range(0))


@dataclass(frozen=True)
class _SyncNorms:
    flow_mean: float = setting(check=Range(0, open_lo=True))
    flow_std: float = setting(check=Range(0, open_lo=True))
    aspect: float = setting(check=Range(0, open_lo=True))
    vertical_dominance: float = setting(check=Range(0, open_lo=True))


@dataclass(frozen=True)
class _Synchrony:
    weights: _SyncWeights
    norms: _SyncNorms


@dataclass(frozen=True)
class _FeaturesSection:
    """conf/features/stage2.yaml as build_section reads it; Stage2FeatureConfig flattens it."""

    feature_set: str = setting(key="set", check=OneOf(*FEATURE_SETS))
    eps: float = setting()
    clamp: tuple[float, float] = setting(check=Range(), ordered=True)
    vertical_dominance: _VerticalDominance = setting()
    direction: _Direction = setting()
    synchrony: _Synchrony = setting()
    track: TrackConfig = setting()
    # read by PersonMotionConfig and the table builders; declared so that their keys are checked too
    person_motion: PersonMotionConfig | None = None
    motion: str | None = setting(None, check=OneOf("auto", "flow", "track", "both"))
    # Stage 2 columns left out of the vector by name (an ablation; Stage2Featurizer checks the names)
    exclude: tuple[str, ...] = ()


@dataclass(frozen=True)
class Stage2FeatureConfig:
    """Parsed ``conf/features/stage2.yaml`` (the ``features`` group). Parse once with :meth:`from_config`
    and pass the result to the feature functions in a loop; they also accept the raw config."""

    feature_set: str
    eps: float
    clamp: tuple[float, float]
    vdom_eps: float
    vdom_max: float
    dir_min_speed: float
    dir_min_pixels: int
    dir_min_fraction: float
    level_ratio: float
    dir_stride: int
    sync_weights: tuple[float, float, float, float]
    sync_norms: tuple[float, float, float, float]
    track: TrackConfig

    @classmethod
    def from_config(cls, cfg, where: str = "features") -> Stage2FeatureConfig:
        """``where``: the section's dotted key (``features``; Stage 1's ``motion_features``), named in errors."""
        if isinstance(cfg, Stage2FeatureConfig):
            return cfg
        c = build_section(_FeaturesSection, resolved_auto(plain(cfg)), where)
        vd, dr, sy = c.vertical_dominance, c.direction, c.synchrony
        return cls(
            feature_set=c.feature_set,
            eps=c.eps,
            clamp=c.clamp,
            vdom_eps=vd.eps,
            vdom_max=vd.max,
            dir_min_speed=dr.min_speed,
            dir_min_pixels=dr.min_pixels,
            dir_min_fraction=dr.min_fraction,
            level_ratio=dr.level_ratio,
            dir_stride=dr.stride,
            sync_weights=tuple(getattr(sy.weights, k) for k in _SYNC_KEYS),  # type: ignore[arg-type]
            sync_norms=tuple(getattr(sy.norms, k) for k in _SYNC_KEYS),  # type: ignore[arg-type]
            track=c.track,
        )


def select_features(features: np.ndarray, feature_set: str) -> np.ndarray:
    """The columns of an (M, 10) feature array that ``feature_set`` (a key of FEATURE_SETS) uses."""
    if feature_set not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {feature_set!r}; known: {tuple(FEATURE_SETS)}")
    return np.asarray(features)[:, FEATURE_SETS[feature_set]]


def _checked_boxes(boxes) -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"boxes must be an (N, 4) array of x, y, w, h, got shape {b.shape}")
    if not np.isfinite(b).all():
        raise ValueError("boxes contain a non-finite value")
    return b


def _checked_pairs(ia, ib, n: int) -> tuple[np.ndarray, np.ndarray]:
    ia = np.asarray(ia, dtype=np.int64).reshape(-1)
    ib = np.asarray(ib, dtype=np.int64).reshape(-1)
    if len(ia) != len(ib):
        raise ValueError(f"pair index arrays differ in length: {len(ia)} vs {len(ib)}")
    if len(ia) and (min(ia.min(), ib.min()) < 0 or max(ia.max(), ib.max()) >= n):
        raise ValueError(f"pair indices must lie in [0, {n}) for {n} persons")
    if np.any(ia == ib):
        raise ValueError("a pair needs two different persons (ia == ib somewhere)")
    return ia, ib


def _motion_valid(field: FlowField | None, dt: float) -> bool:
    return field is not None and math.isfinite(float(dt)) and float(dt) > 0


@dataclass(frozen=True)
class PersonFlowStats:
    """Each person's own flow statistics over its box (arrays of length N). Speeds are in the person's
    box heights per second; ``direction`` is the mean resultant length over its moving pixels."""

    speed_mean: np.ndarray
    speed_std: np.ndarray
    abs_vx: np.ndarray
    abs_vy: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vertical_dominance: np.ndarray
    direction: np.ndarray
    aspect_ratio: np.ndarray
    pixels: np.ndarray  # box pixels at the working scale (0: box outside the image)

    def as_array(self) -> np.ndarray:
        """(N, len(PERSON_STAT_NAMES)) float32 in PERSON_STAT_NAMES order."""
        return np.stack([getattr(self, k) for k in PERSON_STAT_NAMES], axis=1).astype(np.float32)


def _flow_summary(sums: np.ndarray, counts: np.ndarray, unit: np.ndarray, c: Stage2FeatureConfig):
    """Mean / std of speed, mean |vx|, |vy|, vx, vy (h/s) and vertical dominance from channel sums over
    ``counts`` pixels; ``unit`` converts working pixels per frame pair to h/s (height_px * dt)."""
    n = np.maximum(counts, 1.0)
    mean = sums / n[:, None]
    var = np.maximum(mean[:, 1] - mean[:, 0] ** 2, 0.0)
    u = np.maximum(unit, 1e-12)
    speed_mean = mean[:, 0] / u
    speed_std = np.sqrt(var) / u
    abs_vx, abs_vy = mean[:, 2] / u, mean[:, 3] / u
    vx, vy = mean[:, 4] / u, mean[:, 5] / u
    vdom = np.clip(abs_vy / np.maximum(abs_vx, c.vdom_eps), 0.0, c.vdom_max)
    return speed_mean, speed_std, abs_vx, abs_vy, vx, vy, vdom


def _direction_thresholds(
    height: np.ndarray, image_height: float, scale: float, dt: float, c: Stage2FeatureConfig
) -> np.ndarray:
    """Working-pixel magnitude above which a pixel counts as moving for boxes / pairs of ``height``:
    ``min_speed`` h/s, with the height's share of the image snapped to powers of ``level_ratio`` so that a
    frame needs only a few thresholds (one set of integral images each). Snapping the *relative* height
    keeps the threshold exactly proportional to image size and frame interval."""
    rel = np.maximum(height, c.eps) / image_height
    snapped = c.level_ratio ** np.round(np.log(rel) / math.log(c.level_ratio))
    return c.dir_min_speed * snapped * (image_height * scale * dt)


def _resultant(dsums: np.ndarray, stride: int, c: Stage2FeatureConfig) -> np.ndarray:
    """Mean resultant length from direction sums (cos, sin, moving, pixels on a lattice of ``stride``);
    0 when too few pixels move (``min_pixels`` counts working-scale pixels, a floor for tiny boxes;
    ``min_fraction`` of the union is the scale-free rule)."""
    moving = dsums[:, 2]
    enough = (moving * stride**2 >= c.dir_min_pixels) & (moving >= c.dir_min_fraction * dsums[:, 3]) & (moving > 0)
    r = np.hypot(dsums[:, 0], dsums[:, 1]) / np.maximum(moving, 1.0)
    return np.where(enough, np.clip(r, 0.0, 1.0), 0.0)


def person_flow_stats(
    flow_field: FlowField | None,
    boxes: np.ndarray,
    dt: float,
    image_height: float,
    cfg,
    box_stats: BoxFlowStats | None = None,
    with_direction: bool = True,
) -> PersonFlowStats:
    """Each person's own flow statistics over its box (see :class:`PersonFlowStats`).

    ``flow_field`` is the frame pair's (compensated) flow, ``dt`` the time between the two frames in
    seconds (None or dt <= 0 gives zero motion), ``image_height`` the original image height in pixels.
    ``box_stats`` can be passed to reuse integral images;
    ``with_direction=False`` skips the direction consistency (left 0), which costs integral images of its own.
    """
    c = Stage2FeatureConfig.from_config(cfg)
    b = _checked_boxes(boxes)
    n = len(b)
    aspect = np.clip(b[:, 3] / np.maximum(b[:, 2], c.eps), *c.clamp)
    zeros = np.zeros(n, dtype=np.float64)
    if not _motion_valid(flow_field, dt) or n == 0:
        return PersonFlowStats(zeros, zeros, zeros, zeros, zeros, zeros, zeros, zeros, aspect, zeros)
    assert flow_field is not None
    stats = box_stats if box_stats is not None else BoxFlowStats(flow_field, b, c.dir_stride)
    unit = np.maximum(b[:, 3], c.eps) * flow_field.scale * float(dt)
    counts = stats.counts
    speed_mean, speed_std, abs_vx, abs_vy, vx, vy, vdom = _flow_summary(stats.box_sums(), counts, unit, c)
    if with_direction:
        tau = _direction_thresholds(b[:, 3], max(float(image_height), c.eps), flow_field.scale, float(dt), c)
        direction = _resultant(stats.direction_sums(tau, np.arange(n)), stats.stride, c)
    else:
        direction = zeros
    return PersonFlowStats(speed_mean, speed_std, abs_vx, abs_vy, vx, vy, vdom, direction, aspect, counts)


def interaction_synchrony(
    person_stats: PersonFlowStats, ia: np.ndarray, ib: np.ndarray, cfg
) -> np.ndarray:
    """(M,) synchrony of pairs (ia[k], ib[k]) from the persons' own statistics (reference §2.6 formula,
    our normalisers): 1 = same speed, speed spread, posture and vertical dominance."""
    c = Stage2FeatureConfig.from_config(cfg)
    ps = person_stats
    cues = (ps.speed_mean, ps.speed_std, ps.aspect_ratio, ps.vertical_dominance)
    sync = np.ones(len(ia), dtype=np.float64)
    for values, norm, weight in zip(cues, c.sync_norms, c.sync_weights):
        sim = 1.0 - np.clip(np.abs(values[ia] - values[ib]) / norm, 0.0, 1.0)
        sync = sync * sim**weight
    return sync


def pair_motion_features(
    flow_field: FlowField | None,
    boxes: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    dt: float,
    image_height: float,
    cfg,
    box_stats: BoxFlowStats | None = None,
    person_stats: PersonFlowStats | None = None,
    period: float | None = None,
) -> np.ndarray:
    """(M, 10) float32 Stage 2 features of the pairs (ia[k], ib[k]) of ``boxes`` (N, 4 x, y, w, h in
    original pixels), in FEATURE_NAMES order.

    ``flow_field``: the frame pair's compensated flow (None: no motion); ``dt``: seconds between the two
    frames (``curr.time - prev.time``); ``image_height``: original image height in pixels. ``box_stats`` /
    ``person_stats`` may be passed in to share work with other callers; ``period``: a panorama's width (its
    distances go the short way round the seam).
    """
    c = Stage2FeatureConfig.from_config(cfg)
    b = _checked_boxes(boxes)
    ia, ib = _checked_pairs(ia, ib, len(b))
    m = len(ia)
    out = np.zeros((m, len(FEATURE_NAMES)), dtype=np.float64)
    if m == 0:
        return out.astype(np.float32)
    # the box-only terms (geometry.STAGE2_BOX_FEATURE_NAMES, in the order of FEATURE_SETS["geometry"]) are the
    # ones Stage 2 computes without pixels: one function for both
    out[:, FEATURE_SETS["geometry"]] = stage2_box_features(b, ia, ib, image_height, eps=c.eps, clamp=c.clamp, period=period)
    mean_h = (b[ia, 3] + b[ib, 3]) / 2.0
    img_h = max(float(image_height), c.eps)
    if _motion_valid(flow_field, dt):
        assert flow_field is not None
        stats = box_stats if box_stats is not None else BoxFlowStats(flow_field, b, c.dir_stride)
        unit = np.maximum(mean_h, c.eps) * flow_field.scale * float(dt)
        sums, counts = stats.union_sums(ia, ib)
        speed_mean, speed_std, _, _, _, _, vdom = _flow_summary(sums, counts, unit, c)
        out[:, 2], out[:, 3], out[:, 4] = speed_mean, speed_std, vdom
        tau = _direction_thresholds(mean_h, img_h, flow_field.scale, float(dt), c)
        out[:, 8] = _resultant(stats.direction_sums(tau, ia, ib), stats.stride, c)
        if person_stats is None:
            person_stats = person_flow_stats(flow_field, b, dt, img_h, c, box_stats=stats, with_direction=False)
    elif person_stats is None:
        person_stats = person_flow_stats(None, b, dt, img_h, c)
    out[:, 9] = interaction_synchrony(person_stats, ia, ib, c)
    lo, hi = c.clamp
    out = np.clip(np.nan_to_num(out, nan=0.0, posinf=hi, neginf=lo), lo, hi)
    return out.astype(np.float32)


# --------------------------------------------------------------------------------------------------------
# Track motion


class TrackHistory:
    """Streaming, constant-memory history of box centres per track, for velocities over a time window.

    Each track has a ring buffer of ``max_samples`` (time, centre x, centre y, height); samples closer in
    time than ``window_s / (max_samples - 1)`` to the last stored one are skipped, so the buffer always
    spans the window whatever the frame rate. A track not seen for ``forget_s`` is dropped; with more than
    ``max_tracks`` live tracks the least recently seen is dropped. Times must not go backwards: call
    :meth:`reset` (or make a new history) for a new scene.
    """

    def __init__(
        self,
        window_s: float,
        *,
        max_tracks: int,
        max_samples: int,
        forget_s: float,
        min_samples: int,
        min_span_s: float,
    ) -> None:
        if not (window_s > 0 and math.isfinite(window_s)):
            raise ValueError(f"window_s must be a positive number of seconds, got {window_s}")
        if max_tracks < 1 or max_samples < 2 or min_samples < 2:
            raise ValueError("need max_tracks >= 1, max_samples >= 2 and min_samples >= 2")
        self.window_s = float(window_s)
        self.max_tracks = int(max_tracks)
        self.max_samples = int(max_samples)
        self.forget_s = float(forget_s)
        self.min_samples = int(min_samples)
        self.min_span_s = float(min_span_s)
        self._min_interval = self.window_s / (self.max_samples - 1)
        self._data = np.full((self.max_tracks, self.max_samples, 4), np.nan)  # t, cx, cy, h
        self._head = np.zeros(self.max_tracks, dtype=np.int64)
        self._last_seen = np.full(self.max_tracks, -np.inf)
        self._slot_of: dict[int, int] = {}
        self._now: float | None = None

    @classmethod
    def from_config(cls, cfg) -> TrackHistory:
        """From the features config (or its ``track`` section, or a :class:`TrackConfig`)."""
        c = TrackConfig.from_config(cfg)
        return cls(
            c.window_s,
            max_tracks=c.max_tracks,
            max_samples=c.max_samples,
            forget_s=c.forget_s,
            min_samples=c.min_samples,
            min_span_s=c.min_span_s,
        )

    def __len__(self) -> int:
        return len(self._slot_of)

    @property
    def now(self) -> float | None:
        return self._now

    def reset(self) -> None:
        self._data[:] = np.nan
        self._head[:] = 0
        self._last_seen[:] = -np.inf
        self._slot_of.clear()
        self._now = None

    def update(self, time: float, track_ids, boxes, period: float | None = None) -> None:
        """Add one frame: ``track_ids`` (N,) and their ``boxes`` (N, 4 x, y, w, h) at ``time`` seconds.
        ``period``: a panorama's width (:func:`~pairint.data.panorama.seam_period`): a track crossing the
        seam keeps moving the short way round instead of jumping a whole image width."""
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"time must be finite, got {time}")
        if self._now is not None and time < self._now:
            raise ValueError(f"time went backwards ({time} < {self._now}); call reset() for a new scene")
        ids = [int(t) for t in np.asarray(track_ids).reshape(-1)]
        b = _checked_boxes(boxes) if len(ids) else np.zeros((0, 4))
        if len(b) != len(ids):
            raise ValueError(f"{len(ids)} track ids for {len(b)} boxes")
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate track ids in one frame: {ids}")
        if len(ids) > self.max_tracks:
            raise ValueError(f"{len(ids)} tracks in one frame, more than max_tracks={self.max_tracks}")
        self._now = time
        self._forget(time - self.forget_s - TIME_EPS_S)
        current = set(ids)
        for tid, (x, y, w, h) in zip(ids, b):  # one step per person, not per pair
            slot = self._slot_of.get(tid)
            if slot is None:
                slot = self._new_slot(current)
                self._slot_of[tid] = slot
            head = self._head[slot]
            last, last_cx = self._data[slot, (head - 1) % self.max_samples, :2]
            cx = x + w / 2.0
            if period is not None and math.isfinite(last_cx):  # unwrapped: centres stay continuous over the seam
                cx = float(last_cx + wrapped_offset(cx, last_cx, period))
            sample = (time, cx, y + h / 2.0, h)
            if last == time:  # same frame again: replace
                self._data[slot, (head - 1) % self.max_samples] = sample
            elif not (time - last < self._min_interval - TIME_EPS_S):  # also true when there is no sample yet (NaN)
                self._data[slot, head % self.max_samples] = sample
                self._head[slot] = head + 1
            self._last_seen[slot] = time

    def velocities(self, track_ids) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) box-centre velocity of each track in its mean box heights per second (least-squares slope
        over the last ``window_s``), and an (N,) bool mask of those with enough history (others are 0)."""
        ids = [int(t) for t in np.asarray(track_ids).reshape(-1)]
        n = len(ids)
        vel = np.zeros((n, 2), dtype=np.float64)
        valid = np.zeros(n, dtype=bool)
        slots = np.array([self._slot_of.get(t, -1) for t in ids], dtype=np.int64)
        known = slots >= 0
        if self._now is None or not known.any():
            return vel, valid
        d = self._data[slots[known]]  # (K, S, 4)
        t = d[..., 0] - self._now  # relative times keep the sums well conditioned
        use = np.isfinite(t) & (t >= -self.window_s - TIME_EPS_S)
        wgt = use.astype(np.float64)
        cnt = wgt.sum(1)
        safe = np.maximum(cnt, 1.0)
        t0 = np.where(use, t, 0.0)
        tbar = (t0 * wgt).sum(1) / safe
        dtc = np.where(use, t0 - tbar[:, None], 0.0)
        stt = (dtc**2).sum(1)
        span = np.where(use, t0, -np.inf).max(1) - np.where(use, t0, np.inf).min(1)
        vals = np.where(use[..., None], d[..., 1:4], 0.0)
        mean = vals.sum(1) / safe[:, None]  # cx, cy, h
        slope = (dtc[..., None] * (vals[..., :2] - mean[:, None, :2])).sum(1) / np.maximum(stt, 1e-12)[:, None]
        # a span of min_span_s up to rounding counts: frame times t0 + k / fps and k * (1 / fps) differ in the last
        # bit, and must not decide whether a track has a velocity on a frame
        ok = (cnt >= self.min_samples) & (span >= self.min_span_s - TIME_EPS_S) & (mean[:, 2] > 0) & (stt > 0)
        v = np.where(ok[:, None], slope / np.maximum(mean[:, 2:3], 1e-12), 0.0)
        vel[known] = v
        valid[known] = ok
        return vel, valid

    def _forget(self, before: float) -> None:
        stale = [tid for tid, s in self._slot_of.items() if self._last_seen[s] < before]
        for tid in stale:
            self._free(tid)

    def _free(self, tid: int) -> None:
        slot = self._slot_of.pop(tid)
        self._data[slot] = np.nan
        self._head[slot] = 0
        self._last_seen[slot] = -np.inf

    def _new_slot(self, current: set[int]) -> int:
        used = set(self._slot_of.values())
        if len(used) < self.max_tracks:
            return next(s for s in range(self.max_tracks) if s not in used)
        # full: drop the least recently seen track that is not in this frame
        victims = [(self._last_seen[s], tid) for tid, s in self._slot_of.items() if tid not in current]
        _, tid = min(victims)
        slot = self._slot_of[tid]
        self._free(tid)
        return slot


def pair_track_features(
    velocities: np.ndarray, valid: np.ndarray, boxes: np.ndarray, ia: np.ndarray, ib: np.ndarray, cfg,
    period: float | None = None,
) -> np.ndarray:
    """(M, 7) float32 symmetric track-motion features of pairs (ia[k], ib[k]), in TRACK_FEATURE_NAMES order.

    ``velocities`` (N, 2, box heights per second) and ``valid`` (N,) come from
    :meth:`TrackHistory.velocities`; ``boxes`` (N, 4) give the current centres. Mean speed, |speed
    difference|, speed ratio min/max (1 when both stand), heading cosine (0 when either stands),
    velocity-difference norm, closing rate (each person's speed towards the other, A->B and B->A averaged;
    > 0 approaching) and a 1/0 flag that both velocities are valid. Pairs without it are all 0.
    """
    c = TrackConfig.from_config(cfg)
    b = _checked_boxes(boxes)
    ia, ib = _checked_pairs(ia, ib, len(b))
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    ok = np.asarray(valid, dtype=bool).reshape(-1)
    if len(v) != len(b) or len(ok) != len(b):
        raise ValueError(f"{len(v)} velocities / {len(ok)} valid flags for {len(b)} boxes")
    v = np.where(np.isfinite(v) & ok[:, None], v, 0.0)
    va, vb = v[ia], v[ib]
    sa, sb = np.hypot(va[:, 0], va[:, 1]), np.hypot(vb[:, 0], vb[:, 1])
    fast, slow = np.maximum(sa, sb), np.minimum(sa, sb)
    static = c.static_speed
    both_moving = (sa >= static) & (sb >= static)
    ratio = np.where(fast < static, 1.0, slow / np.maximum(fast, 1e-12))
    dot = va[:, 0] * vb[:, 0] + va[:, 1] * vb[:, 1]
    heading = np.where(both_moving, dot / np.maximum(sa * sb, 1e-12), 0.0)
    vdiff = np.hypot(va[:, 0] - vb[:, 0], va[:, 1] - vb[:, 1])
    cx, cy = b[:, 0] + b[:, 2] / 2.0, b[:, 1] + b[:, 3] / 2.0
    dx, dy = wrapped_offset(cx[ib], cx[ia], period), cy[ib] - cy[ia]  # A -> B; B -> A is its exact negation
    dist = np.hypot(dx, dy)
    inv = np.where(dist > 0, 1.0 / np.maximum(dist, 1e-12), 0.0)
    close_a = (va[:, 0] * dx + va[:, 1] * dy) * inv
    close_b = (vb[:, 0] * -dx + vb[:, 1] * -dy) * inv
    both = ok[ia] & ok[ib]
    out = np.stack(
        [(sa + sb) / 2.0, np.abs(sa - sb), ratio, np.clip(heading, -1.0, 1.0), vdiff, (close_a + close_b) / 2.0],
        axis=1,
    )
    out = np.where(both[:, None], out, 0.0)
    lo, hi = c.clamp
    out = np.clip(np.nan_to_num(out, nan=0.0, posinf=hi, neginf=lo), lo, hi)
    return np.concatenate([out, both[:, None].astype(np.float64)], axis=1).astype(np.float32)
