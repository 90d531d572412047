"""Simulation: groups of 2-6 (walking, possibly stop-and-go / standing / sitting), singles (passers crossing
close to or through groups, parallel walkers, walkers toward or away from the camera, slow and stop-and-go
walkers, standing loners who sway, gesture and turn, strangers on a group's bench), standing groups that form or
break up during the scene, their trajectories on the ground plane, and the scene that holds them.

Labels follow what a person does in each frame: a stop-and-go walker (or a walking group) that pauses is
``standing`` (the group's pairs ``standing together``) in the frames where it moves slower than
:data:`~pairint.data.synthetic.config.MOVING_MPS`, and ``walking`` again once it moves on. A group that forms
is together (``joining``, no type) for a few seconds before its last member arrives and not before; one that
breaks up is together (``splitting``) for a few seconds after its first member leaves and not after."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pairint.data.synthetic.bodies import (SEAT_Y, Agent, Figure, _body, _colours, _frame_figures, _heading_axes,
                                           _sitting_pose, _standing_pose, _walking_pose)
from pairint.data.synthetic.camera import Camera, _camera, visible_ground
from pairint.data.synthetic.config import MOVING_MPS, _choice, _int_range, _params, _uniform, scene_name

WALK_RAMP_S = 0.5  # how long a member who walks up to (off from) its group takes to stop (to get going)


@dataclass
class Bench:
    corners: list[np.ndarray]  # cuboids, each (8, 3) world coordinates
    members: list[int]  # track ids seated on it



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
    group_types: dict[int, str]  # the group's own kind (a stop-and-go walking group is "walking")
    conversation: set[int]
    listing: dict[tuple[int, int], str]  # pair -> both / lower / higher
    figures: list[list[Figure]] = field(default_factory=list)  # per frame, visible persons only
    params: dict = field(default_factory=dict)
    group_actions: dict[int, list[str | None]] = field(default_factory=dict)  # per frame, where it changes

    def group_type_at(self, gid: int, k: int) -> str | None:
        """A group's interaction type in frame k (a walking group that pauses stands together meanwhile), an
        event without a type (``joining`` / ``splitting``) while a standing group forms or breaks up, or None
        where its members are not (yet, or any more) together."""
        per_frame = self.group_actions.get(gid)
        return per_frame[k] if per_frame else self.group_types[gid]

    @property
    def stems(self) -> list[str]:
        return [f"{k * self.step:06d}" for k in range(len(self.times))]

    def group_of(self) -> dict[int, int]:
        return {a.track_id: a.group for a in self.agents}

    def pair_type(self, a: int, b: int, k: int | None = None) -> str | None:
        """The interaction type of a pair (both in one group) in frame k (None: the group's own kind; see
        :meth:`group_type_at`), None for a non-interacting pair."""
        g = self.group_of()
        if g[a] >= 0 and g[a] == g[b]:
            return self.group_types[g[a]] if k is None else self.group_type_at(g[a], k)
        return None


def _sway(rng, times, amp_m: float) -> np.ndarray:
    """(T, 2) slow planar jitter: a sum of two sinusoids per axis."""
    out = np.zeros((len(times), 2))
    for ax in range(2):
        for _ in range(2):
            out[:, ax] += amp_m * rng.uniform(0.3, 1.0) * np.sin(
                2 * math.pi * times / rng.uniform(1.5, 6.0) + rng.uniform(0, 2 * math.pi))
    return out


def _smooth_step(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, a cosine ramp between."""
    return 0.5 - 0.5 * np.cos(math.pi * np.clip(x, 0.0, 1.0))


def _gait(rng, times, pause_s) -> np.ndarray:
    """(T,) fraction of cruising speed of a stop-and-go walker: one pause (ramps of 0.5 s) inside the scene."""
    dur = float(times[-1])
    pause = min(_uniform(rng, pause_s), 0.5 * dur)
    t0 = rng.uniform(0.2, 0.8) * dur - pause / 2
    ramp = 0.5
    return 1.0 - _smooth_step((times - (t0 - ramp)) / ramp) + _smooth_step((times - (t0 + pause)) / ramp)


def _distance(times, speed: float, gait: np.ndarray) -> np.ndarray:
    """(T,) metres walked from the first frame at ``speed * gait`` (integrated on a fine grid)."""
    if len(times) < 2:
        return np.zeros(len(times))
    fine = np.linspace(times[0], times[-1], 20 * len(times))
    v = speed * np.interp(fine, times, gait)
    walked = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(fine))])
    return np.interp(times, fine, walked)


def _turns(rng, times, prob: float, max_deg: float) -> np.ndarray:
    """(T,) heading offset of a standing person who turns (with ``prob``) once, smoothly, by up to max_deg."""
    out = np.zeros(len(times))
    if rng.random() < prob and len(times) > 1:
        t0 = rng.uniform(0.1, 0.8) * times[-1]
        angle = math.radians(rng.uniform(0.3, 1.0) * max_deg) * rng.choice([-1.0, 1.0])
        out += angle * _smooth_step((times - t0) / rng.uniform(0.6, 1.5))
    return out


def _event_actions(times, event: str, t_event: float, labelled_s: float) -> list[str | None]:
    """(T,) a forming or breaking-up standing group's label per frame: ``joining`` for ``labelled_s`` before its
    last member arrives at ``t_event`` (None before: not yet together), then ``standing``; or ``standing`` until
    its first member leaves at ``t_event``, then ``splitting`` for ``labelled_s`` (None after: apart). Both are
    positives without a type, as CAVIAR's joining and split up situations are."""
    if event == "joining":
        return [None if t < t_event - labelled_s else ("joining" if t < t_event else "standing") for t in times]
    return ["standing" if t < t_event else ("splitting" if t < t_event + labelled_s else None) for t in times]


def _walk_up_or_off(times, event: str, spot: np.ndarray, out_angle: float, stand_heading: np.ndarray,
                    speed: float, t_move: float, ramp: float = WALK_RAMP_S):
    """A member who walks straight up to its ``spot`` (T, 2) from the direction ``out_angle``, stopping at
    ``t_move`` (joining: slowing down over the ``ramp`` before), or stands there and walks off along it from
    ``t_move`` (splitting: up to speed over the ``ramp`` after), at ``speed`` m/s. Returns the (T, 2) position,
    (T,) heading (the way it walks; it turns to ``stand_heading`` once nearly still), gait (fraction of
    ``speed``) and metres walked."""
    if event == "joining":
        gait = 1.0 - _smooth_step((times - (t_move - ramp)) / ramp)
    else:
        gait = _smooth_step((times - t_move) / ramp)
    walked = _distance(times, speed, gait)
    out = np.array([math.sin(out_angle), math.cos(out_angle)])
    away = (walked[-1] - walked) if event == "joining" else walked  # metres from the spot
    walk_heading = out_angle + math.pi if event == "joining" else out_angle
    turn = (walk_heading - stand_heading + math.pi) % (2 * math.pi) - math.pi
    facing_walk = np.clip(gait / 0.25, 0.0, 1.0)  # people face where they walk until they have all but stopped
    return spot + away[:, None] * out, stand_heading + facing_walk * turn, gait, walked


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
    # the camera profile is drawn first (its frame rates), then the camera on the scene's clock
    profiles = p["camera_profiles"]
    prof_name = _choice(np.random.default_rng([int(p["seed"]), int(index), 2]),
                        {k: v["weight"] for k, v in profiles.items()})
    prof = profiles[prof_name]
    fps = int(rng.choice(np.asarray(prof["fps_choices"], dtype=np.int64)))
    step = int(p["base_fps"]) // fps
    T = int(p["frames_per_scene"])
    times = np.arange(T) * step / float(p["base_fps"])
    cam = _camera(p, rng, times, prof_name)
    t_mid = times[-1] / 2.0
    k_mid = int(np.argmin(np.abs(times - t_mid)))
    # placement frame: the camera's ground position and heading at mid-scene
    cfwd = cam.R[k_mid][2].copy()
    cfwd[1] = 0.0
    cfwd /= np.linalg.norm(cfwd)
    cright = np.array([cfwd[2], 0.0, -cfwd[0]])
    c_xz = cam.C[k_mid][[0, 2]]
    tan_half = (cam.width / 2.0) / cam.f
    d_range = visible_ground(cam, k_mid, prof)
    tilt, cam_h = float(cam.pitch[k_mid]), float(cam.C[k_mid, 1])

    def view_point(depth=None, u=None) -> np.ndarray:
        """A ground point in view at mid-scene: ``depth`` metres ahead, ``u`` across the field of view (-1..1)."""
        d = _uniform(rng, d_range) if depth is None else depth
        u = rng.uniform(-p["lateral_frac"], p["lateral_frac"]) if u is None else u
        if cam.panoramic:  # all around
            a = math.pi * u / max(p["lateral_frac"], 1e-6)
            return c_xz + d * (math.cos(a) * cfwd[[0, 2]] + math.sin(a) * cright[[0, 2]])
        z_cam = d * math.cos(tilt) + cam_h * math.sin(tilt)  # depth along the optical axis
        return c_xz + d * cfwd[[0, 2]] + z_cam * tan_half * u * cright[[0, 2]]

    agents_spec: list[dict] = []  # filled below; joints computed at the end
    groups: list[_Group] = []
    benches: list[dict] = []

    group_actions: dict[int, list[str | None]] = {}

    def add_agent(role, action, group, pos, heading, pose_fn, stature=None, actions=None):
        st = _uniform(rng, p["person_height_m"]) if stature is None else stature
        agents_spec.append(dict(role=role, action=action, group=group, pos=pos, heading=heading,
                                stature=st, pose=pose_fn(st), colours=_colours(rng), actions=actions))
        return len(agents_spec) - 1

    def moving_actions(speed: float, gait: np.ndarray) -> list[str]:
        return ["walking" if speed * gv >= MOVING_MPS else "standing" for gv in gait]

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
            g.speed = _uniform(rng, p.get("group_walking_speed_mps") or p["walking_speed_mps"])
            gf, gr = _heading_axes(g.heading)
            gait = _gait(rng, times, p["pause_s"]) if rng.random() < p["stop_go_group_prob"] else np.ones(T)
            walked = _distance(times, g.speed, gait)
            g.centre = c + (walked - np.interp(t_mid, times, walked))[:, None] * gf[[0, 2]]
            acts = moving_actions(g.speed, gait)
            if "standing" in acts:
                group_actions[gid] = acts
            rows = 1 if n == 2 or (n <= 4 and rng.random() < 0.5) else (2 if n <= 5 else int(rng.integers(2, 4)))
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
                g.members.append(add_agent(
                    "walking", "walking", gid, pos, head,
                    lambda st, ph=ph, v=g.speed, walked=walked, gait=gait: _walking_pose(rng, times, v, st, ph, walked, gait),
                    actions=acts if gid in group_actions else None))
        elif kind == "standing":
            r = max(0.4, spacing * (0.55 + 0.18 * (n - 2)) + rng.uniform(0, 0.15))
            g.radius = r
            a0 = rng.uniform(0, 2 * math.pi)
            event = None  # a group that forms (members walk up) or breaks up (members walk off) in the scene
            if p.get("join_split_prob") and rng.random() < p["join_split_prob"]:
                event = "joining" if rng.random() < 0.5 else "splitting"
                t_event = rng.uniform(0.3, 0.7) * times[-1]  # about when the members arrive, or leave
                anchor = int(rng.integers(n)) if rng.random() < 0.5 else -1  # one member may wait (or stay)
                labelled_s = _uniform(rng, p["join_split_s"])
                moves = []  # each mover's arrival (departure) time
            for i in range(n):
                ang = a0 + 2 * math.pi * i / n + rng.uniform(-0.3, 0.3)
                off = r * np.array([math.sin(ang), math.cos(ang)])
                spot = c + off + _sway(rng, times, 0.02)
                face = math.atan2(-off[0], -off[1]) + rng.uniform(-0.25, 0.25)
                head = (face + math.radians(4) * np.sin(2 * math.pi * times / rng.uniform(2, 5) + rng.uniform(0, 6))
                        + _turns(rng, times, 0.5 * p["turn_prob"], 35.0))  # turning to another member
                if event is not None and i != anchor:
                    speed = _uniform(rng, p["walking_speed_mps"])
                    out = ang + rng.uniform(-1.0, 1.0)  # walks up from (or off toward) outside the circle
                    t_move = t_event + (-1.0 if event == "joining" else 1.0) * rng.uniform(0.0, 0.8)
                    # in the scene, a ramp from its ends: every mover is seen walking and standing
                    t_move = float(np.clip(t_move, WALK_RAMP_S, max(times[-1] - WALK_RAMP_S, WALK_RAMP_S)))
                    moves.append(t_move)
                    pos, head, gait, walked = _walk_up_or_off(times, event, spot, out, head, speed, t_move)
                    ph = rng.uniform(0, 2 * math.pi)
                    pose = lambda st, ph=ph, v=speed, walked=walked, gait=gait: _walking_pose(  # noqa: E731
                        rng, times, v, st, ph, walked, gait)
                    g.members.append(add_agent(event, "standing", gid, pos, head, pose,
                                               actions=moving_actions(speed, gait)))
                    continue
                gest = rng.random() < 0.6
                g.members.append(add_agent("standing", "standing", gid, spot, head,
                                           lambda st, gest=gest: _standing_pose(rng, times, gest)))
            if event is not None:  # together from labelled_s before the last arrival, or after the first departure
                group_actions[gid] = _event_actions(times, event, max(moves) if event == "joining" else min(moves),
                                                    labelled_s)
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

    def add_straight_walker(kind: str, q: np.ndarray, t_c: float, speed: float, head: float,
                            stop_go: bool = False) -> None:
        """A lone walker at ``speed`` along ``head`` through ground point ``q`` at time ``t_c`` (``stop_go``:
        pausing once on the way)."""
        hf, _ = _heading_axes(head)
        gait = _gait(rng, times, p["pause_s"]) if stop_go else np.ones(T)
        walked = _distance(times, speed, gait)
        pos = q + (walked - np.interp(t_c, times, walked))[:, None] * hf[[0, 2]]
        ph = rng.uniform(0, 2 * math.pi)
        acts = moving_actions(speed, gait)
        add_agent(kind, "walking", -1, pos, np.full(T, head),
                  lambda st, ph=ph, speed=speed: _walking_pose(rng, times, speed, st, ph, walked, gait),
                  actions=acts if "standing" in acts else None)

    def near_group_or_view(k: int, offset_m) -> np.ndarray:
        """Usually a point close to (or inside) a random group at frame k, else anywhere in view."""
        if groups and rng.random() < 0.8:
            g = groups[int(rng.integers(len(groups)))]
            ang = rng.uniform(0, 2 * math.pi)
            return g.centre[k] + (g.radius * rng.uniform(0, 1) + _uniform(rng, offset_m)) * np.array(
                [math.sin(ang), math.cos(ang)])
        return view_point()

    n_singles = _int_range(rng, p["singles_per_scene"])
    for _ in range(n_singles):
        kind = _choice(rng, p["single_kinds"])
        walking_groups = [g for g in groups if g.kind == "walking"]
        sitting_groups = [g for g in groups if g.kind == "sitting" and g.bench_free]
        if kind == "parallel" and not walking_groups:
            kind = "passer"
        if kind == "bench_stranger" and not sitting_groups:
            kind = "loner"
        if kind in ("passer", "slow", "stop_go"):  # at any angle, close to / through a group
            speed = _uniform(rng, p["slow_speed_mps" if kind == "slow" else "walking_speed_mps"])
            head = rng.uniform(0, 2 * math.pi)
            t_c, k_c = crossing_time()
            q = near_group_or_view(k_c, p["pass_offset_m"])
            add_straight_walker(kind, q, t_c, speed, head, stop_go=kind == "stop_go")
        elif kind == "radial":  # straight toward (or away from) the camera
            speed = _uniform(rng, p["walking_speed_mps"])
            t_c, k_c = crossing_time()
            q = view_point()
            to_cam = cam.C[k_c][[0, 2]] - q
            head = math.atan2(to_cam[0], to_cam[1]) + rng.uniform(-0.15, 0.15)
            if rng.random() < 0.5:
                head += math.pi
            add_straight_walker("radial", q, t_c, speed, head)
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
            head = (rng.uniform(0, 2 * math.pi) + math.radians(4) * np.sin(2 * math.pi * times / rng.uniform(2, 5))
                    + _turns(rng, times, p["turn_prob"], 120.0))
            add_agent("loner", "standing", -1, pos, head,
                      lambda st, phone=phone: _standing_pose(rng, times, rng.random() < 0.3, phone))

    ids = rng.choice(np.arange(1, 4 * max(1, len(agents_spec)) + 1), size=len(agents_spec), replace=False)
    agents = []
    for spec, tid in zip(agents_spec, ids):
        heading = np.broadcast_to(np.asarray(spec["heading"], dtype=np.float64), (T,)).copy()
        joints = _body(spec["stature"], _ground(spec["pos"]), heading, spec["pose"])
        agents.append(Agent(track_id=int(tid), group=spec["group"], role=spec["role"], action=spec["action"],
                            stature=spec["stature"], colours=spec["colours"], joints=joints,
                            actions=list(spec["actions"] or []), ground_xz=np.asarray(spec["pos"], dtype=np.float64),
                            heading=heading))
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
                   params=p, group_actions=group_actions)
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
