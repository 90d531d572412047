"""The JRDB social label dict of a simulated scene."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pairint.data.synthetic.config import SECOND_KEY, TOGETHER

if TYPE_CHECKING:
    from pairint.data.synthetic.motion import SimScene


def scene_labels(sim: SimScene) -> dict:
    """The scene's JRDB social label JSON: ``{"labels": {"<stem>.jpg": [person entries]}}``."""
    agents = {a.track_id: a for a in sim.agents}
    labels = {}
    for k, (stem, figs) in enumerate(zip(sim.stems, sim.figures)):
        by_id = {f.track_id: f for f in figs}
        entries = []
        for tid in sorted(by_id):
            fig, ag = by_id[tid], agents[tid]
            x, y, w, h = fig.box
            action = {ag.action_at(k): 1}
            if ag.group in sim.conversation:
                action["talking"] = 1
            inter = []
            for other in sorted(by_id):
                if other == tid or ag.group < 0 or agents[other].group != ag.group:
                    continue  # only pairs inside one group interact
                kind = sim.group_type_at(ag.group, k)
                mode = sim.listing[(min(tid, other), max(tid, other))]
                if (mode == "lower" and tid > other) or (mode == "higher" and tid < other):
                    continue
                keys = {TOGETHER[kind]: 1}
                if ag.group in sim.conversation:
                    keys[SECOND_KEY] = 1  # second key after the type, as JRDB lists them
                inter.append({"pair": f"pedestrian:{other}", "box_pair": list(by_id[other].box), "inter_labels": keys})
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
