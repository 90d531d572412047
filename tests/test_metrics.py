import numpy as np
import pytest

from pairint.data.grouping import connected_groups, majority_type
from pairint.inference.results import GroupResult
from pairint.tasks.metrics import GroupEvaluator, best_threshold, matched_groups, membership_correct, pair_scores
from pairint.models.temporal_smoothing import StreamingPairSmoother, causal_pair_smoothing, centered_pair_smoothing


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
    time = np.array([0.0, 0.1, 0.2, 0.3, 0.0, 0.1])
    ta = np.array([1, 1, 1, 1, 5, 5])
    tb = np.array([2, 2, 2, 2, 6, 6])
    v = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 1.0])
    # a 0.15 s window holds this frame and the previous one (frames 0.1 s apart)
    s = causal_pair_smoothing(scene, time, ta, tb, v, window_s=0.15)
    np.testing.assert_allclose(s, [1.0, 0.5, 0.0, 0.5, 0.0, 0.5])
    np.testing.assert_allclose(causal_pair_smoothing(scene, time, ta, tb, v, 0.0), v)
    # the same motion at twice the frame rate gives the same smoothing per second
    s2 = causal_pair_smoothing(np.zeros(3, np.int64), np.array([0.0, 0.05, 0.1]), np.ones(3), np.full(3, 2),
                               np.array([1.0, 0.0, 0.0]), window_s=0.12)
    np.testing.assert_allclose(s2, [1.0, 0.5, 1 / 3])


def test_window_edges_hold_for_a_long_recording_of_many_pairs():
    """A window's edges (a row exactly half a window away is in) must not depend on how many pairs share the
    recording or how long it is: 20,000 pairs seen over an hour put the rows far apart on the sort axis, where
    float64 steps are coarser than the edges' tolerance. Every pair: rows every 0.2 s for 4 s, and one at 1 h."""
    n_pairs, steps = 20_000, 21
    rng = np.random.default_rng(0)
    t_pair = np.r_[np.arange(steps) * 0.2, 3600.0]
    time = np.tile(t_pair, n_pairs)
    ta = np.repeat(np.arange(n_pairs), len(t_pair))
    tb = ta + n_pairs
    v = rng.random((n_pairs, len(t_pair)))
    centred = centered_pair_smoothing(np.zeros(len(time), np.int64), time, ta, tb, v.ravel(), 0.4).reshape(v.shape)
    # 0.4 s centred: each row with its neighbours 0.2 s before and after, where there are
    padded = np.pad(v[:, :steps], ((0, 0), (1, 1)), constant_values=np.nan)
    expected = np.nanmean(np.stack([padded[:, :-2], padded[:, 1:-1], padded[:, 2:]]), axis=0)
    np.testing.assert_allclose(centred[:, :steps], expected, atol=1e-9)
    np.testing.assert_allclose(centred[:, steps], v[:, steps], atol=1e-9)  # alone an hour later
    causal = causal_pair_smoothing(np.zeros(len(time), np.int64), time, ta, tb, v.ravel(), 0.4).reshape(v.shape)
    # 0.4 s causal: the row and the one 0.2 s before (0.4 s before is out)
    np.testing.assert_allclose(causal[:, 1:steps], (v[:, :steps - 1] + v[:, 1:steps]) / 2, atol=1e-9)


def test_majority_type_ties_deterministic():
    assert majority_type([1, 0, 1, 0]) == 0
    assert majority_type([2, 2, 1]) == 2
    assert majority_type([]) is None


def test_a_tied_vote_goes_to_the_type_of_higher_mean_probability():
    # one pair barely walking, one clearly standing: the mean says standing, and so must the type
    probs = [[0.5, 0.4, 0.1], [0.1, 0.9, 0.0]]
    assert majority_type([0, 1], probs) == 1
    assert majority_type([0, 1]) == 0  # no probabilities: the lowest class
    assert majority_type([0, 1, 1], [[0.9, 0.1, 0.0]] * 3) == 1  # no tie: the vote decides, not the mean
    assert majority_type([2, 0], [[0.5, 0.0, 0.5], [0.5, 0.0, 0.5]]) == 0  # means tie too: the lowest class
    group = GroupResult.typed("g1", [3, 1, 2], np.array(probs))
    assert group.type == "standing" and max(group.type_probabilities, key=group.type_probabilities.get) == "standing"


def test_streaming_smoother_equals_offline_and_stays_bounded():
    rng = np.random.default_rng(0)
    rows = []  # (time, a, b, value) of a stream where pairs come and go
    for f in range(200):
        for a, b in [(1, 2), (2, 3), (1, 3)]:
            if rng.random() < 0.7:
                rows.append((f / 10.0 + 100 * (a == 2), a, b, rng.random()))
    rows.sort()
    t, a, b, v = (np.array(c) for c in zip(*rows))
    offline = causal_pair_smoothing(np.zeros(len(t), np.int64), t, a, b, v, window_s=0.35)
    sm = StreamingPairSmoother(0.35)
    online = np.empty(len(t))
    sizes = []
    for time in np.unique(t):
        m = t == time
        online[m] = sm.update(time, a[m], b[m], v[m])
        sizes.append(sum(len(h) for h in sm._hist.values()))
    np.testing.assert_allclose(online, offline)
    assert max(sizes) <= 3 * 4  # 3 pairs x (window / frame gap + 1) entries at most
    # a row of class probabilities per pair: each column is averaged alone, as the offline smoothing does it
    values = np.stack([v, 1 - v, v ** 2], 1)
    offline = causal_pair_smoothing(np.zeros(len(t), np.int64), t, a, b, values, window_s=0.35)
    sm = StreamingPairSmoother(0.35)
    online = np.empty_like(values)
    for time in np.unique(t):
        m = t == time
        online[m] = sm.update(time, a[m], b[m], values[m])
    np.testing.assert_allclose(online, offline)
    assert not np.allclose(online, values)  # the window did average


def test_small_and_large_graph_paths_agree():
    import pairint.data.grouping as g

    rng = np.random.default_rng(1)
    ids = list(range(100, 160))
    edges = [(int(a), int(b)) for a, b in rng.integers(100, 160, (40, 2)) if a != b]
    big = g.connected_groups(ids, edges)  # 60 persons: scipy path
    small = g._small_graph_groups(ids, [(ids.index(a), ids.index(b)) for a, b in edges])
    assert big == small


def test_focal_loss_gradients_finite_for_small_gamma():
    import torch

    from pairint.models.losses import FocalLoss

    logits = torch.tensor([[20.0, -20.0], [0.3, 0.1]], requires_grad=True)
    loss = FocalLoss(gamma=0.46)(logits, torch.tensor([0, 1]))
    loss.backward()
    assert torch.isfinite(logits.grad).all()
    # gamma 0 is cross-entropy
    ce = torch.nn.functional.cross_entropy(logits, torch.tensor([0, 1]))
    assert torch.allclose(FocalLoss(0.0)(logits, torch.tensor([0, 1])), ce)


def test_index_pair_groups_match_id_groups():
    import pairint.data.grouping as g

    rng = np.random.default_rng(2)
    ids = np.arange(500, 560)
    ia, ib = np.triu_indices(60, 1)
    keep = rng.random(len(ia)) < 0.01
    by_ids = [s for s in g.connected_groups(ids.tolist(), zip(ids[ia][keep].tolist(), ids[ib][keep].tolist())) if len(s) >= 2]
    assert g.groups_of_index_pairs(ids, ia[keep], ib[keep], min_size=2) == by_ids
    # pairs in any order (not the row order the direct CSR build relies on) give the same groups
    perm = rng.permutation(int(keep.sum()))
    assert g.groups_of_index_pairs(ids, ia[keep][perm], ib[keep][perm], min_size=2) == by_ids
    assert g.groups_of_index_pairs(ids, ib[keep], ia[keep], min_size=2) == by_ids
    # rows in order (the direct CSR build) with a later index first, repeated pairs and self-loops
    ia2 = np.array([0, 0, 3, 3, 3, 7, 9, 9])
    ib2 = np.array([4, 4, 1, 3, 8, 7, 2, 0])
    expected = [s for s in g.connected_groups(ids.tolist(), zip(ids[ia2].tolist(), ids[ib2].tolist())) if len(s) >= 2]
    assert g.groups_of_index_pairs(ids, ia2, ib2, min_size=2) == expected == [{500, 502, 504, 509}, {501, 503, 508}]
    with pytest.raises(ValueError, match="pair indices must lie in 0..59"):
        g.groups_of_index_pairs(ids, np.array([0, 1]), np.array([5, 60]))
    with pytest.raises(ValueError, match="must be integers"):
        g.groups_of_index_pairs(ids, np.array([0.0, 1.5]), np.array([5, 6]))
    with pytest.raises(ValueError, match="of one length"):
        g.groups_of_index_pairs(ids, np.array([0, 1]), np.array([5]))


def test_matched_groups_counts_the_most_matches_not_the_largest_total_iou():
    # pairing {3,5}-{0,6} and {4,6,7}-{3,4,7} gives total IoU 0 + 0.5, the other pairing 0.25 + 0.25: on IoU
    # alone the assignment may take the second and count no match
    assert matched_groups([{3, 5}, {4, 6, 7}], [{0, 6}, {3, 4, 7}]) == 1
    assert matched_groups([{1, 2}], [{1, 2, 3, 4, 5}]) == 0  # IoU 0.4


def test_pair_scores_decide_at_or_above_the_threshold_as_every_decision_does():
    prob = np.array([0.5, 0.5, 0.25, 0.25])  # isotonic plateaus sit on grid values
    y = np.array([1, 1, 0, 0])
    assert pair_scores(prob, y, 0.5)["pair_f1"] == 1.0
    ev = GroupEvaluator(np.zeros(4, np.int64), np.array([1, 3, 1, 2]), np.array([2, 4, 3, 4]), y)
    assert best_threshold(ev, prob, y, [0.25, 0.5, 0.75], "pair_f1")[0] == 0.5


def test_a_constant_pair_smooths_to_itself_and_a_scene_reads_only_its_own_rows():
    rng = np.random.default_rng(0)
    n = 50_000
    scene = np.r_[np.zeros(n, np.int64), np.ones(20, np.int64)]
    ta = np.r_[rng.integers(0, 50, n), np.zeros(20, np.int64)]
    time = np.r_[np.arange(n) * 0.04, np.arange(20) * 0.04]
    for smooth in (causal_pair_smoothing, centered_pair_smoothing):
        values = np.r_[rng.random(n), np.full(20, 0.7)]
        out = smooth(scene, time, ta, ta + 1, values, 0.6)
        assert (out[n:] == 0.7).all()  # on a threshold of 0.7 it stays decided as every frame is
        other = values.copy()
        other[:n] = rng.random(n)  # another scene (a held-out fold's neighbour) changes
        again = smooth(scene, time, ta, ta + 1, other, 0.6)
        np.testing.assert_array_equal(again[n:], out[n:])
    sm = StreamingPairSmoother(0.6)
    assert all(sm.update(k * 0.04, [1], [2], [0.7])[0] == 0.7 for k in range(20))


def test_mean_per_class_accuracy_averages_the_classes_in_the_truth_only():
    import torch

    from pairint.models.stage2_module import classification_metrics

    # truth: walking x3, standing x3; one walking pair called sitting, a class the truth never holds
    metrics = classification_metrics(3)
    metrics.update(torch.tensor([0, 0, 2, 1, 1, 1]), torch.tensor([0, 0, 0, 1, 1, 1]))
    scores = {k: float(v) for k, v in metrics.compute().items()}
    assert scores["mpca"] == pytest.approx((2 / 3 + 1) / 2)  # walking 2/3, standing 3/3: sitting has no recall
    assert scores["accuracy"] == pytest.approx(5 / 6)


def test_pair_ap_ranks_confident_probabilities_apart():
    from sklearn.metrics import average_precision_score

    # ten probabilities within 1e-8 of 1 (a sharp calibration): distinct in float64, tied in float32
    prob = 1.0 - np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 10]) * 1e-9
    target = np.array([1, 1, 1, 0, 1, 0, 0, 1, 0, 0])
    assert len(np.unique(prob.astype(np.float32))) < 3
    assert pair_scores(prob, target, 0.5)["pair_ap"] == pytest.approx(average_precision_score(target, prob), abs=1e-6)


@pytest.mark.parametrize("smoothing", [causal_pair_smoothing, centered_pair_smoothing])
def test_a_non_finite_value_stays_in_its_own_pairs_windows(smoothing):
    times = np.arange(10) * 0.1
    scene = np.zeros(20, np.int64)
    time = np.r_[times, times]
    a, b = np.r_[np.full(10, 1), np.full(10, 3)], np.r_[np.full(10, 2), np.full(10, 4)]
    values = np.r_[np.full(10, 0.9), np.full(10, 0.2)]
    values[0] = np.nan  # pair (1, 2) at its first frame
    out = smoothing(scene, time, a, b, values, 0.3)
    np.testing.assert_allclose(out[10:], 0.2)  # the other pair never sees it
    assert np.isnan(out[0]) and np.isfinite(out[5:10]).all() and out[9] == pytest.approx(0.9)  # out of the window


def test_an_empty_table_is_said_not_scored():
    empty = np.zeros(0)
    with pytest.raises(ValueError, match="nothing to score"):
        GroupEvaluator(np.zeros(0, np.int64), empty, empty, empty)
    with pytest.raises(ValueError, match="nothing to score"):
        pair_scores(empty, empty, 0.5)


@pytest.mark.parametrize("smoothing", [causal_pair_smoothing, centered_pair_smoothing])
def test_a_constant_run_after_a_non_finite_start_averages_to_exactly_that_value(smoothing):
    time = np.arange(12) * 0.1
    values = np.full(12, 0.3)
    values[0] = np.nan
    out = smoothing(np.zeros(12, np.int64), time, np.full(12, 1), np.full(12, 2), values, 0.3)
    finite = out[np.isfinite(out)]
    assert len(finite) >= 8 and (finite == 0.3).all()  # exactly: a probability on a threshold stays on it
    two = smoothing(np.zeros(12, np.int64), time, np.full(12, 1), np.full(12, 2), np.stack([values, values], 1), 0.3)
    assert (two[np.isfinite(two)] == 0.3).all()
