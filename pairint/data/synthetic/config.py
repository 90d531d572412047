"""The generator config (``data.generator``): validation, hash, names, random draws; shared constants."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pairint.data.schema import INTERACTION_TYPES, DataError

# Bump when the output of the same config changes, so ensure_demo_scenes regenerates old folders.
GENERATOR_VERSION = "1"
MARKER = ".complete"
LABELS_DIR = Path("labels/labels_2d_activity_social_stitched")
IMAGES_DIR = Path("images/image_stitched")
TOGETHER = {t: f"{t} together" for t in INTERACTION_TYPES}
SECOND_KEY = "conversation"
OCCLUSION_NAMES = ("Fully_visible", "Mostly_visible", "Severely_occluded", "Fully_occluded")

REQUIRED_KEYS = (
    "seed n_scenes frames_per_scene width height base_fps fps_choices camera_height_m hfov_deg tilt_deg "
    "ego_motion ego_motion_prob ego_kinds pan_deg_s forward_mps wobble_deg wobble_hz groups_per_scene "
    "group_size group_types group_spacing_m min_group_separation_m conversation_prob singles_per_scene "
    "single_kinds pass_offset_m loner_offset_m bench_gap_m pair_listing person_height_m walking_speed_mps "
    "distance_m lateral_frac occlusion_levels min_box_px near_m texture_px_per_m texture_size_px fog_m "
    "jpeg_quality workers"
).split()


def _params(gen_cfg) -> dict:
    """The generator section as a plain dict; a missing key is a DataError naming it."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(gen_cfg, DictConfig):
        gen_cfg = OmegaConf.to_container(gen_cfg, resolve=True)
    if not isinstance(gen_cfg, Mapping):
        raise DataError(f"data.generator must be a mapping, got {type(gen_cfg).__name__}")
    p = dict(gen_cfg)
    missing = [k for k in REQUIRED_KEYS if k not in p]
    if missing:
        raise DataError(f"data.generator (conf/data/demo.yaml): missing keys {missing}")
    for fps in p["fps_choices"]:
        if fps <= 0 or p["base_fps"] % fps:
            raise DataError(f"data.generator.fps_choices: {fps} does not divide base_fps={p['base_fps']}")
    if not 0 < min(p["hfov_deg"]) <= max(p["hfov_deg"]) < 170:
        raise DataError(f"data.generator.hfov_deg: need 0 < fov < 170 degrees (a pinhole camera), got {p['hfov_deg']}")
    if p["n_scenes"] < 0 or p["frames_per_scene"] < 1 or p["width"] < 16 or p["height"] < 16:
        raise DataError("data.generator: need n_scenes >= 0, frames_per_scene >= 1, width/height >= 16")
    unknown = set(p["group_types"]) - set(INTERACTION_TYPES)
    if unknown:
        raise DataError(f"data.generator.group_types: unknown types {sorted(unknown)}; known {INTERACTION_TYPES}")
    bad = set(p["single_kinds"]) - {"passer", "parallel", "loner", "bench_stranger"}
    if bad:
        raise DataError(f"data.generator.single_kinds: unknown kinds {sorted(bad)}")
    bad = set(p["ego_kinds"]) - {"pan", "forward", "wobble"}
    if bad or not p["ego_kinds"]:
        raise DataError(f"data.generator.ego_kinds: need a non-empty subset of pan/forward/wobble, "
                        f"got {p['ego_kinds']}")
    bad = set(p["pair_listing"]) - {"both", "lower", "higher"}
    if bad:
        raise DataError(f"data.generator.pair_listing: unknown modes {sorted(bad)}")
    return p


def config_hash(gen_cfg) -> str:
    """Hash of the generator config and version: the marker's key for reusing a generated folder."""
    p = _params(gen_cfg)
    p.pop("workers")  # how many processes made the files does not change them
    blob = json.dumps({"version": GENERATOR_VERSION, "generator": p}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def scene_name(index: int) -> str:
    return f"demo_{index:03d}"


def _uniform(rng, lo_hi) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


def _int_range(rng, lo_hi) -> int:
    lo, hi = lo_hi
    return int(rng.integers(lo, hi + 1))


def _choice(rng, weights: Mapping) -> str:
    keys = sorted(weights)
    w = np.asarray([float(weights[k]) for k in keys])
    if w.sum() <= 0:
        raise DataError(f"data.generator: weights {dict(weights)} sum to zero")
    return keys[int(rng.choice(len(keys), p=w / w.sum()))]
