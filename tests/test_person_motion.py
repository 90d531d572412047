"""Per-person motion cues (pairint.features.person_motion) on rendered synthetic scenes, checked against the
generator's truth sidecar (truth/<scene>.json: ground speed in m/s, role, action per person and frame)."""

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pairint.config import load_config
from pairint.data.readers import load_scenes
from pairint.data.synthetic import ensure_demo_scenes
from pairint.data.video import FrameReader
from pairint.features.flow import FlowEstimator, FlowField
from pairint.features.ground_plane import prior_focal_px
from pairint.features.pair_features import Stage2Featurizer
from pairint.features.person_motion import (CAMERA_STILL_FEATURE, GROUND_VALID_FEATURE, LIMB_FEATURE_NAMES,
                                            LONG_SPEED_FEATURE_NAMES, LONG_SPEED_SE_FEATURE_NAMES,
                                            LONG_SPEED_SNR_FEATURE_NAMES, PERSON_MOTION_FEATURE_NAMES,
                                            SPEED_SE_FEATURE_NAMES, SPEED_SNR_FEATURE_NAMES, PersonMotionTracker,
                                            limb_motion, symmetric_pair_terms)

# one static camera with the ground plane's focal-length prior (60 degrees): depth, hence speed toward the
# camera, is known only up to that prior (see ground_plane.py), which is not what these tests are about
CAMERA = dict(fixed=dict(weight=1.0, panoramic=False, height_m=[1.4, 1.6], tilt_deg=[5, 12], hfov_deg=[60, 60],
                         sizes=[[480, 360]], fps_choices=[10], ego_motion_prob=0.0, ego_kinds=["wobble"],
                         distance_m=[5.0, 9.0]))


def _radial_rows(root, box_noise: dict | None, limb_scales=None):
    """Two rendered scenes (40 frames at 10 fps) whose lone walkers all head straight toward or away from
    the camera, next to standing groups, boxes with ``box_noise`` (None: the generator's default annotation
    noise); per person and frame: estimated cues beside
    the truth, limb motion (``limb_<scale>``) with each of ``limb_scales`` (None: the config's)."""
    ov = [f"data.root={root}", "data.generator.n_scenes=2", "data.generator.frames_per_scene=40",
          "data.generator.singles_per_scene=[2,2]",
          "data.generator.groups_per_scene=[1,2]", "data.splits.train=[demo_000,demo_001]",
          "data.splits.val=[demo_001]", "data.splits.test=[demo_001]"]
    cfg = load_config("stage2", ov)
    cfg.data.generator.camera_profiles = OmegaConf.create(CAMERA)  # replaced, not merged as an override would
    cfg.data.generator.single_kinds = OmegaConf.create({"radial": 1.0})
    if box_noise is not None:
        cfg.data.generator.box_noise = OmegaConf.create(box_noise)
    ensure_demo_scenes(cfg.data)
    flow = FlowEstimator(cfg.flow)
    limb_scales = limb_scales or (cfg.features.person_motion.limb_scale,)
    rows = []
    for scene in load_scenes(cfg.data, "train"):
        truth = json.loads((root / "truth" / f"{scene.name}.json").read_text())["frames"]
        trackers = {ls: PersonMotionTracker({**cfg.features.person_motion, "limb_scale": ls}) for ls in limb_scales}
        reader = FrameReader(scene)
        prev = None
        for k, frame in enumerate(scene.frames):
            img, ids, boxes = reader.image(frame), frame.track_ids(), frame.boxes()
            field = flow.flow(prev[0], img, boxes) if prev is not None else None
            limbs = {}
            for ls, tracker in trackers.items():
                prev_h = tracker.previous_heights(ids, frame.time)
                tracker.update(frame.time, ids, boxes, frame.width, frame.height)
                if field is not None:
                    tracker.set_limb(ids, limb_motion(field, boxes, prev_h, frame.time - prev[1], tracker.cfg))
                limbs[ls] = tracker.limb_cues(ids)
            prev = (img, frame.time)
            cues = next(iter(trackers.values())).track_cues(ids)
            stem = next(s for s, f in truth.items() if abs(f["time_s"] - frame.time) < 1e-6)
            for i, tid in enumerate(ids.tolist()):
                p = truth[stem]["persons"].get(str(tid))
                if p is not None and k >= 10:  # a full 1 s window behind it
                    rows.append(dict(scene=scene.name, track=tid, role=p["role"], action=p["action"],
                                     truth=p["ground_speed_mps"], speed=cues[i, 0], limb=limbs[limb_scales[0]][i, 0],
                                     **{f"limb_{ls}": limbs[ls][i, 0] for ls in limb_scales}))
        reader.close()
    return rows


@pytest.fixture(scope="module")
def radial_scenes(tmp_path_factory):
    # exact boxes: these tests check the cues against the generator's geometry (the labelled boxes' annotation
    # noise, on by default, is a separate property: tests/test_synthetic_randomisation.py)
    return _radial_rows(tmp_path_factory.mktemp("radial") / "demo", {"white": 0.0, "drift": 0.0, "drift_s": 1.0})


def _per_person(rows, keep):
    out = {}
    for r in rows:
        if keep(r):
            out.setdefault((r["scene"], r["track"]), []).append(r)
    return out


def test_ground_speed_of_walkers_toward_the_camera_matches_the_truth(radial_scenes):
    walkers = _per_person(radial_scenes, lambda r: r["role"] == "radial" and r["action"] == "walking")
    assert len(walkers) >= 2, "the generator made no walker heading along the optical axis"
    for key, rs in walkers.items():
        est, true = np.median([r["speed"] for r in rs]), np.median([r["truth"] for r in rs])
        assert true > 0.5
        assert abs(est - true) <= 0.2 * true, (key, est, true)


def test_standing_people_have_almost_no_ground_speed(radial_scenes):
    standers = _per_person(radial_scenes, lambda r: r["action"] == "standing" and r["truth"] < 0.1)
    assert len(standers) >= 2
    for key, rs in standers.items():
        assert np.median([r["speed"] for r in rs]) < 0.2, key


def test_limb_motion_separates_walkers_toward_the_camera_from_standing_people(radial_scenes):
    walkers = _per_person(radial_scenes, lambda r: r["role"] == "radial" and r["action"] == "walking")
    standers = _per_person(radial_scenes, lambda r: r["action"] == "standing" and r["truth"] < 0.1)
    walk = [np.median([r["limb"] for r in rs]) for rs in walkers.values()]
    stand = [np.median([r["limb"] for r in rs]) for rs in standers.values()]
    # ranking (AUC) of walkers above standers; not a perfect split: a stander gesturing or crossed by a walker
    # in front of its box can read like a slow far walker
    auc = np.mean([w > s for w in walk for s in stand])
    assert auc >= 0.9 and np.median(walk) > 3 * np.median(stand), (walk, stand)


def _auc_of_medians(rows, key):
    """Walkers toward or away from the camera ranked above people standing still, by each person's median."""
    walkers = _per_person(rows, lambda r: r["role"] == "radial" and r["action"] == "walking")
    standers = _per_person(rows, lambda r: r["action"] == "standing" and r["truth"] < 0.1)
    walk = [np.median([r[key] for r in rs]) for rs in walkers.values()]
    stand = [np.median([r[key] for r in rs]) for rs in standers.values()]
    assert len(walk) >= 2 and len(stand) >= 2
    return np.mean([w > s for w in walk for s in stand])


def test_with_jittering_boxes_limb_motion_still_separates_walkers_from_standing_people(tmp_path):
    # the generator's annotation noise (a few per cent of the box a frame): read from the box heights, the box's
    # scale change is mostly that jitter, and removing it fills every box with limb "motion"
    rows = _radial_rows(tmp_path / "demo", None, ("flow", "box"))
    by_flow, by_box = _auc_of_medians(rows, "limb_flow"), _auc_of_medians(rows, "limb_box")
    assert by_flow >= 0.85 and by_flow >= by_box + 0.2, (by_flow, by_box)


def _similarity_flow(shape, centre, scale_change, shift):
    """(h, w, 2) flow of everything growing by ``scale_change`` a frame about ``centre`` (x, y) and moving by
    ``shift`` (x, y) pixels."""
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    return np.stack([shift[0] + scale_change * (xx - centre[0]),
                     shift[1] + scale_change * (yy - centre[1])], -1).astype(np.float32)


@pytest.mark.parametrize("stride,flow_scale", [(1, 1.0), (2, 0.5)])
def test_limb_motion_reads_the_boxs_scale_change_from_the_flow(stride, flow_scale):
    # people growing in the image by 4 % a frame (walking at the camera) about a point that is not their box
    # centre, whose labelled boxes keep their height (annotation jitter), one of them cut by the image's edge:
    # read from the flow, the scale change leaves no limb motion; read from the box heights, the whole box
    # seems to move. Legs swinging sideways, or up and down the image, show in the lower half only
    boxes = np.array([[80.0, 60.0, 40.0, 160.0], [170.0, 120.0, 40.0, 160.0], [-15.0, 20.0, 40.0, 140.0]])
    dt, h, w = 0.1, 300, 200
    flow = _similarity_flow((h, w), (120.0, 90.0), 0.04, (2.0, -1.0))
    field = lambda f: FlowField(cv2.resize(f, None, fx=flow_scale, fy=flow_scale) * flow_scale, flow_scale)
    same_height = boxes[:, 3].copy()
    cfg = {"stride": stride}
    by_flow = limb_motion(field(flow), boxes, same_height, dt, {**cfg, "limb_scale": "flow"})
    by_box = limb_motion(field(flow), boxes, same_height, dt, {**cfg, "limb_scale": "box"})
    assert np.all(by_flow < 0.01), by_flow
    assert np.all(by_box > 0.05), by_box
    for axis in (0, 1):
        legs = flow.copy()
        legs[60 + int(0.6 * 160):220, 80:120, axis] += 3.0  # the lowest 40 % of the first box
        swing = limb_motion(field(legs), boxes, same_height, dt, {**cfg, "limb_scale": "flow"})
        # 3 px over 0.4 / 0.5 of the lower half, in box heights per second; the other people keep none
        assert swing[0, 0] == pytest.approx(3.0 * 0.8 / (160 * dt), rel=0.15) and swing[0, 1] < 0.01, (axis, swing)
        assert np.all(swing[1:] < 0.01), (axis, swing)


def _approach(scale: float, fps: float = 10.0, n: int = 15):
    """Boxes of a person walking straight at a level camera at 1.2 m/s from 8 m, plus two standers at other
    depths (so the ground plane has foot rows to fit), in an image scaled by ``scale``."""
    f, cam_h, body = 415.0 * scale, 1.5, 1.7
    cy = 180.0 * scale
    frames = []
    for k in range(n):
        people = []
        for z, u in ((8.0 - 1.2 * k / fps, 240.0), (5.0, 100.0), (11.0, 380.0)):
            foot = cy + f * cam_h / z
            h = f * body / z
            people.append([u * scale - 0.2 * h, foot - h, 0.4 * h, h])
        frames.append((k / fps, np.array([1, 2, 3]), np.array(people)))
    return frames, 480 * scale, 360 * scale


@pytest.mark.parametrize("fps", [20.0, 25.0, 30.0])
def test_a_track_has_cues_once_it_spans_min_span_s_up_to_rounding(fps):
    """On the frame a walker's samples first span min_span_s (0.3 s), it has a ground speed, wherever its
    track starts: k / fps - start / fps falls a bit short of 0.3 for some starts (20 fps, start 8)."""
    k_span = int(round(0.3 * fps))
    for start in range(10):
        frames, w, h = _approach(1.0, fps=fps, n=start + k_span + 1)
        tr = PersonMotionTracker({"refit_s": 0.0, "min_span_s": 0.3})
        for k, (t, ids, boxes) in enumerate(frames[start:]):
            tr.update(t, ids, boxes, w, h)
            assert (tr.track_cues(ids)[0, 0] > 0) == (k == k_span), (start, k)


def test_looming_is_positive_toward_the_camera_and_cues_do_not_depend_on_image_size():
    results = []
    for scale in (1.0, 2.0):
        frames, w, h = _approach(scale)
        tr = PersonMotionTracker({"refit_s": 0.0})
        for t, ids, boxes in frames:
            tr.update(t, ids, boxes, w, h)
        results.append(tr.track_cues(np.array([1, 2, 3])))
    cues = results[0]
    assert cues[0, 1] > 0.1 and cues[0, 2] == pytest.approx(cues[0, 1])  # approaching: its box grows
    assert abs(cues[1, 1]) < 1e-6 and cues[1, 0] < 0.05  # the standers
    assert cues[0, 0] == pytest.approx(1.2, rel=0.2)
    np.testing.assert_allclose(results[1], results[0], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("aspect", [0.6, 2.5])
def test_boxes_that_break_the_ground_plane_law_give_no_ground_speed(aspect):
    # box heights unrelated to the foot rows: positions from the law would be noise, so the checked tracker
    # reports 0 m/s (and the plane unreliable). Upright boxes (h / w 2.5) keep their looming; wide ones (a
    # camera looking straight down, h / w 0.6) lose it too, their height is not the person's
    rng = np.random.default_rng(3)
    checked = PersonMotionTracker({"refit_s": 0.0, "ground_check": True, "long_window_s": 2.0})
    unchecked = PersonMotionTracker({"refit_s": 0.0, "long_window_s": 2.0})
    for k in range(30):
        t = k / 10.0
        h = rng.uniform(20, 120, 6) * (1.0 + 0.3 * t * (np.arange(6) == 0))  # person 1 grows: it loomed
        foot = rng.uniform(130, 286, 6)  # drawn apart from the heights
        boxes = np.c_[rng.uniform(0, 300, 6), foot - h, h / aspect, h]
        for tr in (checked, unchecked):
            tr.update(t, np.arange(1, 7), boxes, 384.0, 288.0)
    assert not checked.ground.reliable and checked.ground.upright == (aspect > 1)
    ids = np.arange(1, 7)
    cues, raw = checked.track_cues(ids), unchecked.track_cues(ids)
    assert np.all(cues[:, 0] == 0.0) and raw[:, 0].max() > 0.3 and raw[0, 1] > 0.1
    assert not checked.long_speed(ids).any() and unchecked.long_speed(ids).max() > 0.3  # the 2 s speed too
    assert not checked.speed_errors(ids).any() and unchecked.speed_errors(ids).min() > 0.1  # and their errors
    if aspect > 1:
        np.testing.assert_allclose(cues[:, 1:], raw[:, 1:])
    else:
        assert np.all(cues[:, 1:] == 0.0)


def test_an_upright_view_keeps_its_ground_speed_under_the_check():
    frames, w, h = _approach(1.0)
    checked, plain_tr = PersonMotionTracker({"refit_s": 0.0, "ground_check": True}), PersonMotionTracker({"refit_s": 0.0})
    for t, ids, boxes in frames:
        checked.update(t, ids, boxes, w, h)
        plain_tr.update(t, ids, boxes, w, h)
    assert checked.ground.reliable
    np.testing.assert_allclose(checked.track_cues(np.array([1, 2, 3])), plain_tr.track_cues(np.array([1, 2, 3])))


def test_the_camera_check_flags_a_moving_camera_and_leaves_the_speeds_alone():
    # the same boxes seen from a camera that reports background motion: positions relative to a moving camera
    # are not speeds on the ground, which camera_still says (the model learns when to trust them); a still
    # camera, an unknown one (NaN) and a tracker without the check say still. The speeds themselves are the same
    frames, w, h = _approach(1.0)
    ids = np.array([1, 2, 3])
    speeds, still = {}, {}
    for tag, motion, check in (("moving", 0.15, True), ("still", 0.004, True), ("unknown", np.nan, True),
                               ("unchecked", 0.15, False)):
        tr = PersonMotionTracker({"refit_s": 0.0, "ground_check": True, "camera_check": check})
        for t, frame_ids, boxes in frames:
            tr.update(t, frame_ids, boxes, w, h)
            tr.set_camera_motion(motion)
        speeds[tag], still[tag] = tr.track_cues(ids)[:, 0], tr.camera_still
    assert speeds["still"][0] == pytest.approx(1.2, rel=0.2)
    assert still == {"moving": False, "still": True, "unknown": True, "unchecked": True}
    for tag in ("moving", "unknown", "unchecked"):
        np.testing.assert_allclose(speeds[tag], speeds["still"])
    # the median over the window decides: one jolt of a still camera does not flag it
    tr = PersonMotionTracker({"refit_s": 0.0, "ground_check": True, "camera_check": True})
    for k, (t, frame_ids, boxes) in enumerate(frames):
        tr.update(t, frame_ids, boxes, w, h)
        tr.set_camera_motion(0.3 if k == len(frames) - 1 else 0.004)
    assert tr.camera_still
    # a camera that drove and then stopped: its readings age out of the window, also on frames without one
    tr = PersonMotionTracker({"refit_s": 0.0, "ground_check": True, "camera_check": True, "window_s": 0.5})
    for k, (t, frame_ids, boxes) in enumerate(frames):
        tr.update(t, frame_ids, boxes, w, h)
        if k < 5:
            tr.set_camera_motion(0.3)
        if k == 4:
            assert not tr.camera_still
    assert tr.camera_still
    with pytest.raises(ValueError, match="before the first update"):
        PersonMotionTracker({"camera_check": True}).set_camera_motion(0.1)


def _wandering_boxes(seed: int, fps: float = 30.0, seconds: float = 4.0, width: int = 640, height: int = 480,
                     camera_h: float = 0.5, drift_frac: float = 0.04, white_frac: float = 0.0, sway_mps: float = 0.0):
    """A lawnmower's level camera (0.5 m, the ground plane's focal prior): three people standing 4-10 m away
    (shuffling toward or away at ``sway_mps``) and one walking straight at the camera at 1.2 m/s from 12 m,
    each box's edges wandering as a detector's do (AR(1), ``drift_frac`` of the box, 1 s time constant: the
    demo generator's box_noise drift) and jittering by ``white_frac`` each frame."""
    rng = np.random.default_rng(seed)
    f, cx, cy = prior_focal_px(width), width / 2.0, height / 2.0
    people = [(-1.0, 4.0, sway_mps), (0.8, 7.0, -sway_mps), (1.6, 10.0, sway_mps),
              (-0.5, 12.0, -1.2)]  # x, z (m), dz/dt (m/s)
    keep = math.exp(-1.0 / fps)
    drift = rng.normal(0.0, drift_frac, (len(people), 4))
    frames = []
    for k in range(int(seconds * fps)):
        t = k / fps
        drift = keep * drift + rng.normal(0.0, drift_frac * math.sqrt(1 - keep**2), drift.shape)
        noise = drift + rng.normal(0.0, white_frac, drift.shape)
        boxes = []
        for (x, z0, vz), (dl, dt, dr, db) in zip(people, noise):
            z = z0 + vz * t
            h = f * 1.7 / z
            w, u, foot = h / 3.0, cx + f * x / z, cy + f * camera_h / z
            left, right, top, bottom = u - w / 2 + dl * w, u + w / 2 + dr * w, foot - h + dt * h, foot + db * h
            boxes.append([left, top, right - left, bottom - top])
        frames.append((t, np.arange(len(people)), np.asarray(boxes)))
    return frames, width, height


def test_long_window_speed_averages_out_wandering_boxes():
    # Far from a low camera, a box that wanders by a few percent over a second moves the depth estimate like a
    # slow walk; the 2 s speed reads standing people slower than the 1 s one and still measures the walker
    short, long, walker = [], [], []
    for seed in range(5):
        frames, w, h = _wandering_boxes(seed)
        tracker = PersonMotionTracker({"long_window_s": 2.0, "ground_check": True})
        for t, ids, boxes in frames:
            tracker.update(t, ids, boxes, w, h)
            if t >= 2.0:  # both windows full
                s, lg = tracker.track_cues(ids)[:, 0], tracker.long_speed(ids)[:, 0]
                short.extend(s[:3]); long.extend(lg[:3]); walker.append(lg[3])
    assert np.mean(long) < 0.8 * np.mean(short), (np.mean(long), np.mean(short))
    assert abs(np.median(walker) - 1.2) < 0.25, np.median(walker)
    # off (0, as in older checkpoints): zeros, and the 1 s cues do not change with the longer history kept
    off = PersonMotionTracker({"ground_check": True})
    on = PersonMotionTracker({"long_window_s": 2.0, "ground_check": True})
    for t, ids, boxes in frames:
        off.update(t, ids, boxes, w, h)
        on.update(t, ids, boxes, w, h)
    assert not off.long_speed(ids).any()
    np.testing.assert_allclose(on.track_cues(ids), off.track_cues(ids))
    np.testing.assert_allclose(on.limb_cues(ids), off.limb_cues(ids))


def test_speed_errors_measure_how_far_box_noise_moves_the_speed():
    # Standing people under per-frame box jitter: across noise draws, the mean square of their measured ground
    # speed is what the reported errors say (both axes' variances, the error being their mean per axis), and
    # the error grows with the distance, where jitter moves the depth estimate most. Exact boxes: 0 for all.
    speed2, se2, by_depth = [], [], []
    for seed in range(40):
        frames, w, h = _wandering_boxes(seed, seconds=2.0, drift_frac=0.0, white_frac=0.03)
        tracker = PersonMotionTracker({"long_window_s": 2.0, "speed_error": "se"})
        for t, ids, boxes in frames:
            tracker.update(t, ids, boxes, w, h)
        speed, se = tracker.track_cues(ids)[:3, 0], tracker.speed_errors(ids)[:3]
        assert se.shape == (3, 2)
        speed2.extend(speed**2)
        se2.extend(se[:, 0] ** 2)
        by_depth.append(se[:, 0])
    ratio = math.sqrt(np.mean(speed2) / np.mean(se2))
    assert 1.1 < ratio < 1.8, ratio  # sqrt(2) for a calibrated error
    near, mid, far = np.median(by_depth, axis=0)  # standing 4, 7 and 10 m away
    assert near < mid < far and far > 2 * near, (near, mid, far)
    frames, w, h = _wandering_boxes(0, seconds=2.0, drift_frac=0.0)
    exact = PersonMotionTracker({"speed_error": "se"})
    for t, ids, boxes in frames:
        exact.update(t, ids, boxes, w, h)
    assert exact.speed_errors(ids).max() < 0.02 and exact.speed_errors(ids).shape == (4, 1)
    assert exact.track_cues(ids)[3, 0] > 1.0  # the walker's speed, while its error is ~0
    snr = exact.speed_snr(ids)[:, 0]
    assert snr[3] > 10 and snr[3] <= 20.0  # capped: an exact track has no error
    snr = []
    for seed in range(10):
        noisy = PersonMotionTracker({"speed_error": "snr"})
        frames, w, h = _wandering_boxes(seed, seconds=2.0, drift_frac=0.0, white_frac=0.03)
        for t, ids, boxes in frames:
            noisy.update(t, ids, boxes, w, h)
        snr.append(noisy.speed_snr(ids)[:, 0])
    standing, walker = np.median(np.array(snr)[:, :3]), np.median(np.array(snr)[:, 3])
    assert walker > 2.5 * standing and standing < 2.5, (walker, standing)  # the walker stands out of the jitter


def test_speed_ratio_of_smooth_boxes_stays_a_speed():
    # Smooth boxes (ground truth interpolated between key frames, a filtering tracker) fit their lines almost
    # exactly, so the error is ~0 and the ratio is the speed over the floor: people shuffling at 0.05 m/s must
    # not read like the walker. With the 1 mm/s floor of checkpoints written before the key they read the cap
    frames, w, h = _wandering_boxes(0, seconds=2.0, drift_frac=0.0, sway_mps=0.05)
    floored = PersonMotionTracker({"speed_error": "snr", "snr_floor_mps": 0.1})
    unfloored = PersonMotionTracker({"speed_error": "snr"})
    for t, ids, boxes in frames:
        floored.update(t, ids, boxes, w, h)
        unfloored.update(t, ids, boxes, w, h)
    ratio, before = floored.speed_snr(ids)[:, 0], unfloored.speed_snr(ids)[:, 0]
    assert ratio[:3].max() < 1.0 and ratio[3] > 8.0, ratio  # 1.2 m/s over 0.1
    assert before[:3].min() > 10.0, before
    # where box noise is larger than the floor, the floor changes nothing
    frames, w, h = _wandering_boxes(1, seconds=2.0, drift_frac=0.0, white_frac=0.03)
    noisy = [PersonMotionTracker({"speed_error": "snr", "snr_floor_mps": f}) for f in (0.1, 1e-3)]
    for t, ids, boxes in frames:
        for tracker in noisy:
            tracker.update(t, ids, boxes, w, h)
    far = noisy[0].speed_errors(ids)[:, 0] > 0.1
    assert far.sum() >= 2
    np.testing.assert_allclose(noisy[0].speed_snr(ids)[far], noisy[1].speed_snr(ids)[far])


@pytest.mark.parametrize("long_window_s", [0.0, 2.0])
@pytest.mark.parametrize("speed_error", ["none", "se", "snr"])
def test_track_values_follow_their_names(long_window_s, speed_error):
    # the featurizer names its columns from track_cue_names and fills them from track_values: each named cue
    # must hold that cue's own values (a walker among jittered standing people, so the cues differ)
    tracker = PersonMotionTracker({"long_window_s": long_window_s, "speed_error": speed_error})
    frames, w, h = _wandering_boxes(3, seconds=2.0, drift_frac=0.0, white_frac=0.03)
    for t, ids, boxes in frames:
        tracker.update(t, ids, boxes, w, h)
    names, values = list(tracker.cfg.track_cue_names), tracker.track_values(ids)
    assert values.shape == (len(ids), len(names)) and len(set(names)) == len(names)
    want = {"ground_speed_mps": tracker.track_cues(ids)[:, 0], "looming_per_s": tracker.track_cues(ids)[:, 1]}
    if long_window_s:
        want["ground_speed_long_mps"] = tracker.long_speed(ids)[:, 0]
    errors = {"se": tracker.speed_errors, "snr": tracker.speed_snr}.get(speed_error)
    if errors is not None:
        want[f"ground_speed_{speed_error}" + ("_mps" if speed_error == "se" else "")] = errors(ids)[:, 0]
        if long_window_s:
            want[f"ground_speed_long_{speed_error}" + ("_mps" if speed_error == "se" else "")] = errors(ids)[:, 1]
    assert len(names) == 3 + len(want) - 2
    for cue, column in want.items():
        np.testing.assert_array_equal(values[:, names.index(cue)], column, err_msg=cue)
    assert np.ptp(values, axis=0)[[names.index(c) for c in want]].min() > 0  # no cue is constant here


def test_pair_terms_are_symmetric():
    v = np.array([[0.1, 2.0], [1.5, -1.0], [0.7, 0.3]])
    ia, ib = np.array([0, 1, 0]), np.array([1, 2, 2])
    np.testing.assert_array_equal(symmetric_pair_terms(v, ia, ib), symmetric_pair_terms(v, ib, ia))
    assert symmetric_pair_terms(v, ia, ib)[0].tolist() == [0.1, 1.5, 1.4, -1.0, 2.0, 3.0]


def test_featurizer_columns_and_old_configs():
    feats = load_config("stage2", ["features=motion", "features.motion=track"]).features
    names = Stage2Featurizer(feats, None).names
    assert set(PERSON_MOTION_FEATURE_NAMES) <= set(names) and not set(LIMB_FEATURE_NAMES) & set(names)
    off = Stage2Featurizer(OmegaConf.merge(feats, {"person_motion": {"enabled": False}}), None).names
    old = OmegaConf.create({k: v for k, v in OmegaConf.to_container(feats).items() if k != "person_motion"})
    assert Stage2Featurizer(old, None).names == off  # a checkpoint trained before the cues keeps its columns
    assert len(names) == len(off) + len(PERSON_MOTION_FEATURE_NAMES) + len(LONG_SPEED_FEATURE_NAMES) + len(
        SPEED_SNR_FEATURE_NAMES) + len(LONG_SPEED_SNR_FEATURE_NAMES) + 1
    assert names[-1] == GROUND_VALID_FEATURE
    # the long-window speed and the speeds' errors (on by default) follow the track cues; a section without
    # their keys (an older checkpoint), long_window_s 0 or speed_error none keeps the columns it was trained with
    at = names.index(PERSON_MOTION_FEATURE_NAMES[-1]) + 1
    assert names[at:at + 9] == [*LONG_SPEED_FEATURE_NAMES, *SPEED_SNR_FEATURE_NAMES, *LONG_SPEED_SNR_FEATURE_NAMES]
    se = Stage2Featurizer(OmegaConf.merge(feats, {"person_motion": {"speed_error": "se"}}), None).names
    assert se[at + 3:at + 9] == [*SPEED_SE_FEATURE_NAMES, *LONG_SPEED_SE_FEATURE_NAMES] and len(se) == len(names)

    def without_key(key):
        section = {k: v for k, v in OmegaConf.to_container(feats.person_motion).items() if k != key}
        return OmegaConf.merge(OmegaConf.create({k: v for k, v in OmegaConf.to_container(feats).items()
                                                 if k != "person_motion"}), {"person_motion": section})

    short = [n for n in names if n not in (*LONG_SPEED_FEATURE_NAMES, *LONG_SPEED_SNR_FEATURE_NAMES)]
    assert Stage2Featurizer(OmegaConf.merge(feats, {"person_motion": {"long_window_s": 0}}), None).names == short
    assert Stage2Featurizer(without_key("long_window_s"), None).names == short
    no_error = [n for n in names if n not in (*SPEED_SNR_FEATURE_NAMES, *LONG_SPEED_SNR_FEATURE_NAMES)]
    assert Stage2Featurizer(OmegaConf.merge(feats, {"person_motion": {"speed_error": "none"}}), None).names == no_error
    assert Stage2Featurizer(without_key("speed_error"), None).names == no_error
    # the camera check (opt-in) adds its column last; without it (and in older checkpoints) the columns stay
    camera = OmegaConf.merge(feats, {"person_motion": {"camera_check": True}})
    assert Stage2Featurizer(camera, None).names == [*names, CAMERA_STILL_FEATURE]
    unchecked = OmegaConf.merge(feats, {"person_motion": {"ground_check": False}})
    section = {k: v for k, v in OmegaConf.to_container(unchecked.person_motion).items() if k != "ground_check"}
    before = OmegaConf.merge(OmegaConf.create({k: v for k, v in OmegaConf.to_container(feats).items()
                                               if k != "person_motion"}), {"person_motion": section})
    # a checkpoint trained before the check keeps its person columns
    assert Stage2Featurizer(before, None).names == Stage2Featurizer(unchecked, None).names == names[:-1]
    unchecked_camera = OmegaConf.merge(unchecked, {"person_motion": {"camera_check": True}})
    assert Stage2Featurizer(unchecked_camera, None).names == names[:-1]  # the camera column needs the ground check
    with pytest.raises(ValueError, match="person_motion"):
        Stage2Featurizer(OmegaConf.merge(feats, {"person_motion": {"window_s": -1}}), None)


def test_excluded_columns_leave_the_vector_and_the_rest_unchanged():
    from pairint.config import ConfigError

    frames, w, h = _panorama_frames()
    feats = load_config("stage2", ["features=motion", "features.motion=track"]).features
    full = Stage2Featurizer(feats, None)
    cut = Stage2Featurizer(OmegaConf.merge(feats, {"exclude": ["ground_speed_mps_min", "track_valid"]}), None)
    assert cut.names == [n for n in full.names if n not in ("ground_speed_mps_min", "track_valid")]
    for t, ids, boxes in frames:
        for fz in (full, cut):
            fz.update(t, ids, boxes, width=w, height=h, panoramic=True)
    ia, ib = np.array([0, 1]), np.array([1, 2])
    x_full, x_cut = full.features(ia, ib, h), cut.features(ia, ib, h)
    keep = [full.names.index(n) for n in cut.names]
    assert x_cut.shape == (2, len(cut.names)) and np.array_equal(x_cut, x_full[:, keep])
    with pytest.raises(ConfigError, match=r"features.exclude: \['no_such_column'\]"):
        Stage2Featurizer(OmegaConf.merge(feats, {"exclude": ["no_such_column"]}), None)
    with pytest.raises(ConfigError, match="ground_check"):
        Stage2Featurizer(OmegaConf.merge(feats, {"exclude": [GROUND_VALID_FEATURE]}), None)
    # a flow column left out of a box-track vector, which has none: nothing to drop, not an error
    assert Stage2Featurizer(OmegaConf.merge(feats, {"exclude": ["vertical_dominance"]}), None).names == full.names


def test_centred_smoothing_uses_future_frames_and_the_causal_one_does_not():
    from pairint.models.temporal_smoothing import causal_pair_smoothing, centered_pair_smoothing

    t = np.arange(10) / 10.0  # one pair, 10 fps; its value steps from 0 to 1 at t = 0.5 s
    v = (t >= 0.5).astype(float)
    z = np.zeros(10, dtype=np.int64)
    causal = causal_pair_smoothing(z, t, z, z + 1, v, 0.4)
    centred = centered_pair_smoothing(z, t, z, z + 1, v, 0.4)
    assert causal[4] == 0.0 and centred[4] == pytest.approx(2 / 5)  # t=0.4 sees 0.5 and 0.6 ahead
    assert centred[9] == pytest.approx(1.0) and centred[0] == 0.0
    other = centered_pair_smoothing(np.r_[z, z], np.r_[t, t], np.r_[z, z + 5], np.r_[z + 1, z + 6],
                                    np.r_[v, 1 - v], 0.4)
    np.testing.assert_allclose(other[:10], centred)  # pairs are smoothed apart
    np.testing.assert_array_equal(centered_pair_smoothing(z, t, z, z + 1, v, 0.0), v)


def _panorama_box(rho, phi, width, height, cam_h, body):
    """The box of a person ``rho`` metres from a 360-degree cylindrical camera (f = width / 2 pi) ``cam_h`` up,
    at image azimuth ``phi`` (column u = width * phi / 2 pi)."""
    f = width / (2 * np.pi)
    hb = f * body / rho
    return [width * phi / (2 * np.pi) - 0.2 * hb, height / 2.0 + f * cam_h / rho - hb, 0.4 * hb, hb]


def _panorama_frames(width=3760, height=480, cam_h=1.1, body=1.7, fps=10, n=11):
    """A 360-degree cylindrical camera: standers around it at several distances and one walker heading
    straight away from it at 1.2 m/s (id 1)."""
    def box(rho, phi):
        return _panorama_box(rho, phi, width, height, cam_h, body)

    standers = [(r, p) for r in (2.0, 3.0, 4.5, 6.0) for p in (1.0, 2.5, 4.0)]
    frames = []
    for k in range(n):
        t = k / fps
        boxes = [box(3.0 + 1.2 * t, 5.5)] + [box(r, p) for r, p in standers]
        frames.append((t, np.arange(1, len(boxes) + 1), np.asarray(boxes)))
    return frames, width, height


def test_ground_speed_on_a_panorama_uses_the_cylindrical_camera():
    frames, w, h = _panorama_frames()
    tr = PersonMotionTracker({"refit_s": 0.0})
    for t, ids, boxes in frames:
        tr.update(t, ids, boxes, w, h, panoramic=True)
    cues = tr.track_cues(frames[-1][1])
    assert cues[0, 0] == pytest.approx(1.2, rel=0.15)  # a pinhole prior (f 5.4x too long) read it as > 5 m/s
    assert np.all(cues[1:, 0] < 0.05)
    # the Stage 2 featurizer passes the flag on (the tables and the pipeline give it the frame's)
    feats = load_config("stage2", ["features=motion", "features.motion=track"]).features
    fz = Stage2Featurizer(feats, None)
    for t, ids, boxes in frames:
        fz.update(t, ids, boxes, width=w, height=h, panoramic=True)
    col = fz.names.index("ground_speed_mps_max")
    x = fz.features(np.array([0]), np.array([1]), h)
    assert x[0, col] == pytest.approx(cues[0, 0], rel=1e-5)


@pytest.mark.parametrize("ego", [False, True])
def test_the_featurizer_checks_the_camera_on_the_frames(tmp_path, ego):
    # a rendered robot camera driving forward (or standing): with its frames, a box-track model's person cues
    # read the camera's motion from the flow and say camera_still 0 while it drives; from the boxes alone
    # nothing says the camera moves. The ground plane's own check does not depend on it
    cam = dict(CAMERA, fixed=dict(CAMERA["fixed"], ego_motion_prob=1.0 if ego else 0.0, ego_kinds=["forward"],
                                  sizes=[[320, 240]]))
    cfg = load_config("stage2", [f"data.root={tmp_path / 'demo'}", "data.generator.n_scenes=1",
                                 "data.generator.frames_per_scene=16", "data.generator.groups_per_scene=[1,1]",
                                 "data.splits.train=[demo_000]", "data.splits.val=[demo_000]",
                                 "data.splits.test=[demo_000]", "features=motion", "features.motion=track",
                                 "features.person_motion.enabled=true", "features.person_motion.camera_check=true"])
    cfg.data.generator.camera_profiles = OmegaConf.create(cam)
    ensure_demo_scenes(cfg.data)
    scene = load_scenes(cfg.data, "train")[0]
    valid = {}
    for with_frames in (True, False):
        featurizer = Stage2Featurizer(cfg.features, cfg.flow)
        assert featurizer.wants_pixels and not featurizer.needs_pixels
        col, plane = featurizer.names.index(CAMERA_STILL_FEATURE), featurizer.names.index(GROUND_VALID_FEATURE)
        reader = FrameReader(scene)
        rows, planes = [], []
        for frame in scene.frames:
            featurizer.update(frame.time, frame.track_ids(), frame.boxes(), reader.image(frame) if with_frames else None,
                              width=frame.width, height=frame.height)
            if len(frame.persons) >= 2:
                x = featurizer.features(np.array([0]), np.array([1]), frame.height)[0]
                rows.append(x[col])
                planes.append(x[plane])
        reader.close()
        assert len(rows) >= 10
        valid[with_frames] = np.asarray(rows[-5:])  # a full window of camera motion behind them
        valid[with_frames, "plane"] = planes
    assert np.all(valid[False] == 1.0)
    assert np.all(valid[True] == (0.0 if ego else 1.0))
    assert valid[True, "plane"] == valid[False, "plane"]


def test_a_scene_has_pixels_only_when_every_frame_can_be_read(tmp_path):
    # the camera check reads frames where a scene has all of them, and runs from the boxes alone elsewhere:
    # CAVIAR-like scenes (no images), a missing video file or images for only some frames
    from pairint.data.schema import Frame, Scene
    from pairint.features.tables import has_pixels

    image = tmp_path / "f0.png"
    image.write_bytes(b"")
    frames = [Frame(index=k, time=k / 10, width=64, height=48) for k in range(3)]
    assert not has_pixels(Scene("boxes", frames, 10.0))
    assert not has_pixels(Scene("gone", frames, 10.0, video_path=tmp_path / "missing.avi"))
    some = [Frame(index=0, time=0.0, width=64, height=48, image_path=image), *frames[1:]]
    assert not has_pixels(Scene("some", some, 10.0))
    every = [Frame(index=k, time=k / 10, width=64, height=48, image_path=image) for k in range(3)]
    assert has_pixels(Scene("every", every, 10.0))


def _moving_panorama_frames(width=3760, height=480, cam_h=1.1, body=1.7, fps=10, n=11, v=0.8, w=0.3):
    """Standers at fixed ground points around a 360-degree camera that drives forward at ``v`` m/s while turning
    at ``w`` rad/s, and the camera's odometry pose per frame (REP 103: x forward, y left, yaw counter-clockwise)."""
    standers = [(3.0 * np.cos(a), 3.0 * np.sin(a)) for a in np.linspace(0.3, 5.9, 8)] + [(6.0, 2.0), (-4.0, -3.0)]
    frames = []
    for k in range(n):
        t = k / fps
        pose = (v * t, 0.0, w * t)
        boxes = []
        for px, py in standers:
            dx, dy = px - pose[0], py - pose[1]
            fwd = dx * np.cos(pose[2]) + dy * np.sin(pose[2])
            right = dx * np.sin(pose[2]) - dy * np.cos(pose[2])
            boxes.append(_panorama_box(np.hypot(dx, dy), np.arctan2(right, fwd) + np.pi, width, height, cam_h, body))
        frames.append((t, np.arange(1, len(boxes) + 1), np.asarray(boxes), pose))
    return frames, width, height


@pytest.mark.parametrize("odometry", [False, True])
def test_odometry_makes_ground_speed_one_over_the_ground(odometry):
    # a robot driving at 0.8 m/s and turning: people standing around it seem to move unless the camera's pose
    # from odometry puts their positions back on the ground
    frames, w, h = _moving_panorama_frames()
    tr = PersonMotionTracker({"refit_s": 0.0, "odometry": odometry})
    for t, ids, boxes, pose in frames:
        tr.update(t, ids, boxes, w, h, panoramic=True, ego_pose=pose)
    speed = tr.track_cues(frames[-1][1])[:, 0]
    if odometry:
        assert np.all(speed < 0.1), speed
    else:
        assert np.median(speed) > 0.6, speed


# people 3-8 m away: nearer, a person's feet leave the image and the box no longer gives their distance
PANORAMA = dict(pano=dict(weight=1.0, panoramic=True, height_m=[1.0, 1.2], tilt_deg=[0, 0], hfov_deg=[360, 360],
                          sizes=[[1880, 480]], fps_choices=[10], ego_motion_prob=1.0, ego_kinds=["forward", "pan"],
                          distance_m=[3.0, 8.0]))


def _robot_rows(root, camera_profiles: dict, trackers: dict, overrides=(), box_noise=None, n_scenes: int = 2):
    """``n_scenes`` unrendered demo scenes of ``camera_profiles`` whose lone people all walk toward or away from the
    camera, read back through the JRDB reader (odometry and focal length from the generator's files) and fed
    to one PersonMotionTracker per entry of ``trackers`` (name -> person_motion keys over the default); per
    person and frame from the tenth on: the truth (role, action, ground speed) and each tracker's ground speed
    under its name. ``box_noise``: the labelled boxes' annotation noise (None: none)."""
    names = ",".join(f"demo_{i:03d}" for i in range(n_scenes))
    cfg = load_config("stage2", [f"data.root={root}", f"data.generator.n_scenes={n_scenes}",
                                 "data.generator.frames_per_scene=40", "data.generator.render=false",
                                 "data.generator.singles_per_scene=[2,2]", f"data.splits.train=[{names}]",
                                 "data.splits.val=[demo_001]", "data.splits.test=[demo_001]", *overrides])
    cfg.data.generator.camera_profiles = OmegaConf.create(camera_profiles)
    cfg.data.generator.single_kinds = OmegaConf.create({"radial": 1.0})
    cfg.data.generator.box_noise = OmegaConf.create(box_noise or {"white": 0.0, "drift": 0.0, "drift_s": 1.0})
    ensure_demo_scenes(cfg.data)
    rows = []
    for scene in load_scenes(cfg.data, "train"):
        assert all(f.ego_pose is not None for f in scene.frames)
        truth = json.loads((Path(root) / "truth" / f"{scene.name}.json").read_text())["frames"]
        tracks = {name: PersonMotionTracker({**cfg.features.person_motion, **keys}) for name, keys in trackers.items()}
        for k, frame in enumerate(scene.frames):
            ids = frame.track_ids()
            speeds = {}
            for name, tr in tracks.items():
                tr.update(frame.time, ids, frame.boxes(), frame.width, frame.height, panoramic=frame.panoramic,
                          ego_pose=frame.ego_pose, focal_px=frame.focal_px)
                speeds[name] = tr.track_cues(ids)[:, 0]
            stem = next(s for s, f in truth.items() if abs(f["time_s"] - frame.time) < 1e-6)
            for i, tid in enumerate(ids.tolist()):
                p = truth[stem]["persons"].get(str(tid))
                if p is not None and k >= 10:
                    rows.append(dict(scene=scene.name, track=tid, role=p["role"], action=p["action"],
                                     truth=p["ground_speed_mps"], **{name: v[i] for name, v in speeds.items()}))
    return rows


def _standers_and_radial_walkers(rows):
    """Per person: those who stand throughout (not a walker who has just stopped: its 1 s estimate still
    remembers walking), and the lone walkers heading toward or away from the camera (they walk steadily; group
    walkers may stop and go)."""
    moved = {(r["scene"], r["track"]) for r in rows if r["action"] != "standing" or r["truth"] >= 0.1}
    standers = _per_person(rows, lambda r: (r["scene"], r["track"]) not in moved)
    walkers = _per_person(rows, lambda r: r["role"] == "radial" and r["action"] == "walking")
    assert len(standers) >= 2 and len(walkers) >= 1
    return standers, walkers


def _assert_walkers_keep_their_speed(walkers, within: float = 0.25):
    """Each walker's median estimated ground speed ("speed") is within ``within`` of its true median."""
    for key, rs in walkers.items():
        est, true = np.median([r["speed"] for r in rs]), np.median([r["truth"] for r in rs])
        assert abs(est - true) <= within * true, (key, est, true)


@pytest.mark.parametrize("panoramic", [False, True])
def test_odometry_from_the_generator_puts_a_driving_robots_view_back_on_the_ground(tmp_path, panoramic):
    # end to end through the demo's odometry files and the JRDB reader: a robot camera (pinhole or 360-degree)
    # driving forward and panning; standing people keep almost no ground speed with odometry and read about
    # the robot's speed without, walkers keep theirs (a brisk pan: a scene may draw panning without driving)
    cam = PANORAMA if panoramic else dict(CAMERA, fixed=dict(CAMERA["fixed"], ego_motion_prob=1.0,
                                                               ego_kinds=["forward", "pan"]))
    rows = _robot_rows(tmp_path / "demo", cam, {"raw": {"odometry": False}, "speed": {"odometry": True}},
                       ["data.generator.forward_mps=[0.8,1.0]", "data.generator.pan_deg_s=[6,8]"])
    standers, walkers = _standers_and_radial_walkers(rows)
    for key, rs in standers.items():
        assert np.median([r["speed"] for r in rs]) < 0.2, key
        assert np.median([r["raw"] for r in rs]) > 0.4, key
    _assert_walkers_keep_their_speed(walkers)


def test_a_driving_robots_own_focal_length_keeps_standing_people_still(tmp_path):
    # a wide lens (90 degrees) on a robot driving forward: read with the 60-degree prior, depths are 1.7 times too
    # large, so a standing person's distance shrinks 1.7 times as fast as odometry says the robot moved and the
    # rest reads as walking; with the camera's focal length from its scene_info (intrinsics) they stand still
    cam = dict(CAMERA, fixed=dict(CAMERA["fixed"], hfov_deg=[90, 90], ego_motion_prob=1.0, ego_kinds=["forward"]))
    rows = _robot_rows(tmp_path / "demo", cam, {"prior": {}, "speed": {"intrinsics": True}},
                       ["data.generator.forward_mps=[0.8,1.0]"])
    standers, walkers = _standers_and_radial_walkers(rows)
    assert np.median([r["speed"] for rs in standers.values() for r in rs]) < 0.15
    for key, rs in standers.items():
        assert np.median([r["speed"] for r in rs]) < 0.25, key
        assert np.median([r["prior"] for r in rs]) > 0.4, key
    _assert_walkers_keep_their_speed(walkers)


def _pitched_standers(t: float, amplitude_px: float, hz: float = 1.0, depths=(4.0, 6.0, 8.0, 10.0)) -> np.ndarray:
    """Boxes of people standing at ``depths`` before a level camera (1.5 m up, f = 500 px, 640 x 480 image), the
    whole image shifted vertically by ``amplitude_px`` sin(2 pi hz t), as a camera pitching about its axis."""
    f, cam_h, body = 500.0, 1.5, 1.7
    shift = amplitude_px * math.sin(2 * math.pi * hz * t)
    boxes = []
    for k, z in enumerate(depths):
        h = f * body / z
        foot = 240.0 + f * cam_h / z + shift
        boxes.append((320.0 + f * (k - 1.5) / z - 0.15 * h, foot - h, 0.3 * h, h))
    return np.asarray(boxes)


def test_the_pitch_jitter_estimate_is_the_common_shifts_variance_and_forgets_it():
    # a 1 Hz pitch of amplitude A: at the 0.25 s lag the estimate is the shift's variance, A^2 / 2. Then one person
    # alone on a still camera for longer than PITCH_MEMORY_S: the old readings leave and the foot rows count again
    tr = PersonMotionTracker({"refit_s": 0.0, "pitch_jitter": True})
    fps, amplitude = 30.0, 6.0
    for k in range(int(6 * fps)):
        tr.update(k / fps, [1, 2, 3, 4], _pitched_standers(k / fps, amplitude), 640, 480)
    assert tr.ground.pitch_jitter_px2 == pytest.approx(amplitude**2 / 2, rel=0.3)
    for k in range(int(6 * fps), int(18 * fps)):
        tr.update(k / fps, [1], _pitched_standers(k / fps, 0.0)[:1], 640, 480)
    assert tr.ground.pitch_jitter_px2 == 0.0
    still = PersonMotionTracker({"refit_s": 0.0, "pitch_jitter": True})
    rng = np.random.default_rng(0)
    for k in range(int(6 * fps)):
        boxes = _pitched_standers(k / fps, 0.0)
        boxes[:, 1] += rng.normal(0, 0.03, 4) * boxes[:, 3]  # each person's own box noise, no common shift
        still.update(k / fps, [1, 2, 3, 4], boxes, 640, 480)
    assert still.ground.pitch_jitter_px2 < 0.1 * amplitude**2 / 2


@pytest.mark.parametrize("wobble", [True, False])
def test_a_pitching_camera_is_measured_from_the_boxes_and_its_foot_rows_trusted_less(tmp_path, wobble):
    # a lawnmower's camera pitching by 1.5 degrees at 1-3 Hz: every foot row moves up and down together, box
    # heights do not, so depths from the foot rows swing and standing people seem to walk; pitch_jitter measures
    # the swing from pairs of persons and weighs the foot rows down. On a still camera with box noise it
    # measures nothing and leaves the speeds as they were
    cam = dict(CAMERA, fixed=dict(CAMERA["fixed"], height_m=[0.5, 0.6], tilt_deg=[0, 4], ego_motion_prob=float(wobble),
                                  ego_kinds=["wobble"], distance_m=[3.0, 8.0]))
    noise = None if wobble else {"white": 0.03, "drift": 0.04, "drift_s": 1.0}
    rows = _robot_rows(tmp_path / "demo", cam, {"plain": {}, "speed": {"pitch_jitter": True}},
                       ["data.generator.wobble_deg=[1.5,1.5]"], box_noise=noise, n_scenes=4)
    standers, _ = _standers_and_radial_walkers(rows)
    plain = np.median([r["plain"] for rs in standers.values() for r in rs])
    measured = np.median([r["speed"] for rs in standers.values() for r in rs])
    if wobble:
        assert measured < 0.8 * plain and measured < 0.1, (measured, plain)
    else:
        assert measured == pytest.approx(plain, rel=0.05), (measured, plain)


def test_previous_heights_are_those_of_the_frame_before():
    # limb motion removes the box's scale change since the previous frame: that frame's height, asked for
    # before or after this frame's update (a repeated time stamp replaces the frame, so it is not "before")
    tracker = PersonMotionTracker({})
    for t, h in ((0.0, 100.0), (0.1, 110.0)):
        tracker.update(t, [7], [[10.0, 20.0, 40.0, h]], 480, 360)
    assert tracker.previous_heights([7, 8], 0.2)[0] == 110.0 and np.isnan(tracker.previous_heights([7, 8], 0.2)[1])
    tracker.update(0.2, [7], [[10.0, 20.0, 40.0, 120.0]], 480, 360)
    assert tracker.previous_heights([7], 0.2)[0] == 110.0
    assert np.isnan(PersonMotionTracker({}).previous_heights([7], 0.0)[0])


def test_after_a_missed_detection_no_previous_height_is_taken_for_the_flows_step():
    # the flow spans 0.2 -> 0.3; track 7 was last seen at 0.1: its height change spans two steps, not one
    tracker = PersonMotionTracker({})
    tracker.update(0.1, [7, 8], [[10.0, 20.0, 40.0, 100.0], [90.0, 20.0, 40.0, 100.0]], 480, 360)
    tracker.update(0.2, [8], [[90.0, 20.0, 40.0, 104.0]], 480, 360)
    heights = tracker.previous_heights([7, 8], 0.3, at=0.2)
    assert np.isnan(heights[0]) and heights[1] == 104.0
    assert tracker.previous_heights([7], 0.3)[0] == 100.0  # without the flow's time: the last one before


def test_frames_updated_without_limb_values_are_left_out_of_the_limb_means():
    tracker = PersonMotionTracker({})
    for k in range(10):
        t = k / 10
        tracker.update(t, [7], [[10.0, 20.0, 40.0, 100.0]], 480, 360)  # no limb values: no flow this frame
        if k % 2:
            tracker.set_limb([7], np.array([[0.3, 0.1]]))
    np.testing.assert_allclose(tracker.limb_cues([7])[0, :2], [0.3, 0.1])


def test_limb_cues_do_not_depend_on_which_frames_get_features(tmp_path):
    # a pipeline asks for Stage 2 features only on frames where Stage 1 found pairs; the training tables ask
    # on every labelled frame. Each frame's limb motion still joins the windows, so both read the same cues
    cfg = load_config("stage2", [f"data.root={tmp_path / 'demo'}", "data.generator.n_scenes=1",
                                 "data.generator.frames_per_scene=16", "data.generator.groups_per_scene=[1,1]",
                                 "data.splits.train=[demo_000]", "data.splits.val=[demo_000]",
                                 "data.splits.test=[demo_000]", "features=motion", "features.motion=flow",
                                 "features.person_motion.enabled=true"])
    cfg.data.generator.camera_profiles = OmegaConf.create(CAMERA)
    ensure_demo_scenes(cfg.data)
    scene = load_scenes(cfg.data, "train")[0]
    every, sparse = Stage2Featurizer(cfg.features, cfg.flow), Stage2Featurizer(cfg.features, cfg.flow)
    cols = [every.names.index(n) for n in LIMB_FEATURE_NAMES]
    compared = 0
    with FrameReader(scene) as reader:
        for k, frame in enumerate(scene.frames):
            img = reader.image(frame)
            for fz in (every, sparse):
                fz.update(frame.time, frame.track_ids(), frame.boxes(), img, width=frame.width, height=frame.height)
            if k == 0 or len(frame.persons) < 2:
                continue
            ia, ib = np.array([0]), np.array([1])
            x_every = every.features(ia, ib, frame.height)
            if k % 4 == 0:  # the sparse caller skips three frames in four
                np.testing.assert_array_equal(sparse.features(ia, ib, frame.height)[:, cols], x_every[:, cols])
                compared += int(np.abs(x_every[:, cols]).sum() > 0)
    assert compared >= 2


@pytest.mark.parametrize("fps", [7.0, 15.0, 25.0, 30.0])
def test_features_do_not_hang_on_how_the_frame_times_were_computed(fps):
    """position / fps, position * (1 / fps) and a running sum of 1 / fps give the same frame times but for the
    last bits (a video's positions, a reader's times, a robot's clock), and an epoch clock's stamps are off by up
    to 1.2e-7 s: Stage 1's and Stage 2's features must agree to rounding. Before the refit, span and forget checks allowed for rounding, a refit or a track's
    first velocity slipped by a frame, and at 7, 15 and 30 fps a column differed by up to 12 (a speed over its
    error) and the ground speed by 0.19 m/s."""
    from pairint.features.pair_features import Stage1Featurizer

    frames, w, h = _approach(1.0, fps=fps, n=int(4 * fps))
    s1 = load_config("stage1", [])
    s2 = load_config("stage2", ["features=motion", "features.motion=track", "features.person_motion.enabled=true"])
    ia, ib = np.triu_indices(3, k=1)
    runs = []
    epoch = 1.7e9  # a robot's stamps: seconds since 1970, stepped by 2.4e-7 s in float64
    for clock in ("divided", "multiplied", "summed", "epoch"):
        stage1 = Stage1Featurizer(s1.features, s1.motion_features)
        stage2 = Stage2Featurizer(s2.features, s2.flow)
        rows, running = [], 0.0
        for k, (_, ids, boxes) in enumerate(frames):
            t = {"divided": k / fps, "multiplied": k * (1.0 / fps), "summed": running, "epoch": epoch + k / fps}[clock]
            running += 1.0 / fps
            stage1.update(t, ids, boxes, width=w, height=h)
            stage2.update(t, ids, boxes, None, width=w, height=h)
            rows.append(np.concatenate([stage1.features(ia, ib, w, h, False), stage2.features(ia, ib, h)], 1))
        runs.append(np.array(rows))
    assert np.abs(runs[0]).max() > 0.1  # the walker moves: the cues are not all zero
    for other in runs[1:3]:
        np.testing.assert_allclose(other, runs[0], atol=1e-6)
    # the epoch clock's times are off by up to 1.2e-7 s: speeds by that over a frame interval, no frame slips
    np.testing.assert_allclose(runs[3], runs[0], rtol=1e-4, atol=1e-4)


def _seated_among_upright(scale: float = 1.0, squash: float = 1.0, n_frames: int = 10):
    """Six people standing (boxes 20 x 60 px) and one sitting (20 x 35) in a 480 x 360 image at 10 fps, then
    the same scene with every box ``scale`` times larger in an image ``scale`` times larger, and box heights
    ``squash`` times shorter (a camera looking down shortens everyone alike)."""
    frames = []
    for k in range(n_frames):
        boxes = [[40.0 + 60 * i, 200.0, 20.0, 60.0] for i in range(6)] + [[420.0, 225.0, 20.0, 35.0]]
        b = np.asarray(boxes) * scale
        b[:, 1] += b[:, 3] * (1 - squash)  # the foot row stays
        b[:, 3] *= squash
        frames.append((k / 10.0, list(range(1, 8)), b))
    return frames, 480.0 * scale, 360.0 * scale


def test_relative_aspect_tells_a_sitting_person_from_standing_ones_whatever_the_camera():
    cues = []
    for scale, squash in ((1.0, 1.0), (2.0, 1.0), (1.0, 0.5)):
        frames, w, h = _seated_among_upright(scale, squash)
        tr = PersonMotionTracker({"refit_s": 0.0, "relative_aspect": True})
        for t, ids, boxes in frames:
            tr.update(t, ids, boxes, w, h)
        assert tr.cfg.track_cue_names[-1] == "relative_aspect"
        values = tr.track_values(list(range(1, 8)))
        np.testing.assert_allclose(values[:, -1:], tr.relative_aspects(list(range(1, 8))))
        cues.append(values[:, -1])
    standing, sitting = cues[0][:6], cues[0][6]
    np.testing.assert_allclose(standing, 0.0, atol=1e-9)
    assert sitting == pytest.approx(math.log(35 / 60))
    for other in cues[1:]:  # the same cue from a larger image and from a camera looking down
        np.testing.assert_allclose(other, cues[0], atol=1e-9)


def test_relative_aspect_is_zero_under_the_ground_check_where_no_one_is_seen_upright():
    """Seen from above (boxes wider than tall), a standing person's box is squat beside a walker's, which the
    stride stretches: there the cue would say sitting, so the ground check zeroes it."""
    frames, w, h = _seated_among_upright(squash=0.25)  # every box 15 px tall or less, 20 px wide
    checked = PersonMotionTracker({"refit_s": 0.0, "relative_aspect": True, "ground_check": True})
    plain_tr = PersonMotionTracker({"refit_s": 0.0, "relative_aspect": True})
    for t, ids, boxes in frames:
        checked.update(t, ids, boxes, w, h)
        plain_tr.update(t, ids, boxes, w, h)
    assert not checked.ground.upright
    np.testing.assert_array_equal(checked.relative_aspects(list(range(1, 8))), 0.0)
    assert plain_tr.relative_aspects(list(range(1, 8)))[-1, 0] == pytest.approx(math.log(35 / 60))
    frames, w, h = _seated_among_upright()
    upright = PersonMotionTracker({"refit_s": 0.0, "relative_aspect": True, "ground_check": True})
    for t, ids, boxes in frames:
        upright.update(t, ids, boxes, w, h)
    assert upright.relative_aspects(list(range(1, 8)))[-1, 0] == pytest.approx(math.log(35 / 60))


def test_relative_aspect_takes_upright_people_from_whole_boxes_only():
    """Boxes cut by the image's bottom border are squat because the border cuts them, not because their people
    sit: they do not set what upright looks like. One standing person's whole box, eight cut ones."""
    tr = PersonMotionTracker({"refit_s": 0.0, "relative_aspect": True})
    for k in range(5):
        cut = [[10.0 + 40 * i, 330.0, 20.0, 30.0] for i in range(8)]  # foot at the last row: 360
        tr.update(k / 10.0, list(range(1, 10)), np.asarray(cut + [[400.0, 100.0, 20.0, 60.0]]), 480.0, 360.0)
    values = tr.relative_aspects(list(range(1, 10)))
    assert values[-1, 0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(values[:-1, 0], math.log(30 / 60))


def test_relative_aspect_counts_a_frame_given_twice_once():
    """The same frame updated again (a caller correcting its boxes) replaces its boxes in the scene's
    reference instead of adding them a second time."""
    squat, tall = [[10.0, 100.0, 40.0, 40.0]] * 8, [[300.0, 100.0, 20.0, 60.0]]
    twice, once = (PersonMotionTracker({"refit_s": 0.0, "relative_aspect": True}) for _ in range(2))
    twice.update(0.0, list(range(1, 10)), np.asarray(squat + tall), 480.0, 360.0)
    twice.update(0.0, [9], np.asarray(tall), 480.0, 360.0)
    once.update(0.0, [9], np.asarray(tall), 480.0, 360.0)
    np.testing.assert_array_equal(twice.relative_aspects([9]), once.relative_aspects([9]))
    assert once.relative_aspects([9])[0, 0] == 0.0


def test_relative_aspect_is_off_by_default_and_three_pair_columns_when_on():
    feats = load_config("stage2", ["features=motion", "features.motion=track"]).features
    off = Stage2Featurizer(feats, None).names
    on = Stage2Featurizer(OmegaConf.merge(feats, {"person_motion": {"relative_aspect": True}}), None).names
    assert [n for n in on if n not in off] == ["relative_aspect_min", "relative_aspect_max", "relative_aspect_absdiff"]
    assert len(on) == len(off) + 3
    dropped = OmegaConf.merge(feats, {"person_motion": {"relative_aspect": True}, "exclude": ["relative_aspect_absdiff"]})
    assert Stage2Featurizer(dropped, None).names == [n for n in on if n != "relative_aspect_absdiff"]


def test_relative_aspect_separates_the_generators_sitting_people_from_its_standing_ones(tmp_path):
    """Demo scenes (boxes only) from every default camera profile (robots low and high, ceiling cameras,
    panoramas), with the generator's box noise: in each scene the median cue of its sitting people is below
    that of its standing ones. Pooled over the scenes it ranks them less well than the raw box aspect does
    (ROC AUC about 0.81 against 0.92 here): its zero point moves with how many of a scene's people sit. What it
    is for is a camera that squashes every box (tests above), where the raw aspect says sitting for everyone."""
    ov = [f"data.root={tmp_path / 'demo'}", "data.generator.n_scenes=12", "data.generator.frames_per_scene=30",
          "data.generator.render=false", "data.splits.train=rest", "data.splits.val=[demo_000]",
          "data.splits.test=[demo_001]"]
    cfg = load_config("stage2", ov)
    cfg.data.generator.group_types = OmegaConf.create({"standing": 0.5, "sitting": 0.5})
    ensure_demo_scenes(cfg.data)
    rows = []
    for scene in load_scenes(cfg.data, "all"):
        truth = json.loads((tmp_path / "demo" / "truth" / f"{scene.name}.json").read_text())["frames"]
        tracker = PersonMotionTracker({**cfg.features.person_motion, "relative_aspect": True})
        for frame in scene.frames:
            ids, boxes = frame.track_ids(), frame.boxes()
            tracker.update(frame.time, ids, boxes, frame.width, frame.height)
            cue = tracker.relative_aspects(ids)[:, 0]
            stem = next(s for s, f in truth.items() if abs(f["time_s"] - frame.time) < 1e-6)
            for i, tid in enumerate(ids.tolist()):
                p = truth[stem]["persons"].get(str(tid))
                if p is not None and p["action"] in ("sitting", "standing"):
                    rows.append((scene.name, p["action"], cue[i]))
    scenes = sorted({r[0] for r in rows if r[1] == "sitting"} & {r[0] for r in rows if r[1] == "standing"})
    assert len(scenes) >= 6
    for name in scenes:
        sit = np.median([r[2] for r in rows if r[0] == name and r[1] == "sitting"])
        stand = np.median([r[2] for r in rows if r[0] == name and r[1] == "standing"])
        assert sit < stand, name
    from sklearn.metrics import roc_auc_score

    assert roc_auc_score([r[1] == "standing" for r in rows], [r[2] for r in rows]) > 0.75
