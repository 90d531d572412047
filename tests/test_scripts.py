"""scripts/: analysis helpers the README quotes."""

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _obj(oid: str, movement: str, xc: float = 50.0) -> str:
    return (f'<object id="{oid}"><box h="40" w="20" xc="{xc}" yc="50"/><hypothesislist><hypothesis>'
            f"<movement>{movement}</movement></hypothesis></hypothesislist></object>")


def _frame(n: int, movements: dict, situation: str, xc: dict | None = None) -> str:
    objs = "".join(_obj(k, v, (xc or {}).get(k, 50.0)) for k, v in movements.items())
    return (f'<frame number="{n}"><objectlist>{objs}</objectlist><grouplist><group id="0"><members>'
            f"{','.join(movements)}</members><hypothesislist><hypothesis><situation>{situation}</situation>"
            "</hypothesis></hypothesislist></group></grouplist></frame>")


def test_caviar_label_ceiling_scores_the_movement_rule(tmp_path):
    frames = [
        _frame(0, {"1": "walking", "2": "walking"}, "moving"),       # rule right: walking
        _frame(1, {"1": "walking", "2": "inactive"}, "moving"),      # rule wrong: says standing
        _frame(2, {"1": "inactive", "2": "active"}, "interacting"),  # rule right: standing
        _frame(3, {"1": "running", "2": "walking"}, "interacting"),  # rule wrong: says walking
        _frame(4, {"1": "walking", "2": "walking"}, "fighting"),     # untyped: not scored
    ]
    (tmp_path / "clip.xml").write_text("<dataset>" + "".join(frames) + "</dataset>")
    r = _script("caviar_label_ceiling").ceiling(tmp_path)
    assert (r["group_frames"], r["walking"], r["standing"]) == (4, 2, 2)
    assert r["accuracy"] == pytest.approx(0.5) and r["macro_f1"] == pytest.approx(0.5)
    with pytest.raises(FileNotFoundError, match="no CVML"):
        _script("caviar_label_ceiling").ceiling(tmp_path / "empty")
    (tmp_path / "broken.xml").write_text("<dataset><frame number='0'>")
    with pytest.raises(ValueError, match="broken.xml: not a readable CVML file"):
        _script("caviar_label_ceiling").ceiling(tmp_path)


@pytest.mark.shared_data
def test_caviar_annotations_cap_walking_vs_standing(shared_data):
    r = _script("caviar_label_ceiling").ceiling(shared_data / "caviar")
    assert r["files"] == 20 and r["group_frames"] == 2198
    assert 0.85 < r["macro_f1"] < 0.95  # the annotators' own person labels disagree with the group labels


def test_box_speed_rule_finds_the_threshold_between_walkers_and_standers(tmp_path):
    # 25 fps: persons 1 and 2 walk at 1 box height (40 px) per second for 2 s, then stand for 2 s
    frames = []
    for n in range(100):
        walking = n < 50
        x = 100 + 1.6 * min(n, 50)
        frames.append(_frame(n, {"1": "walking", "2": "walking"}, "moving" if walking else "interacting",
                             xc={"1": x, "2": x + 30}))
    (tmp_path / "clip.xml").write_text("<dataset>" + "".join(frames) + "</dataset>")
    mod = _script("caviar_label_ceiling")
    r = mod.speed_rule(tmp_path, window_s=0.5)
    assert (r["walking"], r["standing"]) == (50, 50)
    # causal: no valid velocity in the first 0.2 s (min_span_s, frames 0-4), and the first frame after the
    # stop still sees the walk; every other frame is right
    assert r["accuracy"] == pytest.approx(0.94) and 0.1 < r["threshold_h_per_s"] <= 1.0
    centred = mod.speed_rule(tmp_path, window_s=0.5, lag_s=0.25)  # sees 0.25 s ahead: both kinds fixed
    assert centred["accuracy"] == pytest.approx(1.0)


@pytest.mark.shared_data
def test_box_speed_rule_on_caviar_stays_below_the_annotators(shared_data):
    mod = _script("caviar_label_ceiling")
    causal = mod.speed_rule(shared_data / "caviar", window_s=1.0)
    assert causal["group_frames"] == 2198
    # the README's figures: tuned on the clips it scores, and still below the person-label rule (0.926)
    assert causal["threshold_h_per_s"] == pytest.approx(0.21)
    assert causal["macro_f1"] == pytest.approx(0.867, abs=0.005)
    assert causal["macro_f1"] < mod.ceiling(shared_data / "caviar")["macro_f1"]


def test_ground_plane_check_passes_the_street_camera_and_fails_the_ceiling_camera(shared_data, tmp_path, capsys):
    mod = _script("ground_plane_check")
    mod.main([f"caviar={shared_data / 'caviar'}", f"pets2009={shared_data / 'pets2009'}",
              f"demo={tmp_path / 'absent'}"])
    out, err = capsys.readouterr()
    rows = [line.strip("|").split("|") for line in out.splitlines()[2:]]
    reliable = {(r[0].strip(), r[1].strip()): r[5].strip() == "True" for r in rows}
    assert reliable[("pets2009", "PETS2009-S2L1")]
    caviar = [ok for (name, _), ok in reliable.items() if name == "caviar"]
    assert len(caviar) == 20 and not any(caviar)  # boxes wider than tall: people seen from above
    assert "demo" in err and "skipped" in err


def test_demo_walking_by_heading_scores_cross_validation_predictions(tmp_path):
    """Walkers heading at the camera (radial) and across it (lateral) told apart from the truth sidecar, and the
    out-of-fold predictions of `pairint cv stage2` scored per seed and averaged."""
    import json

    import numpy as np

    mod = _script("demo_walking_by_heading")
    frames = {}
    for k in range(10):  # camera at the origin; pair 1-2 walks straight at it, 3-4 across, 5-6 stands
        persons = {"1": {"heading_deg": 180.0, "foot_xz": [0.0, 10.0 - 0.1 * k]},
                   "2": {"heading_deg": 185.0, "foot_xz": [0.5, 10.0 - 0.1 * k]},
                   "3": {"heading_deg": 90.0, "foot_xz": [0.1 * k, 8.0]},
                   "4": {"heading_deg": 95.0, "foot_xz": [0.1 * k, 8.5]}}
        frames[f"{k:06d}"] = {"camera": {"x": 0.0, "z": 0.0}, "persons": persons}
    (tmp_path / "truth").mkdir()
    (tmp_path / "truth" / "s.json").write_text(json.dumps(
        {"base_fps": 10.0, "camera": {"profile": "fixed_mid"}, "frames": frames}))
    t = np.arange(10) / 10.0
    time, ta, tb, kind = np.tile(t, 3), np.repeat([1, 3, 5], 10), np.repeat([2, 4, 6], 10), np.repeat([0, 0, 1], 10)
    first = np.zeros((30, 3))
    first[np.arange(30), np.where(kind == 0, 0, 1)] = 1.0  # every pair typed right ...
    first[4:10] = [0.0, 1.0, 0.0]  # ... but the radial walkers called standing in 6 of their 10 frames
    second = np.zeros((30, 3))
    second[np.arange(30), np.where(kind == 0, 0, 1)] = 1.0  # a seed that gets them all
    np.savez(tmp_path / "out_of_fold.npz", scene=np.array(["s"] * 30), time=time, track_a=ta, track_b=tb,
             type=kind, seeds=np.array([1, 2]), probabilities=np.stack([first, second]))
    rows, probs, seeds = mod.out_of_fold_rows(str(tmp_path / "out_of_fold.npz"))
    radial, lateral = mod.heading_classes(rows, str(tmp_path))
    assert radial.tolist() == [True] * 10 + [False] * 20 and lateral.tolist() == [False] * 10 + [True] * 10 + [False] * 10
    r = mod.main([str(tmp_path / "out_of_fold.npz"), "data=demo", f"data.root={tmp_path}", "temporal.window_s=0"])
    assert r["seed1"]["causal"]["radial"] == {"n_walking_pairs": 10, "walking_recall": 0.4, "walking_f1": round(0.8 / 1.4, 4)}
    assert r["seed2"]["causal"]["radial"]["walking_f1"] == 1.0 and r["seed1"]["causal"]["lateral"]["walking_recall"] == 1.0
    assert r["mean"]["causal"]["radial"]["walking_f1"] == round((round(0.8 / 1.4, 4) + 1.0) / 2, 4)
    assert r["seed1"]["causal"]["radial_by_profile"]["fixed_mid"]["walking_recall"] == 0.4


def test_demo_standing_speed_splits_people_by_camera_and_motion(tiny_demo):
    """Every tiny-demo scene's camera gets a profile/motion key; standing people read slower than moving ones
    under every camera that has both."""
    result = _script("demo_standing_speed").main(tiny_demo)
    assert result and all(len(key.split("/")) == 2 for key in result)
    assert any(key.endswith("/still") for key in result)
    both = [g for g in result.values() if g["standing"]["n"] and g["moving"]["n"]]
    assert both and all(g["standing"]["median"] < g["moving"]["median"] for g in both)


def _frames_record(frame: int, pairs: list) -> str:
    import json

    return json.dumps({"frame": frame, "pairs": [{"ids": list(ids), "together": together, "type": kind}
                                                 for ids, together, kind in pairs]})


def test_pets_groups_counts_the_pairs_called_together_against_the_hand_labels(tmp_path):
    """Three frames, one per labelled phase: 11-12 walking together (called, typed right), 9-15 standing
    together (called, typed sitting; then missed), a passer-by pair called together (a false positive), 3-4
    the doubtful pair (apart by default, together with ``lenient``)."""
    frames = tmp_path / "frames.jsonl"
    frames.write_text("\n".join([
        _frames_record(100, [((12, 11), True, "walking"), ((9, 15), True, "sitting"), ((12, 13), True, "walking")]),
        _frames_record(120, [((11, 12), True, "walking"), ((9, 15), False, None), ((1, 2), False, None)]),
        _frames_record(550, [((3, 4), True, "walking"), ((1, 2), False, None)]),
    ]) + "\n")
    pets = _script("pets_groups")
    strict = pets.score(frames)
    assert (strict["true_positives"], strict["false_positives"], strict["false_negatives"]) == (3, 2, 1)
    assert strict["typed"] == 3 and strict["type_accuracy"] == pytest.approx(2 / 3)
    assert strict["called"] == {"11-12": 2, "9-15": 1, "12-13": 1, "3-4": 1}
    lenient = pets.score(frames, lenient=True)
    assert (lenient["true_positives"], lenient["false_positives"]) == (4, 1)
    # a frame outside a pair's labelled span is apart: 9-15 after 15 has gone, 11-12 before they meet
    late = tmp_path / "late.jsonl"
    late.write_text(_frames_record(400, [((9, 15), True, "walking"), ((11, 12), True, "walking")]) + "\n")
    assert pets.score(late)["false_positives"] == 2


def test_pets_groups_names_the_line_of_a_record_it_cannot_read(tmp_path):
    frames = tmp_path / "frames.jsonl"
    frames.write_text(_frames_record(1, []) + "\n" + '{"frame": 2}\n')
    done = _run_script("pets_groups.py", str(frames))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().startswith(f"pets_groups.py: error: {frames}:2: not a frames.jsonl record")
    frames.write_bytes(b"\xff\xfe\x00binary")
    done = _run_script("pets_groups.py", str(frames))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip() == f"pets_groups.py: error: {frames}: not UTF-8 text (invalid start byte at byte 0)"


def _run_script(name: str, *args: str, cwd: Path | None = None):
    import subprocess
    import sys

    return subprocess.run([sys.executable, str(REPO / "scripts" / name), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=60, env={"PYTHONPATH": str(REPO), "PATH": ""})


@pytest.mark.parametrize("script", sorted(p.name for p in (REPO / "scripts").glob("*.py")))
def test_every_script_answers_help_with_its_usage_and_starts_no_work(script, tmp_path):
    """``--help`` prints how to call the script and exits 0 at once: no scene generated, no data read, no
    traceback (a script taking its first argument as a path or a dataset name would do one of those)."""
    done = _run_script(script, "--help", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "usage" in done.stdout.lower() and "Traceback" not in done.stderr
    assert not list(tmp_path.iterdir())  # nothing written where it ran


@pytest.mark.parametrize("script, args, said", [
    ("eth_ucy_groups.py", ["--root", "{tmp}/none"], "eth_ucy_groups.py: error: eth_ucy: scene folder {tmp}/none"),
    ("cv_refit_calibration.py", ["{tmp}/none"], "cv_refit_calibration.py: error: checkpoint={tmp}/none/best.ckpt: no such file"),
])
def test_a_script_given_a_bad_input_says_it_in_one_line(script, args, said, tmp_path):
    done = _run_script(script, *(a.format(tmp=tmp_path) for a in args))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(said.format(tmp=tmp_path))


def test_demo_walking_by_heading_without_arguments_says_what_it_needs():
    done = _run_script("demo_walking_by_heading.py")
    assert done.returncode != 0 and "Traceback" not in done.stderr
    assert "a checkpoint and a split" in done.stderr
