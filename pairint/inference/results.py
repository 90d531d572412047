"""What the pipeline returns per frame (pairs, groups, timings) and the registry that keeps group ids stable
over time; ``to_record`` gives the JSON of ``frames.jsonl``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from pairint.data.grouping import majority_type
from pairint.data.schema import INTERACTION_TYPES, TIME_EPS_S


@dataclass
class PairResult:
    """One person pair of a frame (``track_a < track_b``). ``probability`` is Stage 1's P(together), smoothed
    over the pair's last ``smoothing_s`` seconds when that is on: the value compared with the threshold.
    ``together``: that value at or above the threshold (the Stage 1 checkpoint's ``grouping: components``, the
    default); under ``grouping: average``, the two are in one group of the frame (a pair at or above the
    threshold may then be apart, where the groups around it are not linked).
    ``type`` / ``type_probabilities`` are set for the pairs Stage 1 puts together (and only once Stage 2 has
    what it needs, e.g. a previous frame for flow). ``frame_probability`` and ``frame_type_probabilities`` are
    this frame's values before any smoothing (the latter for every pair when the Pipeline's ``type_every_pair``
    is on): what the offline pass (:mod:`pairint.inference.offline`) averages over a centred window. They are
    not written to ``frames.jsonl``."""

    track_a: int
    track_b: int
    probability: float
    together: bool
    type: str | None = None
    type_probabilities: dict[str, float] | None = None
    frame_probability: float | None = field(default=None, repr=False)
    frame_type_probabilities: np.ndarray | None = field(default=None, compare=False, repr=False)  # (3,) as INTERACTION_TYPES

    @classmethod
    def typed(cls, track_a: int, track_b: int, probability: float, together: bool, type_probabilities=None,
              **frame_values) -> PairResult:
        """A pair whose ``type`` is the most probable of its (3,) ``type_probabilities`` (None: untyped);
        ``frame_values``: ``frame_probability`` / ``frame_type_probabilities``."""
        tp = type_probabilities
        return cls(int(track_a), int(track_b), float(probability), bool(together),
                   INTERACTION_TYPES[int(np.argmax(tp))] if tp is not None else None,
                   dict(zip(INTERACTION_TYPES, map(float, tp))) if tp is not None else None, **frame_values)

    def to_record(self) -> dict:
        return {"ids": [self.track_a, self.track_b], "probability": round(self.probability, 4),
                "together": self.together, "type": self.type,
                "type_probabilities": None if self.type_probabilities is None else
                {k: round(v, 4) for k, v in self.type_probabilities.items()}}


@dataclass
class GroupResult:
    """A group of >= 2 persons. ``group_id`` and ``members`` follow ROS4HRI's ``hri_msgs/Group`` (string id,
    consistent over time; member person ids); ``type`` is the majority Stage 2 type of its together-pairs (a tie to
    the type of higher mean probability) and ``type_probabilities`` their mean Stage 2 probabilities."""

    group_id: str
    members: list[int]
    type: str | None = None
    type_probabilities: dict[str, float] | None = None

    @classmethod
    def typed(cls, group_id: str, members, pair_type_probabilities) -> GroupResult:
        """A group typed from its typed pairs' (3,) type probabilities: the majority type (a tie to the higher
        mean) and their mean (untyped when it has no typed pair)."""
        kind = majority_type([int(np.argmax(tp)) for tp in pair_type_probabilities], pair_type_probabilities)
        mean = np.mean(pair_type_probabilities, axis=0) if len(pair_type_probabilities) else None
        return cls(group_id, sorted(int(m) for m in members), INTERACTION_TYPES[kind] if kind is not None else None,
                   dict(zip(INTERACTION_TYPES, map(float, mean))) if mean is not None else None)

    def to_hri(self) -> dict:
        """The fields of ``hri_msgs/Group`` (header aside): ``group_id`` and ``members`` as strings."""
        return {"group_id": self.group_id, "members": [str(m) for m in self.members]}

    def to_record(self) -> dict:
        # member ids as ints, as persons[].id and pairs[].ids (and the API); to_hri() has ROS's strings
        return {"group_id": self.group_id, "members": [int(m) for m in self.members], "type": self.type,
                "type_probabilities": None if self.type_probabilities is None else
                {k: round(v, 4) for k, v in self.type_probabilities.items()}}


@dataclass
class FrameResult:
    """What :meth:`Pipeline.step` returns for one frame: ``index`` counts the steps since the last reset
    (``pairint infer`` sets it to the frame's position in its input); ``timings`` are milliseconds per stage;
    ``dropped``: the whole frame was left out under ``invalid=skip`` (its time, the previous frame's, is not its
    own), so nothing was seen and no state changed; ``stream``: how many times the Pipeline was reset before
    this frame (its state was started afresh there)."""

    index: int
    time: float
    track_ids: np.ndarray
    boxes: np.ndarray
    pairs: list[PairResult]
    groups: list[GroupResult]
    timings: dict[str, float] = field(default_factory=dict)
    dropped: bool = False
    stream: int = 0

    @property
    def type_probabilities(self) -> dict[tuple[int, int], dict[str, float]]:
        """Stage 2 type probabilities of each typed pair, keyed by (track_a, track_b)."""
        return {(p.track_a, p.track_b): p.type_probabilities for p in self.pairs if p.type_probabilities}

    @classmethod
    def from_record(cls, record: dict) -> FrameResult:
        """A ``frames.jsonl`` record back as a FrameResult (rounded as written; no unsmoothed values): what the
        drawing of a recorded run's offline decisions reads."""
        persons = record["persons"]
        pairs = [PairResult(int(p["ids"][0]), int(p["ids"][1]), float(p["probability"]), bool(p["together"]),
                            p["type"], p["type_probabilities"]) for p in record["pairs"]]
        groups = [GroupResult(g["group_id"], [int(m) for m in g["members"]], g["type"], g["type_probabilities"])
                  for g in record["groups"]]
        return cls(int(record["frame"]), float(record["time"]), np.array([int(p["id"]) for p in persons], np.int64),
                   np.array([p["box"] for p in persons], np.float64).reshape(-1, 4), pairs, groups,
                   dict(record.get("timings_ms") or {}), dropped=bool(record.get("dropped", False)))

    def group_of(self, track_id: int) -> GroupResult | None:
        return next((g for g in self.groups if track_id in g.members), None)

    def to_record(self) -> dict:
        record = {"frame": self.index, "time": round(self.time, 4),
                  "persons": [{"id": int(t), "box": [round(float(v), 1) for v in b]}
                              for t, b in zip(self.track_ids, self.boxes)],
                  "pairs": [p.to_record() for p in self.pairs],
                  "groups": [g.to_record() for g in self.groups],
                  "timings_ms": {k: round(v, 3) for k, v in self.timings.items()}}
        if self.dropped:  # not "nobody there": the frame was left out, its time the previous frame's
            record["dropped"] = True
        return record


# ------------------------------------------------------------------------------------------ group ids
class GroupIds:
    """Stable group ids: each frame's groups are matched to the previous groups by member overlap
    (Hungarian matching on the number of shared members, ties broken by IoU); a matched group keeps its id,
    an unmatched one gets a new id. A group that vanishes is remembered for ``memory_s`` seconds so a
    short drop-out does not change its id (seconds, not frames: the same at any frame rate). When a group
    splits, the part sharing most members keeps the id; when two merge, the merged group keeps the id of the
    one it shares most members with (the older one on a tie). A group keeps an old id only while it shares
    at least ``min_shared`` of the larger of the two member sets: when most members change it is another
    group and gets a new id."""

    def __init__(self, memory_s: float, prefix: str = "g", min_shared: float = 0.5) -> None:
        if not memory_s >= 0:
            raise ValueError(f"group_memory_s must be >= 0, got {memory_s}")
        if not 0.0 < min_shared <= 1.0:
            raise ValueError(f"min_shared must be in (0, 1], got {min_shared}")
        self.memory_s = float(memory_s)
        self.min_shared = float(min_shared)
        self.prefix = prefix
        self._next = 1  # group ids go on counting across resets: never given out twice
        self.reset()

    def reset(self) -> None:
        self._known: dict[str, tuple[frozenset[int], float]] = {}  # id -> (members, time last seen)
        self._serial: dict[str, int] = {}  # id -> creation number (lower = older)
        self._last: float | None = None  # the time of the previous assign()

    def __len__(self) -> int:
        return len(self._known)

    def assign(self, groups: list[set[int]], time: float) -> list[str]:
        """Ids for ``groups`` (in their order) seen at ``time`` (seconds)."""
        # candidates: the groups of the previous frame, and vanished ones gone for at most memory_s by now
        old_ids = [gid for gid, (_, seen) in self._known.items()
                   if seen == self._last or time - seen <= self.memory_s + TIME_EPS_S]
        old = [self._known[g][0] for g in old_ids]
        ids: list[str | None] = [None] * len(groups)
        if groups and old:
            shared = np.array([[len(g & o) for o in old] for g in groups], dtype=np.float64)
            iou = np.array([[len(g & o) / len(g | o) for o in old] for g in groups])
            # still tied: the older group keeps its id (a passer-by joining does not rename the group)
            # by rank among the candidates, not the serial itself: serials grow for as long as the stream runs
            rank = np.argsort(np.argsort([self._serial[g] for g in old_ids]))
            older = 1e-6 / (1.0 + rank.astype(np.float64))
            rows, cols = linear_sum_assignment(shared + 1e-3 * iou + older, maximize=True)
            larger = np.array([[max(len(g), len(o)) for o in old] for g in groups], dtype=np.float64)
            for r, c in zip(rows, cols):
                if shared[r, c] > 0 and shared[r, c] >= self.min_shared * larger[r, c] - 1e-9:
                    ids[r] = old_ids[c]
        for k, gid in enumerate(ids):
            if gid is None:
                ids[k] = f"{self.prefix}{self._next}"
                self._serial[ids[k]] = self._next
                self._next += 1
        used = set(ids)
        known = {gid: (members, seen) for gid, (members, seen) in self._known.items()
                 if gid not in used and time - seen <= self.memory_s + TIME_EPS_S}
        known.update({gid: (frozenset(g), float(time)) for gid, g in zip(ids, groups)})
        self._known = known
        self._serial = {gid: self._serial[gid] for gid in known}
        self._last = float(time)
        return ids  # type: ignore[return-value]
