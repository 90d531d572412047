"""A wheel that runs without the source tree: build it, install it into a fresh venv, and run
``Pipeline.from_checkpoints`` and the installed ``pairint infer`` from a folder outside the checkout with
``PAIRINT_CONF`` unset, so the configs can only come from the package data inside the wheel.

The fresh venv gets pairint from the wheel only; its dependencies (torch, OpenCV, ...) come from the running
interpreter's site-packages through a ``.pth`` line (``.pth`` files inside that folder, such as the editable
install's finder, are not run for a folder added that way, so the checkout stays invisible).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from pairint.bench.cases import stage1_model, stage2_model
from pairint.data.schema import INTERACTION_TYPES

REPO = Path(__file__).resolve().parents[1]
N_FRAMES, FPS, SIZE = 6, 10.0, (192, 144)


def write_checkpoint(model, path: Path) -> Path:
    """As training saves it: weights, hyper-parameters and pairint's extras (kind, format, config, threshold)."""
    torch.save(model.checkpoint(), path)
    return path


def write_frames(folder: Path) -> tuple[Path, Path]:
    """A PNG frames folder of three persons walking right (two side by side) and their MOT track file."""
    frames = folder / "frames"
    frames.mkdir(parents=True)
    rows = []
    rng = np.random.default_rng(0)
    for k in range(N_FRAMES):
        img = rng.integers(60, 200, (SIZE[1], SIZE[0], 3), dtype=np.uint8)
        for tid, (x, y) in {1: (20, 40), 2: (45, 42), 3: (120, 30)}.items():
            bx, box_w, box_h = x + 3 * k, 18, 50
            img[y:y + box_h, bx:bx + box_w] //= 3
            rows.append(f"{k + 1},{tid},{bx},{y},{box_w},{box_h},1")
        cv2.imwrite(str(frames / f"frame{k:03d}.png"), img)
    mot = folder / "tracks.txt"
    mot.write_text("\n".join(rows) + "\n")
    return frames, mot


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    """A wheel built from a clean copy of the checkout, installed (no deps) into a fresh venv."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy: building in the checkout would leave build/ (stale modules and all) behind
    shutil.copytree(REPO / "pairint", src / "pairint", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    dist = tmp / "dist"
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(src)],
        tmp)
    wheel = next(dist.glob("pairint-*.whl"))
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=False)
    py = env_dir / "bin" / "python"
    run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", "-q", str(wheel)], tmp)
    site = Path(run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp).strip())
    deps = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (site / "_pairint_test_deps.pth").write_text("\n".join(deps) + "\n")
    return {"wheel": wheel, "python": py, "bin": env_dir / "bin", "site": site}


def clean_env() -> dict:
    """The environment minus whatever points at the checkout (PYTHONPATH, PAIRINT_CONF)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PAIRINT_CONF")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def run(cmd: list[str], cwd: Path) -> str:
    done = subprocess.run([str(c) for c in cmd], cwd=cwd, env=clean_env(), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, f"{cmd}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> tuple[Path, Path]:
    """Stage 1 and Stage 2 (flow motion, no backbone) of the shipped configs' architectures, untrained: the
    wheel's runtime is under test here, not the models."""
    tmp = tmp_path_factory.mktemp("ckpts")
    torch.manual_seed(0)
    s1, _ = stage1_model(OmegaConf.create({}))
    s2, _ = stage2_model(OmegaConf.create({"backbone_overrides": {}}))
    return write_checkpoint(s1, tmp / "stage1.ckpt"), write_checkpoint(s2, tmp / "stage2.ckpt")


def test_the_wheel_ships_every_config(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    shipped = sorted(str(p.relative_to(REPO)) for p in (REPO / "pairint" / "conf").rglob("*.yaml"))
    assert {"pairint/conf/infer.yaml", "pairint/conf/stage1.yaml", "pairint/conf/flow/dis.yaml"} <= set(shipped)
    assert [n for n in shipped if n not in names] == []
    assert "pairint/inference/pipeline.py" in names and not any(n.startswith(("tests/", "scripts/")) for n in names)


def test_installed_wheel_runs_the_pipeline_and_infer_outside_the_checkout(installed, checkpoints, tmp_path):
    s1, s2 = checkpoints
    work = tmp_path / "elsewhere"
    frames, mot = write_frames(work / "in")
    code = (
        "import json, sys, numpy as np, pairint, pairint.config as c\n"
        "from pairint.inference.pipeline import Pipeline\n"
        f"pipe = Pipeline.from_checkpoints({str(s1)!r}, {str(s2)!r}, threshold=0.0)\n"  # everyone together
        "img = np.full((144, 192, 3), 100, np.uint8)\n"
        "boxes = np.array([[20, 40, 18, 50], [45, 42, 18, 50], [120, 30, 18, 50]], float)\n"
        "for k in range(2):\n"
        "    r = pipe.step(img, boxes + [3 * k, 0, 0, 0], np.array([1, 2, 3]), time=k / 10)\n"
        "print(json.dumps({'file': pairint.__file__, 'conf': str(c.conf_dir()), 'path': sys.path,\n"
        "                  'pairs': [[p.together, p.type] for p in r.pairs], 'groups': [sorted(g.members) for g in r.groups]}))\n")
    out = json.loads(run([installed["python"], "-c", code], work).strip().splitlines()[-1])
    pkg = Path(out["file"]).resolve().parent
    assert pkg == (installed["site"] / "pairint").resolve()
    assert REPO not in pkg.parents and not any(str(REPO) == p for p in out["path"])
    assert Path(out["conf"]) == pkg / "conf"
    # Stage 1 put all three together; Stage 2 (flow needs the previous frame) typed every pair on the second
    assert [t for t, _ in out["pairs"]] == [True] * 3 and all(k in INTERACTION_TYPES for _, k in out["pairs"])
    assert out["groups"] == [[1, 2, 3]]

    result = work / "out"
    run([installed["bin"] / "pairint", "infer", f"input={frames}", f"boxes={mot}", f"stage1={s1}", f"stage2={s2}",
         f"out={result}", f"fps={FPS}", "pipeline.threshold=0.0", "progress=false"], work)
    records = [json.loads(line) for line in (result / "frames.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in records] == list(range(N_FRAMES))
    for r in records:
        assert sorted(p["id"] for p in r["persons"]) == [1, 2, 3] and len(r["pairs"]) == 3
        assert [sorted(g["members"]) for g in r["groups"]] == [[1, 2, 3]]
    assert all(p["type"] in INTERACTION_TYPES for r in records[1:] for p in r["pairs"])
    summary = json.loads((result / "summary.json").read_text())
    assert summary["frames"] == N_FRAMES and summary["persons"] == 3 and summary["fps_video"] == FPS
    assert summary["stage1_threshold"] == 0.0 and summary["groups_seen"] == 1
    assert (result / "annotated.mp4").stat().st_size > 0
