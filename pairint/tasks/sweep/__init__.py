"""Optuna hyperparameter search over Stage 1 or Stage 2: ``pairint sweep stage1|stage2 n_trials=N ...``.

One study per search space and dataset, kept in an RDB storage (sqlite under mlruns/ by default; any
SQLAlchemy URL lets workers on several machines share one study, and rerunning the command resumes it).
Each trial composes the stage config with its sampled values (config-group choices such as
``features=motion`` as compose overrides), trains into ``<out>/trial_<n>/`` with the shared feature cache,
reports the stage's val metric each epoch to the pruner and returns the val objective.

MLflow: one parent run per study (its id is a study user attr, so a resumed study reuses it) and one child
run per trial, all in the stage's experiment with the same params and metrics, so trials compare side by
side. The parent gets the optimisation history, parameter importances and a CSV of all trials;
``<out>/best_config.yaml`` holds the best trial's full config for ``pairint train <stage> config=FILE``.
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState
from optuna_integration import PyTorchLightningPruningCallback

from pairint.config import conf_dir, load_config
from pairint.io import atomic_write_json, atomic_write_text

log = logging.getLogger(__name__)

SWEEP_CONFIG = "sweep"  # conf/sweep.yaml, and the search-space group conf/sweep/
PARENT_RUN_ATTR = "mlflow_parent_run_id"
CONFIG_ATTR = "config"
RUN_ATTR = "mlflow_run_id"
OUT_ATTR = "out"
ERROR_ATTR = "error"
PARAM_FIELDS = {"type", "low", "high", "log", "step", "choices", "group"}
_MISSING = object()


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
        raw = OmegaConf.to_container(space_cfg, resolve=True)
        if raw.get("target") != target:
            raise ValueError(f"{where}: target is {raw.get('target')!r}, not {target!r}: "
                             f"use `pairint sweep {raw.get('target')} sweep={name}` or a {target} space")
        for field in ("objective", "direction", "monitor"):
            if not raw.get(field):
                raise ValueError(f"{where}: `{field}` is missing")
        if raw["direction"] not in ("maximize", "minimize"):
            raise ValueError(f"{where}: direction={raw['direction']!r}: expected maximize | minimize")
        if not raw.get("params"):
            raise ValueError(f"{where}: `params` is empty: nothing to search")
        params = [parse_param(key, spec, where) for key, spec in raw["params"].items()]
        return cls(name, where, target, str(raw["objective"]), str(raw["direction"]), str(raw["monitor"]), params)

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
            elif OmegaConf.select(base, p.name, default=_MISSING) is _MISSING:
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


# ---------------------------------------------------------------------------------------------- trials
def trial_config(target: str, stage_overrides: list[str], space: SearchSpace, values: dict[str, Any],
                 trial_dir: Path) -> DictConfig:
    """The stage config of one trial: group choices composed as overrides, other values set on the result."""
    groups = [f"{p.name}={values[p.name]}" for p in space.params if p.group]
    cfg = load_config(target, [*stage_overrides, *groups])
    for p in space.params:
        if p.group:
            continue
        if OmegaConf.select(cfg, p.name, default=_MISSING) is _MISSING:
            raise KeyError(f"{space.where}: params.{p.name}: no such key in the {target} config")
        OmegaConf.update(cfg, p.name, values[p.name], merge=False)
    cfg.out = str(trial_dir)
    return cfg


def public_config(cfg: DictConfig) -> dict:
    """The resolved config without the private ``_``-keys the sweep adds for the stage (callbacks, run ids)."""
    return {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if not str(k).startswith("_")}


def objective_value(metrics: dict, objective: str) -> float:
    """The val objective of a trained stage (Stage 1 reports its configured temporal window's scores on top)."""
    if objective not in metrics:
        raise KeyError(f"objective {objective!r} is not in the trial's val metrics (keys: {sorted(metrics)})")
    value = float(metrics[objective])
    if not math.isfinite(value):
        raise ValueError(f"val {objective} is {value} (training diverged?)")
    return value


class OptunaPruning(PyTorchLightningPruningCallback):
    """optuna_integration's Lightning pruning callback (it imports lightning.pytorch, as the stages do): reports
    the monitored metric each validation epoch and raises optuna.TrialPruned. It also remembers the trial's
    MLflow run, so that a pruned run can be closed and tagged, and takes itself out of the trial's config once
    the Trainer holds it: the stages save that config in checkpoints and config.yaml, where a live callback
    (with the trial's storage connection) cannot go."""

    def __init__(self, trial: optuna.Trial, monitor: str, cfg: DictConfig | None = None) -> None:
        super().__init__(trial, monitor)
        self.run_id: str | None = None
        self._cfg = cfg

    def on_fit_start(self, trainer, pl_module) -> None:
        super().on_fit_start(trainer, pl_module)
        self.run_id = getattr(trainer.logger, "run_id", None)  # an MLFlowLogger; no logger without MLflow

    def __repr__(self) -> str:
        return f"OptunaPruning(trial={self._trial.number}, monitor={self.monitor!r})"


class FailureGuard:
    """Optuna callback that stops this worker after ``limit`` failed trials in a row: one failure may be a bad
    corner of the space (a diverged learning rate), a run of them is a broken set-up."""

    def __init__(self, limit: int):
        self.limit, self.in_a_row = max(int(limit), 1), 0
        self.last_error: BaseException | None = None

    def __call__(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        self.in_a_row = self.in_a_row + 1 if trial.state == TrialState.FAIL else 0
        if self.tripped:
            study.stop()

    @property
    def tripped(self) -> bool:
        return self.in_a_row >= self.limit


def stage_trainer(target: str):
    if target == "stage1":
        from pairint.tasks.stage1 import train_stage1

        return train_stage1
    if target == "stage2":
        from pairint.tasks.stage2 import train_stage2

        return train_stage2
    raise ValueError(f"pairint sweep {target}: expected stage1 | stage2")


# ---------------------------------------------------------------------------------------------- storage
def sqlite_file(url: str) -> Path | None:
    """The database file of a ``sqlite:///`` URL (None for other URLs and in-memory sqlite)."""
    if not str(url).startswith("sqlite:///"):
        return None
    rest = str(url)[len("sqlite:///"):].split("?", 1)[0]
    return Path(rest) if rest and rest != ":memory:" else None


def redacted(url: str) -> str:
    from sqlalchemy.engine import make_url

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
    import fcntl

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


def checked_study(study: optuna.Study, target: str, space: SearchSpace) -> optuna.Study:
    """A resumed study must optimise the same thing; a fresh one records what it optimises."""
    want = {"target": target, "objective": space.objective}
    have = {k: study.user_attrs.get(k) for k in want}
    if all(v is None for v in have.values()):
        for k, v in want.items():
            study.set_user_attr(k, v)
    elif have != want:
        raise ValueError(f"study {study.study_name!r} optimises {have}, not {want}: pass study_name=NEW")
    if study.direction.name.lower() != space.direction:
        raise ValueError(f"study {study.study_name!r} is to {study.direction.name.lower()}, the space to "
                         f"{space.direction}: pass study_name=NEW")
    return study


# ----------------------------------------------------------------------------------------------- MLflow
class ParentRun:
    """The study's MLflow parent run; trial runs become its children (tag mlflow.parentRunId)."""

    def __init__(self, client, run_id: str, study: optuna.Study, created: bool):
        self.client, self.run_id, self.study, self.created = client, run_id, study, created

    @classmethod
    def open(cls, study: optuna.Study, cfg: DictConfig, scfg: DictConfig, space: SearchSpace, out: Path) -> ParentRun | None:
        """Reuse the run named in the study's user attrs, else start one (None with mlflow.enabled=false)."""
        if not cfg.mlflow.get("enabled", True):
            return None
        from mlflow import MlflowClient

        from pairint.training.mlflow_logging import experiment_id, tracking_uri

        client = MlflowClient(tracking_uri=tracking_uri(cfg))
        run_id = study.user_attrs.get(PARENT_RUN_ATTR)
        if run_id and run_alive(client, run_id):
            client.update_run(run_id, status="RUNNING")
            return cls(client, run_id, study, created=False)
        run = client.create_run(experiment_id(client, cfg), run_name=f"sweep-{study.study_name}", tags={
            "pairint.sweep": "parent", "optuna.study": study.study_name, "stage": space.target[-1]})
        run_id = run.info.run_id
        study.set_user_attr(PARENT_RUN_ATTR, run_id)
        from mlflow.entities import Param as MlflowParam

        params = {"target": space.target, "sweep": space.name, "study_name": study.study_name,
                  "storage": redacted(scfg.storage), "objective": space.objective, "direction": space.direction,
                  "monitor": space.monitor, "data": cfg.data.name}
        client.log_batch(run_id, params=[MlflowParam(k, str(v)) for k, v in params.items()])
        space_file = out / "search_space.yaml"
        atomic_write_text(space_file, OmegaConf.to_yaml(OmegaConf.load(space.where)))
        client.log_artifact(run_id, str(space_file))
        return cls(client, run_id, study, created=True)

    def current_id(self) -> str:
        """The study's parent run now (a worker that lost a first-use race adopts the winner's)."""
        return self.study.user_attrs.get(PARENT_RUN_ATTR) or self.run_id

    def adopt(self, run_id: str, trial: optuna.Trial, values: dict, state: TrialState, value: float | None) -> None:
        """Make a trial's run a child of the study's run, with the sampled values and the objective."""
        from mlflow.entities import Metric, Param as MlflowParam, RunTag

        parent = self.current_id()
        tags = {"mlflow.parentRunId": parent, "optuna.study": self.study.study_name,
                "optuna.trial": str(trial.number), "optuna.state": state.name}
        params = [MlflowParam(f"trial.{k}", json.dumps(v) if isinstance(v, (list, dict)) else str(v))
                  for k, v in values.items()]
        existing = self.client.get_run(run_id).data.params
        params = [p for p in params if p.key not in existing]  # params are write-once
        now = _now_ms()
        metrics = [Metric("objective", value, now, 0)] if value is not None else []
        self.client.log_batch(run_id, metrics=metrics, params=params,
                              tags=[RunTag(k, v) for k, v in tags.items()])
        if state == TrialState.PRUNED:
            self.client.set_terminated(run_id, "KILLED")  # Lightning closed it as FAILED when the pruner raised
        if value is not None:
            best = self.study.best_value if _has_complete(self.study) else value
            best = max(best, value) if self.study.direction == optuna.study.StudyDirection.MAXIMIZE else min(best, value)
            self.client.log_batch(parent, metrics=[Metric("objective", value, now, trial.number),
                                                   Metric("best_value", best, now, trial.number)])

    def close(self, report: dict, files: list[Path], status: str) -> None:
        from mlflow.entities import Metric, RunTag

        parent = self.current_id()
        if self.created and parent != self.run_id:  # another worker's run won the first-use race
            self.client.delete_run(self.run_id)
        now = _now_ms()
        counts = report["states"]
        step = sum(counts.values())
        metrics = [Metric(f"n_{k.lower()}", float(v), now, step) for k, v in counts.items()]
        tags = [RunTag("n_trials", str(step))]
        if report.get("best_trial") is not None:  # best_value is a metric per trial number (adopt)
            tags += [RunTag("best_trial", str(report["best_trial"])), RunTag("best_value", str(report["best_value"])),
                     RunTag("best_run_id", str(report.get("best_run_id")))]
        self.client.log_batch(parent, metrics=metrics, tags=tags)
        for f in files:
            self.client.log_artifact(parent, str(f))
        self.client.set_terminated(parent, status)


def run_alive(client, run_id: str) -> bool:
    try:
        return client.get_run(run_id).info.lifecycle_stage == "active"
    except Exception:  # mlflow.exceptions.MlflowException: the store was wiped or moved
        return False


def _has_complete(study: optuna.Study) -> bool:
    return bool(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


def _now_ms() -> int:
    import time

    return int(time.time() * 1000)


# ----------------------------------------------------------------------------------------------- report
def write_report(study: optuna.Study, space: SearchSpace, target: str, out: Path) -> tuple[dict, list[Path]]:
    """trials.csv, the optimisation history, parameter importances (>= 2 complete trials) and the best
    trial's config under ``out``; returns the summary and the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization import matplotlib as oplt

    out.mkdir(parents=True, exist_ok=True)
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    states = collections.Counter(t.state.name for t in trials)
    files: list[Path] = []
    notes: dict[str, str] = {}

    df = study.trials_dataframe(attrs=("number", "value", "state", "params", "datetime_start",
                                       "datetime_complete", "duration"))
    if len(df):
        df["mlflow_run_id"] = [t.user_attrs.get(RUN_ATTR) for t in trials]
        df["out"] = [t.user_attrs.get(OUT_ATTR) for t in trials]
    csv = out / "trials.csv"
    atomic_write_text(csv, df.to_csv(index=False))
    files.append(csv)

    def save_plot(ax, name: str) -> None:
        path = out / name
        fig = ax.figure if hasattr(ax, "figure") else plt.gcf()
        fig.savefig(path, dpi=100, bbox_inches="tight")
        plt.close(fig)
        files.append(path)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if complete:
            save_plot(oplt.plot_optimization_history(study), "optimization_history.png")
        else:
            notes["optimization_history"] = "skipped: no complete trial"
        if len(complete) >= 2:
            try:
                importances = optuna.importance.get_param_importances(study)
                path = out / "param_importances.json"
                atomic_write_json(path, importances)
                files.append(path)
                save_plot(oplt.plot_param_importances(study), "param_importances.png")
            except (ValueError, RuntimeError) as exc:  # e.g. every complete trial drew the same values
                notes["param_importances"] = f"skipped: {exc}"
        else:
            notes["param_importances"] = f"skipped: needs >= 2 complete trials (have {len(complete)})"

    summary: dict[str, Any] = {
        "study_name": study.study_name, "target": target, "sweep": space.name, "objective": space.objective,
        "direction": space.direction, "out": str(out), "states": dict(sorted(states.items())),
        "best_trial": None, "best_value": None, "best_params": None, "best_config": None,
    }
    if complete:
        best = study.best_trial
        path = out / "best_config.yaml"
        write_best_config(best, study, space, target, out, path)
        files.append(path)
        summary.update(best_trial=best.number, best_value=best.value, best_params=space.decoded(best.params),
                       best_config=str(path), best_run_id=best.user_attrs.get(RUN_ATTR),
                       best_trial_out=best.user_attrs.get(OUT_ATTR))
    failed = {t.number: t.user_attrs.get(ERROR_ATTR, "?") for t in trials if t.state == TrialState.FAIL}
    if failed:
        summary["failed"] = failed
    if notes:
        summary["notes"] = notes
    return summary, files


def write_best_config(best: optuna.trial.FrozenTrial, study: optuna.Study, space: SearchSpace, target: str,
                      out: Path, path: Path) -> None:
    """The best trial's full resolved stage config, retrained as it is with ``config=path``; ``out`` points at
    a fresh folder so that a retrain does not overwrite the trial's run."""
    cfg = OmegaConf.create(best.user_attrs[CONFIG_ATTR])
    cfg.out = str(out / "best")
    cfg.mlflow.run_name = None
    header = (f"# Best trial {best.number} of Optuna study {study.study_name!r}: val {space.objective} = "
              f"{best.value:.4f}\n# Retrain: pairint train {target} config={path}\n")
    atomic_write_text(path, header + OmegaConf.to_yaml(cfg))


# ------------------------------------------------------------------------------------------------ sweep
def run_sweep(target: str, overrides: list[str]) -> dict:
    """Add ``n_trials`` trials to the study (created on first use, resumed after) and return its summary."""
    train = stage_trainer(target)
    sweep_ovs, stage_ovs = split_overrides(list(overrides))
    names = [ov.split("=", 1)[1] for ov in sweep_ovs if override_key(ov) == SWEEP_CONFIG]
    name = names[-1] if names else target
    if not names:
        sweep_ovs.append(f"{SWEEP_CONFIG}={target}")
    scfg = load_config(SWEEP_CONFIG, sweep_ovs)
    space = SearchSpace.from_config(scfg.get(SWEEP_CONFIG), name, target)
    base = load_config(target, stage_ovs)  # bad stage overrides fail here, before a study exists
    space.check_against(base, stage_ovs)
    n_trials = int(scfg.n_trials)
    if n_trials < 0:
        raise ValueError(f"n_trials={n_trials}: expected >= 0")
    study_name = str(scfg.study_name or f"{name}-{base.data.name}")
    out = Path(str(scfg.out or Path("runs") / "sweeps" / study_name))
    out.mkdir(parents=True, exist_ok=True)

    mlflow_on = bool(base.mlflow.get("enabled", True))
    with first_use_lock([str(scfg.storage), *([str(base.mlflow.tracking_uri)] if mlflow_on else [])]):
        study = optuna.create_study(storage=study_storage(scfg), study_name=study_name, direction=space.direction,
                                    sampler=study_sampler(scfg), pruner=study_pruner(scfg), load_if_exists=True)
        checked_study(study, target, space)
        parent = ParentRun.open(study, base, scfg, space, out)

    guard = FailureGuard(int(scfg.max_failures_in_a_row))

    def objective(trial: optuna.Trial) -> float:
        values = space.suggest(trial)
        trial_dir = out / f"trial_{trial.number}"
        state, value, metrics, pruning = TrialState.FAIL, None, {}, None
        try:
            cfg = trial_config(target, stage_ovs, space, values, trial_dir)
            cfg.mlflow.run_name = f"{study_name}-trial_{trial.number}"
            trial.set_user_attr(CONFIG_ATTR, public_config(cfg))
            trial.set_user_attr(OUT_ATTR, str(trial_dir))
            pruning = OptunaPruning(trial, space.monitor, cfg)
            metrics = train(cfg, callbacks=[pruning], parent_run_id=parent.current_id() if parent is not None else None)
            value = objective_value(metrics, space.objective)
            state = TrialState.COMPLETE
            return value
        except optuna.TrialPruned:
            state = TrialState.PRUNED
            raise
        except SystemExit as exc:  # Lightning turns Ctrl-C into sys.exit(1); Optuna marks FAIL on KeyboardInterrupt
            raise KeyboardInterrupt from exc
        except Exception as exc:
            guard.last_error = exc
            trial.set_user_attr(ERROR_ATTR, f"{type(exc).__name__}: {exc}"[:2000])
            raise
        finally:
            run_id = (pruning.run_id if pruning is not None else None) or metrics.get("mlflow_run_id")
            if run_id:
                trial.set_user_attr(RUN_ATTR, run_id)
            atomic_write_json(trial_dir / "trial.json", {
                "study": study_name, "number": trial.number, "state": state.name, "value": value,
                "params": values, "mlflow_run_id": run_id})
            if parent is not None and run_id:
                try:
                    parent.adopt(run_id, trial, values, state, value)
                except Exception as exc:  # tracking trouble must not turn a finished trial into a failed one
                    log.warning("trial %d: could not link MLflow run %s to the sweep: %s", trial.number, run_id, exc)

    status = "FAILED"
    try:
        if n_trials:
            study.optimize(objective, n_trials=n_trials, timeout=float(scfg.timeout_s) if scfg.timeout_s else None,
                           catch=(Exception,), callbacks=[guard])
        if guard.tripped:
            log.error("%d trials in a row failed: stopping; the last error follows", guard.in_a_row)
            raise guard.last_error or RuntimeError(f"{guard.in_a_row} trials in a row failed")
        status = "FINISHED"
    finally:
        summary, files = write_report(study, space, target, out)
        summary["storage"] = redacted(scfg.storage)
        if parent is not None:
            parent.close(summary, files, status)
            summary["mlflow_parent_run_id"] = parent.current_id()
    return summary
