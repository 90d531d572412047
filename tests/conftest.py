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
    monkeypatch.setenv("PAIRINT_CONF", str(REPO / "conf"))
    yield
