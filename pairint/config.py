"""Configs: small YAML files in ``conf/`` composed per stage, dataset and backbone (Hydra's compose API),
overridden on the command line with ``key=value``."""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Mapping
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, ListConfig, OmegaConf

from pairint.io import atomic_write_text
from pairint.progress import pairint_command

PACKAGE_ROOT = Path(__file__).resolve().parent
# The YAML config groups ship inside the package, so a wheel install finds them without the source tree.
PACKAGE_CONF = PACKAGE_ROOT / "conf"


# Keys that moved; an override or a saved config using the old name gets an error that says the new one.
RENAMED = {
    "model.hidden_dims": "model.net.hidden_dims (Stage 1; Stage 2 with a backbone: model.relation_net.hidden_dims)",
    "model.mlp_hidden_dims": "model.net.hidden_dims (the Stage 2 network without a backbone)",
    "model.dropout": "model.net.dropout (Stage 2 with a backbone: model.relation_net.dropout)",
    "trainer.patience": "callbacks.early_stopping.patience",
    "trainer.keep": "fit.keep",
    "trainer.batch_size": "fit.batch_size",
}


def check_renamed(keys, where: str) -> None:
    """ValueError naming the first old key among ``keys`` (dotted) and its new name."""
    for key in keys:
        key = str(key).lstrip("+~")
        if key in RENAMED:
            raise ValueError(f"{where}: {key} was renamed: use {RENAMED[key]}")


def _dotted_keys(cfg, prefix: str = "") -> list[str]:
    out = []
    if isinstance(cfg, DictConfig):
        for k in cfg:
            key = f"{prefix}{k}"
            out.append(key)
            node = cfg._get_node(k)
            if isinstance(node, DictConfig):
                out += _dotted_keys(node, key + ".")
    return out


def conf_dir() -> Path:
    """``$PAIRINT_CONF`` if set, else the config groups shipped in the package (``pairint/conf``)."""
    return Path(os.environ.get("PAIRINT_CONF", PACKAGE_CONF)).resolve()


def load_config(name: str, overrides: list[str] | None = None) -> DictConfig:
    """Compose ``conf/<name>.yaml`` with its defaults list and the given ``key=value`` overrides.

    A config file saved by a run (``out/config.yaml``, a sweep's best trial) can be passed back as
    ``config=PATH``: it becomes the base and further overrides apply on top.
    """
    overrides = list(overrides or [])
    check_renamed([ov.split("=", 1)[0] for ov in overrides], "override")
    base_file = None
    rest = []
    for ov in overrides:
        if ov.startswith("config="):
            base_file = Path(ov.split("=", 1)[1])
        else:
            rest.append(ov)
    if base_file is not None:
        if not base_file.is_file():
            raise FileNotFoundError(f"config={base_file}: no such file")
        cfg = OmegaConf.load(base_file)
        check_renamed(_dotted_keys(cfg), f"config={base_file} (written by an older pairint)")
        if rest:
            cfg = OmegaConf.merge(cfg, _dotlist_for_saved(cfg, rest, base_file))
        check_ranges(cfg, TRAINING_RANGES, where=str(base_file))
        return cfg
    try:
        parsed = OverridesParser.create().parse_overrides(rest)
    except HydraException as exc:
        raise ConfigError(f"{name}: {exc}") from None
    groups = [o for o in parsed if _is_group_override(o)]
    plain_overrides = [o for o in parsed if not _is_group_override(o)]
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        try:
            cfg = compose(config_name=name, overrides=[o.input_line for o in groups])
        except HydraException as exc:
            raise ConfigError(f"{name}: {exc}") from None
    # key=value overrides are checked against the composed config first: an unknown key gets "did you mean"
    # (never Hydra's "+key" hint, which would add a key nothing reads) and a value of the wrong type names
    # the key and the expected type; then they are applied as Hydra applies them
    for o in plain_overrides:
        check_override(cfg, o.key_or_group, o.value(), o.input_line, adding=o.is_add() or o.is_force_add(),
                       deleting=o.is_delete())
    try:
        ConfigLoaderImpl._apply_overrides_to_config(plain_overrides, cfg)
    except HydraException as exc:
        raise ConfigError(f"{name}: {exc}") from None
    OmegaConf.set_struct(cfg, False)
    check_ranges(cfg, TRAINING_RANGES, where=f"conf/{name}.yaml")
    return cfg


class ConfigError(ValueError):
    """A config override that names no key of the composed config, or gives a value of the wrong type."""


def _is_group_override(o) -> bool:
    """``data=caviar``, ``features@motion_features=stage2``: a config group choice, not a key."""
    key = o.key_or_group
    return o.package is not None or ("." not in key and (conf_dir() / key).is_dir())


def config_keys(cfg, prefix: str = "") -> list[str]:
    """Every dotted key of a config (mappings and their leaves)."""
    out = []
    for k, v in (cfg.items_ex(resolve=False) if isinstance(cfg, DictConfig) else cfg.items()):
        key = f"{prefix}{k}"
        out.append(key)
        if isinstance(v, (DictConfig, dict)):
            out += config_keys(v, key + ".")
    return out


def suggest_keys(cfg, key: str, n: int = 3) -> list[str]:
    """Keys of ``cfg`` closest to ``key``: by the whole dotted key, its last part, or a ``_``-word of it
    (``epohcs`` -> ``trainer.max_epochs``)."""
    last = key.rsplit(".", 1)[-1].lower()

    def score(k: str) -> float:
        k_last = k.rsplit(".", 1)[-1].lower()
        words = [k_last, *k_last.split("_")]
        return max(difflib.SequenceMatcher(None, key.lower(), k.lower()).ratio(),
                   *(difflib.SequenceMatcher(None, last, w).ratio() for w in words if w))

    scored = sorted(((score(k), k) for k in config_keys(cfg)), key=lambda t: (-t[0], len(t[1])))
    return [k for s, k in scored[:n] if s >= 0.6]


_MISSING = object()


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "true or false"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, (ListConfig, list)):
        return "a list such as [a,b]"
    if isinstance(value, (DictConfig, dict)):
        return "a mapping such as {k: v}"
    return "a string"


def _fits(default, value) -> bool:
    if value is None or default is None or (isinstance(value, str) and value.startswith("${")):
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, (ListConfig, list)):
        return isinstance(value, list)
    if isinstance(default, (DictConfig, dict)):
        return isinstance(value, dict)
    return not isinstance(value, dict)  # strings take scalars ("1" and 1 are both names) and lists of them


def check_override(cfg: DictConfig, key: str, value, line: str, adding: bool = False, deleting: bool = False) -> None:
    """Raise :class:`ConfigError` for an override naming no key of ``cfg`` (with the closest keys) or whose
    value does not fit the key's current value's type. ``+key=v`` may only add a key under an empty mapping
    (such as infer's ``pipeline.backbone: {}``, merged over a checkpoint's own config)."""
    node = OmegaConf.select(cfg, key, default=_MISSING, throw_on_missing=False)
    if node is _MISSING:
        parent = OmegaConf.select(cfg, key.rsplit(".", 1)[0], default=_MISSING) if "." in key else cfg
        if adding and isinstance(parent, DictConfig) and len(parent) == 0:
            return
        hint = suggest_keys(cfg, key)
        near = f"; did you mean {' or '.join(hint)}?" if hint else ""
        raise ConfigError(f"{line}: unknown key {key!r}{near} (`{pairint_command()} COMMAND --help` lists the main keys)")
    if deleting:
        return
    if not _fits(node, value):
        raise ConfigError(f"{line}: {key} expects {_type_name(node)} (default {_show(node)}), got {value!r}")


def _show(value) -> str:
    if isinstance(value, (DictConfig, ListConfig)):
        text = str(OmegaConf.to_container(value, resolve=False))
        return text if len(text) <= 60 else text[:57] + "..."
    return "null" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def _dotlist_for_saved(cfg: DictConfig, overrides: list[str], where: Path) -> DictConfig:
    """Overrides on a saved (already composed) config: group choices such as ``data=caviar`` replace the
    whole group from ``conf/``; plain ``a.b=v`` keys must exist."""
    out = OmegaConf.create({})
    for ov in overrides:
        key, _, value = ov.lstrip("+").partition("=")
        group_file = conf_dir() / key / f"{value}.yaml"
        if "." not in key and group_file.is_file():
            out = OmegaConf.merge(out, {key: OmegaConf.load(group_file)})
            cfg[key] = None  # replace, not merge, the group
            continue
        if OmegaConf.select(cfg, key, default="__missing__") == "__missing__" and not ov.startswith("+"):
            raise KeyError(f"{where}: override {ov!r}: key {key!r} is not in the config")
        out = OmegaConf.merge(out, OmegaConf.from_dotlist([f"{key}={value}"]))
    return out


def save_config(cfg: DictConfig, path: Path) -> None:
    """Write the resolved config atomically (private ``_`` keys left out)."""
    atomic_write_text(Path(path), OmegaConf.to_yaml(OmegaConf.create(resolved(cfg))))


def plain(cfg) -> dict:
    """A DictConfig or mapping as a plain dict (interpolations resolved)."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    if not isinstance(cfg, Mapping):
        raise TypeError(f"expected a config mapping, got {type(cfg).__name__}")
    return dict(cfg)


def resolved(cfg: DictConfig) -> dict:
    """Plain dict of the config; top-level keys starting with ``_`` (runtime plumbing, not configuration) are
    left out."""
    out = OmegaConf.to_container(cfg, resolve=True)
    return {k: v for k, v in out.items() if not str(k).startswith("_")}  # type: ignore[union-attr]


# ------------------------------------------------------------------------------------------- value ranges
# Numeric and enumerated settings are checked right after composing, against a small declarative table per
# config (``{"pipeline.threshold": Range(0, 1), "track": OneOf("auto", "always"), ...}``), so a bad value is
# one sentence naming the key and the file it belongs to, not a wrong result or a traceback frames later.


class Range:
    """Numbers in [lo, hi] (None: unbounded; ``open_lo``: lo itself excluded), integers only with
    ``integer``; ``null`` allowed unless ``required``. A list value has every element checked."""

    def __init__(self, lo: float | None = None, hi: float | None = None, *, integer: bool = False,
                 open_lo: bool = False, required: bool = False) -> None:
        self.lo, self.hi, self.integer, self.open_lo, self.required = lo, hi, integer, open_lo, required

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        if self.lo is not None and self.hi is not None:
            return f"{kind} in {'(' if self.open_lo else '['}{self.lo:g}, {self.hi:g}]"
        if self.lo is not None:
            return f"{kind} {'>' if self.open_lo else '>='} {self.lo:g}"
        if self.hi is not None:
            return f"{kind} <= {self.hi:g}"
        return f"a finite {kind[kind.index(' ') + 1:]}"

    def ok(self, value) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if self.integer and not (isinstance(value, int) or float(value).is_integer()):
            return False
        v = float(value)
        if not math.isfinite(v):
            return False
        if self.lo is not None and (v < self.lo or (self.open_lo and v == self.lo)):
            return False
        return self.hi is None or v <= self.hi


class OneOf:
    """One of the listed values (strings compared as strings); ``null`` allowed unless ``required``."""

    def __init__(self, *values, required: bool = True) -> None:
        self.values, self.required = values, required

    def describe(self) -> str:
        return f"one of {list(self.values)}"

    def ok(self, value) -> bool:
        return str(value) in {str(v) for v in self.values}


_ABSENT = object()


def check_ranges(cfg, table: Mapping[str, Range | OneOf | tuple], where: str) -> None:
    """Raise ValueError naming ``where`` (the config file) and the key for the first value of ``cfg`` outside
    its entry in ``table`` (dotted keys; a ``(lo, hi)`` tuple is ``Range(lo, hi)``). Keys absent from ``cfg``
    are not checked (an optional group left out)."""
    for key, spec in table.items():
        if isinstance(spec, tuple):
            spec = Range(*spec)
        value = OmegaConf.select(cfg, key, default=_ABSENT) if isinstance(cfg, DictConfig) else _select(cfg, key)
        if value is _ABSENT:
            continue
        if value is None:
            if spec.required:
                raise ValueError(f"{where}: {key} must be {spec.describe()}, got null")
            continue
        values = list(value) if isinstance(value, (list, tuple)) or OmegaConf.is_list(value) else [value]
        for v in values:
            if not spec.ok(v):
                shown = repr(v) if len(repr(v)) <= 60 else repr(v)[:57] + "..."
                raise ValueError(f"{where}: {key}={shown} must be {spec.describe()}")


def _select(cfg: Mapping, key: str):
    node = cfg
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return _ABSENT
        node = node[part]
    return node


# Checked by load_config for every config holding them: a negative epoch count or learning rate never
# reaches Lightning.
TRAINING_RANGES: dict[str, Range | OneOf] = {
    "trainer.max_epochs": Range(1, integer=True),
    "fit.batch_size": Range(1, integer=True),
    "callbacks.early_stopping.patience": Range(0, integer=True),
    "optim.lr": Range(0, open_lo=True),
    "optim.weight_decay": Range(0),
}
