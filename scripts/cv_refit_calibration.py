"""Does a `pairint cv stage1` refit sit on the probability scale of the fold models whose out-of-fold
calibration it ships? Scores a split none of them trained on (default: test) with the refit under its shipped
map, and each fold model under the same map and raw: ECE (15 bins), mean probability, pair F1 at the shipped
threshold and AP, per frame (no smoothing). docs/results.md's leave-one-scene-out section quotes it.

usage: .venv/bin/python scripts/cv_refit_calibration.py OUT [split] [key=value ...]

OUT is the cv's out folder (best.ckpt, folds/*/checkpoints/best.ckpt); the overrides are the data config the
cv ran with (e.g. data=demo)."""

from __future__ import annotations

import sys
from pathlib import Path

# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(__doc__)
    sys.exit(0)

import numpy as np

from pairint.cli import script_errors
from pairint.config import load_config
from pairint.features.tables import stage1_table
from pairint.models.checkpoints import load_stage1
from pairint.tasks.metrics import expected_calibration_error, pair_scores
from pairint.tasks.stage1 import use_trained_features


def refit_against_folds(out: Path, split: str = "test", overrides: list[str] | None = None) -> dict:
    """{row name: {ece, mean_p, pair_f1, pair_ap}} plus the split's size and positive rate."""
    out = Path(out)
    refit = load_stage1(out / "best.ckpt")
    cfg = load_config("stage1", list(overrides or []))
    use_trained_features(cfg, refit)
    table = stage1_table(cfg, split)
    y = table.interacting

    def row(p: np.ndarray) -> dict:
        s = pair_scores(p, y, refit.threshold)
        return {"ece": expected_calibration_error(p, y), "mean_p": float(np.mean(p)),
                "pair_f1": s["pair_f1"], "pair_ap": s["pair_ap"]}

    rows = {"refit, shipped map": row(refit.predict_proba(table.x)), "refit, raw": row(refit.raw_proba(table.x))}
    folds = sorted(p for p in (out / "folds").iterdir() if (p / "checkpoints" / "best.ckpt").is_file())
    if not folds:
        raise FileNotFoundError(f"{out}/folds: no fold checkpoints (folds/NAME/checkpoints/best.ckpt)")
    for fold in folds:
        raw = load_stage1(fold / "checkpoints" / "best.ckpt", epoch_state=True).raw_proba(table.x)
        rows[f"{fold.name}, shipped map"] = row(refit.calibration(raw))
        rows[f"{fold.name}, raw"] = row(raw)
    return {"split": split, "pairs": int(len(y)), "positive_rate": float(np.mean(y)),
            "calibration": refit.calibration.method, "threshold": float(refit.threshold), "rows": rows}


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    split = argv[1] if len(argv) > 1 and "=" not in argv[1] else "test"
    overrides = [a for a in argv[1:] if "=" in a]
    r = refit_against_folds(Path(argv[0]), split, overrides)
    print(f"{r['split']}: {r['pairs']} pair-frames, {100 * r['positive_rate']:.1f} % together; shipped map "
          f"{r['calibration']}, threshold {r['threshold']:.3f}")
    for name, v in r["rows"].items():
        print(f"{name:28s} ECE {v['ece']:.4f}  mean p {v['mean_p']:.4f}  F1 {v['pair_f1']:.4f}  AP {v['pair_ap']:.4f}")
    return 0


if __name__ == "__main__":
    with script_errors(__file__):
        sys.exit(main(sys.argv[1:]))
