"""Stage 2 on demo walkers by heading: are walkers heading toward or away from the camera typed walking?

``python scripts/demo_walking_by_heading.py CHECKPOINT SPLIT [key=value ...]`` (e.g. ``runs/demo/stage2/best.ckpt
test``) scores a Stage 2 checkpoint on the demo split, features computed as at training time, and splits the
walking pairs by heading from the generator's truth sidecar (truth/<scene>.json: per frame and person
``heading_deg`` (forward = (sin h, cos h) in ground X, Z) and ``foot_xz``, and the camera's ``x``, ``z``):

- radial: both walkers head within 30 degrees of their line of sight from the camera (toward or away);
- lateral: both within 30 degrees of perpendicular to it (crossing the view);
- all_walking: every walking pair.

For each: the number of walking pair-frames, walking recall, and walking F1 over those pairs plus every
non-walking typed pair (so a non-walker called walking counts against precision). Per frame (the model's
causal window) and with a centred 1 s window. Prints JSON.
"""
import json
import math
import sys
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf
from sklearn.metrics import f1_score, recall_score

from pairint.config import load_config
from pairint.features.tables import stage2_table
from pairint.models.checkpoints import load_stage2
from pairint.tasks.stage2 import (
    smoothed_type_probabilities,
    stage2_probabilities,
    typed,
)

COS30, COS60 = math.cos(math.radians(30)), math.cos(math.radians(60))


def heading_classes(table, root: str) -> tuple[np.ndarray, np.ndarray]:
    """(radial, lateral) masks over the table's walking rows (see module doc)."""
    truth = {sn: json.loads((Path(root) / "truth" / f"{sn}.json").read_text()) for sn in table.scene_names}
    radial = np.zeros(len(table), bool)
    lateral = np.zeros(len(table), bool)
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


def main(argv: list[str]) -> dict:
    ckpt, split, extra = argv[0], argv[1], argv[2:]
    model = load_stage2(ckpt)
    trained = OmegaConf.create(model.extra["config"])
    cfg = load_config("stage2", extra)
    for key in ("features", "flow", "backbone"):  # computed exactly as at training time
        cfg[key] = trained[key]
    table = typed(stage2_table(cfg, split))
    raw = stage2_probabilities(model, table)
    radial, lateral = heading_classes(table, str(cfg.data.root))
    window = float(trained.get("temporal", {}).get("window_s", 0.0))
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
    return result


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1:]), indent=1))
