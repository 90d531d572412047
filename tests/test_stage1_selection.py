"""Stage 1 selection that carries over: calibration fitted on held-out predictions, leave-one-scene-out
cross-validation with a refit, the cross-domain matrix, several datasets at once, and the registered feature
sets' invariances."""

import functools
import importlib.util
import io
import json
from unittest import mock

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf

from pairint.cli import main
from pairint.config import load_config
from pairint.data.readers import load_scenes, split_scene_names
from pairint.data.schema import DataError
from pairint.features.pair_features import STAGE1_FEATURE_SETS, Stage1Featurizer
from pairint.models.calibration import Calibration
from pairint.models.checkpoints import load_stage1
from pairint.progress import Progress
from pairint.tasks.calibration import cross_fitted, fit_calibration
from pairint.tasks.metrics import expected_calibration_error
from tests.conftest import REPO, TINY_DEMO, fast_training

CAVIAR_FIXTURE = REPO / "tests" / "fixtures" / "cvml" / "groups"


@pytest.mark.parametrize("method", ["platt", "temperature", "isotonic"])
def test_calibration_repairs_overconfident_probabilities(method):
    rng = np.random.default_rng(0)
    truth = rng.uniform(0.02, 0.98, 20000)  # the real P(together) of each row
    y = (rng.uniform(size=truth.size) < truth).astype(int)
    z = np.log(truth / (1 - truth))
    overconfident = 1 / (1 + np.exp(-3.0 * z))  # a model 3x too sure of itself
    cal = fit_calibration(overconfident[:10000], y[:10000], method)
    before = expected_calibration_error(overconfident[10000:], y[10000:])
    after = expected_calibration_error(cal(overconfident[10000:]), y[10000:])
    assert before > 0.1 and after < 0.03, (before, after)
    p = np.linspace(0.01, 0.99, 50)
    assert np.all(np.diff(cal(p)) >= -1e-12)  # monotone: the ranking (and AP) is kept
    assert Calibration.from_dict(cal.to_dict())(p).tolist() == cal(p).tolist()  # survives the checkpoint
    # the hot path maps the network's log-odds: the same probabilities as mapping sigmoid(log-odds), saturated
    # logits included (logit() clips the probability there)
    logits = np.concatenate([np.linspace(-40.0, 40.0, 801), [-1e4, 1e4]])
    with np.errstate(over="ignore"):
        reference = cal(1 / (1 + np.exp(-logits)))
    with np.errstate(all="raise"):  # and no overflow on the hot path
        np.testing.assert_allclose(cal.from_logits(logits), reference, rtol=0, atol=1e-9)


def test_stage1_probabilities_of_the_module_and_of_the_pipeline_agree():
    from pairint.inference.pipeline import Pipeline

    pipe = Pipeline.from_pretrained()
    x = np.random.default_rng(3).normal(size=(64, pipe.stage1.net.in_dim)) * 2.0
    through_proba = pipe.stage1.calibration(pipe.stage1.raw_proba(x))  # the map the calibration was fitted on
    np.testing.assert_allclose(pipe.stage1.predict_proba(x), through_proba, rtol=0, atol=1e-6)
    np.testing.assert_allclose(pipe.stage1_probabilities(x), through_proba, rtol=0, atol=1e-6)
    assert through_proba.std() > 0.05  # not a flat model: the comparison means something


def test_cross_fitted_calibration_never_sees_its_own_group():
    # group 1's labels are the opposite of group 0's: a map fitted on group 0 must get group 1 wrong
    p = np.tile(np.linspace(0.05, 0.95, 100), 2)
    y = np.r_[(np.linspace(0.05, 0.95, 100) > 0.5), (np.linspace(0.05, 0.95, 100) < 0.5)].astype(int)
    groups = np.r_[np.zeros(100), np.ones(100)].astype(int)
    out = cross_fitted(p, y, groups, "platt")
    # each group is calibrated by the other's map: group 0 by group 1's reversed one, group 1 by group 0's
    assert out[:50].mean() > 0.9 and out[50:100].mean() < 0.1
    assert out[100:150].mean() < 0.1 and out[150:].mean() > 0.9


def test_out_of_fold_decisions_never_depend_on_their_own_folds_labels():
    """Flipping one fold's labels changes no decision of that fold: its calibration map and its threshold
    both come from the other folds, and so do those folds' own calibrations when the threshold is chosen
    (with the pooled cross-fitted probabilities, the flipped labels reached every other fold's map)."""
    from pairint.data.pair_table import PairTable
    from pairint.tasks.cv import out_of_fold_decisions

    rng = np.random.default_rng(3)
    n_folds, frames, per_frame = 5, 30, 6
    ta = np.tile([0, 0, 0, 1, 1, 2], n_folds * frames)
    tb = np.tile([1, 2, 3, 2, 3, 3], n_folds * frames)
    y = ((ta == 0) & (tb == 1)).astype(np.int64)
    raw = np.clip(np.where(y == 1, 0.6, 0.3) + rng.normal(0, 0.15, len(y)), 0.01, 0.99)
    fold = np.repeat(np.arange(n_folds), frames * per_frame)
    frame = np.tile(np.repeat(np.arange(frames), per_frame), n_folds)

    def table(labels):
        return PairTable(raw[:, None], labels, np.zeros_like(labels), fold, frame, ta, tb, ["p"],
                         [f"s{i}" for i in range(n_folds)], {"time": frame / 10.0})

    cfg = load_config("stage1", ["temporal.window_s=0", "temporal.report_windows_s=[]"])
    flipped = y.copy()
    flipped[fold == 2] = 1 - flipped[fold == 2]
    windows = ((None, False), (1.0, True))  # the causal decisions and the offline (centred) ones
    _, results = out_of_fold_decisions(cfg, table(y), raw, fold, windows)
    _, results_flipped = out_of_fold_decisions(cfg, table(flipped), raw, fold, windows)
    assert len(results) == len(results_flipped) == len(windows)
    for (_, decided), (_, decided_flipped) in zip(results, results_flipped):
        np.testing.assert_array_equal(decided[fold == 2], decided_flipped[fold == 2])
        assert (decided[fold != 2] != decided_flipped[fold != 2]).any()  # the flip does reach the other folds


def test_offline_scores_catch_a_group_labelled_before_its_members_meet():
    """CAVIAR marks two people a group while they still walk up to each other. A causal score sees them as
    strangers until they meet; the offline (centred) window sees the meeting ahead and finds the labelled
    frames before it, scored out of fold like the causal figures."""
    from pairint.data.pair_table import PairTable
    from pairint.tasks.cv import pooled_stage1_report

    rng = np.random.default_rng(0)
    n_scenes, frames, fps = 6, 80, 10.0
    f = np.arange(frames)
    rows = []
    for s in range(n_scenes):
        meet = 40 + 5 * s  # they meet at 4-6.5 s; labelled together from 1.5 s before
        rows.append((s, f, 0, 1, (f >= meet - 15).astype(int), np.where(f >= meet, 0.85, 0.2)))
        rows.append((s, f, 0, 2, np.zeros(frames, int), np.full(frames, 0.2)))  # a stranger
    scene, frame, ta, tb, y, raw = (np.concatenate([np.broadcast_to(r[k], (frames,)) for r in rows]) for k in range(6))
    raw = np.clip(raw + rng.normal(0, 0.05, len(raw)), 0.01, 0.99)
    table = PairTable(raw[:, None], y, np.zeros_like(y), scene, frame, ta, tb, ["p"],
                      [f"s{i}" for i in range(n_scenes)], {"time": frame / fps})
    cfg = load_config("stage1", ["temporal.window_s=0.6", "temporal.offline_window_s=4"])
    stream = io.StringIO()  # the nested thresholds take minutes on CAVIAR: each fold is reported
    with mock.patch("pairint.tasks.cv.Progress", functools.partial(Progress, stream=stream, quiet_s=0, interval_s=0)):
        report = pooled_stage1_report(cfg, table, raw, scene, "the network")
    said = stream.getvalue()
    assert "[cv stage1: the network's thresholds out of fold] 1/6 folds" in said and "6/6 folds (100%)" in said
    offline = report["offline_centered"]
    assert offline["centered"] and offline["window_s"] == 4.0
    assert report["pair_recall"] < 0.85 < offline["pair_recall"]
    assert offline["pair_f1"] > report["pair_f1"] + 0.03


def test_a_mix_source_scores_its_own_components_on_their_held_out_split():
    from pairint.tasks.transfer import target_split

    cfg = load_config("transfer", [])
    assert target_split(cfg, "mix", "demo") == "test" and target_split(cfg, "mix", "caviar") == "val"
    assert target_split(cfg, "mix", "eth_ucy") == "all" and target_split(cfg, "demo", "caviar") == "all"
    assert target_split(cfg, "caviar", "caviar") == "val"


@pytest.fixture
def tiny_three(tiny_demo):
    """The tiny demo with three dev scenes (cross-validation needs >= 3)."""
    return [*tiny_demo, "data.splits.train=[demo_000,demo_002]"]


def test_cv_stage1_pools_out_of_fold_and_ships_a_calibrated_refit(tiny_three, tmp_path, capsys):
    ov = [*tiny_three, *fast_training(tmp_path), "features.set=scale_free"]
    assert main(["cv", "stage1", *ov]) == 0
    err = capsys.readouterr().err  # a line as each fold starts and ends, then the refit's
    assert "[cv stage1] fold 1/3 (demo_000)" in err and "[cv stage1] 3/3 folds (100%)" in err
    assert "demo_000: " in err and "held-out pairs, best epoch" in err and "[cv stage1] refit on all 3" in err
    run = tmp_path / "run"
    cv = json.loads((run / "cv.json").read_text())
    assert set(cv["folds"]) == {"demo_000", "demo_001", "demo_002"}
    assert "pooled out of fold" in cv["split"]
    for key in ("pair_f1", "membership_accuracy", "pair_ap", "calibration_error", "calibration_error_raw",
                "group_correctness_f1_2of3"):
        assert 0.0 <= cv[key] <= 1.0, key
        assert 0.0 <= cv["baselines"]["logistic_regression"][key] <= 1.0, key  # scored under the same protocol
    assert cv["offline_centered"]["centered"] and 0.0 <= cv["offline_centered"]["pair_f1"] <= 1.0
    model = load_stage1(run / "best.ckpt")
    assert model.extra["selection"] == "cv" and model.calibration.method == "platt"
    assert cv["refit_epochs"] >= 1
    # the refit carries the out-of-fold threshold and calibration: the same as metrics.json records
    m = json.loads((run / "metrics.json").read_text())
    assert m["calibration"] == model.calibration.to_dict()
    assert cv["threshold"] == model.threshold and cv["grouping"] == "components"  # what the refit ships with
    # the refit trained on all three dev scenes, and its saved config says so (not the demo's first 24)
    saved = OmegaConf.create(model.extra["config"]).data
    assert saved.stage1_train_scenes is None
    assert sorted(split_scene_names(saved, "stage1_train")) == ["demo_000", "demo_001", "demo_002"]
    # scripts/cv_refit_calibration.py (docs/results.md) scores the refit and every fold model under the shipped map
    spec = importlib.util.spec_from_file_location("cv_refit_calibration", REPO / "scripts" / "cv_refit_calibration.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    r = script.refit_against_folds(run, "val", tiny_three)
    assert set(r["rows"]) == {f"{w}, {how}" for w in ("refit", "demo_000", "demo_001", "demo_002")
                              for how in ("shipped map", "raw")}
    assert r["pairs"] > 0 and r["calibration"] == "platt" and r["threshold"] == model.threshold
    means = {name: v["mean_p"] for name, v in r["rows"].items()}
    for who in ("refit", "demo_000", "demo_001", "demo_002"):  # the shipped map moves every model's probabilities
        assert means[f"{who}, shipped map"] != means[f"{who}, raw"], who
    assert means["refit, raw"] != means["demo_002, raw"]  # (folds demo_000 and demo_001 both train on demo_002)


def test_cv_stage1_refits_without_early_stopping_when_it_is_off(tiny_three, tmp_path):
    # callbacks.early_stopping=null (off): the refit still trains the folds' median epoch count, where it
    # crashed after every fold had trained (it set the patience of an absent callback)
    ov = [*tiny_three, *fast_training(tmp_path), "features.set=scale_free", "callbacks.early_stopping=null",
          "trainer.max_epochs=3"]
    assert main(["cv", "stage1", *ov]) == 0
    cv = json.loads((tmp_path / "run" / "cv.json").read_text())
    assert cv["refit_epochs"] >= 1
    assert load_stage1(tmp_path / "run" / "best.ckpt").extra["epoch"] == cv["refit_epochs"] - 1  # 0-based


def _four_scene_demo(tmp_path) -> list[str]:
    """Overrides of a generated 4-scene tiny demo (three training scenes, one val, no test): enough dev scenes
    with pairs for 2-fold cross-validation."""
    from pairint.data.synthetic import ensure_demo_scenes

    four = [f"data.root={tmp_path / 'demo'}", *TINY_DEMO, "data.generator.n_scenes=4",
            "data.splits.train=[demo_000,demo_002,demo_003]", "data.splits.test=[]"]
    ensure_demo_scenes(load_config("stage1", four).data)
    return four


def test_cv_stage1_in_k_folds_reuses_the_training_caches(tmp_path):
    four = _four_scene_demo(tmp_path)
    ov = [*four, *fast_training(tmp_path), "features.set=scale_free"]
    assert main(["train", "stage1", *ov]) == 0
    cache = tmp_path / "cache"
    written = sorted(p.relative_to(cache) for p in cache.rglob("*.npz"))
    assert main(["cv", "stage1", *ov, "cv.folds=2", f"out={tmp_path / 'cv'}"]) == 0
    # the dev table is the training run's train and val tables: no feature computed again
    assert sorted(p.relative_to(cache) for p in cache.rglob("*.npz")) == written
    cv = json.loads((tmp_path / "cv" / "cv.json").read_text())
    assert list(cv["folds"]) == ["fold1of2", "fold2of2"] and cv["split"].startswith("2 folds of whole scenes")
    held = [s for f in cv["folds"].values() for s in f["scenes"]]  # two folds of two scenes
    assert sorted(held) == ["demo_000", "demo_001", "demo_002", "demo_003"]
    assert 0.0 <= cv["pair_f1"] <= 1.0
    assert sum(f["n_pairs"] for f in cv["folds"].values()) == cv["n_pairs"]  # every dev pair scored once


def test_transfer_matrix_scores_every_target(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "sources=[demo]", "targets=[demo,caviar]",
          f"roots.caviar={CAVIAR_FIXTURE}", "features.set=scale_free", "metafile=null"]
    assert main(["transfer", "stage1", *ov]) == 0
    result = json.loads((tmp_path / "run" / "transfer.json").read_text())
    demo, caviar = result["matrix"]["demo"]["demo"], result["matrix"]["demo"]["caviar"]
    assert demo["split"] == "test" and caviar["split"] == "all"
    assert caviar["n_pairs"] > 0 and 0 <= caviar["pair_f1"] <= 1 and 0 <= caviar["calibration_error"] <= 1
    table = (tmp_path / "run" / "transfer.md").read_text()
    assert "| demo |" in table and "(all)" in table


def test_a_transfer_source_selects_out_of_fold_when_asked(tmp_path):
    # selection=cv for a source trains it as `pairint train stage1 selection=cv` would (it was ignored before:
    # the source was thresholded on its val split whatever the override said)
    ov = [*_four_scene_demo(tmp_path), *fast_training(tmp_path), "sources=[demo]", "targets=[caviar]", f"roots.caviar={CAVIAR_FIXTURE}",
          "features.set=scale_free", f"metafile={tmp_path / 'metafile.yaml'}",
          'source_overrides.demo=["selection=cv","cv.folds=2"]']
    assert main(["transfer", "stage1", *ov]) == 0
    # its row does not replace the default (val-selected) one
    names = [e["name"] for e in yaml.safe_load((tmp_path / "metafile.yaml").read_text())["models"]]
    assert names == ["stage1-scale_free-cv-selected-demo-to-caviar"]
    source = tmp_path / "run" / "demo"
    assert json.loads((source / "metrics.json").read_text())["split"].startswith("2 folds of whole scenes")
    assert load_stage1(source / "best.ckpt").extra["selection"] == "cv"
    caviar = json.loads((tmp_path / "run" / "transfer.json").read_text())["matrix"]["demo"]["caviar"]
    assert caviar["split"] == "all" and caviar["n_pairs"] > 0


def test_source_overrides_are_typed_and_checked_as_on_the_command_line(tmp_path):
    from pairint.config import ConfigError
    from pairint.tasks.transfer import source_config

    def run_of(*overrides):
        listed = ",".join(repr(o) for o in overrides)
        return source_config(load_config("transfer", [f"source_overrides.demo=[{listed}]"]), "demo", tmp_path)

    run = run_of("data.generator.render=false", "data.generator.join_split_s=[1.5,8.0]",
                 "data.stage1_train_scenes=null", "cv.folds=3")
    # each as its type (they were the strings 'false', '[1.5,8.0]', 'null' and '3')
    assert run.data.generator.render is False and list(run.data.generator.join_split_s) == [1.5, 8.0]
    assert run.data.stage1_train_scenes is None and run.cv.folds == 3
    with pytest.raises(ConfigError, match=r"source_overrides.demo: data.generator.rendr=false: unknown key"):
        run_of("data.generator.rendr=false")
    with pytest.raises(ConfigError, match=r"data.generator.render expects true or false"):
        run_of("data.generator.render=maybe")
    for unsupported in ("features=motion", "~data.stage1_train_scenes", "+data.new_key=1"):
        with pytest.raises(ConfigError, match="only key=value settings of keys the config has"):
            run_of(unsupported)


def test_a_source_refit_on_every_dev_scene_is_not_scored_on_its_own_val_split():
    from pairint.tasks.transfer import target_split

    cfg = load_config("transfer", [])
    assert target_split(cfg, "caviar", "caviar") == "val" and target_split(cfg, "caviar", "demo") == "all"
    with pytest.raises(ValueError, match="caviar's val split is its training data"):
        target_split(cfg, "caviar", "caviar", refits_on_dev=True)
    with pytest.raises(ValueError, match="mix -> caviar"):  # a mix's component too
        target_split(cfg, "mix", "caviar", refits_on_dev=True)
    assert target_split(cfg, "demo", "demo", refits_on_dev=True) == "test"  # outside the dev scenes
    assert target_split(cfg, "demo", "caviar", refits_on_dev=True) == "all"


@pytest.mark.parametrize("overrides, tag", [([], ""), (["stage1_net=mlp"], "-stage1_mlp"),
                                             (["grouping=average"], "-average"),
                                             (["selection=cv", "grouping=average"], "-average-cv-selected")])
def test_a_variant_matrix_names_its_rows_apart_from_the_default_ones(overrides, tag):
    from pairint.tasks.transfer import stage1_variant_tag

    assert stage1_variant_tag(load_config("transfer", overrides)) == tag


def test_mix_reads_every_component_with_prefixed_names(tiny_demo):
    demo = load_config("stage1", tiny_demo).data
    cfg = load_config("stage1", ["data=mix"])
    cfg.data.components.demo = {"weight": 1.0, "root": demo.root, "generator": demo.generator,
                                "splits": {"train": ["demo_000"], "val": ["demo_001"]}}
    cfg.data.components.caviar = {"weight": 2.0, "root": str(CAVIAR_FIXTURE),
                                  "splits": {"train": ["meet"], "val": ["alone"]}}
    assert split_scene_names(cfg.data, "train") == ["demo/demo_000", "caviar/meet"]
    scenes = load_scenes(cfg.data, "train")
    assert [s.name for s in scenes] == ["demo/demo_000", "caviar/meet"]
    assert scenes[1].frames[0].width == 384  # the CAVIAR component keeps its own camera
    assert scenes[0].frames[0].width == demo.generator.width


def test_stage1_takes_the_first_stage1_train_scenes_of_each_dataset(tiny_demo):
    demo = load_config("stage1", tiny_demo).data
    assert demo.stage1_train_scenes == 24 and split_scene_names(demo, "stage1_train") == ["demo_000"]
    cfg = load_config("stage1", ["data=mix"])
    cfg.data.components.demo = {"weight": 1.0, "root": demo.root, "generator": demo.generator, "stage1_train_scenes": 1,
                                "splits": {"train": ["demo_000", "demo_002"], "val": ["demo_001"]}}
    cfg.data.components.caviar = {"weight": 1.0, "root": str(CAVIAR_FIXTURE),
                                  "splits": {"train": ["meet"], "val": ["alone"]}}
    assert split_scene_names(cfg.data, "train") == ["demo/demo_000", "demo/demo_002", "caviar/meet"]
    assert split_scene_names(cfg.data, "stage1_train") == ["demo/demo_000", "caviar/meet"]
    cfg.data.splits = {"train": ["demo/demo_002"], "val": ["demo/demo_001"]}  # set on the mix itself, as a fold
    assert split_scene_names(cfg.data, "stage1_train") == ["demo/demo_002"]
    cfg.data.splits = {"train": "rest"}
    with pytest.raises(DataError, match="data=mix: data.splits.train must list COMPONENT/SCENE names"):
        split_scene_names(cfg.data, "train")
    cfg.data.components.demo.stage1_train_scenes = 0
    cfg.data.splits = {}
    with pytest.raises(DataError, match="data.stage1_train_scenes must be a positive integer"):
        split_scene_names(cfg.data, "stage1_train")


@pytest.mark.parametrize("name", sorted(p.stem for p in (REPO / "pairint" / "conf" / "data").glob("*.yaml")
                                         if p.stem != "mix"))
def test_every_dataset_takes_a_stage1_train_scenes_override(name):
    # declared in every dataset's yaml, so `data.stage1_train_scenes=N` needs no `+` on any of them
    assert load_config("stage1", [f"data={name}", "data.stage1_train_scenes=2"]).data.stage1_train_scenes == 2


def test_stage1_train_scenes_caps_a_real_reader_s_train_split():
    data = load_config("stage1", ["data=caviar", f"data.root={CAVIAR_FIXTURE}", "data.splits.train=[meet,alone]",
                                  "data.splits.val=[]", "data.stage1_train_scenes=1"]).data
    assert split_scene_names(data, "train") == ["meet", "alone"] and split_scene_names(data, "stage1_train") == ["meet"]


def test_a_mix_is_cross_validated_over_its_components_splits(tiny_demo):
    from pairint.tasks.cv import fold_splits, give_splits

    demo = load_config("stage1", tiny_demo).data
    cfg = load_config("cv", ["data=mix"])
    cfg.data.components.demo = {"weight": 1.0, "root": demo.root, "generator": demo.generator,
                                "splits": {"train": ["demo_000", "demo_002"], "val": ["demo_001"]}}
    cfg.data.components.caviar = {"weight": 1.0, "root": str(CAVIAR_FIXTURE),
                                  "splits": {"train": ["meet"], "val": ["alone"]}}
    assert "splits" not in cfg.data  # a mix's splits live in its components
    f = fold_splits(cfg.data, ["demo/demo_000", "caviar/alone"])
    assert f == {"train": ["demo/demo_002", "caviar/meet"], "val": ["demo/demo_001"],
                 "test": ["demo/demo_000", "caviar/alone"]}
    give_splits(cfg.data)  # where each fold writes its own
    cfg.data.splits.train = f["train"]
    assert split_scene_names(cfg.data, "train") == ["demo/demo_002", "caviar/meet"]


def test_stage1_training_reads_its_own_training_split(tiny_demo, tmp_path, monkeypatch):
    import pairint.tasks.stage1 as task

    asked = []
    real = task.stage1_table
    monkeypatch.setattr(task, "stage1_table", lambda cfg, split: asked.append(split) or real(cfg, split))
    task.train_stage1(load_config("stage1", [*tiny_demo, *fast_training(tmp_path), "mlflow.enabled=false"]))
    assert asked[:2] == ["stage1_train", "val"]


def test_weighted_sampler_gives_each_dataset_its_share():
    from pairint.training.datamodules import balanced_sampler

    labels = np.r_[np.zeros(900), np.ones(100), np.zeros(50), np.ones(50)].astype(int)
    groups = np.r_[np.zeros(1000), np.ones(100)].astype(int)
    draws = np.array(list(balanced_sampler(labels, 0, groups, np.array([3.0, 1.0]))))
    share = np.mean(groups[draws] == 0)
    assert abs(share - 0.75) < 0.03
    inside = labels[draws[groups[draws] == 0]]
    assert abs(inside.mean() - 0.5) < 0.04  # classes balanced within a dataset



def test_a_mix_whose_training_rows_are_all_weighted_0_is_said():
    # (the weighted dataset has no rows in this table: no typed pairs, or none in a cv fold): the sampler's
    # weights were 0 / 0, and torch said "invalid multinomial distribution"
    from types import SimpleNamespace

    from pairint.training.datamodules import PairTableDataModule

    table = SimpleNamespace(scene_names=["demo/demo_000", "caviar/meet"], scene=np.array([0, 0, 0]))
    module = SimpleNamespace(dataset_weights={"demo": 0.0, "caviar": 1.0})
    with pytest.raises(ValueError, match=r"data=mix: the training rows come from \['demo'\] only, all weighted 0"):
        PairTableDataModule._dataset_groups(module, table)
    table.scene = np.array([0, 1, 1])  # caviar's rows there: its weight draws them
    groups, weights = PairTableDataModule._dataset_groups(module, table)
    assert groups.tolist() == [0, 1, 1] and weights.tolist() == [0.0, 1.0]

SCALE_FREE_SETS = [n for n, fs in STAGE1_FEATURE_SETS.items() if not fs.paper_geometry]


# the opt-in columns on too: every set must still give finite, named, scale-free columns with them
OPT_IN_COLUMNS = [{}, {"approach": True, "still_count": True}]


@pytest.mark.parametrize("extra", OPT_IN_COLUMNS, ids=["default", "opt-in"])
@pytest.mark.parametrize("name", sorted(STAGE1_FEATURE_SETS))
def test_every_feature_set_gives_its_named_finite_columns(name, extra):
    feats = _stream(name, scale=1.0, **extra)
    assert feats.shape[1] == len(Stage1Featurizer(_cfg(name, **extra), _motion()).names) > 0
    assert np.isfinite(feats).all()


@pytest.mark.parametrize("extra", OPT_IN_COLUMNS, ids=["default", "opt-in"])
@pytest.mark.parametrize("name", SCALE_FREE_SETS)
def test_scale_free_sets_do_not_change_with_image_size(name, extra):
    # the same walk seen by a 384-px and a 1536-px camera (boxes and image x4) gives the same features
    a, b = _stream(name, scale=1.0, **extra), _stream(name, scale=4.0, **extra)
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)


def test_paper_geometry_changes_with_the_image_width_and_scale_free_box_cues_do_not():
    # the same people, same pixels, in a wider image (a 768-px street camera instead of a 384-px lobby one)
    assert not np.allclose(_stream("geometry", 1.0), _stream("geometry", 1.0, width=768))
    np.testing.assert_allclose(_stream("scale_free", 1.0), _stream("scale_free", 1.0, width=768), rtol=1e-6)


def _cfg(name, **extra):
    return OmegaConf.merge(load_config("stage1", []).features, {"set": name, **extra})


def _motion():
    return load_config("stage1", []).motion_features


def _stream(name, scale: float, width: float = 384, **extra) -> np.ndarray:
    """Features of 3 persons over 30 frames at 10 fps (two walking side by side, one standing); ``extra``
    features keys."""
    f = Stage1Featurizer(_cfg(name, **extra), _motion())
    out = []
    for k in range(30):
        t = k / 10
        boxes = np.array([[40 + 8 * k, 120, 20, 60], [66 + 8 * k, 122, 20, 58], [300, 100, 16, 45]]) * scale
        f.update(t, np.array([1, 2, 3]), boxes, width=width * scale, height=288 * scale)
        out.append(f.features(np.array([0, 0, 1]), np.array([1, 2, 2]), width * scale, 288 * scale, False))
    return np.concatenate(out)


def test_stage2_transfer_matrix_types_pairs_of_every_target(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "sources=[demo]", "targets=[demo,caviar]",
          f"roots.caviar={CAVIAR_FIXTURE}", "metafile=null"]
    assert main(["transfer", "stage2", *ov]) == 0
    result = json.loads((tmp_path / "run" / "transfer.json").read_text())
    demo, caviar = result["matrix"]["demo"]["demo"], result["matrix"]["demo"]["caviar"]
    assert demo["split"] == "test" and caviar["split"] == "all"
    # a model trained on rendered frames scores CAVIAR's boxes: the matrix's features are box-track motion
    assert result["features"]["motion"] == "track"
    assert caviar["n_pairs"] > 0 and 0 <= caviar["macro_f1"] <= 1 and 0 <= caviar["accuracy"] <= 1
    assert "| demo |" in (tmp_path / "run" / "transfer.md").read_text()


def test_cv_stage1_writes_a_folder_of_its_own_not_over_train_stage1(tiny_three, tmp_path, monkeypatch):
    # `cv stage1` is `train stage1 selection=cv`, but run after a training it must not replace runs/stage1/best.ckpt
    import pairint.tasks.cv as cv

    outs = []
    monkeypatch.setattr(cv, "cross_validate_stage1", lambda cfg: outs.append(str(cfg.out)) or {})
    monkeypatch.chdir(tmp_path)
    ov = [*tiny_three, *[o for o in fast_training(tmp_path) if not o.startswith("out=")]]
    assert main(["cv", "stage1", *ov]) == 0
    assert main(["cv", "stage1", *ov, f"out={tmp_path / 'mine'}"]) == 0  # the user's out= wins
    assert main(["train", "stage1", *ov, "selection=cv"]) == 0            # train keeps its own default
    saved = tmp_path / "best_config.yaml"  # a sweep's best trial, say: its out folder stays, as train keeps it
    saved.write_text(OmegaConf.to_yaml(load_config("stage1", [*ov, f"out={tmp_path / 'sweep' / 'best'}"])))
    assert main(["cv", "stage1", f"config={saved}"]) == 0
    assert outs == ["runs/cv-stage1", str(tmp_path / "mine"), "runs/stage1", str(tmp_path / "sweep" / "best")]
