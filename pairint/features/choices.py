"""The ``auto`` choices of the Stage 2 features section, made in one place: with frames (video) box geometry,
optical flow and the person-motion cues; from boxes alone (CAVIAR's ground truth) track motion without
them. ``resolve_motion`` makes them from ``data.has_frames`` before a run; a featurizer or parser that
meets a still unresolved ``auto`` runs where frames are at hand, so the default is ``frames=True``."""

from __future__ import annotations

from collections.abc import Mapping


def resolved_auto(features: Mapping, frames: bool = True) -> dict:
    """``features`` (a plain mapping) with ``set``, ``motion`` and ``person_motion.enabled`` chosen where
    they say ``auto``. Box geometry identifies a CAVIAR clip rather than its interaction, and from boxes alone
    the person cues without the ground-plane check cost 6 points of macro F1 under leave-one-clip-out (82.0
    against 87.9 per frame, seeds 42 / 59 / 108; docs/results.md, "CAVIAR walking vs standing")."""
    out = dict(features)
    if str(out.get("set")) == "auto":
        out["set"] = "both" if frames else "motion"
    if str(out.get("motion")) == "auto":
        out["motion"] = "flow" if frames else "track"
    person = out.get("person_motion")
    if isinstance(person, Mapping) and str(person.get("enabled")) == "auto":
        out["person_motion"] = {**person, "enabled": frames}
    return out
