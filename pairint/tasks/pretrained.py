"""The default models that ship inside the package (``make pretrained``): the two stages' ``best.ckpt`` of
runs trained on ``data=mix``, exported as safetensors (tensors plus a JSON header, no pickle) into
``pairint/models/pretrained/``, with a model card that records the training data, the commands and the
measured scores.

    python -m pairint.tasks.pretrained STAGE1_RUN STAGE2_RUN [TRANSFER_MD] [COMMAND]
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from pairint.config import load_config
from pairint.features.tables import stage1_table
from pairint.io import atomic_write_text
from pairint.models.checkpoints import PRETRAINED_DIR, load_stage1, load_stage2, read_checkpoint, write_safetensors
from pairint.tasks.metrics import pair_scores
from pairint.tasks.stage1 import use_trained_features

CARD = "MODEL_CARD.md"
CARD_KEYS = {"stage1": ("pair_precision", "pair_recall", "pair_f1", "pair_ap", "membership_accuracy",
                        "calibration_error", "threshold"),
             "stage2": ("accuracy", "mpca", "macro_f1")}
OFFLINE_CARD_KEYS = {"stage1": ("pair_f1", "membership_accuracy", "threshold"), "stage2": ("accuracy", "mpca", "macro_f1")}


def export_pretrained(stage1_run: Path, stage2_run: Path, out_dir: Path = PRETRAINED_DIR,
                      transfer_md: Path | None = None, command: str = "make pretrained") -> dict:
    """Write ``stage1.safetensors``, ``stage2.safetensors`` and the model card into ``out_dir``; returns the
    metrics recorded for each stage (also in the card and in each file's header)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    recorded = {}
    for stage, run in (("stage1", Path(stage1_run)), ("stage2", Path(stage2_run))):
        ckpt = read_checkpoint(run / "best.ckpt")
        metrics = json.loads((run / "metrics.json").read_text(encoding="utf-8"))
        recorded[stage] = {k: metrics[k] for k in CARD_KEYS[stage] if k in metrics}
        recorded[stage]["split"] = metrics.get("split")
        ckpt.setdefault("pairint", {})["recorded_metrics"] = recorded[stage]
        write_safetensors(ckpt, out_dir / f"{stage}.safetensors")
    # a fingerprint the shipped file must reproduce: Stage 1 on a fixed, generated fixture scene set
    s1 = load_stage1(out_dir / "stage1.safetensors")
    load_stage2(out_dir / "stage2.safetensors")
    recorded["stage1"]["fixture"] = fixture_scores(s1)
    ckpt = read_checkpoint(out_dir / "stage1.safetensors")
    ckpt["pairint"]["recorded_metrics"] = recorded["stage1"]
    write_safetensors(ckpt, out_dir / "stage1.safetensors")
    atomic_write_text(out_dir / CARD, model_card(recorded, stage1_run, stage2_run, transfer_md, command))
    return recorded


FIXTURE = ["data.generator.n_scenes=2", "data.generator.frames_per_scene=12", "data.generator.render=false",
           "data.generator.preset=default", "data.splits.train=[demo_000]", "data.splits.val=[demo_001]",
           "data.splits.test=[demo_001]", "mlflow.enabled=false"]


def fixture_scores(model, root: Path | None = None) -> dict:
    """Stage 1's pair AP and mean calibrated probability on a small demo set generated from a fixed seed
    (labels only): what a test recomputes to check that the shipped file is the one the card describes."""
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(root) if root is not None else Path(tmp)
        cfg = load_config("stage1", [*FIXTURE, f"data.root={base / 'demo'}", f"cache.dir={base / 'cache'}"])
        table = stage1_table(use_trained_features(cfg, model), "all")
        prob = model.predict_proba(table.x)
        return {"n_pairs": int(len(table)), "pair_ap": round(pair_scores(prob, table.interacting, 0.5)["pair_ap"], 6),
                "mean_probability": round(float(prob.mean()), 6)}


def model_card(recorded: dict, stage1_run: Path, stage2_run: Path, transfer_md: Path | None, command: str) -> str:
    s1 = load_stage1(Path(stage1_run) / "best.ckpt")
    s2 = load_stage2(Path(stage2_run) / "best.ckpt")
    c1, c2 = s1.extra.get("config", {}), s2.extra.get("config", {})
    lines = [
        "# pairint default models", "",
        "Shipped inside the package: `pairint infer input=VIDEO boxes=FILE` (or `detector=hog`) and `Pipeline.from_pretrained()` use them when",
        "no checkpoint is given. Tensors plus a JSON header (safetensors): loading runs no code.", "",
        f"Rebuilt with `{command}` (reproducible: seeds in the configs below).", "",
        "| | Stage 1 (together / apart) | Stage 2 (walking / standing / sitting) |", "|---|---|---|",
        f"| data | {_data(c1)} | {_data(c2)} |",
        f"| features | `{c1.get('features', {}).get('set')}` | `{c2.get('features', {}).get('set')}` "
        f"(motion `{c2.get('features', {}).get('motion')}`) |",
        f"| parameters | {sum(p.numel() for p in s1.parameters()):,} | {sum(p.numel() for p in s2.parameters()):,} |",
        f"| calibration | `{s1.calibration.method}` | - |",
        f"| selection split | {recorded['stage1'].get('split')} | {recorded['stage2'].get('split')} |",
        "", "Scores recorded at export (on the selection split of the training data; see the cross-domain",
        "matrix below for datasets a model did not train on; its mix row scores the mix's own datasets on",
        "their held-out splits):", "",
    ]
    for stage, m in recorded.items():
        lines.append(f"- {stage}: " + ", ".join(f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}"
                                               for k, v in m.items() if k != "split"))
    offline = [(stage, json.loads((Path(run) / "metrics.json").read_text(encoding="utf-8")).get("offline_centered"))
               for stage, run in (("stage1", stage1_run), ("stage2", stage2_run))]
    if any(m for _, m in offline):
        lines += ["", "Offline, for recorded video (`pairint infer offline.enabled=true` writes frames.offline.jsonl): "
                  "the same models' probabilities averaged over a centred window, future frames used, on the same split:", ""]
        for stage, m in offline:
            if m:
                keys = OFFLINE_CARD_KEYS[stage]
                lines.append(f"- {stage} (centred {float(m['window_s']):g} s window): "
                             + ", ".join(f"{k} {float(m[k]):.4f}" for k in keys if k in m))
    if transfer_md is not None and Path(transfer_md).is_file():
        lines += ["", "## Cross-domain matrix (`pairint transfer stage1`)", "",
                  "Models trained on one dataset each, scored on the others; the shipped model trains on their union.",
                  "", Path(transfer_md).read_text(encoding="utf-8").rstrip("\n")]
    return "\n".join(lines) + "\n"


def _data(cfg: dict) -> str:
    data = cfg.get("data", {})
    comps = data.get("components")
    if comps:
        return "mix of " + ", ".join(f"{k} (weight {v.get('weight', 1.0):g})" for k, v in comps.items())
    return str(data.get("name"))


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    args = sys.argv[1:]
    export_pretrained(Path(args[0]), Path(args[1]), transfer_md=Path(args[2]) if len(args) > 2 else None,
                      command=args[3] if len(args) > 3 else "make pretrained")
