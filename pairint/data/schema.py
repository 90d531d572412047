"""The one in-memory format every reader produces and everything downstream consumes.

A :class:`Scene` is a sequence of :class:`Frame` objects; a frame holds the :class:`Person` boxes seen in it
and, when the source is labelled, which pairs interact and how.  Nothing downstream of a reader knows
which dataset a scene came from: camera size, panorama flag and timing all live on the frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# Interaction types pairint classifies, in class-index order.
INTERACTION_TYPES: tuple[str, ...] = ("walking", "standing", "sitting")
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
    """A sequence of frames from one camera. ``video_path`` is set when frames come from a video file."""

    name: str
    frames: list[Frame]
    fps: float
    video_path: Path | None = None

    def __post_init__(self) -> None:
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise DataError(f"scene {self.name}: fps must be positive, got {self.fps}")

    @property
    def n_persons(self) -> int:
        return sum(len(f.persons) for f in self.frames)


def checked_box(values, where: str) -> tuple[float, float, float, float]:
    """Return (x, y, w, h) as floats or raise DataError naming ``where`` (file and record)."""
    try:
        x, y, w, h = (float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{where}: box must be 4 numbers x, y, w, h, got {values!r}") from exc
    if not all(math.isfinite(v) for v in (x, y, w, h)):
        raise DataError(f"{where}: box has a non-finite coordinate: {values!r}")
    if w <= 0 or h <= 0:
        raise DataError(f"{where}: box has zero or negative size (w={w:g}, h={h:g})")
    return x, y, w, h


def pair_key(a: int, b: int) -> tuple[int, int]:
    if a == b:
        raise ValueError(f"a pair needs two different persons, got track id {a} twice")
    return (a, b) if a < b else (b, a)
