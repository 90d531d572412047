"""The one in-memory format every reader produces and everything downstream consumes.

A :class:`Scene` is a sequence of :class:`Frame` objects; a frame holds the :class:`Person` boxes seen in it
and, when the source is labelled, which pairs interact and how.  Nothing downstream of a reader knows
which dataset a scene came from: camera size, panorama flag and timing all live on the frame.
"""

from __future__ import annotations

import json
import logging
import math
import reprlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

# Interaction types pairint classifies, in class-index order.
INTERACTION_TYPES: tuple[str, ...] = ("walking", "standing", "sitting")
# How far two times in seconds may differ and still count as equal, wherever a window's edge, a span or a
# memory is compared: frame times computed in different ways differ in their last bits, and a float64 time on
# an epoch clock (about 1.7e9 s, a robot's stamps) is stepped in 2.4e-7 s. A microsecond is far below any
# frame interval.
TIME_EPS_S = 1e-6
NO_TYPE = -1  # a positive pair whose type is none of the three (or unknown)


class DataError(ValueError):
    """Bad input: the message names the file and the record."""


@dataclass(frozen=True)
class Person:
    """One person in one frame. ``box`` is (x, y, w, h) in pixels, x/y the top-left corner.

    ``ground`` is the person's position on the ground plane in metres (x, y) and ``ground_velocity`` its
    velocity in m/s, where the source measures them (a 3D tracker, or ETH/UCY's annotations). A person
    from a ground-position-only source (ETH/UCY: no image) has ``box=None``; everything that needs
    pixels (:meth:`Frame.boxes`) refuses such a frame with a DataError rather than inventing a box.
    """

    track_id: int
    box: tuple[float, float, float, float] | None
    visibility: float | None = None  # 1 fully visible .. 0 hidden; None when the source does not say
    ground: tuple[float, float] | None = None  # metres on the ground plane
    ground_velocity: tuple[float, float] | None = None  # m/s on the ground plane

    @property
    def center(self) -> tuple[float, float]:
        if self.box is None:
            raise DataError(f"track {self.track_id}: person has no box (ground-position-only source)")
        x, y, w, h = self.box
        return x + w / 2.0, y + h / 2.0


@dataclass
class Frame:
    """One image of a scene with its persons and (optional) pair labels.

    ``interactions`` maps an ordered track-id pair ``(a, b)`` with ``a < b`` to the interaction type index
    (into :data:`INTERACTION_TYPES`) or :data:`NO_TYPE` for a positive pair without one of the three types.
    Every other pair of persons in a labelled frame is a negative.
    """

    index: int
    time: float  # seconds since the start of the scene
    width: int
    height: int
    panoramic: bool = False
    image_path: Path | None = None
    video_frame: int | None = None
    persons: list[Person] = field(default_factory=list)
    interactions: dict[tuple[int, int], int] = field(default_factory=dict)
    groups: dict[int, int] | None = None  # track id -> group id, where the source has groups
    labelled: bool = True
    # the camera's pose on the ground from a robot's odometry, where the source has it (see EGO_POSE_DOC)
    ego_pose: tuple[float, float, float] | None = None
    # the camera's focal length in pixels, where the source knows its intrinsics (a robot's calibrated camera);
    # None: unknown, the ground plane then assumes a field of view (features.person_motion.hfov_deg)
    focal_px: float | None = None

    def boxes(self) -> np.ndarray:
        """(N, 4) float64 array of x, y, w, h; a DataError for a frame of box-less (ground-only) persons."""
        if not self.persons:
            return np.zeros((0, 4), dtype=np.float64)
        if any(p.box is None for p in self.persons):
            raise DataError(f"frame {self.index}: persons without a box (a ground-position-only source such as "
                            "ETH/UCY): use Frame.ground_positions()")
        return np.asarray([p.box for p in self.persons], dtype=np.float64)

    def ground_positions(self) -> np.ndarray:
        """(N, 2) float64 ground positions in metres; a DataError when a person has none."""
        if not self.persons:
            return np.zeros((0, 2), dtype=np.float64)
        if any(p.ground is None for p in self.persons):
            raise DataError(f"frame {self.index}: persons without a ground position")
        return np.asarray([p.ground for p in self.persons], dtype=np.float64)

    def track_ids(self) -> np.ndarray:
        return np.asarray([p.track_id for p in self.persons], dtype=np.int64)

    def pair_type(self, a: int, b: int) -> int | None:
        """Interaction type index of the pair, NO_TYPE for an untyped positive, None for a negative."""
        key = (a, b) if a < b else (b, a)
        return self.interactions.get(key)


@dataclass
class Scene:
    """A sequence of frames from one camera. ``video_path`` is set when frames come from a video file.
    ``fps`` is the reader's configured rate (``data.fps``: the clock its frame numbers count, or ETH/UCY's
    annotation rate); the rate of the frames kept is :attr:`frame_rate`, from their times (lower after
    ``data.frame_step``, or where a scene skips clock ticks, as the demo's slower cameras do)."""

    name: str
    frames: list[Frame]
    fps: float
    video_path: Path | None = None
    source: Path | None = None  # the file the scene was read from (named in validation errors)

    def __post_init__(self) -> None:
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise DataError(f"scene {self.name}: fps must be positive, got {self.fps}")

    @property
    def n_persons(self) -> int:
        return sum(len(f.persons) for f in self.frames)

    @property
    def frame_rate(self) -> float:
        """Frames per second of the frames kept: one over the median spacing of their times (``fps`` for a
        scene of fewer than two frames)."""
        gaps = np.diff([f.time for f in self.frames])
        gaps = gaps[gaps > 0]
        return float(1.0 / np.median(gaps)) if len(gaps) else float(self.fps)


_NOT_NUMBERS = (bool, np.bool_, str, bytes)

EGO_POSE_DOC = ("(x, y, yaw): the camera's position in metres and heading in radians in a fixed odometry frame "
                "(REP 103: x forward, y left, yaw counter-clockwise seen from above; the camera looks along "
                "(cos yaw, sin yaw))")


def ego_pose_numbers(values, where: str) -> tuple[float, float, float]:
    """An ego pose's three numbers as floats (finite or not), or a DataError naming ``where`` when it is not
    three numbers."""
    try:
        if isinstance(values, (str, bytes, dict)) or len(values) != 3:
            raise TypeError("not three numbers")
        if any(isinstance(v, _NOT_NUMBERS) for v in values):
            raise TypeError("not numbers")
        x, y, yaw = (float(v) for v in values)
    except (TypeError, ValueError, OverflowError) as exc:
        raise DataError(f"{where}: ego pose must be {EGO_POSE_DOC}, got {excerpt(values)}") from exc
    return x, y, yaw


def checked_ego_pose(values, where: str) -> tuple[float, float, float]:
    """Return an ego pose (x, y, yaw) as floats or raise DataError naming ``where``: three finite numbers
    (:func:`ego_pose_numbers`), the position within MAX_GROUND_M."""
    x, y, yaw = ego_pose_numbers(values, where)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)) or max(abs(x), abs(y)) >= MAX_GROUND_M:
        raise DataError(f"{where}: ego pose {excerpt(values)} is not finite and sane "
                        f"(position within {MAX_GROUND_M:g} m)")
    return x, y, yaw


def ego_pose_or_unknown(values, where: str, invalid: str = "error") -> tuple[tuple[float, float, float] | None,
                                                                           str | None]:
    """(the pose, None) as :func:`checked_ego_pose` checks it; with ``invalid="skip"`` a pose of three numbers
    that are not finite or out of range is (None, why): one odometry glitch makes that frame's pose unknown
    rather than stopping the run. Not three numbers is a DataError either way: the caller's bug, or not an
    odometry file, not a glitch of the data."""
    ego_pose_numbers(values, where)
    try:
        return checked_ego_pose(values, where), None
    except DataError as exc:
        if invalid_policy(invalid) != "skip":
            raise
        return None, str(exc)


def checked_focal_px(value, where: str) -> float:
    """A focal length in pixels as a float; a DataError naming ``where`` unless it is a finite positive number."""
    try:
        if isinstance(value, _NOT_NUMBERS):
            raise TypeError("not a number")
        f = float(value)
    except (TypeError, ValueError, OverflowError):
        raise DataError(f"{where}: focal_px must be a number of pixels, got {excerpt(value)}") from None
    if not (math.isfinite(f) and f > 0):
        raise DataError(f"{where}: focal_px must be a positive finite number of pixels, got {excerpt(value)}")
    return f


def read_ego_poses(path: Path, invalid: str = "error") -> dict[str, tuple[float, float, float] | None]:
    """Camera poses per frame key from a pairint odometry file, ``{"frames": {key: [x, y, yaw]}}``
    (:data:`EGO_POSE_DOC`): the demo's ``odometry/<scene>.json`` (keys: frame stems) or ``pairint infer
    odometry=FILE`` (keys: 0-based frame positions). A DataError naming the file and the record otherwise; with
    ``invalid="skip"`` a pose that is not finite or out of range is None (unknown), counted in one warning."""
    try:
        raw = json.loads(Path(path).read_text(encoding="utf-8"))["frames"]
        if not isinstance(raw, dict):
            raise TypeError(f"'frames' is {type(raw).__name__}")
    except (OSError, RecursionError, json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: expected an object with 'frames': {{frame: [x, y, yaw]}} "
                        f"({type(exc).__name__}: {excerpt(str(exc), 200)})") from exc
    poses: dict[str, tuple[float, float, float] | None] = {}
    unknown = []
    for k, v in raw.items():
        poses[str(k)], problem = ego_pose_or_unknown(v, f"{path}: frame {excerpt(k, 40)}", invalid)
        if problem is not None:
            unknown.append(problem)
    if unknown:
        log.warning("%s: %d ego poses not finite or out of range, taken as unknown (first: %s)", path, len(unknown),
                    unknown[0])
    return poses


def checked_box(values, where: str) -> tuple[float, float, float, float]:
    """Return (x, y, w, h) as floats or raise DataError naming ``where`` (file and record). Booleans are not
    numbers here (JSON ``[true, true, true, true]`` is not the box (1, 1, 1, 1)), nor are strings (readers of
    text formats convert their tokens first)."""
    try:
        if isinstance(values, (str, bytes)):
            raise TypeError("not numbers")
        x, y, w, h = values
        for v in (x, y, w, h):
            if isinstance(v, _NOT_NUMBERS):
                raise TypeError("not numbers")
        x, y, w, h = float(x), float(y), float(w), float(h)
    except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: a JSON integer beyond a float
        raise DataError(f"{where}: box must be 4 numbers x, y, w, h, got {excerpt(values)}") from exc
    if not all(math.isfinite(v) for v in (x, y, w, h)):
        raise DataError(f"{where}: box has a non-finite coordinate: {excerpt(values)}")
    if w <= 0 or h <= 0:
        raise DataError(f"{where}: box has zero or negative size (w={w:g}, h={h:g})")
    return x, y, w, h


def pair_key(a: int, b: int) -> tuple[int, int]:
    if a == b:
        raise ValueError(f"a pair needs two different persons, got track id {a} twice")
    return (a, b) if a < b else (b, a)


# ------------------------------------------------------------------------------------------ input contracts
# Every reader's scenes pass through :func:`validate_scene` (pairint.data.readers.register does it), and the
# per-frame part :func:`check_frame` is usable on its own (e.g. on boxes handed to the pipeline frame by
# frame). ``invalid`` is ``data.invalid``: "error" (default) raises a DataError naming the file and record;
# "skip" drops the bad person (or frame), counts it by reason and logs one warning per reason.

EXCERPT_CHARS = 80  # at most this much of an offending record is quoted in an error message
INVALID_POLICIES = ("error", "skip")
BOX_MARGIN = 1.0  # default data.box_margin: boxes must lie in the frame grown by this many frame sizes per side
# Frame times are seconds; beyond this (about 300 years; Unix epoch seconds are 1.7e9) doubles cannot tell
# frames a few ms apart: 1.7e18 is an epoch timestamp in nanoseconds, where 1.7e18 + 0.1 == 1.7e18.
MAX_TIME_S = 1e10

_short = reprlib.Repr()
_short.maxlevel, _short.maxlist, _short.maxtuple, _short.maxdict = 3, 6, 6, 6
_short.maxstring = _short.maxother = _short.maxlong = EXCERPT_CHARS


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """A short quotable form of a record: ``repr`` cut to ``limit`` characters (with "..." when cut), so an
    error about a 200 MB line or a huge JSON value quotes 80 characters of it, not all of it."""
    if isinstance(value, (bytes, bytearray)):
        text = repr(bytes(value[: limit + 1]))
    elif isinstance(value, str):
        text = repr(value[: limit + 1])
    else:
        text = _short.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def invalid_policy(value, where: str = "data.invalid") -> str:
    policy = "error" if value is None else str(value)
    if policy not in INVALID_POLICIES:
        raise DataError(f"{where}={excerpt(value)}: expected one of {list(INVALID_POLICIES)}")
    return policy


def _sink(invalid: str, skips):
    if invalid == "skip" and skips is None:
        raise ValueError("invalid='skip' needs a skips counter (an object with add(reason, record))")
    return skips


def check_frame(boxes, track_ids, time: float, width: float, height: float, where: str, *,
                prev_time: float | None = None, box_margin: float = BOX_MARGIN, invalid: str = "error",
                skips=None, margin_key: str = "data.box_margin") -> np.ndarray | None:
    """Check one frame's (N, 4) x, y, w, h boxes, N track ids and time (seconds).

    Frame-level rules: width and height positive and finite, time finite and, when ``prev_time`` is given,
    after it. Box rules: 4 finite numbers, w > 0 and h > 0, inside the frame grown by ``box_margin`` frame
    sizes on every side; track ids unique in the frame (a repeated id's later boxes are the bad ones).

    Returns a boolean keep-mask over the N boxes; None when the frame itself is bad under ``invalid="skip"``
    (drop the whole frame). With ``invalid="error"`` the first problem raises a DataError naming ``where``,
    the box row and its id; with "skip" each problem is counted in ``skips`` (``add(reason, record)``).
    """
    invalid = invalid_policy(invalid)
    sink = _sink(invalid, skips)

    def frame_problem(reason: str, detail: str) -> None:
        refuse(invalid, sink, where, reason, detail)

    try:
        w_img, h_img, t = float(width), float(height), float(time)
    except (TypeError, ValueError):
        frame_problem("frames with a bad size or time", f"size {excerpt(width)}x{excerpt(height)} or time "
                      f"{excerpt(time)} is not a number")
        return None
    if not (math.isfinite(w_img) and math.isfinite(h_img) and w_img > 0 and h_img > 0):
        frame_problem("frames with a bad size or time", f"frame size {w_img:g}x{h_img:g} is not positive and finite")
        return None
    if not math.isfinite(t):
        frame_problem("frames with a bad size or time", f"frame time {t!r} is not finite")
        return None
    if abs(t) > MAX_TIME_S:
        frame_problem("frames with a bad size or time",
                      f"frame time {t:g} s is beyond {MAX_TIME_S:g} s: times are seconds (an epoch timestamp in "
                      "nanoseconds? divide it by 1e9)")
        return None
    if prev_time is not None and not t > prev_time:
        frame_problem("frames whose time does not increase",
                      f"frame time {t:g} s is not after the previous frame's {prev_time:g} s (times must increase; "
                      "a new scene starts after a reset)")
        return None

    try:
        arr = np.asarray(boxes, dtype=np.float64).reshape(-1, 4) if len(boxes) else np.zeros((0, 4))
        ids = np.asarray(track_ids).reshape(-1)
    except (TypeError, ValueError):
        frame_problem("frames with malformed boxes", f"boxes must be an (N, 4) array of numbers, got {excerpt(boxes)}")
        return None
    if len(ids) != len(arr) or not (len(ids) == 0 or np.issubdtype(ids.dtype, np.integer)):
        frame_problem("frames with malformed boxes",
                      f"{len(arr)} boxes need as many integer track ids, got {excerpt(track_ids)}")
        return None

    x, y, w, h = arr.T
    m = float(box_margin)
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(arr).all(axis=1)
        positive = finite & (w > 0) & (h > 0)
        inside = positive & (x >= -m * w_img) & (y >= -m * h_img) & (x + w <= (1 + m) * w_img) \
            & (y + h <= (1 + m) * h_img)
    seen: set[int] = set()
    keep = np.ones(len(arr), dtype=bool)
    for i in range(len(arr)):
        tid = int(ids[i])
        record = f"{where} box {i} (id {tid})"
        if not finite[i]:
            reason, detail = "persons with a bad box", f"box has a non-finite coordinate: {excerpt(tuple(arr[i]))}"
        elif not positive[i]:
            reason, detail = "persons with a bad box", f"box has zero or negative size (w={w[i]:g}, h={h[i]:g})"
        elif not inside[i]:
            reason = "persons with a box far outside the frame"
            detail = (f"box (x={x[i]:g}, y={y[i]:g}, w={w[i]:g}, h={h[i]:g}) is not inside the "
                      f"{w_img:g}x{h_img:g} frame grown by {margin_key}={m:g} frame sizes per side")
        elif tid in seen:
            reason, detail = "persons whose track id repeats in the frame", f"track id {tid} appears twice in the frame"
        else:
            seen.add(tid)
            continue
        refuse(invalid, sink, record, reason, detail)
        keep[i] = False
    return keep


def refuse(invalid: str, sink, record: str, reason: str, detail: str) -> None:
    """One bad record: a DataError naming it under ``invalid="error"``, else counted in ``sink`` by reason."""
    if invalid == "error":
        raise DataError(f"{record}: {detail}")
    sink.add(reason, f"{record}: {detail}")


def validate_scene(scene: Scene, *, invalid: str = "error", box_margin: float = BOX_MARGIN, skips=None) -> Scene:
    """Check a whole scene against the format (see :func:`check_frame`; frames sorted by index, times
    increasing, pairs and groups naming persons of their frame) and return it; under ``invalid="skip"`` bad
    persons (with their pairs) and bad frames are left out and counted in ``skips``.

    A scene without frames, or without a single person box, is always an error naming the source file:
    an empty result is never a success.
    """
    invalid = invalid_policy(invalid)
    sink = _sink(invalid, skips)
    where = str(scene.source) if scene.source is not None else f"scene {scene.name}"
    kept_frames: list[Frame] = []
    prev_index, prev_time = None, None
    for frame in scene.frames:
        fwhere = f"{where}: frame {frame.index}"
        if prev_index is not None and not frame.index > prev_index:
            if invalid == "error":
                raise DataError(f"{fwhere}: frame indices must increase (after frame {prev_index})")
            sink.add("frames out of order or repeated", fwhere)
            continue
        if any(p.box is None for p in frame.persons):
            keep = check_ground_frame(frame, fwhere, prev_time, invalid, sink)
        else:
            keep = check_frame(frame.boxes(), frame.track_ids(), frame.time, frame.width, frame.height, fwhere,
                               prev_time=prev_time, box_margin=box_margin, invalid=invalid, skips=sink)
        if keep is None:
            continue
        if frame.ego_pose is not None:  # a reader's odometry, whatever its source format
            frame.ego_pose = checked_ego_pose(frame.ego_pose, fwhere)
        if frame.focal_px is not None:
            frame.focal_px = checked_focal_px(frame.focal_px, fwhere)
        if not keep.all():
            frame.persons = [p for p, k in zip(frame.persons, keep) if k]
            ids = {p.track_id for p in frame.persons}
            frame.interactions = {k: v for k, v in frame.interactions.items() if k[0] in ids and k[1] in ids}
            if frame.groups is not None:
                frame.groups = {t: g for t, g in frame.groups.items() if t in ids}
        ids = {p.track_id for p in frame.persons}
        for a, b in frame.interactions:
            if not (a < b and a in ids and b in ids):
                raise DataError(f"{fwhere}: pair ({a}, {b}) does not name two persons of the frame")
        for track in frame.groups or {}:
            if track not in ids:
                raise DataError(f"{fwhere}: groups name track {track}, not a person of the frame")
        kept_frames.append(frame)
        prev_index, prev_time = frame.index, frame.time
    scene.frames = kept_frames
    if not kept_frames:
        raise DataError(f"{where}: no frames (scene {scene.name}): the file holds no usable frame of boxes")
    if not any(f.persons for f in kept_frames):
        raise DataError(f"{where}: no person boxes in {len(kept_frames)} frames (scene {scene.name})")
    return scene


MAX_GROUND_M = 1e4  # a ground position farther than 10 km from the origin is a unit or parsing error


def check_ground_frame(frame: Frame, where: str, prev_time: float | None, invalid: str, sink) -> np.ndarray | None:
    """:func:`check_frame` for a frame of box-less persons (ETH/UCY): every person has a finite ground
    position (and velocity, where given) within MAX_GROUND_M, unique track ids, a finite increasing time."""
    def problem(reason: str, detail: str) -> None:
        refuse(invalid, sink, where, reason, detail)

    t = float(frame.time)
    if not math.isfinite(t) or (prev_time is not None and not t > prev_time):
        problem("frames whose time does not increase", f"frame time {t!r} is not finite or not after {prev_time!r}")
        return None
    keep = np.ones(len(frame.persons), dtype=bool)
    seen: set[int] = set()
    for i, p in enumerate(frame.persons):
        values = [*(p.ground or ()), *(p.ground_velocity or ())]
        if p.box is not None or p.ground is None:
            reason, detail = "persons without a ground position", "a frame mixes box and box-less persons"
        elif not all(math.isfinite(v) and abs(v) < MAX_GROUND_M for v in values):
            reason, detail = "persons with a bad ground position", f"ground position {excerpt(values)} is not finite and sane"
        elif p.track_id in seen:
            reason, detail = "persons whose track id repeats in the frame", f"track id {p.track_id} appears twice"
        else:
            seen.add(p.track_id)
            continue
        refuse(invalid, sink, f"{where} person {i} (id {p.track_id})", reason, detail)
        keep[i] = False
    return keep
