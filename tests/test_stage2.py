"""Stage 2 end to end on tiny demo scenes: flow motion, track motion, a frozen backbone, group activity."""

import json

import numpy as np
import pytest

from pairint.cli import main
from pairint.config import load_config
from pairint.tasks.stage2 import load_stage2, stage2_table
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
    assert ga["n_groups"] > 0
    assert 0 <= ga["accuracy_predicted_groups"] <= ga["accuracy_true_groups"] + 1e-9 or ga["accuracy_true_groups"] < 1
    assert (out / "confusion_matrix.png").is_file()


def test_feature_sets_score_the_same_rows(tiny_demo, tmp_path):
    tables = {}
    for fs in ("geometry", "motion", "both"):
        cfg = load_config("stage2", [*tiny_demo, f"features={fs}", f"cache.dir={tmp_path / 'c'}"])
        tables[fs] = stage2_table(cfg, "train")
    g, mo, b = tables["geometry"], tables["motion"], tables["both"]
    assert g.x.shape[1] == 5 and mo.x.shape[1] == 5 and b.x.shape[1] == 10
    assert np.array_equal(g.track_a, b.track_a) and np.array_equal(g.frame, mo.frame)
    np.testing.assert_allclose(b.x[:, :5], g.x)
    assert np.isfinite(b.x).all()


def test_track_motion_needs_no_pixels(tiny_demo, tmp_path):
    cfg = load_config("stage2", [*tiny_demo, "features.motion=track", f"cache.dir={tmp_path / 'c'}"])
    t = stage2_table(cfg, "train")
    assert any(n.startswith("track_") for n in t.feature_names)
    assert np.isfinite(t.x).all()


def test_backbone_run_is_tagged_random(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "backbone=mobilenetv3", "backbone.pretrained=false",
          "trainer.max_epochs=1", "model.hidden_dims=[64,32,16]"]
    assert main(["train", "stage2", *ov]) == 0
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["flops_backbone_per_crop"] > 0
    assert m["flops_per_pair"] == m["flops_head"] + 2 * m["flops_backbone_per_crop"]
    import mlflow

    run = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}").get_run(m["mlflow_run_id"])
    assert run.data.tags["random_weights"] == "true" and run.data.tags["backbone"] == "mobilenetv3"
    model = load_stage2(tmp_path / "run" / "best.ckpt")
    assert model.hparams.person_dim == 576


def test_ablation_writes_table(tiny_demo, tmp_path):
    ov = [*tiny_demo, f"out={tmp_path / 'abl'}", "seeds=[42,59]", "feature_sets=[geometry,both]",
          f"metafile={tmp_path / 'metafile.yaml'}",
          "stage2_overrides=['trainer.max_epochs=1','cache.dir=%s','mlflow.tracking_uri=sqlite:///%s',"
          "'mlflow.artifact_location=%s']" % (tmp_path / "c", tmp_path / "ml.db", tmp_path / "art")]
    assert main(["ablation", *ov]) == 0
    table = (tmp_path / "abl" / "ablation.md").read_text()
    assert table.count("\n| ") >= 2 and "± " in table
    import yaml

    entries = yaml.safe_load((tmp_path / "metafile.yaml").read_text())["models"]
    assert {e["name"] for e in entries} == {"stage2-none-geometry", "stage2-none-both"}
