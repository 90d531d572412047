"""All unordered person pairs of a frame with their labels, as index arrays (no per-pair objects)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pairint.data.schema import NO_TYPE, Frame

NOT_INTERACTING = -2  # type code of a negative pair in the pair tables


@dataclass(frozen=True)
class FramePairs:
    """Pairs i < j of a frame's persons. ``interacting``: 1/0; ``type``: class index, NO_TYPE for an untyped
    positive, NOT_INTERACTING for a negative."""

    ia: np.ndarray
    ib: np.ndarray
    track_a: np.ndarray
    track_b: np.ndarray
    interacting: np.ndarray
    type: np.ndarray

    def __len__(self) -> int:
        return len(self.ia)


def frame_pairs(frame: Frame) -> FramePairs:
    n = len(frame.persons)
    ia, ib = np.triu_indices(n, k=1)
    ids = frame.track_ids()
    ta, tb = ids[ia], ids[ib]
    types = np.full(len(ia), NOT_INTERACTING, dtype=np.int64)
    for k, (a, b) in enumerate(zip(ta.tolist(), tb.tolist())):
        t = frame.pair_type(a, b)
        if t is not None:
            types[k] = t
    interacting = (types != NOT_INTERACTING).astype(np.int64)
    return FramePairs(ia, ib, ta, tb, interacting, types)


__all__ = ["FramePairs", "frame_pairs", "NOT_INTERACTING", "NO_TYPE"]
