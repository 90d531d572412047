"""Counts per split of a configured dataset: scenes, frames, persons, pairs, positives by type."""

from __future__ import annotations

from omegaconf import DictConfig

from pairint.data.readers import load_scenes
from pairint.data.schema import INTERACTION_TYPES, NO_TYPE, Scene

COLUMNS = ("scenes", "frames", "labelled_frames", "persons", "pairs", "positive", *INTERACTION_TYPES, "untyped")


def scene_stats(scenes: list[Scene]) -> dict[str, int]:
    """Counts over scenes; ``pairs`` is every unordered pair of persons of every frame (labelled or not)."""
    out = dict.fromkeys(COLUMNS, 0)
    out["scenes"] = len(scenes)
    for scene in scenes:
        for frame in scene.frames:
            n = len(frame.persons)
            out["frames"] += 1
            out["labelled_frames"] += int(frame.labelled)
            out["persons"] += n
            out["pairs"] += n * (n - 1) // 2
            out["positive"] += len(frame.interactions)
            for kind in frame.interactions.values():
                out["untyped" if kind == NO_TYPE else INTERACTION_TYPES[kind]] += 1
    return out


def dataset_stats(data_cfg: DictConfig, splits: list[str] | None = None) -> dict[str, dict[str, int]]:
    """``{split: counts}`` for the given splits; None or empty: every split in conf, or ``all`` when conf has
    none (pets2009, mot)."""
    if not splits:
        splits = [str(s) for s in (data_cfg.get("splits") or {})] or ["all"]
    return {split: scene_stats(load_scenes(data_cfg, split)) for split in splits}


def format_stats(stats: dict[str, dict[str, int]]) -> str:
    """A plain table: one row per split, numbers right-aligned."""
    header = ["split", *COLUMNS]
    rows = [[split, *(str(counts.get(c, 0)) for c in COLUMNS)] for split, counts in stats.items()]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: list[str]) -> str:
        first = cells[0].ljust(widths[0])
        return "  ".join([first, *(c.rjust(w) for c, w in zip(cells[1:], widths[1:]))])

    return "\n".join([line(header), *(line(r) for r in rows)])
