"""The per-frame featurizers shared by training tables and the streaming pipeline (pairint.features.pair_features):
on the last of several frames whose persons move at different, changing speeds, every column equals what
the underlying feature functions give for that frame, so a zeroed, stale or swapped source cannot pass."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pairint.features.flow import dense_flow
from pairint.features.geometry import stage1_pair_features, stage2_box_features
from pairint.features.motion import (
    FEATURE_NAMES,
    TRACK_FEATURE_NAMES,
    Stage2FeatureConfig,
    TrackHistory,
    pair_motion_features,
    pair_track_features,
)
from pairint.features.pair_features import Stage1Featurizer, Stage2Featurizer

CONF = Path(__file__).resolve().parents[1] / "pairint" / "conf"
FPS = 10.0


@pytest.fixture(scope="module")
def motion_cfg():
    # the person-motion cues (ground plane, needs the image size) are tested in test_person_motion.py
    return OmegaConf.merge(OmegaConf.load(CONF / "features" / "stage2.yaml"), {"person_motion": {"enabled": False}})


def walking_frames(n: int = 8):
    """(time, ids, boxes) per frame: three persons, each at its own speed; on the last frame person 5
    turns back and person 9 stops, so a featurizer one frame behind gives other values."""
    ids = np.array([2, 5, 9])
    frames = []
    pos = np.array([[20.0, 30.0], [80.0, 40.0], [140.0, 35.0]])
    vel = np.array([[1.0, 0.0], [3.0, 0.5], [-2.0, 1.0]])  # px per frame
    for k in range(n):
        if k == n - 1:
            vel = np.array([[1.0, 0.0], [-3.0, 0.5], [0.0, 0.0]])
        pos = pos + vel
        size = np.array([[20.0, 50.0], [24.0, 60.0], [18.0 + k, 45.0 + 2 * k]])  # person 9 comes closer
        frames.append((k / FPS, ids, np.hstack([pos, size])))
    return frames


def independent_track(frames, motion_cfg, ia, ib):
    history = TrackHistory.from_config(motion_cfg)
    for t, ids, boxes in frames:
        history.update(t, ids, boxes)
    vel, valid = history.velocities(frames[-1][1])
    assert valid.all()
    return pair_track_features(vel, valid, frames[-1][2], ia, ib, motion_cfg)


PAIRS = (np.array([0, 0, 1]), np.array([1, 2, 2]))


@pytest.mark.parametrize("track_columns", [None, ["track_velocity_diff"]])
def test_stage1_featurizer_matches_geometry_and_track_of_the_last_frame(motion_cfg, track_columns):
    feat = Stage1Featurizer(OmegaConf.create({"set": "geometry+track", "track_columns": track_columns}), motion_cfg)
    frames = walking_frames()
    for t, ids, boxes in frames:
        feat.update(t, ids, boxes)
    ia, ib = PAIRS
    got = feat.features(ia, ib, 320.0, 240.0, False)
    geometry = stage1_pair_features(frames[-1][2], ia, ib, 320.0, 240.0, False)
    cols = [TRACK_FEATURE_NAMES.index(c) for c in (track_columns or TRACK_FEATURE_NAMES)]
    track = independent_track(frames, motion_cfg, ia, ib)[:, cols]
    np.testing.assert_allclose(got, np.hstack([geometry, track]), rtol=1e-6, atol=1e-6)
    assert np.abs(geometry).sum() > 0 and np.abs(track).sum() > 0
    # one frame behind would differ: the turn and the stop change the track columns
    behind = independent_track(frames[:-1], motion_cfg, ia, ib)[:, cols]
    assert not np.allclose(track, behind, atol=1e-3)


def test_stage2_featurizer_matches_box_geometry_and_track_of_the_last_frame(motion_cfg):
    feat = Stage2Featurizer(OmegaConf.merge(motion_cfg, {"set": "both", "motion": "track"}), None)
    frames = walking_frames()
    for t, ids, boxes in frames:
        feat.update(t, ids, boxes)
    ia, ib = PAIRS
    got = feat.features(ia, ib, 240.0)
    geometry = stage2_box_features(frames[-1][2], ia, ib, 240.0)
    track = independent_track(frames, motion_cfg, ia, ib)
    np.testing.assert_allclose(got, np.hstack([geometry, track]), rtol=1e-6, atol=1e-6)
    assert np.abs(geometry).sum() > 0 and len(np.unique(track[:, TRACK_FEATURE_NAMES.index("track_mean_speed")])) == 3
    swapped = feat.features(ib, ia, 240.0)  # pair features are symmetric: (B, A) gives (A, B)
    np.testing.assert_allclose(swapped, got, rtol=1e-6, atol=1e-6)


def test_stage2_featurizer_reset_forgets_the_previous_scene(motion_cfg):
    feat = Stage2Featurizer(OmegaConf.merge(motion_cfg, {"set": "motion", "motion": "track"}), None)
    for t, ids, boxes in walking_frames():
        feat.update(t, ids, boxes)
    feat.reset()
    t, ids, boxes = walking_frames()[0]
    feat.update(t, ids, boxes)
    assert not feat.features(*PAIRS, 240.0).any()  # one frame of history: no valid velocity yet


def test_stage2_featurizer_converts_each_frame_once_shares_its_flow_and_survives_buffer_reuse(motion_cfg, monkeypatch):
    import pairint.features.flow as flow_module

    flow_cfg = OmegaConf.load(CONF / "flow" / "farneback.yaml")
    rng = np.random.default_rng(0)
    frames = [cv2.GaussianBlur(rng.integers(0, 255, (72, 96, 3), dtype=np.uint8), (0, 0), 2.0) for _ in range(3)]
    boxes = np.array([[10.0, 10, 20, 40], [50, 12, 20, 40], [30, 20, 18, 36]])
    ids = np.arange(3)
    conversions = []
    real_grey = flow_module.grey_at_scale
    monkeypatch.setattr(flow_module, "grey_at_scale", lambda img, s: conversions.append(1) or real_grey(img, s))
    feat = Stage2Featurizer(OmegaConf.merge(motion_cfg, {"set": "motion", "motion": "flow"}), flow_cfg)
    calls = []
    real_raw = feat._flow.raw_flow
    monkeypatch.setattr(feat._flow, "raw_flow", lambda a, b: calls.append(1) or real_raw(a, b))
    buffer = frames[0].copy()
    feat.update(0.0, ids, boxes, buffer)
    buffer[:] = frames[1]  # a camera driver reusing its buffer: the previous frame must already be kept
    feat.update(0.1, ids, boxes, buffer)
    from_buffer = feat.features(np.array([0]), np.array([1]), 72.0)
    feat.update(0.2, ids, boxes, frames[2])
    first = feat.features(np.array([0]), np.array([1]), 72.0)
    rest = feat.features(np.array([0, 1]), np.array([2, 2]), 72.0)
    assert len(conversions) == 3  # frames 0, 1, 2 once each: frame 1 is not converted again as the previous one
    assert len(calls) == 2  # one flow per frame, whichever pairs ask
    motion_cfg = Stage2FeatureConfig.from_config({**OmegaConf.to_container(motion_cfg), "set": "both"})
    kept = [i for i in feat.flow_cols if FEATURE_NAMES[i] in feat.names]  # the flow columns features.exclude keeps
    assert feat.names == [FEATURE_NAMES[i] for i in kept]
    expected = pair_motion_features(dense_flow(frames[1], frames[2], flow_cfg, boxes=boxes), boxes,
                                    np.array([0, 0, 1]), np.array([1, 2, 2]), 0.1, 72.0, motion_cfg)
    np.testing.assert_allclose(np.vstack([first, rest]), expected[:, kept], rtol=1e-6, atol=1e-6)
    expected_01 = pair_motion_features(dense_flow(frames[0], frames[1], flow_cfg, boxes=boxes), boxes,
                                       np.array([0]), np.array([1]), 0.1, 72.0, motion_cfg)
    np.testing.assert_allclose(from_buffer, expected_01[:, kept], rtol=1e-6, atol=1e-6)
    assert np.abs(from_buffer).sum() > 0


def test_stage2_featurizer_track_motion_measures_walkers_in_box_heights_per_second(motion_cfg):
    feat = Stage2Featurizer(OmegaConf.merge(motion_cfg, {"set": "motion", "motion": "track"}), None)
    assert not feat.needs_pixels
    ids = np.array([4, 7])
    for k in range(30):  # 10 fps, 3 s: both walk side by side at 0.5 box heights (40 px) per second
        x = 10.0 + 2.0 * k
        feat.update(k / 10.0, ids, np.array([[x, 20.0, 20, 40], [x + 30, 20.0, 20, 40]]))
    f = dict(zip(feat.names, feat.features(np.array([0]), np.array([1]), 120.0)[0]))
    assert f["track_valid"] == 1.0
    assert f["track_mean_speed"] == pytest.approx(0.5, rel=1e-4) and f["track_heading_cos"] == pytest.approx(1.0)
    assert f["track_speed_diff"] == pytest.approx(0.0, abs=1e-5) and f["track_speed_ratio"] == pytest.approx(1.0)


def test_default_stage2_features_follow_the_data_frames_and_a_named_set_is_kept():
    from pairint.config import load_config
    from pairint.features.tables import resolve_motion

    def resolved(*ov):
        c = load_config("stage2", list(ov))
        resolve_motion(c)
        return str(c.features.set), str(c.features.motion)

    assert resolved("data=caviar") == ("motion", "track")  # boxes only: track motion, no box geometry
    assert resolved("data=demo") == ("both", "flow")
    assert resolved("data=caviar", "features=both") == ("both", "track")
    assert resolved("data=demo", "features=geometry") == ("geometry", "flow")
    c = load_config("cv", ["data=caviar"])
    resolve_motion(c)
    assert c.features.set == "motion"
