import numpy as np
import pytest

from pairint.groups import connected_groups, majority_type
from pairint.metrics import GroupEvaluator, causal_pair_smoothing, matched_groups, membership_correct, pair_scores


def test_connected_groups_includes_singletons():
    assert connected_groups([1, 2, 3, 4, 5], [(1, 2), (2, 3)]) == [{1, 2, 3}, {4}, {5}]
    assert connected_groups([], []) == []


def test_membership_correct_hungarian():
    true = [{1, 2, 3}, {4, 5}, {6}]
    pred = [{1, 2}, {3, 4, 5}, {6}]
    # best matching: {1,2}<->{1,2,3} (2), {3,4,5}<->{4,5} (2), {6}<->{6} (1)
    assert membership_correct(pred, true) == 5
    assert membership_correct(true, true) == 6
    # everyone merged into one group: only the largest true group can be matched
    assert membership_correct([{1, 2, 3, 4, 5, 6}], true) == 3


def test_group_f1_iou():
    assert matched_groups([{1, 2}], [{1, 2, 3}]) == 1  # IoU 2/3
    assert matched_groups([{1, 2}], [{1, 2, 3, 4, 5}]) == 0  # IoU 0.4


def _frame_table():
    # one frame, persons 1..4; true groups {1,2}, {3}, {4}
    ta = np.array([1, 1, 1, 2, 2, 3])
    tb = np.array([2, 3, 4, 3, 4, 4])
    y = np.array([1, 0, 0, 0, 0, 0])
    return np.zeros(6, np.int64), ta, tb, y


def test_group_evaluator_scores():
    keys, ta, tb, y = _frame_table()
    ev = GroupEvaluator(keys, ta, tb, y)
    perfect = ev.scores(y == 1)
    assert perfect == {"membership_accuracy": 1.0, "group_f1": 1.0}
    none = ev.scores(np.zeros(6, bool))
    assert none["membership_accuracy"] == pytest.approx(3 / 4)  # {1},{2},{3},{4}: 1 of {1,2} + 3 and 4
    assert none["group_f1"] == 0.0
    chain = ev.scores(np.array([1, 0, 0, 1, 0, 0], bool))  # {1,2,3}
    assert chain["membership_accuracy"] == pytest.approx(3 / 4)
    assert chain["group_f1"] == pytest.approx(1.0)  # IoU 2/3 >= 0.5


def test_pair_scores():
    s = pair_scores(np.array([0.9, 0.2, 0.8, 0.1]), np.array([1, 1, 0, 0]), 0.5)
    assert s["pair_precision"] == pytest.approx(0.5)
    assert s["pair_recall"] == pytest.approx(0.5)


def test_causal_smoothing_uses_only_the_past_of_the_same_pair():
    scene = np.zeros(6, np.int64)
    frame = np.array([0, 1, 2, 3, 0, 1])
    ta = np.array([1, 1, 1, 1, 5, 5])
    tb = np.array([2, 2, 2, 2, 6, 6])
    v = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 1.0])
    s = causal_pair_smoothing(scene, frame, ta, tb, v, window=2)
    np.testing.assert_allclose(s, [1.0, 0.5, 0.0, 0.5, 0.0, 0.5])
    np.testing.assert_allclose(causal_pair_smoothing(scene, frame, ta, tb, v, 1), v)


def test_majority_type_ties_deterministic():
    assert majority_type([1, 0, 1, 0]) == 0
    assert majority_type([2, 2, 1]) == 2
    assert majority_type([]) is None
