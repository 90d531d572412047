"""Configs: small YAML files in ``conf/`` composed per stage, dataset and backbone (Hydra's compose API),
overridden on the command line with ``key=value``."""

from __future__ import annotations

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
        return cfg
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name=name, overrides=rest)
    OmegaConf.set_struct(cfg, False)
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
    """Plain dict of the config; top-level keys starting with ``_`` (runtime plumbing, not configuration) are
    left out."""
    out = OmegaConf.to_container(cfg, resolve=True)
    return {k: v for k, v in out.items() if not str(k).startswith("_")}  # type: ignore[union-attr]
