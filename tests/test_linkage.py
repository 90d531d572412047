"""Average-linkage grouping (pairint.data.grouping): the groups it gives at a threshold, checked against a plain
agglomeration written here, and what it changes against connected components."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pairint.data.grouping import (
    average_linkage_probabilities,
    connected_groups,
    grouping_probabilities,
)


def naive_average_linkage(n: int, p: np.ndarray, threshold: float) -> list[set[int]]:
    """Merge the two clusters whose mean pair probability is highest, while it is >= threshold."""
    clusters = [{i} for i in range(n)]
    while len(clusters) > 1:
        best, pair = -1.0, None
        for x, y in itertools.combinations(range(len(clusters)), 2):
            mean = np.mean([p[i, j] for i in clusters[x] for j in clusters[y]])
            if mean > best:
                best, pair = mean, (x, y)
        if best < threshold:
            break
        x, y = pair
        clusters[x] |= clusters[y]
        del clusters[y]
    return sorted(clusters, key=min)


def groups_at(n: int, ia, ib, linked: np.ndarray, threshold: float) -> list[set[int]]:
    keep = linked >= threshold
    return connected_groups(range(n), zip(ia[keep].tolist(), ib[keep].tolist()))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 7), seed=st.integers(0, 10_000), threshold=st.floats(0.05, 0.95))
def test_thresholding_the_linked_probabilities_gives_average_linkage_groups(n, seed, threshold):
    rng = np.random.default_rng(seed)
    ia, ib = np.triu_indices(n, 1)
    prob = rng.random(len(ia))
    p = np.zeros((n, n))
    p[ia, ib] = p[ib, ia] = prob
    linked = average_linkage_probabilities(n, ia, ib, prob)
    assert groups_at(n, ia, ib, linked, threshold) == naive_average_linkage(n, p, threshold)


def test_one_strong_link_no_longer_chains_two_groups():
    # 0-1 and 2-3 are couples; 1 and 2 brush past each other (0.7), nobody else is linked across
    ia, ib = np.triu_indices(4, 1)
    p = {(0, 1): 0.9, (2, 3): 0.9, (1, 2): 0.7}
    prob = np.array([p.get((int(a), int(b)), 0.05) for a, b in zip(ia, ib)])
    components = groups_at(4, ia, ib, prob, 0.5)
    linked = groups_at(4, ia, ib, average_linkage_probabilities(4, ia, ib, prob), 0.5)
    assert components == [{0, 1, 2, 3}]
    assert linked == [{0, 1}, {2, 3}]
    # a real group of three whose members all like each other stays one group
    prob3 = np.array([0.8, 0.6, 0.7])  # (0, 1), (0, 2), (1, 2)
    ia3, ib3 = np.triu_indices(3, 1)
    assert groups_at(3, ia3, ib3, average_linkage_probabilities(3, ia3, ib3, prob3), 0.5) == [{0, 1, 2}]


def test_a_pair_exactly_at_the_threshold_and_a_nan_are_decided_as_under_components():
    ia, ib = np.triu_indices(3, 1)  # (0, 1), (0, 2), (1, 2)
    for p in (0.1, 0.3, 0.45, 0.7):  # 1 - (1 - p) is one float step below p for some of these
        linked = average_linkage_probabilities(3, ia, ib, np.array([p, 0.0, 0.0]))
        assert linked[0] >= p and linked[1] < p and linked[2] < p
    linked = average_linkage_probabilities(3, ia, ib, np.array([np.nan, 0.9, 0.2]))
    assert np.isfinite(linked).all() and groups_at(3, ia, ib, linked, 0.5) == [{0, 2}, {1}]


def test_rows_of_many_frames_are_linked_frame_by_frame():
    # frame 7: the chain above; frame 9: a lone pair keeps its probability; the rows shuffled
    ia, ib = np.triu_indices(4, 1)
    p = {(0, 1): 0.9, (2, 3): 0.9, (1, 2): 0.7}
    prob = [p.get((int(a), int(b)), 0.05) for a, b in zip(ia, ib)]
    keys = np.array([7] * len(ia) + [9])
    ta = np.concatenate([ia + 10, [10]])  # track ids, not indices
    tb = np.concatenate([ib + 10, [11]])
    prob = np.array(prob + [0.42])
    order = np.random.default_rng(0).permutation(len(keys))
    out = grouping_probabilities(keys[order], ta[order], tb[order], prob[order], "average")
    back = np.empty_like(out)
    back[order] = out
    assert back[-1] == 0.42
    assert back[np.flatnonzero((ia == 1) & (ib == 2))[0]] < 0.5  # the brush past no longer links them
    assert back[0] == pytest.approx(0.9) and back[5] == pytest.approx(0.9)
    np.testing.assert_array_equal(grouping_probabilities(keys, ta, tb, prob, "components"), prob)
    with pytest.raises(ValueError, match=r"grouping='single': expected one of components, average"):
        grouping_probabilities(keys, ta, tb, prob, "single")


def test_a_model_trained_with_average_linkage_is_scored_and_run_with_its_groups(tiny_demo, tmp_path):
    """grouping=average: the threshold is chosen for average linkage and stored with it; the val scores are
    those of average linkage's groups (the plain agglomeration above, at the stored threshold); the Pipeline
    and the offline pass group as the checkpoint was chosen."""
    import json

    from pairint.cli import main
    from pairint.config import load_config
    from pairint.features.tables import stage1_table
    from pairint.inference.offline import OfflineSettings
    from pairint.inference.pipeline import Pipeline, default_pipeline_config
    from pairint.models.checkpoints import load_stage1
    from pairint.tasks.metrics import GroupEvaluator
    from pairint.tasks.stage1 import smoothed
    from tests.conftest import fast_training

    ov = [*tiny_demo, *fast_training(tmp_path), "mlflow.enabled=false", "grouping=average"]
    assert main(["train", "stage1", *ov]) == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    model = load_stage1(tmp_path / "run" / "best.ckpt")
    temporal = model.extra["temporal"]
    assert temporal["grouping"] == metrics["grouping"] == "average"
    val = stage1_table(load_config("stage1", ov), "val")
    prob = smoothed(val, model.predict_proba(val.x), float(temporal["window_s"]))
    keys = val.frame_keys()
    together = np.zeros(len(val), bool)
    chained = 0
    for key in np.unique(keys):
        rows = np.flatnonzero(keys == key)
        persons = sorted(set(val.track_a[rows].tolist()) | set(val.track_b[rows].tolist()))
        pos = {t: i for i, t in enumerate(persons)}
        p = np.zeros((len(persons), len(persons)))
        for r in rows:
            i, j = pos[int(val.track_a[r])], pos[int(val.track_b[r])]
            p[i, j] = p[j, i] = prob[r]
        label = {i: g for g, members in enumerate(naive_average_linkage(len(persons), p, model.threshold))
                 for i in members}
        for r in rows:
            together[r] = label[pos[int(val.track_a[r])]] == label[pos[int(val.track_b[r])]]
        chained += int((together[rows] != (prob[rows] >= model.threshold)).any())
    assert chained > 0  # frames where average linkage and components disagree: the scores tell them apart
    ev = GroupEvaluator(keys, val.track_a, val.track_b, val.interacting)
    assert metrics["membership_accuracy"] == pytest.approx(ev.scores(together)["membership_accuracy"])
    assert metrics["pair_f1"] == pytest.approx(2 * (together & (val.interacting == 1)).sum()
                                               / (together.sum() + val.interacting.sum()))
    # the Pipeline and the offline pass take the grouping from the checkpoint
    pipe = Pipeline(model, None, default_pipeline_config())
    assert pipe.grouping == "average" and OfflineSettings.from_models(model).grouping == "average"
    ids = np.array([11, 12, 13, 14])
    ia, ib = np.triu_indices(4, 1)
    chain = {(0, 1): 0.95, (2, 3): 0.95, (1, 2): max(model.threshold + 0.01, 0.5)}
    pair_prob = np.array([chain.get((int(a), int(b)), 0.0) for a, b in zip(ia, ib)])
    together_pairs, groups = pipe.grouped(ids, ia, ib, pair_prob)
    assert groups == [{11, 12}, {13, 14}] and not together_pairs[(ia == 1) & (ib == 2)].any()
    pipe.grouping = "components"
    assert pipe.grouped(ids, ia, ib, pair_prob)[1] == [{11, 12, 13, 14}]


def test_an_unknown_grouping_is_refused_before_training(tiny_demo, capsys):
    from pairint.cli import main

    assert main(["train", "stage1", *tiny_demo, "grouping=single", "--check"]) == 2
    assert "grouping='single': expected one of components, average" in capsys.readouterr().err
