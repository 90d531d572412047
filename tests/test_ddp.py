"""Training runs unchanged under Lightning's DDP strategy: 2 CPU processes, weighted sampling included."""

import json
import subprocess
import sys
from pathlib import Path

from tests.conftest import fast_training


def test_stage1_ddp_two_cpu_processes(tiny_demo, tmp_path):
    pairint = Path(sys.executable).with_name("pairint")
    cmd = [str(pairint), "train", "stage1", *tiny_demo, *fast_training(tmp_path), "trainer.strategy=ddp",
           "trainer.devices=2", "trainer.accelerator=cpu", "sampler.weighted=true"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert 0 <= m["membership_accuracy"] <= 1 and (tmp_path / "run" / "best.ckpt").is_file()
    assert m["world_size"] == 2
