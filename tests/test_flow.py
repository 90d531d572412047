"""Dense flow, ego-motion compensation and integral-image box statistics (pairint.features.flow)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pairint.features.flow import (
    BOX_CHANNELS,
    BoxFlowStats,
    CompensationSample,
    FlowConfig,
    FlowEstimator,
    FlowField,
    background_mask,
    box_rects,
    camera_motion,
    compensated_flow,
    compensation_report,
    dense_flow,
    grey_at_scale,
    homography_flow,
)

CONF = Path(__file__).resolve().parents[1] / "pairint" / "conf"


def flow_conf(name: str = "farneback", **overrides):
    cfg = OmegaConf.load(CONF / "flow" / f"{name}.yaml")
    for key, value in overrides.items():
        OmegaConf.update(cfg, key, value)
    return cfg


def texture(h: int, w: int, seed: int) -> np.ndarray:
    """BGR uint8 multi-scale noise: trackable at every pyramid level."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w), np.float32)
    for sigma in (1.0, 3.0, 8.0):
        n = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), sigma)
        img += n / n.std()
    img = (img - img.min()) / (img.max() - img.min()) * 255
    return cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_GRAY2BGR)


def camera_homography(kind: str, w: int, h: int) -> np.ndarray:
    """Camera motion about the image centre: pan, zoom (forward motion) or a small roll."""
    c = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1.0]])
    if kind == "pan":
        a = np.array([[1, 0, 3.0], [0, 1, 1.0], [0, 0, 1.0]])
    elif kind == "zoom":
        a = np.diag([1.02, 1.02, 1.0])
    elif kind == "rotate":
        t = math.radians(1.0)
        a = np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1.0]])
    else:
        raise ValueError(kind)
    return c @ a @ np.linalg.inv(c)


def ego_motion_pair(kind: str, w: int = 320, h: int = 240, own=(4, -2), seed: int = 0) -> CompensationSample:
    """Background warped by a known homography; a textured blob that moves by ``own`` px on its own
    (relative to where the background under it went)."""
    bg = texture(h, w, seed)
    bw, bh = 56, 120
    blob = texture(bh, bw, seed + 100)
    H = camera_homography(kind, w, h)
    prev = bg.copy()
    curr = cv2.warpPerspective(bg, H, (w, h), borderMode=cv2.BORDER_REFLECT)
    x0, y0 = 84, 60
    prev[y0 : y0 + bh, x0 : x0 + bw] = blob
    c0 = np.array([x0 + bw / 2, y0 + bh / 2, 1.0])
    hc = H @ c0
    hc = hc[:2] / hc[2]
    x1, y1 = int(round(hc[0] - bw / 2 + own[0])), int(round(hc[1] - bh / 2 + own[1]))
    curr[y1 : y1 + bh, x1 : x1 + bw] = blob
    motion = np.array([x1 + bw / 2, y1 + bh / 2]) - hc  # own motion after pasting on whole pixels
    boxes = np.array([[x0, y0, bw, bh], [x1, y1, bw, bh]], float)
    core = np.array([[x0 + 0.25 * bw, y0 + 0.25 * bh, 0.5 * bw, 0.5 * bh]])
    return CompensationSample(prev, curr, boxes, core, motion[None])


# ---------------------------------------------------------------------------------------------------- config


def test_both_flow_confs_parse_with_their_backend():
    fb = FlowConfig.from_config(flow_conf("farneback"))
    assert fb.backend == "farneback"
    assert dict(fb.farneback) == dict(pyr_scale=0.5, levels=3, winsize=15, iterations=3, poly_n=5, poly_sigma=1.2, flags=0)
    dis = FlowConfig.from_config(flow_conf("dis"))
    assert dis.backend == "dis" and dis.dis_preset in ("ultrafast", "fast", "medium")
    assert FlowConfig.from_config(fb) is fb


def test_flow_conf_errors_name_the_key():
    cfg = flow_conf()
    del cfg["homography"]
    with pytest.raises(KeyError, match="homography"):
        FlowConfig.from_config(cfg)
    with pytest.raises(ValueError, match="backend"):
        FlowConfig.from_config(flow_conf(backend="lucas"))
    with pytest.raises(ValueError, match="compensation"):
        FlowConfig.from_config(flow_conf(compensation="affine"))
    with pytest.raises(ValueError, match="preset"):
        FlowConfig.from_config(flow_conf("dis", **{"dis.preset": "turbo"}))
    with pytest.raises(ValueError, match="overrides"):
        FlowConfig.from_config(flow_conf("dis", **{"dis.overrides": {"warp_speed": 1}}))


# ---------------------------------------------------------------------------------------------------- flow


@pytest.mark.parametrize("name", ["farneback", "dis"])
@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_dense_flow_recovers_a_known_shift_at_every_scale(name, scale):
    img = texture(200, 240, 1)
    shift = np.float32([[1, 0, 4], [0, 1, -2]])
    curr = cv2.warpAffine(img, shift, (240, 200), borderMode=cv2.BORDER_REFLECT)
    extra = {"dis.preset": "medium"} if name == "dis" else {}
    ff = dense_flow(img, curr, flow_conf(name, scale=scale, compensation="none", **extra))
    assert ff.flow.dtype == np.float32
    assert ff.flow.shape == (int(round(200 * scale)), int(round(240 * scale)), 2)
    assert ff.scale == scale and ff.compensation == "none"
    inner = ff.flow[10:-10, 10:-10].reshape(-1, 2)
    np.testing.assert_allclose(np.median(inner, axis=0) / scale, [4, -2], atol=0.15)


@pytest.mark.parametrize("direction, low, high", [("forward", 0.80, 0.93), ("backward", 0.95, 1.05)])
def test_backward_flow_reads_the_motion_inside_the_current_box(direction, low, high):
    """A textured patch moves 12 px a frame (30 % of its width: a brisk walker at 5 fps). Read inside the
    patch's current box, forward flow has the strip it just moved into at the background's 0 and falls short
    of the motion; backward flow is laid out on the current frame and reads it."""
    bg, patch = texture(200, 320, 1), texture(80, 40, 2)

    def frame(x):
        img = bg.copy()
        img[60:140, x:x + 40] = patch
        return img

    ff = dense_flow(frame(100), frame(112), flow_conf("dis", scale=1.0, compensation="none", direction=direction,
                                                      **{"dis.preset": "medium"}))
    assert low < float(ff.flow[60:140, 112:152, 0].mean()) / 12.0 < high


def test_grey_at_scale_accepts_bgr_bgra_and_grey_and_rejects_the_rest():
    bgr = texture(40, 60, 2)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(grey_at_scale(bgr, 1.0), grey)
    np.testing.assert_array_equal(grey_at_scale(cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA), 1.0), grey)
    np.testing.assert_array_equal(grey_at_scale(grey, 1.0), grey)
    assert grey_at_scale(bgr, 0.5).shape == (20, 30)
    with pytest.raises(ValueError, match="uint8"):
        grey_at_scale(bgr.astype(np.float32), 1.0)
    with pytest.raises(ValueError, match="shape"):
        grey_at_scale(np.zeros((4, 4, 2), np.uint8), 1.0)


def test_frames_of_different_size_are_an_error():
    with pytest.raises(ValueError, match="sizes differ"):
        dense_flow(texture(40, 60, 0), texture(40, 62, 0), flow_conf())


def test_dis_gives_the_same_flow_whatever_frame_size_it_saw_before():
    cfg = flow_conf("dis", scale=1.0, compensation="none")
    big, small = texture(120, 160, 7), texture(30, 40, 8)
    fresh = FlowEstimator(cfg).flow(big, np.roll(big, 3, axis=1)).flow
    est = FlowEstimator(cfg)
    est.flow(small, np.roll(small, 2, axis=0))  # OpenCV's DIS would keep this size's pyramid depth
    np.testing.assert_array_equal(est.flow(big, np.roll(big, 3, axis=1)).flow, fresh)


def test_streaming_estimator_matches_the_pairwise_call():
    a, b = texture(80, 100, 3), texture(80, 100, 4)
    cfg = flow_conf("dis", scale=0.5)
    est = FlowEstimator(cfg)
    assert est.step(a) is None  # nothing to compare the first frame with
    streamed = est.step(b)
    np.testing.assert_array_equal(streamed.flow, dense_flow(a, b, cfg).flow)
    est.reset()
    assert est.step(b) is None


# ---------------------------------------------------------------------------------------------------- compensation


def test_background_mask_leaves_out_grown_boxes_and_the_border():
    cfg = flow_conf(**{"background.box_margin": 0.25, "background.border": 0.1})
    mask = background_mask((100, 200), np.array([[80, 40, 20, 40]]), 1.0, cfg)
    assert not mask[:10].any() and not mask[-10:].any() and not mask[:, :20].any() and not mask[:, -20:].any()
    assert not mask[30:90, 75:105].any()  # box 80..100 x 40..80 grown by 5 px / 10 px
    assert mask[50, 60] and mask[50, 110] and mask[25, 90]
    half = background_mask((50, 100), np.array([[80, 40, 20, 40]]), 0.5, cfg)
    assert not half[15:45, 38:52].any() and half[25, 30]


def test_homography_flow_matches_opencv():
    H = np.array([[1.02, 0.01, 3.0], [0.005, 0.99, -2.0], [1e-5, 2e-5, 1.0]])
    ys, xs = np.mgrid[0:30, 0:40].astype(np.float32)
    pts = np.stack([xs, ys], -1).reshape(-1, 1, 2)
    expected = cv2.perspectiveTransform(pts, H).reshape(30, 40, 2) - np.stack([xs, ys], -1)
    np.testing.assert_allclose(homography_flow(H, (30, 40)), expected, atol=1e-4)


@pytest.mark.parametrize("kind", ["pan", "zoom", "rotate"])
def test_homography_compensation_removes_camera_motion_and_keeps_the_blob(kind):
    sample = ego_motion_pair(kind)
    rep = compensation_report([sample], flow_conf(scale=1.0))
    none, hom = rep["none"], rep["homography"]
    assert none["background_residual_px"] > 1.0  # the camera really moved
    assert hom["applied"] == {"homography": 1}
    assert hom["background_residual_px"] < 0.1
    assert hom["background_residual_px"] < 0.05 * none["background_residual_px"]
    assert hom["object_error_px"] < 0.3  # the blob's own 4.5 px motion survives
    assert none["object_error_px"] > 0.8  # ... which raw flow gets wrong by the camera motion


@pytest.mark.parametrize("compensation", ["homography", "median"])
@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_camera_motion_reads_a_pan_in_image_heights_per_second(compensation, scale):
    # the camera pans the background 3 px right, 1 px down between frames 0.1 s apart on a 240 px tall image,
    # while a boxed blob (a person) moves 10 px further on its own: the camera sweeps hypot(3, 1) / 240 image
    # heights in 0.1 s, whatever the working scale; a still camera reads ~0
    sample = ego_motion_pair("pan", own=(10, 0))
    cfg = flow_conf("dis", scale=scale, compensation=compensation, **{"dis.preset": "medium"})
    moving = dense_flow(sample.prev, sample.curr, cfg, sample.boxes)
    still = dense_flow(sample.prev, sample.prev, cfg, sample.boxes)
    assert moving.compensation == still.compensation == compensation
    assert camera_motion(moving, 0.1) == pytest.approx(math.hypot(3, 1) / 240 / 0.1, rel=0.1)
    assert camera_motion(still, 0.1) < 0.01
    assert camera_motion(moving, 0.2) == pytest.approx(camera_motion(moving, 0.1) / 2)


def test_camera_motion_is_unknown_without_a_background_model():
    sample = ego_motion_pair("pan")
    field = dense_flow(sample.prev, sample.curr, flow_conf("dis", compensation="none"), sample.boxes)
    assert math.isnan(camera_motion(field, 0.1))
    fitted = dense_flow(sample.prev, sample.curr, flow_conf("dis"), sample.boxes)
    assert math.isnan(camera_motion(fitted, 0.0))  # no time between the frames: no speed
    # every person box covering the image: too few background points, no model, unknown
    covered = dense_flow(sample.prev, sample.curr, flow_conf("dis"), np.array([[0.0, 0.0, 320.0, 240.0]]))
    assert covered.compensation == "none" and math.isnan(camera_motion(covered, 0.1))


def test_median_compensation_handles_a_pan_but_not_zoom_or_rotation():
    rep = compensation_report([ego_motion_pair("pan")], flow_conf())
    assert rep["median"]["background_residual_px"] < 0.1
    assert rep["median"]["object_error_px"] < 0.3
    for kind in ("zoom", "rotate"):
        rep = compensation_report([ego_motion_pair(kind)], flow_conf())
        # a median cannot model a flow field that varies over the image: most of it remains
        assert rep["median"]["background_residual_px"] > 0.5 * rep["none"]["background_residual_px"]
        assert rep["median"]["background_residual_px"] > 10 * rep["homography"]["background_residual_px"]


def test_report_without_objects_has_no_object_error():
    s = ego_motion_pair("pan")
    rep = compensation_report([CompensationSample(s.prev, s.curr, s.boxes)], flow_conf("dis"), methods=("median",))
    assert set(rep) == {"median"}
    assert rep["median"]["object_error_px"] is None and rep["median"]["samples"] == 1


def test_compensation_falls_back_when_the_background_is_unusable():
    cfg = flow_conf()
    rng = np.random.default_rng(0)
    noise = rng.uniform(-20, 20, (120, 160, 2)).astype(np.float32)
    ff = compensated_flow(noise, 1.0, None, cfg, method="homography")
    assert ff.compensation == "median"  # no homography has 40 inliers within 1 px in pure noise
    np.testing.assert_allclose(ff.flow, noise - ff.background, atol=1e-5)
    everything = np.array([[0, 0, 160, 120]], float)
    ff = compensated_flow(noise, 1.0, everything, cfg, method="homography")
    assert ff.compensation == "none" and ff.background is None
    np.testing.assert_array_equal(ff.flow, noise)


def test_median_compensation_subtracts_the_background_median():
    flow = np.zeros((100, 100, 2), np.float32)
    flow[...] = (2.0, -1.0)
    flow[20:60, 30:50] = (7.0, 0.0)  # a person moving on top of the pan
    ff = compensated_flow(flow, 1.0, np.array([[30, 20, 20, 40]], float), flow_conf(), method="median")
    assert ff.compensation == "median"
    np.testing.assert_allclose(ff.background, [2.0, -1.0])
    np.testing.assert_allclose(ff.flow[40, 40], [5.0, 1.0])
    np.testing.assert_allclose(ff.flow[90, 90], [0.0, 0.0])


# ---------------------------------------------------------------------------------------------------- box stats


def test_box_rects_truncate_like_int_and_clip_to_the_image():
    boxes = np.array(
        [[10.7, 5.2, 20.6, 10.9], [-3.5, -2.0, 10.0, 8.0], [95.0, 45.0, 20.0, 20.0], [200.0, 10.0, 5.0, 5.0]]
    )
    r = box_rects(boxes, 1.0, (50, 100))
    np.testing.assert_array_equal(r[0], [10, 5, 31, 16])  # int(10.7 + 20.6) = 31
    np.testing.assert_array_equal(r[1], [0, 0, 6, 6])  # int(-3.5) = -3 -> 0
    np.testing.assert_array_equal(r[2], [95, 45, 100, 50])
    assert r[3, 2] == r[3, 0]  # entirely outside: empty
    np.testing.assert_array_equal(box_rects(boxes[:1], 0.5, (25, 50))[0], [5, 2, 15, 8])


def brute_union(flow, rects, a, b):
    mask = np.zeros(flow.shape[:2], bool)
    for i in (a, b):
        x1, y1, x2, y2 = rects[i]
        mask[y1:y2, x1:x2] = True
    fx, fy = flow[..., 0][mask].astype(np.float64), flow[..., 1][mask].astype(np.float64)
    mag = np.hypot(fx, fy)
    sums = np.array([mag.sum(), (mag**2).sum(), np.abs(fx).sum(), np.abs(fy).sum(), fx.sum(), fy.sum()])
    return mask.sum(), sums, mag, fx, fy


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_union_sums_equal_the_pixel_union_of_the_masks(scale):
    rng = np.random.default_rng(5)
    h, w = int(120 * scale), int(160 * scale)
    flow = rng.normal(0, 3, (h, w, 2)).astype(np.float32)
    boxes = np.array(
        [[10, 10, 40, 80], [30, 20, 40, 80], [100, 5, 30, 60], [150, 100, 40, 40], [-20, -20, 10, 10], [35, 25, 10, 10]],
        float,
    )
    stats = BoxFlowStats(FlowField(flow, scale), boxes)
    rects = box_rects(boxes, scale, (h, w))
    ia, ib = np.triu_indices(len(boxes), 1)
    sums, counts = stats.union_sums(ia, ib)
    for k, (a, b) in enumerate(zip(ia, ib)):
        n, expected, *_ = brute_union(flow, rects, a, b)
        assert counts[k] == n
        np.testing.assert_allclose(sums[k], expected, rtol=2e-5, atol=1e-3)  # |f|, f: float32 integrals
    swapped, swapped_counts = stats.union_sums(ib, ia)
    np.testing.assert_array_equal(sums, swapped)
    np.testing.assert_array_equal(counts, swapped_counts)
    per_box = stats.box_sums()
    assert per_box.shape == (len(boxes), len(BOX_CHANNELS))
    np.testing.assert_array_equal(per_box[4], 0.0)  # the box outside the image


@pytest.mark.parametrize("stride", [1, 2, 3])
def test_direction_sums_count_pixels_above_the_threshold_on_the_stride_lattice(stride):
    rng = np.random.default_rng(6)
    flow = rng.normal(0, 2, (60, 80, 2)).astype(np.float32)
    boxes = np.array([[5, 5, 30, 40], [21, 11, 40, 40], [3, 7, 1, 1]], float)  # the last is 1 px
    stats = BoxFlowStats(FlowField(flow, 1.0), boxes, direction_stride=stride)
    rects = box_rects(boxes, 1.0, (60, 80))
    on_lattice = np.zeros((60, 80), bool)
    on_lattice[::stride, ::stride] = True  # image coordinates that are multiples of the stride

    def brute(region, tau):
        fx, fy = flow[..., 0][region], flow[..., 1][region]
        mag = np.hypot(fx, fy)
        keep = mag > tau
        return [(fx[keep] / mag[keep]).sum(), (fy[keep] / mag[keep]).sum(), keep.sum(), region.sum()]

    def box_mask(i):
        m = np.zeros((60, 80), bool)
        x1, y1, x2, y2 = rects[i]
        m[y1:y2, x1:x2] = True
        return m

    d = stats.direction_sums(np.array([1.9, 3.0]), np.array([0, 0]), np.array([1, 1]))
    for row, tau in zip(d, (1.9, 3.0)):
        np.testing.assert_allclose(row, brute((box_mask(0) | box_mask(1)) & on_lattice, tau), rtol=1e-4, atol=1e-4)
    per_box = stats.direction_sums(np.array([1.9, 1.9, 1.9]), np.array([0, 1, 2]))
    for i in range(3):
        np.testing.assert_allclose(per_box[i], brute(box_mask(i) & on_lattice, 1.9), rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(stats.direction_sums([1.9, 3.0], [1, 1], [0, 0]), d)  # symmetric


def test_box_stats_with_every_box_outside_the_image_are_zero():
    stats = BoxFlowStats(FlowField(np.ones((20, 20, 2), np.float32), 1.0), np.array([[50, 50, 5, 5.0]]))
    assert stats.counts[0] == 0
    np.testing.assert_array_equal(stats.box_sums(), 0.0)
    np.testing.assert_array_equal(stats.direction_sums([1.0], [0]), 0.0)
