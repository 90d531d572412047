"""The generator config (``data.generator``): validation, hash, names, random draws; shared constants."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pairint.config import ConfigError, Range, build_section, setting
from pairint.data.schema import INTERACTION_TYPES, DataError

# Bump when the output of the same config changes, so ensure_demo_scenes regenerates old folders.
GENERATOR_VERSION = "9"  # 3: annotation noise on the labelled boxes (box_noise); 4: noisy boxes kept inside the image;
# 5: a ceiling-camera profile (fixed_overhead), 36 scenes by default; 6: walking groups from a stroll
# (group_walking_speed_mps); 7: the camera's odometry per frame (odometry/<scene>.json; same scenes and images);
# 8: standing groups that form or break up in the scene (join_split_prob); 9: the pinhole cameras' focal length in
# scene_info/<scene>.json (focal_px, for features.person_motion.intrinsics; same scenes and images)
MARKER = ".complete"
LABELS_DIR = Path("labels/labels_2d_activity_social_stitched")
IMAGES_DIR = Path("images/image_stitched")
TOGETHER = {t: f"{t} together" for t in INTERACTION_TYPES}
# a forming / breaking-up group's label: a positive the JRDB reader gives no type (CAVIAR's situation names)
EVENT_LABELS = {"joining": "joining", "splitting": "split up"}
SECOND_KEY = "conversation"
OCCLUSION_NAMES = ("Fully_visible", "Mostly_visible", "Severely_occluded", "Fully_occluded")

TRUTH_DIR = Path("truth")  # per-scene ground truth sidecars (metres, seconds): not part of the JRDB format
SCENE_INFO_DIR = Path("scene_info")  # per-scene image size and projection, read by the JRDB reader
ODOMETRY_DIR = Path("odometry")  # per-scene camera pose per frame (a robot's odometry), read by the JRDB reader
SINGLE_KINDS = ("passer", "parallel", "loner", "bench_stranger", "radial", "slow", "stop_go")
EGO_KINDS = ("pan", "forward", "wobble")
MOVING_MPS = 0.2  # a walker slower than this (a stop-and-go walker pausing) counts as standing in that frame

Pair = tuple[float, float]  # a [low, high] range drawn from
IntPair = tuple[int, int]


@dataclass(frozen=True)
class CameraProfile:
    """One entry of ``data.generator.camera_profiles`` (keys and types; conf/data/demo.yaml explains them)."""

    weight: float
    panoramic: bool
    height_m: Pair
    tilt_deg: Pair
    hfov_deg: Pair
    sizes: tuple[IntPair, ...]
    fps_choices: tuple[float, ...]
    ego_motion_prob: float
    ego_kinds: tuple[str, ...]
    distance_m: Pair


@dataclass(frozen=True)
class BoxNoise:
    white: float = 0.0
    drift: float = 0.0
    drift_s: float = 1.0


@dataclass(frozen=True)
class GeneratorConfig:
    """``data.generator`` (conf/data/demo.yaml): every key, its type and range. Validation only: the
    generator reads the plain dict (whose JSON is also the folder's hash, so it is left as written)."""

    seed: int
    preset: str
    presets: dict
    n_scenes: int = setting(check=Range(0, integer=True))
    frames_per_scene: int = setting(check=Range(1, integer=True))
    width: int | None = setting()
    height: int | None = setting()
    render: bool = setting()
    base_fps: int = setting(check=Range(1, integer=True))
    camera_profiles: dict = setting()  # name -> CameraProfile, checked one by one
    ego_motion: bool = setting()
    pan_deg_s: Pair = setting(check=Range(0))
    forward_mps: Pair = setting(check=Range(0))
    wobble_deg: Pair = setting(check=Range(0))
    wobble_hz: Pair = setting(check=Range(0))
    groups_per_scene: IntPair = setting(check=Range(0, integer=True))
    group_size: IntPair = setting(check=Range(2, integer=True))  # a group has at least 2 persons
    group_types: dict = setting()  # weights per interaction type
    group_spacing_m: Pair = setting(check=Range(0, open_lo=True))
    min_group_separation_m: float = setting(check=Range(0))
    conversation_prob: float = setting(check=Range(0, 1))
    stop_go_group_prob: float = setting(check=Range(0, 1))
    pause_s: Pair = setting(check=Range(0))
    turn_prob: float = setting(check=Range(0, 1))
    singles_per_scene: IntPair = setting(check=Range(0, integer=True))
    single_kinds: dict = setting()  # weights per kind of lone person
    pass_offset_m: Pair = setting(check=Range(0))
    loner_offset_m: Pair = setting(check=Range(0))
    bench_gap_m: Pair = setting(check=Range(0))
    pair_listing: dict = setting()  # weights per listing mode
    person_height_m: Pair = setting(check=Range(0.5, 2.5))
    walking_speed_mps: Pair = setting(check=Range(0, open_lo=True))
    slow_speed_mps: Pair = setting(check=Range(0, open_lo=True))
    lateral_frac: float = setting(check=Range(0, 1))
    occlusion_levels: tuple[float, ...] = setting(check=Range(0, 1))
    min_box_px: float = setting(check=Range(0))
    near_m: float = setting(check=Range(0))
    texture_px_per_m: float = setting(check=Range(0, open_lo=True))
    texture_size_px: int = setting(check=Range(1, integer=True))
    fog_m: float = setting(check=Range(0, open_lo=True))
    jpeg_quality: int = setting(check=Range(1, 100, integer=True))
    workers: int = setting(check=Range(1, integer=True))
    box_noise: BoxNoise | None = None  # absent in configs written before generator v3: no noise
    # walking groups draw their speed here; None (configs written before generator v6): walking_speed_mps
    group_walking_speed_mps: Pair | None = None
    # standing groups that form or break up in the scene, and for how long around it they count as together;
    # None (configs written before generator v8): none do
    join_split_prob: float | None = setting(default=None, check=Range(0, 1))
    join_split_s: Pair | None = setting(default=None, check=Range(0, open_lo=True), ordered=True)


def _checked(cls, section, where: str):
    """build_section with the generator's own error type, and every [low, high] range (Pair / IntPair field)
    with low <= high (a fixed value is [v, v])."""
    try:
        built = build_section(cls, section, where)
    except ConfigError as exc:
        raise DataError(str(exc)) from None
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        value = getattr(built, f.name)
        if hints[f.name] in (Pair, IntPair, Pair | None) and value is not None:
            if len(value) != 2 or value[0] > value[1]:
                raise DataError(f"{where}.{f.name}: need [low, high] with low <= high, got {list(value)}")
    return built


def _params(gen_cfg) -> dict:
    """The generator section as a plain dict, its preset applied (a preset's keys replace the generator's own);
    a missing, unknown or bad key is a DataError naming it."""
    if isinstance(gen_cfg, DictConfig):
        gen_cfg = OmegaConf.to_container(gen_cfg, resolve=True)
    if not isinstance(gen_cfg, Mapping):
        raise DataError(f"data.generator must be a mapping, got {type(gen_cfg).__name__}")
    p = dict(gen_cfg)
    _checked(GeneratorConfig, p, "data.generator")
    presets = p["presets"]  # kept: applying a preset twice changes nothing
    if p["preset"] not in (presets or {}):
        raise DataError(f"data.generator.preset={p['preset']!r}: not one of data.generator.presets "
                        f"{sorted(presets or {})}")
    chosen = dict(presets[p["preset"]] or {})
    unknown = sorted(set(chosen) - set(p))
    if unknown:
        raise DataError(f"data.generator.presets.{p['preset']}: unknown generator keys {unknown}")
    p.update(chosen)
    _checked(GeneratorConfig, p, "data.generator")  # the preset's values, typed and ranged as the generator's
    if (p["width"] is None) != (p["height"] is None) or (p["width"] is not None and min(p["width"], p["height"]) < 16):
        raise DataError(f"data.generator.width/height: both null (sizes from the camera profile) or both >= 16, "
                        f"got {p['width']}x{p['height']}")
    profiles = p["camera_profiles"]
    if not isinstance(profiles, Mapping) or not profiles:
        raise DataError("data.generator.camera_profiles: need a non-empty mapping of name -> profile")
    for name, prof in profiles.items():
        where = f"data.generator.camera_profiles.{name}"
        _checked(CameraProfile, prof, where)
        for fps in prof["fps_choices"]:  # a scene's frames are every (base_fps / fps)-th tick of the clock
            if not (fps > 0 and float(fps).is_integer() and p["base_fps"] % fps == 0):
                raise DataError(f"{where}.fps_choices: {fps} is not a whole number of frames per second dividing "
                                f"base_fps={p['base_fps']}")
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
    if p.get("join_split_prob") and p.get("join_split_s") is None:
        raise DataError("data.generator.join_split_s: needed when join_split_prob > 0 (seconds a forming or "
                        "breaking-up group counts as together), e.g. [1.5, 4.0]")
    bad = set(p["pair_listing"]) - {"both", "lower", "higher"}
    if bad:
        raise DataError(f"data.generator.pair_listing: unknown modes {sorted(bad)}")
    return p


def config_hash(gen_cfg) -> str:
    """Hash of the generator config and version: the marker's key for reusing a generated folder."""
    p = _params(gen_cfg)
    p.pop("workers")  # how many processes made the files does not change them
    # (the presets stay in the hash although only the chosen one changes the files: taking them out would
    # change every existing folder's hash, and regenerate it and its feature caches for nothing)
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
