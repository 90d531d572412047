"""How far CAVIAR's own annotations agree with themselves on walking vs standing together, and how far a
plain box-speed rule gets.

CAVIAR labels each group with a situation (``moving`` = walking together, ``interacting`` = standing
together) and, separately, each person with a movement (walking, running, active, inactive).

- ``ceiling`` scores the rule "a group walks together iff every member walks or runs" against the group
  labels, frame by frame: the rule sees what the annotators themselves said each person was doing, so a
  model that observes only boxes should not be expected to beat it by much.
- ``speed_rule`` replaces the annotators' person labels by box tracks: a person walks iff their box-centre
  speed (pairint's :class:`~pairint.features.motion.TrackHistory`, least squares over the last
  ``window_s``, in box heights per second) exceeds one threshold, chosen on the very clips it is scored on
  (an optimistic bound). ``lag_s > 0`` takes each speed ``lag_s`` later (the nearest frame), so the window
  sees the future, which a robot cannot; ``lag_s = window_s / 2`` centres it on the labelled frame. A member
  no longer in view ``lag_s`` later keeps the causal speed of the labelled frame.

    python scripts/caviar_label_ceiling.py ../shared/data/caviar
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path
from xml.etree.ElementTree import ParseError

USAGE = "usage: python scripts/caviar_label_ceiling.py [CAVIAR_DIR]  (default ../shared/data/caviar)"

# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(f"{USAGE}\n\n{__doc__}")
    sys.exit(0)

import defusedxml.ElementTree as SafeET
import numpy as np
import torch
from torchmetrics.functional.classification import multiclass_f1_score

WALKING = {"walking", "running"}


def caviar_config():
    from pairint.config import load_config

    return load_config("stage2", ["data=caviar", "features=motion"])


def group_types(cfg=None) -> dict[str, int]:
    """CAVIAR group situation -> 0 (walking together) or 1 (standing together), as conf/data/caviar.yaml maps
    them (``moving``, ``interacting``)."""
    index = {"walking": 0, "standing": 1}
    mapped = (cfg or caviar_config()).data.situation_types
    return {str(k).strip().lower(): index[v] for k, v in mapped.items() if v in index}


def typed_frames(path: Path, types: dict[str, int]) -> Iterator[tuple[int, dict, list]]:
    """(frame number, {object id: (movement, (x, y, w, h))}, [(member ids, group type)]) per CVML frame;
    groups whose situation has no type are left out."""
    try:
        root = SafeET.parse(path).getroot()
    except ParseError as exc:
        raise ValueError(f"{path}: not a readable CVML file ({exc})") from exc
    for frame in root.iter("frame"):
        objects = {}
        for o in frame.iter("object"):
            b = o.find("box")
            if b is None or any(b.get(k) is None for k in ("xc", "yc", "w", "h")):
                raise ValueError(f"{path}: frame {frame.get('number')}, object {o.get('id')}: no <box xc yc w h>")
            w, h = float(b.get("w")), float(b.get("h"))
            box = (float(b.get("xc")) - w / 2, float(b.get("yc")) - h / 2, w, h)
            objects[o.get("id")] = ((o.findtext(".//movement") or "").strip().lower(), box)
        groups = []
        for group in frame.iter("group"):
            kind = types.get((group.findtext(".//situation") or "").strip().lower())
            if kind is not None:
                groups.append(([m.strip() for m in (group.findtext("members") or "").split(",") if m.strip()], kind))
        yield int(frame.get("number")), objects, groups


def _files(root: Path) -> list[Path]:
    files = sorted(Path(root).glob("*.xml"))
    if not files:
        raise FileNotFoundError(f"{root}: no CVML .xml files")
    return files


def _scores(truth, pred) -> dict:
    y, p = torch.tensor(truth), torch.tensor(pred)
    return {"group_frames": len(truth), "walking": int((y == 0).sum()), "standing": int((y == 1).sum()),
            "accuracy": float((y == p).float().mean()) if len(y) else 0.0,
            "macro_f1": float(multiclass_f1_score(p, y, 2, average="macro")) if len(y) else 0.0}


def ceiling(root: Path) -> dict:
    files = _files(root)
    truth, rule = [], []
    types = group_types()
    for f in files:
        for _, objects, groups in typed_frames(f, types):
            for members, kind in groups:
                truth.append(kind)
                walks = members and all(objects.get(m, ("",))[0] in WALKING for m in members)
                rule.append(0 if walks else 1)
    return {"files": len(files), **_scores(truth, rule)}


def slowest_member_speeds(path: Path, cfg, lag_s: float) -> tuple[list[int], list[float]]:
    """(group type, slowest member's box speed in box heights/s) for every typed group-frame of one file;
    a member without a valid speed counts as 0."""
    from pairint.features.motion import TrackHistory

    fps = float(cfg.data.fps)
    history = TrackHistory.from_config(cfg.features)
    speed, labels = {}, []
    for n, objects, groups in typed_frames(path, group_types(cfg)):
        ids = list(objects)
        track_ids = [int(i) for i in ids]
        history.update(n / fps, track_ids, np.array([b for _, b in objects.values()]).reshape(-1, 4))
        vel, valid = history.velocities(track_ids)
        speed.update({(n, i): float(np.hypot(*v)) if ok else 0.0 for i, v, ok in zip(ids, vel, valid)})
        labels += [(n, members, kind) for members, kind in groups]
    lag = int(lag_s * fps + 0.5)  # the nearest frame (round() would take 12 for 12.5)
    truth, slowest = [], []
    for n, members, kind in labels:
        truth.append(kind)
        slowest.append(min((speed.get((n + lag, m), speed.get((n, m), 0.0)) for m in members), default=0.0))
    return truth, slowest


def speed_rule(root: Path, window_s: float | None = None, lag_s: float = 0.0) -> dict:
    """Best macro F1 over thresholds of "walking together iff the slowest member is faster than T"."""
    cfg = caviar_config()
    if window_s is not None:
        cfg.features.track.window_s = float(window_s)
    truth, slowest = [], []
    for f in _files(root):
        t, s = slowest_member_speeds(f, cfg, lag_s)
        truth += t
        slowest += s
    best = None
    for threshold in np.round(np.arange(0.02, 1.5, 0.01), 2):
        r = _scores(truth, [0 if s > threshold else 1 for s in slowest])
        if best is None or r["macro_f1"] > best["macro_f1"]:
            best = {"threshold_h_per_s": float(threshold), **r}
    return {"window_s": float(cfg.features.track.window_s), "lag_s": lag_s, **best}


if __name__ == "__main__":
    if any(a in ("-h", "--help") for a in sys.argv[1:]):
        print(f"{USAGE}\n\n{__doc__}")
        sys.exit(0)
    data = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/caviar")
    try:
        _files(data)
    except FileNotFoundError as exc:
        sys.exit(f"caviar_label_ceiling: {exc}")
    print("annotators' person labels:", ceiling(data))
    for window, lag in ((1.0, 0.0), (2.0, 0.0), (1.0, 0.5), (2.0, 1.0)):
        print(f"box-speed rule, window {window} s, lag {lag} s:", speed_rule(data, window, lag))
