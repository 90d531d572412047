"""Dataset readers: files on disk -> list[Scene]. One module per file format.

Each reader module registers itself with :func:`register` and provides

* ``read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]`` and
* ``scene_names(root: Path, cfg: DictConfig) -> list[str]`` and
* ``source_files(root: Path, names: list[str], cfg: DictConfig) -> list[Path]``: the files the named scenes'
  records come from (labels and sidecars, a video; not a folder of frames), present or not, so that the feature
  cache is keyed by their content (:func:`pairint.features.cache.cache_key`).

The registered ``Reader.read_scenes`` also takes ``names=None``: every scene ``scene_names`` finds under root.
Every scene it returns has passed :func:`pairint.data.schema.validate_scene` (boxes finite, positive and inside
the frame grown by ``data.box_margin`` frame sizes; track ids unique per frame; times finite and increasing;
at least one frame and one person box). ``data.invalid`` says what a violation does: ``error`` (default) raises
a DataError naming the file and record; ``skip`` leaves the bad person or frame out, counts it by reason, logs
one warning per reason and file and a summary line at the end.

``cfg`` is the composed ``data`` config group (``conf/data/<name>.yaml``).
"""

from __future__ import annotations

import importlib
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from omegaconf import DictConfig

from pairint.data.schema import DataError, Scene, validate_scene

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Reader:
    read_scenes: Callable[[Path, list[str] | None, DictConfig], list[Scene]]
    scene_names: Callable[[Path, DictConfig], list[str]]
    # the files the named scenes are read from (labels, sidecars, a video), whether they exist or not
    source_files: Callable[[Path, list[str], DictConfig], list[Path]]
    # the scene names of a split, where the reader derives them (data=mix) instead of data.splits
    split_names: Callable[[DictConfig, str], list[str] | None] | None = None
    # the scene a listed name stands for, where two names can mean one scene (CAD: 30, "seq30")
    scene_key: Callable[[str], str] | None = None


READERS: dict[str, Reader] = {}
REST_SPLIT = "rest"  # data.splits.NAME: rest -> every scene under root that the other splits do not list
# the split Stage 1 trains on: the train split, or its first data.stage1_train_scenes scenes where that is set
STAGE1_TRAIN_SPLIT = "stage1_train"
_MODULES = {"jrdb": "jrdb", "social_cad": "social_cad", "cvml": "cvml", "mot": "mot", "eth_ucy": "eth_ucy", "mix": "mix"}


def register(name: str, read_scenes, scene_names, source_files, split_names=None, validated: bool = False,
             scene_key=None, looks_for: Callable[[DictConfig], str] | None = None) -> None:
    """``validated``: the reader's scenes come checked already (a mix: each by its component's reader, with that
    dataset's own data.box_margin and data.invalid), so they are not checked again with this config's.
    ``looks_for(cfg)``: what ``scene_names`` lists under root, for the error when it finds nothing (a mistyped
    data.root or data.files would otherwise read as a dataset of no scenes)."""
    def listed(root: Path, cfg: DictConfig) -> list[str]:
        names = scene_names(root, cfg)
        if not names and looks_for is not None:
            raise DataError(f"data={cfg.get('name', name)}: no scenes under {root}: the {name} reader looks for "
                            f"{looks_for(cfg)}")
        return names

    def read_named(root: Path, names: list[str] | None, cfg: DictConfig) -> list[Scene]:
        from pairint.data.readers._common import Skips, validation_options

        scenes = read_scenes(root, listed(root, cfg) if names is None else names, cfg)
        if validated:
            return scenes
        options = validation_options(cfg)
        total = 0
        for scene in scenes:
            skips = Skips(str(scene.source or f"{name}: scene {scene.name}"))
            validate_scene(scene, skips=skips, **options)
            skips.log(log)
            total += sum(skips.counts.values())
        if total:
            log.warning("%s: data.invalid=skip left out %d invalid records in %d scenes (warnings above)",
                        name, total, len(scenes))
        return scenes

    READERS[name] = Reader(read_named, listed, source_files, split_names, scene_key)


def reader_module(name: str) -> str | None:
    """The module that registers reader ``name`` (None for a name no module registers)."""
    return f"pairint.data.readers.{_MODULES[name]}" if name in _MODULES else None


def get_reader(name: str) -> Reader:
    if name not in READERS and name in _MODULES:
        importlib.import_module(reader_module(name))
    if name not in READERS:
        raise KeyError(f"unknown reader {name!r}; known: {sorted(_MODULES)}")
    return READERS[name]


def split_scene_names(data_cfg: DictConfig, split: str) -> list[str] | None:
    """Scene names of a split from ``data.splits`` in conf; ``all`` -> None (every scene under root); a split
    set to ``rest``: the scenes under root that no other split lists."""
    reader = get_reader(str(data_cfg.reader)) if data_cfg.get("reader") else None
    if reader is not None and reader.split_names is not None:
        return reader.split_names(data_cfg, split)
    if split == "all":
        return None
    splits = data_cfg.get("splits") or {}
    if split == STAGE1_TRAIN_SPLIT and split not in splits:
        return stage1_training_scenes(data_cfg, split_scene_names(data_cfg, "train"))
    if split not in splits:
        raise KeyError(f"data={data_cfg.name}: no split {split!r} in conf (have: {sorted(splits)} and 'all')")
    warn_overlapping_splits(data_cfg, splits, reader.scene_key if reader is not None else None)
    value = splits[split]
    if isinstance(value, str):
        return _rest_of_root(data_cfg, split, value, splits)
    return [str(s) for s in value]


_WARNED_OVERLAPS: set = set()


def warn_overlapping_splits(data_cfg: DictConfig, splits, scene_key=None) -> None:
    """Warn (once per dataset and splits) where two listed splits name the same scene: a val or test score
    on a scene trained on is not held out. A warning, not an error, and none for two identical lists, which
    are chosen so (a cv refit's val is its training data; a smoke run on one tiny scene). Splits named
    ``_NAME`` are unions a task builds (scripts/eth_ucy_time_split.py's ``_dev``)."""
    key = scene_key or str
    owner: dict[str, str] = {}
    shared: dict[tuple[str, str], list[str]] = {}
    listed = {str(name): sorted({key(str(s)) for s in value}) for name, value in splits.items()
              if not str(name).startswith("_") and value is not None and not isinstance(value, str)}
    for name, value in splits.items():
        if str(name) not in listed:
            continue
        for scene in value:
            first = owner.setdefault(key(str(scene)), str(name))
            if first != str(name) and listed[first] != listed[str(name)]:  # identical lists: chosen so
                shared.setdefault((first, str(name)), []).append(str(scene))
    for (a, b), scenes in shared.items():
        warned = (str(data_cfg.get("name")), str(data_cfg.get("root")), a, b, tuple(scenes))
        if warned not in _WARNED_OVERLAPS:
            _WARNED_OVERLAPS.add(warned)
            log.warning("data=%s: data.splits.%s and data.splits.%s share %d scene(s) %s: scores on one are not "
                        "held out from the other", data_cfg.get("name"), a, b, len(scenes), scenes[:5])


def _rest_of_root(data_cfg: DictConfig, split: str, value: str, splits) -> list[str]:
    """``data.splits.NAME: rest``: every scene under root that no listed split names (a generated set's
    training scenes, however many it has, beside fixed val and test lists)."""
    if value != REST_SPLIT:
        raise DataError(f"data={data_cfg.name}: data.splits.{split} must list scene names or be {REST_SPLIT!r}, "
                        f"got {value!r}")
    rest = [k for k, v in splits.items() if isinstance(v, str)]
    if len(rest) > 1:
        raise DataError(f"data={data_cfg.name}: only one split can be {REST_SPLIT!r}, got {sorted(rest)}")
    # a split named _NAME is a union a task builds from the others (scripts/eth_ucy_time_split.py's _dev), not a hold-out
    listed = {str(s) for k, v in splits.items() if k != split and v is not None and not str(k).startswith("_")
              for s in v}
    names = [n for n in scene_names(data_cfg, "all") if n not in listed]
    if not names:
        raise DataError(f"data={data_cfg.name}: data.splits.{split}={REST_SPLIT} is empty: every scene under "
                        f"{data_cfg.root} is in another split")
    return names


def stage1_training_scenes(data_cfg: DictConfig, train: list[str]) -> list[str]:
    """The first ``data.stage1_train_scenes`` of ``train`` (all of them where the key is absent or null). The
    demo sets 24: Stage 2 trains on its 96 training scenes, but Stage 1 trained on all 96 transferred worse
    to CAVIAR than on the first 24 (the cross-domain matrix, docs/results.md)."""
    cap = data_cfg.get("stage1_train_scenes")
    if cap is None:
        return train
    if isinstance(cap, bool) or not isinstance(cap, int) or cap < 1:
        raise DataError(f"data={data_cfg.name}: data.stage1_train_scenes must be a positive integer or null, "
                        f"got {cap!r}")
    if len(train) > cap:
        log.info("data=%s: Stage 1 trains on the first %d of the %d train scenes (data.stage1_train_scenes; "
                 "null: all)", data_cfg.name, cap, len(train))
    return train[:cap]


def existing_root(data_cfg: DictConfig) -> Path:
    root = Path(data_cfg.root)
    if data_cfg.get("generator") is not None:
        from pairint.data.synthetic import ensure_demo_scenes

        ensure_demo_scenes(data_cfg)
    if not root.exists():
        raise _missing_root(data_cfg)
    return root


def _missing_root(data_cfg: DictConfig, key: str = "data.root") -> DataError:
    return DataError(f"data={data_cfg.name}: {key}={data_cfg.root} does not exist ({data_cfg.get('obtain', '')})")


def check_data_root(data_cfg: DictConfig, key: str = "data.root") -> None:
    """A DataError naming the dataset and its root (``key``) where that folder does not exist (a mix: each
    component's), without reading or generating anything: what ``--check`` and a sweep say before any work. A
    generated dataset (the demo) is made on first use, so its folder need not exist yet; its generator settings
    are checked instead."""
    if data_cfg is None:
        return
    if str(data_cfg.get("reader")) == "mix":
        from pairint.data.readers.mix import component_config, components  # noqa: PLC0415

        for name in components(data_cfg):  # each named by the key a user sets for a mix
            check_data_root(component_config(data_cfg, name), f"data.components.{name}.root")
        return
    if data_cfg.get("generator") is not None:  # made on first use: its settings are checked instead
        from pairint.data.synthetic.config import _params  # noqa: PLC0415  (numpy only)

        _params(data_cfg.generator)
    elif not Path(str(data_cfg.root)).exists():
        raise _missing_root(data_cfg, key)


def scene_names(data_cfg: DictConfig, split: str) -> list[str]:
    """Names of the scenes of one split: from conf, or for ``all`` every scene found under ``data.root``
    (without reading them: a cached table is found from the names and its files' contents)."""
    names = split_scene_names(data_cfg, split)
    if names is not None:
        return names
    return [str(n) for n in get_reader(str(data_cfg.reader)).scene_names(existing_root(data_cfg), data_cfg)]


def load_scenes(data_cfg: DictConfig, split: str) -> list[Scene]:
    """Read the scenes of one split of the configured dataset into the common format."""
    root = existing_root(data_cfg)
    reader = get_reader(str(data_cfg.reader))
    return reader.read_scenes(root, split_scene_names(data_cfg, split), data_cfg)
