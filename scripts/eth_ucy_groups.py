"""Group detection on ETH/UCY from ground positions: the D/V rule and a learned pair classifier.

For each of the five scenes, leave-one-scene-out (train / tune on the other four, test on the held-out
one) and, with ``--time-split``, the T-DANTE protocol's split: each scene's frames in time order cut into
five contiguous folds, each fold tested after training on the other four folds of the same scene.

(a) ``dv_rule``: link two people closer than D metres whose velocities differ by less than V m/s; groups
    are the connected components; D and V tuned on the training data (best mean group F1 at 2/3).
(b) ``learned``: a gradient-boosted pair classifier on causal ground-position cues (distance, velocity
    difference, heading alignment, speeds, time close, exponential averages of distance / velocity
    difference over the pair's past), its probability smoothed over the pair's history (EMA with time
    constant tau), edges where the smoothed probability >= threshold, groups = connected components.
    tau and the threshold are chosen out of fold on the training data only (inner leave-one-scene-out
    over the training scenes, or inner folds of the training time blocks); the held-out data is never
    looked at before its single scoring.

Scores: group correctness (pairint.tasks.metrics.group_correctness_scores) at T = 2/3 and T = 1, per frame
over groups of two or more, over every frame with at least two persons.

    PYTHONPATH=. python scripts/eth_ucy_groups.py [--root ../shared/data/eth_ucy] [--time-split] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time as timer
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def arguments() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", type=Path, default=REPO / ".." / "shared" / "data" / "eth_ucy")
    ap.add_argument("--time-split", action="store_true", help="also run the 5-fold time split within each scene")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    return ap


# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    arguments().parse_args()

import numpy as np
from omegaconf import OmegaConf
from sklearn.ensemble import HistGradientBoostingClassifier

from pairint.cli import script_errors
from pairint.data.readers import get_reader
from pairint.data.readers.eth_ucy import time_block_slices
from pairint.data.schema import Scene
from pairint.features.scale_free import TimeClose, heading_alignment
from pairint.data.grouping import connected_groups
from pairint.tasks.metrics import group_correctness_scores

SCENES = ("seq_eth", "seq_hotel", "zara01", "zara02", "students03")
SHORT = {"seq_eth": "eth", "seq_hotel": "hotel", "zara01": "zara01", "zara02": "zara02", "students03": "students03"}
CRITERIA = (2 / 3, 1.0)

FEATURES = (
    "distance_m", "velocity_diff_mps", "heading_alignment", "mean_speed_mps", "speed_diff_mps",
    "time_close_s", "ema_distance_m", "ema_velocity_diff_mps", "together_s", "distance_over_nearest",
)
CLOSE_M = 2.0          # "close" for the time-close cue
EMA_TAU_S = 2.0        # time constant of the feature averages over a pair's past
CANDIDATE_M = 7.0      # pairs farther apart than this are never linked (scored 0) and not trained on
D_GRID = np.round(np.arange(0.5, 3.01, 0.25), 3)
V_GRID = np.round(np.arange(0.1, 1.51, 0.1), 3)
TAU_GRID = (0.0, 1.0, 2.0, 4.0, 8.0)
THRESHOLD_GRID = np.round(np.arange(0.05, 0.96, 0.05), 3)


@dataclass
class PairTable:
    """All co-present pairs of one scene's frames, in frame order, with their cues and labels."""

    frame: np.ndarray      # row -> frame position in ``frames``
    a: np.ndarray          # track ids, a < b
    b: np.ndarray
    time: np.ndarray       # seconds
    label: np.ndarray      # 1 same group
    x: np.ndarray          # (rows, len(FEATURES))
    frames: list[tuple[list[int], list[set[int]]]]  # per frame: person ids, true groups (>= 2 members)
    frame_time: np.ndarray

    def pair_index(self) -> np.ndarray:
        """A dense index per distinct (a, b) pair of the table."""
        _, inverse = np.unique(np.stack([self.a, self.b], axis=1), axis=0, return_inverse=True)
        return inverse.ravel()

    def subset_frames(self, keep: np.ndarray) -> "PairTable":
        """The table restricted to the frames whose position is in ``keep`` (renumbered)."""
        keep = np.asarray(sorted(set(int(k) for k in keep)))
        remap = -np.ones(len(self.frames), dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        rows = remap[self.frame] >= 0
        return PairTable(remap[self.frame[rows]], self.a[rows], self.b[rows], self.time[rows], self.label[rows],
                         self.x[rows], [self.frames[k] for k in keep], self.frame_time[keep])


def pair_table(scene: Scene) -> PairTable:
    """Causal pair cues: each row uses the pair's observations up to and including its frame only."""
    tc = TimeClose(cap_s=20.0, max_gap_s=1.0)
    ema: dict[tuple[int, int], tuple[float, float, float, float]] = {}  # key -> (last t, ema d, ema dv, start)
    cols: dict[str, list] = {k: [] for k in ("frame", "a", "b", "time", "label")}
    feats = []
    frames = []
    for fpos, frame in enumerate(scene.frames):
        ids = [p.track_id for p in frame.persons]
        true = _true_groups(ids, frame.interactions)
        frames.append((ids, true))
        n = len(ids)
        if n < 2:
            continue
        pos = frame.ground_positions()
        vel = np.asarray([p.ground_velocity for p in frame.persons], dtype=np.float64)
        ia, ib = np.triu_indices(n, 1)
        d = np.linalg.norm(pos[ia] - pos[ib], axis=1)
        dv = np.linalg.norm(vel[ia] - vel[ib], axis=1)
        speed = np.linalg.norm(vel, axis=1)
        dist = np.full((n, n), np.inf)
        dist[ia, ib] = dist[ib, ia] = d
        # distance over the nearer of the two people's nearest *other* neighbours: 1 when the partner is the
        # nearest person, small when the pair is much closer than anyone else
        nearest_other = np.empty(len(ia))
        for k, (i, j) in enumerate(zip(ia, ib)):
            ri, rj = dist[i].copy(), dist[j].copy()
            ri[j] = rj[i] = np.inf
            nearest_other[k] = min(ri.min(), rj.min())
        keys = [(ids[i], ids[j]) for i, j in zip(ia, ib)]
        t = frame.time
        close_s = tc.update(t, keys, d < CLOSE_M)
        ema_d, ema_dv, together = np.empty(len(ia)), np.empty(len(ia)), np.empty(len(ia))
        for k, key in enumerate(keys):
            prev = ema.get(key)
            if prev is None or t - prev[0] > 1.0:
                ema[key] = (t, d[k], dv[k], t)
            else:
                w = 1.0 - math.exp(-(t - prev[0]) / EMA_TAU_S)
                ema[key] = (t, prev[1] + w * (d[k] - prev[1]), prev[2] + w * (dv[k] - prev[2]), prev[3])
            _, ema_d[k], ema_dv[k], start = ema[key]
            together[k] = min(t - start, 20.0)
        feats.append(np.stack([
            d, dv, heading_alignment(vel[ia], vel[ib], 0.2), (speed[ia] + speed[ib]) / 2,
            np.abs(speed[ia] - speed[ib]), close_s, ema_d, ema_dv, together,
            np.minimum(d / np.maximum(nearest_other, 1e-6), 10.0),
        ], axis=1))
        cols["frame"].append(np.full(len(ia), fpos))
        cols["a"].append(np.asarray([k[0] for k in keys]))
        cols["b"].append(np.asarray([k[1] for k in keys]))
        cols["time"].append(np.full(len(ia), t))
        cols["label"].append(np.asarray([key in frame.interactions for key in keys], dtype=np.int8))
    cat = {k: np.concatenate(v) for k, v in cols.items()}
    return PairTable(cat["frame"], cat["a"], cat["b"], cat["time"], cat["label"], np.concatenate(feats), frames,
                     np.asarray([f.time for f in scene.frames]))


def _true_groups(ids: list[int], interactions) -> list[set[int]]:
    return [g for g in connected_groups(ids, list(interactions)) if len(g) >= 2]


def frame_rows(table: PairTable) -> list[np.ndarray]:
    cuts = np.flatnonzero(np.diff(table.frame)) + 1
    starts = np.r_[0, cuts]
    out = [np.zeros(0, dtype=np.int64)] * len(table.frames)
    for s, e in zip(starts, np.r_[cuts, len(table.frame)]):
        out[int(table.frame[s])] = np.arange(s, e)
    return out


def group_scores(table: PairTable, edges: np.ndarray, rows: list[np.ndarray] | None = None) -> dict[str, float]:
    """Group correctness at each criterion over the frames with >= 2 persons."""
    rows = frame_rows(table) if rows is None else rows
    pairs = []
    for k, (ids, true) in enumerate(table.frames):
        if len(ids) < 2:
            continue
        r = rows[k][edges[rows[k]]]
        pred = [g for g in connected_groups(ids, zip(table.a[r].tolist(), table.b[r].tolist())) if len(g) >= 2]
        pairs.append((pred, true))
    out = {}
    for c in CRITERIA:
        s = group_correctness_scores(pairs, c)
        tag = "2/3" if c < 1 else "1"
        out[f"f1@{tag}"] = s["group_f1"]
        out[f"micro_f1@{tag}"] = s["micro_f1"]
    return out


# ------------------------------------------------------------------------------------------ (a) D/V rule


def dv_edges(table: PairTable, d_max: float, v_max: float) -> np.ndarray:
    return (table.x[:, 0] < d_max) & (table.x[:, 1] < v_max)


def dv_grid_scores(table: PairTable) -> dict[tuple[float, float], float]:
    """Group F1 (2/3) of the D/V rule for every grid point on one table (computed once, reused by folds)."""
    rows = frame_rows(table)
    return {(float(d), float(v)): group_scores(table, dv_edges(table, d, v), rows)["f1@2/3"]
            for d in D_GRID for v in V_GRID}


def tune_dv(grids: list[dict[tuple[float, float], float]]) -> tuple[float, float]:
    """D, V maximising the mean group F1 (2/3) over the training tables' grids (ties: first in grid order)."""
    keys = list(grids[0])
    means = [np.mean([g[k] for g in grids]) for k in keys]
    return keys[int(np.argmax(means))]


# ------------------------------------------------------------------------------------------ (b) learned


def fit_classifier(tables: list[PairTable], seed: int = 0) -> HistGradientBoostingClassifier:
    x = np.concatenate([t.x[t.x[:, 0] < CANDIDATE_M] for t in tables])
    y = np.concatenate([t.label[t.x[:, 0] < CANDIDATE_M] for t in tables])
    model = HistGradientBoostingClassifier(max_iter=150, learning_rate=0.1, max_leaf_nodes=31,
                                           l2_regularization=1.0, random_state=seed)
    return model.fit(x, y)


def predict(model, table: PairTable) -> np.ndarray:
    prob = np.zeros(len(table.a))
    cand = table.x[:, 0] < CANDIDATE_M
    if cand.any():
        prob[cand] = model.predict_proba(table.x[cand])[:, 1]
    return prob


def smooth(table: PairTable, prob: np.ndarray, tau: float) -> np.ndarray:
    """Causal EMA of each pair's probability over its past frames (a gap over 1 s restarts it); vectorised
    over the pairs of a frame, looping over frames only."""
    if tau <= 0:
        return prob
    pair = table.pair_index()
    state = np.zeros(int(pair.max()) + 1 if len(pair) else 0)
    last = np.full(len(state), -np.inf)
    out = np.empty_like(prob)
    for r in frame_rows(table):
        if not len(r):
            continue
        p, t = pair[r], table.time[r]
        dt = t - last[p]
        w = np.where(dt > 1.0, 1.0, 1.0 - np.exp(-np.minimum(dt, 1.0) / tau))
        state[p] = state[p] + w * (prob[r] - state[p])
        last[p] = t
        out[r] = state[p]
    return out


def choose_tau_threshold(oof: list[tuple[PairTable, np.ndarray]]) -> tuple[float, float]:
    """tau and threshold maximising the mean group F1 (2/3) over out-of-fold predictions."""
    rows = [frame_rows(t) for t, _ in oof]
    best, choice = -1.0, (0.0, 0.5)
    for tau in TAU_GRID:
        smoothed = [smooth(t, p, tau) for t, p in oof]
        for thr in THRESHOLD_GRID:
            score = np.mean([group_scores(t, s >= thr, r)["f1@2/3"] for (t, _), s, r in zip(oof, smoothed, rows)])
            if score > best + 1e-12:
                best, choice = score, (float(tau), float(thr))
    return choice


def learned_predict(train: list[PairTable], test: PairTable) -> tuple[np.ndarray, dict]:
    """Inner leave-one-out over the training tables picks tau and threshold; refit on all; predict test."""
    oof = []
    for k in range(len(train)):
        inner = [t for j, t in enumerate(train) if j != k]
        oof.append((train[k], predict(fit_classifier(inner), train[k])))
    tau, thr = choose_tau_threshold(oof)
    prob = smooth(test, predict(fit_classifier(train), test), tau)
    return prob >= thr, {"tau": tau, "threshold": thr}


# ------------------------------------------------------------------------------------------ protocols


def leave_one_scene_out(tables: dict[str, PairTable]) -> dict:
    grids = {n: dv_grid_scores(t) for n, t in tables.items()}
    results = {}
    for name in SCENES:
        t0 = timer.time()
        train = [tables[n] for n in SCENES if n != name]
        d, v = tune_dv([grids[n] for n in SCENES if n != name])
        dv = group_scores(tables[name], dv_edges(tables[name], d, v))
        edges, chosen = learned_predict(train, tables[name])
        learned = group_scores(tables[name], edges)
        results[name] = {"dv_rule": {**dv, "D": d, "V": v}, "learned": {**learned, **chosen}}
        print(f"  {name}: D/V {dv['f1@2/3']:.3f} (D={d}, V={v}), learned {learned['f1@2/3']:.3f} "
              f"(tau={chosen['tau']}, thr={chosen['threshold']})  [{timer.time() - t0:.0f} s]", file=sys.stderr)
    return results


def time_folds(table: PairTable, n_folds: int = 5) -> list[np.ndarray]:
    """Frame positions of each of n contiguous time blocks (equal numbers of frames with >= 2 persons)."""
    usable = np.asarray([k for k, (ids, _) in enumerate(table.frames) if len(ids) >= 2])
    return [usable[s] for s in time_block_slices(len(usable), n_folds)]


def time_split(tables: dict[str, PairTable], n_folds: int = 5) -> dict:
    """Per scene, n contiguous time folds; each tested after training on the other folds of that scene;
    scores averaged over the folds."""
    results = {}
    for name in SCENES:
        t0 = timer.time()
        blocks = [tables[name].subset_frames(f) for f in time_folds(tables[name], n_folds)]
        grids = [dv_grid_scores(b) for b in blocks]
        per_fold = {"dv_rule": [], "learned": []}
        for i, test in enumerate(blocks):
            train = [b for j, b in enumerate(blocks) if j != i]
            d, v = tune_dv([g for j, g in enumerate(grids) if j != i])
            per_fold["dv_rule"].append(group_scores(test, dv_edges(test, d, v)))
            edges, _ = learned_predict(train, test)
            per_fold["learned"].append(group_scores(test, edges))
        results[name] = {m: {k: float(np.mean([s[k] for s in v])) for k in v[0]} for m, v in per_fold.items()}
        print(f"  {name}: D/V {results[name]['dv_rule']['f1@2/3']:.3f}, learned "
              f"{results[name]['learned']['f1@2/3']:.3f}  [{timer.time() - t0:.0f} s]", file=sys.stderr)
    return results


def table_text(results: dict, title: str) -> str:
    lines = [title, f"{'scene':<11} {'D/V F1@2/3':>10} {'D/V F1@1':>9} {'learned F1@2/3':>14} {'learned F1@1':>12}"]
    for name in SCENES:
        r = results[name]
        lines.append(f"{SHORT[name]:<11} {r['dv_rule']['f1@2/3']:>10.3f} {r['dv_rule']['f1@1']:>9.3f} "
                     f"{r['learned']['f1@2/3']:>14.3f} {r['learned']['f1@1']:>12.3f}")
    mean = {m: {k: np.mean([results[n][m][k] for n in SCENES]) for k in ("f1@2/3", "f1@1")} for m in ("dv_rule", "learned")}
    lines.append(f"{'mean':<11} {mean['dv_rule']['f1@2/3']:>10.3f} {mean['dv_rule']['f1@1']:>9.3f} "
                 f"{mean['learned']['f1@2/3']:>14.3f} {mean['learned']['f1@1']:>12.3f}")
    return "\n".join(lines)


def load_tables(root: Path) -> dict[str, PairTable]:
    cfg = OmegaConf.create({"data": OmegaConf.load(REPO / "pairint" / "conf" / "data" / "eth_ucy.yaml")}).data
    cfg.root = str(root)
    scenes = get_reader("eth_ucy").read_scenes(root, list(SCENES), cfg)
    return {s.name: pair_table(s) for s in scenes}


def main(argv: list[str] | None = None) -> int:
    args = arguments().parse_args(argv)
    t0 = timer.time()
    tables = load_tables(args.root.resolve())
    print(f"pair tables built in {timer.time() - t0:.0f} s", file=sys.stderr)
    out = {"leave_one_scene_out": leave_one_scene_out(tables)}
    print(table_text(out["leave_one_scene_out"], "leave-one-scene-out (group correctness F1, per frame)"))
    if args.time_split:
        out["time_split"] = time_split(tables)
        print(table_text(out["time_split"], "time split: 5 contiguous folds per scene, mean over folds"))
    if args.json is not None:
        from pairint.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    with script_errors(__file__):
        raise SystemExit(main())
