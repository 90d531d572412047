import numpy as np
import pytest

from pairint.features.geometry import STAGE1_FEATURE_NAMES, normalised_center_distance, stage1_pair_features


def test_hand_computed_values():
    # A at x 100..140 (cx 120), y 50..150 (cy 100); B at x 200..260 (cx 230), y 60..140 (cy 100)
    boxes = np.array([[100, 50, 40, 100], [200, 60, 60, 80]], float)
    f = stage1_pair_features(boxes, np.array([0]), np.array([1]), width=1000, height=500, panoramic=False)[0]
    dx, dy = 110.0, 0.0
    expect = [
        (dx - 50) / 1000,                    # gap between the boxes over image width
        80 / 100,                            # height ratio
        dx / 1000,                           # ground distance
        80 / 80,                             # vertical overlap 60..140 over min height
        4000 / 4800,                         # area ratio
        np.hypot(dx, dy) / np.sqrt(4000 + 4800),
        0.0,
    ]
    np.testing.assert_allclose(f, expect, rtol=1e-5)
    assert len(STAGE1_FEATURE_NAMES) == 7


def test_symmetric_exactly():
    rng = np.random.default_rng(0)
    boxes = np.c_[rng.uniform(0, 600, (9, 2)), rng.uniform(5, 80, (9, 2))]
    ia, ib = np.triu_indices(9, 1)
    f_ab = stage1_pair_features(boxes, ia, ib, 648, 486, False)
    f_ba = stage1_pair_features(boxes, ib, ia, 648, 486, False)
    assert np.array_equal(f_ab, f_ba)


def test_panorama_seam_wraps_only_for_panoramas():
    # one person at the far left, one at the far right of a 3760-px panorama: 40 px apart across the seam
    boxes = np.array([[0, 100, 20, 100], [3720, 100, 20, 100]], float)
    pano = stage1_pair_features(boxes, np.array([0]), np.array([1]), 3760, 480, True)[0]
    flat = stage1_pair_features(boxes, np.array([0]), np.array([1]), 3760, 480, False)[0]
    assert pano[2] == pytest.approx(40 / 3760)
    assert flat[2] == pytest.approx(3720 / 3760)
    assert pano[0] == pytest.approx((40 - 20) / 3760)


def test_scale_free_terms_invariant_to_image_scale():
    boxes = np.array([[100, 50, 40, 100], [200, 60, 60, 80]], float)
    a = stage1_pair_features(boxes, [0], [1], 1000, 500, False)
    b = stage1_pair_features(boxes * 2, [0], [1], 2000, 1000, False)
    np.testing.assert_allclose(a, b, rtol=1e-5)
    d = normalised_center_distance(boxes, np.array([0]), np.array([1]), 1000, False)
    assert d[0] == pytest.approx(110 / 90)
