"""scripts/eth_ucy_groups.py end to end on small synthetic ETH/UCY-format scenes written here."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("eth_ucy_groups", REPO / "scripts" / "eth_ucy_groups.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["eth_ucy_groups"] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def write_scene(folder: Path, rng, n_frames=40):
    """Pairs walking side by side (0.6-0.9 m apart, one velocity) and singles crossing at random."""
    folder.mkdir(parents=True)
    rows, groups, pid = [], [], 0
    for _ in range(4):  # pairs
        start = rng.uniform(0, 20, 2)
        vel = rng.normal(0, 1, 2)
        vel *= 1.2 / np.linalg.norm(vel)
        side = np.array([-vel[1], vel[0]]) / 1.2 * rng.uniform(0.6, 0.9)
        groups.append([pid + 1, pid + 2])
        for member, offset in ((pid + 1, 0.0), (pid + 2, 1.0)):
            for k in range(n_frames):
                p = start + offset * side + vel * 0.4 * k
                rows.append((10 * k, member, p[0], p[1], vel[0], vel[1]))
        pid += 2
    for _ in range(5):  # singles
        pid += 1
        start, vel = rng.uniform(0, 20, 2), rng.normal(0, 1.0, 2)
        for k in range(n_frames):
            p = start + vel * 0.4 * k
            rows.append((10 * k, pid, p[0], p[1], vel[0], vel[1]))
    rows.sort()
    (folder / "obsmat.txt").write_text(
        "".join(f"{f:.7e} {i:.7e} {x:.7e} 0 {y:.7e} {vx:.7e} 0 {vy:.7e}\n" for f, i, x, y, vx, vy in rows))
    (folder / "groups.txt").write_text("".join(" ".join(map(str, g)) + "\n" for g in groups))


@pytest.mark.slow
def test_script_reports_both_methods_for_every_scene(tmp_path, capsys):
    mod = _script()
    rng = np.random.default_rng(0)
    for name in mod.SCENES:
        write_scene(tmp_path / "eth_ucy" / name, rng)
    out = tmp_path / "res.json"
    assert mod.main(["--root", str(tmp_path / "eth_ucy"), "--json", str(out)]) == 0
    res = json.loads(out.read_text())["leave_one_scene_out"]
    assert set(res) == set(mod.SCENES)
    for name in mod.SCENES:
        for method in ("dv_rule", "learned"):
            assert 0.0 <= res[name][method]["f1@1"] <= res[name][method]["f1@2/3"] <= 1.0
        # side-by-side walkers with one velocity are easy: both methods find them
        assert res[name]["dv_rule"]["f1@2/3"] > 0.8
        assert res[name]["learned"]["f1@2/3"] > 0.8
    assert "leave-one-scene-out" in capsys.readouterr().out
