"""People: body model and proportions, colours, poses (walking / standing / sitting), and the figure each one
makes in a frame (drawing primitives, box, occlusion)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from pairint.data.synthetic.config import OCCLUSION_NAMES

if TYPE_CHECKING:
    from pairint.data.synthetic.motion import SimScene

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



@dataclass
class Agent:
    track_id: int
    group: int  # -1 for a single
    role: str  # walking / standing / sitting member (joining / splitting: walking up or off), or passer / parallel /
    # loner / bench_stranger
    action: str  # walking / standing / sitting
    stature: float
    colours: dict
    joints: np.ndarray  # (T, N_JOINTS, 3) world coordinates
    shape_colours: dict = field(default_factory=dict)  # far side -> primitive colours (cache)
    actions: list[str] = field(default_factory=list)  # per frame (a stop-and-go walker stands while paused)
    ground_xz: np.ndarray | None = None  # (T, 2) ground position (between the feet), metres
    heading: np.ndarray | None = None  # (T,) body heading, radians: forward is (sin h, 0, cos h) in world X, Z

    def action_at(self, k: int) -> str:
        return self.actions[k] if self.actions else self.action


@dataclass
class Figure:
    """One person as drawn in one frame: its shape and the box it spans."""

    track_id: int
    depth: float
    box: tuple[float, float, float, float]  # clipped x, y, w, h
    truncated: bool
    shape: "Shape"
    occlusion: str = OCCLUSION_NAMES[0]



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


def _walking_pose(rng, times, speed: float, stature: float, phase0: float, dist=None, gait=None) -> dict:
    """Gait at cruising ``speed``; ``dist`` (T,) metres walked and ``gait`` (T,) in [0, 1] (the fraction of
    cruising speed) for a walker that slows down and stops: the legs and arms come to rest as it stops."""
    T = len(times)
    speed = max(float(speed), 0.05)
    dist = speed * times if dist is None else dist
    gait = np.ones(T) if gait is None else np.clip(gait, 0.0, 1.0)
    stride = 0.8 * stature * (speed / 1.3) ** 0.4  # metres per gait cycle
    phase = phase0 + 2 * math.pi * dist / stride
    amp = math.radians(max(6.0, 17 + 12 * (speed - 0.8) / 0.8)) * gait
    knee_max = math.radians(rng.uniform(40, 60)) * gait
    arm_amp = math.radians(rng.uniform(12, 24)) * speed / 1.2 * gait
    pose = {"leg_ab": _full(T, math.radians(2)), "lean": _full(T, math.radians(rng.uniform(2, 6))) * (0.3 + 0.7 * gait)}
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
        uvk = uv[k]
        if sim.camera.panoramic:  # one piece around the pelvis; a person on the seam is cut there (truncated)
            uvk = sim.camera.unwrap(uvk, float(uvk[PELVIS, 0]))
        out = _figure(ag, uvk, z[k], sim.camera.f, float(p["near_m"]))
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
