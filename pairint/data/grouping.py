"""Interaction graph -> social groups, and the group activity vote (stable group ids across frames: pipeline.GroupIds)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components


def connected_groups(person_ids: Sequence[int], edges: Iterable[tuple[int, int]]) -> list[set[int]]:
    """Connected components of the graph over ``person_ids`` with the given edges.

    Every person is in exactly one group; a person with no edge is a group of one. Groups are sorted by
    their smallest member so the output is deterministic.
    """
    ids = list(person_ids)
    if not ids:
        return []
    pos = {pid: i for i, pid in enumerate(ids)}
    edges = [(pos[a], pos[b]) for a, b in edges if a in pos and b in pos]
    n = len(ids)
    if n <= SMALL_GRAPH:
        return _small_graph_groups(ids, edges)
    if edges:
        r, c = np.asarray(edges, dtype=np.int64).T
    else:
        r = c = np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    groups: dict[int, set[int]] = {}
    for pid, lab in zip(ids, labels):
        groups.setdefault(int(lab), set()).add(pid)
    return sorted(groups.values(), key=min)


SMALL_GRAPH = 32  # below this, a plain union-find beats building a scipy sparse graph


def _small_graph_groups(ids: list[int], edges: list[tuple[int, int]]) -> list[set[int]]:
    parent = list(range(len(ids)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in edges:
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    groups: dict[int, set[int]] = {}
    for i, pid in enumerate(ids):
        groups.setdefault(root(i), set()).add(pid)
    return sorted(groups.values(), key=min)


def groups_of_index_pairs(ids: np.ndarray, ia: np.ndarray, ib: np.ndarray, min_size: int = 1) -> list[set[int]]:
    """Connected components over persons 0..N-1 joined by the index pairs (ia[k], ib[k]), as sets of
    ``ids``; only groups of at least ``min_size``. The streaming path: no id -> index mapping, and sets are
    built only for the (few) groups that are kept."""
    ids = np.asarray(ids)
    n = len(ids)
    if n == 0:
        return []
    ia, ib = np.asarray(ia), np.asarray(ib)
    if ia.shape != ib.shape or ia.ndim != 1:
        raise ValueError(f"pair indices ia and ib must be 1-D and of one length, got shapes {ia.shape} and {ib.shape}")
    if len(ia) and not (np.issubdtype(ia.dtype, np.integer) and np.issubdtype(ib.dtype, np.integer)):
        raise ValueError(f"pair indices must be integers, got {ia.dtype} and {ib.dtype}")
    ia, ib = ia.astype(np.int64, copy=False), ib.astype(np.int64, copy=False)
    if len(ia) and (ia.min() < 0 or ia.max() >= n or ib.min() < 0 or ib.max() >= n):
        raise ValueError(f"pair indices must lie in 0..{n - 1}")
    if len(ia) < 2 or np.all(ia[1:] >= ia[:-1]):
        # rows already in order (the pipeline's pairs come from triu_indices): the CSR graph is built directly,
        # skipping the COO -> CSR sort that connected_components would do
        indptr = np.concatenate(([0], np.cumsum(np.bincount(ia, minlength=n))))
        graph = csr_matrix((np.ones(len(ia), dtype=np.int8), ib, indptr), shape=(n, n))
    else:
        graph = coo_matrix((np.ones(len(ia), dtype=np.int8), (ia, ib)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    counts = np.bincount(labels)
    keep = np.flatnonzero(counts >= min_size)
    groups = [set(ids[labels == lab].tolist()) for lab in keep]
    return sorted(groups, key=min)


def frame_slices(keys: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The distinct frame keys (sorted) and the row indices of each, in row order within a frame."""
    order = np.argsort(keys, kind="stable")
    k = keys[order]
    cuts = np.flatnonzero(np.diff(k)) + 1
    return k[np.r_[0, cuts]], np.split(order, cuts)


GROUPINGS = ("components", "average")  # how pairs above the threshold become groups (Stage 1's ``grouping``)


def check_grouping(grouping: str, where: str = "grouping") -> str:
    if grouping not in GROUPINGS:
        raise ValueError(f"{where}={grouping!r}: expected one of {', '.join(GROUPINGS)}")
    return grouping


def stored_grouping(state, where: str = "grouping") -> str:
    """The grouping a Stage 1 model's thresholds were chosen with, from its stored ``temporal`` (or a
    baseline's) state: written before the key existed, connected components."""
    return check_grouping(str((state or {}).get("grouping", "components")), where)


def average_linkage_probabilities(n: int, ia: np.ndarray, ib: np.ndarray, prob: np.ndarray) -> np.ndarray:
    """(M,) for the pairs (ia[k], ib[k]) of persons 0..n-1: the mean pair probability at which average linkage
    first puts the two in one group (1 - the cophenetic distance, over distances 1 - p; a pair not given
    counts as p = 0). The two are in one group of average linkage cut at threshold t exactly when this is
    >= t: a group grows only while the mean probability between its members and the newcomers stays at or
    above t, so one strong link no longer chains two groups into one (connected components do). For two
    persons it is the pair's own probability. A NaN probability counts as 0 (apart, as ``NaN >= t`` is under
    components). Exact ties between merges go by person index (the caller's order of track ids: sorted, in
    evaluation, the Pipeline and the offline pass alike)."""
    prob = np.asarray(prob, dtype=np.float64)
    if n <= 2 or len(prob) == 0:
        return prob.copy()
    from scipy.cluster.hierarchy import cophenet, linkage  # noqa: PLC0415  (frames of three or more only)

    dist = np.ones((n, n))
    dist[ia, ib] = dist[ib, ia] = 1.0 - np.clip(np.nan_to_num(prob, nan=0.0), 0.0, 1.0)
    iu = np.triu_indices(n, 1)
    merged = cophenet(linkage(dist[iu], method="average"))  # condensed, in triu order
    coph = np.zeros((n, n))
    coph[iu] = merged
    coph[iu[1], iu[0]] = merged
    # 1 - (1 - p) can land one float step below p: a pair exactly at the threshold stays together, as it does
    # in a frame of two (and under components)
    return np.minimum(1.0 - coph[ia, ib] + LINK_EPS, 1.0)


LINK_EPS = 1e-12


def grouping_probabilities(frame_keys: np.ndarray, track_a: np.ndarray, track_b: np.ndarray, prob: np.ndarray,
                           grouping: str) -> np.ndarray:
    """The probabilities whose threshold decides which pairs share a group, for rows of pairs of many frames
    (``frame_keys``: one integer per row naming its frame). ``components``: the pairs' own (a group is a
    connected component of the pairs at or above the threshold); ``average``: each frame's
    :func:`average_linkage_probabilities`, so the components at a threshold are average linkage's groups."""
    check_grouping(grouping)
    prob = np.asarray(prob, dtype=np.float64)
    if grouping == "components" or len(prob) == 0:
        return prob
    out = prob.copy()
    ta, tb = np.asarray(track_a), np.asarray(track_b)
    for rows in frame_slices(np.asarray(frame_keys))[1]:
        if len(rows) < 2:  # one pair: its own probability
            continue
        persons, index = np.unique(np.concatenate([ta[rows], tb[rows]]), return_inverse=True)
        out[rows] = average_linkage_probabilities(len(persons), index[:len(rows)], index[len(rows):], prob[rows])
    return out


def majority_type(pair_types: Sequence[int], probabilities=None) -> int | None:
    """Group activity = the most frequent pair type. A tie goes to the tied type with the highest mean
    probability over the pairs (``probabilities``: their (n, C) type probabilities, so the type agrees with the
    mean a group reports), else, or where those tie too, to the lowest class index (deterministic, unlike
    insertion order)."""
    if len(pair_types) == 0:
        return None
    counts = Counter(int(t) for t in pair_types)
    best = max(counts.values())
    tied = sorted(t for t, c in counts.items() if c == best)
    if len(tied) == 1 or probabilities is None:
        return tied[0]
    mean = np.asarray(probabilities, dtype=np.float64).mean(axis=0)
    return max(tied, key=lambda t: (mean[t], -t))
