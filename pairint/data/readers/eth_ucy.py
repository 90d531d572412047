"""ETH / UCY pedestrian trajectories in metres with scene-level group labels (no boxes, no frames).

One folder per scene under root (``seq_eth``, ``seq_hotel``, ``students03``, ``zara01``, ``zara02``) with

* ``obsmat.txt``: one row per person and annotated frame, ``frame_number pedestrian_id pos_x pos_z pos_y
  v_x v_z v_y`` (whitespace separated; positions in metres on the ground plane, velocities in m/s;
  ``pos_z`` / ``v_z`` are unused);
* ``groups.txt``: one group per line, the space-separated pedestrian ids of people who walk together;
* ``H.txt``: image -> ground homography (not read: there are no images).

The persons get ``box=None``, ``ground=(pos_x, pos_y)`` and ``ground_velocity=(v_x, v_y)``: these scenes
serve ground-position Stage 1 only (``Frame.boxes()`` refuses them). Frames have ``width = height = 0``.

Labels: groups are per scene, so two members of a listed group are a positive pair in every frame where
both are present (type ``data.group_type``, null: untyped), every other co-present pair a negative. A
person listed in two groups (seq_eth, students03 do this) links the two groups: positives are the union of
the within-group pairs, and ``Frame.groups`` numbers the connected components of those pairs among the
persons present. A one-member group gives no pair; an id repeated within one line counts once; a group id
that never appears in obsmat is a counted, logged skip. ``Frame.index`` is the frame number as written;
``time = frame_number / data.frame_numbers_per_second`` (the frame numbers count video frames: 15 per
second for seq_eth, 25 for the others), so gaps in the annotation stay gaps in time.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from omegaconf import DictConfig

from pairint.data.readers import register
from pairint.data.readers._common import Skips, configured_fps, integer, type_index
from pairint.data.schema import DataError, Frame, Person, Scene
from pairint.data.grouping import connected_groups

log = logging.getLogger(__name__)

OBSMAT = "obsmat.txt"
GROUPS = "groups.txt"
OBSMAT_COLUMNS = 8  # frame, id, pos_x, pos_z, pos_y, v_x, v_z, v_y


def scene_names(root: Path, cfg: DictConfig) -> list[str]:
    root = Path(root)
    return sorted(p.parent.name for p in root.glob(f"*/{OBSMAT}"))


def read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]:
    return [read_scene(Path(root), str(name), cfg) for name in names]


def frame_numbers_per_second(cfg: DictConfig, name: str) -> float:
    """Video frames per second that obsmat's frame numbers count, for scene ``name`` (else ``default``)."""
    table = cfg.get("frame_numbers_per_second") or {}
    value = table.get(name, table.get("default"))
    where = f"eth_ucy: scene {name}: data.frame_numbers_per_second"
    try:
        rate = float(value)
    except (TypeError, ValueError):
        raise DataError(f"{where} must be a positive number (per scene or 'default'), got {value!r}") from None
    if not (rate > 0 and math.isfinite(rate)):
        raise DataError(f"{where} must be a positive number, got {value!r}")
    return rate


def read_obsmat(path: Path) -> dict[int, dict[int, Person]]:
    """frame number -> track id -> Person (ground position and velocity, no box)."""
    if not path.is_file():
        raise DataError(f"eth_ucy: {path} does not exist")
    frames: dict[int, dict[int, Person]] = {}
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{lineno}"
        tokens = line.split()
        if len(tokens) != OBSMAT_COLUMNS:
            raise DataError(f"{where}: expected {OBSMAT_COLUMNS} columns frame id pos_x pos_z pos_y v_x v_z v_y, "
                            f"got {len(tokens)}: {line.strip()!r}")
        frame = integer(tokens[0], "frame number", where)
        track = integer(tokens[1], "pedestrian id", where)
        try:
            _, _, px, _, py, vx, _, vy = (float(t) for t in tokens)
        except ValueError:
            raise DataError(f"{where}: positions and velocities must be numbers, got {line.strip()!r}") from None
        if not all(math.isfinite(v) for v in (px, py, vx, vy)):
            raise DataError(f"{where}: non-finite position or velocity: {line.strip()!r}")
        persons = frames.setdefault(frame, {})
        if track in persons:
            raise DataError(f"{where}: pedestrian {track} appears twice in frame {frame}")
        persons[track] = Person(track_id=track, box=None, ground=(px, py), ground_velocity=(vx, vy))
    if not frames:
        raise DataError(f"eth_ucy: {path} holds no observations")
    return frames


def read_groups(path: Path, known_ids: set[int], skips: Skips) -> list[set[int]]:
    """The groups of ``groups.txt`` as id sets (one-member lines and unknown ids are counted skips)."""
    if not path.is_file():
        raise DataError(f"eth_ucy: {path} does not exist (a scene without groups needs an empty groups.txt)")
    groups = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}:{lineno}"
        ids = [integer(t, "pedestrian id", where) for t in line.split()]
        members = set(ids)
        if len(members) < len(ids):
            skips.add("repeated ids within one group (counted once)", where)
        unknown = members - known_ids
        if unknown:
            skips.add("group members never seen in obsmat.txt", f"{where}: {sorted(unknown)}")
            members -= unknown
        if len(members) < 2:
            skips.add("groups of fewer than two known members (no pair)", where)
            continue
        groups.append(members)
    return groups


def read_scene(root: Path, name: str, cfg: DictConfig) -> Scene:
    folder = root / name
    if not folder.is_dir():
        raise DataError(f"eth_ucy: scene folder {folder} does not exist")
    skips = Skips(str(folder))
    rows = read_obsmat(folder / OBSMAT)
    known = {t for persons in rows.values() for t in persons}
    groups = read_groups(folder / GROUPS, known, skips)
    pair_type = type_index(cfg.get("group_type"), "eth_ucy: data.group_type")
    positive = {(a, b) for g in groups for a in g for b in g if a < b}
    rate = frame_numbers_per_second(cfg, name)
    frames = []
    for n in sorted(rows):
        persons = [rows[n][t] for t in sorted(rows[n])]
        ids = [p.track_id for p in persons]
        present = set(ids)
        pairs = {(a, b): pair_type for (a, b) in positive if a in present and b in present}
        components = connected_groups(ids, pairs)
        frame_groups = {t: gid for gid, comp in enumerate(c for c in components if len(c) >= 2) for t in comp}
        frames.append(Frame(index=n, time=n / rate, width=0, height=0, persons=persons, interactions=pairs,
                            groups=frame_groups, labelled=True))
    skips.log(log)
    return Scene(name=name, frames=frames, fps=configured_fps(cfg, f"eth_ucy: scene {name}"))


register("eth_ucy", read_scenes, scene_names)
