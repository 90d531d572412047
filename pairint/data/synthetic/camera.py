"""The camera: its draw per scene from a weighted camera profile (height, tilt fitted to the height, field of
view, image size, frame rate, ego-motion) and its projection per frame: pinhole, or cylindrical for a 360-degree
panorama (``panoramic``: the image column is the azimuth, ``u = f * atan2(x, z) + W / 2``, and the row is
``v = f * y / sqrt(x^2 + z^2) + H / 2`` with ``f = W / (2 pi)``, square pixels on the cylinder)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pairint.data.synthetic.config import _uniform


@dataclass
class Camera:
    """Per-frame camera: position C (T, 3) in metres (Y up), rotation R (T, 3, 3) world -> camera (x right,
    y down, z forward), focal length f in pixels, principal point at the image centre."""

    C: np.ndarray
    R: np.ndarray
    f: float
    width: int
    height: int
    kinds: tuple[str, ...]
    panoramic: bool = False
    profile: str = ""
    yaw: np.ndarray | None = None  # (T,) radians, for the ground truth sidecar
    pitch: np.ndarray | None = None  # (T,) downward tilt, radians
    roll: np.ndarray | None = None

    @property
    def static(self) -> bool:
        return not self.kinds

    def project_all(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (T, N, 3), one set per frame -> pixel coordinates (T, N, 2) and depths (T, N)."""
        return self._pixels(np.einsum("tij,tnj->tni", self.R, pts - self.C[:, None, :]))

    def project(self, pts: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """World points (..., 3) -> pixel coordinates (..., 2) and depth (...) at frame k."""
        return self._pixels((pts - self.C[k]) @ self.R[k].T)

    def unwrap(self, uv: np.ndarray, ref_u: float) -> np.ndarray:
        """Panorama pixel coordinates (..., 2) with columns moved by whole turns to lie within half a turn of
        ``ref_u``, which is itself brought into the image (a figure or bench stays one piece at the seam)."""
        W = float(self.width)
        ref = ref_u % W
        out = uv.copy()
        out[..., 0] = ref + (uv[..., 0] - ref + W / 2.0) % W - W / 2.0
        return out

    def _pixels(self, cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.panoramic:  # cylinder: depth is the horizontal range, so the near plane is a near cylinder
            rho = np.hypot(cam[..., 0], cam[..., 2])
            rs = np.maximum(rho, 1e-6)
            uv = np.stack([self.f * np.arctan2(cam[..., 0], cam[..., 2]) + self.width / 2.0,
                           self.f * cam[..., 1] / rs + self.height / 2.0], -1)
            return uv, rho
        z = cam[..., 2]
        zs = np.where(np.abs(z) < 1e-6, 1e-6, z)  # callers drop anything behind the near plane
        uv = np.stack([self.f * cam[..., 0] / zs + self.width / 2.0, self.f * cam[..., 1] / zs + self.height / 2.0], -1)
        return uv, z



def _camera(p: dict, rng, times: np.ndarray, name: str) -> Camera:
    """A camera drawn from the profile ``name`` of ``camera_profiles``. A pinhole camera's downward tilt aims its
    optical axis at a ground point in the profile's people distance range (so a 10 m camera looks steeply
    down and a lawnmower nearly level), clipped to the profile's ``tilt_deg``."""
    prof = p["camera_profiles"][name]
    T = len(times)
    panoramic = bool(prof["panoramic"])
    height = _uniform(rng, prof["height_m"])
    sizes = prof["sizes"]
    W, H = sizes[int(rng.integers(len(sizes)))]
    if p["width"] is not None:  # one size for every scene (tests, quick runs)
        W, H = p["width"], p["height"]
    if panoramic:
        f = W / (2 * math.pi)
        tilt = math.radians(_uniform(rng, prof["tilt_deg"]))
    else:
        hfov = math.radians(_uniform(rng, prof["hfov_deg"]))
        f = (W / 2.0) / math.tan(hfov / 2.0)
        aim = math.atan2(height, _uniform(rng, prof["distance_m"]))
        lo, hi = (math.radians(v) for v in prof["tilt_deg"])
        tilt = float(np.clip(aim + math.radians(rng.uniform(-3, 3)), lo, hi))
    kinds: tuple[str, ...] = ()
    if p["ego_motion"] and rng.random() < prof["ego_motion_prob"]:
        opts = list(prof["ego_kinds"])
        mask = rng.random(len(opts)) < 0.5
        mask[int(rng.integers(len(opts)))] = True  # at least one kind
        kinds = tuple(k for k, m in zip(opts, mask) if m)
    yaw = np.zeros(T)
    pitch = np.full(T, tilt)
    roll = np.zeros(T)
    y = np.full(T, height)
    if "pan" in kinds:
        yaw += math.radians(_uniform(rng, p["pan_deg_s"])) * rng.choice([-1.0, 1.0]) * times
    if "wobble" in kinds:
        amp = math.radians(_uniform(rng, p["wobble_deg"]))
        for arr, scale in ((pitch, 1.0), (roll, 0.7), (yaw, 0.4)):
            hz = _uniform(rng, p["wobble_hz"])
            arr += scale * amp * np.sin(2 * math.pi * hz * times + rng.uniform(0, 2 * math.pi))
        y += 0.01 * np.sin(2 * math.pi * _uniform(rng, p["wobble_hz"]) * times)
    X = np.zeros(T)
    Z = np.zeros(T)
    if "forward" in kinds:
        v = _uniform(rng, p["forward_mps"])
        dt = np.diff(times, prepend=times[0])
        X = np.cumsum(v * dt * np.sin(yaw))
        Z = np.cumsum(v * dt * np.cos(yaw))
    C = np.stack([X, y, Z], -1)
    R = np.stack([_rotation(a, b, c) for a, b, c in zip(yaw, pitch, roll)])
    return Camera(C=C, R=R, f=f, width=int(W), height=int(H), kinds=kinds, panoramic=panoramic, profile=name,
                  yaw=yaw, pitch=pitch, roll=roll)


def visible_ground(cam: Camera, k: int, profile: dict) -> tuple[float, float]:
    """Ground distances (metres, along the camera's heading) where people can be placed at frame k: the
    profile's ``distance_m`` within the band of ground the image shows (feet in view, a margin inside)."""
    lo, hi = (float(v) for v in profile["distance_m"])
    if cam.panoramic:
        return lo, hi
    h = float(cam.C[k, 1])
    tilt = float(cam.pitch[k]) if cam.pitch is not None else 0.0
    half_v = math.atan((cam.height / 2.0) / cam.f)
    bottom = tilt + half_v  # the bottom image row's angle below the horizon
    near = h / math.tan(bottom) if bottom < math.radians(89) else 0.0
    top = tilt - half_v
    far = h / math.tan(top) if top > math.radians(0.5) else math.inf
    a, b = max(lo, near * 1.15 + 0.3), min(hi, far * 0.9)
    if a >= b:  # the profile's range misses the view: use the view's own band
        a, b = near * 1.15 + 0.3, max(near * 1.15 + 0.3, min(far * 0.9, near + hi)) + 0.5
    return a, b


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """World -> camera rotation for a camera turned by yaw about +Y, tilted down by pitch, rolled by roll."""
    f0 = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
    r0 = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    u0 = np.array([0.0, 1.0, 0.0])
    fwd = math.cos(pitch) * f0 - math.sin(pitch) * u0
    up1 = math.sin(pitch) * f0 + math.cos(pitch) * u0
    right = math.cos(roll) * r0 + math.sin(roll) * up1
    up = -math.sin(roll) * r0 + math.cos(roll) * up1
    return np.stack([right, -up, fwd])
