"""The camera: pinhole projection per frame, its draw per scene (height, field of view, tilt, ego-motion)."""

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

    @property
    def static(self) -> bool:
        return not self.kinds

    def project_all(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (T, N, 3), one set per frame -> pixel coordinates (T, N, 2) and depths (T, N)."""
        return self._pixels(np.einsum("tij,tnj->tni", self.R, pts - self.C[:, None, :]))

    def project(self, pts: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """World points (..., 3) -> pixel coordinates (..., 2) and depth (...) at frame k."""
        return self._pixels((pts - self.C[k]) @ self.R[k].T)

    def _pixels(self, cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = cam[..., 2]
        zs = np.where(np.abs(z) < 1e-6, 1e-6, z)  # callers drop anything behind the near plane
        uv = np.stack([self.f * cam[..., 0] / zs + self.width / 2.0, self.f * cam[..., 1] / zs + self.height / 2.0], -1)
        return uv, z



def _camera(p: dict, rng, times: np.ndarray) -> Camera:
    T = len(times)
    height = _uniform(rng, p["camera_height_m"])
    hfov = math.radians(_uniform(rng, p["hfov_deg"]))
    tilt = math.radians(_uniform(rng, p["tilt_deg"]))
    f = (p["width"] / 2.0) / math.tan(hfov / 2.0)
    kinds: tuple[str, ...] = ()
    if p["ego_motion"] and rng.random() < p["ego_motion_prob"]:
        opts = list(p["ego_kinds"])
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
    return Camera(C=C, R=R, f=f, width=int(p["width"]), height=int(p["height"]), kinds=kinds)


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
