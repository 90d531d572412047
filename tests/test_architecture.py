"""The house rules, checked: layers point one way (import-linter contracts in pyproject.toml), the runtime
a robot imports loads neither training code nor MLflow / Optuna / Lightning / torchmetrics, and ruff's bug rules (pyproject.toml) find
nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_import_linter_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    if not lint.exists():
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    done = subprocess.run([str(lint), "--config", str(REPO / "pyproject.toml")], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert " 0 broken" in done.stdout


def test_ruff_bug_rules_find_nothing():
    ruff = Path(sys.executable).with_name("ruff")
    if not ruff.exists():
        pytest.skip("ruff is not installed (pip install -e '.[dev]')")
    done = subprocess.run([str(ruff), "check", "--no-cache", "--output-format", "concise", "pairint", "tests",
                           "scripts"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]


def test_runtime_import_loads_no_training_code():
    # Lightning and torchmetrics are training's: the runtime loads its models into plain nn.Modules
    code = ("import sys; import pairint.inference.pipeline, pairint.inference.infer; "
            "from pairint.inference.pipeline import Pipeline; Pipeline.from_pretrained(); "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('mlflow', 'optuna', 'lightning', "
            "'pytorch_lightning', 'torchmetrics') or m.startswith(('pairint.training', 'pairint.tasks', "
            "'pairint.models.stage1_module', 'pairint.models.stage2_module', 'pairint.models.base_module'))); "
            "print(','.join(bad))")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "", f"the runtime imported: {done.stdout.strip()}"
