"""Configs: small YAML files in ``conf/`` composed per stage, dataset and backbone (Hydra's compose API),
overridden on the command line with ``key=value``."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import os
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path

import yaml
from hydra import compose, initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, ListConfig, OmegaConf

from pairint.io import atomic_write_text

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
    # runtime memories count seconds, not frames (the same setting at 7 fps and at 30)
    "pipeline.group_memory_frames": "pipeline.group_memory_s (seconds)",
    "pipeline.tracker.max_misses": "pipeline.tracker.max_coast_s (seconds)",
    "pipeline.tracker.velocity_smoothing": "pipeline.tracker.velocity_smoothing_s (a time constant, seconds)",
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


def group_choices(group: str) -> list[str]:
    """The options of config group ``group``: the names of conf/<group>/*.yaml, sorted (none for no such group)."""
    return sorted(p.stem for p in (conf_dir() / group).glob("*.yaml"))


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
        try:
            cfg = OmegaConf.load(base_file)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
            raise ConfigError(f"config={base_file}: not a readable YAML file{at}: "
                              f"{getattr(exc, 'problem', None) or exc}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"config={base_file}: not a text (UTF-8) file; give a run's out/config.yaml") from None
        if not isinstance(cfg, DictConfig):
            raise ConfigError(f"config={base_file}: a saved config is a mapping of keys, this file holds a list")
        check_renamed(_dotted_keys(cfg), f"config={base_file} (written by an older pairint)")
        check_saved_keys(cfg, name, base_file)
        cfg = _with_module_node(cfg)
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
            raise ConfigError(group_error(name, groups, exc)) from None
    # key=value overrides are checked against the composed config first: an unknown key gets "did you mean"
    # (never Hydra's "+key" hint, which would add a key nothing reads) and a value of the wrong type names
    # the key and the expected type; then they are applied as Hydra applies them
    for o in plain_overrides:
        check_override(cfg, o.key_or_group, o.value(), o.input_line, adding=o.is_add() or o.is_force_add(),
                       deleting=o.is_delete(), config=name)
    try:
        ConfigLoaderImpl._apply_overrides_to_config(plain_overrides, cfg)
    except HydraException as exc:
        raise ConfigError(f"{name}: {exc}") from None
    OmegaConf.set_struct(cfg, False)
    check_ranges(cfg, TRAINING_RANGES, where=f"conf/{name}.yaml")
    return cfg


class ConfigError(ValueError):
    """A config override that names no key of the composed config, or gives a value of the wrong type."""


def group_error(name: str, groups, exc: Exception) -> str:
    """Hydra's refusal of a group choice, said in pairint's terms: the unknown choice with the known ones, or
    the group that ``conf/<name>.yaml`` does not use with the configs that do (not Hydra's search path, nor its
    "+group=" hint, which would add a group nothing in this command reads)."""
    text = str(exc)
    for o in groups:
        group, choice = o.key_or_group.split("@")[0], o.value()
        if f"Could not find '{group}/{choice}'" in text:
            known = group_choices(group)
            return f"{name}: {group}={choice}: no such choice (conf/{group}/{choice}.yaml); one of {', '.join(known)}"
        if f"Could not override '{o.key_or_group}'" in text:
            users = sorted(p.stem for p in conf_dir().glob("*.yaml")
                           if re.search(rf"^\s*-\s*{re.escape(group)}(@\w+)?\s*:", p.read_text(), re.M))
            where = f"; it is a choice of {', '.join(f'conf/{u}.yaml' for u in users)}" if users else ""
            return f"{name}: {o.input_line}: conf/{name}.yaml has no {group} group{where}"
    return f"{name}: {text.splitlines()[0]}"


def _is_group_override(o) -> bool:
    """``data=caviar``, ``features@motion_features=stage2``: a config group choice, not a key."""
    key = o.key_or_group
    return o.package is not None or ("." not in key and (conf_dir() / key).is_dir())


_ALIAS = re.compile(r"\$\{[\w.]+\}")  # a value that is only another key: ${optim.lr}


def config_keys(cfg, prefix: str = "", aliases: bool = True) -> list[str]:
    """Every dotted key of a config (mappings and their leaves); ``aliases=False`` leaves out the keys whose
    value is only another key (``model.lr: ${optim.lr}``)."""
    out = []
    for k, v in (cfg.items_ex(resolve=False) if isinstance(cfg, DictConfig) else cfg.items()):
        key = f"{prefix}{k}"
        if aliases or not (isinstance(v, str) and _ALIAS.fullmatch(v)):
            out.append(key)
        if isinstance(v, (DictConfig, dict)):
            out += config_keys(v, key + ".", aliases)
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

    # an alias is never suggested: the key it follows is the one to set
    scored = sorted(((score(k), k) for k in config_keys(cfg, aliases=False)), key=lambda t: (-t[0], len(t[1])))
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


# the commands that compose each top-level conf/<name>.yaml (for "that section belongs to another command")
CONFIG_COMMANDS = {"stage1": "train / evaluate / cv stage1", "stage2": "train / evaluate stage2", "cv": "cv stage2",
                   "transfer": "transfer stage1", "transfer_stage2": "transfer stage2", "dataset": "data"}


def _top_level_sections(name: str, seen: frozenset = frozenset()) -> set[str]:
    """The top-level keys of ``conf/<name>.yaml`` composed: its own, its config groups' and those of the
    top-level configs its defaults list names (``cv.yaml`` composes ``stage2.yaml``), without composing it."""
    path = conf_dir() / f"{name}.yaml"
    if name in seen or not path.is_file():
        return set()
    raw = OmegaConf.load(path)
    sections = {str(k) for k in raw if k != "defaults"}
    for entry in raw.get("defaults") or []:
        if isinstance(entry, DictConfig):
            sections |= {str(k).split()[-1].split("@")[0].lstrip("/") for k in entry}
        elif str(entry) != "_self_":
            sections |= _top_level_sections(str(entry), seen | {name})
    return sections


def commands_with_section(section: str, besides: str) -> list[str]:
    """The commands (other than the one composing ``conf/<besides>.yaml``) whose config has ``section``: a key of
    its own or a config group it composes (``flow`` for Stage 2, infer and bench)."""
    return [f"pairint {CONFIG_COMMANDS.get(path.stem, path.stem)}" for path in sorted(conf_dir().glob("*.yaml"))
            if path.stem != besides and section in _top_level_sections(path.stem)]


def check_override(cfg: DictConfig, key: str, value, line: str, adding: bool = False, deleting: bool = False,
                   config: str | None = None) -> None:
    """Raise :class:`ConfigError` for an override naming no key of ``cfg`` (with the closest keys, or, for a
    section only other commands have, those commands) or whose value does not fit the key's current value's
    type. ``+key=v`` may only add a key under an empty mapping (such as infer's ``pipeline.backbone: {}``,
    merged over a checkpoint's own config). ``config``: the conf/<name>.yaml that ``cfg`` was composed from."""
    node = OmegaConf.select(cfg, key, default=_MISSING, throw_on_missing=False)
    if node is _MISSING:
        parent = OmegaConf.select(cfg, key.rsplit(".", 1)[0], default=_MISSING) if "." in key else cfg
        if adding and isinstance(parent, DictConfig) and len(parent) == 0:
            return
        section = key.split(".", 1)[0]
        elsewhere = commands_with_section(section, config) if config and "." in key and section not in cfg else []
        if elsewhere:
            raise ConfigError(f"{line}: `pairint {CONFIG_COMMANDS.get(config, config)}` has no {section!r} settings; "
                              f"they belong to {', '.join(f'`{c}`' for c in elsewhere)}")
        hint = suggest_keys(cfg, key)
        near = f"; did you mean {' or '.join(hint)}?" if hint else ""
        raise ConfigError(f"{line}: unknown key {key!r}{near} (the command's --help lists the main keys)")
    if deleting:
        return
    if not _fits(node, value):
        raise ConfigError(f"{line}: {key} expects {_type_name(node)} (default {_show(node)}), got {value!r}")


def _show(value) -> str:
    if isinstance(value, (DictConfig, ListConfig)):
        text = str(OmegaConf.to_container(value, resolve=False))
        return text if len(text) <= 60 else text[:57] + "..."
    return "null" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def _group_keys(group: str) -> set[str]:
    """The top-level keys of every option of config group ``group`` (conf/<group>/*.yaml)."""
    keys: set[str] = set()
    for path in sorted((conf_dir() / group).glob("*.yaml")):
        tree = OmegaConf.load(path)
        if isinstance(tree, DictConfig):
            keys |= {str(k) for k in tree if k != "defaults"}
    return keys


SAVED_CONFIG_KEYS = ("stage", "out", "data", "model")


def check_saved_keys(cfg: DictConfig, name: str, where: Path) -> None:
    """Raise :class:`ConfigError` for a key of a saved config (``config=PATH``) that nothing reads: a top-level
    key no conf/*.yaml has (``sede: 42``; a cv or transfer run saves its own sections beside the stage's), or
    one level below a section of ``conf/<name>.yaml`` that neither the composed config nor any option of its
    config group has (``flow: {scael: 0.5}``), with the closest keys. Deeper keys and open mappings (empty in
    the composed config) are not checked: their names are the user's."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        reference = OmegaConf.to_container(compose(config_name=name), resolve=False)
    # the keys every run's saved config has: a file without them is not one (a hand-written fragment)
    missing = [k for k in SAVED_CONFIG_KEYS if k in reference and k not in cfg]
    if missing:
        raise ConfigError(f"config={where}: not a saved run config (no {', '.join(missing)}); config= takes the "
                          "config.yaml a run wrote into its out folder")
    elsewhere = set().union(*(_top_level_sections(p.stem) for p in conf_dir().glob("*.yaml")))
    unknown = []
    for top in cfg:
        key = str(top)
        composed = reference.get(key, _MISSING)
        if composed is _MISSING and not (conf_dir() / key).is_dir():
            if key not in elsewhere:  # a run of cv or transfer saves its own sections beside the stage's
                unknown.append(key)
            continue
        allowed = set(composed) if isinstance(composed, dict) else set()
        if (conf_dir() / key).is_dir():  # a group: any of its options may have been chosen
            allowed |= _group_keys(key)
        node = cfg._get_node(top)
        if isinstance(node, DictConfig) and allowed:
            unknown += [f"{key}.{k}" for k in node if str(k) not in allowed]
    if unknown:
        known = OmegaConf.create(reference)
        hints = [f"{k} (did you mean {' or '.join(h)}?)" if (h := suggest_keys(known, k)) else k for k in unknown]
        raise ConfigError(f"config={where}: keys no setting reads: {'; '.join(hints)} (a misspelt key, or a "
                          f"config written by another pairint; the command's --help lists the main keys)")


def parsed_override(line: str, where: str):
    """One ``key=value`` override as the command line parses it (Hydra's grammar: typed values, lists, null,
    ``~`` and ``+``), or a ConfigError naming ``where`` and the line."""
    try:
        return OverridesParser.create().parse_overrides([line])[0]
    except HydraException as exc:
        raise ConfigError(f"{where}: {line!r}: {exc}") from None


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
        view = OmegaConf.merge(cfg, out)  # a group chosen before (data=caviar) holds its own keys (data.root)
        if OmegaConf.select(view, key, default="__missing__") == "__missing__" and not ov.startswith("+"):
            raise KeyError(f"{where}: override {ov!r}: key {key!r} is not in that saved config (config= takes a whole "
                           "config written by a run, such as its out/config.yaml)")
        if not ov.startswith("+"):  # the value's type, as without config= (a number where a number goes)
            check_override(view, key, parsed_override(ov, f"{where}: override").value(), ov)
        out = OmegaConf.merge(out, OmegaConf.from_dotlist([f"{key}={value}"]))
    return out


def _with_module_node(cfg: DictConfig) -> DictConfig:
    """A Stage 1 / 2 config saved before the LightningModules were built from ``model._target_`` gets the
    shipped module node of conf/stageN.yaml (its settings read from the saved optim / loss keys)."""
    stage = cfg.get("stage")
    model = cfg.get("model")
    if stage not in (1, 2) or not isinstance(model, DictConfig) or "_target_" in model:
        return cfg
    shipped = OmegaConf.to_container(OmegaConf.load(conf_dir() / f"stage{stage}.yaml").model, resolve=False)
    module = {k: v for k, v in shipped.items() if k not in MODEL_NETWORK_NODES}
    return OmegaConf.merge(cfg, {"model": module})  # type: ignore[return-value]


# model.* nodes holding networks (built by pairint.models.components.build_network), not module settings
MODEL_NETWORK_NODES = ("net", "relation_net")


def save_config(cfg: DictConfig, path: Path) -> None:
    """Write the resolved config atomically (private ``_`` keys left out). The module settings that follow
    other keys (``model.lr: ${optim.lr}``) stay interpolations, so that ``config=PATH optim.lr=...`` still
    reaches the module."""
    out = resolved(cfg)
    model = cfg.get("model")
    if isinstance(model, DictConfig) and isinstance(out.get("model"), dict):
        for key in model:
            if OmegaConf.is_interpolation(model, key):
                out["model"][key] = model._get_node(key)._value()  # the "${...}" text itself
    atomic_write_text(Path(path), OmegaConf.to_yaml(OmegaConf.create(out)))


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
    """Numbers in [lo, hi] (None: unbounded; ``open_lo`` / ``open_hi``: lo / hi itself excluded), integers
    only with ``integer``; ``null`` allowed unless ``required``. A list value has every element checked."""

    def __init__(self, lo: float | None = None, hi: float | None = None, *, integer: bool = False,
                 open_lo: bool = False, open_hi: bool = False, required: bool = False,
                 non_empty: bool = False) -> None:
        self.lo, self.hi, self.integer, self.open_lo, self.required = lo, hi, integer, open_lo, required
        self.open_hi = open_hi
        self.non_empty = non_empty  # a list value must hold at least one element

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        if self.lo is not None and self.hi is not None:
            return f"{kind} in {'(' if self.open_lo else '['}{self.lo:g}, {self.hi:g}{')' if self.open_hi else ']'}"
        if self.lo is not None:
            return f"{kind} {'>' if self.open_lo else '>='} {self.lo:g}"
        if self.hi is not None:
            return f"{kind} {'<' if self.open_hi else '<='} {self.hi:g}"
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
        return self.hi is None or v < self.hi or (v == self.hi and not self.open_hi)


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
        problem = range_problem(key, value, spec)
        if problem:
            raise ValueError(f"{where}: {problem}")


def range_problem(key: str, value, spec: Range | OneOf) -> str | None:
    """``"key=value must be ..."`` for the first element of ``value`` (a scalar or a list) outside ``spec``."""
    values = list(value) if isinstance(value, (list, tuple)) or OmegaConf.is_list(value) else [value]
    if not values and getattr(spec, "non_empty", False):
        return f"{key}=[] must list at least one value, each {spec.describe()}"
    for v in values:
        if not spec.ok(v):
            shown = repr(v) if len(repr(v)) <= 60 else repr(v)[:57] + "..."
            return f"{key}={shown} must be {spec.describe()}"
    return None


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
    "model.lr": Range(0, open_lo=True),  # the module's own (``${optim.lr}`` unless set there)
    "model.weight_decay": Range(0),
    # Stage 1's ground-plane and time-close settings (conf/stage1.yaml features), checked whatever the set
    "features.body_height_m": Range(0, open_lo=True),
    "features.hfov_deg": Range(0, 180, open_lo=True, open_hi=True),
    "features.velocity_window_s": Range(0, open_lo=True),
    "features.velocity_min_span_s": Range(0),
    "features.close_m": Range(0, open_lo=True),
    "features.close_heights": Range(0, open_lo=True),
    "features.time_close_cap_s": Range(0, open_lo=True),
    "features.time_close_gap_s": Range(0),
    # Stage 1's threshold choice (conf/stage1.yaml threshold), said before training rather than after it
    "threshold.objective": OneOf("membership_accuracy", "pair_f1", "group_f1"),
    "threshold.grid": Range(0, 1, required=True, non_empty=True),
}


# ------------------------------------------------------------------------------------ structured sections
# A parsed config section is a frozen dataclass whose fields carry the keys, types and defaults, and whose
# ``setting(...)`` metadata carries the range. :func:`build_section` is the one parser for all of them, so
# an unknown key, a wrong type or a value out of range reads the same in every section: one sentence naming
# the full dotted key.


class MissingKeyError(ConfigError, KeyError):
    """A required key of a structured section is absent (a KeyError too, as the hand parsers raised)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def setting(default=dataclasses.MISSING, *, check: Range | OneOf | None = None, key: str | None = None,
            ordered: bool = False):
    """A field of a structured section. ``check``: the Range / OneOf its value (each element of a list)
    must meet; ``key``: the config key when it is not the attribute's name (``set`` -> ``feature_set``);
    ``ordered``: a [low, high] pair with low < high. No default: the key is required."""
    return dataclasses.field(default=default, metadata={"check": check, "key": key, "ordered": ordered})


def _field_key(f: dataclasses.Field) -> str:
    return f.metadata.get("key") or f.name


def build_section(cls: type, section, where: str):
    """``cls`` (a dataclass) from the mapping ``section`` found at dotted key ``where``. Raises
    :class:`ConfigError` for an unknown key (with the closest keys), a value that does not convert to the
    field's type, or one outside the field's ``check``; :class:`MissingKeyError` naming every required key
    absent or null. Nested dataclass fields are built from nested mappings the same way."""
    if isinstance(section, cls):
        return section
    if isinstance(section, DictConfig):
        section = OmegaConf.to_container(section, resolve=True)
    if section is None:
        section = {}
    if not isinstance(section, Mapping):
        raise ConfigError(f"{where}: expected a mapping such as {{k: v}}, got {section!r}")
    fields, hints = _section_fields(cls)
    for key in section:
        if str(key) not in fields:
            full = f"{where}.{key}"
            near = [f"{where}.{k}" for k in suggest_keys(dict.fromkeys(fields), str(key))]  # scored without the shared prefix
            hint = f"; did you mean {' or '.join(near)}?" if near else f" (known: {', '.join(fields)})"
            raise ConfigError(f"{full}: unknown key{hint}")
    missing = [key for key, f in fields.items()
               if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               and (key not in section or (section[key] is None and not _allows_none(hints[f.name])))]
    if missing:
        raise MissingKeyError(f"{where}: missing keys {missing}")
    kwargs = {}
    for key, f in fields.items():
        full = f"{where}.{key}"
        tp = hints[f.name]
        if key not in section:
            continue
        value = _convert(section[key], tp, full)
        check = f.metadata.get("check")
        if check is not None and value is not None:
            problem = range_problem(full, value, check)
            if problem:
                raise ConfigError(problem)
        if f.metadata.get("ordered") and value is not None and not (len(value) == 2 and value[0] < value[1]):
            raise ConfigError(f"{full}: need [low, high] with low < high, got {list(value)}")
        kwargs[f.name] = value
    return cls(**kwargs)


@functools.cache
def _section_fields(cls: type) -> tuple[dict[str, dataclasses.Field], dict]:
    """(config key -> field, attribute -> type) of a section class, worked out once per class: sections are
    also parsed inside per-frame convenience calls."""
    fields = {_field_key(f): f for f in dataclasses.fields(cls) if f.init}
    return fields, typing.get_type_hints(cls)


def _allows_none(tp) -> bool:
    return tp is typing.Any or type(None) in typing.get_args(tp)


_TYPE_WORDS = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _convert(value, tp, where: str):
    """``value`` as type ``tp`` (bool, int, float, str, tuple[...], a dataclass, X | None, Any)."""
    if tp is typing.Any:
        return value
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(value, inner, where)
    if dataclasses.is_dataclass(tp):
        return build_section(tp, value, where)
    if origin is tuple:
        if isinstance(value, ListConfig):  # a config list inside a plain mapping
            value = OmegaConf.to_container(value, resolve=True)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list such as [a,b], got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected a list of {len(args)} values, got {list(value)!r}")
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping such as {{k: v}}, got {value!r}")
        return dict(value)
    scalar = _scalar(value, tp)
    if scalar is _MISSING:
        raise ConfigError(f"{where}: expected {_TYPE_WORDS[tp]}, got {value!r}")
    return scalar


def _scalar(value, tp):
    """``value`` as bool / int / float / str, or _MISSING when it is not one (a bool is never a number; a
    number given as a string, as an environment variable gives it, is read)."""
    if tp is bool:
        return value if isinstance(value, bool) else _MISSING
    if isinstance(value, (bool, list, tuple, Mapping)):
        return _MISSING
    if tp is str:
        return str(value)
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            return _MISSING
    if tp is float:
        return float(value)
    if tp is int:
        return int(value) if float(value).is_integer() else _MISSING
    raise TypeError(f"build_section: unsupported field type {tp!r}")
