"""The Optuna study of a sweep: its RDB storage (sqlite under mlruns/ by default, or any SQLAlchemy URL shared by
workers), sampler and pruner from conf/sweep.yaml, the first-use lock of a shared sqlite file, the check that a
resumed study optimises the same thing, and the trial user attrs the sweep keeps."""

from __future__ import annotations

import contextlib
import fcntl
import warnings
from collections.abc import Iterator
from pathlib import Path

import optuna
from omegaconf import DictConfig, OmegaConf
from sqlalchemy.engine import make_url

from pairint.tasks.sweep.space import SearchSpace
from pairint.training.trainer import changed_keys_said

# study / trial user attrs
PARENT_RUN_ATTR = "mlflow_parent_run_id"
CONFIG_ATTR = "config"
RUN_ATTR = "mlflow_run_id"
OUT_ATTR = "out"
ERROR_ATTR = "error"


def sqlite_file(url: str) -> Path | None:
    """The database file of a ``sqlite:///`` URL (None for other URLs and in-memory sqlite)."""
    if not str(url).startswith("sqlite:///"):
        return None
    rest = str(url)[len("sqlite:///"):].split("?", 1)[0]
    return Path(rest) if rest and rest != ":memory:" else None


def redacted(url: str) -> str:
    """The URL with its password hidden (for logs, reports and MLflow params)."""
    try:
        return make_url(str(url)).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy parses: Optuna will say why
        return str(url)


def study_storage(scfg: DictConfig) -> optuna.storages.RDBStorage:
    url = str(scfg.storage)
    engine_kwargs = None
    path = sqlite_file(url)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        # workers on one file wait for each other's writes instead of failing with "database is locked"
        engine_kwargs = {"connect_args": {"timeout": 60}}
    heartbeat = int(scfg.heartbeat_s) if scfg.heartbeat_s else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeats: stable since 2.9
        return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs, heartbeat_interval=heartbeat,
                                          grace_period=int(scfg.grace_s) if heartbeat else None)


@contextlib.contextmanager
def first_use_lock(urls: list[str]) -> Iterator[None]:
    """Serialise study / parent-run set-up of processes sharing a local sqlite file: creating the tables of a
    fresh database, and the study's one parent run, are not safe to race. (Server databases handle the
    former; a lost parent-run race there is mended in ParentRun.close.)"""
    paths = sorted({p.resolve() for p in map(sqlite_file, urls) if p is not None})
    if not paths:
        yield
        return
    paths[0].parent.mkdir(parents=True, exist_ok=True)
    with open(paths[0].with_name(paths[0].name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def study_sampler(scfg: DictConfig) -> optuna.samplers.BaseSampler:
    s = scfg.search
    seed = None if s.seed is None else int(s.seed)
    if s.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=int(s.n_startup_trials),
                                          constant_liar=bool(s.constant_liar))
    if s.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise ValueError(f"search.sampler={s.sampler!r}: expected tpe | random")


def study_pruner(scfg: DictConfig) -> optuna.pruners.BasePruner:
    kind = str(scfg.pruner)
    if kind == "none":
        return optuna.pruners.NopPruner()
    if kind not in scfg.pruners:
        raise ValueError(f"pruner={kind!r}: expected median | hyperband | threshold | none")
    args = OmegaConf.to_container(scfg.pruners[kind], resolve=True)
    if kind == "median":
        return optuna.pruners.MedianPruner(**args)
    if kind == "hyperband":
        if args.get("max_resource") != "auto":
            args["max_resource"] = int(args["max_resource"])
        return optuna.pruners.HyperbandPruner(**args)
    if kind == "threshold":
        return optuna.pruners.ThresholdPruner(**args)
    raise ValueError(f"pruner={kind!r}: expected median | hyperband | threshold | none")


SETUP_ATTR = "setup"


def checked_study(study: optuna.Study, target: str, space: SearchSpace, setup: dict | None = None) -> optuna.Study:
    """A resumed study must optimise the same thing on the same setup (``setup``: what decides a trial's score
    apart from the searched values, :func:`pairint.tasks.sweep.runner.study_setup`); a fresh one records both.
    Studies made before the setup was recorded take this run's."""
    want = {"target": target, "objective": space.objective}
    have = {k: study.user_attrs.get(k) for k in want}
    if all(v is None for v in have.values()):
        for k, v in want.items():
            study.set_user_attr(k, v)
    elif have != want:
        raise ValueError(f"study {study.study_name!r} optimises {have}, not {want}: pass study_name=NEW")
    if setup is not None:
        stored = study.user_attrs.get(SETUP_ATTR)
        if stored is None:
            study.set_user_attr(SETUP_ATTR, setup)
        elif stored != setup:
            raise ValueError(f"study {study.study_name!r} scored its trials with other settings "
                             f"({changed_keys_said(stored, setup)}): its best trial would be picked among scores of "
                             "two setups; pass study_name=NEW, or the settings it was started with")
    if study.direction.name.lower() != space.direction:
        raise ValueError(f"study {study.study_name!r} is to {study.direction.name.lower()}, the space to "
                         f"{space.direction}: pass study_name=NEW")
    return study
