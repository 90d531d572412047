"""The network registry: every network a config or a checkpoint may name is registered here once, by a short
name, and is built only through :func:`build_network`.

A registered network records the arguments it was built with (``net.build_config``, a plain dict with
``_target_``), so a LightningModule can save the net's config in its checkpoint and the loader can rebuild it.
Checkpoints never run code: :func:`build_network` instantiates only a ``_target_`` that is a registered class,
with plain values (no nested ``_target_``)."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Mapping

from omegaconf import DictConfig, ListConfig, OmegaConf
from torch import nn

NETWORKS: dict[str, type[nn.Module]] = {}


def target_path(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _plain(value):
    if isinstance(value, (DictConfig, ListConfig)):
        value = OmegaConf.to_container(value, resolve=True)
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def register_network(name: str):
    """Class decorator: registers ``cls`` as ``name`` and makes each instance record its build config."""

    def wrap(cls: type[nn.Module]) -> type[nn.Module]:
        if name in NETWORKS and NETWORKS[name] is not cls:
            raise ValueError(f"network name {name!r} is registered twice ({target_path(NETWORKS[name])}, {target_path(cls)})")
        signature = inspect.signature(cls.__init__)
        init = cls.__init__

        @functools.wraps(init)
        def recording_init(self, *args, **kwargs):
            bound = signature.bind(self, *args, **kwargs)
            bound.apply_defaults()
            init(self, *args, **kwargs)
            arguments = {k: _plain(v) for k, v in bound.arguments.items() if k != "self"}
            self.build_config = {"_target_": target_path(cls), **arguments}

        cls.__init__ = recording_init
        cls.network_name = name
        NETWORKS[name] = cls
        return cls

    return wrap


def registered_class(target: str, where: str) -> type[nn.Module]:
    """The registered class whose import path (or registry name) is ``target``; ValueError naming ``where``."""
    by_path = {target_path(c): c for c in NETWORKS.values()}
    cls = by_path.get(str(target)) or NETWORKS.get(str(target))
    if cls is None:
        raise ValueError(f"{where}: _target_={target!r} is not a registered network (registered: "
                         f"{', '.join(sorted(by_path))}); only networks in pairint.models.components.NETWORKS are built")
    return cls


def _check_plain(value, where: str) -> None:
    """No nested ``_target_`` (or other Hydra ``_..._`` key): nothing but the network's own class is built."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            if str(k).startswith("_") and str(k).endswith("_"):
                raise ValueError(f"{where}: nested key {k!r} refused (a network's arguments are plain values)")
            _check_plain(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]")


def build_network(net_cfg, where: str = "model.net", **fill) -> nn.Module:
    """Instantiate a registered network from its config (``_target_`` + arguments) with ``fill`` (the sizes
    known only from the data, e.g. ``in_dim``) filled in; a ValueError names ``where`` and the bad key."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    cfg = _plain(net_cfg)
    if not isinstance(cfg, dict) or "_target_" not in cfg:
        raise ValueError(f"{where}: expected a network config with _target_, got {cfg!r}")
    cls = registered_class(cfg["_target_"], where)
    args = {k: v for k, v in cfg.items() if k != "_target_"}
    _check_plain(args, where)
    params = inspect.signature(cls).parameters
    unknown = sorted(set(args) | set(fill)) if not params else sorted((set(args) | set(fill)) - set(params))
    if unknown:
        raise ValueError(f"{where}: {target_path(cls)} has no argument(s) {unknown} (it takes {sorted(params)})")
    args.update(fill)
    missing = sorted(k for k, v in args.items() if v == "???")
    if missing:
        raise ValueError(f"{where}: {missing} must be set (they are ??? in the config)")
    node = OmegaConf.create({"_target_": target_path(cls), **args})
    try:
        return instantiate(node, _recursive_=False, _convert_="all")
    except InstantiationException as exc:
        raise ValueError(f"{where}: could not build {target_path(cls)}: {str(exc).splitlines()[-1][:300]}") from exc


def network_config(net: nn.Module) -> dict:
    """The plain config that rebuilds ``net`` (recorded when a registered network is built)."""
    cfg = getattr(net, "build_config", None)
    if cfg is None:
        raise ValueError(f"{type(net).__name__} is not a registered network (decorate it with @register_network)")
    return dict(cfg)
