"""How far CAVIAR's own annotations agree with themselves on walking vs standing together.

CAVIAR labels each group with a situation (``moving`` = walking together, ``interacting`` = standing
together) and, separately, each person with a movement (walking, running, active, inactive). This scores
the rule "a group walks together iff every member walks or runs" against the group labels, frame by frame:
the rule sees what the annotators themselves said each person was doing, so a model that observes only
boxes should not be expected to beat it by much.

    python scripts/caviar_label_ceiling.py ../shared/data/caviar
"""

from __future__ import annotations

import sys
from pathlib import Path
from xml.etree.ElementTree import ParseError

import defusedxml.ElementTree as SafeET
import torch
from torchmetrics.functional.classification import multiclass_f1_score

WALKING = {"walking", "running"}


def group_types() -> dict[str, int]:
    """CAVIAR group situation -> 0 (walking together) or 1 (standing together), as conf/data/caviar.yaml maps
    them (``moving``, ``interacting``)."""
    from pairint.config import load_config

    index = {"walking": 0, "standing": 1}
    mapped = load_config("dataset", ["data=caviar"]).data.situation_types
    return {str(k).strip().lower(): index[v] for k, v in mapped.items() if v in index}


def labels_and_rule(path: Path, types: dict[str, int]) -> tuple[list[int], list[int]]:
    """(group type, rule's type) for every typed group of every frame of one CVML file."""
    truth, rule = [], []
    try:
        root = SafeET.parse(path).getroot()
    except ParseError as exc:
        raise ValueError(f"{path}: not a readable CVML file ({exc})") from exc
    for frame in root.iter("frame"):
        movement = {o.get("id"): (o.findtext(".//movement") or "").strip().lower() for o in frame.iter("object")}
        for group in frame.iter("group"):
            kind = types.get((group.findtext(".//situation") or "").strip().lower())
            if kind is None:
                continue
            members = [m.strip() for m in (group.findtext("members") or "").split(",") if m.strip()]
            truth.append(kind)
            rule.append(0 if members and all(movement.get(m) in WALKING for m in members) else 1)
    return truth, rule


def ceiling(root: Path) -> dict:
    files = sorted(Path(root).glob("*.xml"))
    if not files:
        raise FileNotFoundError(f"{root}: no CVML .xml files")
    truth, rule = [], []
    types = group_types()
    for f in files:
        t, r = labels_and_rule(f, types)
        truth += t
        rule += r
    y, p = torch.tensor(truth), torch.tensor(rule)
    return {"files": len(files), "group_frames": len(truth), "walking": int((y == 0).sum()),
            "standing": int((y == 1).sum()), "accuracy": float((y == p).float().mean()) if len(y) else 0.0,
            "macro_f1": float(multiclass_f1_score(p, y, 2, average="macro")) if len(y) else 0.0}


if __name__ == "__main__":
    print(ceiling(Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/caviar")))
