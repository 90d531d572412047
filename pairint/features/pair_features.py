"""Per-frame pair featurizers shared by the cache builders (offline, scene by scene) and the streaming
Pipeline (online, frame by frame), so training and deployment compute features the same way.

Call ``update(...)`` on every frame of a sequence (it feeds the track history and keeps the previous
image), then ``features(...)`` for the pairs wanted in that frame.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from pairint.config import plain
from pairint.features.flow import FlowEstimator
from pairint.features.geometry import STAGE1_FEATURE_NAMES, STAGE2_BOX_FEATURE_NAMES, stage1_pair_features, stage2_box_features
from pairint.features.motion import (FEATURE_NAMES, FEATURE_SETS, TRACK_FEATURE_NAMES, Stage2FeatureConfig,
                                    TrackHistory, pair_motion_features, pair_track_features)


class Stage1Featurizer:
    """The paper's 7-D geometry, plus track-motion cues when ``features.set`` is ``geometry+track``."""

    def __init__(self, features_cfg: DictConfig, motion_cfg: DictConfig | None = None):
        parts = str(features_cfg.set).split("+")
        if parts[0] != "geometry" or not set(parts) <= {"geometry", "track"}:
            raise ValueError(f"stage 1 features.set={features_cfg.set!r}: expected geometry or geometry+track")
        self.use_track = "track" in parts
        if self.use_track:
            self.motion_cfg = Stage2FeatureConfig.from_config({**plain(motion_cfg), "set": "both"})
        self.names = list(STAGE1_FEATURE_NAMES)
        if self.use_track:
            wanted = list(features_cfg.get("track_columns") or TRACK_FEATURE_NAMES)
            unknown = sorted(set(wanted) - set(TRACK_FEATURE_NAMES))
            if unknown:
                raise ValueError(f"features.track_columns: unknown {unknown}; known: {list(TRACK_FEATURE_NAMES)}")
            self.track_cols = [TRACK_FEATURE_NAMES.index(n) for n in wanted]
            self.names += wanted
        self.reset()

    def reset(self) -> None:
        self.history = None
        if self.use_track:
            self.history = TrackHistory.from_config(self.motion_cfg)

    def update(self, time: float, ids: np.ndarray, boxes: np.ndarray) -> None:
        self._ids, self._boxes = ids, boxes
        if self.history is not None:
            self.history.update(time, ids, boxes)

    def features(self, ia, ib, width: float, height: float, panoramic: bool) -> np.ndarray:
        x = stage1_pair_features(self._boxes, ia, ib, width, height, panoramic)
        if self.history is None:
            return x
        vel, valid = self.history.velocities(self._ids)
        track = pair_track_features(vel, valid, self._boxes, ia, ib, self.motion_cfg)[:, self.track_cols]
        return np.hstack([x, track])


def stage2_plan(features_cfg: DictConfig) -> tuple[bool, bool, bool]:
    """(box geometry, flow motion, track motion) wanted by ``features.set`` and ``features.motion``."""
    fset, motion = str(features_cfg.set), str(features_cfg.motion)
    if motion == "auto":  # frames are at hand wherever a featurizer runs without a resolved dataset config
        motion = "flow"
    if fset not in ("geometry", "motion", "both", "none"):
        raise ValueError(f"features.set={fset!r}: expected geometry, motion, both or none (appearance only)")
    if motion not in ("flow", "track", "both"):
        raise ValueError(f"features.motion={motion!r}: expected flow, track or both")
    want_motion = fset in ("motion", "both")
    return (fset in ("geometry", "both"), want_motion and motion in ("flow", "both"),
            want_motion and motion in ("track", "both"))


class Stage2Featurizer:
    """Stage 2 geometric-motion vector: box geometry (10-D positions 0, 1, 5, 6, 7), flow motion (2, 3, 4,
    8, 9; flow computed once per frame and shared by all its pairs) and track motion, as configured."""

    def __init__(self, features_cfg: DictConfig, flow_cfg: DictConfig | None):
        self.use_box, self.use_flow, self.use_track = stage2_plan(features_cfg)
        self.names: list[str] = list(STAGE2_BOX_FEATURE_NAMES) if self.use_box else []
        if self.use_flow:
            self.flow_cols = FEATURE_SETS["motion"]
            self.names += [FEATURE_NAMES[i] for i in self.flow_cols]
        if self.use_flow or self.use_track:
            # parsed once: the motion module validates the whole group (set is ours, so pin a valid one)
            self._parsed = Stage2FeatureConfig.from_config({**plain(features_cfg), "set": "both"})
        if self.use_track:
            self.names += list(TRACK_FEATURE_NAMES)
        self.needs_pixels = self.use_flow
        if self.use_flow:
            self._flow = FlowEstimator(flow_cfg)
        self.reset()

    def reset(self) -> None:
        self.history = None
        if self.use_track:
            self.history = TrackHistory.from_config(self._parsed)
        self._prev_grey = self._grey = None  # working-scale grey images of the previous and this frame
        self._prev_time = self._time = None
        self._field = None  # this frame's flow, computed on first use and shared by every later call

    @property
    def has_previous(self) -> bool:
        return self._prev_time is not None

    def update(self, time: float, ids: np.ndarray, boxes: np.ndarray, image: np.ndarray | None = None) -> None:
        self._prev_grey, self._prev_time = self._grey, self._time
        # converted now, once: the grey is kept as the next frame's previous one, and a caller may reuse its
        # image buffer for the next frame
        self._grey = self._flow.grey(image) if self.use_flow and image is not None else None
        self._time, self._ids, self._boxes = time, ids, boxes
        self._field = None
        if self.history is not None:
            self.history.update(time, ids, boxes)

    def features(self, ia, ib, image_height: float) -> np.ndarray:
        cols = []
        if self.use_box:
            cols.append(stage2_box_features(self._boxes, ia, ib, image_height))
        if self.use_flow:
            if self._prev_grey is None or self._grey is None:
                raise ValueError("flow motion features need this frame's and the previous frame's image")
            if self._field is None:
                self._field = self._flow.grey_flow(self._prev_grey, self._grey, self._boxes)
            f10 = pair_motion_features(self._field, self._boxes, ia, ib, self._time - self._prev_time, image_height,
                                       self._parsed)
            cols.append(f10[:, self.flow_cols])
        if self.history is not None:
            vel, valid = self.history.velocities(self._ids)
            cols.append(pair_track_features(vel, valid, self._boxes, ia, ib, self._parsed))
        return np.hstack(cols).astype(np.float32) if cols else np.zeros((len(ia), 0), np.float32)
