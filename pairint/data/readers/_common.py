"""Small pieces the readers share: counted skips, box checks, numbered image folders."""

from __future__ import annotations

import logging
import math
import re
from collections import Counter
from pathlib import Path

from omegaconf import DictConfig

from pairint.data.schema import INTERACTION_TYPES, NO_TYPE, DataError, checked_box

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


class Skips:
    """Records a reader leaves out on purpose, counted by reason; :meth:`log` writes one warning per reason
    (with the count and the first record) instead of one line per record."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.counts: Counter[str] = Counter()
        self.first: dict[str, str] = {}

    def add(self, reason: str, record: str) -> None:
        self.counts[reason] += 1
        self.first.setdefault(reason, record)

    def log(self, logger: logging.Logger) -> None:
        for reason, n in sorted(self.counts.items()):
            logger.warning("%s: skipped %d %s (first: %s)", self.where, n, reason, self.first[reason])


def person_box(values, where: str, skips: Skips, skip_bad: bool) -> tuple[float, float, float, float] | None:
    """The checked (x, y, w, h) box; a bad box raises DataError, or with ``skip_bad`` is a counted skip (None)."""
    try:
        return checked_box(values, where)
    except DataError as exc:
        if not skip_bad:
            raise
        skips.add("persons with a bad box", str(exc))
        return None


def integer(token: str, what: str, where: str) -> int:
    """A whole number from a text column ("3" and "3.0" alike), or a DataError naming the column."""
    try:
        value = float(token)
    except ValueError:
        raise DataError(f"{where}: {what} {token.strip()!r} is not a number") from None
    if not math.isfinite(value) or value != int(value):
        raise DataError(f"{where}: {what} {token.strip()!r} is not an integer")
    return int(value)


def type_index(name, where: str) -> int:
    """Index into INTERACTION_TYPES of a configured type name; null -> NO_TYPE."""
    if name is None:
        return NO_TYPE
    if name not in INTERACTION_TYPES:
        raise DataError(f"{where}: type {name!r} is not one of {list(INTERACTION_TYPES)} (or null for no type)")
    return INTERACTION_TYPES.index(name)


def scene_pattern_path(root: Path, pattern: str, scene: str) -> Path:
    return Path(root) / str(pattern).format(scene=scene)


def scenes_matching(root: Path, pattern: str) -> list[str]:
    """Scene names ``s`` for which ``root / pattern.format(scene=s)`` exists (pattern holds one ``{scene}``)."""
    pattern = str(pattern)
    if pattern.count("{scene}") != 1:
        raise DataError(f"file pattern {pattern!r} must contain {{scene}} exactly once")
    prefix, suffix = pattern.split("{scene}")
    root = Path(root)
    names = []
    for p in root.glob(prefix + "*" + suffix):
        rel = p.relative_to(root).as_posix()
        name = rel[len(prefix) : len(rel) - len(suffix)]
        if name and "/" not in name:
            names.append(name)
    return sorted(names)


def _number_in_stem(p: Path) -> tuple[int, str]:
    nums = re.findall(r"\d+", p.stem)
    return (int(nums[-1]) if nums else -1, p.name)


def numbered_images(folder: Path) -> list[Path]:
    """Image files of a folder in frame order: by the last number in the file name (so frame9 < frame10)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: frames folder does not exist")
    files = [p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()]
    return sorted(files, key=_number_in_stem)


def flag(cfg: DictConfig, key: str) -> bool:
    """A boolean option; absent means off (the strict behaviour)."""
    return bool(cfg.get(key, False))


def frame_step(cfg: DictConfig, where: str) -> int:
    step = cfg.get("frame_step", 1)
    if not isinstance(step, int) or isinstance(step, bool) or step < 1:
        raise DataError(f"{where}: data.frame_step must be a positive integer, got {step!r}")
    return step


def positive_fps(value, where: str) -> float:
    """An fps value as a positive finite float (checked here so frame times never divide by zero)."""
    try:
        fps = float(value)
    except (TypeError, ValueError):
        raise DataError(f"{where}: data.fps must be a positive number, got {value!r}") from None
    if not (fps > 0 and fps != float("inf")):
        raise DataError(f"{where}: data.fps must be a positive number, got {value!r}")
    return fps


def configured_fps(cfg: DictConfig, where: str) -> float:
    return positive_fps(cfg.get("fps"), where)
