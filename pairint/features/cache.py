"""Cached pair tables under ``data/cache/``: built once per (dataset, split, feature config), written
atomically, reused on rerun, rebuilt when the config or the feature code changes. Extraction can be split
across workers with ``cache.shard=I/N`` (each worker builds every N-th scene); shards are merged on load."""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pairint.data.schema import Scene
from pairint.io import atomic_write, remove_stale_temp_files, safe_name

log = logging.getLogger(__name__)
CACHE_VERSION = 5  # bump when a feature definition changes outside the modules below
# The source of the modules that compute each kind of table is part of its key, so that editing feature
# code rebuilds the cache instead of silently serving features of the old code.
FEATURE_MODULES = {
    "stage1": ("pairint.data.pairs", "pairint.features.geometry", "pairint.features.motion",
               "pairint.features.pair_features"),
    "stage2": ("pairint.data.pairs", "pairint.features.geometry", "pairint.features.motion",
               "pairint.features.pair_features", "pairint.features.flow"),
    "appearance": ("pairint.features.appearance",),
}


@dataclass
class PairTable:
    """One row per person pair of a frame. ``x`` holds the features; ``extras`` any further per-row arrays
    (e.g. appearance features of person A and B)."""

    x: np.ndarray
    interacting: np.ndarray
    type: np.ndarray
    scene: np.ndarray
    frame: np.ndarray
    track_a: np.ndarray
    track_b: np.ndarray
    feature_names: list[str]
    scene_names: list[str]
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    # per-person arrays (e.g. appearance features) that rows point into with extras "pa" / "pb"
    persons: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.interacting)

    def subset(self, mask: np.ndarray) -> PairTable:
        return PairTable(
            self.x[mask], self.interacting[mask], self.type[mask], self.scene[mask], self.frame[mask],
            self.track_a[mask], self.track_b[mask], list(self.feature_names), list(self.scene_names),
            {k: v[mask] for k, v in self.extras.items()}, self.persons,
        )

    def frame_keys(self) -> np.ndarray:
        """One int per row identifying its (scene, frame)."""
        return self.scene.astype(np.int64) * (1 << 40) + self.frame.astype(np.int64)

    def save(self, path: Path) -> None:
        meta = json.dumps({"feature_names": self.feature_names, "scene_names": self.scene_names})
        arrays = dict(x=self.x, interacting=self.interacting, type=self.type, scene=self.scene,
                      frame=self.frame, track_a=self.track_a, track_b=self.track_b, meta=np.array(meta))
        arrays.update({f"extra__{k}": v for k, v in self.extras.items()})
        arrays.update({f"persons__{k}": v for k, v in self.persons.items()})
        atomic_write(path, lambda p: np.savez(p, **arrays))

    @classmethod
    def load(cls, path: Path) -> PairTable:
        try:
            z = np.load(path, allow_pickle=False)
            meta = json.loads(str(z["meta"]))
            extras = {k[len("extra__"):]: z[k] for k in z.files if k.startswith("extra__")}
            persons = {k[len("persons__"):]: z[k] for k in z.files if k.startswith("persons__")}
            return cls(z["x"], z["interacting"], z["type"], z["scene"], z["frame"], z["track_a"], z["track_b"],
                       meta["feature_names"], meta["scene_names"], extras, persons)
        except Exception as exc:  # a truncated or foreign file: name it, never silently use it
            raise ValueError(f"{path}: not a readable pairint cache file ({exc}); delete it to rebuild") from exc

    @classmethod
    def concat(cls, tables: Sequence[PairTable]) -> PairTable:
        """Concatenate tables of disjoint scenes (shards); scene indices are remapped."""
        names: list[str] = []
        parts = []
        for t in tables:
            offset = len(names)
            names.extend(t.scene_names)
            parts.append((t, offset))
        if not parts:
            raise ValueError("no tables to concatenate")
        first = parts[0][0]
        # person indices of later shards move past the persons of earlier ones
        p_off = np.cumsum([0] + [len(next(iter(t.persons.values()))) if t.persons else 0 for t, _ in parts])
        def extra(k):
            if k in ("pa", "pb"):
                return np.concatenate([t.extras[k] + p_off[i] for i, (t, _) in enumerate(parts)])
            return np.concatenate([t.extras[k] for t, _ in parts])

        cat = lambda attr: np.concatenate([getattr(t, attr) for t, _ in parts])  # noqa: E731
        return cls(
            np.concatenate([t.x for t, _ in parts]).reshape(-1, first.x.shape[1]),
            cat("interacting"), cat("type"),
            np.concatenate([t.scene + off for t, off in parts]).astype(np.int32),
            cat("frame"), cat("track_a"), cat("track_b"), list(first.feature_names), names,
            {k: extra(k) for k in first.extras},
            {k: np.concatenate([t.persons[k] for t, _ in parts]) for k in first.persons},
        )

    @classmethod
    def from_rows(cls, rows: list[dict], feature_names: list[str], scene_names: list[str], dim: int,
                  persons: dict[str, np.ndarray] | None = None) -> PairTable:
        """Assemble from per-frame row blocks (dicts of equal-length arrays; keys "extra__NAME" are kept with
        their dtype as extras)."""
        def cat(key, dtype, shape=()):
            if not rows:
                return np.zeros((0, *shape), dtype=dtype)
            return np.concatenate([r[key] for r in rows]).astype(dtype)

        extras_keys = [k for k in (rows[0] if rows else {}) if k.startswith("extra__")]
        extras = {}
        for k in extras_keys:
            extras[k[len("extra__"):]] = np.concatenate([r[k] for r in rows])
        return cls(cat("x", np.float32, (dim,)), cat("interacting", np.int64), cat("type", np.int64),
                   cat("scene", np.int32), cat("frame", np.int64), cat("track_a", np.int64),
                   cat("track_b", np.int64), feature_names, scene_names, extras, dict(persons or {}))


def parse_shard(spec) -> tuple[int, int] | None:
    """``"I/N"`` -> (I, N); None -> None."""
    if spec in (None, "", "null"):
        return None
    try:
        i, n = (int(v) for v in str(spec).split("/"))
    except ValueError as exc:
        raise ValueError(f"cache.shard={spec!r}: expected I/N, e.g. 0/4") from exc
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"cache.shard={spec!r}: need 0 <= I < N")
    return i, n


def source_digest(modules: Sequence[str]) -> str:
    """Hash of the source files of ``modules`` (importable names)."""
    import importlib.util

    h = hashlib.sha1()
    for name in modules:
        h.update(name.encode())
        h.update(Path(importlib.util.find_spec(name).origin).read_bytes())
    return h.hexdigest()[:16]


def cache_key(kind: str, data_cfg: DictConfig, scene_names: Sequence[str], feature_cfg) -> str:
    """Hash of everything that changes a table's content: data config, scenes, feature config and the
    source of the feature modules of ``kind`` (FEATURE_MODULES)."""
    data = OmegaConf.to_container(data_cfg, resolve=True)
    for k in ("split", "splits", "obtain"):
        data.pop(k, None)
    feats = OmegaConf.to_container(feature_cfg, resolve=True) if isinstance(feature_cfg, DictConfig) else feature_cfg
    blob = json.dumps({"v": CACHE_VERSION, "kind": kind, "data": data, "scenes": list(scene_names),
                       "features": feats, "code": source_digest(FEATURE_MODULES.get(kind, ()))},
                      sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def cached_pair_table(
    kind: str,
    data_cfg: DictConfig,
    split: str,
    feature_cfg,
    cache_cfg: DictConfig,
    load_scenes_fn: Callable[[], list[Scene]],
    build_fn: Callable[[list[Scene]], PairTable],
) -> PairTable:
    """Load the table of ``split`` from the cache, building missing shards first.

    With ``cache.shard=I/N`` only shard I is built (and returned); otherwise all ``cache.shards`` shards are
    loaded or built and merged.
    """
    from pairint.data.readers import scene_names

    scenes: list[Scene] | None = None

    def get_scenes() -> list[Scene]:  # read only when a shard has to be built
        nonlocal scenes
        if scenes is None:
            scenes = load_scenes_fn()
        return scenes

    names = scene_names(data_cfg, split)
    key = cache_key(kind, data_cfg, names, feature_cfg)
    # names from config become folder and file names: each must stay one path component under cache.dir
    folder = Path(cache_cfg.dir) / safe_name(data_cfg.name, "data.name") / f"{safe_name(kind, 'kind')}-{key}"
    safe_name(split, "split")
    for stale in remove_stale_temp_files(folder):  # left by a run killed between a write and its rename
        log.info("removed orphaned temporary cache file %s", stale)
    only = parse_shard(cache_cfg.get("shard"))
    n_shards = only[1] if only else int(cache_cfg.get("shards", 1) or 1)
    wanted = [only[0]] if only else list(range(n_shards))
    tables = []
    for i in wanted:
        path = folder / f"{split}.{i}of{n_shards}.npz"
        if path.exists():
            log.info("cache hit %s", path)
            tables.append(PairTable.load(path))
            continue
        shard_scenes = get_scenes()[i::n_shards]
        log.info("building %s (%d scenes)", path, len(shard_scenes))
        table = build_fn(shard_scenes)
        table.save(path)
        tables.append(table)
    return tables[0] if len(tables) == 1 else PairTable.concat(tables)
