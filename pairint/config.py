"""Configs: small YAML files in ``conf/`` composed per stage, dataset and backbone (Hydra's compose API),
overridden on the command line with ``key=value``."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf

from pairint.io import atomic_write_text

PACKAGE_ROOT = Path(__file__).resolve().parent
# The YAML config groups ship inside the package, so a wheel install finds them without the source tree.
PACKAGE_CONF = PACKAGE_ROOT / "conf"


def conf_dir() -> Path:
    """``$PAIRINT_CONF`` if set, else the config groups shipped in the package (``pairint/conf``)."""
    return Path(os.environ.get("PAIRINT_CONF", PACKAGE_CONF)).resolve()


def load_config(name: str, overrides: list[str] | None = None) -> DictConfig:
    """Compose ``conf/<name>.yaml`` with its defaults list and the given ``key=value`` overrides.

    A config file saved by a run (``out/config.yaml``, a sweep's best trial) can be passed back as
    ``config=PATH``: it becomes the base and further overrides apply on top.
    """
    overrides = list(overrides or [])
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
        if rest:
            cfg = OmegaConf.merge(cfg, _dotlist_for_saved(cfg, rest, base_file))
        check_ranges(cfg, TRAINING_RANGES, where=str(base_file))
        return cfg
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name=name, overrides=rest)
    OmegaConf.set_struct(cfg, False)
    check_ranges(cfg, TRAINING_RANGES, where=f"conf/{name}.yaml")
    return cfg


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
    """Plain dict of the config; top-level keys starting with ``_`` (live callbacks, parent run ids set by the
    sweep and ablation) are runtime plumbing, not configuration, and are left out."""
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


# Checked by load_config for every config holding them (training configs are being moved to structured
# configs; until then these few keep a negative epoch count from reaching Lightning).
TRAINING_RANGES: dict[str, Range | OneOf] = {
    "trainer.max_epochs": Range(1, integer=True),
    "trainer.batch_size": Range(1, integer=True),
    "trainer.patience": Range(0, integer=True),
    "optim.lr": Range(0, open_lo=True),
    "optim.weight_decay": Range(0),
}
