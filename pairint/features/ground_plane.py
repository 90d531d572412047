"""Per-scene ground plane from the person boxes themselves, and each person's ground position in metres.

Model. People stand on a flat ground and are about ``body_height_m`` (H) tall; the camera is at an unknown
height Hc above the ground, pitched down by an unknown small angle theta, with focal length f (pixels) and
principal point at the image centre (cx, cy). With the horizon row y_h = cy - f tan(theta), a person at
horizontal distance Z has its foot at

    y_foot - y_h = f Hc / (cos(theta) z_f),      z_f = Z cos(theta) + Hc sin(theta)   (depth along the axis)

and its box height is h = f H Z / (z_f z_t) with z_t = Z cos(theta) + (Hc - H) sin(theta). For a level
camera (theta = 0) this is the linear law h = (H / Hc) (y_foot - y_h): box height grows linearly with the
foot's distance below the horizon. :func:`fit_ground_plane` fits that line robustly (slope a = H / Hc and
horizon y_h); :class:`GroundPlaneEstimator` collects (y_foot, h) samples online, fits the line, refines
(y_h, Hc) with the exact tilted model, and maps boxes to ground coordinates.

What is determined and what is not.

* The slope a = H / Hc and the horizon y_h are determined by the boxes alone (and do not depend on f):
  camera height is known in units of body height, and the horizon in pixels.
* The focal length is NOT determined by boxes of a level camera (f cancels from the h-vs-y_foot law). It
  is a documented prior, f = width / (2 tan(hfov / 2)) with hfov = 60 degrees, unless the caller gives
  f. For a panorama (360 degrees wide) f = width / (2 pi) exactly, so there is no prior there.
* Hence: lateral offsets X = (u - cx) H / h (level camera) are f-free; depth Z = f H / h scales with f,
  so a wrong f (true hfov 90 degrees instead of 60: f off by a factor 1.73) stretches distances *in depth*
  by that factor while leaving side-by-side distances right. Two people walking side by side across the
  view are measured well; a pair one behind the other is measured up to the f error. With tilt, y_h and f
  give theta, so a wrong f also misjudges the tilt a little.
* Everything is in units of the assumed body height: a child (1.2 m) reads 40 % farther away than it is,
  and real heights vary by about +-7 %, which is the floor of the per-person depth error.

Depth from the box height (Z ~ f H / h) and depth from the foot row (the foot's ray hitting the ground)
are combined by inverse variance: near the horizon (a low camera, a far person) the foot row is
ill-conditioned and the height wins; for a high camera the foot row is sharp and wins.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

DEFAULT_HFOV_DEG = 60.0
PRIOR_CAMERA_HEIGHT_M = 1.2   # the fallback when the boxes do not determine the fit (a robot's camera)
HEIGHT_SPREAD = 0.07          # relative spread of real body heights (and box height noise)
FOOT_JITTER = 0.04            # foot row noise, as a fraction of the box height
# When the law h ~ foot row - horizon does not describe the boxes, positions from it are noise. Measured on
# the scenes at hand (scripts/ground_plane_check.py): median relative residual 0.037 on PETS 2009 and
# 0.035-0.166 on the demo cameras; on CAVIAR's lobby camera, looking nearly straight down, no fit in 12 of 20
# clips and 0.11-0.47 in the others, with boxes wider than tall (median h / w 0.52-0.93) in every clip. A
# camera that sees people upright sees their boxes taller than wide, which is what separates the two.
RELIABLE_RESIDUAL = 0.2
UPRIGHT_ASPECT = 1.0          # median box height / width at or above which people are seen upright


def whole_in_view(top, foot, height: float):
    """Whether a box (its top and foot rows; scalars or arrays) is cut by neither the top nor the bottom border
    of an image ``height`` rows tall: only then are its foot row and height the person's."""
    return (top > 1.0) & (foot < height - 1.0)


@dataclass(frozen=True)
class GroundPlaneFit:
    """The fitted law h = slope * (y_foot - horizon_y); ``from_prior`` when the samples did not suffice."""

    horizon_y: float
    slope: float
    n_samples: int
    from_prior: bool

    @property
    def camera_height_over_body(self) -> float:
        """Hc / H for a level camera."""
        return 1.0 / self.slope


def _line_fit(y: np.ndarray, h: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """Weighted least squares of h = a y + b, residuals relative to h (weights 1 / h^2)."""
    ww = w / np.maximum(h, 1e-9) ** 2
    A = np.stack([y, np.ones_like(y)], axis=1)
    sol, *_ = np.linalg.lstsq(A * np.sqrt(ww)[:, None], h * np.sqrt(ww), rcond=None)
    return float(sol[0]), float(sol[1])


def fit_ground_plane(
    foot_y,
    heights,
    *,
    prior_horizon_y: float | None = None,
    prior_slope: float | None = None,
    min_samples: int = 8,
    trim_fraction: float = 0.2,
    iterations: int = 4,
) -> GroundPlaneFit:
    """Robust fit of h = slope * (y_foot - horizon_y) to box samples (pixels).

    Trimmed least squares on residuals relative to the box height: fit, drop the ``trim_fraction`` worst
    samples (sitting people, partial boxes, children), refit, a few times. The fit is scale-free: scaling
    every foot row and height by s scales the horizon by s and leaves the slope unchanged. Falls back to
    the prior (both ``prior_*`` must then be given, else ValueError) when there are fewer than
    ``min_samples`` samples, when the foot rows barely vary (spread under 5 % of the median height: every
    person at one depth) or when the slope comes out non-positive.
    """
    y = np.asarray(foot_y, dtype=np.float64).ravel()
    h = np.asarray(heights, dtype=np.float64).ravel()
    if y.shape != h.shape:
        raise ValueError(f"foot_y and heights differ in length ({y.size} vs {h.size})")
    ok = np.isfinite(y) & np.isfinite(h) & (h > 0)
    y, h = y[ok], h[ok]

    def prior(n: int) -> GroundPlaneFit:
        if prior_horizon_y is None or prior_slope is None:
            raise ValueError(f"ground-plane fit is undetermined from {n} samples and no prior was given")
        return GroundPlaneFit(float(prior_horizon_y), float(prior_slope), n, True)

    if y.size < min_samples or np.std(y) < 0.05 * np.median(h):
        return prior(int(y.size))
    keep = np.ones(y.size, dtype=bool)
    a = b = 0.0
    for _ in range(iterations):
        a, b = _line_fit(y[keep], h[keep], np.ones(int(keep.sum())))
        resid = np.abs(h - (a * y + b)) / h
        n_keep = max(min_samples, int(round((1.0 - trim_fraction) * y.size)))
        keep = np.zeros(y.size, dtype=bool)
        keep[np.argsort(resid, kind="stable")[:n_keep]] = True
    a, b = _line_fit(y[keep], h[keep], np.ones(int(keep.sum())))
    if not (a > 0 and math.isfinite(a) and math.isfinite(b)):
        return prior(int(y.size))
    return GroundPlaneFit(horizon_y=-b / a, slope=a, n_samples=int(y.size), from_prior=False)


def prior_focal_px(width: float, hfov_deg: float = DEFAULT_HFOV_DEG) -> float:
    """f = width / (2 tan(hfov / 2)): the focal-length prior for an ordinary camera."""
    return float(width) / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))


def _tilted_height(y_foot, horizon_y, camera_h, body_h, f, cy):
    """Predicted box height of a person of height body_h whose foot is at row y_foot (exact tilted model)."""
    theta = math.atan2(cy - horizon_y, f)
    c, s = math.cos(theta), math.sin(theta)
    delta = np.maximum(y_foot - horizon_y, 1e-6)
    z_f = f * camera_h / (c * delta)
    Z = (z_f - camera_h * s) / c
    z_t = Z * c + (camera_h - body_h) * s
    return f * body_h * Z / (z_f * z_t)


class GroundPlaneEstimator:
    """Online per-scene ground plane from boxes; :meth:`ground_positions` maps boxes to metres.

    ``update`` adds the boxes of one frame (boxes touching the bottom or top border are left out: their
    foot or head is cut off) to a sliding window of ``window`` samples and refits. A change of image size
    or of the panorama flag starts afresh. ``focal_px`` overrides the focal-length prior (see module doc).
    """

    def __init__(self, body_height_m: float = 1.7, *, hfov_deg: float = DEFAULT_HFOV_DEG,
                 focal_px: float | None = None, window: int = 2000, min_samples: int = 8,
                 prior_camera_height_m: float = PRIOR_CAMERA_HEIGHT_M, refine_tilt: bool = True) -> None:
        if body_height_m <= 0 or prior_camera_height_m <= 0 or window < min_samples:
            raise ValueError("body height and prior camera height must be positive and window >= min_samples")
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"ground plane: hfov_deg must be in (0, 180) degrees, got {hfov_deg}")
        self.body_height_m = float(body_height_m)
        self.hfov_deg = float(hfov_deg)
        self.focal_override = focal_px
        self.min_samples = int(min_samples)
        self.prior_camera_height_m = float(prior_camera_height_m)
        self.refine_tilt = refine_tilt
        self._samples: deque[tuple[float, float]] = deque(maxlen=int(window))
        self._aspects: deque[float] = deque(maxlen=int(window))
        self.median_aspect = math.nan  # median box h / w of the whole boxes in the window
        self.relative_residual = math.inf  # median |h - law| / h over the samples, at the last fit
        self._size: tuple[float, float, bool] | None = None
        self._new_samples = 0
        self.fit: GroundPlaneFit | None = None
        self.horizon_y = 0.0
        self.camera_height_m = self.prior_camera_height_m
        # variance (px^2) of a common shift of every foot row, a camera pitching on a rolling robot: set by the
        # caller that measures it (PersonMotionTracker with pitch_jitter), it weighs the foot-row depth down
        # against the depth from the box height, which pitch does not move
        self.pitch_jitter_px2 = 0.0

    # -- geometry of the current image
    def focal_px(self) -> float:
        width, _, panoramic = self._size_or_error()
        if panoramic:
            return width / (2.0 * math.pi)
        return float(self.focal_override) if self.focal_override else prior_focal_px(width, self.hfov_deg)

    def set_focal_px(self, focal_px: float | None) -> bool:
        """Use the camera's focal length in pixels (None: the hfov_deg prior); whether it changed. A change drops
        the fit, whose tilt refinement reads the focal length, so the next :meth:`update` refits."""
        if focal_px == self.focal_override:
            return False
        self.focal_override = focal_px
        self.fit = None
        return True

    def _size_or_error(self) -> tuple[float, float, bool]:
        if self._size is None:
            raise ValueError("GroundPlaneEstimator: call update() with a frame first")
        return self._size

    def update(self, boxes_xywh, width: float, height: float, panoramic: bool = False) -> GroundPlaneFit:
        size = (float(width), float(height), bool(panoramic))
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width} x {height}")
        if size != self._size:
            self._samples.clear()
            self._aspects.clear()
            self._size = size
            self.fit = None
            self.pitch_jitter_px2 = 0.0
        boxes = np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4)
        foot = boxes[:, 1] + boxes[:, 3]
        whole = (boxes[:, 3] > 0) & whole_in_view(boxes[:, 1], foot, height)
        self._samples.extend(zip(foot[whole].tolist(), boxes[whole, 3].tolist()))
        self._aspects.extend((boxes[whole, 3] / np.maximum(boxes[whole, 2], 1e-9)).tolist())
        # kept up to date here, where the window changes, not recomputed by every reader of `upright`
        self.median_aspect = float(np.median(self._aspects)) if self._aspects else math.nan
        self._new_samples += int(whole.sum())
        # refit when the samples have grown by a tenth since the last fit (at least min_samples new ones):
        # a fit every frame would cost a robust least-squares solve per frame for a plane that barely moves
        if self.fit is None or self._new_samples >= max(self.min_samples, len(self._samples) // 10):
            self._refit()
            self._new_samples = 0
        return self.fit

    def _refit(self) -> None:
        _, height, panoramic = self._size_or_error()
        f = self.focal_px()
        cy = height / 2.0
        prior_slope = self.body_height_m / self.prior_camera_height_m
        if self._samples:
            y, h = (np.asarray(v) for v in zip(*self._samples))
        else:
            y = h = np.zeros(0)
        self.fit = fit_ground_plane(y, h, prior_horizon_y=cy, prior_slope=prior_slope, min_samples=self.min_samples)
        self.relative_residual = (float(np.median(np.abs(h - self.fit.slope * (y - self.fit.horizon_y)) / h))
                                  if len(h) else math.inf)
        self.horizon_y = self.fit.horizon_y
        self.camera_height_m = self.body_height_m / self.fit.slope
        tilted = abs(self.horizon_y - cy) > 0.02 * f
        if self.fit.from_prior or panoramic or not self.refine_tilt or not tilted:
            return
        # Refine (horizon, camera height) with the exact tilted model on the samples the line fit kept.
        sel = np.abs(h - self.fit.slope * (y - self.fit.horizon_y)) / h
        keep = sel <= np.quantile(sel, 0.8)
        y_k, h_k = y[keep], h[keep]
        scale = float(np.median(h_k))

        def resid(p):
            hy, hc = p[0] * scale, p[1]
            return (_tilted_height(y_k, hy, hc, self.body_height_m, f, cy) - h_k) / h_k

        lower_horizon = float(np.min(y_k)) - 1e-3 * scale  # every kept foot must stay below the horizon
        x0 = np.array([min(self.horizon_y, lower_horizon - 1e-3 * scale) / scale, self.camera_height_m])
        res = least_squares(resid, x0, bounds=([-np.inf, 1e-3], [lower_horizon / scale, np.inf]), loss="soft_l1",
                            f_scale=0.05, x_scale=[1.0, max(self.camera_height_m, 0.1)])
        if res.success and np.all(np.isfinite(res.x)):
            self.horizon_y, self.camera_height_m = float(res.x[0] * scale), float(res.x[1])

    @property
    def upright(self) -> bool:
        """Whether the boxes show people upright (median box aspect h / w at least UPRIGHT_ASPECT): the view
        of a camera that is not looking straight down, where box height is the person's height."""
        return self.median_aspect >= UPRIGHT_ASPECT  # False while no box was seen (NaN)

    @property
    def reliable(self) -> bool:
        """Whether the boxes follow the ground-plane law: a fit from the boxes (not the prior) with a median
        relative residual of at most RELIABLE_RESIDUAL, of people seen upright. Positions of an unreliable
        fit are not metres of anything."""
        return (self.fit is not None and not self.fit.from_prior and self.relative_residual <= RELIABLE_RESIDUAL
                and self.upright)

    def ground_positions(self, boxes_xywh) -> np.ndarray:
        """(N, 2) ground coordinates in metres: (lateral X, depth Z) in the camera's ground frame, or for a
        panorama (rho cos phi, rho sin phi) with azimuth phi = 2 pi u / width."""
        width, height, panoramic = self._size_or_error()
        boxes = np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4)
        if len(boxes) == 0:
            return np.zeros((0, 2))
        if np.any(boxes[:, 3] <= 0):
            raise ValueError("boxes must have positive heights")
        f, H, Hc = self.focal_px(), self.body_height_m, self.camera_height_m
        cx, cy = width / 2.0, height / 2.0
        u = boxes[:, 0] + boxes[:, 2] / 2.0
        h = boxes[:, 3]
        y_foot = boxes[:, 1] + h
        theta = 0.0 if panoramic else math.atan2(cy - self.horizon_y, f)
        c, s = math.cos(theta), math.sin(theta)
        z_height = _depth_from_height(h, H, Hc, f, c, s)
        delta = y_foot - self.horizon_y
        below = delta > 1e-6
        z_f = np.where(below, f * Hc / (c * np.where(below, delta, 1.0)), np.inf)
        z_foot = (z_f - Hc * s) / c
        # inverse-variance blend of the two depth estimates (variances in m^2)
        dz_ddelta = f * Hc / (c * c * np.where(below, delta, 1.0) ** 2)
        var_foot = np.where(below & (z_foot > 0), dz_ddelta**2 * ((FOOT_JITTER * h) ** 2 + self.pitch_jitter_px2), np.inf)
        var_height = (HEIGHT_SPREAD * z_height) ** 2
        w_foot = np.where(np.isfinite(var_foot), var_height / (var_height + np.where(np.isfinite(var_foot), var_foot, 1.0)), 0.0)
        z = w_foot * np.where(np.isfinite(z_foot), z_foot, 0.0) + (1.0 - w_foot) * z_height
        if panoramic:
            phi = 2.0 * math.pi * (u / width)
            return np.stack([z * np.cos(phi), z * np.sin(phi)], axis=1)
        z_axis = z * c + Hc * s  # the foot's depth along the optical axis
        x = (u - cx) * z_axis / f
        return np.stack([x, z], axis=1)


def _depth_from_height(h, H, Hc, f, c, s):
    """Horizontal distance Z with f H Z / (z_f z_t) = h (the larger root; f H / h for a level camera)."""
    qa = h * c * c
    qb = h * c * s * (2.0 * Hc - H) - f * H
    qc = h * Hc * (Hc - H) * s * s
    disc = np.maximum(qb * qb - 4.0 * qa * qc, 0.0)
    return (-qb + np.sqrt(disc)) / (2.0 * qa)
