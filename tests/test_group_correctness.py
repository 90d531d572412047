"""Group correctness (DANTE / T-DANTE definition) on hand-made frames."""

from __future__ import annotations

import pytest

from pairint.tasks.metrics import frame_group_precision_recall, group_correctness, group_correctness_scores

TWO_THIRDS = 2 / 3


def test_two_of_three_members_match_at_two_thirds_but_not_at_one():
    true = [{1, 2, 3}]
    pred = [{1, 2}, {3}]
    assert group_correctness(pred, true, TWO_THIRDS) == (1, 1, 1)
    assert group_correctness(pred, true, 1.0) == (0, 1, 1)


def test_match_is_judged_against_the_larger_group():
    # 2 of the true pair found, but the prediction holds 4: 2/4 < 2/3
    assert group_correctness([{1, 2, 3, 4}], [{1, 2}], TWO_THIRDS)[0] == 0
    # 3 of 4 agree either way: 3/4 >= 2/3
    assert group_correctness([{1, 2, 3}], [{1, 2, 3, 4}], TWO_THIRDS)[0] == 1
    # 2 of 4: no
    assert group_correctness([{1, 2}], [{1, 2, 3, 4}], TWO_THIRDS)[0] == 0


def test_singletons_are_not_groups():
    assert group_correctness([{1}, {2}], [{1}, {2}], TWO_THIRDS) == (0, 0, 0)
    assert frame_group_precision_recall([{1}, {2}], [{1}, {2}], TWO_THIRDS) == (1.0, 1.0)


def test_empty_frame_conventions():
    assert frame_group_precision_recall([{1, 2}], [], TWO_THIRDS) == (0.0, 1.0)
    assert frame_group_precision_recall([], [{1, 2}], TWO_THIRDS) == (1.0, 0.0)


def test_per_frame_precision_recall_are_averaged_before_f1():
    frames = [
        ([{1, 2}, {3, 4}], [{1, 2}]),      # P = 1/2, R = 1
        ([{5, 6}], [{5, 6}, {7, 8}]),      # P = 1,   R = 1/2
    ]
    s = group_correctness_scores(frames, TWO_THIRDS)
    assert s["group_precision"] == pytest.approx(0.75)
    assert s["group_recall"] == pytest.approx(0.75)
    assert s["group_f1"] == pytest.approx(0.75)
    assert s["micro_f1"] == pytest.approx(2 * 2 / (3 + 3))


def test_bad_criterion_and_no_frames_are_errors():
    with pytest.raises(ValueError, match="criterion"):
        group_correctness([], [], 0.5)
    with pytest.raises(ValueError, match="at least one frame"):
        group_correctness_scores([], TWO_THIRDS)
