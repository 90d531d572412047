from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = (REPO / ".." / "shared" / "data").resolve()


@pytest.fixture
def shared_data() -> Path:
    """../shared/data (real CAVIAR / PETS 2009 files); tests using it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (see README: Datasets)")
    return SHARED_DATA


@pytest.fixture(autouse=True)
def _isolated_cwd(tmp_path, monkeypatch):
    """Every test runs in its own folder: caches, runs and mlruns never touch the checkout."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PAIRINT_CONF", str(REPO / "pairint" / "conf"))
    yield


TINY_DEMO = [
    "data.generator.n_scenes=3", "data.generator.frames_per_scene=10", "data.generator.width=192",
    "data.generator.height=144", "data.splits.train=[demo_000]", "data.splits.val=[demo_001]",
    "data.splits.test=[demo_002]",
]


@pytest.fixture(scope="session")
def tiny_demo(tmp_path_factory) -> list[str]:
    """Overrides that point data=demo at a tiny generated demo set (3 scenes x 10 frames), made once."""
    from pairint.config import load_config
    from pairint.data.synthetic import ensure_demo_scenes

    root = tmp_path_factory.mktemp("demo") / "demo"
    overrides = [f"data.root={root}", *TINY_DEMO]
    import os

    os.environ["PAIRINT_CONF"] = str(REPO / "pairint" / "conf")
    ensure_demo_scenes(load_config("stage1", overrides).data)
    return overrides


def fast_training(tmp: Path) -> list[str]:
    """Overrides for a seconds-long training run writing under ``tmp``."""
    return [f"out={tmp / 'run'}", f"cache.dir={tmp / 'cache'}", "trainer.max_epochs=2",
            f"mlflow.tracking_uri=sqlite:///{tmp / 'mlruns' / 'mlflow.db'}", f"mlflow.artifact_location={tmp / 'mlruns' / 'artifacts'}"]
