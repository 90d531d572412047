"""Contract over every Stage 2 feature set and flow backend: shapes, names, symmetry, finiteness, and that
each set depends on what it claims to (geometry on boxes only, motion on the flow)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pairint.features.flow import FlowField, dense_flow
from pairint.features.motion import FEATURE_NAMES, FEATURE_SETS, pair_motion_features, select_features

CONF = Path(__file__).resolve().parents[2] / "pairint" / "conf"
FLOW_CONFS = sorted(p.stem for p in (CONF / "flow").glob("*.yaml"))


@pytest.fixture(scope="module")
def cfg():
    return OmegaConf.load(CONF / "features" / "stage2.yaml")


def scene(seed, shape=(120, 160), n=5):
    rng = np.random.default_rng(seed)
    h, w = shape
    flow = (rng.normal(0, 2, (h, w, 2)) + rng.normal(0, 2, 2)).astype(np.float32)
    xy = np.stack([rng.uniform(0, w - 30, n), rng.uniform(0, h - 60, n)], 1)
    boxes = np.hstack([xy, np.stack([rng.uniform(10, 40, n), rng.uniform(30, 80, n)], 1)])
    return FlowField(flow, 1.0), boxes


def test_names_and_sets_are_consistent(cfg):
    assert len(FEATURE_NAMES) == 10 == len(set(FEATURE_NAMES))
    assert set(FEATURE_SETS) == {"geometry", "motion", "both"}
    assert FEATURE_SETS["both"] == list(range(10))
    assert not set(FEATURE_SETS["geometry"]) & set(FEATURE_SETS["motion"])
    assert sorted(FEATURE_SETS["geometry"] + FEATURE_SETS["motion"]) == FEATURE_SETS["both"]
    assert cfg.set in FEATURE_SETS
    with pytest.raises(ValueError, match="unknown feature set"):
        select_features(np.zeros((1, 10)), "appearance")


@pytest.mark.parametrize("name", sorted(FEATURE_SETS))
def test_each_set_has_valid_sorted_unique_indices(name):
    idx = FEATURE_SETS[name]
    assert idx == sorted(set(idx)) and all(0 <= i < len(FEATURE_NAMES) for i in idx)


@pytest.mark.parametrize("name", sorted(FEATURE_SETS))
@pytest.mark.parametrize("seed", [0, 1])
def test_each_set_is_finite_symmetric_and_the_right_width(cfg, name, seed):
    ff, boxes = scene(seed)
    ia, ib = np.triu_indices(len(boxes), 1)
    f_ab = select_features(pair_motion_features(ff, boxes, ia, ib, 1 / 15, 120, cfg), name)
    f_ba = select_features(pair_motion_features(ff, boxes, ib, ia, 1 / 15, 120, cfg), name)
    assert f_ab.shape == (len(ia), len(FEATURE_SETS[name])) and f_ab.dtype == np.float32
    assert np.isfinite(f_ab).all()
    np.testing.assert_array_equal(f_ab, f_ba)


def test_geometry_ignores_the_flow_and_every_motion_feature_follows_it(cfg):
    ff1, boxes = scene(3)
    ff2, _ = scene(4)
    ia, ib = np.triu_indices(len(boxes), 1)
    f1 = pair_motion_features(ff1, boxes, ia, ib, 0.1, 120, cfg)
    f2 = pair_motion_features(ff2, boxes, ia, ib, 0.1, 120, cfg)
    geo, mot = FEATURE_SETS["geometry"], FEATURE_SETS["motion"]
    np.testing.assert_array_equal(f1[:, geo], f2[:, geo])
    np.testing.assert_array_equal(f1[:, geo], pair_motion_features(None, boxes, ia, ib, 0.1, 120, cfg)[:, geo])
    for j in mot:
        assert not np.array_equal(f1[:, j], f2[:, j]), FEATURE_NAMES[j]


def textured(h, w, seed):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 2.0)
    return cv2.cvtColor(((img - img.min()) / np.ptp(img) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)


@pytest.mark.parametrize("flow_conf", FLOW_CONFS)
@pytest.mark.parametrize("compensation", ["none", "median", "homography"])
def test_every_flow_backend_feeds_the_features(cfg, flow_conf, compensation):
    prev = textured(120, 160, 0)
    curr = np.roll(prev, 2, axis=1)
    curr[40:100, 60:90] = np.roll(prev, 6, axis=1)[40:100, 60:90]  # a "person" moving faster than the pan
    boxes = np.array([[60, 40, 30, 60], [110, 30, 25, 70], [10, 20, 20, 50]], float)
    fc = OmegaConf.load(CONF / "flow" / f"{flow_conf}.yaml")
    fc.compensation = compensation
    ff = dense_flow(prev, curr, fc, boxes)
    ia, ib = np.triu_indices(3, 1)
    f = pair_motion_features(ff, boxes, ia, ib, 1 / 30, 120, cfg)
    assert f.shape == (3, 10) and np.isfinite(f).all()
    assert (f[:, FEATURE_NAMES.index("flow_mean")] > 0).all()
