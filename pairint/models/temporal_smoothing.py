"""Temporal evidence of a pair: the causal mean of its interaction probability over the last seconds of the
same two tracks. The offline function (pair tables) and the streaming class (robots, one frame at a time)
compute the same thing; a test holds them equal."""

from __future__ import annotations

from collections import deque

import numpy as np


def _pair_axis(scene, time, track_a, track_b, values, window_s: float):
    """Rows sorted by (scene, pair, time) on one axis where each pair's run of rows lies more than a window
    from every other run, so one searchsorted finds a window of a pair's rows: (order, axis, cumulative sum of
    the sorted values with a leading 0)."""
    time = np.asarray(time, dtype=np.float64)
    order = np.lexsort((time, track_b, track_a, scene))
    v, t = values[order], time[order]
    key = np.stack([scene[order], track_a[order], track_b[order]], 1)
    run = np.cumsum(np.r_[True, np.any(key[1:] != key[:-1], axis=1)]) - 1  # id of each pair's run of rows
    span = (t.max() - t.min()) + 2 * window_s + 1.0
    return order, run * span + (t - t.min()), np.r_[0.0, np.cumsum(v)]


def _unsorted(order: np.ndarray, smoothed: np.ndarray) -> np.ndarray:
    out = np.empty_like(smoothed)
    out[order] = smoothed
    return out


def causal_pair_smoothing(
    scene: np.ndarray, time: np.ndarray, track_a: np.ndarray, track_b: np.ndarray, values: np.ndarray, window_s: float
) -> np.ndarray:
    """Mean of ``values`` over the rows of the same two tracks in the last ``window_s`` seconds, this frame
    included and nothing from the future: the temporal evidence of a pair. ``window_s <= 0``: unchanged."""
    values = np.asarray(values, dtype=np.float64)
    if window_s <= 0 or len(values) == 0:
        return values.copy()
    order, axis, csum = _pair_axis(scene, time, track_a, track_b, values, window_s)
    lo = np.searchsorted(axis, axis - window_s + 1e-9, side="left")
    i = np.arange(len(values))
    return _unsorted(order, (csum[i + 1] - csum[lo]) / (i + 1 - lo))


def centered_pair_smoothing(
    scene: np.ndarray, time: np.ndarray, track_a: np.ndarray, track_b: np.ndarray, values: np.ndarray, window_s: float
) -> np.ndarray:
    """Offline twin of :func:`causal_pair_smoothing` for recorded video: the mean of ``values`` over the rows
    of the same two tracks within ``window_s / 2`` seconds before AND after each row (future frames used).
    Never for streaming. ``window_s <= 0``: unchanged."""
    values = np.asarray(values, dtype=np.float64)
    if window_s <= 0 or len(values) == 0:
        return values.copy()
    order, axis, csum = _pair_axis(scene, time, track_a, track_b, values, window_s)
    half = window_s / 2.0
    lo = np.searchsorted(axis, axis - half - 1e-9, side="left")
    hi = np.searchsorted(axis, axis + half + 1e-9, side="right")
    return _unsorted(order, (csum[hi] - csum[lo]) / (hi - lo))


def offline_window_s(temporal) -> float:
    """A ``temporal`` section's ``offline_window_s``: the centred window of the offline scores (0 or absent:
    none), for Stage 1 and Stage 2 alike."""
    return float((temporal or {}).get("offline_window_s") or 0.0)


class StreamingPairSmoother:
    """Frame-by-frame twin of :func:`causal_pair_smoothing`, in bounded memory: a pair's history holds only
    its last ``window_s`` seconds and pairs not seen for that long are forgotten."""

    def __init__(self, window_s: float):
        self.window_s = float(window_s)
        self._hist: dict[tuple[int, int], deque] = {}

    def __len__(self) -> int:
        return len(self._hist)

    def update(self, time: float, track_a, track_b, values) -> np.ndarray:
        values = np.asarray(values, dtype=np.float64)
        if self.window_s <= 0:
            return values.copy()
        out = np.empty_like(values)
        for k, (a, b, v) in enumerate(zip(np.asarray(track_a).tolist(), np.asarray(track_b).tolist(), values.tolist())):
            h = self._hist.setdefault((a, b) if a < b else (b, a), deque())
            h.append((time, v))
            # the newest value always stays (at huge times time - window_s can round to time itself)
            while len(h) > 1 and h[0][0] <= time - self.window_s + 1e-9:
                h.popleft()
            out[k] = sum(x for _, x in h) / len(h)
        stale = [key for key, h in self._hist.items() if h[-1][0] <= time - self.window_s + 1e-9]
        for key in stale:
            del self._hist[key]
        return out
