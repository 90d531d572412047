"""Per-frame pair featurizers shared by the cache builders (offline, scene by scene) and the streaming
Pipeline (online, frame by frame), so training and deployment compute features the same way.

Call ``update(...)`` on every frame of a sequence (it feeds the track history and keeps the previous
image), then ``features(...)`` for the pairs wanted in that frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from pairint.config import ConfigError, plain
from pairint.data.schema import TIME_EPS_S, DataError
from pairint.features.choices import resolved_auto
from pairint.features.flow import FlowEstimator, FlowField, camera_motion
from pairint.data.panorama import seam_period
from pairint.features.geometry import (STAGE1_FEATURE_NAMES, STAGE2_BOX_FEATURE_NAMES, horizontal_center_distance,
                                       stage1_pair_features, stage2_box_features)
from pairint.features.ground_plane import DEFAULT_HFOV_DEG, GroundPlaneEstimator
from pairint.features.motion import (FEATURE_NAMES, FEATURE_SETS, TRACK_FEATURE_NAMES, Stage2FeatureConfig, TrackHistory,
                                     pair_motion_features, pair_track_features)
from pairint.features.person_motion import (CAMERA_STILL_FEATURE, GROUND_CHECKED_FEATURE_NAMES, GROUND_VALID_FEATURE,
                                            LIMB_FEATURE_NAMES, RELATIVE_ASPECT_FEATURE_NAMES, PersonMotionConfig,
                                            PersonMotionTracker, limb_motion, pair_cue_names, symmetric_pair_terms)
from pairint.features.scale_free import (
    BOX_FEATURES,
    LEGACY_BOX_FEATURES,
    SCALE_FREE_FEATURE_NAMES,
    TimeClose,
    scale_free_pair_features,
)


class GroundTrackHistory:
    """Per-track ground positions over the last ``window_s`` seconds -> velocities in m/s (least-squares
    slope), for sources that give positions without velocities (boxes on an estimated ground plane).

    Positions estimated from boxes are kept as the boxes and placed with the plane's current fit when the
    velocities are read: positions placed by successive fits would read every refit as motion (a standing
    crowd "walking" at 10+ m/s when the fit replaces the prior)."""

    def __init__(self, window_s: float = 1.0, forget_s: float = 3.0, min_samples: int = 2,
                 min_span_s: float = 0.0) -> None:
        self.window_s, self.forget_s, self.min_samples = float(window_s), float(forget_s), int(min_samples)
        # a slope over less time is box jitter over a frame interval: velocity 0 until the samples span this
        self.min_span_s = float(min_span_s)
        self._tracks: dict[int, deque] = {}

    def __len__(self) -> int:
        return len(self._tracks)

    def update(self, time: float, ids: np.ndarray, ground: np.ndarray, boxes: np.ndarray | None = None) -> None:
        """One frame's ground positions (N, 2) metres of tracks ``ids``, and the (N, 4) boxes they were
        estimated from (None: positions given by the source, e.g. a 3D tracker)."""
        ground = np.asarray(ground, dtype=np.float64).reshape(-1, 2)
        b = np.full((len(ground), 4), np.nan) if boxes is None else np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        for tid, (x, y), box in zip(np.asarray(ids).tolist(), ground.tolist(), b.tolist()):
            track = self._tracks.setdefault(int(tid), deque())
            if track and track[-1][0] == time:
                track.pop()
            track.append((float(time), x, y, *box))
            while track and track[0][0] < time - self.window_s - TIME_EPS_S:
                track.popleft()
        for tid in [t for t, tr in self._tracks.items() if tr[-1][0] < time - self.forget_s - TIME_EPS_S]:
            del self._tracks[tid]

    def velocities(self, ids: np.ndarray, to_ground=None) -> np.ndarray:
        """(N, 2) m/s; ``to_ground`` (boxes (K, 4) -> (K, 2) metres: the plane's current fit) places the
        samples kept as boxes."""
        out = np.zeros((len(ids), 2))
        chosen = [(k, np.asarray(track, dtype=np.float64)) for k, tid in enumerate(np.asarray(ids).tolist())
                  if (track := self._tracks.get(int(tid))) is not None and len(track) >= self.min_samples
                  and track[-1][0] - track[0][0] >= self.min_span_s - TIME_EPS_S]
        placed: dict[int, np.ndarray] = {}
        boxed = [(k, s) for k, s in chosen if to_ground is not None and np.isfinite(s[:, 3:]).all()]
        if boxed:  # every track's kept boxes placed by one call of the current fit (this runs every frame)
            ground = np.asarray(to_ground(np.concatenate([s[:, 3:] for _, s in boxed])), dtype=np.float64)
            ends = np.cumsum([len(s) for _, s in boxed])
            placed = {k: g for (k, _), g in zip(boxed, np.split(ground, ends[:-1]))}
        for k, samples in chosen:
            t, x, y = samples[:, 0], samples[:, 1], samples[:, 2]
            if k in placed:
                x, y = placed[k].T
            dt = t - t.mean()
            denom = float((dt**2).sum())
            if denom > 0:
                out[k] = [(dt * (x - x.mean())).sum() / denom, (dt * (y - y.mean())).sum() / denom]
        return out


@dataclass(frozen=True)
class Stage1FeatureSet:
    """A registered Stage 1 feature set: what it needs and the columns it yields."""

    name: str
    description: str
    paper_geometry: bool = False  # the paper's 7-D vector (image-size normalised)
    track: bool = False  # pairint's track-motion cues (box heights per second)
    scale_free_box: bool = False  # gaps / distances / foot differences in box heights, height ratio, overlap
    image_motion: bool = False  # velocity difference (box heights / s) and heading alignment from box tracks
    ground: bool = False  # ground distance (m), ground velocity difference (m/s), heading alignment
    time_close: bool = False  # seconds the two have stayed close

    @property
    def needs_boxes(self) -> bool:
        """Whether its columns are read off person boxes (else ground positions are enough)."""
        return self.paper_geometry or self.track or self.scale_free_box or self.image_motion


STAGE1_FEATURE_SETS: dict[str, Stage1FeatureSet] = {}


def register_stage1_feature_set(fs: Stage1FeatureSet) -> Stage1FeatureSet:
    if fs.name in STAGE1_FEATURE_SETS:
        raise ValueError(f"Stage 1 feature set {fs.name!r} registered twice")
    STAGE1_FEATURE_SETS[fs.name] = fs
    return fs


for _fs in (
    Stage1FeatureSet("geometry", "the paper's 7-D box geometry (divided by image width / height)", paper_geometry=True),
    Stage1FeatureSet("geometry+track", "the paper's 7-D plus track-motion cues", paper_geometry=True, track=True),
    Stage1FeatureSet("scale_free", "box cues in box heights, image motion in box heights per second, time close",
                     scale_free_box=True, image_motion=True, time_close=True),
    Stage1FeatureSet("ground", "positions on the (estimated) ground plane: distance in metres, velocity "
                     "difference in m/s, heading alignment, time close", ground=True, time_close=True),
    Stage1FeatureSet("scale_free+ground", "scale_free and ground together", scale_free_box=True,
                     image_motion=True, ground=True, time_close=True),
):
    register_stage1_feature_set(_fs)


def stage1_feature_set(name: str) -> Stage1FeatureSet:
    if str(name) not in STAGE1_FEATURE_SETS:
        raise ValueError(f"stage 1 features.set={name!r}: expected one of {sorted(STAGE1_FEATURE_SETS)}")
    return STAGE1_FEATURE_SETS[str(name)]


class Stage1Featurizer:
    """Stage 1 pair features of the registered ``features.set`` (STAGE1_FEATURE_SETS).

    ``update(time, ids, boxes, ground=None, ground_velocity=None)`` once per frame: ``boxes`` (N, 4) pixels
    or None for ground-position-only sources; ``ground`` (N, 2) metres from a 3D tracker or the source
    (else, where the set needs it, estimated from the boxes by :class:`GroundPlaneEstimator` fitted online
    on this scene's boxes); ``ground_velocity`` (N, 2) m/s (else from the ground positions' history).
    """

    def __init__(self, features_cfg: DictConfig, motion_cfg: DictConfig | None = None):
        self.cfg = features_cfg
        self.spec = stage1_feature_set(features_cfg.set)
        self.names: list[str] = []
        if self.spec.paper_geometry:
            self.names += list(STAGE1_FEATURE_NAMES)
        if self.spec.track or self.spec.image_motion:
            if motion_cfg is None:
                raise ValueError(f"stage 1 features.set={features_cfg.set}: needs the track settings (motion_features)")
            self.motion_cfg = Stage2FeatureConfig.from_config({**plain(motion_cfg), "set": "both"}, "motion_features")
        if self.spec.track:
            wanted = list(features_cfg.get("track_columns") or TRACK_FEATURE_NAMES)
            unknown = sorted(set(wanted) - set(TRACK_FEATURE_NAMES))
            if unknown:
                raise ValueError(f"features.track_columns: unknown {unknown}; known: {list(TRACK_FEATURE_NAMES)}")
            self.track_cols = [TRACK_FEATURE_NAMES.index(n) for n in wanted]
            self.names += wanted
        # which box cues (features.box_columns); unset in checkpoints older than the log / aspect cues
        box_cols = features_cfg.get("box_columns")
        self.box_cols = tuple(LEGACY_BOX_FEATURES if box_cols is None else box_cols)
        unknown = sorted(set(self.box_cols) - set(BOX_FEATURES))
        if unknown:
            raise ValueError(f"features.box_columns: unknown {unknown}; known: {list(BOX_FEATURES)}")
        # kept apart: the paper's 7-D has a "v_overlap" column too
        self.scale_free_names = [n for n in SCALE_FREE_FEATURE_NAMES if self._wants(n)]
        # cues left out by name (features.exclude, as Stage 2's): an ablation without a feature set of its own
        exclude = [str(n) for n in (features_cfg.get("exclude") or ())]
        not_here = sorted(set(exclude) - set(self.scale_free_names))
        if not_here:
            raise ConfigError(f"features.exclude: {not_here} are not cues of stage 1 features.set={self.spec.name}; "
                              f"its cues that can be left out: {self.scale_free_names}")
        self.scale_free_names = [n for n in self.scale_free_names if n not in exclude]
        self.names += self.scale_free_names
        if not self.names:
            raise ConfigError(f"features.exclude leaves stage 1 features.set={self.spec.name} without a column")
        self._view: tuple | None = None  # (width, height, panoramic) of the last frame: another starts afresh
        self.reset()

    def _wants(self, name: str) -> bool:
        s = self.spec
        return ((s.scale_free_box and name in self.box_cols)
                or (s.image_motion and name == "velocity_diff_heights_per_s")
                or ((s.image_motion or s.ground) and name == "heading_alignment")
                # .get: checkpoints written before the key had no such column
                or ((s.image_motion or s.ground) and name == "still_count" and bool(self.cfg.get("still_count")))
                or (s.image_motion and name in ("closing_heights_per_s", "facing_min") and bool(self.cfg.get("approach")))
                or (s.ground and name in ("ground_distance_m", "ground_velocity_diff_mps"))
                or (s.time_close and name == "time_close_s"))

    def reset(self) -> None:
        c = self.cfg
        self.history = None
        if self.spec.track or self.spec.image_motion:
            self.history = TrackHistory.from_config(self.motion_cfg)
        # .get defaults: checkpoints written before these keys were declared in conf/stage1.yaml
        self.ground_plane = (GroundPlaneEstimator(body_height_m=float(c.get("body_height_m", 1.7)),
                                                  hfov_deg=float(c.get("hfov_deg", DEFAULT_HFOV_DEG)))
                             if self.spec.ground else None)
        # .get: checkpoints written before velocity_min_span_s read a slope from any two samples
        self.ground_history = (GroundTrackHistory(float(c.get("velocity_window_s", 1.0)),
                                                  min_span_s=float(c.get("velocity_min_span_s", 0.0)))
                               if self.spec.ground else None)
        self.time_close = (TimeClose(cap_s=float(c.get("time_close_cap_s", 10.0)),
                                     max_gap_s=float(c.get("time_close_gap_s", 1.0))) if self.spec.time_close else None)
        self._ground = self._ground_velocity = None

    def update(self, time: float, ids: np.ndarray, boxes: np.ndarray | None, ground: np.ndarray | None = None,
               ground_velocity: np.ndarray | None = None, width: float | None = None, height: float | None = None,
               panoramic: bool = False) -> None:
        """One frame. ``width`` / ``height`` (the image size) are needed to estimate ground positions from
        boxes when ``ground`` is not given. Another image size or panorama flag than the previous frame's starts
        afresh (:meth:`reset`): the histories' pixels are another image's."""
        if boxes is None and self.spec.needs_boxes:
            raise DataError(f"stage 1 features.set={self.spec.name} reads person boxes, and this source has none "
                             "(ground positions only, as eth_ucy): use features.set=ground")
        self._view = _new_view(self, width, height, panoramic)
        self._time, self._ids, self._boxes = float(time), ids, boxes
        if self.history is not None and boxes is not None:
            self.history.update(time, ids, boxes, period=seam_period(width, panoramic))
        if self.spec.ground:
            if ground is None:
                if boxes is None or width is None or height is None:
                    raise ValueError("ground features need ground positions, or boxes and the image size")
                self.ground_plane.update(boxes, width, height, panoramic)
                ground = self.ground_plane.ground_positions(boxes) if len(boxes) else np.zeros((0, 2))
                estimated = boxes
            else:
                estimated = None
            self._ground = np.asarray(ground, dtype=np.float64).reshape(-1, 2)
            self.ground_history.update(time, ids, self._ground, boxes=estimated)
            to_ground = self.ground_plane.ground_positions if estimated is not None else None
            self._ground_velocity = (np.asarray(ground_velocity, dtype=np.float64).reshape(-1, 2)
                                     if ground_velocity is not None else self.ground_history.velocities(ids, to_ground))

    def features(self, ia, ib, width: float, height: float, panoramic: bool) -> np.ndarray:
        ia, ib = np.asarray(ia, dtype=np.int64), np.asarray(ib, dtype=np.int64)
        cols = []
        if self.spec.paper_geometry:
            cols.append(stage1_pair_features(self._boxes, ia, ib, width, height, panoramic))
        if self.spec.track:
            vel, valid = self.history.velocities(self._ids)
            cols.append(pair_track_features(vel, valid, self._boxes, ia, ib, self.motion_cfg,
                                            period=seam_period(width, panoramic))[:, self.track_cols])
        if self.scale_free_names:
            cols.append(self._scale_free(ia, ib, width, panoramic, self.scale_free_names))
        return np.hstack(cols).astype(np.float32) if cols else np.zeros((len(ia), 0), np.float32)

    def _scale_free(self, ia, ib, width, panoramic, names) -> np.ndarray:
        s, c = self.spec, self.cfg
        vel = self.history.velocities(self._ids)[0] if s.image_motion and self.history is not None else None
        close_s = None
        if self.time_close is not None:
            if s.ground:  # close on the ground, in metres
                close = np.linalg.norm(self._ground[ia] - self._ground[ib], axis=1) < float(c.get("close_m", 2.0))
            else:  # close in the image, in mean box heights
                b = self._boxes
                mean_h = (b[ia, 3] + b[ib, 3]) / 2
                dist = np.hypot(horizontal_center_distance(b[ia, 0] + b[ia, 2] / 2, b[ib, 0] + b[ib, 2] / 2, width,
                                                           panoramic),
                                (b[ia, 1] + b[ia, 3]) - (b[ib, 1] + b[ib, 3]))
                close = dist / mean_h < float(c.get("close_heights", 1.5))
            keys = [(a, b) if a <= b else (b, a)  # unordered: the same run whichever person is listed first
                    for a, b in zip(self._ids[ia].tolist(), self._ids[ib].tolist())]
            close_s = self.time_close.update(self._time, keys, close)
        nf = scale_free_pair_features(
            self._boxes if s.scale_free_box or vel is not None else None, ia, ib, width=width, panoramic=panoramic,
            velocities_hps=vel, ground=self._ground if s.ground else None,
            ground_velocities=self._ground_velocity if s.ground else None, time_close_s=close_s)
        return np.stack([nf.column(n) for n in names], axis=1)


def stage2_plan(features_cfg: DictConfig) -> tuple[bool, bool, bool]:
    """(box geometry, flow motion, track motion) wanted by ``features.set`` and ``features.motion``."""
    chosen = resolved_auto({"set": str(features_cfg.set), "motion": str(features_cfg.motion)})
    fset, motion = chosen["set"], chosen["motion"]
    if fset not in ("geometry", "motion", "both", "none"):
        raise ValueError(f"features.set={fset!r}: expected geometry, motion, both or none (appearance only)")
    if motion not in ("flow", "track", "both"):
        raise ValueError(f"features.motion={motion!r}: expected flow, track or both")
    want_motion = fset in ("motion", "both")
    return (fset in ("geometry", "both"), want_motion and motion in ("flow", "both"),
            want_motion and motion in ("track", "both"))


def _new_view(featurizer, width, height, panoramic: bool) -> tuple | None:
    """The frame's (width, height, panoramic), after resetting ``featurizer`` where it differs from the previous
    frame's: track histories, ground planes and the previous image are in that image's pixels, and a box that
    moved by a change of resolution would read as motion. Unknown size (None): the view is kept."""
    if width is None or height is None:
        return featurizer._view
    view = (float(width), float(height), bool(panoramic))
    if featurizer._view not in (None, view):
        featurizer.reset()
    return view


# every column a Stage 2 vector can hold, whatever the feature set (features.exclude names some of them)
STAGE2_COLUMN_NAMES: tuple[str, ...] = tuple(dict.fromkeys(
    (*STAGE2_BOX_FEATURE_NAMES, *FEATURE_NAMES, *TRACK_FEATURE_NAMES, *GROUND_CHECKED_FEATURE_NAMES,
     GROUND_VALID_FEATURE, CAMERA_STILL_FEATURE, *LIMB_FEATURE_NAMES, *RELATIVE_ASPECT_FEATURE_NAMES)))


class Stage2Featurizer:
    """Stage 2 geometric-motion vector: box geometry (10-D positions 0, 1, 5, 6, 7), flow motion (2, 3, 4,
    8, 9; flow computed once per frame and shared by all its pairs), track motion, and (``person_motion.
    enabled``, with any motion) the per-person cues of :mod:`pairint.features.person_motion` as symmetric pair
    terms: ground speed in m/s and looming from the box tracks, limb motion and its periodicity from flow."""

    def __init__(self, features_cfg: DictConfig, flow_cfg: DictConfig | None):
        self.use_box, self.use_flow, self.use_track = stage2_plan(features_cfg)
        self.names: list[str] = list(STAGE2_BOX_FEATURE_NAMES) if self.use_box else []
        if self.use_flow:
            self.flow_cols = FEATURE_SETS["motion"]
            self.names += [FEATURE_NAMES[i] for i in self.flow_cols]
        if self.use_flow or self.use_track:
            # parsed once: the motion module validates the whole group (set is ours, so pin a valid one)
            self._parsed = Stage2FeatureConfig.from_config({**plain(features_cfg), "set": "both"})
        # the box terms' floor and clip: the motion config's where it is parsed, else the keys themselves
        if self.use_flow or self.use_track:
            self._box_eps, self._box_clamp = float(self._parsed.eps), tuple(self._parsed.clamp)
        else:
            self._box_eps = float(features_cfg.get("eps", 1e-5))
            self._box_clamp = tuple(float(v) for v in features_cfg.get("clamp", (-10.0, 10.0)))
        if self.use_track:
            self.names += list(TRACK_FEATURE_NAMES)
        # a features config without the section (a checkpoint trained before these cues existed): off
        section = plain(features_cfg).get("person_motion")
        self.person_cfg = PersonMotionConfig.from_config(section or {})
        self.use_person = section is not None and self.person_cfg.enabled and (self.use_flow or self.use_track)
        if self.use_person:
            self.names += list(pair_cue_names(self.person_cfg.track_cue_names))
            if self.person_cfg.ground_check:
                self.names.append(GROUND_VALID_FEATURE)
                if self.person_cfg.camera_check:
                    self.names.append(CAMERA_STILL_FEATURE)
            if self.use_flow:
                self.names += list(LIMB_FEATURE_NAMES)
        # columns left out by name (features.exclude): computed as usual, dropped from what features() returns.
        # A Stage 2 column this feature set does not compute is fine (no flow columns from box tracks alone)
        exclude = list(plain(features_cfg).get("exclude") or ())
        unknown = sorted(set(exclude) - set(STAGE2_COLUMN_NAMES))
        if unknown:
            raise ConfigError(f"features.exclude: {unknown} are not Stage 2 columns; they are: "
                              f"{list(STAGE2_COLUMN_NAMES)}")
        flags = sorted({GROUND_VALID_FEATURE, CAMERA_STILL_FEATURE} & set(exclude))
        if flags:  # augment.ground_dropout finds the ground columns by this flag
            raise ConfigError(f"features.exclude: {flags} are switched by features.person_motion.ground_check / "
                              "camera_check, not excluded")
        self._kept = (None if not exclude else
                      np.asarray([i for i, n in enumerate(self.names) if n not in exclude], dtype=np.intp))
        self.all_names = list(self.names)
        self.names = [n for n in self.names if n not in exclude]
        # camera_still is measured on the frames' flow, also for a model without flow features (frames are then
        # optional: without them, or without a flow config, nothing says the camera moves and the column is 1)
        self.camera_check = CAMERA_STILL_FEATURE in self.all_names and flow_cfg is not None
        # the scene-wide flag columns named above, in their order (features() fills them from the tracker)
        self._flags = [n for n in (GROUND_VALID_FEATURE, CAMERA_STILL_FEATURE) if n in self.all_names]
        self.needs_pixels = self.use_flow
        self.wants_pixels = self.use_flow or self.camera_check
        if self.wants_pixels:
            self._flow = FlowEstimator(flow_cfg)
        self._view: tuple | None = None  # (width, height, panoramic) of the last frame: another starts afresh
        self.reset()

    def reset(self) -> None:
        self.history = None
        if self.use_track:
            self.history = TrackHistory.from_config(self._parsed)
        self.person = PersonMotionTracker(self.person_cfg) if self.use_person else None
        self._prev_grey = self._grey = None  # working-scale grey images of the previous and this frame
        self._prev_time = self._time = None
        self._period = None  # the panorama's width while a 360-degree scene runs (seam_period)
        self._field = None  # this frame's flow, computed on first use and shared by every later call

    @property
    def has_previous(self) -> bool:
        return self._prev_time is not None

    def update(self, time: float, ids: np.ndarray, boxes: np.ndarray, image: np.ndarray | None = None,
               width: float | None = None, height: float | None = None, panoramic: bool = False,
               ego_pose=None, focal_px: float | None = None) -> None:
        """One frame. ``width`` / ``height`` (the image size; default: the image's) and ``panoramic`` (a
        360-degree cylindrical image) place the boxes on the ground plane for the person cues; ``ego_pose`` (the
        camera's odometry pose, :data:`pairint.data.schema.EGO_POSE_DOC`; None: unknown) makes their ground
        speed one over the ground where ``person_motion.odometry`` is on, and ``focal_px`` (the camera's focal
        length in pixels; None: unknown) scales their depths where ``person_motion.intrinsics`` is. Another image
        size or panorama flag than the previous frame's starts afresh (:meth:`reset`)."""
        if image is not None:  # the image's size where none is given
            width = image.shape[1] if width is None else width
            height = image.shape[0] if height is None else height
        self._view = _new_view(self, width, height, panoramic)
        self._prev_grey, self._prev_time = self._grey, self._time
        # converted now, once: the grey is kept as the next frame's previous one, and a caller may reuse its
        # image buffer for the next frame
        self._grey = self._flow.grey(image) if self.wants_pixels and image is not None else None
        self._time, self._ids, self._boxes = time, ids, boxes
        self._field = None
        self._period = seam_period(width, panoramic)
        if self.history is not None:
            self.history.update(time, ids, boxes, period=self._period)
        if self.person is not None:
            if width is None or height is None:
                raise ValueError("Stage 2 person-motion cues need the image size (width=, height=) or the image")
            prev_heights = self.person.previous_heights(ids, time, at=self._prev_time)
            self.person.update(time, ids, boxes, float(width), float(height),
                               limb=np.full((len(np.asarray(ids).reshape(-1)), 2), np.nan), panoramic=panoramic,
                               ego_pose=ego_pose, focal_px=focal_px)
            # every frame with images, not only those whose pairs get features: the training tables and a
            # pipeline that runs Stage 2 only where Stage 1 found pairs then keep the same windows
            field = self._frame_flow() if self.camera_check or self.use_flow else None
            if field is not None:
                dt = self._time - self._prev_time
                if self.camera_check:
                    self.person.set_camera_motion(camera_motion(field, dt))
                if self.use_flow:
                    self.person.set_limb(ids, limb_motion(field, boxes, prev_heights, dt, self.person_cfg))

    def _frame_flow(self) -> FlowField | None:
        """This frame's flow (computed once, shared by every cue that reads it); None without this frame's and
        the previous frame's image."""
        if self._field is None and self._prev_grey is not None and self._grey is not None:
            self._field = self._flow.grey_flow(self._prev_grey, self._grey, self._boxes)
        return self._field

    def features(self, ia, ib, image_height: float) -> np.ndarray:
        cols = []
        if self.use_box:
            cols.append(stage2_box_features(self._boxes, ia, ib, image_height, eps=self._box_eps,
                                            clamp=self._box_clamp, period=self._period))
        if self.use_flow:
            if self._prev_grey is None or self._grey is None:
                raise ValueError("flow motion features need this frame's and the previous frame's image")
            f10 = pair_motion_features(self._frame_flow(), self._boxes, ia, ib, self._time - self._prev_time, image_height,
                                       self._parsed, period=self._period)
            cols.append(f10[:, self.flow_cols])
        if self.history is not None:
            vel, valid = self.history.velocities(self._ids)
            cols.append(pair_track_features(vel, valid, self._boxes, ia, ib, self._parsed, period=self._period))
        if self.person is not None:
            ia, ib = np.asarray(ia, dtype=np.int64), np.asarray(ib, dtype=np.int64)
            cols.append(symmetric_pair_terms(self.person.track_values(self._ids), ia, ib))
            if self._flags:
                value = {GROUND_VALID_FEATURE: self.person.ground.reliable, CAMERA_STILL_FEATURE: self.person.camera_still}
                cols.append(np.tile([float(value[n]) for n in self._flags], (len(ia), 1)))
            if self.use_flow:
                cols.append(symmetric_pair_terms(self.person.limb_cues(self._ids), ia, ib))
        x = np.hstack(cols).astype(np.float32) if cols else np.zeros((len(ia), 0), np.float32)
        return x if self._kept is None else x[:, self._kept]
