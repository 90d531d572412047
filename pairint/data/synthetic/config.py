"""The generator config (``data.generator``): validation, hash, names, random draws; shared constants."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pairint.data.schema import INTERACTION_TYPES, DataError

# Bump when the output of the same config changes, so ensure_demo_scenes regenerates old folders.
GENERATOR_VERSION = "4"  # 3: annotation noise on the labelled boxes (box_noise); 4: noisy boxes kept inside the image
MARKER = ".complete"
LABELS_DIR = Path("labels/labels_2d_activity_social_stitched")
IMAGES_DIR = Path("images/image_stitched")
TOGETHER = {t: f"{t} together" for t in INTERACTION_TYPES}
SECOND_KEY = "conversation"
OCCLUSION_NAMES = ("Fully_visible", "Mostly_visible", "Severely_occluded", "Fully_occluded")

TRUTH_DIR = Path("truth")  # per-scene ground truth sidecars (metres, seconds): not part of the JRDB format
SCENE_INFO_DIR = Path("scene_info")  # per-scene image size and projection, read by the JRDB reader
SINGLE_KINDS = ("passer", "parallel", "loner", "bench_stranger", "radial", "slow", "stop_go")
EGO_KINDS = ("pan", "forward", "wobble")
MOVING_MPS = 0.2  # a walker slower than this (a stop-and-go walker pausing) counts as standing in that frame

REQUIRED_KEYS = (
    "seed preset presets n_scenes frames_per_scene width height render base_fps camera_profiles ego_motion "
    "pan_deg_s forward_mps wobble_deg wobble_hz groups_per_scene group_size group_types group_spacing_m "
    "min_group_separation_m conversation_prob stop_go_group_prob pause_s turn_prob singles_per_scene single_kinds "
    "pass_offset_m loner_offset_m bench_gap_m pair_listing person_height_m walking_speed_mps slow_speed_mps "
    "lateral_frac occlusion_levels min_box_px near_m texture_px_per_m texture_size_px fog_m jpeg_quality workers"
).split()
PROFILE_KEYS = "weight panoramic height_m tilt_deg hfov_deg sizes fps_choices ego_motion_prob ego_kinds distance_m".split()


def _params(gen_cfg) -> dict:
    """The generator section as a plain dict, its preset applied (a preset's keys replace the generator's own);
    a missing or bad key is a DataError naming it."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(gen_cfg, DictConfig):
        gen_cfg = OmegaConf.to_container(gen_cfg, resolve=True)
    if not isinstance(gen_cfg, Mapping):
        raise DataError(f"data.generator must be a mapping, got {type(gen_cfg).__name__}")
    p = dict(gen_cfg)
    missing = [k for k in REQUIRED_KEYS if k not in p]
    if missing:
        raise DataError(f"data.generator (conf/data/demo.yaml): missing keys {missing}")
    presets = p["presets"]  # kept: applying a preset twice changes nothing
    if p["preset"] not in (presets or {}):
        raise DataError(f"data.generator.preset={p['preset']!r}: not one of data.generator.presets "
                        f"{sorted(presets or {})}")
    chosen = dict(presets[p["preset"]] or {})
    unknown = sorted(set(chosen) - set(p))
    if unknown:
        raise DataError(f"data.generator.presets.{p['preset']}: unknown generator keys {unknown}")
    p.update(chosen)
    if p["n_scenes"] < 0 or p["frames_per_scene"] < 1:
        raise DataError("data.generator: need n_scenes >= 0, frames_per_scene >= 1")
    if (p["width"] is None) != (p["height"] is None) or (p["width"] is not None and min(p["width"], p["height"]) < 16):
        raise DataError(f"data.generator.width/height: both null (sizes from the camera profile) or both >= 16, "
                        f"got {p['width']}x{p['height']}")
    profiles = p["camera_profiles"]
    if not isinstance(profiles, Mapping) or not profiles:
        raise DataError("data.generator.camera_profiles: need a non-empty mapping of name -> profile")
    for name, prof in profiles.items():
        where = f"data.generator.camera_profiles.{name}"
        missing = [k for k in PROFILE_KEYS if k not in prof]
        if missing:
            raise DataError(f"{where}: missing keys {missing}")
        for fps in prof["fps_choices"]:
            if fps <= 0 or p["base_fps"] % fps:
                raise DataError(f"{where}.fps_choices: {fps} does not divide base_fps={p['base_fps']}")
        if not prof["panoramic"] and not 0 < min(prof["hfov_deg"]) <= max(prof["hfov_deg"]) < 170:
            raise DataError(f"{where}.hfov_deg: need 0 < fov < 170 degrees (a pinhole camera), got {prof['hfov_deg']}")
        if not prof["sizes"] or any(len(s) != 2 or min(s) < 16 for s in prof["sizes"]):
            raise DataError(f"{where}.sizes: need a list of [width, height], each >= 16, got {prof['sizes']}")
        if min(prof["height_m"]) <= 0:
            raise DataError(f"{where}.height_m: the camera must be above the ground, got {prof['height_m']}")
        if not -10 <= min(prof["tilt_deg"]) <= max(prof["tilt_deg"]) < 80:
            raise DataError(f"{where}.tilt_deg: need -10 <= tilt < 80 degrees, got {prof['tilt_deg']}")
        bad = set(prof["ego_kinds"]) - set(EGO_KINDS)
        if bad or not prof["ego_kinds"]:
            raise DataError(f"{where}.ego_kinds: need a non-empty subset of {'/'.join(EGO_KINDS)}, "
                            f"got {prof['ego_kinds']}")
    _choice(None, {k: v["weight"] for k, v in profiles.items()}, where="data.generator.camera_profiles weights")
    unknown = set(p["group_types"]) - set(INTERACTION_TYPES)
    if unknown:
        raise DataError(f"data.generator.group_types: unknown types {sorted(unknown)}; known {INTERACTION_TYPES}")
    bad = set(p["single_kinds"]) - set(SINGLE_KINDS)
    if bad:
        raise DataError(f"data.generator.single_kinds: unknown kinds {sorted(bad)}; known {list(SINGLE_KINDS)}")
    bad = set(p["pair_listing"]) - {"both", "lower", "higher"}
    if bad:
        raise DataError(f"data.generator.pair_listing: unknown modes {sorted(bad)}")
    if min(p["group_size"]) < 2:
        raise DataError(f"data.generator.group_size: a group has at least 2 persons, got {p['group_size']}")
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


def _choice(rng, weights: Mapping, where: str = "data.generator") -> str:
    """A key drawn with the given weights (``rng`` None: only check the weights)."""
    keys = sorted(weights)
    w = np.asarray([float(weights[k]) for k in keys])
    if (w < 0).any() or w.sum() <= 0:
        raise DataError(f"{where}: weights {dict(weights)} must be >= 0 and not all zero")
    if rng is None:
        return keys[0]
    return keys[int(rng.choice(len(keys), p=w / w.sum()))]
