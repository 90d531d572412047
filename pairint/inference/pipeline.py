"""Zero-shot inference: trained Stage 1 / Stage 2 models on a live stream (robots) or a video file.

:class:`Pipeline` is the streaming API. ``Pipeline.from_checkpoints(stage1, stage2)`` then, once per camera
frame, ``pipeline.step(frame_bgr, boxes, track_ids=None, time=None, ego_pose=None)`` returns a
:class:`FrameResult`: every pair's interaction probability, the groups (average linkage of the frame's pairs
cut at the Stage 1 threshold, or connected components of the pairs at or above it: the checkpoint's
``grouping``) with ids that stay the same while their members stay together, and each
grouped pair's interaction type from Stage 2. State is bounded: the featurizers keep a fixed-size track
history and the previous frame only, the tracker and the group-id registry forget what they have not seen for
a while.

Features are computed by the same featurizers training used (pairint.features.pair_features), with the
feature configuration stored in each checkpoint; only the flow backend / scale may be overridden (a
speed / accuracy trade-off; the result is logged), and the flow's direction is always the checkpoint's.
"""

from __future__ import annotations

import copy
import functools
import logging
import time as _time
from collections import Counter
from collections.abc import Mapping

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from pairint.config import check_ranges, check_renamed, load_config, plain
from pairint.data.grouping import average_linkage_probabilities, groups_of_index_pairs, stored_grouping
from pairint.data.panorama import seam_period
from pairint.data.schema import (BOX_MARGIN, INTERACTION_TYPES, DataError, check_frame, ego_pose_or_unknown,
                                 invalid_policy)
from pairint.features.appearance import build_backbone, extract_person_features
from pairint.features.flow import FlowConfig
from pairint.features.pair_features import Stage1Featurizer, Stage2Featurizer
from pairint.inference.results import FrameResult, GroupIds, GroupResult, PairResult
from pairint.inference.settings import PIPELINE_RANGES
from pairint.models.checkpoints import PRETRAINED, CheckpointError, load_stage1, load_stage2
from pairint.models.temporal_smoothing import StreamingPairSmoother
from pairint.perception.iou_tracker import IouTracker

log = logging.getLogger(__name__)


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
    flow = _plain_or_empty(cfg.get("flow"))
    # conf/flow's direction is a training setting: the Pipeline runs the Stage 2 checkpoint's own
    flow.pop("direction", None)
    out.flow = OmegaConf.create(flow)
    return out


def default_pipeline_config() -> DictConfig:
    """conf/infer.yaml's Pipeline settings (composed once per process: the package's conf does not change)."""
    return OmegaConf.create(copy.deepcopy(_default_pipeline_settings()))


@functools.lru_cache(maxsize=1)
def _default_pipeline_settings() -> dict:
    return plain(pipeline_config(load_config("infer", [])))


def completed_pipeline_config(cfg) -> DictConfig:
    """Hand-made Pipeline settings (a mapping) completed with conf/infer.yaml's defaults for the keys they leave
    out, as :meth:`Pipeline.from_checkpoints` completes its overrides: a missing ``panoramic`` is false rather
    than an error at the first frame, and the flow is infer's (DIS at half scale) unless given (``flow: null``:
    the checkpoint's own). Unknown keys are refused."""
    given = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(dict(cfg))
    return _merged_overrides(default_pipeline_config(), _plain_or_empty(given))


def _merged_overrides(cfg: DictConfig, overrides: Mapping) -> DictConfig:
    tracker = overrides.get("tracker")
    check_renamed([f"pipeline.{k}" for k in overrides]
                  + [f"pipeline.tracker.{k}" for k in (tracker if isinstance(tracker, Mapping) else ())], "Pipeline")
    unknown = sorted(set(overrides) - set(cfg.keys()))
    if unknown:
        raise ValueError(f"Pipeline: unknown settings {unknown}; known: {sorted(cfg.keys())}")
    return OmegaConf.merge(cfg, OmegaConf.create(dict(overrides)))  # type: ignore[return-value]


def _warn_on_focal_mismatch(featurizer, focal_px, panoramic: bool) -> None:
    """Warn once, when the pipeline is built, where the camera's focal length and what Stage 2 learned disagree:
    a model trained with person_motion.intrinsics but given no pipeline.focal_px, or a focal length the model
    does not read."""
    reads = featurizer.person is not None and featurizer.person_cfg.intrinsics and not panoramic
    if reads and focal_px is None:
        log.warning("Stage 2 was trained with the camera's focal length (features.person_motion.intrinsics) and "
                    "pipeline.focal_px is not set: it falls back to a %g-degree field of view (hfov_deg)",
                    featurizer.person_cfg.hfov_deg)
    elif focal_px is not None and not reads:
        log.warning("pipeline.focal_px=%g is not read: %s", float(focal_px),
                    "a panorama's focal length is its width / 2 pi" if panoramic else
                    "this Stage 2 was trained on the field-of-view prior (no features.person_motion.intrinsics)")


class StreamSkips:
    """Bad boxes / frames the pipeline left out under ``invalid=skip``, counted by reason; the first of each
    reason is logged (a stream has no end at which to log a summary)."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def add(self, reason: str, record: str) -> None:
        if reason not in self.counts:
            log.warning("Pipeline: skipping %s (pipeline.invalid=skip; Pipeline.skipped counts them). First: %s",
                        reason, record)
        self.counts[reason] += 1


def _check_feature_names(kind: str, model, names: list[str], dim_key: str, features_set) -> None:
    """The checkpoint's feature names (and input width) must be what the featurizer built from its own training
    config computes now: a renamed or re-ordered feature would feed the network the wrong columns."""
    source = getattr(model, "checkpoint_file", None) or f"the {kind} model"
    stored = model.hparams.get("feature_names") or model.extra.get("feature_names")
    if stored is not None and list(stored) != list(names):
        missing = [n for n in stored if n not in names]
        extra = [n for n in names if n not in stored]
        detail = (f"missing here {missing}, new here {extra}" if missing or extra else "the same names in another order")
        raise CheckpointError(f"checkpoint={source}: {kind} was trained on features {list(stored)}; this pairint's "
                              f"featurizer for features.set={features_set} computes {list(names)} ({detail}); "
                              "retrain it with this version")
    net = model.hparams.get("net") or {}  # the injected network's build config (older files: top-level hparams)
    dim = model.hparams.get(dim_key, net.get(dim_key, net.get("in_dim")))
    if dim is not None and int(dim) != len(names):
        raise CheckpointError(f"checkpoint={source}: {kind} takes {int(dim)} features ({dim_key}) but its feature "
                              f"config gives {len(names)} ({names}); retrain it with this version")


# -------------------------------------------------------------------------------------------- pipeline
class Pipeline:
    """Stage 1 -> groups -> Stage 2 on one frame at a time (see the module docstring).

    Build with :meth:`from_checkpoints` (or pass loaded modules). ``cfg`` is the pipeline settings
    (``conf/infer.yaml`` ``pipeline:`` with ``flow``; keys left out take those defaults, ``flow: null`` the
    checkpoint's own flow): ``threshold`` (null: the checkpoint's, chosen on val),
    ``smoothing_s`` (causal mean of a pair's Stage 1 probability over its last seconds; null: the
    checkpoint's window, whose threshold was chosen on val), ``type_smoothing_s`` (the same for the Stage 2
    type probabilities; null: the Stage 2 checkpoint's), ``panoramic``,
    ``image_width`` / ``image_height`` (null: the frame's; another size only for a model that reads no pixels,
    e.g. a robot passing a placeholder frame with its boxes), ``focal_px`` (the camera's focal length in pixels,
    for Stage 2 models trained with ``features.person_motion.intrinsics``; null: their field-of-view prior),
    ``fps`` (for ``time=None``), ``min_group_size``, ``type_every_pair`` (Stage 2 also scores the pairs Stage 1
    keeps apart, for an offline pass: :mod:`pairint.inference.offline`),
    ``group_memory_s``, ``tracker`` and ``flow`` (keys merged over the checkpoint's flow config).

    Speed: the networks are tiny, so run torch with one intra-op thread (``torch.set_num_threads(1)``, as
    ``pairint infer`` does from ``threads.torch``); more threads only add wake-up latency.
    """

    def __init__(self, stage1, stage2=None, cfg: DictConfig | None = None, backbone=None) -> None:
        cfg = default_pipeline_config() if cfg is None else completed_pipeline_config(cfg)
        check_ranges(cfg, PIPELINE_RANGES, where="Pipeline settings (conf/infer.yaml pipeline:)")
        self.cfg = cfg
        self.invalid = invalid_policy(cfg.get("invalid"), "pipeline.invalid")
        self.box_margin = float(BOX_MARGIN if cfg.get("box_margin") is None else cfg.box_margin)
        self.restart_after_s = None if cfg.get("restart_after_s") is None else float(cfg.restart_after_s)
        self.skipped = StreamSkips()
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
        _check_feature_names("Stage 1", stage1, self.stage1_featurizer.names, "in_dim", c1["features"].get("set"))
        temporal = stage1.extra.get("temporal") or {"window_s": 0.0, "thresholds": {0.0: stage1.threshold}}
        self.window_s = float(temporal["window_s"] if cfg.get("smoothing_s") is None else cfg.smoothing_s)
        if self.window_s < 0:
            raise ValueError(f"smoothing_s must be >= 0 seconds, got {self.window_s}")
        self.threshold = self._threshold(cfg.get("threshold"), temporal)
        # the grouping the thresholds were chosen with (checkpoints before the key: connected components)
        self.grouping = stored_grouping(temporal, "Stage 1 model: its grouping")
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
            # which frame the flow is laid out on is part of what the model learned (its statistics read the flow
            # inside the boxes), not a speed setting: always the checkpoint's (forward before the key existed)
            self.flow_config["direction"] = trained_flow.get("direction", "forward")
            if override.get("direction", self.flow_config["direction"]) != self.flow_config["direction"]:
                raise ValueError(f"flow direction {override['direction']!r}: the Stage 2 model was trained on "
                                 f"{self.flow_config['direction']} flow, and its motion features read the flow laid "
                                 "out that way; train a model with that flow.direction instead")
            try:
                FlowConfig.from_config(self.flow_config)  # checked even where the model reads no pixels
                # builds its flow estimator now, so a bad flow config fails here, not on the second frame
                self.stage2_featurizer = Stage2Featurizer(OmegaConf.create(c2["features"]),
                                                          OmegaConf.create(self.flow_config))
            except (KeyError, ValueError) as exc:
                raise ValueError(f"Stage 2 model: its training feature / flow config (with the overrides) does not "
                                 f"fit this version of pairint ({exc}); retrain it or fix the override") from exc
            if self.stage2_featurizer.wants_pixels and override and \
                    self.flow_config != {**trained_flow, "direction": self.flow_config["direction"]}:
                log.warning("flow: backend %s at scale %s, Stage 2 was trained on %s at scale %s (motion features "
                            "may shift)", self.flow_config.get("backend"), self.flow_config.get("scale"),
                            trained_flow.get("backend"), trained_flow.get("scale"))
            _check_feature_names("Stage 2", stage2, self.stage2_featurizer.names, "spatial_dim",
                                 c2["features"].get("set"))
            _warn_on_focal_mismatch(self.stage2_featurizer, cfg.get("focal_px"), bool(cfg.get("panoramic")))
            person_dim = stage2.person_dim
            if person_dim:
                self.backbone = backbone if backbone is not None else self._backbone(c2, cfg)
                self.backbone_cfg = OmegaConf.create({**c2.get("backbone", {}), **_non_null(_plain_or_empty(cfg.get("backbone")))})
        self.tracker = IouTracker.from_config(cfg.tracker, invalid=self.invalid, skips=self.skipped)
        # the featurizers' track histories hold a fixed number of tracks (the checkpoints' features.track.max_tracks)
        limits = [f.history.max_tracks for f in (self.stage1_featurizer, self.stage2_featurizer)
                  if f is not None and getattr(f, "history", None) is not None]
        self.max_persons = min(limits) if limits else None
        self.group_ids = GroupIds(float(cfg.group_memory_s))
        self.min_group_size = int(cfg.min_group_size)
        self.fps = float(cfg.fps) if cfg.get("fps") else None
        # Stage 2 also scores the pairs Stage 1 keeps apart (PairResult.frame_type_probabilities), for an offline
        # pass whose centred decisions may group them; the streaming output is the same either way
        self.type_every_pair = bool(cfg.get("type_every_pair", False))
        self.stream = -1  # reset() starts stream 0
        self.reset()

    # ----------------------------------------------------------------------------------------- building
    @classmethod
    def from_checkpoints(cls, stage1_path, stage2_path=None, **overrides) -> Pipeline:
        """Load the two stages from ``best.ckpt`` files; ``overrides`` replace pipeline settings of
        ``conf/infer.yaml`` (e.g. ``threshold=0.6``, ``flow={"backend": "dis", "scale": 0.5}``,
        ``smoothing_s=1.0``, ``tracker={"confirm_hits": 2}``)."""
        return cls._loaded(stage1_path, stage2_path, overrides, ("stage1_path", "stage2_path"))

    @classmethod
    def _loaded(cls, stage1_path, stage2_path, overrides: dict, keys: tuple[str, str]) -> Pipeline:
        cfg = _merged_overrides(default_pipeline_config(), overrides)
        stage1 = load_stage1(stage1_path, key=keys[0])  # an error names what the caller gave
        stage2 = load_stage2(stage2_path, key=keys[1]) if stage2_path else None
        return cls(stage1, stage2, cfg)

    @classmethod
    def from_pretrained(cls, **overrides) -> Pipeline:
        """The default models shipped inside the package (trained on the mix of datasets; see
        pairint/models/pretrained/MODEL_CARD.md), with pipeline ``overrides`` as in :meth:`from_checkpoints`."""
        return cls._loaded(PRETRAINED, PRETRAINED, overrides, ("pretrained", "pretrained"))  # as stage1=pretrained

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
        bcfg = {**c2.get("backbone", {}), **_non_null(_plain_or_empty(cfg.get("backbone")))}
        if not bcfg.get("pretrained", True):
            # random weights are drawn afresh: they are not the ones Stage 2 saw in training
            log.warning("Stage 2 was trained on a backbone with random weights; the appearance features here "
                        "come from new random weights and do not match (use it for timing only)")
        return build_backbone(bcfg)

    def reset(self) -> None:
        """Forget everything (a new scene or camera); track and group ids go on counting, never given out twice."""
        self.stage1_featurizer.reset()
        if self.stage2_featurizer is not None:
            self.stage2_featurizer.reset()
        self.tracker.reset()
        self.group_ids.reset()
        self._smooth = StreamingPairSmoother(self.window_s)
        self._type_smooth = StreamingPairSmoother(self.type_window_s)  # all classes of a pair in one history
        self._count = 0
        self._last_time: float | None = None
        self._clock0: float | None = None
        # which stream since the Pipeline was made: each reset starts the next (an offline pass never averages
        # across one, even where the caller's clock runs on)
        self.stream += 1

    def state_size(self) -> dict[str, int]:
        """How much streaming state is held (all bounded): tracks, track histories, smoothed pairs, group ids."""
        s2 = self.stage2_featurizer
        return {
            "tracker_tracks": len(self.tracker),
            "stage1_history_tracks": len(self.stage1_featurizer.history) if self.stage1_featurizer.history else 0,
            "stage2_history_tracks": len(s2.history) if s2 is not None and s2.history is not None else 0,
            "smoothed_pairs": len(self._smooth),
            "smoothed_typed_pairs": len(self._type_smooth),
            "group_ids": len(self.group_ids),
        }

    # ------------------------------------------------------------------------------------------- step
    def step(self, frame_bgr: np.ndarray, boxes, track_ids=None, time: float | None = None,
             ego_pose=None) -> FrameResult:
        """Process one frame: ``boxes`` (N, 4 x, y, w, h pixels) of the persons in ``frame_bgr``, with their
        ``track_ids`` (integers >= 0; None: track them here with the IoU tracker; only confirmed tracks are reported),
        ``time`` in seconds (None: frame count / ``fps``, or the wall clock when ``fps`` is not set) and, on a
        robot, ``ego_pose``: the camera's pose from odometry (:data:`pairint.data.schema.EGO_POSE_DOC`), which
        makes Stage 2's ground speeds speeds over the ground rather than relative to the moving robot (models
        trained with ``features.person_motion.odometry``; None: the camera is taken to stand still)."""
        t_start = _time.perf_counter()
        timings: dict[str, float] = {}
        where = f"Pipeline.step frame {self._count}"
        if ego_pose is not None:
            # one odometry glitch (NaN, inf, a position out of range) under invalid=skip: this frame's camera pose
            # is unknown, and the stream goes on
            ego_pose, problem = ego_pose_or_unknown(ego_pose, where, self.invalid)
            if problem is not None:
                self.skipped.add("ego poses that are not finite or out of range (taken as unknown)", problem)
        image = np.asarray(frame_bgr)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"{where}: frame must be an HxWx3 uint8 BGR image, got {image.shape} {image.dtype}")
        height = float(self.cfg.get("image_height") or image.shape[0])
        width = float(self.cfg.get("image_width") or image.shape[1])
        if (width, height) != (image.shape[1], image.shape[0]) and self.reads_pixels:
            # flow and crops are read at the boxes' coordinates: boxes of another size would miss the persons
            raise ValueError(f"{where}: pipeline.image_width x image_height is {width:g}x{height:g} but the frame "
                             f"is {image.shape[1]}x{image.shape[0]}, and the Stage 2 model reads the frame's pixels "
                             "(flow / crops) at the boxes; give frames of that size or leave both null")
        checked = self._checked_input(boxes, track_ids, time, width, height, where)
        if checked is None:  # the whole frame is bad and invalid=skip: nothing seen, no state changed
            result = FrameResult(self._count, self._last_time or 0.0, np.zeros(0, np.int64), np.zeros((0, 4)), [], [],
                                 {"total": (_time.perf_counter() - t_start) * 1e3}, dropped=True, stream=self.stream)
            self._count += 1
            return result
        boxes, ids, now = checked
        if track_ids is None:
            t = _time.perf_counter()
            ids, rows = self.tracker.update(boxes, now, seam_period(width, bool(self.cfg.panoramic)))
            boxes = boxes[rows]
            timings["tracking"] = (_time.perf_counter() - t) * 1e3
        order = np.argsort(ids, kind="stable")  # pairs i < j in track-id order, as the training tables
        ids, boxes = ids[order], boxes[order]
        n = len(ids)
        ia, ib = np.triu_indices(n, k=1)

        t = _time.perf_counter()
        f1 = self.stage1_featurizer
        f1.update(now, ids, boxes, width=width, height=height, panoramic=bool(self.cfg.panoramic))
        x1 = f1.features(ia, ib, width, height, bool(self.cfg.panoramic)) if len(ia) else None
        timings["stage1_features"] = (_time.perf_counter() - t) * 1e3
        t = _time.perf_counter()
        frame_prob = self.stage1_probabilities(x1) if x1 is not None else np.zeros(0)
        timings["stage1"] = (_time.perf_counter() - t) * 1e3
        t = _time.perf_counter()
        prob = self._smooth.update(now, ids[ia], ids[ib], frame_prob)
        together, comps = self.grouped(ids, ia, ib, prob)
        group_ids = self.group_ids.assign(comps, now)
        timings["grouping"] = (_time.perf_counter() - t) * 1e3

        type_prob, frame_type_prob = self._stage2(image, ids, boxes, ia, ib, together, now, height, timings, ego_pose)
        pairs = [PairResult.typed(ids[ia[k]], ids[ib[k]], prob[k], together[k], type_prob.get(k),
                                  frame_probability=float(frame_prob[k]), frame_type_probabilities=frame_type_prob.get(k))
                 for k in range(len(ia))]
        groups = [GroupResult.typed(gid, members, [type_prob[k] for k in type_prob
                                                   if int(ids[ia[k]]) in members and int(ids[ib[k]]) in members])
                  for gid, members in zip(group_ids, comps)]
        timings["total"] = (_time.perf_counter() - t_start) * 1e3
        result = FrameResult(self._count, now, ids, boxes, pairs, groups, timings, stream=self.stream)
        self._count += 1
        return result

    def stage1_probabilities(self, x: np.ndarray) -> np.ndarray:
        """Calibrated P(together) of each row of Stage 1 features: ``Stage1Predictor.predict_proba`` without its
        per-call ``eval()`` (the module is put in eval mode once, in the constructor)."""
        return self.stage1.calibration.from_logits(self.stage1.together_logits(x))

    def stage2_probabilities(self, spatial: torch.Tensor, app_a=None, app_b=None) -> np.ndarray:
        """(M, 3) type probabilities: ``Stage2Predictor.predict_proba`` without its per-call ``eval()``."""
        with torch.inference_mode():
            return torch.softmax(self.stage2(spatial, app_a, app_b), -1).numpy().astype(np.float64)

    def grouped(self, ids: np.ndarray, ia: np.ndarray, ib: np.ndarray, prob: np.ndarray) -> tuple[np.ndarray, list[set[int]]]:
        """(together mask, groups): pairs at or above the threshold, and the connected components they form
        with at least ``min_group_size`` members. With the checkpoint's ``grouping: average``, the threshold
        applies to the frame's average-linkage probabilities: a pair is together when it is in one group."""
        linked = average_linkage_probabilities(len(ids), ia, ib, prob) if self.grouping == "average" else prob
        together = linked >= self.threshold
        return together, groups_of_index_pairs(ids, ia[together], ib[together], self.min_group_size)

    @property
    def reads_pixels(self) -> bool:
        """Whether Stage 2 reads the frame's pixels (flow, the camera check, appearance crops)."""
        f2 = self.stage2_featurizer
        return self.backbone is not None or (f2 is not None and f2.wants_pixels)

    @property
    def skipped_counts(self) -> dict[str, int]:
        """Boxes / frames left out under ``invalid=skip`` since construction, by reason."""
        return dict(self.skipped.counts)

    def _checked_input(self, boxes, track_ids, time, width: float, height: float, where: str):
        """(boxes, track ids or None, time) of the frame's valid persons, checked by
        :func:`pairint.data.schema.check_frame` (finite boxes of positive size inside the frame grown by
        ``box_margin``, unique ids, a finite time after the previous frame's); None for a frame dropped whole
        under ``invalid=skip``. Under "error" the first problem is a DataError naming the frame and box."""
        try:
            arr = np.asarray(boxes, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: boxes must be an (N, 4) array of x, y, w, h numbers ({exc})") from exc
        if arr.size == 0:
            arr = np.zeros((0, 4), dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 4:
            raise ValueError(f"{where}: boxes must be an (N, 4) array of x, y, w, h, got shape {arr.shape}")
        if track_ids is None:
            ids = None
            check_ids = np.arange(len(arr))  # the tracker gives the ids: nothing to check yet
        else:
            try:
                ids = np.asarray(track_ids).reshape(-1)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where}: track_ids must be N integers ({exc})") from exc
            if len(ids) != len(arr):
                raise ValueError(f"{where}: {len(ids)} track ids for {len(arr)} boxes")
            if len(ids) and not np.issubdtype(ids.dtype, np.integer):
                raise ValueError(f"{where}: track_ids must be integers, got {ids.dtype}")
            if len(ids) and ids.dtype == np.uint64 and int(ids.max()) > np.iinfo(np.int64).max:
                # int64 would wrap it to a negative id: another person's, or an untracked detection's
                raise ValueError(f"{where}: track id {int(ids.max())} does not fit a 64-bit signed integer")
            ids = ids.astype(np.int64)
            if len(ids) and int(ids.min()) < 0:  # every frame's -1s would be new persons: no track, no motion
                raise ValueError(f"{where}: track id {int(ids.min())}: ids must be >= 0; negative ids mark "
                                 "untracked detections (a det.txt's -1), so pass track_ids=None and the pipeline's "
                                 "tracker links them")
            if self.invalid == "error" and len(np.unique(ids)) != len(ids):
                raise DataError(f"{where}: duplicate track ids {sorted(ids.tolist())[:20]}")
            check_ids = ids
        now = self._clock(time, where)
        if (self.invalid == "skip" and self.restart_after_s is not None and self._last_time is not None
                and now <= self._last_time - self.restart_after_s):
            # a replayed log or a clock reset: skipping every later frame as "not after the previous one"
            # would blank the stream for good, so it starts afresh (under "error" check_frame raises)
            log.warning("%s: time %.3f s is %.3f s before the previous frame's: a new sequence (pipeline.restart_"
                        "after_s=%g); the pipeline starts afresh", where, now, self._last_time - now, self.restart_after_s)
            self.skipped.add("restarts after the time jumped back", f"{where}: {now:g} s after {self._last_time:g} s")
            self.reset()
            now = self._clock(time, where)
        keep = check_frame(arr, check_ids, now, width, height, where, prev_time=self._last_time,
                           box_margin=self.box_margin, invalid=self.invalid, skips=self.skipped,
                           margin_key="pipeline.box_margin")
        if keep is None:
            return None
        if self.max_persons is not None and keep.sum() > self.max_persons:
            detail = (f"{int(keep.sum())} persons in one frame, more than the {self.max_persons} the checkpoints' "
                      "track history holds (features.track.max_tracks)")
            if self.invalid == "error":
                raise DataError(f"{where}: {detail}; pipeline.invalid=skip keeps the first {self.max_persons}")
            for i in np.flatnonzero(keep)[self.max_persons:]:
                self.skipped.add("persons past the track history's max_tracks", f"{where} box {i}: {detail}")
                keep[i] = False
        self._last_time = now
        return arr[keep], (ids[keep] if ids is not None else None), now

    def _clock(self, time: float | None, where: str) -> float:
        """The frame's time in seconds: the given one, else frame count / fps, else the wall clock."""
        if time is None:
            if self.fps:
                return self._count / self.fps
            self._clock0 = _time.monotonic() if self._clock0 is None else self._clock0
            return _time.monotonic() - self._clock0
        if isinstance(time, (bool, np.bool_)):
            raise ValueError(f"{where}: time must be a number of seconds, got {time!r}")
        try:
            return float(time)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: time must be a number of seconds, got {time!r}") from exc

    def _stage2(self, image, ids, boxes, ia, ib, together, now, height, timings,
                ego_pose=None) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
        """Stage 2 type probabilities keyed by pair index: (the together-pairs', smoothed over the type window
        when that is on; this frame's unsmoothed ones, of every pair under ``type_every_pair``, else of the
        together-pairs). Both empty when Stage 2 is off or cannot run yet: flow features need a previous frame."""
        f2 = self.stage2_featurizer
        if f2 is None:
            return {}, {}
        t = _time.perf_counter()
        f2.update(now, ids, boxes, image if f2.wants_pixels else None,
                  width=float(self.cfg.get("image_width") or image.shape[1]), height=height,
                  panoramic=bool(self.cfg.panoramic), ego_pose=ego_pose, focal_px=self.cfg.get("focal_px"))
        sel = np.flatnonzero(together)
        apart = np.flatnonzero(~together) if self.type_every_pair else np.zeros(0, np.int64)
        if (len(sel) == 0 and len(apart) == 0) or (f2.use_flow and not f2.has_previous):
            timings["stage2_update"] = (_time.perf_counter() - t) * 1e3  # no features (and no flow) this frame
            return {}, {}
        timings["stage2_features"] = (_time.perf_counter() - t) * 1e3
        # the together-pairs in one batch of their own, exactly as the stream without type_every_pair: float32
        # products depend on the batch, and the stream's output must not depend on what else is scored
        frame_probs = self._type_probabilities(image, ids, boxes, ia[sel], ib[sel], height, timings)
        t = _time.perf_counter()
        probs = frame_probs
        if self.type_window_s > 0 and len(sel):  # as evaluated: each class averaged over the pair's last seconds as a typed pair
            ta, tb = ids[ia[sel]], ids[ib[sel]]
            probs = self._type_smooth.update(now, ta, tb, probs)
        timings["stage2"] += (_time.perf_counter() - t) * 1e3
        frame = {int(k): frame_probs[i] for i, k in enumerate(sel)}
        if len(apart):  # for the offline pass only, after the stream's own
            frame.update({int(k): p for k, p in zip(apart, self._type_probabilities(image, ids, boxes, ia[apart],
                                                                                   ib[apart], height, timings))})
        return {int(k): probs[i] for i, k in enumerate(sel)}, frame

    def _type_probabilities(self, image, ids, boxes, ia, ib, height, timings) -> np.ndarray:
        """(M, 3) unsmoothed Stage 2 type probabilities of the pairs (ia, ib) of this frame (after the
        featurizer's update); the time each part takes is added to ``timings``."""
        n_types = len(INTERACTION_TYPES)
        for key in ("stage2_features", "stage2"):
            timings.setdefault(key, 0.0)
        if len(ia) == 0:
            return np.zeros((0, n_types))
        t = _time.perf_counter()
        x2 = torch.from_numpy(self.stage2_featurizer.features(ia, ib, height))
        timings["stage2_features"] += (_time.perf_counter() - t) * 1e3
        app_a = app_b = None
        if self.backbone is not None:
            t = _time.perf_counter()
            need = np.unique(np.concatenate([ia, ib]))  # crops of these pairs' persons only, once each
            feats = extract_person_features(self.backbone, [(image, boxes[need])],
                                            int(self.backbone_cfg.get("batch_size", 64)),
                                            padding=float(self.backbone_cfg.crop_padding))
            row = np.full(len(ids), -1)
            row[need] = np.arange(len(need))
            app_a, app_b = torch.from_numpy(feats[row[ia]]), torch.from_numpy(feats[row[ib]])
            timings["appearance"] = timings.get("appearance", 0.0) + (_time.perf_counter() - t) * 1e3
        t = _time.perf_counter()
        probs = self.stage2_probabilities(x2, app_a, app_b)
        timings["stage2"] += (_time.perf_counter() - t) * 1e3
        return probs
