"""Dense optical flow, ego-motion compensation and O(1)-per-box flow statistics.

Flow runs from the previous to the current frame (``flow[y, x]`` is where the previous frame's pixel
``(x, y)`` went), as in the paper. Frames are turned grey and resized to the working ``scale`` once, and the
flow of a frame pair is computed once and shared by every person pair of the frame (the reference recomputed
it twice per pair). Everything here works at the working scale: a box maps to it with ``* scale`` and a flow
value maps back to original pixels with ``/ scale``.

Ego-motion compensation removes the camera's own motion, estimated on the background (pixels outside every
person box): ``median`` subtracts the median background flow (a pure pan), ``homography`` subtracts the flow
of a RANSAC homography fitted to the background (pan, zoom / forward motion, rotation of a distant or planar
background) and falls back to the median when the fit fails. :func:`compensation_report` measures both.

:class:`BoxFlowStats` sums flow statistics over boxes with integral images, so a box or the pixel union of
two boxes costs O(1), vectorised over all pairs.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from pairint.config import MissingKeyError, OneOf, Range, build_section, plain, setting

BACKENDS = ("farneback", "dis")
COMPENSATIONS = ("none", "median", "homography")
_DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


# The sections of conf/flow/*.yaml as build_section reads them (keys, types, ranges); FlowConfig flattens
# them into the settings the estimators use.
@dataclass(frozen=True)
class _Background:
    box_margin: float
    border: float
    sample_points: int
    min_points: int


@dataclass(frozen=True)
class _Homography:
    ransac_threshold: float
    max_iters: int
    confidence: float


@dataclass(frozen=True)
class _Farneback:
    pyr_scale: float
    levels: int
    winsize: int
    iterations: int
    poly_n: int
    poly_sigma: float
    flags: int


def _dis_setting(setter: str):
    """An optional DIS override, with the cv2.DISOpticalFlow setter that applies it."""
    return dataclasses.field(default=None, metadata={"setter": setter})


@dataclass(frozen=True)
class _DisOverrides:
    """DIS parameters set on top of the preset (each one a cv2 setter); null: the preset's."""

    finest_scale: int | None = _dis_setting("setFinestScale")
    patch_size: int | None = _dis_setting("setPatchSize")
    patch_stride: int | None = _dis_setting("setPatchStride")
    grad_descent_iterations: int | None = _dis_setting("setGradientDescentIterations")
    variational_refinement_iterations: int | None = _dis_setting("setVariationalRefinementIterations")
    variational_refinement_alpha: float | None = _dis_setting("setVariationalRefinementAlpha")
    variational_refinement_delta: float | None = _dis_setting("setVariationalRefinementDelta")
    variational_refinement_gamma: float | None = _dis_setting("setVariationalRefinementGamma")
    use_mean_normalization: bool | None = _dis_setting("setUseMeanNormalization")
    use_spatial_propagation: bool | None = _dis_setting("setUseSpatialPropagation")


# DIS parameters that may be overridden on top of the preset (conf key -> cv2 setter)
_DIS_SETTERS = {f.name: f.metadata["setter"] for f in dataclasses.fields(_DisOverrides)}


@dataclass(frozen=True)
class _Dis:
    preset: str = setting(check=OneOf(*_DIS_PRESETS))
    overrides: _DisOverrides | None = None


@dataclass(frozen=True)
class _FlowSection:
    backend: str = setting(check=OneOf(*BACKENDS))
    scale: float = setting(check=Range(0, 4, open_lo=True))
    compensation: str = setting(check=OneOf(*COMPENSATIONS))
    background: _Background = setting()
    homography: _Homography = setting()
    farneback: _Farneback | None = None  # needed by backend=farneback only
    dis: _Dis | None = None  # needed by backend=dis only
    # forward: flow[y, x] is where the previous frame's pixel went, the paper's; read inside the current
    # frame's boxes, the part of a box a walker has just moved into holds background flow, so the mean
    # motion falls with the displacement per frame (DIS on a textured patch moving 12 px a frame, 30 % of
    # its width: 0.89 of its motion forward, 0.98 backward; tests/test_flow.py).
    # backward: minus the flow from the current frame to the previous, laid out on the current frame's
    # pixels, where the boxes are. Unset in older configs: forward
    direction: str = setting("forward", check=OneOf("forward", "backward"))


@dataclass(frozen=True)
class FlowConfig:
    """Parsed ``conf/flow/*.yaml``. Build it with :meth:`from_config`: every setting comes from the config
    (the backend section that is not used stays empty)."""

    backend: str
    scale: float
    compensation: str
    box_margin: float
    border: float
    sample_points: int
    min_points: int
    ransac_threshold: float
    ransac_max_iters: int
    ransac_confidence: float
    farneback: tuple = ()  # (name, value) items, hashable so that estimators can be cached per config
    direction: str = "forward"
    dis_preset: str = ""
    dis_overrides: tuple = ()

    @classmethod
    def from_config(cls, cfg, where: str = "flow") -> FlowConfig:
        """From the ``flow`` section (a mapping); unknown keys, wrong types and values out of range are a
        ConfigError naming the dotted key (``flow.scale: expected a number, got 'abc'``)."""
        if isinstance(cfg, FlowConfig):
            return cfg
        c = build_section(_FlowSection, plain(cfg), where)
        used = c.farneback if c.backend == "farneback" else c.dis
        if used is None:
            raise MissingKeyError(f"{where}.{c.backend}: missing key {c.backend!r} (backend={c.backend} reads it)")
        farneback = dataclasses.asdict(c.farneback) if c.backend == "farneback" else {}
        dis_overrides = {}
        if c.backend == "dis" and c.dis.overrides is not None:
            dis_overrides = {k: v for k, v in dataclasses.asdict(c.dis.overrides).items() if v is not None}
        bg, hom = c.background, c.homography
        return cls(
            backend=c.backend,
            direction=c.direction,
            scale=c.scale,
            compensation=c.compensation,
            box_margin=bg.box_margin,
            border=bg.border,
            sample_points=bg.sample_points,
            min_points=bg.min_points,
            ransac_threshold=hom.ransac_threshold,
            ransac_max_iters=hom.max_iters,
            ransac_confidence=hom.confidence,
            farneback=tuple(farneback.items()),
            dis_preset=c.dis.preset if c.backend == "dis" else "",
            dis_overrides=tuple(sorted(dis_overrides.items())),
        )


@dataclass(frozen=True)
class FlowField:
    """Dense flow of one frame pair at the working scale.

    ``flow`` is (h, w, 2) float32, x then y, in working pixels per frame pair; ``scale`` is working pixels
    per original pixel. ``compensation`` says which ego-motion model was subtracted (``none`` when it was
    off or could not be estimated) and ``background`` holds it: the (2,) median flow or the (3, 3)
    homography, in working pixels.
    """

    flow: np.ndarray
    scale: float
    compensation: str = "none"
    background: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.flow.shape[0], self.flow.shape[1]


def grey_at_scale(image: np.ndarray, scale: float) -> np.ndarray:
    """uint8 grey image (BGR, BGRA or already grey input) resized to ``scale``."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 images, got dtype {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 3:
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    elif image.ndim == 3 and image.shape[2] == 4:
        grey = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    elif image.ndim == 2:
        grey = image
    else:
        raise ValueError(f"frames must be (H, W), (H, W, 3) or (H, W, 4) images, got shape {image.shape}")
    if scale == 1.0:
        return np.ascontiguousarray(grey)
    h, w = grey.shape
    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
    interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR  # area averaging avoids aliasing
    return cv2.resize(grey, size, interpolation=interp)


class FlowEstimator:
    """Computes :class:`FlowField` s for one flow config; keeps the DIS object and, when used as a stream
    (:meth:`step`), the previous frame's grey image so that each frame is converted and resized once.
    Not thread-safe: use one per thread."""

    def __init__(self, cfg) -> None:
        self.cfg = FlowConfig.from_config(cfg)
        self._dis = None
        self._dis_shape: tuple[int, int] | None = None
        self._prev_grey: np.ndarray | None = None

    def _dis_for(self, shape: tuple[int, int]):
        # OpenCV's DIS keeps its pyramid depth from the first frame size it saw: a new size needs a new one
        if self._dis is None or self._dis_shape != shape:
            self._dis = cv2.DISOpticalFlow_create(_DIS_PRESETS[self.cfg.dis_preset])
            for key, value in self.cfg.dis_overrides:
                getattr(self._dis, _DIS_SETTERS[key])(value)
            self._dis_shape = shape
        return self._dis

    def raw_flow(self, prev_grey: np.ndarray, curr_grey: np.ndarray) -> np.ndarray:
        """(h, w, 2) float32 flow between two working-scale grey images, no compensation."""
        if prev_grey.shape != curr_grey.shape:
            raise ValueError(f"frame sizes differ: previous {prev_grey.shape}, current {curr_grey.shape}")
        first, second = (curr_grey, prev_grey) if self.cfg.direction == "backward" else (prev_grey, curr_grey)
        if self.cfg.backend == "dis":
            flow = self._dis_for(prev_grey.shape).calc(first, second, None)
        else:
            flow = cv2.calcOpticalFlowFarneback(first, second, None, **dict(self.cfg.farneback))
        flow = np.asarray(flow, dtype=np.float32)
        return -flow if self.cfg.direction == "backward" else flow

    def flow(self, prev_bgr: np.ndarray, curr_bgr: np.ndarray, boxes: np.ndarray | None = None) -> FlowField:
        """Compensated flow from ``prev_bgr`` to ``curr_bgr``; ``boxes`` (N, 4 x, y, w, h, original pixels)
        are the persons, left out of the background."""
        s = self.cfg.scale
        return self.grey_flow(grey_at_scale(prev_bgr, s), grey_at_scale(curr_bgr, s), boxes)

    def step(self, curr_bgr: np.ndarray, boxes: np.ndarray | None = None) -> FlowField | None:
        """Streaming use: flow from the previous call's frame to this one (None on the first frame, or
        when the frame size changed)."""
        curr = grey_at_scale(curr_bgr, self.cfg.scale)
        prev, self._prev_grey = self._prev_grey, curr
        if prev is None or prev.shape != curr.shape:
            return None
        return self.grey_flow(prev, curr, boxes)

    def reset(self) -> None:
        self._prev_grey = None

    def grey(self, bgr: np.ndarray) -> np.ndarray:
        """The working-scale grey image that :meth:`grey_flow` takes."""
        return grey_at_scale(bgr, self.cfg.scale)

    def grey_flow(self, prev: np.ndarray, curr: np.ndarray, boxes: np.ndarray | None) -> FlowField:
        """Compensated flow between two working-scale grey images (from :meth:`grey`)."""
        raw = self.raw_flow(prev, curr)
        return compensated_flow(raw, self.cfg.scale, boxes, self.cfg)


@lru_cache(maxsize=8)
def _estimator_for(cfg: FlowConfig) -> FlowEstimator:
    return FlowEstimator(cfg)


def dense_flow(prev_bgr: np.ndarray, curr_bgr: np.ndarray, cfg, boxes: np.ndarray | None = None) -> FlowField:
    """Flow from ``prev_bgr`` to ``curr_bgr`` at the config's working scale, ego-motion compensated as the
    config says. ``boxes`` (N, 4 x, y, w, h, original pixels) are left out of the background: the persons
    of the current frame (``box_margin`` covers their motion since the previous one; pass the previous
    frame's boxes too for fast motion). None: everything is background.

    Uses one cached :class:`FlowEstimator` per config; a streaming caller should hold its own and use
    :meth:`FlowEstimator.step`, which converts each frame once."""
    return _estimator_for(FlowConfig.from_config(cfg)).flow(prev_bgr, curr_bgr, boxes)


# --------------------------------------------------------------------------------------------------------
# Ego-motion compensation


def box_rects(boxes: np.ndarray, scale: float, shape: tuple[int, int]) -> np.ndarray:
    """(N, 4) int64 pixel rectangles x1, y1, x2, y2 (end exclusive) of x, y, w, h boxes at ``scale``:
    truncation towards zero as the reference's ``int()``, clipped to the image; an empty box has
    x2 == x1 or y2 == y1."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    h, w = shape
    x, y, bw, bh = (boxes[:, i] * scale for i in range(4))
    x1 = np.clip(np.trunc(x), 0, w)
    y1 = np.clip(np.trunc(y), 0, h)
    x2 = np.clip(np.trunc(x + bw), 0, w)
    y2 = np.clip(np.trunc(y + bh), 0, h)
    x2 = np.maximum(x2, x1)
    y2 = np.maximum(y2, y1)
    return np.stack([x1, y1, x2, y2], axis=1).astype(np.int64)


def background_mask(shape: tuple[int, int], boxes: np.ndarray | None, scale: float, cfg) -> np.ndarray:
    """(h, w) bool: pixels at working scale outside every person box (grown by ``box_margin``) and
    outside the image border band."""
    cfg = FlowConfig.from_config(cfg)
    h, w = shape
    mask = np.zeros((h, w), dtype=bool)
    by, bx = int(round(cfg.border * h)), int(round(cfg.border * w))
    mask[by : h - by, bx : w - bx] = True
    if boxes is not None and len(boxes):
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        m = cfg.box_margin
        grown = b + m * b[:, [2, 3, 2, 3]] * np.array([-1.0, -1.0, 2.0, 2.0])
        rects = box_rects(grown, scale, shape)
        rects[:, 2:] = np.minimum(rects[:, 2:] + 1, [w, h])  # round the grown box outwards
        for x1, y1, x2, y2 in rects:  # one slice per person, not per pair
            mask[y1:y2, x1:x2] = False
    return mask


def _background_points(mask: np.ndarray, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of a regular grid of about ``n_points`` points inside ``mask``."""
    h, w = mask.shape
    step = max(1, int(math.sqrt(h * w / max(n_points, 1))))
    ys, xs = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    keep = mask[ys, xs]
    return ys[keep], xs[keep]


def homography_flow(H: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(h, w, 2) float32 flow ``H(p) - p`` that the homography induces at every pixel p."""
    h, w = shape
    H = np.asarray(H, dtype=np.float64)
    x = np.arange(w, dtype=np.float32)
    y = np.arange(h, dtype=np.float32)[:, None]
    # row + column broadcasts keep this to a few full-image float32 passes
    den = np.float32(H[2, 0]) * x + (np.float32(H[2, 1]) * y + np.float32(H[2, 2]))
    np.copyto(den, np.float32(1e-9), where=np.abs(den) < 1e-9)
    inv = np.reciprocal(den, out=den)
    out = np.empty((h, w, 2), dtype=np.float32)
    for k, coord in ((0, x), (1, y)):
        num = np.float32(H[k, 0]) * x + (np.float32(H[k, 1]) * y + np.float32(H[k, 2]))
        np.multiply(num, inv, out=num)
        np.subtract(num, coord, out=out[..., k])
    return out


def compensated_flow(
    flow: np.ndarray, scale: float, boxes: np.ndarray | None, cfg, method: str | None = None
) -> FlowField:
    """Subtract the camera's motion, estimated on the background, from a raw working-scale ``flow``.

    ``method`` overrides the config's ``compensation``. ``homography`` falls back to ``median`` when there
    are too few background points or the fit fails; ``median`` falls back to no compensation when there
    are too few points. The returned field records what was actually applied.
    """
    cfg = FlowConfig.from_config(cfg)
    method = cfg.compensation if method is None else method
    if method not in COMPENSATIONS:
        raise ValueError(f"compensation must be one of {COMPENSATIONS}, got {method!r}")
    flow = np.asarray(flow, dtype=np.float32)
    if method == "none":
        return FlowField(flow, scale, "none", None)
    shape = flow.shape[:2]
    ys, xs = _background_points(background_mask(shape, boxes, scale, cfg), cfg.sample_points)
    if len(ys) < cfg.min_points:
        return FlowField(flow, scale, "none", None)
    vec = flow[ys, xs]  # (P, 2)
    if method == "homography":
        src = np.stack([xs, ys], axis=1).astype(np.float32)
        H, inliers = cv2.findHomography(
            src,
            src + vec,
            cv2.RANSAC,
            ransacReprojThreshold=cfg.ransac_threshold,
            maxIters=cfg.ransac_max_iters,
            confidence=cfg.ransac_confidence,
        )
        if H is not None and inliers is not None and int(inliers.sum()) >= cfg.min_points and np.isfinite(H).all():
            return FlowField(flow - homography_flow(H, shape), scale, "homography", H)
    median = np.median(vec, axis=0).astype(np.float32)
    # cv2 subtracts a per-channel scalar ~10x faster than numpy's broadcast over a length-2 last axis
    shifted = cv2.subtract(flow, (float(median[0]), float(median[1]), 0.0, 0.0))
    return FlowField(shifted, scale, "median", median)


def camera_motion(field: FlowField, dt: float, grid: int = 9) -> float:
    """How fast the camera's own motion sweeps the background, in image heights per second: the median
    displacement, over a ``grid`` x ``grid`` lattice of the image, of the background model that compensation
    fitted (the homography, or the median shift). NaN where the field holds none (compensation off, or too
    few background points) or ``dt`` is not positive: the camera's motion is then unknown. Scale-free: the
    same for any image size, working scale or frame rate."""
    if field.background is None or field.compensation == "none" or not dt > 0:
        return float("nan")
    if field.compensation == "median":
        shift = float(np.hypot(*np.asarray(field.background, dtype=np.float64)))
    else:
        h, w = field.shape
        xs, ys = np.meshgrid(np.linspace(0, w - 1, grid), np.linspace(0, h - 1, grid))
        pts = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
        mapped = np.asarray(field.background, dtype=np.float64) @ pts
        finite = np.abs(mapped[2]) > 1e-9  # a point the homography sends to infinity says nothing
        if not finite.any():
            return float("nan")
        moved = mapped[:2, finite] / mapped[2, finite] - pts[:2, finite]
        shift = float(np.median(np.hypot(*moved)))
    # working pixels per frame pair -> image heights per second (the field's own height, in working pixels)
    return shift / field.shape[0] / dt if np.isfinite(shift) else float("nan")


@dataclass
class CompensationSample:
    """One frame pair for :func:`compensation_report`.

    ``boxes``: person boxes (N, 4 x, y, w, h, original pixels) left out of the background.
    ``objects``: optional regions (M, 4 x, y, w, h) of independently moving objects *in the previous frame*
    (flow lives on the previous frame's grid) and ``object_motions`` (M, 2): their own image motion in
    original pixels per frame pair, camera motion excluded.
    """

    prev: np.ndarray
    curr: np.ndarray
    boxes: np.ndarray | None = None
    objects: np.ndarray | None = None
    object_motions: np.ndarray | None = None


def compensation_report(
    samples: Iterable[CompensationSample], cfg, methods: Sequence[str] = COMPENSATIONS
) -> dict[str, dict]:
    """Per compensation method: mean residual background flow magnitude and mean error of the objects'
    own motion (both in original pixels per frame pair), the mean compensation time ``ms`` and the mean
    raw flow time ``flow_ms`` (the same for every method).

    The raw flow is computed once per sample with the config's backend and scale and every method is
    applied to it. Background residual is measured on the background mask the compensation uses; the
    object's flow is the median over its region. ``object_error_px`` is None when no sample has objects.
    ``applied`` counts which model was actually used (fallbacks show here).
    """
    cfg = FlowConfig.from_config(cfg)
    est = FlowEstimator(cfg)
    s = cfg.scale
    rows: dict[str, dict[str, list]] = {m: {"bg": [], "obj": [], "ms": [], "applied": []} for m in methods}
    flow_ms = []
    for sample in samples:
        t0 = time.perf_counter()
        raw = est.raw_flow(grey_at_scale(sample.prev, s), grey_at_scale(sample.curr, s))
        flow_ms.append((time.perf_counter() - t0) * 1e3)
        bg = background_mask(raw.shape[:2], sample.boxes, s, cfg)
        for m in methods:
            t0 = time.perf_counter()
            ff = compensated_flow(raw, s, sample.boxes, cfg, method=m)
            rows[m]["ms"].append((time.perf_counter() - t0) * 1e3)
            rows[m]["applied"].append(ff.compensation)
            if bg.any():
                rows[m]["bg"].append(float(np.linalg.norm(ff.flow[bg], axis=1).mean()) / s)
            if sample.objects is not None and len(sample.objects):
                rects = box_rects(sample.objects, s, raw.shape[:2])
                motions = np.asarray(sample.object_motions, dtype=np.float64).reshape(-1, 2)
                for (x1, y1, x2, y2), motion in zip(rects, motions):
                    region = ff.flow[y1:y2, x1:x2].reshape(-1, 2)
                    if len(region):
                        rows[m]["obj"].append(float(np.linalg.norm(np.median(region, axis=0) / s - motion)))
    report = {}
    for m, r in rows.items():
        report[m] = {
            "background_residual_px": float(np.mean(r["bg"])) if r["bg"] else None,
            "object_error_px": float(np.mean(r["obj"])) if r["obj"] else None,
            "ms": float(np.mean(r["ms"])) if r["ms"] else None,
            "flow_ms": float(np.mean(flow_ms)) if flow_ms else None,
            "applied": {a: r["applied"].count(a) for a in sorted(set(r["applied"]))},
            "samples": len(r["ms"]),
        }
    return report


# --------------------------------------------------------------------------------------------------------
# Box statistics with integral images

BOX_CHANNELS: tuple[str, ...] = ("mag", "mag2", "abs_fx", "abs_fy", "fx", "fy")
DIRECTION_CHANNELS: tuple[str, ...] = ("cos", "sin", "moving", "pixels")


class BoxFlowStats:
    """Sums of flow statistics over person boxes and over the pixel union of box pairs, O(1) per box.

    Channels (:data:`BOX_CHANNELS`): flow magnitude, magnitude squared, |fx|, |fy|, fx, fy, in working
    pixels. Magnitude and its square use float64 integral images (their variance must not cancel to
    noise); the others float32 (sums good to ~1e-5 relative). Integral images cover only the bounding
    rectangle of all boxes. Union sums are ``sum(A) + sum(B) - sum(A intersect B)``: the pixel union of
    the two masks, as the reference.

    :meth:`direction_sums` gives the sums of cos, sin and the count of pixels faster than a threshold,
    with float32 integral images (counts exact) on the lattice of every ``direction_stride``-th pixel
    (in image coordinates, so it does not depend on the crop): dense flow is smooth over several pixels,
    so a stride of 2 gives the same direction statistics for a quarter of the memory. Each distinct
    threshold value costs three integral images; callers snap thresholds to a few values
    (see :mod:`pairint.features.motion`).
    """

    def __init__(self, field: FlowField, boxes: np.ndarray, direction_stride: int = 1) -> None:
        if int(direction_stride) < 1:
            raise ValueError(f"direction_stride must be >= 1, got {direction_stride}")
        self.scale = field.scale
        self.stride = int(direction_stride)
        rects = box_rects(boxes, field.scale, field.shape)
        nonempty = (rects[:, 2] > rects[:, 0]) & (rects[:, 3] > rects[:, 1])
        if nonempty.any():
            ox1, oy1 = rects[nonempty, 0].min(), rects[nonempty, 1].min()
            ox2, oy2 = rects[nonempty, 2].max(), rects[nonempty, 3].max()
        else:
            ox1 = oy1 = ox2 = oy2 = 0
        # rectangles relative to the crop; empty ones collapse to a zero-area corner
        r = np.where(nonempty[:, None], rects - np.array([ox1, oy1, ox1, oy1]), 0)
        self.rects = r
        self.counts = _rect_area(r)
        self._width = int(ox2 - ox1) + 1  # row length of the integral images
        # the direction lattice: pixels whose image coordinates are multiples of the stride
        st = self.stride
        lat = np.where(nonempty[:, None], -(-rects // st) - np.array([-(-ox1 // st), -(-oy1 // st)] * 2), 0)
        self._lattice_rects = lat
        self._lattice_width = int(-(-ox2 // st) - -(-ox1 // st)) + 1
        self._direction_cache: dict[float, list[np.ndarray]] = {}
        crop = np.asarray(field.flow[oy1:oy2, ox1:ox2], dtype=np.float32)
        if not crop.size:
            self._lattice = None
            self._integrals = [np.zeros((1, 1))] * len(BOX_CHANNELS)
            self._width = 1
            return
        fx, fy = cv2.split(crop)
        mag = cv2.magnitude(fx, fy)
        # sum and sum of squares accumulated in float64 in one pass (the squares too)
        self._integrals = list(cv2.integral2(mag, sdepth=cv2.CV_64F, sqdepth=cv2.CV_64F))
        self._integrals += [cv2.integral(c, sdepth=cv2.CV_32F) for c in (np.abs(fx), np.abs(fy), fx, fy)]
        sub = (slice((-oy1) % st, None, st), slice((-ox1) % st, None, st))
        lmag, lfx, lfy = (np.ascontiguousarray(a[sub]) for a in (mag, fx, fy))
        safe = np.maximum(lmag, np.float32(1e-12))
        self._lattice = (lmag, lfx / safe, lfy / safe)

    def box_sums(self) -> np.ndarray:
        """(N, 6) sums of :data:`BOX_CHANNELS` over each box."""
        return _rect_sums(self._integrals, self.rects, self._width)

    def union_sums(self, ia: np.ndarray, ib: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M, 6) channel sums and (M,) pixel counts over the pixel union of boxes ia[k] and ib[k]."""
        ia, ib = np.asarray(ia, dtype=np.int64), np.asarray(ib, dtype=np.int64)
        inter = _intersections(self.rects, ia, ib)
        sums = _union_sums(self._integrals, self.rects, self._width, ia, ib, inter)
        return sums, self.counts[ia] + self.counts[ib] - _rect_area(inter)

    def direction_sums(self, thresholds: np.ndarray, ia: np.ndarray, ib: np.ndarray | None = None) -> np.ndarray:
        """(K, 4) :data:`DIRECTION_CHANNELS` over the direction lattice of box ia[k], or of the union of
        ia[k] and ib[k] when ``ib`` is given: sums of cos and sin of the flow angle and the count of
        pixels with magnitude above ``thresholds[k]`` (working pixels), and the count of all its pixels."""
        ia = np.asarray(ia, dtype=np.int64).reshape(-1)
        thresholds = np.asarray(thresholds, dtype=np.float64).reshape(-1)
        if len(thresholds) != len(ia):
            raise ValueError(f"{len(thresholds)} thresholds for {len(ia)} boxes / pairs")
        out = np.zeros((len(ia), 4), dtype=np.float64)
        if not len(ia) or self._lattice is None:
            return out
        lat, width = self._lattice_rects, self._lattice_width
        if ib is None:
            out[:, 3] = _rect_area(lat[ia])
        else:
            ib = np.asarray(ib, dtype=np.int64).reshape(-1)
            inter = _intersections(lat, ia, ib)
            out[:, 3] = _rect_area(lat[ia]) + _rect_area(lat[ib]) - _rect_area(inter)
        for tau in np.unique(thresholds):  # a few distinct thresholds per frame, never one per pair
            sel = thresholds == tau
            integrals = self._direction_integrals(float(tau))
            if ib is None:
                out[sel, :3] = _rect_sums(integrals, lat[ia[sel]], width)
            else:
                out[sel, :3] = _union_sums(integrals, lat, width, ia[sel], ib[sel], inter[sel])
        return out

    def _direction_integrals(self, tau: float) -> list[np.ndarray]:
        if tau not in self._direction_cache:
            mag, cos, sin = self._lattice
            _, moving = cv2.threshold(mag, tau, 1.0, cv2.THRESH_BINARY)  # float32 1 where mag > tau
            channels = (cos * moving, sin * moving, moving)
            self._direction_cache[tau] = [cv2.integral(c, sdepth=cv2.CV_32F) for c in channels]
        return self._direction_cache[tau]


def _intersections(rects: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
    a, b = rects[ia], rects[ib]
    x1 = np.maximum(a[:, 0], b[:, 0])
    y1 = np.maximum(a[:, 1], b[:, 1])
    x2 = np.maximum(np.minimum(a[:, 2], b[:, 2]), x1)
    y2 = np.maximum(np.minimum(a[:, 3], b[:, 3]), y1)
    return np.stack([x1, y1, x2, y2], axis=1)


def _union_sums(integrals, rects, width, ia, ib, inter) -> np.ndarray:
    m = len(ia)
    sums = _rect_sums(integrals, np.concatenate([rects[ia], rects[ib], inter]), width)
    return (sums[:m] + sums[m : 2 * m]) - sums[2 * m :]  # (A + B) - I: symmetric in A and B bitwise


def _rect_sums(integrals: list[np.ndarray], rects: np.ndarray, width: int) -> np.ndarray:
    """(K, C) sums over rectangles x1, y1, x2, y2: one flat gather of the 4 corners per channel."""
    x1, y1, x2, y2 = rects[:, 0], rects[:, 1], rects[:, 2], rects[:, 3]
    corners = np.stack([y2 * width + x2, y1 * width + x2, y2 * width + x1, y1 * width + x1])
    v = np.array([integral.reshape(-1)[corners] for integral in integrals], dtype=np.float64)  # (C, 4, K)
    out = ((v[:, 0] - v[:, 1]) - (v[:, 2] - v[:, 3])).T
    # an empty rectangle sums to exactly 0, not to the rounding residue of four corner values
    out[(x2 <= x1) | (y2 <= y1)] = 0.0
    return out


def _rect_area(rects: np.ndarray) -> np.ndarray:
    return ((rects[:, 2] - rects[:, 0]) * (rects[:, 3] - rects[:, 1])).astype(np.float64)
