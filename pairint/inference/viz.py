"""Annotated frames for ``pairint infer``: person boxes with track ids, the together-pairs as edges and each
group's outline, coloured by interaction type, and a legend. Colours and sizes come from ``conf/infer.yaml``
(``viz:``)."""

from __future__ import annotations

import cv2
import numpy as np

from pairint.data.schema import INTERACTION_TYPES


def _bgr(values) -> tuple[int, int, int]:
    b, g, r = (int(v) for v in values)
    return b, g, r


class FrameDrawer:
    """Draws a :class:`pairint.inference.pipeline.FrameResult` onto a copy of its frame."""

    def __init__(self, cfg) -> None:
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

    def color(self, kind: str | None) -> tuple[int, int, int]:
        return self.type_colors.get(kind, self.untyped) if kind else self.untyped

    def draw(self, image: np.ndarray, result) -> np.ndarray:
        canvas = np.ascontiguousarray(image).copy()
        boxes = {int(t): b for t, b in zip(result.track_ids, result.boxes)}
        font = cv2.FONT_HERSHEY_SIMPLEX
        for g in result.groups:
            pts = []
            for m in g.members:
                x, y, w, h = boxes[m]
                px, py = self.group_padding * w, self.group_padding * h
                pts += [(x - px, y - py), (x + w + px, y - py), (x + w + px, y + h + py), (x - px, y + h + py)]
            hull = cv2.convexHull(np.round(np.asarray(pts)).astype(np.int32))
            color = self.color(g.type)
            cv2.polylines(canvas, [hull], True, color, self.thickness + 1, cv2.LINE_AA)
            top = hull[:, 0, :][np.argmin(hull[:, 0, 1])]
            label = f"{g.group_id} {g.type or '?'}"
            cv2.putText(canvas, label, (int(top[0]), max(12, int(top[1]) - 4)), font, self.font_scale, color,
                        max(1, self.thickness - 1), cv2.LINE_AA)
        for p in result.pairs:
            if not p.together:
                continue
            (xa, ya, wa, ha), (xb, yb, wb, hb) = boxes[p.track_a], boxes[p.track_b]
            a = (int(round(xa + wa / 2)), int(round(ya + ha / 2)))
            b = (int(round(xb + wb / 2)), int(round(yb + hb / 2)))
            cv2.line(canvas, a, b, self.color(p.type), max(1, int(round(self.thickness * 2 * p.probability))),
                     cv2.LINE_AA)
        for tid, (x, y, w, h) in boxes.items():
            g = result.group_of(tid)
            color = self.color(g.type) if g is not None else self.person
            p1, p2 = (int(round(x)), int(round(y))), (int(round(x + w)), int(round(y + h)))
            cv2.rectangle(canvas, p1, p2, color, self.thickness)
            cv2.putText(canvas, str(tid), (p1[0] + 2, p1[1] + int(14 * self.font_scale / 0.5)), font,
                        self.font_scale, color, max(1, self.thickness - 1), cv2.LINE_AA)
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
