"""Collective Activity Dataset frames with the social-CAD group annotations (Ehsanpour et al., ECCV 2020).

Layout: ``<root>/<annotations_dir>/<N>_annotations.txt`` (``N`` the sequence number, e.g. ``30_annotations.txt``;
``01_``/``seq01_`` prefixes are accepted too) and frames ``<root>/`` + ``data.frames`` (``seqNN/frameNNNN.jpg``).
Each row holds 9 whitespace-separated integers::

    frame_id x1 y1 x2 y2 individual_action_id social_activity_id track_id social_group_id

A scene is named by its sequence number as in the conf splits ("30"); "seq30" and "30_annotations.txt" name the
same scene. Two persons of a frame form a positive pair iff they share a social_group_id (except
``data.no_group_id``, which marks persons alone). The pair type is the group's social activity mapped through
``data.activity_types``; the group's activity is the most common social_activity_id among its members in that
frame (ties: the smallest id), so all pairs of one group get the same type.
"""

from __future__ import annotations

import logging
import re
from collections import Counter
from itertools import combinations
from pathlib import Path

from omegaconf import DictConfig

from pairint.data.readers import register
from pairint.data.readers._common import (
    Preamble,
    Skips,
    configured_fps,
    frame_step,
    integer,
    person_box,
    skip_invalid,
    text_lines,
    type_index,
)
from pairint.data.schema import DataError, Frame, Person, Scene, excerpt

log = logging.getLogger(__name__)

_SCENE = re.compile(r"^(?:seq)?(\d+)(?:_annotations(?:\.txt)?)?$", re.IGNORECASE)
_FILE = re.compile(r"^(?:seq)?(\d+)_annotations\.txt$", re.IGNORECASE)
N_COLUMNS = 9


def sequence_number(name) -> int:
    """The CAD sequence number a scene name stands for: 30, "30", "seq30", "30_annotations.txt" -> 30."""
    m = _SCENE.match(str(name).strip())
    if m is None:
        raise DataError(
            f"cad: scene name {name!r} is not a sequence number (expected e.g. 30, seq30, 30_annotations.txt)"
        )
    return int(m.group(1))


def _annotation_files(root: Path, cfg: DictConfig) -> dict[int, Path]:
    folder = Path(root) / cfg.annotations_dir
    if not folder.is_dir():
        raise DataError(f"cad: annotations folder {folder} does not exist (data.annotations_dir={cfg.annotations_dir})")
    files: dict[int, Path] = {}
    for p in sorted(folder.iterdir()):
        m = _FILE.match(p.name)
        if m is None:
            continue
        seq = int(m.group(1))
        if seq in files:
            raise DataError(f"cad: sequence {seq} has two annotation files: {files[seq]} and {p}")
        files[seq] = p
    return files


def scene_names(root: Path, cfg: DictConfig) -> list[str]:
    return [str(seq) for seq in sorted(_annotation_files(root, cfg))]


def read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]:
    root = Path(root)
    files = _annotation_files(root, cfg)
    seqs = [sequence_number(n) for n in names]
    scenes = []
    for seq in seqs:
        if seq not in files:
            raise DataError(
                f"cad: no annotation file for sequence {seq} in {root / cfg.annotations_dir} "
                f"(expected {seq}_annotations.txt)"
            )
        scenes.append(read_scene(root, seq, files[seq], cfg))
    return scenes


def read_scene(root: Path, seq: int, path: Path, cfg: DictConfig) -> Scene:
    fps = configured_fps(cfg, str(path))
    activity_types = {integer(str(k), f"data.activity_types key {k!r}: the social activity id", str(path)):
                      type_index(v, f"data.activity_types[{k}]") for k, v in cfg.activity_types.items()}
    no_group = cfg.get("no_group_id")
    skip_bad = skip_invalid(cfg)
    skips = Skips(str(path))
    preamble = Preamble(path, "social-CAD annotation")

    rows: dict[int, list[tuple[int, tuple, int, int, str]]] = {}  # frame -> (track, box, activity, group, where)
    for lineno, line in text_lines(path, "social-CAD annotation"):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            preamble.skip(lineno)
            continue
        where = f"{path}:{lineno}"
        # a column-name header line: nine names (a comma-separated row is one token, not a header)
        if not preamble.done and len(tokens) == N_COLUMNS and not any(_is_number(t) for t in tokens):
            preamble.skip(lineno)
            continue
        preamble.done = True
        if len(tokens) != N_COLUMNS:
            raise DataError(
                f"{where}: expected {N_COLUMNS} columns (frame_id x1 y1 x2 y2 action activity track group), "
                f"got {len(tokens)}: {excerpt(line.strip())}"
            )
        frame_id = integer(tokens[0], "frame_id", where)
        track = integer(tokens[7], "track_id", where)
        activity = integer(tokens[6], "social_activity_id", where)
        group = integer(tokens[8], "social_group_id", where)
        if activity not in activity_types:
            raise DataError(
                f"{where}: social_activity_id {activity} is not in data.activity_types "
                f"(known: {sorted(activity_types)})"
            )
        where = f"{where} (frame {frame_id}, track {track})"
        try:
            x1, y1, x2, y2 = (float(t) for t in tokens[1:5])
        except ValueError:
            raise DataError(f"{where}: box x1 y1 x2 y2 must be numbers, got {excerpt(tokens[1:5])}") from None
        box = person_box((x1, y1, x2 - x1, y2 - y1), where, skips, skip_bad)
        if box is None:
            continue
        rows.setdefault(frame_id, []).append((track, box, activity, group, where))

    frames = [
        _frame(frame_id, rows[frame_id], seq, root, cfg, fps, activity_types, no_group, skips if skip_bad else None)
        for frame_id in sorted(rows)[:: frame_step(cfg, str(path))]
    ]
    skips.log(log)
    return Scene(name=str(seq), frames=frames, fps=fps, source=path)


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _frame(frame_id, rows, seq, root, cfg, fps, activity_types, no_group, skips) -> Frame:
    persons: dict[int, Person] = {}
    groups: dict[int, int] = {}
    activities: dict[int, list[int]] = {}
    for track, box, activity, group, where in rows:
        if track in persons and skips is not None:
            skips.add("persons whose track id repeats in the frame", f"{where}: track {track} appears twice")
            continue
        if track in persons:
            raise DataError(f"{where}: track {track} appears twice in frame {frame_id}")
        persons[track] = Person(track_id=track, box=box)
        if no_group is not None and group == no_group:
            continue
        groups[track] = group
        activities.setdefault(group, []).append(activity)

    members: dict[int, list[int]] = {}
    for track in sorted(groups):
        members.setdefault(groups[track], []).append(track)
    interactions = {}
    for group, tracks in members.items():
        counts = Counter(activities[group])
        best = max(counts.values())
        activity = min(a for a, c in counts.items() if c == best)
        for a, b in combinations(tracks, 2):  # tracks are sorted, so a < b
            interactions[(a, b)] = activity_types[activity]

    return Frame(
        index=frame_id,
        time=frame_id / fps,
        width=int(cfg.image_width),
        height=int(cfg.image_height),
        panoramic=bool(cfg.panoramic),
        image_path=Path(root) / str(cfg.frames).format(seq=seq, frame=frame_id),
        persons=[persons[k] for k in sorted(persons)],
        interactions=dict(sorted(interactions.items())),
        groups=groups,
        labelled=True,
    )


def source_files(root: Path, names: list[str], cfg: DictConfig) -> list[Path]:
    """Each sequence's annotation file (the expected name where it or its folder is missing)."""
    folder = Path(root) / cfg.annotations_dir
    found = _annotation_files(root, cfg) if folder.is_dir() else {}
    seqs = [sequence_number(n) for n in names]
    return [found.get(seq, folder / f"{seq}_annotations.txt") for seq in seqs]


def scene_key(name: str) -> str:
    """The sequence a split's scene name stands for ("30" and "seq30" are one); a name that is none is said
    when the scene is read."""
    try:
        return str(sequence_number(name))
    except DataError:
        return str(name)


register("social_cad", read_scenes, scene_names, source_files, scene_key=scene_key,
         looks_for=lambda cfg: f"annotation files {cfg.annotations_dir}/[seq]NN_annotations.txt")
