"""Stage 2 on demo walkers by heading: are walkers heading toward or away from the camera typed walking?

``python scripts/demo_walking_by_heading.py CHECKPOINT SPLIT [key=value ...]`` (e.g. ``runs/demo/stage2/best.ckpt
test``) scores a Stage 2 checkpoint on the demo split, features computed as at training time;
``python scripts/demo_walking_by_heading.py CV_OUT/out_of_fold.npz [key=value ...]`` scores the pooled
out-of-fold predictions of ``pairint cv stage2 data=demo`` instead (each seed, and the seeds' mean), with the
cross-validation's causal window (``temporal.window_s`` among the overrides, else Stage 2's default; add
``temporal.window_s=0`` for per-frame scores). Either splits the
walking pairs by heading from the generator's truth sidecar (truth/<scene>.json: per frame and person
``heading_deg`` (forward = (sin h, cos h) in ground X, Z) and ``foot_xz``, and the camera's ``x``, ``z``):

- radial: both walkers head within 30 degrees of their line of sight from the camera (toward or away);
- lateral: both within 30 degrees of perpendicular to it (crossing the view);
- all_walking: every walking pair.

For each: the number of walking pair-frames, walking recall, and walking F1 over those pairs plus every
non-walking typed pair (so a non-walker called walking counts against precision). Per frame (the model's
causal window) and with a centred 1 s window; the causal radial scores also per camera profile (each over its
own scenes). Prints JSON.
"""
import json
import math
import sys
from pathlib import Path
from typing import NamedTuple

USAGE = ("usage: python scripts/demo_walking_by_heading.py CHECKPOINT SPLIT [key=value ...]\n"
         "       python scripts/demo_walking_by_heading.py CV_OUT/out_of_fold.npz [key=value ...]")

# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(f"{USAGE}\n\n{__doc__}")
    sys.exit(0)

import numpy as np
from omegaconf import OmegaConf
from sklearn.metrics import f1_score, recall_score

from pairint.cli import script_errors
from pairint.config import load_config
from pairint.features.tables import stage2_table
from pairint.models.checkpoints import load_stage2
from pairint.tasks.stage2 import (
    smoothed_type_probabilities,
    stage2_probabilities,
    typed,
)

COS30, COS60 = math.cos(math.radians(30)), math.cos(math.radians(60))


class Rows(NamedTuple):
    """What a table row needs to be placed in the truth and smoothed: per row its scene index into
    ``scene_names``, time (s), track ids and true type (``extras`` holds the time, as in a PairTable)."""

    scene_names: list
    scene: np.ndarray
    track_a: np.ndarray
    track_b: np.ndarray
    type: np.ndarray
    extras: dict


def out_of_fold_rows(path: str) -> tuple[Rows, np.ndarray, list[int]]:
    """The rows, each seed's probabilities (seeds x rows x classes) and the seeds of a cv out_of_fold.npz."""
    z = np.load(path)
    names, scene = np.unique(z["scene"], return_inverse=True)
    rows = Rows(names.tolist(), scene, z["track_a"], z["track_b"], z["type"], {"time": z["time"]})
    return rows, z["probabilities"], z["seeds"].tolist()


def heading_classes(table, root: str) -> tuple[np.ndarray, np.ndarray]:
    """(radial, lateral) masks over the walking rows of a table (or :class:`Rows`; see module doc)."""
    truth = {sn: json.loads((Path(root) / "truth" / f"{sn}.json").read_text()) for sn in table.scene_names}
    radial = np.zeros(len(table.type), bool)
    lateral = np.zeros(len(table.type), bool)
    for i in np.flatnonzero(table.type == 0).tolist():
        doc = truth[table.scene_names[table.scene[i]]]
        frame = doc["frames"][f"{round(table.extras['time'][i] * doc['base_fps']):06d}"]
        cam = np.array([frame["camera"]["x"], frame["camera"]["z"]])
        cos = []
        for tid in (table.track_a[i], table.track_b[i]):
            p = frame["persons"][str(int(tid))]
            h = math.radians(p["heading_deg"])
            los = np.array(p["foot_xz"]) - cam
            cos.append(abs(float(np.array([math.sin(h), math.cos(h)]) @ los) / (np.linalg.norm(los) + 1e-9)))
        radial[i] = min(cos) >= COS30
        lateral[i] = max(cos) <= COS60
    return radial, lateral


def scores_by_heading(table, raw: np.ndarray, window: float, root: str) -> dict:
    """Walking recall and F1 of radial, lateral and all walkers, causal (``window`` s) and centred 1 s."""
    radial, lateral = heading_classes(table, root)
    result = {}
    for label, prob in (("causal", smoothed_type_probabilities(table, raw, window)),
                        ("centred_1s", smoothed_type_probabilities(table, raw, 1.0, centered=True))):
        pred = prob.argmax(1)
        out = {}
        for name, sub in (("radial", radial), ("lateral", lateral), ("all_walking", table.type == 0)):
            m = sub | (table.type != 0)
            y, p = table.type[m] == 0, pred[m] == 0
            out[name] = {"n_walking_pairs": int(sub.sum()), "walking_recall": round(float(recall_score(y, p)), 4),
                         "walking_f1": round(float(f1_score(y, p)), 4)}
        result[label] = out
    # causal radial walking F1 per camera profile (the truth sidecar's camera.profile), each over its own scenes
    profile = {sn: json.loads((Path(root) / "truth" / f"{sn}.json").read_text())["camera"]["profile"]
               for sn in table.scene_names}
    row_profile = np.asarray([profile[sn] for sn in table.scene_names])[table.scene]
    pred = smoothed_type_probabilities(table, raw, window).argmax(1)
    by_profile = {}
    for name in sorted(set(row_profile.tolist())):
        m = (row_profile == name) & (radial | (table.type != 0))
        if not (radial & (row_profile == name)).any():
            continue
        y, p = table.type[m] == 0, pred[m] == 0
        by_profile[name] = {"n_walking_pairs": int((radial & (row_profile == name)).sum()),
                            "walking_recall": round(float(recall_score(y, p)), 4), "walking_f1": round(float(f1_score(y, p)), 4)}
    result["causal"]["radial_by_profile"] = by_profile
    return result


def mean_over(results: list[dict]) -> dict:
    """The mean of each number over nested dicts of one shape: the keys of the first that every one has."""
    out = {}
    for k, v in results[0].items():
        if not all(k in r for r in results):
            continue
        out[k] = mean_over([r[k] for r in results]) if isinstance(v, dict) else round(
            float(np.mean([r[k] for r in results])), 4)
    return out



def main(argv: list[str]) -> dict:
    if any(a in ("-h", "--help") for a in argv):
        print(f"{USAGE}\n\n{__doc__}")
        sys.exit(0)
    if not argv or (not argv[0].endswith(".npz") and len(argv) < 2):
        sys.exit(f"demo_walking_by_heading: a checkpoint and a split, or an out_of_fold.npz, are needed\n{USAGE}")
    if not Path(argv[0]).is_file():
        sys.exit(f"demo_walking_by_heading: {argv[0]}: no such file")
    if argv[0].endswith(".npz"):
        rows, probs, seeds = out_of_fold_rows(argv[0])
        cfg = load_config("cv", argv[1:])
        window, root = float(cfg.temporal.window_s), str(cfg.data.root)
        result = {f"seed{s}": scores_by_heading(rows, p, window, root) for s, p in zip(seeds, probs)}
        result["mean"] = mean_over(list(result.values()))
        return result
    ckpt, split, extra = argv[0], argv[1], argv[2:]
    model = load_stage2(ckpt)
    trained = OmegaConf.create(model.extra["config"])
    cfg = load_config("stage2", extra)
    for key in ("features", "flow", "backbone"):  # computed exactly as at training time
        cfg[key] = trained[key]
    table = typed(stage2_table(cfg, split))
    window = float(trained.get("temporal", {}).get("window_s", 0.0))
    return scores_by_heading(table, stage2_probabilities(model, table), window, str(cfg.data.root))


if __name__ == "__main__":
    with script_errors(__file__):
        print(json.dumps(main(sys.argv[1:]), indent=1))
