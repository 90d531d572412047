"""Stage 1 end to end on tiny demo scenes: the real configs, the real CLI, real MLflow."""

import json
import math

import numpy as np
import pytest
import torch

from pairint.cli import main
from pairint.config import load_config
from pairint.data.pair_table import PairTable
from pairint.features.tables import stage1_table
from pairint.models.checkpoints import load_stage1
from pairint.tasks.stage1 import train_stage1
from tests.conftest import fast_training


def test_train_then_evaluate_via_cli(tiny_demo, tmp_path, capsys, caplog):
    ov = [*tiny_demo, *fast_training(tmp_path)]
    assert main(["train", "stage1", *ov]) == 0
    said = capsys.readouterr().out
    assert "offline (centred 4 s window, future frames used): membership_accuracy" in said
    run = tmp_path / "run"
    per_frame = json.loads((run / "metrics.json").read_text())["per_frame"]
    # the headline figures are the 0.6 s average; the epoch lines' per-frame score is said beside them
    assert (f"(the figures above average the probabilities over the last 0.6 s, temporal.window_s; per frame: "
            f"membership_accuracy {per_frame['membership_accuracy']:.4g}, pair_f1 {per_frame['pair_f1']:.4g})" in said)
    for name in ("best.ckpt", "metrics.json", "config.yaml", "pr_curve.png", "confusion_matrix.png"):
        assert (run / name).is_file(), name
    val = json.loads((run / "metrics.json").read_text())
    assert 0.0 <= val["membership_accuracy"] <= 1.0 and val["split"] == "val"
    model = load_stage1(run / "best.ckpt")
    assert model.threshold == val["threshold"]  # chosen on val, stored with the checkpoint
    out = tmp_path / "eval"
    assert main(["evaluate", "stage1", f"checkpoint={run / 'best.ckpt'}", *ov, f"out={out}"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("pair_precision", "pair_recall", "pair_f1", "pair_ap", "membership_accuracy", "group_f1",
                "threshold", "n_frames", "n_pairs"):
        assert key in m, key
    assert set(m["baselines"]) == {"singletons", "distance", "logistic_regression"}
    assert m["baselines"]["singletons"]["pair_recall"] == 0.0
    assert m["split"] == "test" and m["threshold"] == val["threshold"]
    # the offline (centred) scores use the centred window's own threshold, chosen on val with the model's
    offline = model.extra["temporal"]["offline"]
    assert val["offline_centered"]["threshold"] == m["offline_centered"]["threshold"] == offline["threshold"]
    assert m["offline_centered"]["window_s"] == offline["window_s"] == 4.0 and m["offline_centered"]["centered"]
    # another window asked of evaluate is a training setting: said, and the checkpoint's is reported
    import logging

    with caplog.at_level(logging.WARNING, logger="pairint.tasks.stage1"):
        assert main(["evaluate", "stage1", f"checkpoint={run / 'best.ckpt'}", *ov, f"out={out}",
                     "temporal.offline_window_s=2"]) == 0
    assert "temporal.offline_window_s=2 is a training setting" in caplog.text
    assert json.loads((out / "metrics.json").read_text())["offline_centered"]["window_s"] == 4.0
    # so is the grouping: said, and the checkpoint's groups are scored with the thresholds chosen for them
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="pairint.tasks.stage1"):
        assert main(["evaluate", "stage1", f"checkpoint={run / 'best.ckpt'}", *ov, f"out={out}", "grouping=average"]) == 0
    assert "grouping=average is a training setting: evaluate groups as the checkpoint was trained (components)" in caplog.text
    regrouped = json.loads((out / "metrics.json").read_text())
    assert regrouped["grouping"] == "components" and regrouped["pair_f1"] == m["pair_f1"]
    # the MLflow run exists in the sqlite store with params, metrics and the checkpoint artifact
    import mlflow

    client = mlflow.MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}")
    run_info = client.get_run(val["mlflow_run_id"])
    assert "model.net.knots" in run_info.data.params  # the default network (stage1_net=additive)
    assert "best_val/membership_accuracy" in run_info.data.metrics
    arts = {a.path for a in client.list_artifacts(val["mlflow_run_id"])}
    assert {"best.ckpt", "config.yaml", "pr_curve.png"} <= arts


def test_seeded_runs_repeat(tiny_demo, tmp_path):
    a = train_stage1(load_config("stage1", [*tiny_demo, *fast_training(tmp_path / "a"), "mlflow.enabled=false"]))
    b = train_stage1(load_config("stage1", [*tiny_demo, *fast_training(tmp_path / "b"), "mlflow.enabled=false"]))
    assert a["pair_ap"] == b["pair_ap"] and a["threshold"] == b["threshold"]
    wa = load_stage1(tmp_path / "a" / "run" / "best.ckpt").state_dict()
    wb = load_stage1(tmp_path / "b" / "run" / "best.ckpt").state_dict()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_cache_reused_and_rebuilt_on_config_change(tiny_demo, tmp_path):
    cfg = load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path / 'c'}", "features.set=geometry"])
    t1 = stage1_table(cfg, "train")
    files = sorted((tmp_path / "c").rglob("*.npz"))
    assert len(files) == 1
    stamp = files[0].stat().st_mtime_ns
    t2 = stage1_table(cfg, "train")
    assert files[0].stat().st_mtime_ns == stamp and np.array_equal(t1.x, t2.x)
    cfg.features.set = "geometry+track"
    t3 = stage1_table(cfg, "train")
    assert len(sorted((tmp_path / "c").rglob("*.npz"))) == 2 and t3.x.shape[1] > 7
    assert t1.x.shape == (len(t1), 7) and set(np.unique(t1.interacting)) <= {0, 1}


def test_editing_feature_code_rebuilds_the_cache(tiny_demo, tmp_path, monkeypatch):
    import pairint.features.cache as cache

    module = tmp_path / "mods" / "pairint_test_feature_code.py"  # stands in for a feature module being edited
    module.parent.mkdir()
    module.write_text("SCALE = 1\n")
    monkeypatch.syspath_prepend(str(module.parent))
    monkeypatch.setitem(cache.FEATURE_MODULES, "stage1", (*cache.FEATURE_MODULES["stage1"], module.stem))
    cfg = load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path / 'c'}", "features.set=geometry"])
    npz = lambda: sorted((tmp_path / "c").rglob("*.npz"))  # noqa: E731
    stage1_table(cfg, "train")
    stage1_table(cfg, "train")
    assert len(npz()) == 1  # same code: reused
    appearance = cache.cache_key("appearance", cfg.data, ["demo_000"], {})
    module.write_text("SCALE = 2\n")
    stage1_table(cfg, "train")
    assert len(npz()) == 2  # built again, not served from the old code's file
    assert cache.cache_key("appearance", cfg.data, ["demo_000"], {}) == appearance  # other kinds keep theirs


def test_a_feature_module_edited_after_the_import_keeps_the_digest_of_the_code_that_runs(tmp_path, monkeypatch):
    import importlib
    import sys

    import pairint.features.cache as cache

    module = tmp_path / "mods" / "pairint_test_frozen_code.py"
    module.parent.mkdir()
    module.write_text("SCALE = 1\n")
    monkeypatch.syspath_prepend(str(module.parent))
    monkeypatch.setitem(cache.FEATURE_MODULES, "stage1", (*cache.FEATURE_MODULES["stage1"], module.stem))
    importlib.import_module(module.stem)
    cache.freeze_source_digests()  # what importing pairint.features.tables does once its imports are done
    module.write_text("SCALE = 2\n")  # edited before the run asks for its first key
    frozen = cache.source_digest([module.stem])
    monkeypatch.delitem(sys.modules, module.stem)
    assert cache.source_digest([module.stem]) != frozen  # the edited file's digest
    module.write_text("SCALE = 1\n")
    assert cache.source_digest([module.stem]) == frozen  # the imported (running) code's


def test_the_cache_key_follows_the_code_and_not_its_comments(tmp_path, monkeypatch):
    import pairint.features.cache as cache

    module = tmp_path / "mods" / "pairint_test_written_up.py"
    module.parent.mkdir()
    monkeypatch.syspath_prepend(str(module.parent))

    def digest(source: str) -> str:
        module.write_text(source)
        return cache.source_digest([module.stem])  # not imported: read from the file

    code = 'UNIT = "m"\nSCALE = 1\n\ndef speed(d, t):\n    """Metres a second."""\n    return d / t * SCALE\n'
    base = digest(code)
    written_up = ('"""Speeds."""\n# why SCALE is 1\nUNIT = "m"\nSCALE = 1  # metres\n\n\n'
                  'def speed(d, t):\n    """Metres per second, said otherwise."""\n    return d / t * SCALE  # why\n')
    assert digest(written_up) == base  # comments, docstrings, blank lines: the cached tables stay
    for changed in (code.replace("SCALE = 1", "SCALE = 2"),       # a constant
                    code.replace("d / t", "d * t"),               # an operator
                    code.replace('UNIT = "m"', 'UNIT = "s"'),     # a string that is data, not a docstring
                    code.replace("(d, t)", "(d, t")):             # no longer parses: hashed as text
        assert digest(changed) != base, changed


def test_the_stage2_key_follows_the_appearance_and_panorama_code(monkeypatch):
    import pairint.features.cache as cache

    data = load_config("stage2", []).data
    before = cache.cache_key("stage2", data, ["demo_000"], {})
    real = cache._imported_digest
    for name in ("pairint.features.appearance", "pairint.data.panorama", "pairint.data.video"):
        monkeypatch.setattr(cache, "_imported_digest", lambda n, name=name: "edited" if n == name else real(n))
        assert cache.cache_key("stage2", data, ["demo_000"], {}) != before, name  # its tables store their output


def test_the_key_follows_the_code_of_the_readers_that_made_the_rows(monkeypatch):
    # an edited reader (how CVML groups become pairs, say) must rebuild the tables, not serve the old rows
    import pairint.features.cache as cache

    caviar, mix = (load_config("stage1", [f"data={d}"]).data for d in ("caviar", "mix"))
    keys = lambda: (cache.cache_key("stage1", caviar, ["meet"], {}),  # noqa: E731
                    cache.cache_key("stage1", mix, ["caviar/meet"], {}))
    before = keys()
    real = cache._imported_digest
    for name, changed in (("pairint.data.readers.cvml", (True, True)), ("pairint.data.readers.mix", (False, True)),
                          ("pairint.data.readers.eth_ucy", (False, False))):
        monkeypatch.setattr(cache, "_imported_digest", lambda n, name=name: "edited" if n == name else real(n))
        assert tuple(a != b for a, b in zip(keys(), before)) == changed, name


def test_the_cache_key_follows_the_generated_scenes_and_a_mixs_component_configs(tmp_path, monkeypatch):
    # a mix names its components only: a regenerated demo must not be served from the old demo's tables
    import shutil

    import pairint.data.synthetic.config as generator
    import pairint.features.cache as cache
    from pairint.config import PACKAGE_CONF

    demo, mix = (load_config("stage1", [f"data={d}"]).data for d in ("demo", "mix"))
    keys = lambda: (cache.cache_key("stage1", demo, ["demo_000"], {}),  # noqa: E731
                    cache.cache_key("stage1", mix, ["demo/demo_000"], {}))
    before = keys()
    assert keys() == before
    demo.generator.workers = 7  # the number of processes that made the files is not what they hold
    assert cache.cache_key("stage1", demo, ["demo_000"], {}) == before[0]
    demo.generator.workers = 1
    monkeypatch.setattr(generator, "GENERATOR_VERSION", "another")  # the same config makes other scenes
    bumped = keys()
    assert bumped[0] != before[0] and bumped[1] != before[1]
    monkeypatch.undo()
    conf = tmp_path / "conf"  # the demo's own config file edited: its generator draws other scenes
    shutil.copytree(PACKAGE_CONF, conf)
    yaml = conf / "data" / "demo.yaml"
    yaml.write_text(yaml.read_text().replace("\n  seed: 0\n", "\n  seed: 1\n", 1))
    monkeypatch.setenv("PAIRINT_CONF", str(conf))
    assert keys()[1] != before[1]


def test_edited_labels_on_disk_rebuild_the_table(tmp_path):
    """A dataset on disk (not generated) is keyed by its files: a group taken out of the labels gives a new
    table, not the old one from the cache."""
    import shutil
    from pathlib import Path

    root = shutil.copytree(Path(__file__).parent / "fixtures" / "cvml" / "groups", tmp_path / "clips")
    cfg = load_config("stage1", ["data=caviar", f"data.root={root}", f"cache.dir={tmp_path / 'c'}",
                                 "data.splits.train=[meet]", "features.set=geometry"])
    labelled = stage1_table(cfg, "train")
    assert labelled.interacting.any()
    xml = root / "meet.xml"
    xml.write_text(xml.read_text().replace("<members>0,1</members>", "<members>0</members>"))
    relabelled = stage1_table(cfg, "train")
    assert len(sorted((tmp_path / "c").rglob("*.npz"))) == 2
    assert relabelled.interacting.sum() < labelled.interacting.sum()
    assert np.array_equal(relabelled.x, labelled.x)  # same boxes, other labels


def _whole_and_sharded(tiny_demo, tmp_path, shards: int):
    """The two-scene train table built whole, and built as ``shards`` shards (one call each) then merged."""
    cfg = load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path / 'c'}", "data.splits.train=[demo_000,demo_001]"])
    whole = stage1_table(cfg, "train")
    for i in range(shards):
        cfg.cache.shard = f"{i}/{shards}"
        stage1_table(cfg, "train")
    cfg.cache.shard, cfg.cache.shards = None, shards
    return whole, stage1_table(cfg, "train")


@pytest.mark.parametrize("shards", [2, 3])  # 3: more shards than scenes, one of them without rows
def test_shards_merge_to_the_same_table(tiny_demo, tmp_path, shards):
    whole, merged = _whole_and_sharded(tiny_demo, tmp_path, shards)
    key = lambda t: sorted(zip([t.scene_names[s] for s in t.scene], t.frame.tolist(), t.track_a.tolist(), t.track_b.tolist()))  # noqa: E731
    assert key(whole) == key(merged) and len(whole) == len(merged)
    assert set(merged.extras) == set(whole.extras) >= {"time"}


def test_a_table_without_rows_adds_no_columns_and_takes_none_away(tiny_demo, tmp_path):
    # a shard of no scene has no extra columns; wherever it falls in the merge the others' stay
    whole = stage1_table(load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path / 'c'}"]), "train")
    empty = PairTable.from_rows([], list(whole.feature_names), [], whole.x.shape[1])
    for parts in ([empty, whole], [whole, empty]):
        joined = PairTable.concat(parts)
        assert set(joined.extras) == set(whole.extras) and np.array_equal(joined.extras["time"], whole.extras["time"])


def test_corrupt_cache_file_named_in_error(tiny_demo, tmp_path):
    cfg = load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path / 'c'}"])
    stage1_table(cfg, "train")
    f = next((tmp_path / "c").rglob("*.npz"))
    f.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=str(f.name)):
        stage1_table(cfg, "train")


def test_unknown_override_is_a_clear_error(capsys):
    assert main(["train", "stage1", "model.no_such_key=1"]) == 2
    assert "no_such_key" in capsys.readouterr().err


def test_stage1_learns(tiny_demo, tmp_path):
    """Three epochs on the tiny demo beat the distance baseline scored in the same metrics.json (both with
    their threshold chosen on val). The tiny train split (one scene, 10 frames) gives only a few steps per
    epoch, hence lr 1e-2: at the default 1e-3 three epochs reach 0.71 membership accuracy against the
    baseline's 0.73, so this assertion fails for a model that has not learnt."""
    cfg = load_config("stage1", [*tiny_demo, *fast_training(tmp_path), "mlflow.enabled=false",
                                 "trainer.max_epochs=3", "optim.lr=1e-2"])
    train_stage1(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    distance = metrics["baselines"]["distance"]
    assert metrics["membership_accuracy"] > distance["membership_accuracy"]
    assert metrics["pair_f1"] > distance["pair_f1"]


def test_best_ckpt_is_written_by_lightning_and_loads_weights_only(tiny_demo, tmp_path):
    """best.ckpt comes from Trainer.save_checkpoint (Lightning's keys, no optimizer state) and still carries
    pairint's kind / format / feature names, so the weights_only loader takes it."""
    from pairint.models.checkpoints import read_checkpoint

    metrics = train_stage1(load_config("stage1", [*tiny_demo, *fast_training(tmp_path), "mlflow.enabled=false"]))
    path = tmp_path / "run" / "best.ckpt"
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    assert "loops" in ckpt and "pytorch-lightning_version" in ckpt  # Lightning's own dump_checkpoint
    assert "optimizer_states" not in ckpt
    assert ckpt["pairint"]["kind"] == "stage1" and ckpt["pairint"]["format"] == 1
    assert ckpt["pairint"]["feature_names"] == read_checkpoint(path)["hyper_parameters"]["feature_names"]
    model = load_stage1(path)
    assert model.threshold == metrics["threshold"]
    assert not list(path.parent.glob(".best.ckpt.*"))  # the temporary file was renamed away


def test_lightning_module_is_built_from_the_model_node(tmp_path):
    """model._target_ names the module; the network and the data's arguments are injected; its settings
    follow optim / loss, also through a saved config and in a config saved before the node existed."""
    from omegaconf import OmegaConf

    from pairint.config import save_config
    from pairint.models.components import build_network
    from pairint.models.stage1_module import Stage1Module
    from pairint.training.trainer import build_module

    cfg = load_config("stage1", ["optim.lr=0.005", "loss.gamma=1.5"])
    net = build_network(cfg.model.net, "model.net", in_dim=5)
    model = build_module(cfg.model, Stage1Module, net, class_weights=[1.0, 2.0], feature_names=list("abcde"))
    assert isinstance(model, Stage1Module) and model.net is net
    assert model.hparams.lr == 0.005 and model.hparams.gamma == 1.5 and model.hparams.feature_names == list("abcde")
    save_config(cfg, tmp_path / "config.yaml")
    again = load_config("stage1", [f"config={tmp_path / 'config.yaml'}", "optim.lr=0.002"])
    assert again.model.lr == 0.002  # the saved module settings still follow optim.lr
    old = OmegaConf.load(tmp_path / "config.yaml")
    for key in ("_target_", "lr", "weight_decay", "scheduler", "max_epochs", "gamma"):
        del old.model[key]  # as written before the module node existed
    OmegaConf.save(old, tmp_path / "old.yaml")
    upgraded = load_config("stage1", [f"config={tmp_path / 'old.yaml'}"])
    assert upgraded.model._target_.endswith("Stage1Module") and upgraded.model.lr == 0.005
    with pytest.raises(ValueError, match="expected a Stage1Module"):
        build_module(OmegaConf.merge(cfg.model, {"_target_": "pairint.models.stage2_module.Stage2Module"}),
                     Stage1Module, build_network(cfg.model.net, "model.net", in_dim=5))
    with pytest.raises(ValueError, match=r"model\.lrr: unknown key; did you mean model\.lr\?"):
        build_module(OmegaConf.merge(cfg.model, {"lrr": 0.1}), Stage1Module, net)


def test_the_trained_models_calibration_error_is_not_scored_on_the_rows_it_was_fitted_on(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "calibration.method=isotonic", "data.splits.val=[demo_001,demo_002]"]
    assert main(["train", "stage1", *ov]) == 0
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["calibration_error_fitted_rows"] == pytest.approx(0.0, abs=1e-6)  # isotonic on its own rows
    assert m["calibration_error"] > 0.01 and "other val scenes" in m["calibration_error_protocol"]
    one = [*ov[:-1], "data.splits.val=[demo_001]", f"out={tmp_path / 'one'}"]
    assert main(["train", "stage1", *one]) == 0
    assert math.isnan(json.loads((tmp_path / "one" / "metrics.json").read_text())["calibration_error"])


def test_evaluation_and_the_pipeline_calibrate_the_same_probabilities_of_a_sharp_network():
    import torch

    from pairint.models.calibration import Calibration
    from pairint.models.components import build_network
    from pairint.models.stage1_module import Stage1Module
    from pairint.training.trainer import build_module

    cfg = load_config("stage1", [])
    model = build_module(cfg.model, Stage1Module, build_network(cfg.model.net, "model.net", in_dim=7),
                         feature_names=list("abcdefg"))
    torch.manual_seed(0)
    with torch.no_grad():
        for p in model.net.parameters():
            p.copy_(torch.randn_like(p) * 20.0)  # confident: large log-odds, where a float32 P(together) rounds
    x = np.random.default_rng(0).normal(size=(2000, 7)).astype(np.float32)
    z = model.together_logits(x)
    assert (np.abs(z) > 10).mean() > 0.3
    knots = np.linspace(0.999, 1.0, 40)
    for calibration in (Calibration("isotonic", knots_x=knots.tolist(), knots_y=np.linspace(0.5, 1.0, 40).tolist()),
                        Calibration("platt", a=0.3, b=-1.0)):
        model.calibration = calibration
        # evaluate calibrates raw_proba; the Pipeline calibrates the log-odds (predict_proba, from_logits)
        np.testing.assert_allclose(calibration(model.raw_proba(x)), model.predict_proba(x), rtol=0, atol=1e-9)


@pytest.mark.parametrize("feature_set", ["geometry", "scale_free", "ground", "scale_free+ground"])
def test_distance_baseline_thresholds_the_feature_sets_distance(feature_set):
    """The distance baseline reads the set's own distance column, by name: on a table where that column
    alone tells the pairs apart (together closer than 1, apart further than 2; every other column noise) it
    recovers them, on every feature set, and the logistic regression takes all the set's columns."""
    from pairint.data.pair_table import PairTable
    from pairint.features.pair_features import Stage1Featurizer
    from pairint.tasks.metrics import GroupEvaluator
    from pairint.tasks.stage1 import Baselines

    c = load_config("stage1", [f"features.set={feature_set}"])
    names = Stage1Featurizer(c.features, c.motion_features).names
    distance = {"geometry": "center_dist_norm", "ground": "ground_distance_m"}.get(
        feature_set, "log_center_dist_over_height")
    rng = np.random.default_rng(0)
    n_frames, per_frame = 40, 6  # 4 persons a frame: pairs (0,1) together, the rest apart
    ta = np.tile([0, 0, 0, 1, 1, 2], n_frames)
    tb = np.tile([1, 2, 3, 2, 3, 3], n_frames)
    y = ((ta == 0) & (tb == 1)).astype(np.int64)
    x = rng.normal(size=(len(y), len(names)))
    x[:, names.index(distance)] = np.where(y == 1, rng.uniform(0.1, 1.0, len(y)), rng.uniform(2.0, 5.0, len(y)))
    frame = np.repeat(np.arange(n_frames), per_frame)
    table = PairTable(x, y, np.zeros_like(y), np.zeros_like(y), frame, ta, tb, list(names), ["s"],
                      {"time": frame / 10.0})
    ev = GroupEvaluator(table.frame_keys(), ta, tb, y)
    baselines = Baselines.fit(table, table, ev, c)
    scores = baselines.scores(table, ev)
    assert scores["distance"]["feature"] == distance
    # its candidates are quantiles 0.02-0.999 of the together pairs' distances: the closest pair may miss
    assert scores["distance"]["pair_f1"] > 0.95 and scores["distance"]["membership_accuracy"] > 0.95
    assert 0.9 < scores["distance"]["threshold"] < 2.0
    assert len(baselines.state["logreg"]["coef"]) == len(names)
    assert scores["logistic_regression"]["pair_f1"] > 0.9


def test_a_val_split_of_one_class_is_refused_before_training(tmp_path):
    from pairint.tasks.stage1 import fit_stage1
    from tests.test_datamodules import table

    train, val = table(200, 0), table(50, 1)
    val.interacting[:] = 0  # no positive pair: every epoch would score AP 0 and nothing could be calibrated
    cfg = load_config("stage1", [f"out={tmp_path}", "logger=none"])
    with pytest.raises(ValueError, match=r"val has one class or none .*val 50 pairs, 0 positive"):
        fit_stage1(cfg, tables={"train": train, "val": val}.__getitem__)
    # a cross-validation fold's val split only picks the epoch (its scores are out of fold): it trains
    cfg = load_config("stage1", [f"out={tmp_path}", "logger=none", "trainer.max_epochs=1"])
    _, model, *_ = fit_stage1(cfg, tables={"train": train, "val": val}.__getitem__, early_stopping_only=True)
    assert model is not None


def test_a_resumed_training_goes_on_in_the_same_mlflow_run(tiny_demo, tmp_path):
    import mlflow

    from tests.conftest import fast_training

    ov = [*tiny_demo, *fast_training(tmp_path), "callbacks.early_stopping.patience=100"]
    assert main(["train", "stage1", *ov]) == 0
    first = json.loads((tmp_path / "run" / "metrics.json").read_text())["mlflow_run_id"]
    assert main(["train", "stage1", *ov, "resume=true", "trainer.max_epochs=3"]) == 0
    resumed = json.loads((tmp_path / "run" / "metrics.json").read_text())["mlflow_run_id"]
    assert resumed == first
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}")
    assert len(client.get_metric_history(first, "val/ap")) == 3  # epochs 1-2, then the resumed epoch 3
    run = client.get_run(first).data
    assert run.params["trainer.max_epochs"] == "2" and run.tags["resumed.trainer.max_epochs"] == "3"
    # another store (or one emptied since) does not hold the recorded run: the resumed epochs get a new one
    other = [f"mlflow.tracking_uri=sqlite:///{tmp_path / 'other' / 'mlflow.db'}"]
    assert main(["train", "stage1", *ov, *other, "resume=true", "trainer.max_epochs=4"]) == 0
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["mlflow_run_id"] != first
    assert main(["train", "stage1", *ov]) == 0  # without resume: a run of its own
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["mlflow_run_id"] != first


@pytest.mark.parametrize("stage, extra", [("stage1", ["stage1_net=mlp"]), ("stage2", [])])
def test_a_run_resumed_from_an_epochs_checkpoint_trains_the_weights_of_one_that_went_straight_on(
        stage, extra, tiny_demo, tmp_path):
    # the samplers' draws and the global random state (dropout, Stage 2's flips) went back to the start on
    # resume, so the resumed epochs saw other batches and masks (Stage 1's weights differed by 0.025)
    from tests.conftest import fast_training

    def ov(d):
        return [*tiny_demo, *fast_training(d), "callbacks.early_stopping.patience=100", *extra]

    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert main(["train", stage, *ov(straight), "trainer.max_epochs=4"]) == 0
    assert main(["train", stage, *ov(resumed), "trainer.max_epochs=2"]) == 0
    assert main(["train", stage, *ov(resumed), "trainer.max_epochs=4", "resume=true"]) == 0
    a, b = (torch.load(d / "run" / "checkpoints" / "last.ckpt", weights_only=True) for d in (straight, resumed))
    assert a["epoch"] == b["epoch"] == 3
    assert a["state_dict"].keys() == b["state_dict"].keys()
    assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])


def test_a_resume_on_other_data_is_refused_naming_what_changed(tiny_demo, tmp_path, capsys, recwarn):
    # a cv fold folder resumed under another cv.fold_seed held out other scenes than its last.ckpt trained on:
    # a resume must go on with the data and model it started with
    from tests.conftest import fast_training

    ov = [*tiny_demo, *fast_training(tmp_path), "callbacks.early_stopping.patience=100"]
    assert main(["train", "stage1", *ov]) == 0
    # the key sits beside the checkpoints: in their folder, Lightning warned of a folder "not empty" at every start
    assert (tmp_path / "run" / "run_key.json").is_file()
    assert not [w for w in recwarn if "exists and is not empty" in str(w.message)]
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    before = last.read_bytes()
    assert main(["train", "stage1", *ov, "resume=true", "data.splits.train=[demo_002]", "trainer.max_epochs=3"]) == 2
    err = capsys.readouterr().err
    assert f"resume=true: {last} was trained with other settings (data.splits.train)" in err
    assert last.read_bytes() == before  # nothing trained on
    # more epochs, a lower learning rate, another scored split: what it learns from is the same
    assert main(["train", "stage1", *ov, "resume=true", "trainer.max_epochs=3", "optim.lr=1e-4",
                 "data.splits.test=[demo_000]", "data.split=val"]) == 0


def test_a_training_that_fails_before_its_first_epoch_leaves_no_mlflow_run_behind(tiny_demo, tmp_path):
    import mlflow

    from tests.conftest import fast_training

    if torch.cuda.is_available():
        pytest.skip("needs a machine without a GPU (trainer.accelerator=gpu must fail)")
    assert main(["train", "stage1", *tiny_demo, *fast_training(tmp_path), "trainer.accelerator=gpu"]) != 0
    assert not (tmp_path / "run" / "mlflow_run_id").exists()
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}")
    experiment_ids = [e.experiment_id for e in client.search_experiments()]
    assert not experiment_ids or not client.search_runs(experiment_ids)  # no run left RUNNING
