"""Ground plane from boxes: boxes projected here from known 3D people with a known (level or tilted)
pinhole camera; recovered pairwise distances are compared with the true ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pairint.features.ground_plane import GroundPlaneEstimator, fit_ground_plane, prior_focal_px

HFOV = 60.0


def project(xz, heights, cam_h, tilt_deg, width, height, hfov_deg=HFOV):
    """Boxes (x, y, w, h) of upright people standing at ground points xz (N, 2: lateral, forward), seen by a
    camera cam_h above the ground pitched down by tilt_deg (x right, y down, principal point at the centre)."""
    f = width / (2 * math.tan(math.radians(hfov_deg) / 2))
    c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))

    def pixel(x, up, z):
        down = cam_h - up
        depth = z * c + down * s
        return width / 2 + f * x / depth, height / 2 + f * (down * c - z * s) / depth

    boxes = []
    for (x, z), body in zip(xz, heights):
        u_foot, v_foot = pixel(x, 0.0, z)
        _, v_head = pixel(x, body, z)
        u_side, _ = pixel(x + 0.22, 0.0, z)
        w = 2 * (u_side - u_foot)
        boxes.append((u_foot - w / 2, v_head, w, v_foot - v_head))
    return np.array(boxes)


def people_stream(rng, n_frames, cam_h, tilt, width, depth_range, height_sd=0.05):
    """Frames of random people inside the view: (boxes, true ground xz) per frame."""
    height = int(width * 0.75)
    for _ in range(n_frames):
        z = rng.uniform(*depth_range, 10)
        x = rng.uniform(-0.4, 0.4, 10) * z
        boxes = project(np.c_[x, z], rng.normal(1.7, height_sd, 10), cam_h, tilt, width, height)
        inside = (boxes[:, 0] > 0) & (boxes[:, 0] + boxes[:, 2] < width) & (boxes[:, 1] > 2) & \
                 (boxes[:, 1] + boxes[:, 3] < height - 2)
        yield boxes[inside], np.c_[x, z][inside], width, height


@pytest.mark.parametrize("width", [320, 1920])
@pytest.mark.parametrize("cam_h, tilt, depths", [(0.5, 0.0, (2, 15)), (1.5, 0.0, (2, 20)), (1.5, 4.0, (2, 20)),
                                                 (8.0, 25.0, (6, 30))])
def test_pairwise_distances_within_15_percent(cam_h, tilt, depths, width):
    rng = np.random.default_rng(int(cam_h * 10 + width))
    est = GroundPlaneEstimator(body_height_m=1.7)
    errors = []
    for k, (boxes, truth, w, h) in enumerate(people_stream(rng, 25, cam_h, tilt, width, depths)):
        est.update(boxes, w, h)
        if k < 8 or len(boxes) < 2:  # let the fit settle first
            continue
        ground = est.ground_positions(boxes)
        ia, ib = np.triu_indices(len(boxes), 1)
        true_d = np.linalg.norm(truth[ia] - truth[ib], axis=1)
        est_d = np.linalg.norm(ground[ia] - ground[ib], axis=1)
        errors.extend(np.abs(est_d - true_d) / true_d)
    assert not est.fit.from_prior
    assert est.camera_height_m == pytest.approx(cam_h, rel=0.1)
    assert np.median(errors) < 0.15
    assert np.quantile(errors, 0.75) < 0.2


def test_fit_recovers_a_level_camera_and_scales_with_the_image():
    rng = np.random.default_rng(3)
    boxes = np.concatenate([b for b, *_ in people_stream(rng, 5, 1.2, 0.0, 640, (2, 12), height_sd=0.0)])
    foot, h = boxes[:, 1] + boxes[:, 3], boxes[:, 3]
    fit = fit_ground_plane(foot, h)
    assert fit.slope == pytest.approx(1.7 / 1.2, rel=1e-6)
    assert fit.horizon_y == pytest.approx(240.0, abs=1e-6)  # level camera: horizon through the centre
    doubled = fit_ground_plane(2 * foot, 2 * h)
    assert doubled.slope == pytest.approx(fit.slope, rel=1e-9)
    assert doubled.horizon_y == pytest.approx(2 * fit.horizon_y, rel=1e-9)


def test_estimator_positions_do_not_change_when_the_image_is_scaled():
    rng = np.random.default_rng(5)
    frames = list(people_stream(rng, 12, 1.5, 3.0, 640, (2, 18)))
    a, b = GroundPlaneEstimator(), GroundPlaneEstimator()
    for boxes, _, w, h in frames:
        a.update(boxes, w, h)
        b.update(2 * boxes, 2 * w, 2 * h)
    boxes = frames[-1][0]
    np.testing.assert_allclose(b.ground_positions(2 * boxes), a.ground_positions(boxes), rtol=1e-5, atol=1e-5)
    assert b.horizon_y == pytest.approx(2 * a.horizon_y, rel=1e-5)


def test_outliers_are_trimmed():
    rng = np.random.default_rng(11)
    boxes = np.concatenate([b for b, *_ in people_stream(rng, 6, 1.2, 0.0, 640, (2, 12), height_sd=0.0)])
    foot, h = boxes[:, 1] + boxes[:, 3], boxes[:, 3].copy()
    h[::8] *= 0.55  # sitting people / truncated boxes
    fit = fit_ground_plane(foot, h)
    assert fit.slope == pytest.approx(1.7 / 1.2, rel=0.02)


def test_too_few_or_degenerate_samples_fall_back_to_the_prior():
    fit = fit_ground_plane([300.0, 310.0], [50.0, 55.0], prior_horizon_y=240.0, prior_slope=1.0)
    assert fit.from_prior and fit.horizon_y == 240.0
    same_row = fit_ground_plane(np.full(20, 300.0), np.linspace(40, 60, 20), prior_horizon_y=240.0, prior_slope=1.0)
    assert same_row.from_prior
    with pytest.raises(ValueError, match="no prior"):
        fit_ground_plane([300.0], [50.0])
    est = GroundPlaneEstimator(prior_camera_height_m=1.0)
    est.update(np.array([[100.0, 200, 20, 60]]), 640, 480)
    assert est.fit.from_prior and est.camera_height_m == pytest.approx(1.0)
    assert est.ground_positions(np.array([[100.0, 200, 20, 60]])).shape == (1, 2)


def test_level_camera_depth_scales_with_the_focal_prior_lateral_does_not():
    rng = np.random.default_rng(2)
    frames = list(people_stream(rng, 10, 1.2, 0.0, 640, (3, 12), height_sd=0.0))
    narrow, wide = GroundPlaneEstimator(hfov_deg=60.0), GroundPlaneEstimator(hfov_deg=90.0)
    for boxes, _, w, h in frames:
        narrow.update(boxes, w, h)
        wide.update(boxes, w, h)
    boxes, truth = frames[-1][0], frames[-1][1]
    gn, gw = narrow.ground_positions(boxes), wide.ground_positions(boxes)
    np.testing.assert_allclose(gn, truth, rtol=1e-6, atol=1e-6)  # right prior, exact boxes: exact
    np.testing.assert_allclose(gw[:, 0], gn[:, 0], rtol=1e-6)  # lateral: f-free
    ratio = prior_focal_px(640, 90.0) / prior_focal_px(640, 60.0)
    np.testing.assert_allclose(gw[:, 1], gn[:, 1] * ratio, rtol=1e-6)  # depth: scales with f


def test_pitch_jitter_makes_depth_follow_the_box_height_not_the_foot_row():
    # the camera pitches: every box moves up the image by a few pixels and keeps its height. The foot-row depth
    # follows the shift; with the measured jitter the blend leans on the box height, which did not move
    rng = np.random.default_rng(3)
    frames = list(people_stream(rng, 10, 1.5, 0.0, 640, (3, 10), height_sd=0.0))
    est = GroundPlaneEstimator()
    for boxes, _, w, h in frames:
        est.update(boxes, w, h)
    boxes, truth = frames[-1][0], frames[-1][1]
    pitched = boxes - [0.0, 8.0, 0.0, 0.0]  # about 1 degree at this focal length
    errors = {}
    for jitter in (0.0, 8.0, 80.0):
        est.pitch_jitter_px2 = jitter**2
        errors[jitter] = np.abs(est.ground_positions(pitched)[:, 1] - truth[:, 1])
    assert np.all(errors[0.0] > 0.1)  # metres: the shift reads as people nearer than they are
    assert np.all(errors[8.0] < 0.8 * errors[0.0]) and np.all(errors[80.0] < 0.1 * errors[0.0]), errors
    np.testing.assert_allclose(est.ground_positions(boxes), truth, rtol=1e-6, atol=1e-6)  # exact boxes stay exact


def test_panorama_positions_are_polar_with_the_exact_focal_length():
    width, height, cam_h = 3600.0, 480.0, 1.0
    f = width / (2 * math.pi)
    rho = np.array([2.0, 4.0, 6.0, 3.0, 5.0, 8.0, 2.5, 7.0, 3.5, 4.5])
    phi = np.linspace(0.2, 6.0, len(rho))
    # cylindrical projection of people of 1.7 m: v - cy = f * down / rho
    top = height / 2 + f * (cam_h - 1.7) / rho
    foot = height / 2 + f * cam_h / rho
    u = phi / (2 * math.pi) * width
    boxes = np.stack([u - 10, top, np.full_like(u, 20.0), foot - top], axis=1)
    est = GroundPlaneEstimator()
    est.update(boxes, width, height, panoramic=True)
    g = est.ground_positions(boxes)
    np.testing.assert_allclose(np.hypot(g[:, 0], g[:, 1]), rho, rtol=1e-6)
    np.testing.assert_allclose(np.arctan2(g[:, 1], g[:, 0]) % (2 * math.pi), phi, rtol=1e-6)


def test_boxes_of_a_side_view_are_a_reliable_plane_and_wide_boxes_from_above_are_not():
    rng = np.random.default_rng(7)
    side = GroundPlaneEstimator()
    for boxes, _, w, h in people_stream(rng, 20, 1.5, 4.0, 640, (2, 20)):
        side.update(boxes, w, h)
    assert side.reliable and side.relative_residual < 0.1
    # from above: box height unrelated to the foot row, boxes wider than tall
    above = GroundPlaneEstimator()
    for _ in range(20):
        hh = rng.uniform(30, 60, 8)
        above.update(np.c_[rng.uniform(0, 300, 8), rng.uniform(0, 200, 8), 1.6 * hh, hh], 384, 288)
    assert not above.reliable
    # the same law with every box squeezed wider than tall: the fit holds, the view is not upright
    squeezed = GroundPlaneEstimator()
    for boxes, _, w, h in people_stream(rng, 20, 1.5, 4.0, 640, (2, 20)):
        squeezed.update(np.c_[boxes[:, :2], 3.0 * boxes[:, 3], boxes[:, 3]], w, h)
    assert squeezed.relative_residual < 0.1 and not squeezed.reliable
