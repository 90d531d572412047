"""The JRDB social label dict of a simulated scene."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pairint.data.synthetic.config import EVENT_LABELS, SECOND_KEY, TOGETHER

if TYPE_CHECKING:
    from pairint.data.synthetic.motion import SimScene


def box_noise(sim: SimScene) -> dict[int, np.ndarray]:
    """Per track, (T, 4) offsets of the labelled box edges (left, top, right, bottom) in box widths (left,
    right) and heights (top, bottom): what
    a detector or a human annotator adds to the exact projection. ``box_noise.white`` is the per-frame
    spread, ``box_noise.drift`` a slow AR(1) wander with a ``box_noise.drift_s`` time constant; zeros when
    ``box_noise`` is absent. Images are drawn from the exact figures; only the labels carry the noise."""
    cfg = (sim.params or {}).get("box_noise") or {}
    white, drift = float(cfg.get("white", 0.0)), float(cfg.get("drift", 0.0))
    T = len(sim.times)
    if white <= 0 and drift <= 0:
        return {}
    rng = np.random.default_rng([int(sim.params.get("seed", 0)), int(sim.index), 11])
    dt = float(np.median(np.diff(sim.times))) if T > 1 else 1.0
    keep = math.exp(-dt / max(float(cfg.get("drift_s", 1.0)), 1e-6))
    out = {}
    for a in sorted(sim.agents, key=lambda a: a.track_id):
        slow = np.zeros((T, 4))
        step = rng.normal(0.0, drift * math.sqrt(1 - keep**2), (T, 4))
        slow[0] = rng.normal(0.0, drift, 4)
        for k in range(1, T):
            slow[k] = keep * slow[k - 1] + step[k]
        out[a.track_id] = slow + rng.normal(0.0, white, (T, 4))
    return out


def noisy_box(box, offsets, width: float, height: float, min_px: float) -> list[float]:
    """``box`` with its edges moved by ``offsets``, kept inside the image and at least ``min_px`` (or its own
    size, if smaller) on each side, as the exact boxes are."""
    x, y, w, h = box
    # horizontal edges jitter with the box width, vertical ones with its height
    left, right = float(offsets[0]) * w, float(offsets[2]) * w
    top, bottom = float(offsets[1]) * h, float(offsets[3]) * h
    x0, y0 = min(max(x + left, 0.0), width), min(max(y + top, 0.0), height)
    x1, y1 = min(max(x + w + right, 0.0), width), min(max(y + h + bottom, 0.0), height)
    min_w, min_h = min(float(min_px), w), min(float(min_px), h)
    if x1 - x0 < min_w:  # noise never collapses a box: keep the exact one's extent along that axis
        x0, x1 = x, x + w
    if y1 - y0 < min_h:
        y0, y1 = y, y + h
    return [x0, y0, x1 - x0, y1 - y0]


def scene_labels(sim: SimScene) -> dict:
    """The scene's JRDB social label JSON: ``{"labels": {"<stem>.jpg": [person entries]}}``; boxes carry
    the configured annotation noise (:func:`box_noise`)."""
    agents = {a.track_id: a for a in sim.agents}
    noise = box_noise(sim)
    labels = {}
    for k, (stem, figs) in enumerate(zip(sim.stems, sim.figures)):
        by_id = {f.track_id: f for f in figs}
        size = (sim.camera.width, sim.camera.height, float(sim.params.get("min_box_px", 0)))
        boxes = {tid: (noisy_box(f.box, noise[tid][k], *size) if tid in noise else list(f.box))
                 for tid, f in by_id.items()}
        entries = []
        for tid in sorted(by_id):
            fig, ag = by_id[tid], agents[tid]
            x, y, w, h = boxes[tid]
            action = {ag.action_at(k): 1}
            if ag.group in sim.conversation and sim.group_type_at(ag.group, k) in TOGETHER:
                action["talking"] = 1  # not while its group forms, breaks up or is apart
            inter = []
            for other in sorted(by_id):
                if other == tid or ag.group < 0 or agents[other].group != ag.group:
                    continue  # only pairs inside one group interact
                kind = sim.group_type_at(ag.group, k)
                mode = sim.listing[(min(tid, other), max(tid, other))]
                if kind is None or (mode == "lower" and tid > other) or (mode == "higher" and tid < other):
                    continue  # not (yet, or any more) together, or listed on the partner's entry only
                if kind in EVENT_LABELS:  # forming or breaking up: together, without a type
                    keys = {EVENT_LABELS[kind]: 1}
                else:
                    keys = {TOGETHER[kind]: 1}
                    if ag.group in sim.conversation:
                        keys[SECOND_KEY] = 1  # second key after the type, as JRDB lists them
                inter.append({"pair": f"pedestrian:{other}", "box_pair": boxes[other], "inter_labels": keys})
            entries.append({
                "label_id": f"pedestrian:{tid}",
                "box": [x, y, w, h],
                "attributes": {
                    "occlusion": fig.occlusion,
                    "truncated": "true" if fig.truncated else "false",
                    "area": int(round(w * h)),
                    "interpolated": "false",
                    "no_eval": "false",
                },
                "action_label": action,
                "H-interaction": inter,
            })
        labels[f"{stem}.jpg"] = entries
    return {"labels": labels}
