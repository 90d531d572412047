"""Synthetic demo scenes: pairint's embedded default dataset, written in the JRDB social label format.

A robot camera (pinhole, configurable height / field of view / tilt, optional ego-motion) looks at a textured
ground plane.  Articulated people stand, walk and sit on it in metres; their boxes are the bounding boxes of the
projected figures.  Groups of 2-4 walk, stand or sit together; single walkers (some passing close to or through
groups, some walking alongside a walking group), standing loners and strangers on a group's bench are the hard
negatives.  Every pair inside a group is labelled with the group's type; nothing else is.

The work is split in two so labels can be checked without drawing a pixel:

* :func:`simulate_scene` -> :class:`SimScene` (camera per frame, agents, per-frame projected figures and boxes),
* :func:`scene_labels` -> the JRDB JSON dict, :func:`render_frame` -> an image.

Frame stems count ticks of ``generator.base_fps``; a scene shown at a lower rate skips ticks, so
``time = int(stem) / base_fps`` holds in every scene.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
import uuid
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pairint.data.schema import INTERACTION_TYPES, DataError
from pairint.io import atomic_write_text

# Bump when the output of the same config changes, so ensure_demo_scenes regenerates old folders.
GENERATOR_VERSION = "1"
MARKER = ".complete"
LABELS_DIR = Path("labels/labels_2d_activity_social_stitched")
IMAGES_DIR = Path("images/image_stitched")
TOGETHER = {t: f"{t} together" for t in INTERACTION_TYPES}
SECOND_KEY = "conversation"
OCCLUSION_NAMES = ("Fully_visible", "Mostly_visible", "Severely_occluded", "Fully_occluded")

REQUIRED_KEYS = (
    "seed n_scenes frames_per_scene width height base_fps fps_choices camera_height_m hfov_deg tilt_deg "
    "ego_motion ego_motion_prob ego_kinds pan_deg_s forward_mps wobble_deg wobble_hz groups_per_scene "
    "group_size group_types group_spacing_m min_group_separation_m conversation_prob singles_per_scene "
    "single_kinds pass_offset_m loner_offset_m bench_gap_m pair_listing person_height_m walking_speed_mps "
    "distance_m lateral_frac occlusion_levels min_box_px near_m texture_px_per_m texture_size_px fog_m "
    "jpeg_quality workers"
).split()

# --- body model: proportions as fractions of stature (rough anthropometric averages) -----------------------
HEAD_R = 0.062
NECK_Y = 0.86
SHOULDER_Y = 0.82
SHOULDER_X = 0.115
HIP_X = 0.055
THIGH = 0.245
SHIN = 0.245
ANKLE_Y = 0.04
FOOT = 0.075
UPPER_ARM = 0.185
FOREARM = 0.19  # to the middle of the hand
TORSO_TOP_Y = 0.835
TORSO_HALF_W = (0.105, 0.09)  # at shoulders, at hips
TORSO_DEPTH = 0.11
STAND_HIP_Y = ANKLE_Y + THIGH + SHIN
# limb diameters
W_UPPER_ARM, W_FOREARM, W_THIGH, W_SHIN, W_FOOT, W_NECK = 0.05, 0.04, 0.085, 0.065, 0.05, 0.055
SEAT_Y = 0.45  # bench seat height in metres

(HEAD, NECK, LSH, RSH, LEL, REL, LHA, RHA, LHIP, RHIP, LKN, RKN, LAN, RAN, LTO, RTO, PELVIS) = range(17)
TORSO = list(range(17, 25))
N_JOINTS = 25
# (joint a, joint b, diameter, colour slot, side): side -1 left, +1 right, 0 centre
LIMBS = (
    (LHIP, LKN, W_THIGH, "trousers", -1), (LKN, LAN, W_SHIN, "trousers", -1), (LAN, LTO, W_FOOT, "shoes", -1),
    (RHIP, RKN, W_THIGH, "trousers", 1), (RKN, RAN, W_SHIN, "trousers", 1), (RAN, RTO, W_FOOT, "shoes", 1),
    (LSH, LEL, W_UPPER_ARM, "shirt", -1), (LEL, LHA, W_FOREARM, "sleeve", -1),
    (RSH, REL, W_UPPER_ARM, "shirt", 1), (REL, RHA, W_FOREARM, "sleeve", 1),
)


# ============================================================================================ config


def _params(gen_cfg) -> dict:
    """The generator section as a plain dict; a missing key is a DataError naming it."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(gen_cfg, DictConfig):
        gen_cfg = OmegaConf.to_container(gen_cfg, resolve=True)
    if not isinstance(gen_cfg, Mapping):
        raise DataError(f"data.generator must be a mapping, got {type(gen_cfg).__name__}")
    p = dict(gen_cfg)
    missing = [k for k in REQUIRED_KEYS if k not in p]
    if missing:
        raise DataError(f"data.generator (conf/data/demo.yaml): missing keys {missing}")
    for fps in p["fps_choices"]:
        if fps <= 0 or p["base_fps"] % fps:
            raise DataError(f"data.generator.fps_choices: {fps} does not divide base_fps={p['base_fps']}")
    if not 0 < min(p["hfov_deg"]) <= max(p["hfov_deg"]) < 170:
        raise DataError(f"data.generator.hfov_deg: need 0 < fov < 170 degrees (a pinhole camera), got {p['hfov_deg']}")
    if p["n_scenes"] < 0 or p["frames_per_scene"] < 1 or p["width"] < 16 or p["height"] < 16:
        raise DataError("data.generator: need n_scenes >= 0, frames_per_scene >= 1, width/height >= 16")
    unknown = set(p["group_types"]) - set(INTERACTION_TYPES)
    if unknown:
        raise DataError(f"data.generator.group_types: unknown types {sorted(unknown)}; known {INTERACTION_TYPES}")
    bad = set(p["single_kinds"]) - {"passer", "parallel", "loner", "bench_stranger"}
    if bad:
        raise DataError(f"data.generator.single_kinds: unknown kinds {sorted(bad)}")
    bad = set(p["ego_kinds"]) - {"pan", "forward", "wobble"}
    if bad or not p["ego_kinds"]:
        raise DataError(f"data.generator.ego_kinds: need a non-empty subset of pan/forward/wobble, "
                        f"got {p['ego_kinds']}")
    bad = set(p["pair_listing"]) - {"both", "lower", "higher"}
    if bad:
        raise DataError(f"data.generator.pair_listing: unknown modes {sorted(bad)}")
    return p


def config_hash(gen_cfg) -> str:
    """Hash of the generator config and version: the marker's key for reusing a generated folder."""
    p = _params(gen_cfg)
    p.pop("workers")  # how many processes made the files does not change them
    blob = json.dumps({"version": GENERATOR_VERSION, "generator": p}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def scene_name(index: int) -> str:
    return f"demo_{index:03d}"


def _uniform(rng, lo_hi) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


def _int_range(rng, lo_hi) -> int:
    lo, hi = lo_hi
    return int(rng.integers(lo, hi + 1))


def _choice(rng, weights: Mapping) -> str:
    keys = sorted(weights)
    w = np.asarray([float(weights[k]) for k in keys])
    if w.sum() <= 0:
        raise DataError(f"data.generator: weights {dict(weights)} sum to zero")
    return keys[int(rng.choice(len(keys), p=w / w.sum()))]


# ============================================================================================ simulation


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


@dataclass
class Agent:
    track_id: int
    group: int  # -1 for a single
    role: str  # walking / standing / sitting member, or passer / parallel / loner / bench_stranger
    action: str  # walking / standing / sitting
    stature: float
    colours: dict
    joints: np.ndarray  # (T, N_JOINTS, 3) world coordinates
    shape_colours: dict = field(default_factory=dict)  # far side -> primitive colours (cache)


@dataclass
class Bench:
    corners: list[np.ndarray]  # cuboids, each (8, 3) world coordinates
    members: list[int]  # track ids seated on it


@dataclass
class Figure:
    """One person as drawn in one frame: its shape and the box it spans."""

    track_id: int
    depth: float
    box: tuple[float, float, float, float]  # clipped x, y, w, h
    truncated: bool
    shape: "Shape"
    occlusion: str = OCCLUSION_NAMES[0]


@dataclass
class SimScene:
    name: str
    index: int
    fps: int
    step: int  # base-clock ticks per frame
    times: np.ndarray
    camera: Camera
    agents: list[Agent]
    benches: list[Bench]
    group_types: dict[int, str]
    conversation: set[int]
    listing: dict[tuple[int, int], str]  # pair -> both / lower / higher
    figures: list[list[Figure]] = field(default_factory=list)  # per frame, visible persons only
    params: dict = field(default_factory=dict)

    @property
    def stems(self) -> list[str]:
        return [f"{k * self.step:06d}" for k in range(len(self.times))]

    def group_of(self) -> dict[int, int]:
        return {a.track_id: a.group for a in self.agents}

    def pair_type(self, a: int, b: int) -> str | None:
        """The interaction type of a pair (both in one group), None for a non-interacting pair."""
        g = self.group_of()
        if g[a] >= 0 and g[a] == g[b]:
            return self.group_types[g[a]]
        return None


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


def _heading_axes(h):
    """Forward and right unit vectors (..., 3) on the ground for heading angle(s) h."""
    h = np.asarray(h, dtype=np.float64)
    z = np.zeros_like(h)
    return np.stack([np.sin(h), z, np.cos(h)], -1), np.stack([np.cos(h), z, -np.sin(h)], -1)


def _colours(rng) -> dict:
    hsv = np.uint8([[[rng.integers(0, 180), rng.integers(40, 255), rng.integers(50, 240)]]])
    shirt = tuple(int(c) for c in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0])
    trousers = [(40, 30, 25), (90, 60, 30), (60, 60, 60), (110, 140, 160), (30, 30, 30), (140, 90, 50)]
    skins = [(185, 205, 240), (150, 180, 225), (110, 150, 200), (80, 110, 160), (60, 80, 120)]
    hair = [(20, 20, 20), (30, 50, 80), (60, 90, 140), (120, 160, 200), (150, 150, 150)]
    skin = skins[int(rng.integers(len(skins)))]
    return {
        "shirt": shirt,
        "sleeve": shirt if rng.random() < 0.6 else skin,
        "trousers": trousers[int(rng.integers(len(trousers)))],
        "shoes": (25, 25, 25) if rng.random() < 0.7 else (200, 200, 200),
        "skin": skin,
        "hair": hair[int(rng.integers(len(hair)))],
    }


def _body(stature: float, pos: np.ndarray, heading: np.ndarray, pose: dict) -> np.ndarray:
    """World joint positions (T, N_JOINTS, 3) of a figure from per-frame pose angles (radians, (T,) arrays).

    pose keys: thigh_l/r (forward swing from vertical), knee_l/r (flexion), leg_ab (abduction), arm_l/r
    (forward swing), elbow_l/r (flexion), arm_ab_l/r, lean (torso forward), pelvis_y (metres or None: then
    the lower foot touches the ground).
    """
    H = stature
    T = len(heading)
    loc = np.zeros((T, N_JOINTS, 3))
    pelvis_y = pose.get("pelvis_y")
    leg_ab = pose["leg_ab"]
    if pelvis_y is None:
        ext = [THIGH * H * np.cos(pose[f"thigh_{s}"]) + SHIN * H * np.cos(pose[f"thigh_{s}"] - pose[f"knee_{s}"])
               for s in "lr"]
        pelvis_y = np.maximum(ext[0], ext[1]) * np.cos(leg_ab) + ANKLE_Y * H
    pelvis_y = np.broadcast_to(np.asarray(pelvis_y, dtype=np.float64), (T,))
    lean = pose["lean"]
    cl, sl = np.cos(lean), np.sin(lean)

    def torso_pt(x, dy, dz):
        # a point dy above the pelvis and dz in front, rotated by the torso lean
        return np.stack([np.broadcast_to(x, (T,)), pelvis_y + dy * cl - dz * sl, dy * sl + dz * cl], -1)

    up = SHOULDER_Y * H - STAND_HIP_Y * H
    loc[:, PELVIS] = torso_pt(0.0, 0.0, 0.0)
    loc[:, NECK] = torso_pt(0.0, (NECK_Y - STAND_HIP_Y) * H, 0.0)
    loc[:, HEAD] = torso_pt(0.0, (1.0 - HEAD_R - STAND_HIP_Y) * H, 0.01 * H)
    loc[:, LSH] = torso_pt(-SHOULDER_X * H, up, 0.0)
    loc[:, RSH] = torso_pt(SHOULDER_X * H, up, 0.0)
    loc[:, LHIP] = torso_pt(-HIP_X * H, 0.0, 0.0)
    loc[:, RHIP] = torso_pt(HIP_X * H, 0.0, 0.0)
    i = 0
    for dy, hw in ((TORSO_TOP_Y - STAND_HIP_Y, TORSO_HALF_W[0]), (0.0, TORSO_HALF_W[1])):
        for sx in (-1, 1):
            for sz in (-1, 1):
                loc[:, TORSO[i]] = torso_pt(sx * hw * H, dy * H, sz * TORSO_DEPTH * H / 2)
                i += 1
    for s, side in (("l", -1), ("r", 1)):
        hip, knee, ankle, toe = (LHIP, LKN, LAN, LTO) if side < 0 else (RHIP, RKN, RAN, RTO)
        th, kn = pose[f"thigh_{s}"], pose[f"thigh_{s}"] - pose[f"knee_{s}"]
        ab = leg_ab
        d1 = np.stack([side * np.sin(ab), -np.cos(th) * np.cos(ab), np.sin(th) * np.cos(ab)], -1)
        d2 = np.stack([side * np.sin(ab), -np.cos(kn) * np.cos(ab), np.sin(kn) * np.cos(ab)], -1)
        loc[:, knee] = loc[:, hip] + THIGH * H * d1
        loc[:, ankle] = loc[:, knee] + SHIN * H * d2
        loc[:, toe] = loc[:, ankle] + FOOT * H * np.stack([np.zeros(T), -0.2 * np.ones(T), np.ones(T)], -1)
        sh, el, ha = (LSH, LEL, LHA) if side < 0 else (RSH, REL, RHA)
        a, e, aab = pose[f"arm_{s}"], pose[f"arm_{s}"] + pose[f"elbow_{s}"], pose[f"arm_ab_{s}"]
        u1 = np.stack([side * np.sin(aab), -np.cos(a) * np.cos(aab), np.sin(a) * np.cos(aab)], -1)
        u2 = np.stack([side * np.sin(aab) * 0.5, -np.cos(e), np.sin(e)], -1)
        loc[:, el] = loc[:, sh] + UPPER_ARM * H * u1
        loc[:, ha] = loc[:, el] + FOREARM * H * u2
    fwd, right = _heading_axes(heading)
    world = (pos[:, None, :] + loc[..., 0:1] * right[:, None, :] + loc[..., 2:3] * fwd[:, None, :])
    world[..., 1] = loc[..., 1]
    return world


def _full(T, v):
    return np.full(T, float(v))


def _walking_pose(rng, times, speed: float, stature: float, phase0: float) -> dict:
    T = len(times)
    stride = 0.8 * stature * (speed / 1.3) ** 0.4  # metres per gait cycle
    phase = phase0 + 2 * math.pi * speed / stride * times
    amp = math.radians(17 + 12 * (speed - 0.8) / 0.8)
    knee_max = math.radians(rng.uniform(40, 60))
    arm_amp = math.radians(rng.uniform(12, 24)) * speed / 1.2
    pose = {"leg_ab": _full(T, math.radians(2)), "lean": _full(T, math.radians(rng.uniform(2, 6)))}
    for s, ph in (("l", phase), ("r", phase + math.pi)):
        pose[f"thigh_{s}"] = amp * np.sin(ph)
        pose[f"knee_{s}"] = math.radians(5) + knee_max * np.maximum(0.0, np.cos(ph)) ** 2
    elbow = math.radians(rng.uniform(10, 30))
    for s, ph in (("l", phase + math.pi), ("r", phase)):
        pose[f"arm_{s}"] = arm_amp * np.sin(ph)
        pose[f"elbow_{s}"] = elbow + 0.5 * arm_amp * (1 + np.sin(ph))
        pose[f"arm_ab_{s}"] = _full(T, math.radians(6))
    pose["pelvis_y"] = None
    return pose


def _standing_pose(rng, times, gesture: bool, phone: bool = False) -> dict:
    T = len(times)
    pose = {"leg_ab": _full(T, math.radians(rng.uniform(2, 7))), "lean": _full(T, math.radians(rng.uniform(-2, 3)))}
    shift = 0.04 * np.sin(2 * math.pi * times / rng.uniform(3, 7) + rng.uniform(0, 6.3))  # weight shift
    for s, sg in (("l", 1.0), ("r", -1.0)):
        pose[f"thigh_{s}"] = _full(T, math.radians(rng.uniform(-3, 3))) + sg * shift
        pose[f"knee_{s}"] = math.radians(rng.uniform(2, 8)) + np.maximum(0, sg * shift) * 2
        pose[f"arm_{s}"] = _full(T, math.radians(rng.uniform(-5, 8)))
        pose[f"elbow_{s}"] = _full(T, math.radians(rng.uniform(8, 25)))
        pose[f"arm_ab_{s}"] = _full(T, math.radians(rng.uniform(4, 10)))
    if phone:
        for s in "lr":
            pose[f"arm_{s}"] = _full(T, math.radians(15))
            pose[f"elbow_{s}"] = _full(T, math.radians(85))
            pose[f"arm_ab_{s}"] = _full(T, math.radians(-8))
    if gesture:
        s = "lr"[int(rng.integers(2))]
        period = rng.uniform(2.0, 4.0)
        on = np.clip(2.0 * np.sin(2 * math.pi * times / period + rng.uniform(0, 6.3)), 0, 1)  # episodes
        wave = np.sin(2 * math.pi * rng.uniform(0.8, 1.6) * times)
        pose[f"arm_{s}"] = pose[f"arm_{s}"] + on * (math.radians(40) + math.radians(15) * wave)
        pose[f"elbow_{s}"] = pose[f"elbow_{s}"] + on * (math.radians(55) + math.radians(20) * wave)
    pose["pelvis_y"] = None
    return pose


def _sitting_pose(rng, times, stature: float, gesture: bool) -> dict:
    T = len(times)
    pelvis_y = SEAT_Y + 0.02
    pose = {"leg_ab": _full(T, math.radians(rng.uniform(3, 9))), "lean": _full(T, math.radians(rng.uniform(-10, 2)))}
    for s in "lr":
        th = math.radians(rng.uniform(78, 90))
        knee_y = pelvis_y - THIGH * stature * math.cos(th)
        shin = math.acos(float(np.clip((knee_y - ANKLE_Y * stature) / (SHIN * stature), -1, 1)))
        pose[f"thigh_{s}"] = _full(T, th)
        # shin angle from vertical: feet usually forward of the knees, sometimes tucked back
        pose[f"knee_{s}"] = _full(T, th - (shin if rng.random() < 0.75 else -shin))
        pose[f"arm_{s}"] = _full(T, math.radians(rng.uniform(15, 30)))
        pose[f"elbow_{s}"] = _full(T, math.radians(rng.uniform(45, 70)))
        pose[f"arm_ab_{s}"] = _full(T, math.radians(rng.uniform(3, 8)))
    if gesture:
        s = "lr"[int(rng.integers(2))]
        on = np.clip(2.0 * np.sin(2 * math.pi * times / rng.uniform(2.0, 4.0) + rng.uniform(0, 6.3)), 0, 1)
        wave = np.sin(2 * math.pi * rng.uniform(0.8, 1.6) * times)
        pose[f"arm_{s}"] = pose[f"arm_{s}"] + on * (math.radians(25) + math.radians(10) * wave)
        pose[f"elbow_{s}"] = pose[f"elbow_{s}"] + on * math.radians(20) * wave
    pose["pelvis_y"] = pelvis_y
    return pose


def _sway(rng, times, amp_m: float) -> np.ndarray:
    """(T, 2) slow planar jitter: a sum of two sinusoids per axis."""
    out = np.zeros((len(times), 2))
    for ax in range(2):
        for _ in range(2):
            out[:, ax] += amp_m * rng.uniform(0.3, 1.0) * np.sin(
                2 * math.pi * times / rng.uniform(1.5, 6.0) + rng.uniform(0, 2 * math.pi))
    return out


def _ground(xz: np.ndarray) -> np.ndarray:
    """(..., 2) ground coordinates X, Z -> (..., 3) with Y = 0."""
    return np.stack([xz[..., 0], np.zeros(xz.shape[:-1]), xz[..., 1]], -1)


@dataclass
class _Group:
    gid: int
    kind: str
    centre: np.ndarray  # (T, 2) ground
    radius: float
    heading: float = 0.0
    speed: float = 0.0
    members: list = field(default_factory=list)  # agent indices
    bench: int | None = None
    bench_free: list = field(default_factory=list)  # ground-plane seat positions kept for strangers (lateral)


def simulate_scene(gen_cfg, index: int) -> SimScene:
    """Camera, agents, labels-relevant geometry and per-frame figures of scene ``index`` (no pixels)."""
    p = _params(gen_cfg)
    rng = np.random.default_rng([int(p["seed"]), int(index), 0])
    fps = int(rng.choice(np.asarray(p["fps_choices"], dtype=np.int64)))
    step = int(p["base_fps"]) // fps
    T = int(p["frames_per_scene"])
    times = np.arange(T) * step / float(p["base_fps"])
    cam = _camera(p, rng, times)
    t_mid = times[-1] / 2.0
    k_mid = int(np.argmin(np.abs(times - t_mid)))
    # placement frame: the camera's ground position and heading at mid-scene
    cfwd = cam.R[k_mid][2].copy()
    cfwd[1] = 0.0
    cfwd /= np.linalg.norm(cfwd)
    cright = np.array([cfwd[2], 0.0, -cfwd[0]])
    c_xz = cam.C[k_mid][[0, 2]]
    tan_half = (p["width"] / 2.0) / cam.f

    def view_point(depth=None, u=None) -> np.ndarray:
        d = _uniform(rng, p["distance_m"]) if depth is None else depth
        u = rng.uniform(-p["lateral_frac"], p["lateral_frac"]) if u is None else u
        return c_xz + d * cfwd[[0, 2]] + d * tan_half * u * cright[[0, 2]]

    agents_spec: list[dict] = []  # filled below; joints computed at the end
    groups: list[_Group] = []
    benches: list[dict] = []

    def add_agent(role, action, group, pos, heading, pose_fn, stature=None):
        st = _uniform(rng, p["person_height_m"]) if stature is None else stature
        agents_spec.append(dict(role=role, action=action, group=group, pos=pos, heading=heading,
                                stature=st, pose=pose_fn(st), colours=_colours(rng)))
        return len(agents_spec) - 1

    n_groups = _int_range(rng, p["groups_per_scene"])
    centres: list[np.ndarray] = []
    for gid in range(n_groups):
        kind = _choice(rng, p["group_types"])
        n = _int_range(rng, p["group_size"])
        spacing = _uniform(rng, p["group_spacing_m"])
        for _ in range(100):  # keep groups apart at mid-scene
            c = view_point()
            if all(np.linalg.norm(c - o) >= p["min_group_separation_m"] for o in centres):
                break
        centres.append(c)
        g = _Group(gid=gid, kind=kind, centre=np.repeat(c[None], T, 0), radius=spacing * n / 2)
        if kind == "walking":
            g.heading = rng.uniform(0, 2 * math.pi)
            g.speed = _uniform(rng, p["walking_speed_mps"])
            gf, gr = _heading_axes(g.heading)
            g.centre = c + (times - t_mid)[:, None] * g.speed * gf[[0, 2]]
            rows = 1 if n == 2 or rng.random() < 0.6 else 2
            per_row = math.ceil(n / rows)
            phase0 = rng.uniform(0, 2 * math.pi)
            for i in range(n):
                row, col = divmod(i, per_row)
                in_row = min(per_row, n - row * per_row)
                lat = (col - (in_row - 1) / 2.0) * spacing
                lon = -row * rng.uniform(0.8, 1.2)
                off = np.array([lat, lon]) + _sway(rng, times, 0.04)
                pos = g.centre + off[:, :1] * gr[[0, 2]] + off[:, 1:] * gf[[0, 2]]
                head = np.full(T, g.heading) + 0.03 * np.sin(2 * math.pi * times / rng.uniform(2, 5))
                ph = phase0 + rng.uniform(-0.6, 0.6)  # in phase-ish
                g.members.append(add_agent("walking", "walking", gid, pos, head,
                                           lambda st, ph=ph: _walking_pose(rng, times, g.speed, st, ph)))
        elif kind == "standing":
            r = max(0.4, spacing * (0.55 + 0.18 * (n - 2)) + rng.uniform(0, 0.15))
            g.radius = r
            a0 = rng.uniform(0, 2 * math.pi)
            for i in range(n):
                ang = a0 + 2 * math.pi * i / n + rng.uniform(-0.3, 0.3)
                off = r * np.array([math.sin(ang), math.cos(ang)])
                pos = c + off + _sway(rng, times, 0.02)
                face = math.atan2(-off[0], -off[1]) + rng.uniform(-0.25, 0.25)
                head = face + math.radians(4) * np.sin(2 * math.pi * times / rng.uniform(2, 5) + rng.uniform(0, 6))
                gest = rng.random() < 0.6
                g.members.append(add_agent("standing", "standing", gid, pos, head,
                                           lambda st, gest=gest: _standing_pose(rng, times, gest)))
        else:  # sitting on a bench
            seat = rng.uniform(0.55, 0.7)
            to_cam = math.atan2(c_xz[0] - c[0], c_xz[1] - c[1])
            face = to_cam + math.radians(rng.uniform(-60, 60))
            bf, br = _heading_axes(face)
            gap = _uniform(rng, p["bench_gap_m"])
            stranger_side = rng.choice([-1.0, 1.0])
            span = (n - 1) * seat
            length = span + 0.7 + gap + 0.3  # room for a stranger at one end
            shift = stranger_side * (gap + 0.3) / 2.0  # bench centre offset so the group sits at the other end
            bench_c = c + shift * br[[0, 2]]
            benches.append(dict(centre=bench_c, face=face, length=length, members=[]))
            g.bench = len(benches) - 1
            g.radius = span / 2 + 0.3
            g.bench_free = [c + stranger_side * (span / 2 + gap) * br[[0, 2]]]
            g.heading = face
            for i in range(n):
                lat = (i - (n - 1) / 2.0) * seat + rng.uniform(-0.05, 0.05)
                pos = c + lat * br[[0, 2]] + _sway(rng, times, 0.01)
                head = face + rng.uniform(-0.3, 0.3) + math.radians(3) * np.sin(2 * math.pi * times / rng.uniform(2, 5))
                gest = rng.random() < 0.5
                g.members.append(add_agent("sitting", "sitting", gid, pos, head,
                                           lambda st, gest=gest: _sitting_pose(rng, times, st, gest)))
                benches[-1]["members"].append(g.members[-1])
        groups.append(g)

    def crossing_time() -> tuple[float, int]:
        """When (seconds, frame) a person walking straight through the scene reaches its crossing point."""
        t_c = rng.uniform(0.3, 0.7) * times[-1]
        return t_c, int(np.argmin(np.abs(times - t_c)))

    def add_straight_walker(kind: str, q: np.ndarray, t_c: float, speed: float, head: float) -> None:
        """A lone walker at ``speed`` along ``head`` through ground point ``q`` at time ``t_c``."""
        hf, _ = _heading_axes(head)
        pos = q + (times - t_c)[:, None] * speed * hf[[0, 2]]
        ph = rng.uniform(0, 2 * math.pi)
        add_agent(kind, "walking", -1, pos, np.full(T, head),
                  lambda st, ph=ph, speed=speed: _walking_pose(rng, times, speed, st, ph))

    n_singles = _int_range(rng, p["singles_per_scene"])
    for _ in range(n_singles):
        kind = _choice(rng, p["single_kinds"])
        walking_groups = [g for g in groups if g.kind == "walking"]
        sitting_groups = [g for g in groups if g.kind == "sitting" and g.bench_free]
        if kind == "parallel" and not walking_groups:
            kind = "passer"
        if kind == "bench_stranger" and not sitting_groups:
            kind = "loner"
        if kind == "passer":
            speed = _uniform(rng, p["walking_speed_mps"])
            head = rng.uniform(0, 2 * math.pi)
            t_c, k_c = crossing_time()
            if groups and rng.random() < 0.8:  # pass close to / through a group
                g = groups[int(rng.integers(len(groups)))]
                ang = rng.uniform(0, 2 * math.pi)
                q = g.centre[k_c] + (g.radius * rng.uniform(0, 1) + _uniform(rng, p["pass_offset_m"])) * np.array(
                    [math.sin(ang), math.cos(ang)])
            else:
                q = view_point()
            add_straight_walker("passer", q, t_c, speed, head)
        elif kind == "parallel":
            g = walking_groups[int(rng.integers(len(walking_groups)))]
            delta = rng.uniform(0.15, 0.4) * rng.choice([-1.0, 1.0])
            speed = float(np.clip(g.speed + delta, 0.8, 1.6))
            if abs(speed - g.speed) < 0.1:
                speed = g.speed - delta
            head = g.heading + rng.uniform(-0.08, 0.08)
            _, gr = _heading_axes(g.heading)
            lat = rng.choice([-1.0, 1.0]) * (g.radius + _uniform(rng, p["loner_offset_m"]) * 0.8)
            t_c, k_c = crossing_time()
            add_straight_walker("parallel", g.centre[k_c] + lat * gr[[0, 2]], t_c, speed, head)
        elif kind == "bench_stranger":
            g = sitting_groups[int(rng.integers(len(sitting_groups)))]
            seat_pos = g.bench_free.pop()
            pos = seat_pos + _sway(rng, times, 0.01)
            head = g.heading + rng.uniform(-0.4, 0.4) + np.zeros(T)
            i = add_agent("bench_stranger", "sitting", -1, pos, head,
                          lambda st: _sitting_pose(rng, times, st, False))
            benches[g.bench]["members"].append(i)
        else:  # standing loner, usually near a group
            if groups and rng.random() < 0.8:
                g = groups[int(rng.integers(len(groups)))]
                ang = rng.uniform(0, 2 * math.pi)
                q = g.centre[k_mid] + (g.radius + _uniform(rng, p["loner_offset_m"])) * np.array(
                    [math.sin(ang), math.cos(ang)])
            else:
                q = view_point()
            phone = rng.random() < 0.35
            pos = q + _sway(rng, times, 0.02)
            head = rng.uniform(0, 2 * math.pi) + math.radians(4) * np.sin(2 * math.pi * times / rng.uniform(2, 5))
            add_agent("loner", "standing", -1, pos, head,
                      lambda st, phone=phone: _standing_pose(rng, times, rng.random() < 0.3, phone))

    ids = rng.choice(np.arange(1, 4 * max(1, len(agents_spec)) + 1), size=len(agents_spec), replace=False)
    agents = []
    for spec, tid in zip(agents_spec, ids):
        joints = _body(spec["stature"], _ground(spec["pos"]), np.broadcast_to(spec["heading"], (T,)), spec["pose"])
        agents.append(Agent(track_id=int(tid), group=spec["group"], role=spec["role"], action=spec["action"],
                            stature=spec["stature"], colours=spec["colours"], joints=joints))
    bench_objs = [Bench(corners=_bench_cuboids(b["centre"], b["face"], b["length"]),
                        members=[int(ids[i]) for i in b["members"]]) for b in benches]
    group_types = {g.gid: g.kind for g in groups}
    conversation = {g.gid for g in groups if g.kind == "standing" and rng.random() < p["conversation_prob"]}
    listing = {}
    for g in groups:
        tids = sorted(int(ids[i]) for i in g.members)
        for a_i in range(len(tids)):
            for b_i in range(a_i + 1, len(tids)):
                listing[(tids[a_i], tids[b_i])] = _choice(rng, p["pair_listing"])
    sim = SimScene(name=scene_name(index), index=index, fps=fps, step=step, times=times, camera=cam, agents=agents,
                   benches=bench_objs, group_types=group_types, conversation=conversation, listing=listing,
                   params=p)
    projected = [cam.project_all(a.joints) for a in agents]
    sim.figures = [_frame_figures(sim, k, projected) for k in range(T)]
    return sim


def _bench_cuboids(centre: np.ndarray, face: float, length: float) -> list[np.ndarray]:
    """Seat, backrest and two end supports of a bench as (8, 3) corner arrays."""
    f, r = _heading_axes(face)
    c = _ground(centre)

    def cuboid(lat, lon, y):
        pts = []
        for a in lat:
            for b in lon:
                for h in y:
                    pts.append(c + a * r + b * f + np.array([0.0, h, 0.0]))
        return np.asarray(pts)

    half = length / 2
    return [
        cuboid((-half, half), (-0.28, 0.14), (SEAT_Y - 0.05, SEAT_Y)),
        cuboid((-half, half), (-0.30, -0.25), (SEAT_Y, SEAT_Y + 0.42)),
        cuboid((-half, -half + 0.07), (-0.25, 0.1), (0.0, SEAT_Y - 0.05)),
        cuboid((half - 0.07, half), (-0.25, 0.1), (0.0, SEAT_Y - 0.05)),
    ]


# ============================================================================================ figures


@dataclass
class Shape:
    """Drawing primitives in image coordinates; ``order`` lists them in drawing order (far parts first)."""

    lines: np.ndarray  # (L, 4) x0, y0, x1, y1 (round caps)
    widths: np.ndarray  # (L,) line thickness in pixels (int)
    polys: list  # convex polygons, (k, 2) each
    circles: np.ndarray  # (C, 3) x, y, radius
    colours: dict  # (kind, index) -> BGR
    order: list  # (kind, index): "l" line, "p" polygon, "c" circle, "h" head (circle with hair on top)

    def extent(self) -> tuple[float, float, float, float]:
        """x0, y0, x1, y1 spanned by the primitives."""
        lo, hi = [], []
        if len(self.lines):
            half = self.widths[:, None] / 2.0
            pts = self.lines.reshape(-1, 2, 2)
            lo.append((pts.min(1) - half).min(0))
            hi.append((pts.max(1) + half).max(0))
        for poly in self.polys:
            lo.append(poly.min(0))
            hi.append(poly.max(0))
        if len(self.circles):
            lo.append((self.circles[:, :2] - self.circles[:, 2:]).min(0))
            hi.append((self.circles[:, :2] + self.circles[:, 2:]).max(0))
        lo_, hi_ = np.min(lo, 0), np.max(hi, 0)
        return float(lo_[0]), float(lo_[1]), float(hi_[0]), float(hi_[1])


_SHIFT = 4  # sub-pixel bits for OpenCV drawing
_ONE = 1 << _SHIFT


def _draw_shape(img: np.ndarray, shape: Shape, origin=(0.0, 0.0), scale: float = 1.0, value=None) -> None:
    """Draw a shape; with ``value`` every primitive is drawn in that value without anti-aliasing (a mask) into
    an image whose pixel (0, 0) is image point ``origin``, at ``scale``."""
    ox, oy = origin
    lines = np.round((shape.lines - [ox, oy, ox, oy]) * (scale * _ONE)).astype(np.int64).tolist()
    widths = np.maximum(1, np.round(shape.widths * scale)).astype(np.int64).tolist()
    circ = shape.circles
    cxy = np.round((circ[:, :2] - [ox, oy]) * (scale * _ONE)).astype(np.int64).tolist() if len(circ) else []
    crad = np.maximum(_ONE, np.round(circ[:, 2] * (scale * _ONE))).astype(np.int64).tolist() if len(circ) else []
    mode = cv2.LINE_AA if value is None else cv2.LINE_8
    for kind, i in shape.order:
        col = shape.colours[(kind, i)] if value is None else value
        if kind == "l":
            x0, y0, x1, y1 = lines[i]
            cv2.line(img, (x0, y0), (x1, y1), col, widths[i], mode, _SHIFT)
        elif kind == "p":
            pts = np.round((shape.polys[i] - [ox, oy]) * (scale * _ONE)).astype(np.int32)
            cv2.fillConvexPoly(img, pts, col, mode, _SHIFT)
        else:
            c, r = tuple(cxy[i]), crad[i]
            if kind == "h" and value is None:
                skin, hair = col
                cv2.circle(img, c, r, skin, -1, mode, _SHIFT)
                cv2.ellipse(img, c, (r, r), 0, 180, 360, hair, -1, mode, _SHIFT)  # hair on top
            else:
                cv2.circle(img, c, r, col, -1, mode, _SHIFT)


def _limb_plan(far_side: int):
    """Limb order for one viewing side: far limbs, neck, near limbs; index arrays and the drawing order."""
    limbs = [lb for lb in LIMBS if lb[4] == far_side] + [(NECK, HEAD, W_NECK, "skin", 0)] + [
        lb for lb in LIMBS if lb[4] == -far_side]
    n_back = sum(1 for lb in LIMBS if lb[4] == far_side)
    order = ([("l", i) for i in range(n_back)] + [("p", 0), ("l", n_back), ("h", 0)]
             + [("l", i) for i in range(n_back + 1, len(limbs))] + [("c", 1), ("c", 2)])
    return (limbs, np.array([lb[0] for lb in limbs]), np.array([lb[1] for lb in limbs]),
            np.array([lb[2] for lb in limbs]), order)


_LIMB_PLANS = {side: _limb_plan(side) for side in (-1, 1)}
_CIRCLE_JOINTS = np.array([HEAD, LHA, RHA])
_CIRCLE_R = np.array([HEAD_R, 0.022, 0.022])


def _figure(agent: Agent, uv: np.ndarray, z: np.ndarray, f: float, near: float) -> tuple[Shape, float] | None:
    """The agent as drawn from its projected joints; None when part of it is behind the camera's near plane."""
    if float(z.min()) < near:
        return None
    H, col = agent.stature, agent.colours
    # the limbs on the side farther from the camera are drawn first (hidden behind the torso)
    far_side = -1 if z[LHIP] + z[LSH] > z[RHIP] + z[RSH] else 1
    limbs, a, b, diam, order = _LIMB_PLANS[far_side]
    lines = np.concatenate([uv[a], uv[b]], 1)
    widths = np.maximum(1, np.round(f * H * diam / (0.5 * (z[a] + z[b])))).astype(np.int64)
    hull = cv2.convexHull(uv[TORSO].astype(np.float32)).reshape(-1, 2).astype(np.float64)
    radii = np.maximum(0.5, f * H * _CIRCLE_R / z[_CIRCLE_JOINTS])
    circles = np.concatenate([uv[_CIRCLE_JOINTS], radii[:, None]], 1)
    colours = agent.shape_colours.get(far_side)
    if colours is None:  # the same for every frame seen from this side
        colours = {("l", i): col[lb[3]] for i, lb in enumerate(limbs)}
        colours.update({("p", 0): col["shirt"], ("h", 0): (col["skin"], col["hair"]), ("c", 1): col["skin"],
                        ("c", 2): col["skin"]})
        agent.shape_colours[far_side] = colours
    shape = Shape(lines=lines, widths=widths, polys=[hull], circles=circles, colours=colours, order=order)
    return shape, float(z[PELVIS])


def _frame_figures(sim: SimScene, k: int, projected: list) -> list[Figure]:
    p = sim.params
    W, H = sim.camera.width, sim.camera.height
    figs = []
    for ag, (uv, z) in zip(sim.agents, projected):
        out = _figure(ag, uv[k], z[k], sim.camera.f, float(p["near_m"]))
        if out is None:
            continue
        shape, depth = out
        x0, y0, x1, y1 = shape.extent()
        cx0, cy0, cx1, cy1 = max(0.0, x0), max(0.0, y0), min(float(W), x1), min(float(H), y1)
        if cx1 - cx0 < p["min_box_px"] or cy1 - cy0 < p["min_box_px"]:
            continue  # outside the image (or a sliver at its edge)
        trunc = x0 < 0 or y0 < 0 or x1 > W or y1 > H
        box = (round(cx0, 2), round(cy0, 2), round(cx1 - cx0, 2), round(cy1 - cy0, 2))
        figs.append(Figure(track_id=ag.track_id, depth=depth, box=box, truncated=trunc, shape=shape))
    _set_occlusion(figs, p["occlusion_levels"])
    return figs


def _set_occlusion(figs: list[Figure], levels) -> None:
    """Occlusion attribute from the fraction of each person's drawn silhouette hidden by nearer persons.

    Silhouettes, not boxes: in a standing circle the far person's box is covered by the near ones' boxes,
    yet most of the figure shows between them (and an annotator would call it mostly visible).
    """
    side = 64  # silhouettes are compared on a canvas of at most this many pixels per side
    cuts = np.asarray(levels, dtype=np.float64)
    for f in figs:
        x, y, w, h = f.box
        nearer = [g for g in figs if g.depth < f.depth and _overlap(f.box, g.box)]
        if not nearer:
            f.occlusion = OCCLUSION_NAMES[0]
            continue
        scale = side / max(w, h)
        canvas = (int(math.ceil(h * scale)) + 1, int(math.ceil(w * scale)) + 1)
        own = np.zeros(canvas, np.uint8)
        _draw_shape(own, f.shape, (x, y), scale, value=1)
        cover = np.zeros(canvas, np.uint8)
        for g in nearer:
            _draw_shape(cover, g.shape, (x, y), scale, value=1)
        area = int(np.count_nonzero(own))
        frac = float(np.count_nonzero(own & cover)) / area if area else 1.0
        f.occlusion = OCCLUSION_NAMES[int(np.searchsorted(cuts, frac, side="right"))]


def _overlap(a, b) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]



# ============================================================================================ labels


def scene_labels(sim: SimScene) -> dict:
    """The scene's JRDB social label JSON: ``{"labels": {"<stem>.jpg": [person entries]}}``."""
    agents = {a.track_id: a for a in sim.agents}
    labels = {}
    for stem, figs in zip(sim.stems, sim.figures):
        by_id = {f.track_id: f for f in figs}
        entries = []
        for tid in sorted(by_id):
            fig, ag = by_id[tid], agents[tid]
            x, y, w, h = fig.box
            action = {ag.action: 1}
            if ag.group in sim.conversation:
                action["talking"] = 1
            inter = []
            for other in sorted(by_id):
                if other == tid or ag.group < 0 or agents[other].group != ag.group:
                    continue  # only pairs inside one group interact
                kind = sim.group_types[ag.group]
                mode = sim.listing[(min(tid, other), max(tid, other))]
                if (mode == "lower" and tid > other) or (mode == "higher" and tid < other):
                    continue
                keys = {TOGETHER[kind]: 1}
                if ag.group in sim.conversation:
                    keys[SECOND_KEY] = 1  # second key after the type, as JRDB lists them
                inter.append({"pair": f"pedestrian:{other}", "box_pair": list(by_id[other].box), "inter_labels": keys})
            entries.append({
                "label_id": f"pedestrian:{tid}",
                "box": [x, y, w, h],
                "attributes": {
                    "occlusion": fig.occlusion,
                    "truncated": "true" if fig.truncated else "false",
                    "area": int(round(w * h)),
                    "interpolated": "false",
                    "no_eval": "false",
                },
                "action_label": action,
                "H-interaction": inter,
            })
        labels[f"{stem}.jpg"] = entries
    return {"labels": labels}


# ============================================================================================ rendering


@dataclass
class _Assets:
    ground: list[tuple[np.ndarray, int, int]]  # per mip level: texture window (uint8 BGR), first column, row
    px_per_m: float
    pano: np.ndarray  # 360-degree background panorama (uint8 BGR), rows from elevation el_top downwards
    el_top: float
    el_bottom: float
    fog: np.ndarray  # BGR float32
    fog_m: float


def _noise(rng, shape, cells: tuple[int, int]) -> np.ndarray:
    """Smooth value noise: a (cells) grid of random values resized to shape (rows, cols)."""
    small = rng.standard_normal((max(2, cells[0]), max(2, cells[1]))).astype(np.float32)
    return cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def _periodic_noise(rng, n: int, beta: float) -> np.ndarray:
    """(n, n) seamless noise with a 1/f^beta amplitude spectrum (texture at every scale), unit std."""
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    freq = np.sqrt(fx * fx + fy * fy)
    freq[0, 0] = 1.0
    amp = freq ** -beta
    amp[0, 0] = 0.0
    spec = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    out = np.fft.irfft2(spec, s=(n, n))
    return (out / (out.std() + 1e-12)).astype(np.float32)


def _scene_assets(sim: SimScene) -> _Assets:
    p = sim.params
    rng = np.random.default_rng([int(p["seed"]), sim.index, 1])  # separate stream: labels never depend on it
    s = float(p["texture_px_per_m"])
    n = int(p["texture_size_px"])  # a periodic (tileable) texture of n / s metres, repeated over the plane
    base = np.array([rng.uniform(60, 170)] * 3, dtype=np.float32) * rng.uniform(0.85, 1.15, 3).astype(np.float32)
    if rng.random() < 0.3:  # grass
        base = np.array([rng.uniform(40, 80), rng.uniform(110, 160), rng.uniform(60, 100)], dtype=np.float32)
    lum = 14.0 * _periodic_noise(rng, n, beta=1.8) + 11.0 * _periodic_noise(rng, n, beta=0.7)
    if rng.random() < 0.6:  # paving joints, a whole number of tiles per period so the texture stays seamless
        tiles = int(rng.integers(max(1, int(n / s / 1.0)), int(n / s / 0.4) + 1))
        period = n / tiles
        idx = np.arange(n) % period
        near_joint = np.minimum(idx, period - idx) < max(1.0, 0.015 * s)
        lum -= 35.0 * (near_joint[:, None] | near_joint[None, :])
    tex = np.clip(base[None, None, :] + lum[..., None], 0, 255).astype(np.uint8)
    margin = int(0.1 * s) + 2
    for _ in range(int(n * n / (s * s) * 0.3)):  # stains, leaves (kept off the seams)
        r_, c_ = rng.integers(margin, n - margin, size=2)
        cv2.circle(tex, (int(c_), int(r_)), int(rng.integers(2, max(3, int(0.08 * s)))),
                   tuple(int(v) for v in np.clip(base * rng.uniform(0.5, 1.3), 0, 255)), -1)
    pyr = [tex]
    while pyr[-1].shape[0] > 16 and len(pyr) < 7:
        pad = 8  # wrap-padded before downsampling, so the smaller level stays periodic
        big = np.pad(pyr[-1], ((pad, pad), (pad, pad), (0, 0)), mode="wrap")
        m = pyr[-1].shape[0] // 2
        pyr.append(cv2.pyrDown(big)[pad // 2:pad // 2 + m, pad // 2:pad // 2 + m].copy())
    # Each level is unrolled into a window around the camera's path, as far as that level is ever used
    # (warping inside the source image is several times faster than wrapping at its border).
    cam = sim.camera
    cy = max(float(cam.C[:, 1].min()), 1e-3)
    centre = cam.C[:, [0, 2]].mean(0)
    travel = float(np.linalg.norm(cam.C[:, [0, 2]] - centre, axis=1).max())
    d_far = 2.3 * float(p["fog_m"])  # fog is complete (> 99.5 %) beyond this
    ground = []
    for li, lev in enumerate(pyr):
        last = li == len(pyr) - 1
        # farthest distance at which this level gets weight: footprint (see _background) < 2^(li+1) texels
        d_max = d_far if last else min(d_far, (2.0 ** (li + 1) * cam.f * math.sqrt(cy) / s) ** (2 / 3))
        half = int(math.ceil((d_max + travel + 1.0) * s / 2.0 ** li)) + 2
        nl = lev.shape[0]
        cj = int(round(centre[0] * s / 2.0 ** li))
        ci = int(round(-centre[1] * s / 2.0 ** li))
        j0, i0 = cj - half, ci - half
        cols = np.arange(j0, j0 + 2 * half) % nl
        rows = np.arange(i0, i0 + 2 * half) % nl
        ground.append((np.ascontiguousarray(lev[rows][:, cols]), j0, i0))
    # panorama: sky gradient, buildings and trees on the horizon
    # as fine as the image at its centre, and as high as the camera ever looks
    pw = int(math.ceil(2 * math.pi * cam.f / 64.0)) * 64
    el_top = min(math.radians(89), float(np.arcsin(np.clip(cam.R[:, 2, 1], -1, 1)).max())
                 + math.atan(math.hypot(cam.width / 2, cam.height / 2) / cam.f) + math.radians(3))
    el_bottom = math.radians(-10)
    ph = int(pw * (el_top - el_bottom) / (2 * math.pi))
    hz = int(ph * el_top / (el_top - el_bottom))  # horizon row
    sky_top = np.array([rng.uniform(170, 230), rng.uniform(130, 180), rng.uniform(80, 130)])
    sky_low = np.array([235, 220, 205]) * rng.uniform(0.85, 1.0)
    tcol = np.linspace(0, 1, ph, dtype=np.float32)[:, None, None]
    pano = (sky_top * (1 - tcol) + sky_low * tcol).astype(np.float32) + 10.0 * _noise(rng, (ph, pw), (6, 60))[..., None]
    pano = np.clip(pano, 0, 255).astype(np.uint8)  # sky gradient with clouds
    px_per_rad = pw / (2 * math.pi)
    unit = px_per_rad / 600.0  # window sizes scale with the panorama
    x = 0
    while x < pw:  # buildings
        bw = int(rng.uniform(0.1, 0.5) * px_per_rad)
        bh = int(math.radians(rng.uniform(4, 28)) * px_per_rad)
        colour = tuple(int(v) for v in rng.uniform(60, 200, 3))
        cv2.rectangle(pano, (x, hz - bh), (x + bw, hz + 5), colour, -1)
        win = tuple(int(v * 0.6) for v in colour)
        step_x, step_y = max(2, int(rng.integers(8, 18) * unit)), max(2, int(rng.integers(10, 20) * unit))
        for wx in range(x + int(4 * unit), x + bw - int(6 * unit), step_x):
            for wy in range(hz - bh + int(5 * unit), hz - int(6 * unit), step_y):
                cv2.rectangle(pano, (wx, wy), (wx + step_x // 2, wy + step_y // 2), win, -1)
        x += bw + int(rng.integers(0, 40) * unit)
    for _ in range(int(rng.integers(15, 40))):  # trees
        tx = int(rng.integers(0, pw))
        tr = int(math.radians(rng.uniform(2, 7)) * px_per_rad)
        green = (int(rng.uniform(20, 70)), int(rng.uniform(70, 140)), int(rng.uniform(20, 70)))
        cv2.rectangle(pano, (tx - tr // 6, hz - tr), (tx + tr // 6, hz + 4), (30, 50, 70), -1)
        for _ in range(6):
            off = rng.normal(0, tr / 3, 2).astype(int)
            cv2.circle(pano, (tx + off[0], hz - int(1.5 * tr) + off[1]), int(tr * rng.uniform(0.4, 0.8)), green, -1)
    pano = np.clip(pano.astype(np.float32) + 12.0 * _noise(rng, (ph, pw), (ph // 4, pw // 4))[..., None], 0, 255)
    fog = (0.5 * sky_low + 0.5 * base.astype(np.float64)).astype(np.float32)
    pano[hz:] = fog  # below the horizon only the ground is ever visible; fog colour makes the seam soft
    return _Assets(ground=ground, px_per_m=s, pano=pano.astype(np.uint8), el_top=el_top,
                   el_bottom=el_bottom, fog=fog, fog_m=float(p["fog_m"]))


@dataclass
class _Grid:
    """Per-scene pixel geometry: normalised image coordinates at full resolution (for the exact horizon) and
    on a coarse grid (for the smooth per-pixel quantities: mip level, fog, panorama lookup)."""

    xn: np.ndarray  # (1, W) float32
    yn: np.ndarray  # (H, 1) float32
    coarse_rays: np.ndarray  # (ch, cw, 3) float64
    K_inv: np.ndarray  # pixel (u, v, 1) -> camera ray


_COARSE = 4  # coarse grid step in pixels


def _pixel_grid(cam: Camera) -> _Grid:
    W, H, f = cam.width, cam.height, cam.f
    K_inv = np.array([[1 / f, 0, (0.5 - W / 2) / f], [0, 1 / f, (0.5 - H / 2) / f], [0, 0, 1]])
    cw, ch = math.ceil(W / _COARSE), math.ceil(H / _COARSE)
    # sample where cv2.resize(coarse -> full, INTER_LINEAR) puts the coarse pixel centres
    uc = (np.arange(cw) + 0.5) * W / cw - 0.5
    vc = (np.arange(ch) + 0.5) * H / ch - 0.5
    u, v = np.meshgrid(uc, vc)
    coarse = np.stack([u, v, np.ones_like(u)], -1) @ K_inv.T
    xn = ((np.arange(W) + 0.5 - W / 2) / f).astype(np.float32)[None, :]
    yn = ((np.arange(H) + 0.5 - H / 2) / f).astype(np.float32)[:, None]
    return _Grid(xn=xn, yn=yn, coarse_rays=coarse, K_inv=K_inv)


def _background(sim: SimScene, assets: _Assets, k: int, grid: _Grid) -> np.ndarray:
    """Ground plane (exact perspective, mip-mapped, fogged) and horizon panorama as seen at frame k."""
    cam = sim.camera
    H, W = cam.height, cam.width
    R, C = cam.R[k], cam.C[k]
    cy = max(float(C[1]), 1e-3)
    # exact ground mask: the world-vertical component of a pixel's ray is linear in the image coordinates
    dy_full = np.float32(R[0, 1]) * grid.xn + np.float32(R[1, 1]) * grid.yn + np.float32(R[2, 1])
    ground = dy_full < -1e-5
    # smooth quantities on the coarse grid, upsampled
    d = grid.coarse_rays @ R
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    far = 1e4
    t = np.where(dy < -1e-5, cy / np.maximum(-dy, 1e-5), far)
    dist = np.minimum(t * np.linalg.norm(d, axis=-1), far)  # sky samples count as far: fog at the seam
    footprint = dist ** 1.5 / (cam.f * math.sqrt(cy)) * assets.px_per_m
    n_lev = len(assets.ground)
    level = np.clip(np.log2(np.maximum(footprint, 1e-6)), 0, n_lev - 1)
    fog_w = 1.0 - np.exp(-(dist / assets.fog_m) ** 2)
    fwd_yaw = math.atan2(R[2, 0], R[2, 2])
    f0 = np.array([math.sin(fwd_yaw), 0.0, math.cos(fwd_yaw)])
    r0 = np.array([math.cos(fwd_yaw), 0.0, -math.sin(fwd_yaw)])
    az_rel = np.arctan2(d @ r0, d @ f0)  # continuous over the image (field of view < 180 degrees)
    el = np.arctan2(dy, np.sqrt(dx * dx + dz * dz))
    ph, pw = assets.pano.shape[:2]
    mx = (fwd_yaw / (2 * math.pi)) % 1.0 * pw + az_rel * pw / (2 * math.pi)
    my = (assets.el_top - el) / (assets.el_top - assets.el_bottom) * ph
    level_coarse = level
    level, fog_w, mx, my = (cv2.resize(a.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
                            for a in (level, fog_w, mx, my))
    ch = level_coarse.shape[0]
    img = np.empty((H, W, 3), np.float32)
    sky_rows = np.flatnonzero((~ground).any(1))
    if sky_rows.size:
        r0_, r1_ = sky_rows[0], sky_rows[-1] + 1
        img[r0_:r1_] = cv2.remap(assets.pano, mx[r0_:r1_], my[r0_:r1_], cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_WRAP)
    g_rows = np.flatnonzero(ground.any(1))
    if g_rows.size:
        r0_, r1_ = g_rows[0], g_rows[-1] + 1
        # pixel -> ground (X, Z) homography: intersect each ray with Y = 0
        E = R.T @ grid.K_inv
        M = np.stack([C[0] * E[1] - cy * E[0], C[2] * E[1] - cy * E[2], E[1]])
        out = np.zeros((r1_ - r0_, W, 3), np.float32)
        lev = level[r0_:r1_]
        fog_colour = tuple(float(v) for v in assets.fog)
        for li, (tex, j0, i0) in enumerate(assets.ground):
            # the rows where this level has weight, from the coarse grid (one coarse row of margin)
            crow = np.flatnonzero((np.abs(level_coarse - li) < 1).any(1))
            if not crow.size:
                continue
            a_ = max(r0_, int((max(crow[0] - 1, 0)) * H / ch)) - r0_
            b_ = min(r1_, int(math.ceil((min(crow[-1] + 2, ch)) * H / ch))) - r0_
            if b_ <= a_:
                continue
            wgt = np.clip(1.0 - np.abs(lev[a_:b_] - li), 0, 1)
            sc = assets.px_per_m / 2.0 ** li
            off = 0.5 / 2.0 ** li - 0.5  # pyramid pixel centres
            shift = np.array([[1, 0, 0], [0, 1, r0_ + a_], [0, 0, 1]], dtype=np.float64)  # output row offset
            A = np.array([[sc, 0, off - j0], [0, -sc, off - i0], [0, 0, 1]]) @ M @ shift
            part = cv2.warpPerspective(tex, A, (W, int(b_ - a_)), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                       borderMode=cv2.BORDER_CONSTANT, borderValue=fog_colour)
            out[a_:b_] += wgt[..., None] * part
        fw = fog_w[r0_:r1_, :, None]
        out = out * (1 - fw) + assets.fog * fw
        img[r0_:r1_] = np.where(ground[r0_:r1_, :, None], out, img[r0_:r1_])
    return np.clip(img, 0, 255).astype(np.uint8)


def _bench_shape(bench: Bench, cam: Camera, k: int, near: float) -> tuple[Shape, float] | None:
    polys, depth = [], []
    for corners in bench.corners:
        uv, z = cam.project(corners, k)
        if float(z.min()) < near:
            return None
        polys.append(cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2).astype(np.float64))
        depth.append(float(z.mean()))
    wood = (40, 75, 115)
    shape = Shape(lines=np.zeros((0, 4)), widths=np.zeros(0, np.int64), polys=polys, circles=np.zeros((0, 3)),
                  colours={("p", i): wood for i in range(len(polys))}, order=[("p", i) for i in range(len(polys))])
    return shape, float(np.mean(depth))


def render_frame(sim: SimScene, k: int, assets: _Assets | None = None, background: np.ndarray | None = None,
                 grid: "_Grid | None" = None) -> np.ndarray:
    """The BGR image of frame k: background, then benches and people far to near."""
    if background is None:
        assets = assets or _scene_assets(sim)
        grid = _pixel_grid(sim.camera) if grid is None else grid
        background = _background(sim, assets, k, grid)
    img = background.copy()
    near = float(sim.params["near_m"])
    figs = {f.track_id: f for f in sim.figures[k]}
    on_bench = {tid for b in sim.benches for tid in b.members}
    items = []  # (depth, shapes in drawing order)
    for f in figs.values():
        if f.track_id not in on_bench:
            items.append((f.depth, [f.shape]))
    for b in sim.benches:
        out = _bench_shape(b, sim.camera, k, near)
        sitters = sorted((figs[t] for t in b.members if t in figs), key=lambda f: -f.depth)
        if out is None:
            items.extend((f.depth, [f.shape]) for f in sitters)
            continue
        shape, depth = out
        # sitters are drawn right after their own bench (benches face the camera)
        items.append((depth, [shape] + [f.shape for f in sitters]))
    for _, shapes in sorted(items, key=lambda it: -it[0]):
        for shape in shapes:
            _draw_shape(img, shape)
    return img


# ============================================================================================ writing


def _write_scene(p: dict, index: int, root: str) -> str:
    sim = simulate_scene(p, index)
    root_p = Path(root)
    img_dir = root_p / IMAGES_DIR / sim.name
    img_dir.mkdir(parents=True, exist_ok=True)
    assets = _scene_assets(sim)
    grid = _pixel_grid(sim.camera)
    static_bg = _background(sim, assets, 0, grid) if sim.camera.static else None
    quality = [cv2.IMWRITE_JPEG_QUALITY, int(p["jpeg_quality"])]
    for k, stem in enumerate(sim.stems):
        bg = static_bg if static_bg is not None else _background(sim, assets, k, grid)
        img = render_frame(sim, k, background=bg)
        ok, buf = cv2.imencode(".jpg", img, quality)
        if not ok:
            raise DataError(f"{img_dir / stem}.jpg: JPEG encoding failed")
        (img_dir / f"{stem}.jpg").write_bytes(buf.tobytes())
    # labels last and atomically: a scene's JSON exists only once its images do; key order is kept
    # (type key first in inter_labels), hence no sort_keys
    atomic_write_text(root_p / LABELS_DIR / f"{sim.name}.json",
                      json.dumps(scene_labels(sim), separators=(",", ":")) + "\n")
    return sim.name


def _worker_init() -> None:
    cv2.setNumThreads(1)  # one process per core already


def generate_demo_scenes(gen_cfg, root: Path, progress: bool = False) -> list[str]:
    """Simulate, render and write every demo scene under ``root`` (JRDB layout); return the scene names.

    Deterministic in ``gen_cfg.seed``: the same config gives byte-identical JSON and the same images.
    """
    p = _params(gen_cfg)
    root = Path(root)
    (root / LABELS_DIR).mkdir(parents=True, exist_ok=True)
    (root / IMAGES_DIR).mkdir(parents=True, exist_ok=True)
    indices = list(range(int(p["n_scenes"])))
    workers = max(1, min(int(p["workers"]), len(indices) // 2))  # a process per scene only pays off for many
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(indices), desc="demo scenes", unit="scene")
    names = []
    if workers == 1:
        for i in indices:
            names.append(_write_scene(p, i, str(root)))
            if bar is not None:
                bar.update(1)
    else:
        # forkserver, not fork: a process that already runs OpenCV / torch thread pools can deadlock in a forked
        # child (seen in the test suite). Like spawn, it needs the caller's script to guard its __main__.
        ctx = multiprocessing.get_context("forkserver")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
            for name in pool.map(_write_scene, [p] * len(indices), indices, [str(root)] * len(indices)):
                names.append(name)
                if bar is not None:
                    bar.update(1)
    if bar is not None:
        bar.close()
    return names


def _summary(root: Path, names: list[str]) -> dict:
    """Counts over the written label files (frames, boxes, listed pairs per type)."""
    frames = boxes = 0
    pairs: dict[str, set] = {TOGETHER[t]: set() for t in INTERACTION_TYPES}
    for name in names:
        doc = json.loads((root / LABELS_DIR / f"{name}.json").read_text())
        for stem, entries in doc["labels"].items():
            frames += 1
            boxes += len(entries)
            for e in entries:
                a = int(e["label_id"].split(":")[1])
                for it in e["H-interaction"]:
                    b = int(it["pair"].split(":")[1])
                    for key in it["inter_labels"]:
                        if key in pairs:
                            pairs[key].add((name, stem, min(a, b), max(a, b)))
    return {"scenes": len(names), "frames": frames, "boxes": boxes,
            "pairs": {k.split()[0]: len(v) for k, v in pairs.items()}}


def _is_replaceable(root: Path) -> bool:
    """Only a previous demo folder (or an empty one) may be replaced: never delete someone's data."""
    if not root.exists():
        return True
    if not root.is_dir():
        return False
    if (root / MARKER).exists():
        return True
    return {c.name for c in root.iterdir()} <= {"labels", "images"}


def _read_marker(root: Path) -> dict | None:
    try:
        return json.loads((root / MARKER).read_text())
    except (OSError, ValueError):
        return None


def ensure_demo_scenes(data_cfg, force: bool = False, progress: bool = False) -> Path:
    """Generate the demo scenes under ``data_cfg.root`` unless a complete folder for this config is there
    (``force``: regenerate anyway; ``progress``: a progress bar on stderr); return root.

    Generation goes to a temporary folder next to root, which is renamed into place with the marker
    (``.complete``: config hash and counts) already inside, so a half-written root is never seen and an
    interrupted run leaves the previous folder (or none) behind.
    """
    import fcntl

    given = Path(data_cfg.root)
    root = given.resolve()
    gen = data_cfg.generator
    want = config_hash(gen)
    marker = _read_marker(root)
    if not force and marker is not None and marker.get("config_hash") == want:
        return given
    if not _is_replaceable(root):
        raise DataError(f"data.root={root} exists and is not a pairint demo folder (no {MARKER}, other files "
                        f"inside); refusing to overwrite it. Point data.root elsewhere.")
    root.parent.mkdir(parents=True, exist_ok=True)
    with open(root.parent / f".{root.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # a second process waits, then finds the folder ready
        marker = _read_marker(root)
        if not force and marker is not None and marker.get("config_hash") == want:
            return given
        # mkdir, not mkdtemp: the folder becomes root and must get the usual (umask) permissions, not 0700
        tmp = root.parent / f".{root.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        try:
            t0 = time.perf_counter()
            names = generate_demo_scenes(gen, tmp, progress=progress)
            info = {"config_hash": want, "generator_version": GENERATOR_VERSION, "scene_names": names,
                    "seconds": round(time.perf_counter() - t0, 2), **_summary(tmp, names)}
            atomic_write_text(tmp / MARKER, json.dumps(info, indent=1, sort_keys=True) + "\n")
            old = None
            if root.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{root.name}.old-", dir=root.parent))
                os.replace(root, old / "prev")
            os.replace(tmp, root)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    return given


def demo_command(data_cfg, force: bool) -> str:
    """``pairint data demo``: (re)generate the demo scenes if needed; a one-line summary."""
    root = Path(data_cfg.root)
    before = None if force else _read_marker(root)
    ensure_demo_scenes(data_cfg, force=force, progress=sys.stderr.isatty())
    info = _read_marker(root) or {}
    reused = before is not None and before.get("config_hash") == info.get("config_hash")
    pairs = info.get("pairs", {})
    how = "up to date, reused" if reused else f"generated in {info.get('seconds', float('nan')):.1f} s"
    return (f"demo data at {root}: {info.get('scenes', 0)} scenes, {info.get('frames', 0)} frames, "
            f"{info.get('boxes', 0)} boxes, labelled pairs walking {pairs.get('walking', 0)} / standing "
            f"{pairs.get('standing', 0)} / sitting {pairs.get('sitting', 0)} ({how}; config {info.get('config_hash')})")
