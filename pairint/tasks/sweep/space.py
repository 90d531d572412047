"""What a sweep searches: the search space of ``conf/sweep/<name>.yaml`` (:class:`SearchSpace`, one
:class:`Param` per searched key), and which command-line overrides configure the sweep rather than the stage."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf

from pairint.config import ConfigError, OneOf, build_section, conf_dir, setting

SWEEP_CONFIG = "sweep"  # conf/sweep.yaml, and the search-space group conf/sweep/
PARAM_FIELDS = {"type", "low", "high", "log", "step", "choices", "group"}
MISSING = object()  # OmegaConf.select default: tells an absent key from a null one


# -------------------------------------------------------------------------------------------- overrides
def sweep_keys() -> set[str]:
    """Top-level keys of conf/sweep.yaml and its search-space group: overrides of these configure the sweep."""
    raw = OmegaConf.load(conf_dir() / f"{SWEEP_CONFIG}.yaml")
    return (set(raw.keys()) - {"defaults"}) | {SWEEP_CONFIG}


def split_overrides(overrides: list[str]) -> tuple[list[str], list[str]]:
    """(sweep overrides, stage overrides): a ``key=value`` whose top-level key is a sweep key goes to the sweep."""
    keys = sweep_keys()
    sweep, stage = [], []
    for ov in overrides:
        if "=" not in ov:
            raise ValueError(f"override {ov!r}: expected key=value")
        top = ov.split("=", 1)[0].lstrip("+~").split(".", 1)[0].split("@", 1)[0]
        (sweep if top in keys else stage).append(ov)
    return sweep, stage


def override_key(ov: str) -> str:
    """The config key an override sets (``+a.b=1`` -> ``a.b``)."""
    return ov.split("=", 1)[0].lstrip("+~")


# ----------------------------------------------------------------------------------------- search space
@dataclass
class Param:
    """One searched config key. Categorical choices that are not primitives (lists such as hidden sizes) are
    handed to Optuna as JSON strings, which is what the study stores and plots, and decoded for the config."""

    name: str
    distribution: optuna.distributions.BaseDistribution
    group: bool = False
    encoded: bool = False

    def suggest(self, trial: optuna.Trial) -> Any:
        d = self.distribution
        if isinstance(d, optuna.distributions.FloatDistribution):
            return trial.suggest_float(self.name, d.low, d.high, log=d.log, step=d.step)
        if isinstance(d, optuna.distributions.IntDistribution):
            return trial.suggest_int(self.name, d.low, d.high, log=d.log, step=d.step)
        return self.decode(trial.suggest_categorical(self.name, d.choices))

    def decode(self, value: Any) -> Any:
        return json.loads(value) if self.encoded else value


@dataclass(frozen=True)
class _SpaceSection:
    """conf/sweep/<name>.yaml as build_section reads it (each ``params`` entry is read by parse_param)."""

    target: str
    objective: str
    direction: str = setting(check=OneOf("maximize", "minimize"))
    monitor: str = setting()
    params: dict = setting()


@dataclass
class SearchSpace:
    name: str
    where: Path
    target: str
    objective: str
    direction: str
    monitor: str
    params: list[Param]

    @classmethod
    def from_config(cls, space_cfg: DictConfig | None, name: str, target: str) -> SearchSpace:
        where = conf_dir() / SWEEP_CONFIG / f"{name}.yaml"
        if space_cfg is None:
            raise FileNotFoundError(f"sweep={name}: no search space {where}")
        try:
            raw = build_section(_SpaceSection, space_cfg, SWEEP_CONFIG)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if raw.target != target:
            raise ValueError(f"{where}: target is {raw.target!r}, not {target!r}: "
                             f"use `pairint sweep {raw.target} sweep={name}` or a {target} space")
        for field in ("objective", "monitor"):
            if not getattr(raw, field):
                raise ValueError(f"{where}: `{field}` is empty")
        if not raw.params:
            raise ValueError(f"{where}: `params` is empty: nothing to search")
        params = [parse_param(key, spec, where) for key, spec in raw.params.items()]
        return cls(name, where, target, raw.objective, raw.direction, raw.monitor, params)

    def suggest(self, trial: optuna.Trial) -> dict[str, Any]:
        return {p.name: p.suggest(trial) for p in self.params}

    def decoded(self, params: dict[str, Any]) -> dict[str, Any]:
        """A trial's stored params as config values."""
        by_name = {p.name: p for p in self.params}
        return {k: by_name[k].decode(v) if k in by_name else v for k, v in params.items()}

    def check_against(self, base: DictConfig, stage_overrides: list[str]) -> None:
        """Fail before any trial: searched keys must exist (group choices must be files) and must not also be
        fixed by a command-line override."""
        fixed = {override_key(ov) for ov in stage_overrides}
        for p in self.params:
            if p.name in fixed:
                raise ValueError(f"{p.name} is searched ({self.where}) and also set on the command line; "
                                 f"drop one (or write a search space without it)")
            if p.group:
                for choice in p.distribution.choices:
                    if not (conf_dir() / p.name / f"{choice}.yaml").is_file():
                        raise ValueError(f"{self.where}: params.{p.name}: no config group file "
                                         f"{conf_dir() / p.name / f'{choice}.yaml'}")
            elif OmegaConf.select(base, p.name, default=MISSING) is MISSING:
                raise KeyError(f"{self.where}: params.{p.name}: no such key in the {self.target} config")


def parse_param(name: str, spec: Any, where: Path) -> Param:
    if not isinstance(spec, dict) or "type" not in spec:
        raise ValueError(f"{where}: params.{name}: expected {{type: float|int|categorical, ...}}, got {spec!r}")
    unknown = set(spec) - PARAM_FIELDS
    if unknown:
        raise ValueError(f"{where}: params.{name}: unknown field(s) {sorted(unknown)} (allowed: {sorted(PARAM_FIELDS)})")
    kind, group = spec["type"], bool(spec.get("group", False))
    try:
        if kind in ("float", "int"):
            if "low" not in spec or "high" not in spec:
                raise ValueError("needs low and high")
            if group:
                raise ValueError("group: true needs type: categorical")
            if kind == "float":
                dist = optuna.distributions.FloatDistribution(float(spec["low"]), float(spec["high"]),
                                                              log=bool(spec.get("log", False)), step=spec.get("step"))
            else:
                dist = optuna.distributions.IntDistribution(int(spec["low"]), int(spec["high"]),
                                                            log=bool(spec.get("log", False)),
                                                            step=int(spec.get("step") or 1))
            return Param(name, dist)
        if kind == "categorical":
            choices = spec.get("choices")
            if not isinstance(choices, list) or not choices:
                raise ValueError("needs a non-empty choices list")
            encoded = any(isinstance(c, (list, dict)) for c in choices)
            if group and not all(isinstance(c, str) for c in choices):
                raise ValueError("config-group choices must be names (strings)")
            stored = [json.dumps(c) for c in choices] if encoded else choices
            if len(set(map(str, stored))) != len(stored):
                raise ValueError("choices repeat")
            return Param(name, optuna.distributions.CategoricalDistribution(stored), group=group, encoded=encoded)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}: params.{name}: {exc}") from exc
    raise ValueError(f"{where}: params.{name}: type={kind!r}: expected float | int | categorical")
