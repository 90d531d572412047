"""pairint's Stage 1 network on ETH/UCY under the T-DANTE / DANTE time split, beside the D/V rule.

Protocol (the one ``scripts/eth_ucy_groups.py --time-split`` runs for its rule and classifier): each scene's
frames with at least two persons, in time order, cut into five contiguous blocks of equal frame counts
(``data.time_blocks=5``: scenes ``SCENE/block0`` .. ``block4``); each block is the test block once. For test
block i, pairint's Stage 1 network (the configured ``stage1_net``, default additive; ``features.set=ground``)
trains on three other blocks of the same scene with early stopping on val AP on the fourth, block i+1
(cyclically: block4's is block0). Its raw probabilities on the test block are Platt-calibrated by a map
fitted on that same model's predictions on the val block (:func:`pairint.tasks.calibration.fit_calibration`),
smoothed causally over ``temporal.window_s`` (1.2 s) and thresholded at 0.5 (as the README's
leave-one-scene-out figures, except that those fit the map on the other scenes' out-of-fold predictions of
other folds' models: with five small per-block models that mixes scales and left some blocks with no edge);
groups by Stage 1's ``grouping`` (connected components by default; ``grouping=average``: average linkage). Temporal cues (time close, smoothing) start afresh at each block. Scores: group correctness F1 at 2/3 and at 1
(:class:`pairint.tasks.metrics.GroupEvaluator`), averaged over the five test blocks of each scene.

The D/V rule beside it is ``scripts/eth_ucy_groups.py``'s (its own pair tables and blocks, D and V tuned on
the other four blocks), i.e. the ``dv_rule`` column of its ``--time-split`` table. The held-out block is
never looked at before its scoring.

    PYTHONPATH=. python scripts/eth_ucy_time_split.py [--root ../shared/data/eth_ucy] [--out OUT]
        [--json OUT.json] [--no-rule] [--scenes SCENE ...] [OVERRIDE ...]

Overrides are pairint Stage 1 config overrides (e.g. ``stage1_net=mlp optim.lr=1e-3``).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time as timer
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCENES = ("seq_eth", "seq_hotel", "zara01", "zara02", "students03")


def arguments() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", type=Path, default=REPO / ".." / "shared" / "data" / "eth_ucy")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "eth_ucy_time_split")
    ap.add_argument("--json", type=Path, default=None, help="write the results here (default OUT/time_split.json)")
    ap.add_argument("--no-rule", action="store_true", help="skip the D/V rule")
    ap.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES), help="a subset of the scenes")
    ap.add_argument("overrides", nargs="*", help="pairint Stage 1 config overrides")
    return ap


# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    arguments().parse_args()

import numpy as np

sys.path.insert(0, str(REPO / "scripts"))

from pairint.cli import script_errors
from pairint.config import load_config
from pairint.features.tables import stage1_table
from pairint.models.temporal_smoothing import causal_pair_smoothing
from pairint.tasks.calibration import fit_calibration
from pairint.tasks.metrics import GroupEvaluator
from pairint.tasks.stage1 import configured_grouping, fit_stage1, grouped

N_BLOCKS = 5
# the README's leave-one-scene-out settings; later overrides win (e.g. fit.batch_size=2048 trainer.max_epochs=20)
DEFAULTS = ["features.set=ground", "temporal.window_s=1.2", "fit.batch_size=4096", "trainer.max_epochs=15",
            "logger=none"]


def blocks(scene: str) -> list[str]:
    return [f"{scene}/block{k}" for k in range(N_BLOCKS)]


def network_time_split(root: Path, out: Path, overrides: list[str], scenes=SCENES) -> dict:
    cfg = load_config("stage1", ["data=eth_ucy", f"data.root={root}", f"data.time_blocks={N_BLOCKS}",
                                 *DEFAULTS, f"out={out}", *overrides])
    every = [b for s in scenes for b in blocks(s)]
    for k in ("train", "val", "test", "_dev"):
        cfg.data.splits[k] = every
    table = stage1_table(cfg, "_dev")
    index = {name: i for i, name in enumerate(table.scene_names)}

    def subset(names: list[str]):
        return table.subset(np.isin(table.scene, [index[n] for n in names]))

    results = {}
    grouping = configured_grouping(cfg)  # as Stage 1 decides: components by default, grouping=average for average linkage
    for scene in scenes:
        t0 = timer.time()
        names = blocks(scene)
        rows = np.isin(table.scene, [index[n] for n in names])
        prob = np.full(len(table), np.nan)
        epochs = []
        for i, test in enumerate(names):
            val = names[(i + 1) % N_BLOCKS]
            splits = {"train": [n for n in names if n not in (test, val)], "val": [val], "test": [test]}
            fold = copy.deepcopy(cfg)
            fold.out = str(out / "folds" / scene / f"block{i}")
            for k, v in splits.items():
                fold.data.splits[k] = v
            _, model, _, _, _ = fit_stage1(fold, tables=lambda split, s=splits: subset(s[split]))
            epochs.append(int(model.extra.get("epoch") or 0) + 1)
            # Platt map of this fold's model fitted on its own val block, applied to the test block
            v = table.scene == index[val]
            calibration = fit_calibration(model.raw_proba(table.x[v]), table.interacting[v], "platt")
            r = table.scene == index[test]
            prob[r] = calibration(model.raw_proba(table.x[r]))
        s = table.subset(rows)
        prob = causal_pair_smoothing(s.scene, s.extras["time"], s.track_a, s.track_b, prob[rows],
                                     float(cfg.temporal.window_s))
        per_block = []
        for test in names:
            b = s.scene == index[test]
            sb = s.subset(b)
            ev = GroupEvaluator(sb.frame_keys(), sb.track_a, sb.track_b, sb.interacting)
            c = ev.correctness(grouped(sb, prob[b], grouping) >= 0.5)
            per_block.append({"f1@2/3": c["group_correctness_f1_2of3"], "f1@1": c["group_correctness_f1_1"],
                              "frames": len(ev.frames), "pairs": int(b.sum())})
        results[scene] = {"f1@2/3": float(np.mean([p["f1@2/3"] for p in per_block])),
                          "f1@1": float(np.mean([p["f1@1"] for p in per_block])),
                          "blocks": per_block, "best_epochs": epochs}
        print(f"  {scene}: network {results[scene]['f1@2/3']:.3f} / {results[scene]['f1@1']:.3f} "
              f"(best epochs {epochs})  [{timer.time() - t0:.0f} s]", file=sys.stderr, flush=True)
    return results


def rule_time_split(root: Path, scenes=SCENES) -> dict:
    """The D/V rule of scripts/eth_ucy_groups.py under its time split (its code, its blocks)."""
    import eth_ucy_groups as g

    tables = g.load_tables(root)
    results = {}
    for name in scenes:
        bl = [tables[name].subset_frames(f) for f in g.time_folds(tables[name], N_BLOCKS)]
        grids = [g.dv_grid_scores(b) for b in bl]
        scores = []
        for i, test in enumerate(bl):
            d, v = g.tune_dv([x for j, x in enumerate(grids) if j != i])
            scores.append(g.group_scores(test, g.dv_edges(test, d, v)))
        results[name] = {k: float(np.mean([s[k] for s in scores])) for k in ("f1@2/3", "f1@1")}
        print(f"  {name}: D/V rule {results[name]['f1@2/3']:.3f} / {results[name]['f1@1']:.3f}",
              file=sys.stderr, flush=True)
    return results


def table_text(net: dict, rule: dict | None, scenes=SCENES) -> str:
    head = f"{'scene':<11} {'net F1@2/3':>10} {'net F1@1':>9}"
    if rule:
        head += f" {'D/V F1@2/3':>10} {'D/V F1@1':>9}"
    lines = ["time split: 5 contiguous blocks per scene, mean over the test blocks", head]
    def pick(r: dict, name: str, k: str) -> float:
        return float(np.mean([r[n][k] for n in scenes])) if name == "mean" else r[name][k]

    for name in [*scenes, "mean"]:
        line = f"{name:<11} {pick(net, name, 'f1@2/3'):>10.3f} {pick(net, name, 'f1@1'):>9.3f}"
        if rule:
            line += f" {pick(rule, name, 'f1@2/3'):>10.3f} {pick(rule, name, 'f1@1'):>9.3f}"
        lines.append(line)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = arguments().parse_args(argv)
    root = args.root.resolve()
    t0 = timer.time()
    scenes = tuple(args.scenes)
    out = {"network": network_time_split(root, args.out.resolve(), args.overrides, scenes)}
    if not args.no_rule:
        out["dv_rule"] = rule_time_split(root, scenes)
    out["overrides"] = [*DEFAULTS, *args.overrides]
    print(table_text(out["network"], out.get("dv_rule"), scenes))
    print(f"[{timer.time() - t0:.0f} s]", file=sys.stderr)
    from pairint.io import atomic_write_text

    atomic_write_text(args.json or args.out / "time_split.json", json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    with script_errors(__file__):
        raise SystemExit(main())
