"""Annotated frames for ``pairint infer``: person boxes with track ids, the together-pairs as edges and each
group's outline, coloured by interaction type, and a legend. Ids and labels sit on filled backgrounds sized to
their box and kept inside the frame; a type is shown once it has held for ``viz.type_hold_frames`` frames (so
a walking pair does not flicker to standing for one frame). Colours and sizes come from ``conf/infer.yaml``
(``viz:``)."""

from __future__ import annotations

import cv2
import numpy as np

from pairint.data.panorama import seam_period, wrapped_offset
from pairint.data.schema import INTERACTION_TYPES


def _bgr(values) -> tuple[int, int, int]:
    b, g, r = (int(v) for v in values)
    return b, g, r


class StableLabels:
    """Hysteresis for labels that flicker: per key, the label shown changes only once a new label has been
    observed ``hold_frames`` frames in a row (``None``, not known, counts as a label too). Until a first label
    has held that long, ``None`` is shown."""

    def __init__(self, hold_frames: int) -> None:
        if int(hold_frames) < 1:
            raise ValueError(f"viz.type_hold_frames must be >= 1, got {hold_frames}")
        self.hold_frames = int(hold_frames)
        self._state: dict = {}  # key -> (shown, candidate, frames the candidate has held)

    def update(self, key, label):
        shown, candidate, run = self._state.get(key, (None, None, 0))
        run = run + 1 if label == candidate else 1
        candidate = label
        if run >= self.hold_frames:
            shown = candidate
        self._state[key] = (shown, candidate, run)
        return shown

    def keep_only(self, keys) -> None:
        """Forget the keys not seen this frame (a group or pair that ended starts afresh)."""
        keys = set(keys)
        self._state = {k: v for k, v in self._state.items() if k in keys}


def _text_color(bg: tuple[int, int, int]) -> tuple[int, int, int]:
    b, g, r = bg
    return (0, 0, 0) if 0.114 * b + 0.587 * g + 0.299 * r > 140 else (255, 255, 255)


def draw_label(canvas: np.ndarray, text: str, x: float, y: float, color, scale: float, thickness: int = 1,
               above: bool = True) -> tuple[int, int, int, int]:
    """``text`` on a filled ``color`` box whose bottom-left is near (x, y) (``above``: the box ends at y, else
    it starts at y), moved so that it stays inside the frame. Returns the box (x0, y0, x1, y1)."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    height, width = canvas.shape[:2]
    while True:  # shrink a label wider than the frame
        (tw, th), base = cv2.getTextSize(text, font, scale, thickness)
        pad = max(1, int(round(3 * scale)))
        w, h = tw + 2 * pad, th + base + 2 * pad
        if w <= width or scale <= 0.25:
            break
        scale *= 0.85
    x0 = int(round(min(max(x, 0), max(width - w, 0))))
    y0 = int(round(y - h if above else y))
    y0 = min(max(y0, 0), max(height - h, 0))
    cv2.rectangle(canvas, (x0, y0), (x0 + w, y0 + h), color, -1)
    cv2.putText(canvas, text, (x0 + pad, y0 + pad + th), font, scale, _text_color(color), thickness, cv2.LINE_AA)
    return x0, y0, x0 + w, y0 + h


def _copies(xs: np.ndarray, period: float | None) -> list[float]:
    """Horizontal shifts to draw a shape at: itself, and on a panorama once more a period over wherever it
    runs past the left or right edge."""
    if period is None:
        return [0.0]
    return [0.0] + ([period] if float(np.min(xs)) < 0 else []) + ([-period] if float(np.max(xs)) >= period else [])


class FrameDrawer:
    """Draws a :class:`pairint.inference.pipeline.FrameResult` onto a copy of its frame."""

    def __init__(self, cfg, panoramic: bool = False) -> None:
        self.panoramic = bool(panoramic)  # a 360-degree image: groups and pairs across the seam are drawn unwrapped
        colors = cfg.colors
        missing = [t for t in INTERACTION_TYPES if t not in colors]
        if missing:
            raise ValueError(f"viz.colors needs a colour for every interaction type; missing {missing}")
        self.type_colors = {t: _bgr(colors[t]) for t in INTERACTION_TYPES}
        self.untyped = _bgr(cfg.untyped_color)
        self.person = _bgr(cfg.person_color)
        self.thickness = int(cfg.thickness)
        self.font_scale = float(cfg.font_scale)
        self.group_padding = float(cfg.group_padding)
        self.legend = bool(cfg.legend)
        hold = int(cfg.get("type_hold_frames", 1))
        self.group_types = StableLabels(hold)
        self.pair_types = StableLabels(hold)

    def label_scale(self, box_w: float, box_h: float) -> float:
        """Font scale for a label of a box this size: larger for near people, within 0.5x..1.6x font_scale."""
        return self.font_scale * float(np.clip(min(box_w, box_h * 0.5) / 40.0, 0.5, 1.6))

    def color(self, kind: str | None) -> tuple[int, int, int]:
        return self.type_colors.get(kind, self.untyped) if kind else self.untyped

    def draw(self, image: np.ndarray, result) -> np.ndarray:
        canvas = np.ascontiguousarray(image).copy()
        boxes = {int(t): b for t, b in zip(result.track_ids, result.boxes)}
        # the types shown: each held for type_hold_frames frames (hysteresis), per group id and per pair
        group_type = {g.group_id: self.group_types.update(g.group_id, g.type) for g in result.groups}
        self.group_types.keep_only(group_type)
        pair_type = {(p.track_a, p.track_b): self.pair_types.update((p.track_a, p.track_b), p.type)
                     for p in result.pairs if p.together}
        self.pair_types.keep_only(pair_type)
        period = seam_period(canvas.shape[1], self.panoramic)
        for g in result.groups:
            pts = []
            ref = boxes[g.members[0]][0] + boxes[g.members[0]][2] / 2
            for m in g.members:
                x, y, w, h = boxes[m]
                # whole periods that bring the member nearest the first (none on an ordinary image)
                x += float(wrapped_offset(x + w / 2, ref, period)) - (x + w / 2 - ref)
                px, py = self.group_padding * w, self.group_padding * h
                pts += [(x - px, y - py), (x + w + px, y - py), (x + w + px, y + h + py), (x - px, y + h + py)]
            hull = cv2.convexHull(np.round(np.asarray(pts)).astype(np.int32))
            kind = group_type[g.group_id]
            color = self.color(kind)
            for shift in _copies(hull[:, 0, 0], period):  # the part beyond an edge shows at the other
                cv2.polylines(canvas, [hull + np.array([shift, 0], np.int32)], True, color, self.thickness + 1,
                              cv2.LINE_AA)
            x0, y0 = hull[:, 0, :].min(0)
            x0 = int(x0 % period) if period and not 0 <= x0 < period else x0
            mean_w = float(np.mean([boxes[m][2] for m in g.members]))
            mean_h = float(np.mean([boxes[m][3] for m in g.members]))
            # above the outline (moved inside the frame when there is no room), never over the members' boxes
            draw_label(canvas, f"{g.group_id} {kind or '?'}", x0, y0 - self.thickness, color,
                       self.label_scale(mean_w, mean_h), max(1, self.thickness - 1))
        for p in result.pairs:
            if not p.together:
                continue
            (xa, ya, wa, ha), (xb, yb, wb, hb) = boxes[p.track_a], boxes[p.track_b]
            ca, cb = xa + wa / 2, xb + wb / 2
            cb += float(wrapped_offset(cb, ca, period)) - (cb - ca)  # across the seam: the short way round
            for shift in _copies(np.array([ca, cb]), period):
                a = (int(round(ca + shift)), int(round(ya + ha / 2)))
                b = (int(round(cb + shift)), int(round(yb + hb / 2)))
                cv2.line(canvas, a, b, self.color(pair_type[(p.track_a, p.track_b)]),
                         max(1, int(round(self.thickness * 2 * p.probability))), cv2.LINE_AA)
        for tid, (x, y, w, h) in boxes.items():
            g = result.group_of(tid)
            color = self.color(group_type[g.group_id]) if g is not None else self.person
            p1, p2 = (int(round(x)), int(round(y))), (int(round(x + w)), int(round(y + h)))
            cv2.rectangle(canvas, p1, p2, color, self.thickness)
            draw_label(canvas, str(tid), x, y, color, self.label_scale(w, h), 1, above=False)
        if self.legend:
            self._legend(canvas, result)
        return canvas

    def _legend(self, canvas: np.ndarray, result) -> None:
        font = cv2.FONT_HERSHEY_SIMPLEX
        rows = [(f"{t} together", self.type_colors[t]) for t in INTERACTION_TYPES]
        rows += [("together, type pending", self.untyped), ("person", self.person)]
        line = int(round(22 * self.font_scale / 0.5))
        width = int(round(210 * self.font_scale / 0.5))
        height = line * (len(rows) + 1) + 6
        overlay = canvas.copy()
        cv2.rectangle(overlay, (4, 4), (4 + width, 4 + height), (0, 0, 0), -1)
        cv2.addWeighted(overlay, 0.55, canvas, 0.45, 0, dst=canvas)
        cv2.putText(canvas, f"frame {result.index}  t={result.time:.2f}s", (10, 4 + line - 6), font,
                    self.font_scale, (255, 255, 255), 1, cv2.LINE_AA)
        for k, (text, color) in enumerate(rows, start=1):
            y = 4 + line * (k + 1) - 6
            cv2.rectangle(canvas, (10, y - line + 10), (28, y), color, -1)
            cv2.putText(canvas, text, (34, y), font, self.font_scale, (255, 255, 255), 1, cv2.LINE_AA)
