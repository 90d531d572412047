"""ETH/UCY leave-one-scene-out from the fold checkpoints of a `pairint cv stage1 data=eth_ucy features.set=ground`
run, each scene scored on its own (the cv run's pooled cv.json thresholds the five scenes together): each scene
scored by the model that did not see it, probabilities Platt-calibrated on the other scenes' out-of-fold
predictions, smoothed over ``temporal.window_s`` (1.2 s), thresholded at 0.5 (a calibrated probability's own
threshold). Each scene's ``offline_centered`` entry is the same with the probabilities averaged over a centred
window of ``temporal.offline_window_s`` instead (recorded trajectories: future frames used).

usage: python scripts/eth_ucy_loso_from_folds.py CV_OUT [KEY=VALUE ...]

CV_OUT is the cv run's out=; KEY=VALUE its overrides, which select the dev table it cached (defaults: the
README's command, data=eth_ucy data.root=../shared/data/eth_ucy features.set=ground temporal.window_s=1.2 and
its splits). Writes CV_OUT/loso_from_folds.json.
"""
import sys
from pathlib import Path

# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(__doc__)
    sys.exit(0)

import numpy as np
from pairint.cli import script_errors
from pairint.config import load_config
from pairint.data.readers import STAGE1_TRAIN_SPLIT
from pairint.features.tables import stage1_table
from pairint.io import atomic_write_json
from pairint.models.checkpoints import load_stage1
from pairint.tasks.calibration import cross_fitted
from pairint.tasks.cv import dev_table
from pairint.tasks.metrics import GroupEvaluator, pair_scores
from pairint.models.temporal_smoothing import offline_window_s
from pairint.tasks.stage1 import configured_grouping, decision_probabilities

README_OVERRIDES = ["data=eth_ucy", "data.root=../shared/data/eth_ucy",
                    "data.splits.train=[seq_eth,students03,zara02,zara01]", "data.splits.val=[seq_hotel]",
                    "features.set=ground", "temporal.window_s=1.2"]


def main(argv: list[str]) -> dict:
    if not argv or any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        sys.exit(0 if argv else 2)
    cv_out = Path(argv[0])
    if not (cv_out / "folds").is_dir():
        sys.exit(f"eth_ucy_loso_from_folds: {cv_out / 'folds'}: no such folder (CV_OUT is a `pairint cv stage1` run's out=)")
    cfg = load_config("stage1", ["selection=cv", *README_OVERRIDES, *argv[1:]])
    t = dev_table(cfg, stage1_table, STAGE1_TRAIN_SPLIT)
    raw = np.zeros(len(t))
    for si, name in enumerate(t.scene_names):
        ckpt = cv_out / "folds" / name / "checkpoints" / "best.ckpt"
        if not ckpt.is_file():
            sys.exit(f"eth_ucy_loso_from_folds: {ckpt}: no such checkpoint (was the cv run made with these overrides?)")
        rows = t.scene == si
        raw[rows] = load_stage1(ckpt, epoch_state=True).raw_proba(t.x[rows])
    calibrated = cross_fitted(raw, t.interacting, t.scene, "platt")
    grouping = configured_grouping(cfg)  # grouping=average: average linkage within each frame
    prob = decision_probabilities(t, calibrated, float(cfg.temporal.window_s), grouping=grouping)
    offline_s = offline_window_s(cfg.temporal)
    offline = decision_probabilities(t, calibrated, offline_s, True, grouping) if offline_s > 0 else None

    def scores(s, p) -> dict:
        ev = GroupEvaluator(s.frame_keys(), s.track_a, s.track_b, s.interacting)
        return {**{k: round(v, 3) for k, v in ev.correctness(p >= 0.5).items()},
                "pair_f1": round(pair_scores(p, s.interacting, 0.5)["pair_f1"], 3), "frames": len(ev.frames)}

    out = {}
    for si, name in enumerate(t.scene_names):
        rows = t.scene == si
        scene = t.subset(rows)
        out[name] = scores(scene, prob[rows])
        if offline is not None:
            out[name]["offline_centered"] = {**scores(scene, offline[rows]), "window_s": offline_s}
        print(name, out[name], flush=True)
    atomic_write_json(cv_out / "loso_from_folds.json", out)
    return out


if __name__ == "__main__":
    with script_errors(__file__):
        main(sys.argv[1:])
