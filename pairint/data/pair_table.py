"""The training table: one row per person pair of a frame (features, labels, where it came from), saved as
a pickle-free ``.npz``."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pairint.io import atomic_write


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

    def scene_rows(self, names) -> np.ndarray:
        """(N,) bool: the rows of the scenes named (a name the table does not hold matches none)."""
        index = {name: i for i, name in enumerate(self.scene_names)}
        return np.isin(self.scene, [index[n] for n in names if n in index])

    def scenes_with_rows(self, names) -> list[str]:
        """Those of the scenes named that hold rows in the table, in the order given."""
        present = {self.scene_names[i] for i in np.unique(self.scene).tolist()}
        return [n for n in names if n in present]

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
            with np.load(path, allow_pickle=False) as z:  # closed once read: a cache hit keeps no file open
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
        # a shard without rows (no labelled frame of two persons in its scenes) has no extra columns to give:
        # it adds its scene names only, and the columns are those of the shards with rows
        rowful = [i for i, (t, _) in enumerate(parts) if len(t.interacting)]
        first = parts[rowful[0]][0] if rowful else parts[0][0]
        # person indices of later shards move past the persons of earlier ones
        p_off = np.cumsum([0] + [len(next(iter(t.persons.values()))) if t.persons else 0 for t, _ in parts])
        def extra(k):
            if k in ("pa", "pb"):
                return np.concatenate([parts[i][0].extras[k] + p_off[i] for i in rowful])
            return np.concatenate([parts[i][0].extras[k] for i in rowful])

        cat = lambda attr: np.concatenate([getattr(t, attr) for t, _ in parts])  # noqa: E731
        return cls(
            np.concatenate([t.x for t, _ in parts]).reshape(-1, first.x.shape[1]),
            cat("interacting"), cat("type"),
            np.concatenate([t.scene + off for t, off in parts]).astype(np.int32),
            cat("frame"), cat("track_a"), cat("track_b"), list(first.feature_names), names,
            {k: extra(k) for k in first.extras} if rowful else dict(first.extras),
            {k: np.concatenate([t.persons[k] for t, _ in parts if t.persons]) for k in first.persons},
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
