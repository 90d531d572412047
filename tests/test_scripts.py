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


def _obj(oid: str, movement: str) -> str:
    return (f'<object id="{oid}"><box h="40" w="20" xc="50" yc="50"/><hypothesislist><hypothesis>'
            f"<movement>{movement}</movement></hypothesis></hypothesislist></object>")


def _frame(n: int, movements: dict, situation: str) -> str:
    objs = "".join(_obj(k, v) for k, v in movements.items())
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
