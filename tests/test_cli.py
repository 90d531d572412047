"""The command line as a user meets it: help, dataset statistics, clear errors."""

import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pairint.cli import COMMANDS, main
from tests.conftest import REPO

PAIRINT = str(Path(sys.executable).with_name("pairint"))


def test_help_lists_every_command():
    out = subprocess.run([PAIRINT, "--help"], capture_output=True, text=True, check=True).stdout
    for name in COMMANDS:
        assert name in out


def test_data_stats_on_demo(tiny_demo, capsys):
    assert main(["data", "stats", *tiny_demo]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:3] == ["split", "scenes", "frames"]
    assert {line.split()[0] for line in out.splitlines()[1:]} == {"train", "val", "test"}


@pytest.mark.shared_data
def test_data_stats_on_real_data(shared_data, capsys):
    assert main(["data", "stats", "data=caviar", f"data.root={shared_data / 'caviar'}"]) == 0
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()[1:]}
    assert set(rows) == {"train", "val"} and int(rows["train"][1]) + int(rows["val"][1]) == 20
    assert main(["data", "stats", "data=pets2009", f"data.root={shared_data / 'pets2009'}"]) == 0
    row = capsys.readouterr().out.splitlines()[1].split()
    assert row[:3] == ["all", "1", "795"] and row[4] == "4650"


def test_missing_root_is_a_clear_error(capsys, tmp_path):
    assert main(["data", "stats", "data=caviar", f"data.root={tmp_path / 'nowhere'}"]) == 2
    err = capsys.readouterr().err
    assert "nowhere" in err and "does not exist" in err


def test_a_command_without_its_stage_asks_which_one(capsys):
    # argparse alone would say "required: target, key=value", calling the optional settings required too
    assert main(["train", "data=caviar"]) == 2
    assert "pairint train: error: which one? pairint train stage1|stage2 [key=value ...]" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a word that is not a stage keeps argparse's own answer
        main(["train", "stage3"])
    assert "invalid choice: 'stage3'" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_train_gives_backbone_settings_to_stage2_alone_and_cv_sweep_keep_the_backbone():
    def commands(*argv):
        # --no-print-directory: under `make test` this make is a sub-make, whose "Entering directory" lines name
        # the checkout (a clone is called pairint)
        run = subprocess.run(["make", "--no-print-directory", "-n", *argv], cwd=REPO, capture_output=True,
                             text=True, check=True)
        return [line for line in run.stdout.splitlines() if line.startswith(".venv/bin/")]

    check, stage1, stage2 = commands("train", "BACKBONE=mobilenetv3", "ARGS=backbone.weights=/w.pt seed=3")
    assert "backbone.weights=/w.pt" in check and "backbone.weights=/w.pt" in stage2  # Stage 1 would refuse it
    assert " stage1 " in stage1 and "backbone" not in stage1 and stage1.endswith("seed=3")
    (cv,) = commands("cv", "BACKBONE=mobilenetv3")
    assert "backbone=mobilenetv3" in cv and "out=runs/demo/cv-mobilenetv3" in cv
    (fixed,) = commands("sweep", "STAGE=2", "BACKBONE=mobilenetv3")  # the space's backbone fixed, not set beside it
    assert "sweep stage2" in fixed and "'sweep.params.backbone.choices=[mobilenetv3]'" in fixed
    (sweep,) = commands("sweep", "STAGE=2")  # the default space searches the backbone: none fixed on top
    assert "backbone" not in sweep
    for line in (*commands("cv"), sweep, fixed, stage1):  # the commands themselves pass their checks
        assert main([*shlex.split(line)[1:], "--check"]) == 0, line
    (sweep,) = commands("sweep", "ARGS=backbone.pretrained=false")
    assert "sweep stage1" in sweep and "backbone" not in sweep
    # ARGS=--check checks each command: Stage 2's names no Stage 1 checkpoint, which the Stage 1 check trains not
    for target in ("train", "pretrained"):
        lines = commands(target, "ARGS=--check")
        assert lines and all("--check" in line for line in lines if "pairint.tasks.pretrained" not in line), target
        assert all(line.count("--check") == 1 for line in lines), lines  # once each, no separate pre-check
        assert not any("stage1_checkpoint=" in line or "pairint.tasks.pretrained" in line for line in lines), target
        for line in lines if target == "train" else ():  # (pretrained's mix reads ../shared/data, maybe absent)
            assert main(shlex.split(line)[1:]) == 0, line


def test_make_infer_takes_the_shipped_models_and_names_a_missing_checkpoint():
    def make(*argv):
        return subprocess.run(["make", "-s", "infer", *argv], cwd=REPO, capture_output=True, text=True)

    (line,) = [l for l in subprocess.run(["make", "--no-print-directory", "-n", "infer", "STAGE1=pretrained",
                                          "STAGE2=pretrained"], cwd=REPO, capture_output=True, text=True,
                                         check=True).stdout.splitlines()
               if l.startswith(".venv/bin/pairint infer")]
    assert "stage1=pretrained stage2=pretrained" in line
    missing = make("STAGE1=pretrained", "STAGE2=/no/stage2.ckpt")
    assert missing.returncode != 0 and "make infer: /no/stage2.ckpt does not exist" in missing.stdout + missing.stderr
