"""Cached pair tables under ``data/cache/``: built once per (dataset, split, feature config), written
atomically, reused on rerun, rebuilt when the config or the feature code changes. Extraction can be split
across workers with ``cache.shard=I/N`` (each worker builds every N-th scene); shards are merged on load."""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import json
import logging
import sys
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from stat import S_ISREG

from omegaconf import DictConfig, OmegaConf

from pairint.data.pair_table import PairTable
from pairint.data.readers import get_reader, reader_module, scene_names
from pairint.data.readers.mix import SAMPLING_KEYS, component_config, components
from pairint.data.schema import Scene
from pairint.data.synthetic.config import config_hash
from pairint.io import remove_stale_temp_files, safe_name

log = logging.getLogger(__name__)
CACHE_VERSION = 5  # bump when a feature definition changes outside the modules below
# The source of the modules that compute each kind of table is part of its key, so that editing feature
# code rebuilds the cache instead of silently serving features of the old code.
FEATURE_MODULES = {
    "stage1": ("pairint.data.pairs", "pairint.data.panorama", "pairint.features.geometry", "pairint.features.motion",
               "pairint.features.pair_features", "pairint.features.tables", "pairint.features.scale_free",
               "pairint.features.ground_plane", "pairint.features.choices"),
    # appearance: a Stage 2 table stores the persons' backbone features in its own file
    "stage2": ("pairint.data.pairs", "pairint.data.panorama", "pairint.features.geometry", "pairint.features.motion",
               "pairint.features.pair_features", "pairint.features.flow", "pairint.features.tables",
               "pairint.features.person_motion", "pairint.features.ground_plane", "pairint.features.choices",
               "pairint.features.appearance", "pairint.data.video"),
    "appearance": ("pairint.features.appearance", "pairint.data.video"),
}


def parse_shard(spec) -> tuple[int, int] | None:
    """``"I/N"`` -> (I, N); None -> None."""
    if spec in (None, "", "null"):
        return None
    try:
        i, n = (int(v) for v in str(spec).split("/"))
    except ValueError as exc:
        raise ValueError(f"cache.shard={spec!r}: expected I/N, e.g. 0/4") from exc
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"cache.shard={spec!r}: need 0 <= I < N")
    return i, n


def code_digest(source: bytes) -> str:
    """Hash of what a module's code does, not of how it is written up: its syntax tree less docstrings (comments,
    blank lines and line positions are not in the tree), so that mending a comment keeps every cached table
    while any change to the code rebuilds them. A file that does not parse is hashed as text. The tree's dump
    differs between Python minor versions, so another interpreter rebuilds the tables once: a miss, never a
    wrong table."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return hashlib.sha1(source).hexdigest()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha1(ast.dump(tree).encode()).hexdigest()


def _file_digest(name: str) -> str:
    return code_digest(Path(importlib.util.find_spec(name).origin).read_bytes())


@cache
def _imported_digest(name: str) -> str:
    return _file_digest(name)


def freeze_source_digests() -> None:
    """Hash now the source of every feature module already imported (``pairint.features.tables`` calls it once
    its imports are done), so that a file edited between the import and the first cache key does not key the
    old code's tables as the new code's."""
    for names in FEATURE_MODULES.values():
        for name in names:
            if name in sys.modules:
                _imported_digest(name)
    for name in [m for m in sys.modules if m.startswith("pairint.data.readers.")]:
        _imported_digest(name)


def reader_modules(data_cfg: DictConfig) -> tuple[str, ...]:
    """The modules that read a dataset's files into scenes (a mix: each component's): their code decides a
    table's rows as much as the feature code decides its columns, so their source is in the key too."""
    reader = str(data_cfg.get("reader") or "")
    names = ["pairint.data.readers._common"]
    if reader == "mix":
        names.append("pairint.data.readers.mix")
        for component in components(data_cfg):
            names += reader_modules(component_config(data_cfg, component))
    elif reader_module(reader) is not None:
        names.append(reader_module(reader))
    return tuple(dict.fromkeys(names))


def source_digest(modules: Sequence[str]) -> str:
    """Hash of the source files of ``modules`` (importable names). A module this process has imported is
    read once (see :func:`freeze_source_digests`), so a run keys its tables by the code it runs, not by a file
    edited while it runs."""
    h = hashlib.sha1()
    for name in modules:
        h.update(name.encode())
        h.update((_imported_digest(name) if name in sys.modules else _file_digest(name)).encode())
    return h.hexdigest()[:16]


def data_identity(data_cfg: DictConfig) -> dict:
    """What a dataset's config says about its tables' rows: the config less the keys that never change them;
    a generated dataset's generator hash (its version included: a generator change with the same config makes
    other scenes); a mix's components as their own configs (``data.components`` names them only)."""
    data = OmegaConf.to_container(data_cfg, resolve=True)
    for k in ("split", "splits", "obtain", "stage2_batch_size", "stage1_train_scenes"):  # never change a table's rows
        data.pop(k, None)
    if data_cfg.get("generator") is not None:
        data["generator_hash"] = config_hash(data_cfg.generator)
        data["generator"].pop("workers", None)  # how many processes generate the files does not change them
    if data_cfg.get("reader") == "mix":
        for settings in (data.get("components") or {}).values():  # shares of the draws, not rows
            for k in SAMPLING_KEYS:
                (settings or {}).pop(k, None)
        data["component_data"] = {n: data_identity(component_config(data_cfg, n)) for n in components(data_cfg)}
    return data


# a file above this size is known by its size and modification time instead of its content (a long video)
HASHED_FILE_BYTES = 256 << 20


@cache
def _content_digest(path: str, size: int, mtime_ns: int) -> str:  # keyed by stat: re-read once a file changes
    if size > HASHED_FILE_BYTES:
        return f"size {size} mtime {mtime_ns}"
    h = hashlib.sha1()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_digest(path) -> str:
    """Content hash of one file (size and modification time past HASHED_FILE_BYTES)."""
    st = Path(path).stat()
    return _content_digest(str(path), st.st_size, st.st_mtime_ns)


def source_files_digest(data_cfg: DictConfig, names: Sequence[str]) -> str | None:
    """Hash of the contents of the files the scenes are read from (the reader's ``source_files``: labels,
    sidecars such as scene_info and odometry, a video; a missing one counts as missing), so that an edited
    label or sidecar file rebuilds its tables. None for a generated dataset, whose generator hash stands for its
    files (:func:`data_identity`). Frames folders are not read: replacing images under the same names keeps
    the cache (clear ``data/cache`` then)."""
    if data_cfg.get("generator") is not None:
        return None
    h = hashlib.sha1()
    for path in get_reader(str(data_cfg.reader)).source_files(Path(data_cfg.root), [str(n) for n in names], data_cfg):
        try:
            st = path.stat()
        except OSError:
            digest = "absent"
        else:
            digest = _content_digest(str(path), st.st_size, st.st_mtime_ns) if S_ISREG(st.st_mode) else "not a file"
        h.update(f"{path}\0{digest}\n".encode())
    return h.hexdigest()[:16]


def cache_key(kind: str, data_cfg: DictConfig, scene_names: Sequence[str], feature_cfg) -> str:
    """Hash of everything that changes a table's content: the dataset (:func:`data_identity`), scenes, the
    contents of their files (:func:`source_files_digest`), feature config and the source of the feature
    modules of ``kind`` (FEATURE_MODULES)."""
    data = data_identity(data_cfg)
    feats = OmegaConf.to_container(feature_cfg, resolve=True) if isinstance(feature_cfg, DictConfig) else feature_cfg
    blob = json.dumps({"v": CACHE_VERSION, "kind": kind, "data": data, "scenes": list(scene_names),
                       "files": source_files_digest(data_cfg, scene_names),
                       "features": feats,
                       "code": source_digest((*FEATURE_MODULES.get(kind, ()), *reader_modules(data_cfg)))},
                      sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def cached_pair_table(
    kind: str,
    data_cfg: DictConfig,
    split: str,
    feature_cfg,
    cache_cfg: DictConfig,
    load_scenes_fn: Callable[[], list[Scene]],
    build_fn: Callable[[list[Scene]], PairTable],
) -> PairTable:
    """Load the table of ``split`` from the cache, building missing shards first.

    With ``cache.shard=I/N`` only shard I is built (and returned); otherwise all ``cache.shards`` shards are
    loaded or built and merged.
    """
    scenes: list[Scene] | None = None

    def get_scenes() -> list[Scene]:  # read only when a shard has to be built
        nonlocal scenes
        if scenes is None:
            scenes = load_scenes_fn()
        return scenes

    names = scene_names(data_cfg, split)
    key = cache_key(kind, data_cfg, names, feature_cfg)
    # names from config become folder and file names: each must stay one path component under cache.dir
    folder = Path(cache_cfg.dir) / safe_name(data_cfg.name, "data.name") / f"{safe_name(kind, 'kind')}-{key}"
    safe_name(split, "split")
    for stale in remove_stale_temp_files(folder):  # left by a run killed between a write and its rename
        log.info("removed orphaned temporary cache file %s", stale)
    only = parse_shard(cache_cfg.get("shard"))
    n_shards = only[1] if only else int(cache_cfg.get("shards", 1) or 1)
    wanted = [only[0]] if only else list(range(n_shards))
    tables = []
    for i in wanted:
        path = folder / f"{split}.{i}of{n_shards}.npz"
        if path.exists():
            log.info("cache hit %s", path)
            tables.append(PairTable.load(path))
            continue
        shard_scenes = get_scenes()[i::n_shards]
        log.info("building %s (%d scenes)", path, len(shard_scenes))
        table = build_fn(shard_scenes)
        table.save(path)
        tables.append(table)
    return tables[0] if len(tables) == 1 else PairTable.concat(tables)
