"""Stage 2 end to end on tiny demo scenes: flow motion, track motion, a frozen backbone, group activity."""

import json
import shlex

import numpy as np
import pytest

from pairint.cli import main
from pairint.config import load_config
from pairint.features.tables import stage2_table
from pairint.models.checkpoints import load_stage2
from tests.conftest import fast_training


@pytest.fixture(scope="module")
def stage1_ckpt(tiny_demo, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("s1")
    assert main(["train", "stage1", *tiny_demo, *fast_training(tmp)]) == 0
    return tmp / "run" / "best.ckpt"


def test_train_evaluate_with_group_activity(tiny_demo, stage1_ckpt, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), f"stage1_checkpoint={stage1_ckpt}"]
    assert main(["train", "stage2", *ov]) == 0
    val = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert val["params"] < 100_000  # the no-backbone model stays small
    assert val["flops_per_pair"] > 0 and val["flops_backbone_per_crop"] == 0
    out = tmp_path / "eval"
    assert main(["evaluate", "stage2", f"checkpoint={tmp_path / 'run' / 'best.ckpt'}", *ov, f"out={out}"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("accuracy", "mpca", "macro_f1", "per_class", "confusion_matrix", "params", "flops_per_pair"):
        assert key in m, key
    assert set(m["per_class"]) == {"walking", "standing", "sitting"}
    assert sum(map(sum, m["confusion_matrix"])) == m["n_pairs"] > 0
    ga = m["group_activity"]
    assert ga["n_groups"] > 0 and 0 <= ga["accuracy_predicted_groups"] <= 1
    assert (out / "confusion_matrix.png").is_file()


def test_evaluate_averages_types_as_the_checkpoint_was_trained(tiny_demo, tmp_path, capsys):
    # a model trained with a centred window is scored centred by evaluate too, as by its own val report (it took
    # the window from the checkpoint and its placement from the command line's default)
    ov = [*tiny_demo, *fast_training(tmp_path), "temporal.centered=true", "temporal.window_s=1.0"]
    assert main(["train", "stage2", *ov]) == 0
    val = json.loads((tmp_path / "run" / "metrics.json").read_text())
    out = tmp_path / "eval"
    ev = [*tiny_demo, f"cache.dir={tmp_path / 'cache'}", "data.split=val", f"out={out}"]
    assert main(["evaluate", "stage2", f"checkpoint={tmp_path / 'run' / 'best.ckpt'}", *ev]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["centered"] is True and m["window_s"] == 1.0
    assert (m["macro_f1"], m["n_pairs"]) == (val["macro_f1"], val["n_pairs"])
    # a split with nothing to type is said, not a reshape error from torchmetrics
    assert main(["evaluate", "stage2", f"checkpoint={tmp_path / 'run' / 'best.ckpt'}", *ev[:-2], "data.split=test",
                 "data.splits.test=[]", f"out={out}"]) == 2
    assert "data.split=test: no typed interacting pair to score in data=demo" in capsys.readouterr().err


def test_group_activity_end_to_end_counts_a_group_only_when_stage1_finds_it(tiny_demo, stage1_ckpt, tmp_path,
                                                                           monkeypatch):
    import pairint.tasks.stage2 as stage2_task
    from pairint.models.checkpoints import load_stage1

    ov = [*tiny_demo, *fast_training(tmp_path), f"stage1_checkpoint={stage1_ckpt}"]
    assert main(["train", "stage2", *ov]) == 0
    cfg, model = load_config("stage2", ov), load_stage2(tmp_path / "run" / "best.ckpt")
    model.extra["config"]["temporal"]["window_s"] = 0.0  # per frame: the exact types below reach the vote
    s1 = load_stage1(stage1_ckpt)
    s1.extra["temporal"] = {**(s1.extra.get("temporal") or {}), "window_s": 0.0}
    monkeypatch.setattr(stage2_task, "load_stage1", lambda *a, **k: s1)

    def exact_types(model, table):  # Stage 2 right on every labelled pair
        prob = np.full((len(table), 3), 0.1, np.float32)
        prob[np.arange(len(table)), np.where(table.type >= 0, table.type, 0)] = 0.8
        return prob

    monkeypatch.setattr(stage2_task, "stage2_probabilities", exact_types)
    scores = {}
    for name, stage1 in (("exact", lambda m, t: t.interacting.astype(np.float32)),
                         ("blind", lambda m, t: np.zeros(len(t), np.float32))):
        monkeypatch.setattr(stage2_task, "stage1_probabilities", stage1)
        scores[name] = stage2_task.group_activity(cfg, model, "val")
    assert scores["exact"]["n_groups"] > 0
    assert scores["exact"]["accuracy_true_groups"] == scores["exact"]["accuracy_predicted_groups"] == 1.0
    # Stage 1 finds no group: Stage 2 alone is still right, end to end nothing is
    assert scores["blind"]["accuracy_true_groups"] == 1.0 and scores["blind"]["accuracy_predicted_groups"] == 0.0


def test_group_activity_computes_the_stage1_features_as_its_checkpoint_was_trained(tiny_demo, stage1_ckpt,
                                                                                   monkeypatch):
    import pairint.tasks.stage2 as stage2_task
    from pairint.models.checkpoints import load_stage1

    s1 = load_stage1(stage1_ckpt)
    s1.extra["config"]["motion_features"]["track"]["window_s"] = 0.4  # not the default track window
    monkeypatch.setattr(stage2_task, "load_stage1", lambda *a, **k: s1)

    class Built(Exception):
        pass

    def stage1_table(cfg, split):
        raise Built(cfg.motion_features.track.window_s)

    monkeypatch.setattr(stage2_task, "stage1_table", stage1_table)
    with pytest.raises(Built, match="0.4"):
        stage2_task.group_activity(load_config("stage2", [*tiny_demo, f"stage1_checkpoint={stage1_ckpt}"]), None, "val")


def test_group_activity_votes_with_the_types_averaged_over_the_models_window(tiny_demo, stage1_ckpt, tmp_path,
                                                                             monkeypatch):
    import pairint.tasks.stage2 as stage2_task

    ov = [*tiny_demo, *fast_training(tmp_path), f"stage1_checkpoint={stage1_ckpt}", "temporal.window_s=1.0"]
    assert main(["train", "stage2", *ov]) == 0
    cfg = load_config("stage2", ov)
    model = load_stage2(tmp_path / "run" / "best.ckpt")

    def glitchy(model, table):  # the true type, but every second frame a confident wrong one
        true = np.where(table.type >= 0, table.type, 1)
        nth_frame = np.unique(table.frame, return_inverse=True)[1]
        shown = np.where(nth_frame % 2 == 1, (true + 1) % 3, true)
        prob = np.full((len(table), 3), 0.1, np.float32)
        prob[np.arange(len(table)), true] = 0.45
        prob[np.arange(len(table)), shown] = 0.8
        return prob / prob.sum(1, keepdims=True)

    monkeypatch.setattr(stage2_task, "stage2_probabilities", glitchy)
    averaged = stage2_task.group_activity(cfg, model, "val")["accuracy_true_groups"]
    model.extra["config"]["temporal"]["window_s"] = 0.0
    per_frame = stage2_task.group_activity(cfg, model, "val")["accuracy_true_groups"]
    assert per_frame < 0.75 and averaged > per_frame + 0.1


def test_a_val_split_of_one_type_is_said(tiny_demo, tmp_path, caplog):
    from pairint.data.schema import INTERACTION_TYPES
    from pairint.tasks.stage2 import train_stage2

    cfg = load_config("stage2", [*tiny_demo, *fast_training(tmp_path), "trainer.max_epochs=1"])
    tables = {split: stage2_table(cfg, split) for split in ("train", "val")}
    assert len(np.unique(tables["train"].type[tables["train"].type >= 0])) >= 2
    val_types = tables["val"].type[tables["val"].type >= 0]
    kept = int(np.bincount(val_types).argmax())  # the val split's commonest type alone
    with caplog.at_level("WARNING"):
        train_stage2(cfg, tables={"train": tables["train"], "val": tables["val"].subset(tables["val"].type == kept)
                                  }.__getitem__)
    assert f"the val split holds {INTERACTION_TYPES[kept]} pairs only" in caplog.text


def test_feature_sets_score_the_same_rows(tiny_demo, tmp_path):
    tables = {}
    for fs in ("geometry", "motion", "both"):
        cfg = load_config("stage2", [*tiny_demo, f"features={fs}", f"cache.dir={tmp_path / 'c'}"])
        tables[fs] = stage2_table(cfg, "train")
    g, mo, b = tables["geometry"], tables["motion"], tables["both"]
    # both = the box geometry columns followed by the motion columns, on the same rows
    assert g.x.shape[1] == 5 and b.x.shape[1] == g.x.shape[1] + mo.x.shape[1]
    assert np.array_equal(g.track_a, b.track_a) and np.array_equal(g.frame, mo.frame)
    np.testing.assert_allclose(b.x[:, :5], g.x)
    assert np.isfinite(b.x).all()


def test_track_motion_needs_no_pixels(tiny_demo, tmp_path):
    cfg = load_config("stage2", [*tiny_demo, "features.motion=track", f"cache.dir={tmp_path / 'c'}"])
    t = stage2_table(cfg, "train")
    assert any(n.startswith("track_") for n in t.feature_names)
    assert np.isfinite(t.x).all()
    valid = t.x[:, t.feature_names.index("track_valid")] == 1
    assert valid.any() and (t.x[valid, t.feature_names.index("track_mean_speed")] > 0).any()  # the demo walkers move


def test_backbone_run_is_tagged_random(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "backbone=mobilenetv3", "backbone.pretrained=false",
          "trainer.max_epochs=1", "model.relation_net.hidden_dims=[64,32,16]"]
    assert main(["train", "stage2", *ov]) == 0
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["flops_backbone_per_crop"] > 0
    assert m["flops_per_pair"] == m["flops_head"] + 2 * m["flops_backbone_per_crop"]
    import mlflow

    run = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}").get_run(m["mlflow_run_id"])
    assert run.data.tags["random_weights"] == "true" and run.data.tags["backbone"] == "mobilenetv3"
    model = load_stage2(tmp_path / "run" / "best.ckpt")
    assert model.person_dim == 576


def test_an_ablation_on_another_dataset_names_its_rows_apart_from_the_demos():
    from omegaconf import OmegaConf

    from pairint.tasks.ablation import row_name

    def name(data):
        features = OmegaConf.to_container(load_config("stage2", []).features, resolve=True)
        return row_name(load_config("ablation", [f"data={data}"]), "none", "geometry", "dis", features)

    assert name("demo") == "stage2-none-geometry" and name("caviar") == "stage2-none-geometry-caviar"


def test_ablation_writes_table(tiny_demo, tmp_path, capsys):
    ov = [*tiny_demo, f"out={tmp_path / 'abl'}", "seeds=[42,59]", "feature_sets=[geometry,both]",
          f"metafile={tmp_path / 'metafile.yaml'}",
          "stage2_overrides=['trainer.max_epochs=1','cache.dir=%s','mlflow.tracking_uri=sqlite:///%s',"
          "'mlflow.artifact_location=%s']" % (tmp_path / "c", tmp_path / "ml.db", tmp_path / "art")]
    assert main(["ablation", *ov]) == 0
    # one line per run between the runs' epoch lines: which run, then its score and the best so far
    err = capsys.readouterr().err
    assert "[ablation] run 1/6: none-geometry-seed42" in err
    assert "[ablation] 1/6 runs (17%), ETA" in err and "none-geometry-seed42: test macro F1" in err
    assert "[ablation] 6/6 runs (100%)" in err and "; best none-" in err
    table = (tmp_path / "abl" / "ablation.md").read_text()
    assert table.count("\n| ") >= 2 and "± " in table
    import yaml

    entries = yaml.safe_load((tmp_path / "metafile.yaml").read_text())["models"]
    # the motion row is run with both flows (the default DIS x0.5 and the paper's Farneback x1), geometry once
    # (the demo has frames, so the rows with motion have the person cues: -person)
    assert {e["name"] for e in entries} == {"stage2-none-geometry", "stage2-none-both-person-dis05",
                                            "stage2-none-both-person-farneback1"}
    # each row keeps the command line that made it, overrides included
    assert {e["command"] for e in entries} == {"pairint ablation " + " ".join(shlex.quote(o) for o in ov)}
    # its metrics are the two seeds' mean, its MLflow run seed 42's: the row says so
    assert {e["notes"] for e in entries} == {"mean over seeds 42/59; MLflow run of seed 42"}
    assert "| dis x0.5 |" in table and "| farneback x1 |" in table
    import omegaconf

    run_cfg = omegaconf.OmegaConf.load(tmp_path / "abl" / "none-both-farnebackx1-seed42" / "config.yaml")
    assert run_cfg.flow.backend == "farneback" and float(run_cfg.flow.scale) == 1.0


@pytest.mark.parametrize("name", ["stage2", "infer", "bench", "cv"])
def test_fast_flow_is_the_default_and_farneback_stays_selectable(name):
    flow = load_config(name, []).flow
    assert (flow.backend, float(flow.scale)) == ("dis", 0.5)
    paper = load_config(name, ["flow=farneback", "flow.scale=1"]).flow
    assert (paper.backend, float(paper.scale)) == ("farneback", 1.0)


def test_fold_splits_hold_the_test_scene_out():
    from omegaconf import OmegaConf

    from pairint.tasks.cv import fold_splits

    data = OmegaConf.create({"name": "d", "splits": {"train": ["a", "b", "c"], "val": ["v", "w"]}})
    for scene in ("a", "v"):
        f = fold_splits(data, scene)
        assert f["test"] == [scene]
        assert scene not in f["train"] + f["val"]
        assert sorted(f["train"] + f["val"] + f["test"]) == ["a", "b", "c", "v", "w"]
    assert fold_splits(data, "v")["val"] == ["w"]
    with pytest.raises(ValueError, match="leaves data.splits.val empty"):
        fold_splits(OmegaConf.create({"name": "d", "splits": {"train": ["a"], "val": ["v"]}}), "v")


def test_a_fold_without_a_val_scene_is_refused_before_any_fold_trains(tiny_demo, tmp_path, capsys):
    # the tiny demo's one val scene is a fold of its own: refused up front, not after the folds before it trained
    assert main(["cv", "stage2", *tiny_demo, *fast_training(tmp_path), "cv.metafile=null"]) == 2
    assert "holding out demo_001 leaves data.splits.val empty" in capsys.readouterr().err
    assert not (tmp_path / "run" / "seed42").exists()


def test_test_folds_deal_whole_scenes_into_k_folds():
    from pairint.tasks.cv import holdout_folds

    scenes = [f"s{i:02d}" for i in range(20)]
    assert holdout_folds(scenes, None) == {s: [s] for s in scenes}  # leave one scene out
    folds = holdout_folds(scenes, 6, seed=0)
    assert len(folds) == 6 and sorted(sum(folds.values(), [])) == scenes  # each scene in exactly one fold
    assert {len(v) for v in folds.values()} == {3, 4}
    for held in folds.values():
        assert held == sorted(held)  # the given order kept within a fold
    assert holdout_folds(scenes, 6, seed=0) == folds and holdout_folds(scenes, 6, seed=1) != folds
    # scenes of one camera profile (every 6th, as the demo draws them) do not all land in one fold
    assert all(len({int(s[1:]) % 6 for s in held}) > 1 for held in folds.values())
    for bad in (1, 21, "six"):
        with pytest.raises(ValueError, match="cv.folds"):
            holdout_folds(scenes, bad)


def test_cross_validation_scores_each_fold_as_evaluate_scores_it(tiny_demo, tmp_path):
    from pairint.tasks.cv import cross_validate_stage2
    from pairint.tasks.stage2 import classification_report, typed

    # a model that averages its types over a centred window (offline): cv must score it so, not causally
    ov = [*tiny_demo, *fast_training(tmp_path), "features.motion=track", "data.splits.train=rest",
          "data.splits.test=[]", "data.splits.val=[demo_001]", "cv.scenes=[demo_000,demo_002]", "cv.seeds=[1]",
          "cv.refit=false", "temporal.centered=true", "temporal.window_s=0.8", f"out={tmp_path / 'cv'}"]
    r = cross_validate_stage2(load_config("cv", ov))
    assert r["centered"] is True
    dev = typed(stage2_table(load_config("stage2", [*tiny_demo, "features.motion=track",
                                                    f"cache.dir={tmp_path / 'cache'}"]), "all"))
    for scene in r["folds"]:
        model = load_stage2(tmp_path / "cv" / "seed1" / scene / "best.ckpt")
        test = dev.subset(dev.scene == dev.scene_names.index(scene))
        assert r["runs"][1]["folds"][scene]["accuracy"] == pytest.approx(classification_report(model, test)["accuracy"])


def test_cross_validation_pools_held_out_predictions(tiny_demo, tmp_path, capsys):
    from omegaconf import OmegaConf

    from pairint.tasks.cv import cross_validate_stage2

    # train: rest (the demo's default): demo_000 and demo_002, resolved again by every fold
    ov = [*tiny_demo, *fast_training(tmp_path), "features.motion=track", "data.splits.train=rest", "data.splits.test=[]",
          "data.splits.val=[demo_001]", "cv.scenes=[demo_000,demo_002]", "cv.seeds=[1,2]", f"out={tmp_path / 'cv'}"]
    r = cross_validate_stage2(load_config("cv", ov))
    assert r["folds"] == ["demo_000", "demo_002"] and set(r["runs"]) == {1, 2}
    err = capsys.readouterr().err  # a line as each fold starts and ends (folds x seeds), then the refit's
    assert "[cv stage2] fold 1/4 (demo_000, seed 1)" in err and "[cv stage2] fold 4/4 (demo_002, seed 2)" in err
    assert "[cv stage2] 1/4 folds (25%), ETA" in err and "demo_000 seed 1: accuracy" in err and "mean so far" in err
    assert "[cv stage2] refit on all 3 dev scenes" in err
    dev = stage2_table(load_config("stage2", [*tiny_demo, "features.motion=track", "data.splits.train=[demo_000,demo_002]",
                                              f"cache.dir={tmp_path / 'cache'}"]), "train")
    typed_rows = int((dev.type >= 0).sum())
    for run in r["runs"].values():
        assert sum(f["n_pairs"] for f in run["folds"].values()) == run["pooled"]["n_pairs"] == typed_rows
    for scene in r["folds"]:  # each fold's model never saw its test scene
        saved = OmegaConf.load(tmp_path / "cv" / "seed1" / scene / "config.yaml")
        assert scene not in [*saved.data.splits.train, *saved.data.splits.val]
        assert list(saved.data.splits.test) == [scene]
    assert 0 <= r["summary"]["macro_f1_mean"] <= 1
    for run in r["runs"].values():  # the offline (centred) scores beside the causal ones, same rows
        assert run["pooled_centered"]["n_pairs"] == run["pooled"]["n_pairs"]
    assert r["ensemble"]["pooled"]["n_pairs"] == typed_rows  # the two seeds' models averaged
    assert {"centered_macro_f1_mean", "macro_f1_spread", "ensemble_macro_f1"} <= set(r["summary"])
    assert "demo_000" in (tmp_path / "cv" / "cv.md").read_text()
    oof = np.load(tmp_path / "cv" / "out_of_fold.npz")  # the pooled predictions, row by row, for error analysis
    assert oof["probabilities"].shape == (2, typed_rows, 3) and oof["seeds"].tolist() == [1, 2]
    assert set(oof["scene"].tolist()) == {"demo_000", "demo_002"} and len(oof["type"]) == typed_rows
    assert np.allclose(oof["probabilities"].sum(axis=2), 1.0)
    # the dev table is the train and val tables joined, each from its split's cache: no union built and cached
    assert not list((tmp_path / "cache").rglob("_dev*"))
    final = r["final"]  # refit on every dev scene for a fixed number of epochs
    assert 1 <= final["epochs"] <= 2 and sorted(final["scenes"]) == ["demo_000", "demo_001", "demo_002"]
    model = load_stage2(final["checkpoint"])
    assert model.extra["epoch"] == final["epochs"] - 1  # the last epoch, not one picked on its own training data
    assert sorted(model.extra["config"]["data"]["splits"]["train"]) == ["demo_000", "demo_001", "demo_002"]
    import mlflow  # its MLflow run says its best_val/* scores are its own training data's

    refit_run = json.loads((tmp_path / "cv" / "final" / "metrics.json").read_text())["mlflow_run_id"]
    tags = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}").get_run(refit_run).data.tags
    assert tags["split"].startswith("dev scenes = training data")
    with pytest.raises(ValueError, match="not dev scenes"):
        cross_validate_stage2(load_config("cv", [*ov, "cv.scenes=[nope]"]))
    with pytest.raises(ValueError, match="trainer.devices=1"):
        cross_validate_stage2(load_config("cv", [*ov, "trainer.devices=2", "trainer.strategy=ddp"]))


def test_class_without_training_examples_is_never_predicted():
    import torch

    from pairint.models.stage2_module import Stage2Module

    torch.manual_seed(0)
    free = Stage2Module(spatial_dim=4)
    masked = Stage2Module(spatial_dim=4, trained_classes=[0, 1])
    masked.load_state_dict({**free.state_dict(), "class_mask": masked.class_mask})
    with torch.no_grad():
        free.net.head[-1].bias.copy_(torch.tensor([0.0, 0.0, 50.0]))  # push every prediction to class 2
        masked.net.head[-1].bias.copy_(torch.tensor([0.0, 0.0, 50.0]))
    x = torch.randn(32, 4)
    assert (free.predict_proba(x).argmax(1) == 2).all()
    p = masked.predict_proba(x)
    assert (p[:, 2] == 0).all() and torch.allclose(p.sum(1), torch.ones(32))
    masked.train()
    loss = masked.loss(masked(x), torch.randint(0, 2, (32,)))
    assert torch.isfinite(loss)
    masked.eval()
    with torch.autocast("cpu", dtype=torch.float16):  # trainer.precision=16-mixed: the mask fits float16
        half = masked(x)
    assert half.dtype == torch.float16 and (half.float().softmax(1)[:, 2] == 0).all()


@pytest.mark.parametrize("dropout", [0.0, 1.0])
def test_ground_dropout_shows_training_samples_as_a_failed_ground_plane_check(dropout):
    import torch

    from pairint.features.person_motion import (GROUND_VALID_FEATURE, LONG_SPEED_FEATURE_NAMES,
                                                LONG_SPEED_SNR_FEATURE_NAMES, PERSON_MOTION_FEATURE_NAMES,
                                                SPEED_SNR_FEATURE_NAMES)
    from pairint.models.stage2_module import Stage2Module

    names = ["track_mean_speed", *PERSON_MOTION_FEATURE_NAMES, *LONG_SPEED_FEATURE_NAMES, *SPEED_SNR_FEATURE_NAMES,
             *LONG_SPEED_SNR_FEATURE_NAMES, GROUND_VALID_FEATURE]
    module = Stage2Module(spatial_dim=len(names), feature_names=names, ground_dropout=dropout)
    seen = []
    module.net.register_forward_pre_hook(lambda _, args: seen.append(args[0].detach().clone()))
    x = torch.rand(64, len(names)) + 0.5
    module.training_step((x, *(torch.zeros(64, 0),) * 4, torch.zeros(64, dtype=torch.long)), 0)
    ground = seen[0][:, 1:]
    if dropout:
        assert (ground == 0).all() and torch.equal(seen[0][:, 0], x[:, 0])  # image motion kept
    else:
        assert torch.equal(seen[0], x)
    module.eval()
    seen.clear()
    module.predict_proba(x)
    assert torch.equal(seen[0], x)  # never at prediction


def test_appearance_is_extracted_once_per_backbone(tiny_demo, tmp_path, monkeypatch):
    import pairint.features.tables as s2  # where the stage 2 tables call the backbone

    calls = []
    real = s2.person_appearance
    monkeypatch.setattr(s2, "person_appearance", lambda *a: calls.append(1) or real(*a))
    bb = ["backbone=mobilenetv3", "backbone.pretrained=false", f"cache.dir={tmp_path / 'c'}"]
    tables = {fs: stage2_table(load_config("stage2", [*tiny_demo, *bb, f"features={fs}"]), "train")
              for fs in ("geometry", "motion")}
    n_frames = len(calls)
    assert n_frames > 0  # the backbone ran for the first feature set only
    g, m = tables["geometry"], tables["motion"]
    assert np.array_equal(g.persons["app"], m.persons["app"])
    assert np.array_equal(g.extras["pa"], m.extras["pa"]) and g.x.shape[1] == 5 and m.x.shape[1] > 5
    # every pair points at its own two persons' rows: a person's features are the same in all its pairs
    first = {}
    for (fr, ta, tb, pa, pb) in zip(g.frame, g.track_a, g.track_b, g.extras["pa"], g.extras["pb"]):
        for tid, row in ((ta, pa), (tb, pb)):
            assert first.setdefault((fr, tid), row) == row
    stage2_table(load_config("stage2", [*tiny_demo, *bb, "backbone.crop_padding=0.3", "features=both"]), "train")
    assert len(calls) == 2 * n_frames  # another backbone setting: extracted anew
    # a cache that no longer matches the scenes (annotations edited) is an error naming the file
    import shutil

    for tables_dir in (tmp_path / "c" / "demo").glob("stage2-*"):
        shutil.rmtree(tables_dir)
    for path in (tmp_path / "c" / "demo").glob("appearance-*.npz"):
        with np.load(path) as z:
            np.savez(path, app=z["app"][:-1], app_flip=z["app_flip"][:-1])
    with pytest.raises(ValueError, match=r"appearance-\w+\.npz: holds"):
        stage2_table(load_config("stage2", [*tiny_demo, *bb, "features=geometry"]), "train")


def test_unknown_trainer_keep_is_a_clear_error(tiny_demo, tmp_path, capsys):
    assert main(["train", "stage2", *tiny_demo, *fast_training(tmp_path), "fit.keep=median"]) == 2
    assert "fit.keep='median'" in capsys.readouterr().err
    assert main(["train", "stage2", *tiny_demo, *fast_training(tmp_path), "trainer.keep=last"]) == 2
    assert "trainer.keep was renamed: use fit.keep" in capsys.readouterr().err


def test_resuming_from_a_checkpoint_without_class_mask():
    from pairint.models.stage2_module import Stage2Module

    old = Stage2Module(spatial_dim=4)  # as written before trained_classes existed
    ckpt = {"state_dict": old.state_dict(), "pairint": {}}
    new = Stage2Module(spatial_dim=4, trained_classes=[0, 1])
    new.on_load_checkpoint(ckpt)  # Lightning calls this hook before load_state_dict when resuming
    new.load_state_dict(ckpt["state_dict"])
    assert new.class_mask.tolist() == [True, True, False]


def test_last_checkpoint_is_the_final_epoch_and_resume_continues_from_it(tiny_demo, tmp_path, monkeypatch, capsys):
    import re

    import torch

    from pairint.models.stage2_module import Stage2Module

    # Lightning's own save_last stays at the best epoch when later epochs do not improve; resuming must not
    # go back to it
    ov = [*tiny_demo, *fast_training(tmp_path), "features=geometry", "trainer.max_epochs=4", "callbacks.early_stopping.patience=100",
          "mlflow.enabled=false"]
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    assert main(["train", "stage2", *ov]) == 0
    first = torch.load(last, map_location="cpu", weights_only=False)
    assert first["epoch"] == 3
    # the summary's best epoch counts from 1, as the per-epoch lines do, and is the checkpointed one
    best_epoch = json.loads((tmp_path / "run" / "metrics.json").read_text())["best_epoch"]
    best_saved = torch.load(tmp_path / "run" / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=False)
    assert best_epoch == best_saved["epoch"] + 1
    epoch_lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("[stage2] epoch")]
    assert len(epoch_lines) == 4 and re.search(r"\(epoch (\d+)\)", epoch_lines[-1]).group(1) == str(best_epoch)
    steps_per_epoch = first["global_step"] // 4
    ran = []
    monkeypatch.setattr(Stage2Module, "on_train_epoch_start", lambda self: ran.append(self.current_epoch),
                        raising=False)
    assert main(["train", "stage2", *ov, "resume=true", "trainer.max_epochs=6"]) == 0
    assert ran == [4, 5]  # only the two new epochs train
    resumed = torch.load(last, map_location="cpu", weights_only=False)
    assert resumed["epoch"] == 5 and resumed["global_step"] == 6 * steps_per_epoch


def test_flow_motion_on_a_dataset_without_frames_is_said_before_any_frame_is_read(tmp_path):
    from pairint.data.schema import DataError

    cfg = load_config("stage2", ["data=caviar", f"data.root={tmp_path}", "features.motion=flow",
                                 f"cache.dir={tmp_path / 'c'}"])
    with pytest.raises(DataError, match="features.motion=flow needs frames, and data.has_frames is false"):
        stage2_table(cfg, "train")


def test_an_ablation_with_metafile_null_writes_its_table_and_no_metafile(tiny_demo, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a stray relative results/metafile.yaml would land here
    ov = [*tiny_demo, f"out={tmp_path / 'abl'}", "seeds=[42]", "feature_sets=[geometry]", "metafile=null",
          "stage2_overrides=['trainer.max_epochs=1','cache.dir=%s','mlflow.tracking_uri=sqlite:///%s',"
          "'mlflow.artifact_location=%s']" % (tmp_path / "c", tmp_path / "ml.db", tmp_path / "art")]
    assert main(["ablation", *ov]) == 0
    assert (tmp_path / "abl" / "ablation.md").is_file() and not list(tmp_path.rglob("metafile.yaml"))
