"""What a new user meets: fast, precise config errors, help generated from conf/, honest exit codes on
SIGTERM, no empty output folders, stable labels in the video, and frames.jsonl that matches its schema."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from pairint.cli import main
from pairint.config import ConfigError, load_config
from pairint.inference.results import GroupIds
from pairint.inference.viz import StableLabels, draw_label
from tests.conftest import REPO, fast_training

ENV = {**os.environ, "PYTHONPATH": str(REPO), "PAIRINT_CONF": str(REPO / "pairint" / "conf"), "CI": "true"}


def run_cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "pairint.cli", *args], capture_output=True, text=True, env=ENV,
                          timeout=timeout)


# ------------------------------------------------------------------------------------------ config errors
def test_bad_key_answers_before_any_heavy_import_with_did_you_mean():
    code = ("import sys; from pairint.cli import main; "
            "rc = main(['train', 'stage1', 'epohcs=3']); "
            "print(rc, 'torch' in sys.modules, 'lightning' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=60)
    rc, torch_loaded, lightning_loaded = done.stdout.split()
    assert (rc, torch_loaded, lightning_loaded) == ("2", "False", "False")
    assert "did you mean trainer.max_epochs" in done.stderr and "+epohcs" not in done.stderr
    # the answer comes before torch / lightning are imported: that is what makes it fast (measured 1.0 s
    # on the 2-core dev machine under load; speed itself is not asserted in a unit test)
    assert len(done.stderr.strip().splitlines()) == 1


def test_plus_key_is_rejected_and_wrong_types_name_key_and_type():
    with pytest.raises(ConfigError, match="did you mean trainer.max_epochs"):
        load_config("stage1", ["+epohcs=3"])
    with pytest.raises(ConfigError, match=r"trainer.max_epochs expects an integer \(default 40\), got 'abc'"):
        load_config("stage1", ["trainer.max_epochs=abc"])
    with pytest.raises(ConfigError, match="sampler.weighted expects true or false"):
        load_config("stage1", ["sampler.weighted=3"])
    with pytest.raises(ConfigError, match="data.splits.val expects a list"):
        load_config("stage1", ["data.splits.val=demo_000"])
    # an open mapping takes new keys (merged over a checkpoint's config); group choices and nested keys work
    cfg = load_config("infer", ["+pipeline.backbone.weights=/w.pth", "detector=hog", "optim.lr=1"]
                      [:2])
    assert cfg.pipeline.backbone.weights == "/w.pth" and cfg.detector.name == "hog"
    assert load_config("stage1", ["optim.lr=1", "data=caviar", "data.root=/x"]).data.root == "/x"


def test_a_section_another_command_reads_names_that_command_not_unrelated_keys():
    # Stage 1 reads no optical flow: the closest Stage 1 keys (limb_scale, sampler) would mislead
    with pytest.raises(ConfigError, match=r"flow\.scale=0\.5: `pairint train / evaluate / cv stage1` has no 'flow' "
                                          r"settings; they belong to .*`pairint infer`.*`pairint train / evaluate stage2`"):
        load_config("stage1", ["flow.scale=0.5"])
    with pytest.raises(ConfigError, match=r"`pairint infer` has no 'calibration' settings; they belong to "
                                          r"`pairint train / evaluate / cv stage1`"):
        load_config("infer", ["calibration.method=platt"])
    with pytest.raises(ConfigError, match="did you mean trainer.max_epochs"):  # a typo in a section it has
        load_config("stage1", ["trainer.max_epoch=3"])
    with pytest.raises(ConfigError, match=r"`pairint cv stage2` has no 'calibration' settings"):  # cv.yaml composes stage2
        load_config("cv", ["calibration.method=platt"])


def test_bench_refuses_a_flow_direction_it_would_not_use(capsys):
    # its end-to-end row runs the Stage 2 model's direction and its flow rows conf/flow's: the override did nothing
    from pairint.cli import main

    assert main(["bench", "flow.direction=forward"]) == 2
    assert "flow.direction=forward: the flow's direction is the Stage 2 model's own" in capsys.readouterr().err


def test_help_lists_every_main_key_of_the_config_with_an_example():
    out = run_cli("infer", "--help").stdout
    raw = yaml.safe_load((REPO / "pairint" / "conf" / "infer.yaml").read_text())
    scalars = [k for k, v in raw.items() if k != "defaults" and not isinstance(v, dict)]
    for key in scalars:
        assert f"  {key}=" in out, key
    assert "detector=null" in out and "hog" in out  # a group with its choices
    assert "pipeline.min_group_size=2" in out and "groups smaller than this are not reported" in out
    assert "example:\n  pairint infer input=" in out


def test_help_wraps_whole_comments_and_shows_the_example_first():
    done = subprocess.run([sys.executable, "-m", "pairint.cli", "train", "stage1", "--help"], capture_output=True,
                          text=True, env={**ENV, "COLUMNS": "100"}, timeout=60, check=False)
    out = done.stdout
    assert out.index("example:\n  pairint train stage1") < out.index("main keys of conf/stage1.yaml")
    assert "conf/stage2.yaml" not in out  # the target asked about, alone
    assert max(len(line) for line in out.splitlines()) <= 100
    # a comment continued on the YAML lines below its key is shown whole, wrapped, not cut at its first line
    keep_line = next(ln for ln in (REPO / "pairint/conf/stage1.yaml").read_text().splitlines() if "keep: best" in ln)
    continued = next(ln for ln in (REPO / "pairint/conf/stage1.yaml").read_text().splitlines()[1:]
                     if ln.strip().startswith("# on train + val"))
    flat = " ".join(out.split())
    whole = " ".join(f"{keep_line.split('# ', 1)[1]} {continued.strip()[2:]}".split())
    assert f"fit.keep=best {whole}" in flat


def test_help_shows_the_defaults_a_command_sets_itself():
    # `cv stage1` reads conf/stage1.yaml but writes elsewhere and selects out of fold: its help says so
    cv = run_cli("cv", "stage1", "--help").stdout
    train = run_cli("train", "stage1", "--help").stdout
    assert "  out=runs/cv-stage1" in cv and "  selection=cv" in cv and "  out=runs/stage1 " not in cv
    assert "  out=runs/stage1" in train and "  selection=val" in train


def test_failed_command_leaves_no_empty_output_folder(tmp_path):
    out = tmp_path / "new" / "run"
    assert main(["train", "stage2", f"stage1_checkpoint={tmp_path / 'no.ckpt'}", f"out={out}"]) == 2
    assert not out.exists()
    assert main(["infer", f"input={tmp_path / 'no.mp4'}", f"out={out}"]) == 2
    assert not out.exists()


def test_missing_backbone_weights_stop_at_check_naming_every_place(tmp_path):
    env = {**ENV, "TORCH_HOME": str(tmp_path / "torch"), "HF_HOME": str(tmp_path / "hf")}
    done = subprocess.run([sys.executable, "-m", "pairint.cli", "train", "stage2", "--check", "backbone=mobilenetv3",
                           f"out={tmp_path / 'o'}"], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 2
    assert str(tmp_path / "torch") in done.stderr and str(tmp_path / "hf") in done.stderr
    assert "random_weights=true" in done.stderr and not (tmp_path / "o").exists()
    # which network, and whose weights it takes (timm's MobileNetV3 loads torchvision's checkpoint)
    assert "(network timm:mobilenetv3_small_100, weights from torchvision:MobileNet_V3_Small_Weights" in done.stderr


def test_bench_names_a_missing_video_or_a_boxes_folder_instead_of_timing_the_demo(tmp_path, capsys):
    boxes_dir, video = tmp_path / "boxes", tmp_path / "clip.avi"
    boxes_dir.mkdir()
    video.write_bytes(b"\0")  # checked for existence only, as infer's input is
    cases = ((["video=" + str(tmp_path / "no.avi")], "video="),
             ([f"video={video}", "boxes=" + str(boxes_dir)], "boxes="),
             (["source=vtest", f"video={video}", "boxes=" + str(boxes_dir)], "a folder, not a box file"))
    for overrides, said in cases:
        assert main(["bench", "--check", *overrides]) == 2
        err = capsys.readouterr().err
        assert said in err and "input=" not in err and "no such file" not in err


def test_an_empty_or_foreign_backbone_weights_file_is_said_at_check(tmp_path, capsys):
    empty, text, safet = tmp_path / "empty.pth", tmp_path / "notes.pth", tmp_path / "w.safetensors"
    empty.write_bytes(b"")
    text.write_text("these are not weights\n")
    safet.write_bytes(b"\xff" * 32)
    for path, problem in ((empty, "the file is empty"), (text, "not a readable PyTorch checkpoint"),
                          (safet, "not a safetensors file"), (tmp_path, "a folder, not a weights file")):
        assert main(["train", "stage2", "--check", "backbone=mobilenetv3", f"backbone.weights={path}",
                     f"out={tmp_path / 'o'}"]) == 2
        assert f"backbone.weights={path}: {problem}" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()



@pytest.mark.parametrize("override, said", [
    ("threshold.objective=membership_acc", "threshold.objective='membership_acc' must be one of ['membership_accuracy', "
                                           "'pair_f1', 'group_f1']"),
    ("threshold.grid=[]", "threshold.grid=[] must list at least one value"),
    ("threshold.grid=[0.5,1.5]", "threshold.grid=1.5 must be a number in [0, 1]"),
])
def test_a_bad_threshold_choice_is_said_before_training(override, said, tmp_path, capsys):
    # it was said only after training (a bare KeyError), or as a TypeError traceback for an empty grid
    assert main(["train", "stage1", "--check", override, f"out={tmp_path / 'o'}"]) == 2
    assert said in capsys.readouterr().err


def test_the_threshold_choice_refuses_a_grid_or_objective_that_came_round_the_config_check():
    from pairint.tasks.metrics import best_threshold

    with pytest.raises(ValueError, match=r"threshold\.grid=\[\] must list at least one threshold"):
        best_threshold(None, np.zeros(2), np.zeros(2), [], "pair_f1")
    with pytest.raises(ValueError, match=r"threshold\.objective='pair_ap' must be one of"):
        best_threshold(None, np.zeros(2), np.zeros(2), [0.5], "pair_ap")


@pytest.mark.parametrize("argv, said", [
    (["train", "stage1", "--check", "data.generator.preset=huge"], "data.generator.preset='huge': not one of"),
    (["data", "demo", "--check", "data.generator.group_size=[6,2]"], "data.generator.group_size: need [low, high]"),
    (["data", "stats", "--check", "data=caviar", "data.root=/nonexistent/caviar"],
     "data=caviar: data.root=/nonexistent/caviar does not exist"),
])
def test_check_says_a_bad_generator_setting_or_missing_data_root(argv, said, capsys):
    # `--check` said "config and files ok" for each; the run then failed (after loading torch, or generating)
    assert main(argv) == 2
    assert said in capsys.readouterr().err


def test_a_checkpoint_under_home_is_found_by_check_and_loader_alike(tmp_path, monkeypatch, capsys):
    # a ~ the shell left alone (Hydra wants it quoted) reaches pairint as is: the check and the loader expand it alike
    import shutil

    from pairint.models.checkpoints import PRETRAINED_DIR, load_stage1

    monkeypatch.setenv("HOME", str(tmp_path))
    shutil.copy(PRETRAINED_DIR / "stage1.safetensors", tmp_path / "m.safetensors")
    assert load_stage1("~/m.safetensors").threshold == load_stage1("pretrained").threshold
    assert main(["infer", "--check", "stage1='~/gone.ckpt'"]) == 2  # Hydra's grammar wants ~ quoted
    assert "stage1=~/gone.ckpt: no such file" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ exit codes
def test_sigterm_during_training_exits_143_with_last_ckpt_and_killed_run(tiny_demo, tmp_path):
    ov = [*tiny_demo, *fast_training(tmp_path), "trainer.max_epochs=500", "callbacks.early_stopping.patience=500"]
    proc = subprocess.Popen([sys.executable, "-m", "pairint.cli", "train", "stage1", *ov], stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=ENV)
    lines = []
    deadline = time.time() + 240
    for line in proc.stderr:
        lines.append(line)
        if "[stage1] epoch 1/500" in line or time.time() > deadline:
            break
    assert any("epoch 1/500" in l and "val/ap" in l and "best val/ap" in l for l in lines), "".join(lines)[-2000:]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err[-2000:]
    assert "SIGTERM" in err
    run = tmp_path / "run"
    assert (run / "checkpoints" / "last.ckpt").is_file() and not (run / "best.ckpt").exists()
    assert not list((run / "checkpoints").glob(".*tmp*"))  # written through a temporary file, renamed
    from pairint.models.checkpoints import read_checkpoint

    assert read_checkpoint(run / "checkpoints" / "last.ckpt")["epoch"] >= 0  # a whole checkpoint
    import mlflow

    client = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("pairint-stage1")
    statuses = [r.info.status for r in client.search_runs([exp.experiment_id])]
    assert statuses == ["KILLED"]


# ------------------------------------------------------------------------------------------ video
def test_flickering_type_is_shown_only_once_stable():
    labels = StableLabels(hold_frames=3)
    seq = ["walking", "walking", "walking", "standing", "walking", "standing", "walking", "walking",
           "standing", "standing", "standing"]
    shown = [labels.update("g1", t) for t in seq]
    assert shown == [None, None, "walking", "walking", "walking", "walking", "walking", "walking",
                     "walking", "walking", "standing"]
    labels.keep_only([])
    assert labels.update("g1", "sitting") is None  # a group seen again starts afresh
    with pytest.raises(ValueError):
        StableLabels(0)


def test_group_gets_a_new_id_when_most_members_change():
    gids = GroupIds(memory_s=0.0)
    assert gids.assign([{1, 2, 3, 4}], 0.0) == ["g1"]
    assert gids.assign([{1, 2, 3, 9}], 0.1) == ["g1"]   # one of four changed
    assert gids.assign([{1, 6, 7, 8}], 0.2) == ["g2"]   # three of four changed: another group


def test_labels_stay_inside_the_frame_on_a_filled_background():
    canvas = np.zeros((60, 80, 3), np.uint8)
    x0, y0, x1, y1 = draw_label(canvas, "g12 walking", 70, 2, (0, 165, 255), 0.5)
    assert x0 >= 0 and y0 >= 0 and x1 <= 80 and y1 <= 60
    # the background is filled with the colour (not just thin text)
    patch = canvas[y0:y1, x0:x1].reshape(-1, 3)
    assert (patch == (0, 165, 255)).all(1).mean() > 0.5


# ------------------------------------------------------------------------------------------ outputs
def _validate(instance, schema, path="$"):
    """A small JSON Schema check (the keywords frames.schema.json uses) when jsonschema is not installed."""
    types = schema.get("type")
    py = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}
    if types is not None:
        names = types if isinstance(types, list) else [types]
        ok = any((isinstance(instance, (int, float)) and not isinstance(instance, bool)) if t == "number" else
                 (isinstance(instance, int) and not isinstance(instance, bool)) if t == "integer" else
                 isinstance(instance, py[t]) for t in names)
        assert ok, f"{path}: {instance!r} is not {types}"
    if "enum" in schema:
        assert instance in schema["enum"], f"{path}: {instance!r} not in {schema['enum']}"
    if "const" in schema:
        assert instance == schema["const"] and type(instance) is type(schema["const"]), f"{path}: {instance!r}"
    if isinstance(instance, dict):
        for key in schema.get("required", []):
            assert key in instance, f"{path}: missing {key}"
        props = schema.get("properties", {})
        for key, value in instance.items():
            if key in props:
                _validate(value, props[key], f"{path}.{key}")
            elif schema.get("additionalProperties") is False:
                raise AssertionError(f"{path}: unexpected key {key}")
            elif isinstance(schema.get("additionalProperties"), dict):
                _validate(value, schema["additionalProperties"], f"{path}.{key}")
    if isinstance(instance, list) and "items" in schema:
        assert len(instance) >= schema.get("minItems", 0) and len(instance) <= schema.get("maxItems", 10**9), path
        for i, item in enumerate(instance):
            _validate(item, schema["items"], f"{path}[{i}]")
    if isinstance(instance, (int, float)) and not isinstance(instance, bool):
        assert instance >= schema.get("minimum", -np.inf) and instance <= schema.get("maximum", np.inf), path


def validate(record, schema):
    """Raises AssertionError, naming the failing path, when ``record`` breaks ``schema`` (jsonschema or the
    small check above)."""
    try:
        import jsonschema
    except ImportError:
        return _validate(record, schema)
    try:
        jsonschema.validate(record, schema)
    except jsonschema.ValidationError as exc:
        raise AssertionError(str(exc)) from exc


# ------------------------------------------------------------------------------------------ progress lines
def test_training_epoch_has_a_heartbeat_with_batch_count_and_loss_and_one_line_per_epoch():
    import io
    from types import SimpleNamespace

    import torch

    from pairint.training.callbacks import EpochLine

    log = io.StringIO()
    # interval 0: every batch prints, so the test does not depend on time
    line = EpochLine("stage2", "val/macro_f1", stream=log, interval_s=0, quiet_s=0)
    trainer = SimpleNamespace(is_global_zero=True, current_epoch=2, max_epochs=20, num_training_batches=4,
                              callback_metrics={"train/loss": torch.tensor(0.5), "val/macro_f1": torch.tensor(0.7)})
    line.on_train_epoch_start(trainer, None)
    for i in range(4):
        line.on_train_batch_end(trainer, None, torch.tensor(0.25 + i), None, i)
    line.on_train_epoch_end(trainer, None)
    lines = log.getvalue().strip().splitlines()
    assert lines[0].startswith("[stage2 epoch 3/20] 1/4 batches (25%)") and lines[0].endswith("loss 0.2500")
    assert "3/4 batches" in lines[2] and "ETA" in lines[2]
    assert len(lines) == 5 and "done" not in log.getvalue()  # no "done" line: the epoch line says it
    assert lines[-1].startswith("[stage2] epoch 3/20") and "best val/macro_f1 0.7000 (epoch 3)" in lines[-1]


def test_printed_commands_run_pairint_as_this_shell_can(tmp_path, monkeypatch):
    from pairint.progress import pairint_command

    exe = tmp_path / ".venv" / "bin" / "pairint"
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(exe), "sweep"])
    monkeypatch.setenv("PATH", "/usr/bin:/bin")  # after `make setup`, the venv not activated
    assert pairint_command() == ".venv/bin/pairint"
    monkeypatch.setenv("PATH", f"{exe.parent}:/usr/bin:/bin")  # activated
    assert pairint_command() == "pairint"


def test_a_step_whose_items_are_slow_still_prints_a_line_every_interval():
    import io

    from pairint.progress import Progress

    log = io.StringIO()
    with Progress("demo scenes", total=3, unit="scene", interval_s=0.01, quiet_s=0, stream=log, keepalive=True):
        for _ in range(500):  # no item finishes: the keepalive thread alone writes
            if log.getvalue().count("\n") >= 2:
                break
            time.sleep(0.01)
    lines = log.getvalue().splitlines()
    assert len(lines) >= 2 and all(ln.startswith("[demo scenes] 0/3 scenes (0%)") for ln in lines[:2])
    assert lines[-1].endswith("done")


def test_evaluate_without_checkpoint_says_so_before_loading_anything():
    (rc, torch_loaded), err = _cli_in_fresh_process(["evaluate", "stage1"])
    assert (rc, torch_loaded) == ("2", "False")
    assert err == "pairint evaluate: error: no checkpoint: give checkpoint=PATH/best.ckpt (what `pairint train stage1` wrote)"


def _cli_in_fresh_process(args: list[str]) -> tuple[list[str], str]:
    code = f"import sys; from pairint.cli import main; rc = main({args!r}); print(rc, 'torch' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=60,
                          check=False)
    return done.stdout.split(), done.stderr.strip()


def test_counts_in_messages_read_as_english():
    from pairint.progress import plural_count

    assert [plural_count(n, u) for n, u in [(1, "epoch"), (14, "epoch"), (3, "batch"), (2, "scene"), (5, "pass")]] == \
        ["1 epoch", "14 epochs", "3 batches", "2 scenes", "5 passes"]


def test_bad_infer_settings_answer_before_torch_loads(tmp_path):
    # a value from the command line is checked before the 5 s of imports, and the message says where it came from
    (rc, torch_loaded), err = _cli_in_fresh_process(["infer", f"input={tmp_path}", "max_frames=abc"])
    assert (rc, torch_loaded) == ("2", "False")
    assert "conf/infer.yaml and the command line): max_frames='abc' must be an integer >= 1" in err
    (rc, torch_loaded), err = _cli_in_fresh_process(["infer", f"input={tmp_path}", "pipeline.threshold=2"])
    assert (rc, torch_loaded) == ("2", "False") and "pipeline.threshold=2 must be a number in [0, 1]" in err
    # a key infer would not read (it gives step() each frame's time) is refused, not replaced without a word
    (rc, torch_loaded), err = _cli_in_fresh_process(["infer", f"input={tmp_path}", "pipeline.fps=25"])
    assert (rc, torch_loaded) == ("2", "False") and "pipeline.fps=25: pairint infer times frames" in err
    assert "set fps=... instead" in err


def write_tiny_video(video) -> None:
    writer = __import__("cv2").VideoWriter(str(video), __import__("cv2").VideoWriter_fourcc(*"MJPG"), 5, (64, 48))
    for _ in range(3):
        writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.release()


def test_yolo_weights_are_checked_with_the_other_files(tmp_path):
    video = tmp_path / "clip.avi"
    write_tiny_video(video)
    (rc, _), err = _cli_in_fresh_process(["infer", f"input={video}", "detector=yolo", "--check"])
    assert rc == "2" and "detector=yolo needs its ONNX weights: set detector.weights=" in err
    (rc, _), err = _cli_in_fresh_process(["infer", f"input={video}", "detector=yolo",
                                          f"detector.weights={tmp_path / 'yolov8n.onnx'}", "--check"])
    assert rc == "2" and "yolov8n.onnx: no such ONNX weights file" in err


@pytest.mark.parametrize("arg, said", [
    ("frames=0", "conf/bench.yaml: frames=0 must be an integer >= 1"),
    ("source=foo", "source='foo' must be one of ['auto', 'vtest', 'demo', 'synthetic']"),
    ("backbone_name=nosuch", "backbone_name=nosuch: unknown backbone; known: ["),
    ("flow_grid.backends=[nosuch]", "flow_grid.backends: unknown flow backend 'nosuch'; known: ['dis', 'farneback']"),
    ("detector=yolo", "detector=yolo needs its ONNX weights"),
    ("demo_root=/nonexistent/demo", "demo_root=/nonexistent/demo: no such folder of demo scenes"),
])
def test_bench_check_says_what_the_run_would_refuse_before_torch_loads(arg, said):
    # each passed `--check`; the run refused it, some only when its row came after the others' timings
    extra = ["source=demo"] if arg.startswith("demo_root") else []
    (rc, torch_loaded), err = _cli_in_fresh_process(["bench", "--check", arg, *extra])
    assert (rc, torch_loaded) == ("2", "False") and said in err


def test_bench_check_takes_one_case_name_as_the_run_does(capsys):
    assert main(["bench", "--check", "cases=flow"]) == 0  # it read "flow" as the cases f, l, o, w
    assert main(["bench", "--check", "cases=[nosuch]"]) == 2
    assert "unknown ['nosuch']" in capsys.readouterr().err
    # a setting only a row left out reads is not that run's concern
    for unread in ("detector=yolo", "backbone_name=nosuch", "flow_grid.backends=[nosuch]"):
        assert main(["bench", "--check", "cases=[tracker]", unread]) == 0, unread

def test_settings_without_equals_or_with_dashes_say_how_to_write_them(capsys):
    assert main(["infer", "input", "clip.mp4"]) == 2
    assert "'input': settings are given as key=value" in capsys.readouterr().err
    assert main(["infer", "input=clip.mp4", "--max_frames=3"]) == 2
    assert "--max_frames=3: settings are key=value without dashes (max_frames=3)" in capsys.readouterr().err


def test_an_out_that_is_a_file_and_a_missing_bench_checkpoint_are_said_before_any_work(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    for command in (["train", "stage1"], ["cv", "stage1"], ["train", "stage2"], ["bench"]):
        assert main([*command, "--check", f"out={tmp_path / 'afile'}"]) == 2
        assert "afile: is an existing file, not a folder" in capsys.readouterr().err
    assert main(["bench", "--check", f"stage1={tmp_path / 'nope.ckpt'}"]) == 2
    assert "nope.ckpt: no such file" in capsys.readouterr().err
    assert main(["train", "stage1", "-v", "--check", f"out={tmp_path / 'new'}"]) == 0  # -v after the command too


def test_an_oserror_from_a_command_is_one_line_and_shows_its_traceback_under_verbose(monkeypatch, capsys):
    import pairint.cli as cli

    def refuse(*_args, **_kwargs):
        raise ConnectionResetError(104, "Connection reset by peer")

    monkeypatch.setattr(cli, "run", refuse)
    assert main(["data", "stats"]) == 2
    err = capsys.readouterr().err
    assert "pairint data: error: Connection reset by peer" in err and "Traceback" not in err
    assert main(["-v", "data", "stats"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "in refuse" in err and err.rstrip().endswith("Connection reset by peer")


def test_a_frame_the_stream_dropped_says_so_in_its_record():
    import json

    from pairint.inference.pipeline import Pipeline
    from pairint.inference.results import FrameResult

    schema = json.loads((REPO / "pairint" / "inference" / "frames.schema.json").read_text())
    pipe = Pipeline.from_pretrained(invalid="skip", fps=10.0)
    boxes = np.array([[10.0, 10.0, 20.0, 50.0], [40.0, 10.0, 20.0, 50.0]])
    seen = pipe.step(np.zeros((120, 160, 3), np.uint8), boxes, [1, 2], time=0.2).to_record()
    dropped = pipe.step(np.zeros((120, 160, 3), np.uint8), boxes, [1, 2], time=0.1)  # time going backwards
    record = dropped.to_record()
    assert dropped.dropped and record["dropped"] is True and "dropped" not in seen
    validate(record, schema)
    validate(seen, schema)
    assert FrameResult.from_record(record).dropped and not FrameResult.from_record(seen).dropped
    with pytest.raises(AssertionError):
        validate({**seen, "dropped": False}, schema)  # only ever written as true


def test_check_says_what_would_only_fail_after_training(tmp_path, capsys):
    cases = ((["train", "stage1"], ["calibration.method=plat"], "calibration.method='plat': expected one of"),
             (["train", "stage1"], ["features.set=geom"], "features.set='geom': expected one of"),
             (["bench"], ["cases=[end_to_ed]"], "cases=['end_to_ed']: unknown ['end_to_ed']"),
             (["transfer", "stage1"], ["sources=[caviarr]"], "sources: unknown dataset ['caviarr']"),
             (["transfer", "stage1"], [f"roots.caviar={tmp_path / 'nope'}"], "nope: no such folder"))
    for command, overrides, said in cases:
        assert main([*command, "--check", *overrides]) == 2, overrides
        assert said in capsys.readouterr().err, overrides
    # the demo is generated on first use: its root need not exist yet
    assert main(["transfer", "stage1", "--check", f"roots.demo={tmp_path / 'new_demo'}", "sources=[demo]",
                 "targets=[demo]"]) == 0
    video = tmp_path / "clip.avi"
    write_tiny_video(video)
    (tmp_path / "b.txt").write_text("1,1,10,10,12,30,1\n")
    assert main(["infer", "--check", f"input={video}", f"boxes={tmp_path / 'b.txt'}",
                 f"odometry={tmp_path / 'odo.json'}"]) == 2
    assert "odo.json: no such odometry file" in capsys.readouterr().err


def test_a_track_id_beyond_int64_is_refused_not_wrapped_to_a_negative_one():
    from pairint.inference.pipeline import Pipeline

    pipe = Pipeline.from_pretrained()
    boxes = np.array([[10.0, 10.0, 20.0, 50.0], [40.0, 10.0, 20.0, 50.0]])
    with pytest.raises(ValueError, match="track id 9223372036854775813 does not fit a 64-bit signed integer"):
        pipe.step(np.zeros((120, 160, 3), np.uint8), boxes, np.array([1, 2**63 + 5], np.uint64), time=0.0)
    result = pipe.step(np.zeros((120, 160, 3), np.uint8), boxes, np.array([1, 2**62], np.uint64), time=0.1)
    assert result.track_ids.tolist() == [1, 2**62]



def test_the_short_summary_says_what_its_figures_average_and_names_each_line_once():
    from pairint.cli import short_summary

    causal = short_summary("evaluate", {"macro_f1": 0.9, "window_s": 0.5, "per_frame": {"macro_f1": np.float32(0.8)}},
                           None)
    assert "over the last 0.5 s, temporal.window_s; per frame: macro_f1 0.8)" in causal  # a numpy number counts
    centred = short_summary("evaluate", {"macro_f1": 0.9, "window_s": 1.0, "centered": True,
                                         "per_frame": {"macro_f1": 0.8}}, None)
    assert "over a centred 1 s window" in centred
    assert "per frame" not in short_summary("evaluate", {"macro_f1": 0.9, "window_s": 0.5, "per_frame": {"n": 3}}, None)
    fallback = short_summary("transfer", {"rows": 6, "command": "pairint transfer stage1"}, None)
    assert fallback.count("command:") == 1
