"""Trainer set-up shared by both stages: best / last checkpoints, early stopping, resume, and the final
checkpoint written through Lightning's own ``Trainer.save_checkpoint``."""

from __future__ import annotations

import inspect
import json
import shutil
from functools import partial
from pathlib import Path

import lightning as L
from hydra.errors import InstantiationException
from hydra.utils import get_class, instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from pairint.config import MODEL_NETWORK_NODES, ConfigError, resolved, suggest_keys
from pairint.io import atomic_write, atomic_write_json, first_process
from pairint.models.checkpoints import read_checkpoint
from pairint.training.callbacks import killed_on_stop, progress_callbacks
from pairint.training.mlflow_logging import flatten_params, record_run_id


def fit_best(cfg: DictConfig, out: Path, model: L.LightningModule, dm, logger, monitor: str, callbacks=None):
    """Fit (resuming from out/checkpoints/last.ckpt when ``resume=true``) and return (trainer, the best
    checkpoint's model, or the last epoch's with ``fit.keep=last``); the model is None on DDP ranks other
    than 0. ``callbacks``: live callbacks added to the configured ones (a sweep's pruner)."""
    keep = str(cfg.fit.get("keep", "best"))
    if keep not in ("best", "last"):
        raise ValueError(f"fit.keep={keep!r}: expected best or last")
    trainer = make_trainer(cfg, out, logger, monitor=monitor, extra_callbacks=callbacks)
    last = out / "checkpoints" / "last.ckpt"
    resuming = bool(cfg.resume) and last.exists()
    check_resumable(cfg, out, resuming)
    if logger is not None:
        log_params(logger, flatten_params(resolved(cfg)), resuming=resuming)
        record_run_id(logger, out)
    with killed_on_stop(logger):  # SIGINT / SIGTERM: MLflow run KILLED, exit 130 / 143 (pairint.training.callbacks)
        trainer.fit(model, datamodule=dm, ckpt_path=str(last) if resuming else None, weights_only=True)
    if not trainer.is_global_zero:
        return trainer, None
    path = next(c for c in trainer.checkpoint_callbacks if c.monitor).best_model_path
    if keep == "last" or not path:  # the model as fit() left it: the final epoch's, as in last.ckpt
        model.extra["epoch"] = trainer.current_epoch - 1
        return trainer, model
    # the best weights go into the trainer's own module (not a copy), so that save_final_checkpoint can
    # write it through Trainer.save_checkpoint
    best = read_checkpoint(path)
    model.on_load_checkpoint(best)
    model.load_state_dict(best["state_dict"])
    model.eval()
    model.extra["epoch"] = int(best["epoch"])
    return trainer, model


# What decides the rows a run learns from and the model it fits: a resume must not change them. (The trainer,
# callbacks and optimiser settings may change on resume: a longer max_epochs, a lower learning rate.)
RUN_KEY_SECTIONS = ("data", "seed", "features", "motion_features", "flow", "backbone", "model", "loss", "fit",
                    "augment", "stage1_checkpoint")
RUN_KEY_FILE = "run_key.json"


# the module's own copies of the optimiser and schedule settings (model.lr: ${optim.lr}, ...)
RESUMABLE_MODEL_KEYS = ("lr", "weight_decay", "max_epochs", "scheduler")


# of data.splits, the ones training reads (the test split, and data.split, are what evaluate scores)
TRAINED_SPLITS = ("train", "val", "stage1_train")


def run_key(cfg: DictConfig) -> dict:
    """The sections of ``cfg`` (resolved) that :data:`RUN_KEY_SECTIONS` names, less what training never reads."""
    plain_cfg = resolved(cfg)
    key = {k: plain_cfg[k] for k in RUN_KEY_SECTIONS if k in plain_cfg}
    if isinstance(key.get("model"), dict):
        key["model"] = {k: v for k, v in key["model"].items() if k not in RESUMABLE_MODEL_KEYS}
    if isinstance(key.get("data"), dict):
        data = {k: v for k, v in key["data"].items() if k != "split"}
        if isinstance(data.get("splits"), dict):
            data["splits"] = {k: v for k, v in data["splits"].items() if k in TRAINED_SPLITS}
        key["data"] = data
    return key


def check_resumable(cfg: DictConfig, out: Path, resuming: bool) -> None:
    """A fresh run records its :func:`run_key` in out/run_key.json; a resume (``resume=true`` with a
    last.ckpt) must have the same one, or its folder would go on training a model on other data: a cv fold
    folder resumed under another ``cv.fold_seed`` holds out other scenes than it trained on. Runs written
    before the key resume as before."""
    # beside the checkpoints folder, not in it: Lightning warns of a checkpoint folder that is not empty
    key_file = out / RUN_KEY_FILE
    key = json.loads(json.dumps(run_key(cfg), default=str))  # as it reads back from the file
    if resuming and key_file.is_file():
        shown = changed_keys_said(json.loads(key_file.read_text()), key)
        if shown:
            raise ConfigError(f"resume=true: {out / 'checkpoints' / 'last.ckpt'} was trained with other settings "
                              f"({shown}); resuming would go on training it on other data. Run with resume=false "
                              "to start afresh, or give another out")
        return
    if first_process() and not resuming:
        key_file.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(key_file, key)


def changed_keys_said(a, b) -> str:
    """The dotted keys whose values differ between two plain configs, the first 8 named ("" when none)."""
    changed = sorted(changed_keys(a, b))
    return ", ".join(changed[:8]) + (f" and {len(changed) - 8} more" if len(changed) > 8 else "")


def changed_keys(a, b, prefix: str = ""):
    """Dotted keys whose values differ between two plain configs."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            yield from changed_keys(a.get(k), b.get(k), f"{prefix}{k}.")
    elif a != b:
        yield prefix.rstrip(".")


def log_params(logger, params: dict, resuming: bool) -> None:
    """The run's settings as MLflow params. A resumed run (the same MLflow run, :func:`resumed_run_id`) keeps
    the params it has, which MLflow never changes: from then on the logger (Lightning logs the module's
    hyper-parameters too) logs only new keys, and a setting the resume changed (a longer max_epochs) becomes a
    ``resumed.KEY`` tag."""
    if resuming:
        logger.log_hyperparams = partial(_new_params_only, logger, logger.log_hyperparams)
    logger.log_hyperparams(params)


def _new_params_only(logger, log_hyperparams, params, *args, **kwargs) -> None:
    from lightning.fabric.utilities.logger import _convert_params, _flatten_dict  # noqa: PLC0415

    flat = _flatten_dict(_convert_params(params))
    client, run_id = logger.experiment, logger.run_id
    logged = client.get_run(run_id).data.params
    log_hyperparams({k: v for k, v in flat.items() if k not in logged}, *args, **kwargs)
    for k, v in flat.items():
        if k in logged and logged[k] != str(v)[:len(logged[k])]:
            client.set_tag(run_id, f"resumed.{k}", str(v)[:5000])


def make_trainer(cfg: DictConfig, out: Path, logger, monitor: str, extra_callbacks=None, mode: str = "max") -> L.Trainer:
    """``instantiate(cfg.trainer)`` with best/last checkpoints under out/checkpoints (cleared unless resuming),
    the configured callbacks (``cfg.callbacks``: early stopping on ``monitor``) and ``extra_callbacks``."""
    if first_process() and not cfg.get("resume") and (out / "checkpoints").is_dir():
        shutil.rmtree(out / "checkpoints")  # a fresh run: stale best/last files must not be picked up

    callbacks = [
        ModelCheckpoint(dirpath=out / "checkpoints", filename="best", monitor=monitor, mode=mode, save_top_k=1),
        # Lightning >= 2.6 writes save_last's last.ckpt only when a top-k file is written too, so it would
        # trail at the best epoch; a second, unmonitored checkpoint overwrites last.ckpt every epoch instead
        ModelCheckpoint(dirpath=out / "checkpoints", filename="last", monitor=None, save_top_k=1,
                        enable_version_counter=False),
        *configured_callbacks(cfg, monitor, mode),
        *(extra_callbacks or []),
        *progress_callbacks(f"stage{cfg.get('stage', '')}", monitor, out, mode),  # one line per epoch; last.ckpt on stop
    ]
    return instantiate_node(cfg.trainer, "trainer", callbacks=callbacks, logger=logger if logger is not None else False)


def instantiate_node(node, where: str, **kwargs):
    """``hydra.utils.instantiate(node, **kwargs)`` with an error naming the config key."""
    if not isinstance(node, DictConfig) or "_target_" not in node:
        raise ValueError(f"{where}: expected a config node with _target_ (see pairint/conf/{where}/)")
    try:
        return instantiate(node, **kwargs)
    except InstantiationException as exc:
        raise ValueError(f"{where}: {str(exc).splitlines()[-1][:400]}") from exc


def build_module(model_cfg: DictConfig, expected: type[L.LightningModule], net, **from_data) -> L.LightningModule:
    """``instantiate(model_cfg)`` (``_target_``: the stage's LightningModule, its settings beside it) with the
    network ``net`` and the arguments known only from the data (``from_data``: class weights, feature names)
    injected. The network nodes (model.net, model.relation_net) are built by build_network, never here."""
    settings = {k: v for k, v in OmegaConf.to_container(model_cfg, resolve=True).items()
                if k not in MODEL_NETWORK_NODES}
    target = settings.get("_target_")
    try:
        cls = get_class(str(target))
    except Exception as exc:  # noqa: BLE001 (hydra raises ImportError, ValueError, ... for a bad path)
        raise ValueError(f"model._target_={target!r}: {' '.join(str(exc).split())[:300]}") from None
    if not (isinstance(cls, type) and issubclass(cls, expected)):  # the checkpoint loader rebuilds this class
        raise ValueError(f"model._target_={target!r}: expected a {expected.__name__} (or a subclass)")
    # the modules take **legacy_net_args (old checkpoints), so a misspelt setting would land there: name it
    accepted = {n for n, prm in inspect.signature(cls).parameters.items() if prm.kind is not prm.VAR_KEYWORD}
    for key in settings:
        if key != "_target_" and key not in accepted:
            near = suggest_keys(dict.fromkeys(sorted(accepted - set(from_data) - {"net"})), key)
            hint = f"; did you mean {' or '.join(f'model.{k}' for k in near)}?" if near else ""
            raise ConfigError(f"model.{key}: unknown key{hint} ({cls.__name__} takes {sorted(accepted)})")
    return instantiate_node(OmegaConf.create(settings), "model", net=net, _convert_="all", **from_data)


def configured_callbacks(cfg: DictConfig, monitor: str, mode: str) -> list:
    """Every ``_target_`` node under ``cfg.callbacks``; a ``monitor`` left ??? is the stage's metric."""
    out = []
    for name, node in (cfg.get("callbacks") or {}).items():
        if node is None:  # callbacks.early_stopping=null switches one off
            continue
        if "monitor" in node.keys() and OmegaConf.is_missing(node, "monitor"):  # `in` is False for ???
            node = OmegaConf.merge(node, {"monitor": monitor, "mode": mode})  # instantiate resolves ??? first
        out.append(instantiate_node(node, f"callbacks.{name}"))
    return out


def save_final_checkpoint(trainer: L.Trainer, model: L.LightningModule | None, path: Path) -> None:
    """Write ``path`` (best.ckpt) through ``Trainer.save_checkpoint``: weights, hyper-parameters and the
    module's ``on_save_checkpoint`` extras (kind, format, feature names, threshold), no optimizer state.

    Call it on every rank: Lightning writes on rank 0 and waits for the others at its barrier (``model`` is
    None on the other ranks). Rank 0 writes a temporary file and renames it, so a killed run never leaves
    a half-written best.ckpt."""
    if not trainer.is_global_zero:
        trainer.save_checkpoint(path, weights_only=True)  # writes nothing here: joins rank 0's barrier
        return
    if model is not trainer.lightning_module:
        raise ValueError("save_final_checkpoint: the model is not the trainer's module (Lightning saves that one)")
    atomic_write(Path(path), lambda tmp: trainer.save_checkpoint(tmp, weights_only=True))


def flat_metrics(metrics: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in metrics.items():
        if isinstance(v, dict):
            out.update(flat_metrics(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = v
    return out
