"""Zero-shot inference: trained Stage 1 / Stage 2 models on a live stream (robots) or a video file.

:class:`Pipeline` is the streaming API. ``Pipeline.from_checkpoints(stage1, stage2)`` then, once per camera
frame, ``pipeline.step(frame_bgr, boxes, track_ids=None, time=None)`` returns a :class:`FrameResult`: every
pair's interaction probability, the groups (connected components of the pairs at or above the Stage 1
threshold) with ids that stay the same while their members stay together, and each grouped pair's
interaction type from Stage 2. State is bounded: the featurizers keep a fixed-size track history and the
previous frame only, the tracker and the group-id registry forget what they have not seen for a while.

Features are computed by the same featurizers training used (pairint.features.pair_features), with the
feature configuration stored in each checkpoint; only the flow backend / scale may be overridden (a
speed / accuracy trade-off; the result is logged).

:func:`infer_command` (``pairint infer``) runs the pipeline over a video file or a folder of frames, with
person boxes from a CVML / MOT file or from a detector plus :class:`pairint.track.IouTracker`, and writes an
annotated video, one JSON line per frame and a summary.
"""

from __future__ import annotations

import json
import logging
import math
import time as _time
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from scipy.optimize import linear_sum_assignment

from pairint.config import plain
from pairint.data.schema import INTERACTION_TYPES, DataError
from pairint.groups import groups_of_index_pairs, majority_type
from pairint.temporal import StreamingPairSmoother

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------------------ results
@dataclass
class PairResult:
    """One person pair of a frame (``track_a < track_b``). ``probability`` is Stage 1's P(together), smoothed
    over the pair's last ``smoothing_s`` seconds when that is on: the value compared with the threshold.
    ``type`` / ``type_probabilities`` are set for the pairs Stage 1 puts together (and only once Stage 2 has
    what it needs, e.g. a previous frame for flow)."""

    track_a: int
    track_b: int
    probability: float
    together: bool
    type: str | None = None
    type_probabilities: dict[str, float] | None = None

    def to_record(self) -> dict:
        return {"ids": [self.track_a, self.track_b], "probability": round(self.probability, 4),
                "together": self.together, "type": self.type,
                "type_probabilities": None if self.type_probabilities is None else
                {k: round(v, 4) for k, v in self.type_probabilities.items()}}


@dataclass
class GroupResult:
    """A group of >= 2 persons. ``group_id`` and ``members`` follow ROS4HRI's ``hri_msgs/Group`` (string id,
    consistent over time; member person ids); ``type`` is the majority Stage 2 type of its together-pairs and
    ``type_probabilities`` their mean Stage 2 probabilities."""

    group_id: str
    members: list[int]
    type: str | None = None
    type_probabilities: dict[str, float] | None = None

    def to_hri(self) -> dict:
        """The fields of ``hri_msgs/Group`` (header aside): ``group_id`` and ``members`` as strings."""
        return {"group_id": self.group_id, "members": [str(m) for m in self.members]}

    def to_record(self) -> dict:
        return {**self.to_hri(), "type": self.type,
                "type_probabilities": None if self.type_probabilities is None else
                {k: round(v, 4) for k, v in self.type_probabilities.items()}}


@dataclass
class FrameResult:
    """What :meth:`Pipeline.step` returns for one frame: ``index`` counts the steps since the last reset
    (``pairint infer`` sets it to the frame's position in its input); ``timings`` are milliseconds per stage."""

    index: int
    time: float
    track_ids: np.ndarray
    boxes: np.ndarray
    pairs: list[PairResult]
    groups: list[GroupResult]
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def type_probabilities(self) -> dict[tuple[int, int], dict[str, float]]:
        """Stage 2 type probabilities of each typed pair, keyed by (track_a, track_b)."""
        return {(p.track_a, p.track_b): p.type_probabilities for p in self.pairs if p.type_probabilities}

    def group_of(self, track_id: int) -> GroupResult | None:
        return next((g for g in self.groups if track_id in g.members), None)

    def to_record(self) -> dict:
        return {"frame": self.index, "time": round(self.time, 4),
                "persons": [{"id": int(t), "box": [round(float(v), 1) for v in b]}
                            for t, b in zip(self.track_ids, self.boxes)],
                "pairs": [p.to_record() for p in self.pairs],
                "groups": [g.to_record() for g in self.groups],
                "timings_ms": {k: round(v, 3) for k, v in self.timings.items()}}


# ------------------------------------------------------------------------------------------ group ids
class GroupIds:
    """Stable group ids: each frame's groups are matched to the previous groups by member overlap
    (Hungarian matching on the number of shared members, ties broken by IoU); a matched group keeps its id,
    an unmatched one gets a new id. A group that vanishes is remembered for ``memory_frames`` frames so a
    one-frame drop-out does not change its id. When a group splits, the part sharing most members keeps the
    id; when two merge, the merged group keeps the id of the one it shares most members with (the older one
    on a tie)."""

    def __init__(self, memory_frames: int, prefix: str = "g") -> None:
        if memory_frames < 0:
            raise ValueError(f"group_memory_frames must be >= 0, got {memory_frames}")
        self.memory_frames = int(memory_frames)
        self.prefix = prefix
        self.reset()

    def reset(self) -> None:
        self._known: dict[str, tuple[frozenset[int], int]] = {}  # id -> (members, frames since last seen)
        self._serial: dict[str, int] = {}  # id -> creation number (lower = older)
        self._next = 1

    def __len__(self) -> int:
        return len(self._known)

    def assign(self, groups: list[set[int]]) -> list[str]:
        """Ids for ``groups`` (in their order)."""
        old_ids = list(self._known)
        old = [self._known[g][0] for g in old_ids]
        ids: list[str | None] = [None] * len(groups)
        if groups and old:
            shared = np.array([[len(g & o) for o in old] for g in groups], dtype=np.float64)
            iou = np.array([[len(g & o) / len(g | o) for o in old] for g in groups])
            # still tied: the older group keeps its id (a passer-by joining does not rename the group)
            older = 1e-6 / (1.0 + np.array([self._serial[g] for g in old_ids], dtype=np.float64))
            rows, cols = linear_sum_assignment(shared + 1e-3 * iou + older, maximize=True)
            for r, c in zip(rows, cols):
                if shared[r, c] > 0:
                    ids[r] = old_ids[c]
        for k, gid in enumerate(ids):
            if gid is None:
                ids[k] = f"{self.prefix}{self._next}"
                self._serial[ids[k]] = self._next
                self._next += 1
        used = set(ids)
        known = {gid: (members, age + 1) for gid, (members, age) in self._known.items()
                 if gid not in used and age + 1 <= self.memory_frames}
        known.update({gid: (frozenset(g), 0) for gid, g in zip(ids, groups)})
        self._known = known
        self._serial = {gid: self._serial[gid] for gid in known}
        return ids  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------------- config
def _plain_or_empty(cfg) -> dict:
    """An optional config group as a plain dict; absent (None) is empty."""
    return {} if cfg is None else plain(cfg)


def _non_null(d: Mapping) -> dict:
    """Nested mapping without its null leaves (null in an override means: keep the checkpoint's value)."""
    out = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            v = _non_null(v)
            if v:
                out[k] = v
        elif v is not None:
            out[k] = v
    return out


def pipeline_config(cfg: DictConfig) -> DictConfig:
    """The Pipeline's settings from a composed ``infer`` / ``bench`` config: its ``pipeline`` section with
    the top-level ``flow`` override folded in."""
    out = OmegaConf.create(_plain_or_empty(cfg.pipeline))
    out.flow = OmegaConf.create(_plain_or_empty(cfg.get("flow")))
    return out


def default_pipeline_config() -> DictConfig:
    from pairint.config import load_config

    return pipeline_config(load_config("infer", []))


def _merged_overrides(cfg: DictConfig, overrides: Mapping) -> DictConfig:
    unknown = sorted(set(overrides) - set(cfg.keys()))
    if unknown:
        raise ValueError(f"Pipeline: unknown settings {unknown}; known: {sorted(cfg.keys())}")
    return OmegaConf.merge(cfg, OmegaConf.create(dict(overrides)))  # type: ignore[return-value]


def _checked_frame_boxes(boxes, where: str) -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64)
    if b.size == 0:
        return np.zeros((0, 4), dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"{where}: boxes must be an (N, 4) array of x, y, w, h, got shape {b.shape}")
    if not np.isfinite(b).all() or (b[:, 2] <= 0).any() or (b[:, 3] <= 0).any():
        raise ValueError(f"{where}: boxes must be finite with positive width and height")
    return b


# -------------------------------------------------------------------------------------------- pipeline
class Pipeline:
    """Stage 1 -> groups -> Stage 2 on one frame at a time (see the module docstring).

    Build with :meth:`from_checkpoints` (or pass loaded modules). ``cfg`` is the pipeline settings
    (``conf/infer.yaml`` ``pipeline:`` with ``flow``): ``threshold`` (null: the checkpoint's, chosen on val),
    ``smoothing_s`` (causal mean of a pair's Stage 1 probability over its last seconds; null: the
    checkpoint's window, whose threshold was chosen on val), ``type_smoothing_s`` (the same for the Stage 2
    type probabilities; null: the Stage 2 checkpoint's), ``panoramic``,
    ``image_width`` / ``image_height`` (null: the frame's), ``fps`` (for ``time=None``), ``min_group_size``,
    ``group_memory_frames``, ``tracker`` and ``flow`` (keys merged over the checkpoint's flow config).

    Speed: the networks are tiny, so run torch with one intra-op thread (``torch.set_num_threads(1)``, as
    ``pairint infer`` does from ``threads.torch``); more threads only add wake-up latency.
    """

    def __init__(self, stage1, stage2=None, cfg: DictConfig | None = None, backbone=None) -> None:
        from pairint.features.pair_features import Stage1Featurizer, Stage2Featurizer
        from pairint.track import IouTracker

        cfg = default_pipeline_config() if cfg is None else cfg
        self.cfg = cfg
        self.stage1, self.stage2 = stage1.eval(), stage2.eval() if stage2 is not None else None
        c1 = stage1.extra.get("config") or {}
        if "features" not in c1:
            raise ValueError("Stage 1 model: its checkpoint has no training config (extra['config']['features'])")
        try:
            self.stage1_featurizer = Stage1Featurizer(
                OmegaConf.create(c1["features"]),
                OmegaConf.create(c1["motion_features"]) if c1.get("motion_features") else None)
        except (KeyError, ValueError) as exc:
            raise ValueError(f"Stage 1 model: its training feature config does not fit this version of pairint "
                             f"({exc}); retrain it") from exc
        temporal = stage1.extra.get("temporal") or {"window_s": 0.0, "thresholds": {0.0: stage1.threshold}}
        self.window_s = float(temporal["window_s"] if cfg.get("smoothing_s") is None else cfg.smoothing_s)
        if self.window_s < 0:
            raise ValueError(f"smoothing_s must be >= 0 seconds, got {self.window_s}")
        self.threshold = self._threshold(cfg.get("threshold"), temporal)
        c2_temporal = ((stage2.extra.get("config") or {}).get("temporal") or {}) if stage2 is not None else {}
        self.type_window_s = float(c2_temporal.get("window_s", 0.0) if cfg.get("type_smoothing_s") is None
                                   else cfg.type_smoothing_s)
        self.stage2_featurizer = None
        self.backbone = None
        self.flow_config: dict | None = None
        if stage2 is not None:
            c2 = stage2.extra.get("config") or {}
            if "features" not in c2:
                raise ValueError("Stage 2 model: its checkpoint has no training config (extra['config']['features'])")
            trained_flow = c2.get("flow") or {}
            override = _non_null(_plain_or_empty(cfg.get("flow")))
            self.flow_config = plain(OmegaConf.merge(OmegaConf.create(trained_flow), OmegaConf.create(override)))
            if override and self.flow_config != trained_flow:
                log.warning("flow: backend %s at scale %s, Stage 2 was trained on %s at scale %s (motion features "
                            "may shift)", self.flow_config.get("backend"), self.flow_config.get("scale"),
                            trained_flow.get("backend"), trained_flow.get("scale"))
            try:
                # builds its flow estimator now, so a bad flow config fails here, not on the second frame
                self.stage2_featurizer = Stage2Featurizer(OmegaConf.create(c2["features"]),
                                                          OmegaConf.create(self.flow_config))
            except (KeyError, ValueError) as exc:
                raise ValueError(f"Stage 2 model: its training feature / flow config (with the overrides) does not "
                                 f"fit this version of pairint ({exc}); retrain it or fix the override") from exc
            person_dim = int(stage2.hparams.get("person_dim", 0))
            if person_dim:
                self.backbone = backbone if backbone is not None else self._backbone(c2, cfg)
                self.backbone_cfg = OmegaConf.create({**c2.get("backbone", {}), **_non_null(_plain_or_empty(cfg.get("backbone")))})
        self.tracker = IouTracker.from_config(cfg.tracker)
        self.group_ids = GroupIds(int(cfg.group_memory_frames))
        self.min_group_size = int(cfg.min_group_size)
        self.fps = float(cfg.fps) if cfg.get("fps") else None
        self.reset()

    # ----------------------------------------------------------------------------------------- building
    @classmethod
    def from_checkpoints(cls, stage1_path, stage2_path=None, **overrides) -> Pipeline:
        """Load the two stages from ``best.ckpt`` files; ``overrides`` replace pipeline settings of
        ``conf/infer.yaml`` (e.g. ``threshold=0.6``, ``flow={"backend": "dis", "scale": 0.5}``,
        ``smoothing_s=1.0``, ``tracker={"confirm_hits": 2}``)."""
        from pairint.tasks.stage1 import load_stage1
        from pairint.tasks.stage2 import load_stage2

        cfg = _merged_overrides(default_pipeline_config(), overrides)
        stage1 = load_stage1(stage1_path)
        stage2 = load_stage2(stage2_path) if stage2_path else None
        return cls(stage1, stage2, cfg)

    def _threshold(self, value, temporal: dict) -> float:
        """The override, else the threshold chosen on val for this smoothing window (the checkpoint's own
        ``threshold`` is the one of its configured window)."""
        if value is not None:
            return float(value)
        if abs(self.window_s - float(temporal["window_s"])) < 1e-9:
            return float(self.stage1.threshold)
        chosen = {float(k): float(v) for k, v in (temporal.get("thresholds") or {}).items()}
        near = [w for w in chosen if abs(w - self.window_s) < 1e-9]
        if near:
            return chosen[near[0]]
        log.warning("Stage 1 checkpoint has no threshold chosen for smoothing_s=%g (has %s); using the one of its "
                    "window %gs", self.window_s, sorted(chosen), float(temporal["window_s"]))
        return float(self.stage1.threshold)

    @staticmethod
    def _backbone(c2: dict, cfg: DictConfig):
        from pairint.features.appearance import build_backbone

        bcfg = {**c2.get("backbone", {}), **_non_null(_plain_or_empty(cfg.get("backbone")))}
        if not bcfg.get("pretrained", True):
            # random weights are drawn afresh: they are not the ones Stage 2 saw in training
            log.warning("Stage 2 was trained on a backbone with random weights; the appearance features here "
                        "come from new random weights and do not match (use it for timing only)")
        return build_backbone(bcfg)

    def reset(self) -> None:
        """Forget everything (a new scene or camera)."""
        self.stage1_featurizer.reset()
        if self.stage2_featurizer is not None:
            self.stage2_featurizer.reset()
        self.tracker.reset()
        self.group_ids.reset()
        self._smooth = StreamingPairSmoother(self.window_s)
        self._type_smooth = [StreamingPairSmoother(self.type_window_s) for _ in INTERACTION_TYPES]
        self._count = 0
        self._last_time: float | None = None
        self._clock0: float | None = None

    def state_size(self) -> dict[str, int]:
        """How much streaming state is held (all bounded): tracks, track histories, smoothed pairs, group ids."""
        s2 = self.stage2_featurizer
        return {
            "tracker_tracks": len(self.tracker),
            "stage1_history_tracks": len(self.stage1_featurizer.history) if self.stage1_featurizer.history else 0,
            "stage2_history_tracks": len(s2.history) if s2 is not None and s2.history is not None else 0,
            "smoothed_pairs": len(self._smooth),
            "smoothed_typed_pairs": max(len(sm) for sm in self._type_smooth),
            "group_ids": len(self.group_ids),
        }

    # ------------------------------------------------------------------------------------------- step
    def step(self, frame_bgr: np.ndarray, boxes, track_ids=None, time: float | None = None) -> FrameResult:
        """Process one frame: ``boxes`` (N, 4 x, y, w, h pixels) of the persons in ``frame_bgr``, with their
        ``track_ids`` (None: track them here with the IoU tracker; only confirmed tracks are reported) and
        ``time`` in seconds (None: frame count / ``fps``, or the wall clock when ``fps`` is not set)."""
        t_start = _time.perf_counter()
        timings: dict[str, float] = {}
        where = f"frame {self._count}"
        image = np.asarray(frame_bgr)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"{where}: frame must be an HxWx3 uint8 BGR image, got {image.shape} {image.dtype}")
        boxes = _checked_frame_boxes(boxes, where)
        if track_ids is None:
            t = _time.perf_counter()
            ids, rows = self.tracker.update(boxes)
            boxes = boxes[rows]
            timings["tracking"] = (_time.perf_counter() - t) * 1e3
        else:
            ids = np.asarray(track_ids, dtype=np.int64).reshape(-1)
            if len(ids) != len(boxes):
                raise ValueError(f"{where}: {len(ids)} track ids for {len(boxes)} boxes")
            if len(np.unique(ids)) != len(ids):
                raise ValueError(f"{where}: duplicate track ids {sorted(ids.tolist())}")
        order = np.argsort(ids, kind="stable")  # pairs i < j in track-id order, as the training tables
        ids, boxes = ids[order], boxes[order]
        now = self._now(time, where)
        height = float(self.cfg.get("image_height") or image.shape[0])
        width = float(self.cfg.get("image_width") or image.shape[1])
        n = len(ids)
        ia, ib = np.triu_indices(n, k=1)

        t = _time.perf_counter()
        f1 = self.stage1_featurizer
        f1.update(now, ids, boxes)
        x1 = f1.features(ia, ib, width, height, bool(self.cfg.panoramic)) if len(ia) else None
        timings["stage1_features"] = (_time.perf_counter() - t) * 1e3
        t = _time.perf_counter()
        prob = self.stage1_probabilities(x1) if x1 is not None else np.zeros(0)
        timings["stage1"] = (_time.perf_counter() - t) * 1e3
        t = _time.perf_counter()
        prob = self._smooth.update(now, ids[ia], ids[ib], prob)
        together, comps = self.grouped(ids, ia, ib, prob)
        group_ids = self.group_ids.assign(comps)
        timings["grouping"] = (_time.perf_counter() - t) * 1e3

        type_prob = self._stage2(image, ids, boxes, ia, ib, together, now, height, timings)
        pairs = []
        for k in range(len(ia)):
            tp = type_prob.get(k)
            pairs.append(PairResult(int(ids[ia[k]]), int(ids[ib[k]]), float(prob[k]), bool(together[k]),
                                    INTERACTION_TYPES[int(np.argmax(tp))] if tp is not None else None,
                                    dict(zip(INTERACTION_TYPES, map(float, tp))) if tp is not None else None))
        groups = []
        for gid, members in zip(group_ids, comps):
            inside = [k for k in type_prob if int(ids[ia[k]]) in members and int(ids[ib[k]]) in members]
            gtype = majority_type([int(np.argmax(type_prob[k])) for k in inside])
            mean = np.mean([type_prob[k] for k in inside], axis=0) if inside else None
            groups.append(GroupResult(gid, sorted(members), INTERACTION_TYPES[gtype] if gtype is not None else None,
                                      dict(zip(INTERACTION_TYPES, map(float, mean))) if mean is not None else None))
        timings["total"] = (_time.perf_counter() - t_start) * 1e3
        result = FrameResult(self._count, now, ids, boxes, pairs, groups, timings)
        self._count += 1
        return result

    def stage1_probabilities(self, x: np.ndarray) -> np.ndarray:
        """P(together) of each row of Stage 1 features: ``Stage1Module.predict_proba`` without its per-call
        ``eval()`` and conversions (the module is put in eval mode once, in the constructor)."""
        with torch.inference_mode():
            logits = self.stage1(torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)))
            return torch.softmax(logits, -1)[:, 1].numpy().astype(np.float64)

    def stage2_probabilities(self, spatial: torch.Tensor, app_a=None, app_b=None) -> np.ndarray:
        """(M, 3) type probabilities: ``Stage2Module.predict_proba`` without its per-call ``eval()``."""
        with torch.inference_mode():
            return torch.softmax(self.stage2(spatial, app_a, app_b), -1).numpy().astype(np.float64)

    def grouped(self, ids: np.ndarray, ia: np.ndarray, ib: np.ndarray, prob: np.ndarray) -> tuple[np.ndarray, list[set[int]]]:
        """(together mask, groups): pairs at or above the threshold, and the connected components they form
        with at least ``min_group_size`` members."""
        together = prob >= self.threshold
        return together, groups_of_index_pairs(ids, ia[together], ib[together], self.min_group_size)

    def _now(self, time: float | None, where: str) -> float:
        if time is None:
            if self.fps:
                now = self._count / self.fps
            else:
                self._clock0 = _time.monotonic() if self._clock0 is None else self._clock0
                now = _time.monotonic() - self._clock0
        else:
            now = float(time)
            if not math.isfinite(now):
                raise ValueError(f"{where}: time must be finite, got {time}")
        if self._last_time is not None and now < self._last_time:
            raise ValueError(f"{where}: time went backwards ({now} < {self._last_time}); call reset() for a new scene")
        self._last_time = now
        return now

    def _stage2(self, image, ids, boxes, ia, ib, together, now, height, timings) -> dict[int, np.ndarray]:
        """Stage 2 type probabilities of the together-pairs, keyed by pair index (empty when Stage 2 is off
        or cannot run yet: flow features need a previous frame)."""
        f2 = self.stage2_featurizer
        if f2 is None:
            return {}
        t = _time.perf_counter()
        f2.update(now, ids, boxes, image if f2.needs_pixels else None)
        sel = np.flatnonzero(together)
        if len(sel) == 0 or (f2.use_flow and not f2.has_previous):
            timings["stage2_update"] = (_time.perf_counter() - t) * 1e3  # no features (and no flow) this frame
            return {}
        x2 = torch.from_numpy(f2.features(ia[sel], ib[sel], height))
        timings["stage2_features"] = (_time.perf_counter() - t) * 1e3
        app_a = app_b = None
        if self.backbone is not None:
            from pairint.features.appearance import extract_person_features

            t = _time.perf_counter()
            need = np.unique(np.concatenate([ia[sel], ib[sel]]))  # crops of grouped persons only, once each
            feats = extract_person_features(self.backbone, [(image, boxes[need])],
                                            int(self.backbone_cfg.get("batch_size", 64)),
                                            padding=float(self.backbone_cfg.crop_padding))
            row = np.full(len(ids), -1)
            row[need] = np.arange(len(need))
            app_a, app_b = torch.from_numpy(feats[row[ia[sel]]]), torch.from_numpy(feats[row[ib[sel]]])
            timings["appearance"] = (_time.perf_counter() - t) * 1e3
        t = _time.perf_counter()
        probs = self.stage2_probabilities(x2, app_a, app_b)
        if self.type_window_s > 0:  # as evaluated: each class averaged over the pair's last seconds as a typed pair
            ta, tb = ids[ia[sel]], ids[ib[sel]]
            probs = np.stack([sm.update(now, ta, tb, probs[:, c]) for c, sm in enumerate(self._type_smooth)], 1)
        timings["stage2"] = (_time.perf_counter() - t) * 1e3
        return {int(k): probs[i] for i, k in enumerate(sel)}


# -------------------------------------------------------------------------------------- frames and boxes
def input_frames(path: Path, start: int = 0) -> tuple[Iterator[tuple[int, np.ndarray]], dict]:
    """Frames of a video file or a folder of numbered images, from position ``start``: an iterator of
    (position, BGR image) and the source's properties (``n_frames``, ``fps`` (None for a folder),
    ``width``, ``height``)."""
    from pairint.data.readers._common import numbered_images
    from pairint.data.video import read_image

    path = Path(path)
    if path.is_dir():
        files = numbered_images(path)
        if not files:
            raise DataError(f"input={path}: the folder holds no images (.jpg, .png, .bmp)")
        first = read_image(files[0])
        info = {"n_frames": len(files), "fps": None, "width": first.shape[1], "height": first.shape[0]}

        def folder():
            for i in range(start, len(files)):
                yield i, read_image(files[i])

        return folder(), info
    if not path.is_file():
        raise DataError(f"input={path}: no such video file or frames folder")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DataError(f"input={path}: OpenCV cannot open this video")
    info = {"n_frames": int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), "fps": cap.get(cv2.CAP_PROP_FPS) or None,
            "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))}

    def video():
        try:
            if start:
                cap.set(cv2.CAP_PROP_POS_FRAMES, start)
            pos = start
            while True:
                ok, img = cap.read()
                if not ok or img is None:
                    return
                yield pos, img
                pos += 1
        finally:
            cap.release()

    return video(), info


def read_box_file(path: Path, cfg: DictConfig, info: dict) -> tuple[dict[int, tuple[np.ndarray, np.ndarray]], float | None, bool]:
    """Person boxes of a CVML (.xml) or MOT (.txt) file, by 0-based frame position: ``{pos: (ids, boxes)}``,
    the fps its data config gives (None when it has none), and whether its ids are tracks (False when any box
    is an untracked detection, a negative id, so a tracker must link them). The reader's settings come from
    the data config named in ``box_formats`` (``conf/data/<name>.yaml``)."""
    from pairint.config import conf_dir
    from pairint.data.readers import get_reader

    path = Path(path)
    if not path.is_file():
        raise DataError(f"boxes={path}: no such file")
    formats = cfg.box_formats
    fmt = formats.get(path.suffix.lower().lstrip("."))
    if fmt is None:
        raise DataError(f"boxes={path}: unknown box file type {path.suffix!r}; known: "
                        f"{sorted('.' + k for k in formats)} (CVML XML or MOT text)")
    data_file = conf_dir() / "data" / f"{fmt.data}.yaml"
    dcfg = OmegaConf.create({"data": OmegaConf.load(data_file)}).data  # wrapped so ${data.*} resolves
    fps = dcfg.get("fps")
    dcfg.root = str(path.parent)
    dcfg.files = "{scene}" + path.suffix
    dcfg.video = None
    dcfg.frames_dir = None
    dcfg.labelled = False
    if "untracked_ids" in dcfg:
        dcfg.untracked_ids = "detections"  # negative ids are detections without a track: the pipeline tracks them
    if cfg.get("boxes_min_confidence") is not None and "min_confidence" in dcfg:
        dcfg.min_confidence = float(cfg.boxes_min_confidence)  # the detector threshold, for a det.txt
    # the frames come from input=, so the reader needs the size and rate from there when its conf has none
    for key, value in (("image_width", info["width"]), ("image_height", info["height"]),
                       ("fps", cfg.fps or fps or info["fps"] or 1.0)):
        if dcfg.get(key) is None:
            dcfg[key] = value
    scenes = get_reader(str(fmt.reader)).read_scenes(path.parent, [path.stem], dcfg)
    first = int(fmt.first_frame)
    frames = {frame.index - first: (frame.track_ids(), frame.boxes()) for frame in scenes[0].frames}
    n_untracked = sum(int((ids < 0).sum()) for ids, _ in frames.values())
    n_boxes = sum(len(ids) for ids, _ in frames.values())
    if 0 < n_untracked < n_boxes:  # a file mixing tracks and detections is tracked whole
        log.warning("boxes=%s: %d of %d boxes are untracked detections (negative ids): the tracker links all of "
                    "them, the file's own track ids are not used", path, n_untracked, n_boxes)
    elif n_untracked:
        log.info("boxes=%s: untracked detections (negative ids): the tracker links them", path)
    return frames, (float(fps) if fps else None), n_untracked == 0


# ------------------------------------------------------------------------------------------------ infer
def _set_threads(cfg) -> tuple[int, int]:
    """Pin torch and OpenCV threads to the configured counts; returns the previous ones."""
    before = (torch.get_num_threads(), cv2.getNumThreads())
    if cfg.get("torch"):
        torch.set_num_threads(int(cfg.torch))
    if cfg.get("cv2") is not None:
        cv2.setNumThreads(int(cfg.cv2))
    return before


def infer_command(cfg: DictConfig) -> dict:
    """``pairint infer``: run the pipeline over ``input`` and write ``out/`` (annotated video, frames.jsonl,
    summary.json). Returns the summary."""
    from tqdm import tqdm

    from pairint.detect import build_detector
    from pairint.io import atomic_write_json
    from pairint.tasks.stage1 import load_stage1
    from pairint.tasks.stage2 import load_stage2
    from pairint.viz import FrameDrawer

    if not cfg.get("input"):
        raise ValueError("pairint infer needs input=VIDEO_FILE_OR_FRAMES_DIR")
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    before = _set_threads(cfg.threads)
    try:
        frames, info = input_frames(Path(cfg.input), int(cfg.start_frame))
        detector = None
        box_frames = None
        data_fps = None
        tracked = False  # a detector's boxes have no ids
        if cfg.get("detector"):
            if cfg.get("boxes"):
                log.warning("detector=%s given: boxes=%s is ignored", cfg.detector.name, cfg.boxes)
            detector = build_detector(cfg.detector)
            source = f"detector:{cfg.detector.name}"
        elif cfg.get("boxes"):
            box_frames, data_fps, tracked = read_box_file(Path(cfg.boxes), cfg, info)
            source = f"file:{cfg.boxes}"
        else:
            raise ValueError("pairint infer needs boxes=FILE (CVML .xml / MOT .txt) or detector=hog|yolo")
        fps = float(cfg.fps or data_fps or info["fps"] or 0)
        if not fps > 0:
            raise ValueError(f"input={cfg.input}: cannot tell the frame rate; set fps=...")
        pcfg = pipeline_config(cfg)
        pcfg.fps = fps
        pipeline = Pipeline(load_stage1(cfg.stage1), load_stage2(cfg.stage2) if cfg.get("stage2") else None, pcfg)
        # boxes without track ids (a detector's, or a MOT file of untracked detections) go through the tracker
        retrack = str(cfg.track) == "always" or not tracked
        if str(cfg.track) not in ("auto", "always"):
            raise ValueError(f"track={cfg.track!r}: expected auto (track detections only) or always")

        total = info["n_frames"] - int(cfg.start_frame)
        if cfg.get("max_frames"):
            total = min(total, int(cfg.max_frames)) if total > 0 else int(cfg.max_frames)
        drawer = FrameDrawer(cfg.viz)
        writer = None
        type_counts: Counter[str] = Counter()
        groups_seen: set[str] = set()
        persons_seen: set[int] = set()
        stage_ms: dict[str, list[float]] = {}
        n = 0
        t0 = _time.perf_counter()
        jsonl = out / "frames.jsonl"
        with open(jsonl, "w", encoding="utf-8") as fh:
            for pos, image in tqdm(frames, total=max(total, 0) or None, desc="pairint infer", unit="frame",
                                   disable=not cfg.progress):
                if cfg.get("max_frames") and n >= int(cfg.max_frames):
                    break
                t_det = _time.perf_counter()
                if detector is not None:
                    boxes, _ = detector.detect(image)
                    ids = None
                else:
                    ids, boxes = box_frames.get(pos, (np.zeros(0, np.int64), np.zeros((0, 4))))
                    ids = None if retrack else ids
                det_ms = (_time.perf_counter() - t_det) * 1e3
                result = pipeline.step(image, boxes, ids, time=pos / fps)
                result.index = pos  # the frame's position in the input (0-based), not the step count
                if detector is not None:
                    result.timings["detection"] = det_ms
                record = result.to_record()
                fh.write(json.dumps(record) + "\n")
                for k, v in result.timings.items():
                    stage_ms.setdefault(k, []).append(v)
                persons_seen.update(int(t) for t in result.track_ids)
                for g in result.groups:
                    groups_seen.add(g.group_id)
                    type_counts[g.type or "untyped"] += 1
                if cfg.write_video:
                    canvas = drawer.draw(image, result)
                    if writer is None:
                        writer = _video_writer(out / "annotated.mp4", fps, canvas.shape)
                    writer.write(canvas)
                n += 1
        elapsed = _time.perf_counter() - t0
        if writer is not None:
            writer.release()
        summary = {
            "input": str(cfg.input), "boxes": source, "frames": n, "fps_video": fps,
            "persons": len(persons_seen), "groups_seen": len(groups_seen),
            "group_type_counts": dict(sorted(type_counts.items())),  # group-frames per type
            "fps_measured": n / elapsed if elapsed > 0 else None,
            "stage_ms_median": {k: float(np.median(v)) for k, v in sorted(stage_ms.items())},
            "stage1_threshold": pipeline.threshold, "flow": pipeline.flow_config,
            "stage1": str(cfg.stage1), "stage2": str(cfg.stage2) if cfg.stage2 else None,
            "outputs": {"frames": str(jsonl), "video": str(out / "annotated.mp4") if cfg.write_video else None},
        }
        atomic_write_json(out / "summary.json", summary)
        return summary
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])


def _video_writer(path: Path, fps: float, shape) -> cv2.VideoWriter:
    h, w = shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"{path}: OpenCV cannot write an mp4v video here")
    return writer
