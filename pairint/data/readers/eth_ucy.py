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

Time blocks (``data.time_blocks=N``, null or 1: off): the T-DANTE / DANTE split. Each scene's frames with at
least two persons, in time order, are cut into N contiguous blocks of equal frame counts (the last takes the
remainder; the same cut as ``scripts/eth_ucy_groups.py``'s ``time_folds``), and each block is a scene of its
own named ``SCENE/blockK`` (K = 0 .. N-1); frames with fewer than two persons (no pair) are left out. Split
lists then name blocks (``data.splits.train=[seq_eth/block0,...]``); a plain scene name still reads the whole
scene.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from omegaconf import DictConfig

from pairint.data.readers import register
from pairint.data.readers._common import Skips, configured_fps, frame_step, integer, skip_invalid, text_lines, type_index
from pairint.data.schema import DataError, Frame, Person, Scene, excerpt
from pairint.data.grouping import connected_groups

log = logging.getLogger(__name__)

OBSMAT = "obsmat.txt"
GROUPS = "groups.txt"
OBSMAT_COLUMNS = 8  # frame, id, pos_x, pos_z, pos_y, v_x, v_z, v_y


BLOCK = "/block"


def time_blocks(cfg: DictConfig) -> int:
    n = cfg.get("time_blocks")
    if n is None:
        return 1
    try:
        n = int(n)
    except (TypeError, ValueError):
        raise DataError(f"eth_ucy: data.time_blocks must be a whole number >= 1 or null, got {n!r}") from None
    if n < 1:
        raise DataError(f"eth_ucy: data.time_blocks must be a whole number >= 1 or null, got {n}")
    return n


def scene_names(root: Path, cfg: DictConfig) -> list[str]:
    root = Path(root)
    names = sorted(p.parent.name for p in root.glob(f"*/{OBSMAT}"))
    n = time_blocks(cfg)
    return names if n == 1 else [f"{name}{BLOCK}{k}" for name in names for k in range(n)]


def read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]:
    whole: dict[str, Scene] = {}  # each scene read once however many of its blocks are asked for
    out = []
    for name in map(str, names):
        base, sep, block = name.partition(BLOCK)
        if base not in whole:
            whole[base] = read_scene(Path(root), base, cfg)
        out.append(split_time_blocks(whole[base], time_blocks(cfg), name, block) if sep else whole[base])
    return out


def split_time_blocks(scene: Scene, n: int, name: str, block: str) -> Scene:
    """Block ``block`` of ``scene`` cut into ``n`` contiguous time blocks (see the module doc)."""
    if n < 2:
        raise DataError(f"eth_ucy: scene {name} names a time block but data.time_blocks is {n} (set it >= 2)")
    if not block.isdigit() or int(block) >= n:
        raise DataError(f"eth_ucy: scene {name}: no such time block (data.time_blocks={n}: block0 .. block{n - 1})")
    usable = [f for f in scene.frames if len(f.persons) >= 2]
    if len(usable) < n:
        raise DataError(f"eth_ucy: scene {scene.name} has {len(usable)} frames with two or more persons, "
                        f"fewer than data.time_blocks={n}")
    return Scene(name=name, frames=usable[time_block_slices(len(usable), n)[int(block)]], fps=scene.fps,
                 source=scene.source)


def time_block_slices(count: int, n: int) -> list[slice]:
    """``n`` contiguous blocks of ``count`` items in order, of equal size but the last (it takes the rest)."""
    size = count // n
    return [slice(k * size, (k + 1) * size if k < n - 1 else count) for k in range(n)]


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


def read_obsmat(path: Path, skips: Skips | None = None) -> dict[int, dict[int, Person]]:
    """frame number -> track id -> Person (ground position and velocity, no box). With ``skips``
    (``data.invalid=skip``) a non-finite row or a pedestrian listed twice in a frame is counted and left out."""
    if not path.is_file():
        raise DataError(f"eth_ucy: {path} does not exist")
    frames: dict[int, dict[int, Person]] = {}
    for lineno, line in text_lines(path, "pedestrian-position (obsmat.txt)"):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{lineno}"
        tokens = line.split()
        if len(tokens) != OBSMAT_COLUMNS:
            raise DataError(f"{where}: expected {OBSMAT_COLUMNS} columns frame id pos_x pos_z pos_y v_x v_z v_y, "
                            f"got {len(tokens)}: {excerpt(line.strip())}")
        frame = integer(tokens[0], "frame number", where)
        track = integer(tokens[1], "pedestrian id", where)
        try:
            _, _, px, _, py, vx, _, vy = (float(t) for t in tokens)
        except ValueError:
            raise DataError(f"{where}: positions and velocities must be numbers, got {excerpt(line.strip())}") from None
        if not all(math.isfinite(v) for v in (px, py, vx, vy)):
            if skips is not None:
                skips.add("rows with a non-finite position or velocity", where)
                continue
            raise DataError(f"{where}: non-finite position or velocity: {excerpt(line.strip())}")
        persons = frames.setdefault(frame, {})
        if track in persons:
            if skips is not None:
                skips.add("pedestrians listed twice in a frame (the first row kept)", where)
                continue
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
    for lineno, line in text_lines(path, "group-list (groups.txt)"):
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
    rows = read_obsmat(folder / OBSMAT, skips if skip_invalid(cfg) else None)
    known = {t for persons in rows.values() for t in persons}
    groups = read_groups(folder / GROUPS, known, skips)
    pair_type = type_index(cfg.get("group_type"), "eth_ucy: data.group_type")
    positive = {(a, b) for g in groups for a in g for b in g if a < b}
    rate = frame_numbers_per_second(cfg, name)
    frames = []
    for n in sorted(rows)[:: frame_step(cfg, f"eth_ucy: scene {name}")]:
        persons = [rows[n][t] for t in sorted(rows[n])]
        ids = [p.track_id for p in persons]
        present = set(ids)
        pairs = {(a, b): pair_type for (a, b) in positive if a in present and b in present}
        components = connected_groups(ids, pairs)
        frame_groups = {t: gid for gid, comp in enumerate(c for c in components if len(c) >= 2) for t in comp}
        frames.append(Frame(index=n, time=n / rate, width=0, height=0, persons=persons, interactions=pairs,
                            groups=frame_groups, labelled=True))
    skips.log(log)
    return Scene(name=name, frames=frames, fps=configured_fps(cfg, f"eth_ucy: scene {name}"), source=folder / OBSMAT)


def source_files(root: Path, names: list[str], cfg: DictConfig) -> list[Path]:
    """The positions and groups of each scene (a time block's: its whole scene's), each file once."""
    folders = dict.fromkeys(Path(root) / str(name).partition(BLOCK)[0] for name in names)
    return [folder / f for folder in folders for f in (OBSMAT, GROUPS)]


register("eth_ucy", read_scenes, scene_names, source_files,
         looks_for=lambda cfg: f"one folder per scene holding {OBSMAT}")
