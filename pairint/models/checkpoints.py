"""Checkpoint files for inference and resuming: read with ``weights_only=True`` whatever the environment says
(a pickled object in a ``.ckpt`` cannot run code), checked for their kind before use, and errors that name the
file. The runtime loads models through here and nothing else, into the plain predictors of
pairint.models.predictors: loading a model imports no Lightning."""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import TypeVar

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file
from torch.utils.flop_counter import FlopCounterMode

from pairint.io import atomic_write, checkpoint_file_problem
from pairint.models.components.registry import build_network
from pairint.models.predictors import (CHECKPOINT_FORMAT, TRAINING_ONLY_STATE, Stage1Inference, Stage1Predictor,
                                       Stage2Predictor, upgraded_stage2_state)

P = TypeVar("P", Stage1Predictor, Stage2Predictor)


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable, unsafe or of the wrong kind; the message names the file."""


def read_checkpoint(path, key: str = "checkpoint") -> dict:
    """The checkpoint dict of ``path``, read with ``weights_only=True`` (tensors and plain containers only);
    a ``.safetensors`` file (the shipped models: tensors plus a JSON header) is read without any pickle.
    ``key``: the config key that named the file, as errors show it (``stage1=...``, ``checkpoint=...``)."""
    path = Path(path).expanduser()  # as the preflight check and the weights loaders expand it
    problem = checkpoint_file_problem(path)
    if problem is not None:
        raise CheckpointError(f"{key}={path}: {problem}")
    if path.suffix == ".safetensors":
        return read_safetensors(path, key)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        reason = _unpickling_reason(str(exc))
        if "GLOBAL" in reason:  # weights_only refuses any global outside torch's allow-list: foreign or malicious
            raise CheckpointError(f"{key}={path}: refused, it holds objects other than tensors and plain "
                                  f"values, whose loading could run code ({reason})") from exc
        raise CheckpointError(f"{key}={path}: not a readable PyTorch checkpoint (truncated or another "
                              f"format: {reason})") from exc
    except Exception as exc:  # noqa: BLE001 (torch.load on junk raises about anything: IndexError, KeyError, ...)
        raise CheckpointError(f"{key}={path}: not a readable PyTorch checkpoint (truncated or another "
                              f"format: {type(exc).__name__})") from exc
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise CheckpointError(f"{key}={path}: not a pairint / Lightning checkpoint (no state_dict)")
    return ckpt


def _unpickling_reason(message: str) -> str:
    """The line of torch's weights-only error that says what was refused (not its advice to turn it off)."""
    lines = [ln.strip() for ln in message.splitlines() if ln.strip()]
    for ln in lines:
        if "GLOBAL" in ln or "Unsupported" in ln:
            return ln.replace("WeightsUnpickler error: ", "")[:200]
    return (lines[-1] if lines else "unpickling failed")[:200]


HEADER_KEY = "pairint"  # the safetensors metadata entry holding the JSON header


def read_safetensors(path: Path, key: str = "checkpoint") -> dict:
    """A checkpoint dict from a safetensors file: its tensors, and hyper-parameters and pairint extras from
    the JSON header."""
    try:
        with safe_open(str(path), framework="pt") as f:
            header = json.loads((f.metadata() or {})[HEADER_KEY])
            state = {k: f.get_tensor(k) for k in f.keys()}
    except (KeyError, json.JSONDecodeError, SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{key}={path}: not a pairint safetensors model (needs tensors and a "
                              f"'{HEADER_KEY}' JSON header: {type(exc).__name__})") from exc
    if not isinstance(header, dict) or not isinstance(header.get("hyper_parameters"), dict):
        raise CheckpointError(f"{key}={path}: its '{HEADER_KEY}' header has no hyper_parameters")
    return {"state_dict": state, "hyper_parameters": header["hyper_parameters"], "pairint": header.get("pairint", {}),
            "epoch": header.get("epoch")}


def write_safetensors(ckpt: dict, path: Path) -> None:
    """Tensors to ``path`` (safetensors) with the hyper-parameters and pairint extras as a JSON header."""
    header = {"hyper_parameters": ckpt.get("hyper_parameters") or {}, "pairint": ckpt.get("pairint") or {},
              "epoch": ckpt.get("epoch")}
    state = {k: v.detach().contiguous() for k, v in ckpt["state_dict"].items()}
    atomic_write(Path(path), lambda p: save_file(state, str(p), metadata={HEADER_KEY: json.dumps(header, default=list)}))


def checkpoint_kind(ckpt: dict) -> str | None:
    """``stage1`` / ``stage2`` as recorded by pairint (older files: told apart by their hyper-parameters)."""
    kind = (ckpt.get("pairint") or {}).get("kind")
    if kind is not None:
        return str(kind)
    hp = ckpt.get("hyper_parameters") or {}
    if "spatial_dim" in hp:
        return "stage2"
    if "in_dim" in hp:
        return "stage1"
    return None


def _check_entries(ckpt: dict, where: str) -> None:
    """The types of a checkpoint's entries, before any is used: a hand-edited or foreign file is a CheckpointError
    naming it, not an AttributeError from deep inside the loader."""
    for entry in ("pairint", "hyper_parameters", "state_dict"):
        if ckpt.get(entry) is not None and not isinstance(ckpt[entry], dict):
            raise CheckpointError(f"{where}: its '{entry}' entry is a {type(ckpt[entry]).__name__}, not a mapping")
    bad = [k for k, v in (ckpt.get("state_dict") or {}).items() if not isinstance(v, torch.Tensor)]
    if bad:
        raise CheckpointError(f"{where}: state_dict entries that are not tensors: {bad[:5]}")


def load_predictor(cls: type[P], path, strict: bool = True, key: str = "checkpoint", epoch_state: bool = False) -> P:
    """Build the predictor ``cls`` from the file's hyper-parameters and load its weights and pairint extras,
    in eval mode (``key``: the config key that named the file, for the errors). A checkpoint Lightning saved
    during training (``OUT/checkpoints/best.ckpt`` or ``last.ckpt``: the weights of an epoch, without the run's
    config, feature names, window or fitted calibration) is refused unless ``epoch_state`` (what a fold's raw
    probabilities need): scored as a finished model it would run another feature set, threshold or window."""
    ckpt = read_checkpoint(path, key)
    _check_entries(ckpt, f"{key}={path}")
    kind = checkpoint_kind(ckpt)
    if kind != cls.KIND:
        hint = {"stage1": "pairint train stage1", "stage2": "pairint train stage2"}.get(kind or "", "")
        raise CheckpointError(f"{key}={path}: a {kind or 'unknown'} checkpoint where a {cls.KIND} one is "
                              f"needed{f' (it was written by `{hint}`)' if hint else ''}")
    mid_training = "optimizer_states" in ckpt and "config" not in (ckpt.get("pairint") or {})
    if mid_training and not epoch_state:
        raise CheckpointError(f"{key}={path}: a checkpoint Lightning saved during training (an epoch's weights, "
                              "without the run's config, threshold, calibration or window); give the run's "
                              "OUT/best.ckpt, which pairint train writes when it ends")
    version = (ckpt.get("pairint") or {}).get("format", 1)
    if isinstance(version, bool) or not isinstance(version, int):
        raise CheckpointError(f"{key}={path}: its format {version!r} is not a version number")
    if version > CHECKPOINT_FORMAT:
        raise CheckpointError(f"{key}={path}: format {version} is newer than this pairint reads "
                              f"({CHECKPOINT_FORMAT}); upgrade pairint")
    hparams = dict(ckpt.get("hyper_parameters") or {})
    net_cfg = hparams.pop("net", None)
    try:
        # the net's saved config names a registered network, or the file refused; files without one
        # (written before networks were injected) rebuild the default network from their old hparams
        net = build_network(net_cfg, where=f"{key}={path}: hyper_parameters.net") if net_cfg is not None else None
    except ValueError as exc:
        raise CheckpointError(str(exc)) from exc
    state = {k: v for k, v in ckpt["state_dict"].items() if not k.startswith(TRAINING_ONLY_STATE)}
    try:
        model = cls(net if net is not None else cls.network_from_legacy(hparams), hparams, ckpt.get("pairint"))
        fit = model.load_state_dict(upgraded_stage2_state(state) if cls.KIND == "stage2" else state, strict=False)
    except (TypeError, RuntimeError, KeyError, ValueError) as exc:
        # torch's load_state_dict error says what its first line only announces on the lines after it
        said = " ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip())
        raise CheckpointError(f"{key}={path}: does not fit this version's {cls.KIND} model ({said[:300]})") from exc
    if strict and (fit.missing_keys or fit.unexpected_keys):
        raise CheckpointError(f"{key}={path}: does not fit this version's {cls.KIND} model (weights missing "
                              f"{fit.missing_keys[:8]}, weights it has no place for {fit.unexpected_keys[:8]})")
    model.eval()
    model.checkpoint_file = str(path)  # named in the pipeline's feature-set check
    return model


# The default models shipped inside the package (tensors + JSON header; see pretrained/MODEL_CARD.md and
# `make pretrained`): `stage1=pretrained` / `stage2=pretrained` name them.
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
PRETRAINED = "pretrained"


def checkpoint_path(path, kind: str) -> Path:
    """``path``, or for ``pretrained`` the shipped model of ``kind``."""
    if str(path) != PRETRAINED:
        return Path(path)
    shipped = PRETRAINED_DIR / f"{kind}.safetensors"
    if not shipped.is_file():
        raise CheckpointError(f"{kind}=pretrained: this installation ships no {shipped.name} "
                              "(rebuild it with `make pretrained`, or give a checkpoint file)")
    return shipped


def load_stage1(path, key: str = "checkpoint", epoch_state: bool = False) -> Stage1Predictor:
    return load_predictor(Stage1Predictor, checkpoint_path(path, "stage1"), key=key, epoch_state=epoch_state)


def load_stage2(path, key: str = "checkpoint", epoch_state: bool = False) -> Stage2Predictor:
    return load_predictor(Stage2Predictor, checkpoint_path(path, "stage2"), key=key, epoch_state=epoch_state)


def stage1_cost(model: Stage1Inference) -> dict:
    """Parameters and FLOPs per pair (torch.utils.flop_counter; a multiply-add counts 2)."""
    model.eval()
    with FlopCounterMode(display=False) as fc, torch.no_grad():
        model(torch.zeros(1, model.net.in_dim))
    return {"params": int(sum(p.numel() for p in model.parameters())), "flops_per_pair": int(fc.get_total_flops())}
