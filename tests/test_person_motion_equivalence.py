"""The vectorised person-motion cues (pairint.features.person_motion) give the values of the per-person loops
they replaced, recorded from those loops (commit ca10c9c) in tests/fixtures/person_motion_reference.npz, on
synthetic sequences: random flow,
tracks that come and go, boxes cut by the image border or too small, frames without limb motion, a repeated
time stamp, irregular sampling and a 30 fps stretch (more lags in the periodicity range)."""

from pathlib import Path

import numpy as np
import pytest

from pairint.features import person_motion as pm
from pairint.features.flow import FlowField

RECORDED = np.load(Path(__file__).parent / "fixtures" / "person_motion_reference.npz")


def _sequence(seed: int, fps: float, n_frames: int, n_tracks: int = 24, width: float = 648, height: float = 486):
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(-40, width, n_tracks), rng.uniform(0, height - 60, n_tracks)], 1)
    size = np.stack([rng.uniform(2, 60, n_tracks), rng.uniform(3, 200, n_tracks)], 1)
    size[:2] = [[1.0, 3.0], [5.0, 6.0]]  # boxes too small for limb motion at half scale
    vel = rng.normal(0, 3, (n_tracks, 2))
    t = 0.0
    for k in range(n_frames):
        pos += vel + rng.normal(0, 0.5, pos.shape)
        size *= np.exp(rng.normal(0, 0.02, size.shape))
        present = rng.random(n_tracks) > 0.15
        present[:4] = True
        if 10 <= k < 16:
            present[4:8] = False  # a gap longer than nothing, shorter than forget_s
        ids = np.nonzero(present)[0] + 1
        boxes = np.concatenate([pos, size], 1)[present]
        order = rng.permutation(len(ids))
        dt = 1.0 / fps * (1.0 + 0.3 * rng.uniform(-1, 1)) if k % 7 else 1.0 / fps
        if k == 20:
            dt = 0.0  # a repeated time stamp: the frame replaces the last one
        t += dt
        yield t, ids[order], boxes[order], rng


def _flow(rng, width, height, scale=0.5):
    h, w = int(height * scale), int(width * scale)
    yy, xx = np.mgrid[0:h, 0:w]
    smooth = np.stack([np.sin(xx / 17.0 + rng.uniform(0, 6)), np.cos(yy / 13.0 + rng.uniform(0, 6))], -1) * 2
    f = (smooth + rng.normal(0, 1.0, (h, w, 2))).astype(np.float32)
    f[rng.random((h, w)) < 0.02] = 0.0  # ties in the torso medians
    return FlowField(flow=f, scale=scale)


@pytest.mark.parametrize("seed,fps,n_frames", [(0, 10.0, 45), (1, 30.0, 60), (2, 15.0, 40)])
def test_vectorised_cues_match_the_per_person_reference(seed, fps, n_frames):
    width, height = 648.0, 486.0
    cfg = {"refit_s": 0.5}
    new = pm.PersonMotionTracker(cfg)
    prev_time = None
    checked = 0
    for k, (t, ids, boxes, rng) in enumerate(_sequence(seed, fps, n_frames, width=width, height=height)):
        key = f"s{seed}_f{k}"
        # the loops' previous heights as recorded (they read two frames back, a bug fixed since:
        # tests/test_person_motion.py), so the limb motion and the cues below stay comparable
        ph_new = RECORDED[key + "_ph"]
        new.update(t, ids, boxes, width, height, limb=np.full((len(ids), 2), np.nan))
        if prev_time is not None and k % 9 != 4:  # some frames keep no limb motion (NaN, left out)
            field = _flow(rng, width, height)
            dt = t - prev_time
            lm_new = pm.limb_motion(field, boxes, ph_new, dt, cfg)
            np.testing.assert_allclose(lm_new, RECORDED[key + "_lm"], rtol=1e-9, atol=1e-9)
            if k % 5 == 0:  # prev_heights shorter than the boxes: the rest unknown
                np.testing.assert_allclose(pm.limb_motion(field, boxes, ph_new[:3], dt, cfg), RECORDED[key + "_lm3"],
                                           rtol=1e-9, atol=1e-9)
            new.set_limb(ids, lm_new)
        prev_time = t
        tc_old, lc_old = RECORDED[key + "_tc"], RECORDED[key + "_lc"]
        # ground speeds go through the ground plane's robust fit (scipy's least_squares), whose optimum moves in
        # the 7th digit between scipy / numpy releases (1.0e-7 relative with scipy 1.17.1, numpy 2.4.6); a
        # vectorisation error would be orders of magnitude larger
        np.testing.assert_allclose(new.track_cues(ids), tc_old, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(new.limb_cues(ids), lc_old, rtol=1e-7, atol=1e-9)
        checked += int((np.abs(tc_old).sum(1) > 0).sum() + (lc_old[:, 2] > 0).sum())
    assert checked > 100  # the cues were not all zero


def test_edge_cases_match_the_reference():
    field = FlowField(flow=np.random.default_rng(3).normal(size=(60, 80, 2)).astype(np.float32), scale=0.5)
    boxes = np.array([[10, 10, 30, 80], [0, 0, 0, 0], [-50, -50, 20, 20], [150, 110, 40, 40], [20, 30, 8, 8]], float)
    for i, ph in enumerate((np.array([70, np.nan, 0, -1, 9.0]), np.array([]), np.full(5, np.nan))):
        for j, dt in enumerate((0.1, 0.0, np.nan)):
            np.testing.assert_allclose(pm.limb_motion(field, boxes, ph, dt, {}), RECORDED[f"edge_{i}_{j}"],
                                       rtol=1e-9, atol=1e-9)
    assert pm.limb_motion(field, np.zeros((0, 4)), [], 0.1, {}).shape == (0, 2)
    assert pm.limb_motion(None, boxes, [], 0.1, {}).tolist() == [[0.0, 0.0]] * 5
    tr = pm.PersonMotionTracker({})
    assert tr.track_cues([]).shape == (0, 3) and tr.limb_cues([1, 2]).tolist() == [[0.0] * 3] * 2


def test_batched_periodicity_matches_the_reference():
    rng = np.random.default_rng(4)
    series = [np.sin(np.arange(n) * rng.uniform(0.5, 2.5)) + rng.normal(0, 0.3, n) for n in (3, 5, 6, 11, 30, 31)]
    series += [np.ones(12), np.zeros(8)]
    times = [np.cumsum(rng.uniform(0.02, 0.15, len(s))) for s in series]
    times[3] = np.arange(11) * 0.1  # ties in the intervals
    for i, period in enumerate(((0.25, 0.75), (0.1, 0.3), (0.5, 5.0))):
        want = RECORDED[f"period_{i}"]
        group = np.repeat(np.arange(len(series)), [len(s) for s in series])
        got = pm.batched_periodicity(np.concatenate(times), np.concatenate(series), group, len(series), period)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        assert pm.periodicity(times[4], series[4], period) == pytest.approx(want[4])
