"""Metrics torchmetrics lacks: group membership accuracy and group F1; plus pair metrics (torchmetrics) and
validation threshold selection."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torchmetrics.functional.classification import (
    binary_average_precision,
    binary_calibration_error,
    binary_f1_score,
    binary_precision,
    binary_recall,
)

from pairint.data.grouping import connected_groups, frame_slices


def membership_correct(pred: Sequence[set[int]], true: Sequence[set[int]]) -> int:
    """Persons placed correctly: predicted groups Hungarian-matched to true groups with cost |P u G| - |P n G|,
    unmatched groups paired with empty dummies (cost = their size); correct = sum |P n G| over matches.

    Since |P u G| - |P n G| = |P| + |G| - 2 |P n G|, the padded assignment maximises total overlap, which is
    what the rectangular assignment on -|P n G| below computes.
    """
    if not pred or not true:
        return 0
    inter = np.array([[len(p & g) for g in true] for p in pred], dtype=np.int64)
    r, c = linear_sum_assignment(-inter)
    return int(inter[r, c].sum())


def matched_groups(pred: Sequence[set[int]], true: Sequence[set[int]], iou: float = 0.5) -> int:
    """The most one-to-one matches of predicted to true groups with member-set IoU >= ``iou`` (Hungarian on
    whether a pair matches, IoU only breaking ties: on IoU alone, two pairings of equal total IoU can match
    fewer groups, 0.25 + 0.25 against 0.5 + 0)."""
    if not pred or not true:
        return 0
    m = np.array([[len(p & g) / len(p | g) for g in true] for p in pred])
    hit = m >= iou
    r, c = linear_sum_assignment(-(hit * (min(len(pred), len(true)) + 1.0) + m))
    return int(hit[r, c].sum())


class GroupEvaluator:
    """Scores predicted groups against true groups over many frames, for many thresholds.

    Rows are person pairs (track ids a, b) of frames identified by ``frame_keys``; true groups come from the
    rows' ``interacting`` labels. Only frames with >= 2 persons exist in a pair table, as the protocol wants.
    """

    def __init__(self, frame_keys: np.ndarray, track_a: np.ndarray, track_b: np.ndarray, interacting: np.ndarray):
        if len(frame_keys) == 0:
            raise ValueError("nothing to score: the table holds no pair (no frame with two or more persons)")
        _, self.slices = frame_slices(np.asarray(frame_keys))
        self.ta, self.tb = np.asarray(track_a), np.asarray(track_b)
        self.frames = []
        for idx in self.slices:
            persons = sorted(set(self.ta[idx].tolist()) | set(self.tb[idx].tolist()))
            pos = idx[np.asarray(interacting)[idx] == 1]
            true = connected_groups(persons, zip(self.ta[pos].tolist(), self.tb[pos].tolist()))
            self.frames.append((idx, persons, true))
        self.n_persons = sum(len(p) for _, p, _ in self.frames)
        self._memo: list[dict] = [{} for _ in self.frames]

    def _frame_counts(self, k: int, edges: np.ndarray, iou: float) -> tuple[int, int, int, int]:
        """(correct persons, matched groups, predicted groups, true groups) of frame k; memoised on the
        frame's edge pattern, since a threshold sweep changes the edges of few frames at a time."""
        key = (iou, edges.tobytes())
        hit = self._memo[k].get(key)
        if hit is not None:
            return hit
        idx, persons, true = self.frames[k]
        pred = connected_groups(persons, zip(self.ta[idx][edges].tolist(), self.tb[idx][edges].tolist()))
        p2 = [g for g in pred if len(g) >= 2]
        t2 = [g for g in true if len(g) >= 2]
        res = (membership_correct(pred, true), matched_groups(p2, t2, iou), len(p2), len(t2))
        self._memo[k][key] = res
        return res

    def correctness(self, edges_mask: np.ndarray) -> dict[str, float]:
        """Group correctness F1 (DANTE / T-DANTE protocol, :func:`group_correctness_scores`) at the 2/3
        criterion and at 1 (exact groups), over this evaluator's frames."""
        edges_mask = np.asarray(edges_mask, dtype=bool)
        frames = []
        for idx, persons, true in self.frames:
            e = edges_mask[idx]
            frames.append((connected_groups(persons, zip(self.ta[idx][e].tolist(), self.tb[idx][e].tolist())), true))
        return {"group_correctness_f1_2of3": group_correctness_scores(frames, 2 / 3)["group_f1"],
                "group_correctness_f1_1": group_correctness_scores(frames, 1.0)["group_f1"]}

    def scores(self, edges_mask: np.ndarray, iou: float = 0.5) -> dict[str, float]:
        """membership_accuracy (micro over persons) and group_f1 (groups of >= 2 members, IoU >= iou)."""
        edges_mask = np.asarray(edges_mask, dtype=bool)
        correct = tp = n_pred = n_true = 0
        for k, (idx, _, _) in enumerate(self.frames):
            c, t, p, g = self._frame_counts(k, edges_mask[idx], iou)
            correct += c
            tp += t
            n_pred += p
            n_true += g
        return {
            "membership_accuracy": correct / max(self.n_persons, 1),
            "group_f1": 1.0 if n_pred + n_true == 0 else 2 * tp / (n_pred + n_true),
        }


def pair_scores(prob: np.ndarray, target: np.ndarray, threshold: float, ranking: np.ndarray | None = None
                ) -> dict[str, float]:
    """Pair precision, recall, F1 of ``prob >= threshold`` and threshold-free average precision (torchmetrics),
    the latter of ``ranking`` where given (the pairs' own probabilities, when ``prob`` are grouped ones). The
    pairs are decided here, in float64 and with ``>=`` as every decision of pairint is: torchmetrics' own
    threshold is ``>`` on float32, which differs for a probability on the threshold (isotonic plateaus)."""
    prob = np.asarray(prob, dtype=np.float64)
    if len(prob) == 0:
        raise ValueError("nothing to score: no pair (no frame with two or more persons)")
    decided = torch.as_tensor(prob >= threshold, dtype=torch.float32)
    t = torch.as_tensor(np.asarray(target), dtype=torch.long)
    out = {
        "pair_precision": float(binary_precision(decided, t, threshold=0.5)),
        "pair_recall": float(binary_recall(decided, t, threshold=0.5)),
        "pair_f1": float(binary_f1_score(decided, t, threshold=0.5)),
    }
    # the ranking in float64: float32 ties the confident probabilities above 1 - 6e-8 (a sharp calibration)
    r = torch.as_tensor(prob if ranking is None else np.asarray(ranking), dtype=torch.float64)
    out["pair_ap"] = float(binary_average_precision(r, t)) if t.any() else float("nan")
    return out


def expected_calibration_error(prob: np.ndarray, target: np.ndarray, n_bins: int = 15) -> float:
    """ECE: the mean |observed frequency - mean probability| over equal-width probability bins, weighted by
    the bins' share of the rows (torchmetrics' binary calibration error, L1 norm)."""
    if len(prob) == 0:
        return float("nan")
    return float(binary_calibration_error(torch.as_tensor(np.asarray(prob), dtype=torch.float32).clamp(0, 1),
                                          torch.as_tensor(np.asarray(target), dtype=torch.long), n_bins=n_bins))


THRESHOLD_OBJECTIVES = ("membership_accuracy", "pair_f1", "group_f1")  # as conf's threshold.objective check


def best_threshold(
    evaluator: GroupEvaluator, prob: np.ndarray, target: np.ndarray, grid: Sequence[float], objective: str
) -> tuple[float, dict[str, float]]:
    """The grid threshold that maximises ``objective`` (membership_accuracy or pair_f1); ties -> the lower
    threshold (recall first, as the paper wants from Stage 1)."""
    if objective not in THRESHOLD_OBJECTIVES:
        raise ValueError(f"threshold.objective={objective!r} must be one of {list(THRESHOLD_OBJECTIVES)}")
    if len(grid) == 0:
        raise ValueError("threshold.grid=[] must list at least one threshold")
    best_t, best_v, best_s = None, -np.inf, {}
    for t in sorted(float(x) for x in grid):
        s = pair_scores(prob, target, t) if objective.startswith("pair") else {}
        s.update(evaluator.scores(prob >= t))
        if s[objective] > best_v + 1e-12:
            best_t, best_v, best_s = t, s[objective], s
    return best_t, best_s


# ------------------------------------------------------------------------------------------------------
# Group correctness (the F-formation / DANTE / T-DANTE protocol used on ETH/UCY)


def _check_criterion(criterion: float) -> float:
    criterion = float(criterion)
    if not 0.5 < criterion <= 1.0:
        # Above 1/2 a true group can match at most one predicted group (and vice versa), so counts are
        # well defined; at or below 1/2 two disjoint predictions could both "match" one true group.
        raise ValueError(f"group match criterion T must be in (0.5, 1], got {criterion}")
    return criterion


def group_correctness(pred: Sequence[set[int]], true: Sequence[set[int]], criterion: float) -> tuple[int, int, int]:
    """(matched, n_pred, n_true) over the groups of two or more members of one frame.

    A predicted group P matches a true group G when |P n G| >= T * max(|P|, |G|): at least a fraction T
    of the larger of the two agree (T = 2/3 is the usual criterion, T = 1 an exact match). This is the
    definition of the DANTE / T-DANTE evaluation (github ADA-research/context-group-detection); singletons
    are neither predicted nor true groups.
    """
    t = _check_criterion(criterion)
    p2 = [set(p) for p in pred if len(p) >= 2]
    g2 = [set(g) for g in true if len(g) >= 2]
    matched = 0
    for g in g2:
        if any(len(p & g) >= t * max(len(p), len(g)) - 1e-9 for p in p2):
            matched += 1
    return matched, len(p2), len(g2)


def frame_group_precision_recall(pred: Sequence[set[int]], true: Sequence[set[int]], criterion: float) -> tuple[float, float]:
    """Group precision and recall of one frame, with the protocol's conventions for empty frames: no
    predicted and no true group -> (1, 1); predictions but no true group -> (0, 1); true groups but no
    prediction -> (1, 0)."""
    matched, n_pred, n_true = group_correctness(pred, true, criterion)
    if n_pred == 0 and n_true == 0:
        return 1.0, 1.0
    if n_true == 0:
        return 0.0, 1.0
    if n_pred == 0:
        return 1.0, 0.0
    return matched / n_pred, matched / n_true


def group_correctness_scores(frames: Sequence[tuple[Sequence[set[int]], Sequence[set[int]]]],
                             criterion: float) -> dict[str, float]:
    """Group correctness over frames of (predicted groups, true groups), as the protocol computes it:
    precision and recall per frame, averaged over frames, and F1 of the two averages (``group_f1``).
    ``micro_f1`` pools the match counts over frames instead (frames without any group then count for
    nothing) and is given for comparison."""
    if not frames:
        raise ValueError("group correctness needs at least one frame")
    prec = rec = 0.0
    matched = n_pred = n_true = 0
    for pred, true in frames:
        p, r = frame_group_precision_recall(pred, true, criterion)
        prec, rec = prec + p, rec + r
        m, np_, nt = group_correctness(pred, true, criterion)
        matched, n_pred, n_true = matched + m, n_pred + np_, n_true + nt
    prec, rec = prec / len(frames), rec / len(frames)
    return {
        "group_precision": prec,
        "group_recall": rec,
        "group_f1": 0.0 if prec + rec == 0 else 2 * prec * rec / (prec + rec),
        "micro_f1": 1.0 if n_pred + n_true == 0 else 2 * matched / (n_pred + n_true),
        "n_frames": float(len(frames)),
    }
