"""Optuna sweeps on tiny demo scenes: the real configs, real Optuna storage, real MLflow, the real CLI."""

import json
import re
import multiprocessing
import shutil
import sys

import mlflow
import optuna
import pytest
from omegaconf import OmegaConf
from optuna.trial import TrialState

from pairint.config import load_config
from pairint.data.schema import DataError
from pairint.tasks.sweep import SearchSpace, run_sweep, split_overrides
from tests.conftest import REPO, fast_training

STORAGE = "sqlite:///mlruns/optuna.db"  # the default, relative to the test's folder


def mlflow_client(tmp):
    return mlflow.MlflowClient(tracking_uri=f"sqlite:///{tmp / 'mlruns' / 'mlflow.db'}")


def runs_of(client, experiment: str):
    exp = client.get_experiment_by_name(experiment)
    return client.search_runs([exp.experiment_id]) if exp else []


def children(client, experiment: str, parent_id: str):
    return [r for r in runs_of(client, experiment) if r.data.tags.get("mlflow.parentRunId") == parent_id]


# ------------------------------------------------------------------------------------------ unit level
def test_overrides_split_between_sweep_and_stage():
    sweep, stage = split_overrides([
        "n_trials=3", "sweep=stage1", "sweep.objective=pair_f1", "out=runs/s", "pruner=hyperband",
        "pruners.median.n_warmup_steps=2", "search.sampler=random", "storage=sqlite:///x.db",
        "data=demo", "data.root=/d", "trainer.max_epochs=3", "sampler.weighted=false", "seed=7", "+foo.bar=1",
    ])
    assert sweep == ["n_trials=3", "sweep=stage1", "sweep.objective=pair_f1", "out=runs/s", "pruner=hyperband",
                     "pruners.median.n_warmup_steps=2", "search.sampler=random", "storage=sqlite:///x.db"]
    # `sampler.*` is the stage's data sampler and `seed` the training seed: they stay with the stage
    assert stage == ["data=demo", "data.root=/d", "trainer.max_epochs=3", "sampler.weighted=false", "seed=7",
                     "+foo.bar=1"]
    with pytest.raises(ValueError, match="key=value"):
        split_overrides(["n_trials"])


def test_search_space_encodes_lists_and_rejects_bad_specs():
    space = SearchSpace.from_config(OmegaConf.create({
        "target": "stage1", "objective": "membership_accuracy", "direction": "maximize", "monitor": "val/ap",
        "params": {"model.hidden_dims": {"type": "categorical", "choices": [[32, 16], [8]]},
                   "optim.lr": {"type": "float", "low": 1e-4, "high": 1e-2, "log": True},
                   "callbacks.early_stopping.patience": {"type": "int", "low": 1, "high": 9, "step": 4}}}), "custom", "stage1")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    seen = set()
    for _ in range(12):
        values = space.suggest(study.ask())
        assert values["model.hidden_dims"] in ([32, 16], [8])  # decoded back to lists for the config
        assert 1e-4 <= values["optim.lr"] <= 1e-2 and values["callbacks.early_stopping.patience"] in (1, 5, 9)
        seen.add(json.dumps(values["model.hidden_dims"]))
    assert seen == {"[32, 16]", "[8]"}
    trial = study.trials[0]
    assert isinstance(trial.params["model.hidden_dims"], str)  # Optuna stores primitives
    assert space.decoded(trial.params)["model.hidden_dims"] in ([32, 16], [8])

    base = {"objective": "macro_f1", "direction": "maximize", "monitor": "val/macro_f1"}
    with pytest.raises(ValueError, match=r"custom\.yaml: target is 'stage2', not 'stage1'"):
        SearchSpace.from_config(OmegaConf.create({**base, "target": "stage2", "params": {
            "model.dropout": {"type": "float", "low": 0, "high": 1}}}), "custom", "stage1")
    with pytest.raises(ValueError, match=r"custom\.yaml: params\.model\.dropout: type='gauss'"):
        SearchSpace.from_config(OmegaConf.create({**base, "target": "stage2", "params": {
            "model.dropout": {"type": "gauss", "low": 0, "high": 1}}}), "custom", "stage2")
    with pytest.raises(ValueError, match=r"params\.optim\.lr: .*low"):
        SearchSpace.from_config(OmegaConf.create({**base, "target": "stage2", "params": {
            "optim.lr": {"type": "float", "low": 1e-2, "high": 1e-4}}}), "custom", "stage2")
    with pytest.raises(ValueError, match=r"params\.model\.dropout: unknown field"):
        SearchSpace.from_config(OmegaConf.create({**base, "target": "stage2", "params": {
            "model.dropout": {"type": "float", "low": 0, "high": 1, "hgih": 2}}}), "custom", "stage2")


def test_bad_sweeps_fail_before_any_trial(tiny_demo, tmp_path, monkeypatch):
    ov = [*tiny_demo, *fast_training(tmp_path)]
    with pytest.raises(ValueError, match="model.net.clamp is searched"):
        run_sweep("stage1", ["n_trials=1", "model.net.clamp=2.5", *ov])
    with pytest.raises(ValueError, match="target is 'stage2', not 'stage1'"):
        run_sweep("stage1", ["n_trials=1", "sweep=stage2", *ov])
    # its trials would be scored on val, and best_config.yaml retrained out of fold: another protocol
    with pytest.raises(ValueError, match="selection=cv is not for a sweep.*retrain its best_config.yaml"):
        run_sweep("stage1", ["n_trials=1", "selection=cv", *ov])
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "pairint" / "conf", conf)
    (conf / "sweep" / "typo.yaml").write_text(
        "target: stage1\nobjective: membership_accuracy\ndirection: maximize\nmonitor: val/ap\n"
        "params:\n  model.dropuot: {type: float, low: 0.0, high: 0.5}\n")
    monkeypatch.setenv("PAIRINT_CONF", str(conf))
    with pytest.raises(KeyError, match=r"typo\.yaml: params\.model\.dropuot: no such key in the stage1 config"):
        run_sweep("stage1", ["n_trials=1", "sweep=typo", *ov])
    with pytest.raises(DataError, match=r"data=caviar: data.root=.*no_caviar does not exist"):
        run_sweep("stage1", ["n_trials=1", "data=caviar", f"data.root={tmp_path / 'no_caviar'}",
                             *fast_training(tmp_path)])
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match=r"out=.*afile: is an existing file"):
        run_sweep("stage1", ["n_trials=1", *ov, f"out={tmp_path / 'afile'}"])
    with pytest.raises(ValueError, match=r"storage=sqlite:///.*: cannot open the study's database"):
        run_sweep("stage1", ["n_trials=1", *ov, f"storage=sqlite:///{tmp_path}"])  # a folder, not a database file
    other = tmp_path / "shared" / "trial_0"
    other.mkdir(parents=True)
    (other / "trial.json").write_text(json.dumps({"study": "someone-else", "number": 0}))
    with pytest.raises(ValueError, match="holds the trials of study 'someone-else'"):
        run_sweep("stage1", ["n_trials=1", *ov, f"out={tmp_path / 'shared'}"])
    assert not (tmp_path / "mlruns" / "optuna.db").exists()  # no study was created


def test_a_study_resumed_on_another_setup_is_refused_naming_what_changed(tiny_demo, tmp_path):
    # its best trial would be picked among scores of two setups (another batch size, epoch budget or data)
    ov = [*tiny_demo, *fast_training(tmp_path), "n_trials=0", f"storage=sqlite:///{tmp_path / 'study.db'}",
          f"out={tmp_path / 'sweep'}"]
    run_sweep("stage1", ov)
    for changed, said in (("fit.batch_size=16", "fit.batch_size"), ("trainer.max_epochs=3", "trainer.max_epochs")):
        with pytest.raises(ValueError, match=rf"scored its trials with other settings \([^)]*{re.escape(said)}[^)]*\)"
                                             r".*study_name=NEW"):
            run_sweep("stage1", [*ov, changed])
    run_sweep("stage1", ov)  # the settings it was started with


# ------------------------------------------------------------------------------------------- end to end
def test_stage1_sweep_tracks_trials_writes_best_config_and_resumes(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "search.seed=0", "pruner=none"]
    out = tmp_path / "run"
    summary = run_sweep("stage1", ["n_trials=3", *ov])
    study = optuna.load_study(study_name="stage1-demo", storage=STORAGE)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 3
    assert summary["states"] == {"COMPLETE": 3} and summary["best_trial"] == study.best_trial.number

    # each trial trained into out/trial_<n>/ and its value is the val objective of that run
    for t in study.trials:
        run = out / f"trial_{t.number}"
        metrics = json.loads((run / "metrics.json").read_text())
        cfg = OmegaConf.load(run / "config.yaml")
        # the stage reports its configured temporal window's scores on top: that is the objective
        assert t.value == pytest.approx(metrics["membership_accuracy"])
        assert metrics["window_s"] == pytest.approx(t.params["temporal.window_s"])
        for key, value in summary_space_values(t).items():
            assert OmegaConf.select(cfg, key) == value, key
    # one feature cache for all trials: built during trial 0, only read after
    tables = sorted((tmp_path / "cache").rglob("*.npz"))
    assert {p.name for p in tables} == {"stage1_train.0of1.npz", "val.0of1.npz"}  # Stage 1 reads its own training split
    first_done = (out / "trial_0" / "metrics.json").stat().st_mtime_ns
    assert all(p.stat().st_mtime_ns <= first_done for p in tables)

    # MLflow: one parent run, every trial a child with its params and metrics
    client = mlflow_client(tmp_path)
    parent_id = study.user_attrs["mlflow_parent_run_id"]
    assert summary["mlflow_parent_run_id"] == parent_id
    assert json.loads((out / "summary.json").read_text())["best_value"] == pytest.approx(study.best_value)
    # the next step pairs the best Stage 1 with the shipped Stage 2: make train's may be absent or of other data
    assert summary["next"].endswith(f"make infer STAGE1={out / 'best' / 'best.ckpt'} STAGE2=pretrained")
    kids = children(client, "pairint-stage1", parent_id)
    assert sorted(int(r.data.tags["optuna.trial"]) for r in kids) == [0, 1, 2]
    for r in kids:
        t = study.trials[int(r.data.tags["optuna.trial"])]
        assert r.data.metrics["objective"] == pytest.approx(t.value)
        assert "best_val/membership_accuracy" in r.data.metrics and "val/ap" in r.data.metrics
        assert r.data.params["trial.optim.lr"] == str(t.params["optim.lr"])
        assert float(r.data.params["optim.lr"]) == pytest.approx(t.params["optim.lr"])
    parent = client.get_run(parent_id)
    assert parent.info.status == "FINISHED" and parent.data.params["objective"] == "membership_accuracy"
    arts = {a.path for a in client.list_artifacts(parent_id)}
    assert {"optimization_history.png", "param_importances.png", "param_importances.json", "trials.csv",
            "best_config.yaml", "search_space.yaml"} <= arts
    csv = (out / "trials.csv").read_text().splitlines()
    assert len(csv) == 4 and "params_optim.lr" in csv[0] and "mlflow_run_id" in csv[0]

    # best_config.yaml is accepted by `pairint train stage1 config=...` and is the best trial's config
    best = study.best_trial
    loaded = load_config("stage1", [f"config={out / 'best_config.yaml'}"])
    trial_cfg = OmegaConf.load(out / f"trial_{best.number}" / "config.yaml")
    for key in best.params:
        assert OmegaConf.select(loaded, key) == OmegaConf.select(trial_cfg, key), key
    assert OmegaConf.select(loaded, "model.net.knots") == best.params["model.net.knots"]
    assert loaded.data == trial_cfg.data and loaded.trainer == trial_cfg.trainer
    assert not any(str(k).startswith("_") for k in loaded)  # no sweep plumbing in the reusable file

    # resuming adds trials to the same study and the same parent run
    again = run_sweep("stage1", ["n_trials=1", *ov])
    study = optuna.load_study(study_name="stage1-demo", storage=STORAGE)
    assert [t.number for t in study.trials] == [0, 1, 2, 3] and study.trials[3].state == TrialState.COMPLETE
    assert again["mlflow_parent_run_id"] == parent_id and (out / "trial_3" / "metrics.json").is_file()
    assert json.loads((out / "summary.json").read_text())["states"] == {"COMPLETE": 4}  # the resumed study's
    assert len(children(client, "pairint-stage1", parent_id)) == 4
    assert len([r for r in runs_of(client, "pairint-stage1") if r.data.tags.get("pairint.sweep") == "parent"]) == 1


def summary_space_values(trial) -> dict:
    """A trial's params as config values (lists were stored as JSON strings)."""
    return {k: json.loads(v) if isinstance(v, str) and v.startswith("[") else v for k, v in trial.params.items()}


def test_pruned_trials_end_cleanly(tiny_demo, tmp_path):
    # a threshold above any AP prunes every trial after its first validation epoch
    ov = [*tiny_demo, *fast_training(tmp_path), "pruner=threshold", "pruners.threshold.lower=1.5"]
    summary = run_sweep("stage1", ["n_trials=2", *ov])
    study = optuna.load_study(study_name="stage1-demo", storage=STORAGE)
    assert [t.state for t in study.trials] == [TrialState.PRUNED] * 2
    assert all(list(t.intermediate_values) == [0] for t in study.trials)  # reported epoch 0, then stopped
    assert summary["states"] == {"PRUNED": 2} and summary["best_trial"] is None
    assert "needs >= 2 complete trials (have 0)" in summary["notes"]["param_importances"]
    out = tmp_path / "run"
    assert not (out / "best_config.yaml").exists() and (out / "trials.csv").is_file()
    assert json.loads((out / "trial_1" / "trial.json").read_text())["state"] == "PRUNED"
    client = mlflow_client(tmp_path)
    parent_id = study.user_attrs["mlflow_parent_run_id"]
    kids = children(client, "pairint-stage1", parent_id)
    assert len(kids) == 2
    assert all(r.info.status == "KILLED" and r.data.tags["optuna.state"] == "PRUNED" for r in kids)
    assert all("objective" not in r.data.metrics for r in kids)
    assert client.get_run(parent_id).info.status == "FINISHED"


def _cli_worker(argv: list[str], cwd: str, log_path: str) -> None:
    """A worker process running the real CLI entry point in ``cwd``, its output captured to a file."""
    import os

    from pairint.cli import main

    os.chdir(cwd)  # forkserver children start in the server's folder, not the test's
    with open(log_path, "w") as f:
        sys.stdout = sys.stderr = f
        code = main(argv)
        f.flush()
    sys.exit(code)


def test_two_workers_share_one_study(tiny_demo, tmp_path):
    # Workers fork from one server that imported the project once (two fresh interpreters would spend most
    # of the test importing torch, lightning and mlflow); the server runs nothing, so forking it is safe.
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["pairint.cli", "pairint.tasks.sweep", "pairint.tasks.stage1", "mlflow", "tests.test_sweep"])
    argv = ["sweep", "stage1", "--json", "n_trials=2", "pruner=none", *tiny_demo, *fast_training(tmp_path)]
    logs = [tmp_path / f"worker{i}.log" for i in range(2)]
    workers = [ctx.Process(target=_cli_worker, args=(argv, str(tmp_path), str(log))) for log in logs]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=300)
    output = "\n".join(log.read_text() for log in logs)
    assert [w.exitcode for w in workers] == [0, 0], output
    study = optuna.load_study(study_name="stage1-demo", storage=STORAGE)
    assert sorted(t.number for t in study.trials) == [0, 1, 2, 3]
    assert all(t.state == TrialState.COMPLETE for t in study.trials)
    assert all((tmp_path / "run" / f"trial_{n}" / "best.ckpt").is_file() for n in range(4))
    client = mlflow_client(tmp_path)
    parents = [r for r in runs_of(client, "pairint-stage1") if r.data.tags.get("pairint.sweep") == "parent"]
    assert [r.info.run_id for r in parents] == [study.user_attrs["mlflow_parent_run_id"]]
    assert len(children(client, "pairint-stage1", parents[0].info.run_id)) == 4
    for log in logs:  # each worker printed (--json) the study's summary, which counts the other worker's trials too
        text = log.read_text()
        summary = json.loads(text[text.index("{\n"):])
        assert summary["study_name"] == "stage1-demo" and sum(summary["states"].values()) >= 2


def test_stage2_sweep_composes_feature_set_choice(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "search.sampler=random", "search.seed=1", "pruner=none"]
    summary = run_sweep("stage2", ["n_trials=3", *ov])
    study = optuna.load_study(study_name="stage2-demo", storage=STORAGE)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 3
    out = tmp_path / "run"
    sets = set()
    for t in study.trials:
        cfg = OmegaConf.load(out / f"trial_{t.number}" / "config.yaml")
        metrics = json.loads((out / f"trial_{t.number}" / "metrics.json").read_text())
        # the group choice selected conf/features/<choice>.yaml, not just a string at `features`
        assert cfg.features.set == t.params["features"] and "clamp" in cfg.features
        assert cfg.backbone.name == "none" and t.value == pytest.approx(metrics["macro_f1"])
        sets.add(t.params["features"])
    assert len(sets) >= 2
    best = load_config("stage2", [f"config={summary['best_config']}"])
    assert best.features.set == summary["best_params"]["features"]
    assert list(best.model.net.hidden_dims) == summary["best_params"]["model.net.hidden_dims"]
    client = mlflow_client(tmp_path)
    kids = children(client, "pairint-stage2", summary["mlflow_parent_run_id"])
    assert sorted(r.data.params["trial.features"] for r in kids) == sorted(t.params["features"] for t in study.trials)


def test_failed_trials_are_recorded_and_a_run_of_them_stops_the_worker(tiny_demo, tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "pairint" / "conf", conf)
    head = "target: stage1\nobjective: membership_accuracy\ndirection: maximize\nmonitor: val/ap\nparams:\n"
    (conf / "sweep" / "mixed.yaml").write_text(head + "  optim.scheduler: {type: categorical, choices: [none, bogus]}\n")
    (conf / "sweep" / "broken.yaml").write_text(head + "  optim.scheduler: {type: categorical, choices: [bogus]}\n")
    monkeypatch.setenv("PAIRINT_CONF", str(conf))
    ov = [*tiny_demo, *fast_training(tmp_path), "search.sampler=random", "search.seed=0", "pruner=none"]

    # a failing corner of the space is a FAIL trial with its error; the sweep goes on
    summary = run_sweep("stage1", ["n_trials=4", "sweep=mixed", "max_failures_in_a_row=5", *ov])
    study = optuna.load_study(study_name="mixed-demo", storage=STORAGE)
    assert len(study.trials) == 4
    for t in study.trials:
        assert t.state == (TrialState.FAIL if t.params["optim.scheduler"] == "bogus" else TrialState.COMPLETE)
    failed = [t.number for t in study.trials if t.state == TrialState.FAIL]
    assert failed and len(failed) < 4, "seed 0 draws both choices"
    assert sorted(summary["failed"]) == failed and "optim.scheduler='bogus'" in summary["failed"][failed[0]]

    # failures in a row stop the worker with the trial's own error (another study: a folder of its own)
    ov = [*ov, f"out={tmp_path / 'broken'}"]
    with pytest.raises(ValueError, match="optim.scheduler='bogus'"):
        run_sweep("stage1", ["n_trials=5", "sweep=broken", "max_failures_in_a_row=2", *ov])
    study = optuna.load_study(study_name="broken-demo", storage=STORAGE)
    assert [t.state for t in study.trials] == [TrialState.FAIL] * 2
    # fewer trials than the limit, every one failed: the run fails with the trial's error, not a summary of none
    with pytest.raises(ValueError, match="optim.scheduler='bogus'"):
        run_sweep("stage1", ["n_trials=2", "sweep=broken", "max_failures_in_a_row=5", *ov])
    assert [t.state for t in optuna.load_study(study_name="broken-demo", storage=STORAGE).trials] == [TrialState.FAIL] * 4
    client = mlflow_client(tmp_path)
    assert client.get_run(study.user_attrs["mlflow_parent_run_id"]).info.status == "FAILED"
