"""``run_sweep``: add trials to a stage's study, each composing the stage config with its sampled values and
training it with the registered stage trainer (:data:`SWEEP_TARGETS`), then write the report."""

from __future__ import annotations

import json
import logging
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState
from optuna_integration import PyTorchLightningPruningCallback

from pairint.config import load_config
from pairint.data.readers import check_data_root
from pairint.io import atomic_write_json, output_dir
from pairint.progress import plural_count, status
from pairint.tasks.cv import selects_out_of_fold
from pairint.tasks.stage1 import train_stage1
from pairint.tasks.stage2 import train_stage2
from pairint.tasks.sweep.parent_run import ParentRun
from pairint.tasks.sweep.report import write_report
from pairint.tasks.sweep.space import MISSING, SWEEP_CONFIG, SearchSpace, override_key, split_overrides
from pairint.tasks.sweep.study import (CONFIG_ATTR, ERROR_ATTR, OUT_ATTR, RUN_ATTR, checked_study, first_use_lock,
                                       redacted, study_pruner, study_sampler, study_storage)
from pairint.training.trainer import run_key

log = logging.getLogger(__name__)

# ``pairint sweep TARGET``: the stage trainer of each target (cfg -> val metrics)
SWEEP_TARGETS: dict[str, Callable[[DictConfig], dict]] = {"stage1": train_stage1, "stage2": train_stage2}


# ---------------------------------------------------------------------------------------------- trials
def trial_config(target: str, stage_overrides: list[str], space: SearchSpace, values: dict[str, Any],
                 trial_dir: Path) -> DictConfig:
    """The stage config of one trial: group choices composed as overrides, other values set on the result."""
    groups = [f"{p.name}={values[p.name]}" for p in space.params if p.group]
    cfg = load_config(target, [*stage_overrides, *groups])
    for p in space.params:
        if p.group:
            continue
        if OmegaConf.select(cfg, p.name, default=MISSING) is MISSING:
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


class TrialLine:
    """Optuna callback: one line on stderr after each trial (n of N, its state and value, the best so far)."""

    def __init__(self, n_trials: int, objective: str, first: int):
        self.n_trials, self.objective, self.first = n_trials, objective, first

    def __call__(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        done = trial.number - self.first + 1
        value = f"{self.objective} {trial.value:.4f}" if trial.value is not None else trial.state.name.lower()
        try:
            best = f"best {study.best_value:.4f} (trial {study.best_trial.number})"
        except ValueError:  # no complete trial yet
            best = "no complete trial yet"
        print(f"[sweep {study.study_name}] trial {done}/{self.n_trials} (#{trial.number}): {value}; {best}",
              file=sys.stderr, flush=True)


class FailureGuard:
    """Optuna callback that stops this worker after ``limit`` failed trials in a row: one failure may be a bad
    corner of the space (a diverged learning rate), a run of them is a broken set-up."""

    def __init__(self, limit: int):
        self.limit, self.in_a_row, self.finished = max(int(limit), 1), 0, 0
        self.last_error: BaseException | None = None

    def __call__(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        self.finished += 1
        self.in_a_row = self.in_a_row + 1 if trial.state == TrialState.FAIL else 0
        if self.tripped:
            study.stop()

    @property
    def tripped(self) -> bool:
        return self.in_a_row >= self.limit

    @property
    def all_failed(self) -> bool:
        """Every trial this worker ran failed (fewer than ``limit`` of them, or the guard would have tripped)."""
        return self.finished > 0 and self.in_a_row == self.finished

def checked_sweep(target: str, overrides: list[str]) -> tuple[DictConfig, SearchSpace, DictConfig, str, list[str]]:
    """(the sweep config, its search space, the stage config the trials start from, the space's name, the stage
    overrides), every one checked before a study exists: what ``pairint sweep --check`` runs."""
    if target not in SWEEP_TARGETS:
        raise ValueError(f"pairint sweep {target}: expected {' | '.join(SWEEP_TARGETS)}")
    sweep_ovs, stage_ovs = split_overrides(list(overrides))
    names = [ov.split("=", 1)[1] for ov in sweep_ovs if override_key(ov) == SWEEP_CONFIG]
    name = names[-1] if names else target
    if not names:
        sweep_ovs.append(f"{SWEEP_CONFIG}={target}")
    scfg = load_config(SWEEP_CONFIG, sweep_ovs)
    space = SearchSpace.from_config(scfg.get(SWEEP_CONFIG), name, target)
    base = load_config(target, stage_ovs)  # bad stage overrides fail here
    if target == "stage1" and selects_out_of_fold(base):
        # each trial trains once and is scored on val, and best_config.yaml would retrain another way (folds,
        # then a refit shipped with the out-of-fold threshold) than the trial it picked
        raise ValueError("pairint sweep stage1: selection=cv is not for a sweep (each trial is one training scored "
                         "on the val split); sweep with selection=val, then retrain its best_config.yaml with "
                         "selection=cv")
    space.check_against(base, stage_ovs)
    check_data_root(base.data)  # every trial would fail on it
    if scfg.get("out"):
        output_dir(str(scfg.out), "out", create=False)
    return scfg, space, base, name, stage_ovs


def study_setup(base: DictConfig, space: SearchSpace) -> dict:
    """What decides a trial's score besides the values the space searches: the data, features, model and
    training settings a resume must keep (:func:`pairint.training.trainer.run_key`), the epoch budget and the
    early stopping, less the searched keys; plain JSON, as the study stores it."""
    setup = run_key(base)
    setup["trainer"] = {"max_epochs": base.trainer.get("max_epochs")}
    setup["callbacks"] = {"early_stopping": OmegaConf.to_container(base.callbacks, resolve=True).get("early_stopping")
                          if base.get("callbacks") else None}
    setup = json.loads(json.dumps(setup, default=str))
    for p in space.params:  # a searched key, or a searched group's whole section
        *parents, leaf = p.name.split(".")
        node = setup
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    return setup


def other_studys_trials(out: Path, study_name: str) -> str | None:
    """The name of another study whose trial folders ``out`` holds (their trial.json), else None: a second study
    in the same folder would overwrite them trial by trial."""
    for record in sorted(out.glob("trial_*/trial.json")):
        try:
            owner = json.loads(record.read_text()).get("study")
        except (OSError, ValueError, AttributeError):
            continue
        if owner and owner != study_name:
            return str(owner)
    return None


def open_study(scfg: DictConfig, study_name: str, space: SearchSpace) -> optuna.Study:
    """The study, created on first use; a storage that cannot be opened is a ValueError naming it."""
    try:
        return optuna.create_study(storage=study_storage(scfg), study_name=study_name, direction=space.direction,
                                   sampler=study_sampler(scfg), pruner=study_pruner(scfg), load_if_exists=True)
    except Exception as exc:  # SQLAlchemy's: no such driver, not a database, a folder that cannot hold one
        if not type(exc).__module__.startswith("sqlalchemy"):
            raise
        first = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise ValueError(f"storage={redacted(scfg.storage)}: cannot open the study's database ({first})") from exc


def run_sweep(target: str, overrides: list[str]) -> dict:
    """Add ``n_trials`` trials to the study (created on first use, resumed after) and return its summary."""
    scfg, space, base, name, stage_ovs = checked_sweep(target, overrides)
    train = SWEEP_TARGETS[target]
    n_trials = int(scfg.n_trials)
    if n_trials < 0:
        raise ValueError(f"n_trials={n_trials}: expected >= 0")
    study_name = str(scfg.study_name or f"{name}-{base.data.name}")
    out = output_dir(str(scfg.out or Path("runs") / "sweeps" / study_name), "out")
    owner = other_studys_trials(out, study_name)
    if owner is not None:
        raise ValueError(f"out={out}: holds the trials of study {owner!r}; study {study_name!r} would overwrite them "
                         "(give it an out= of its own)")

    mlflow_on = bool(base.mlflow.get("enabled", True))
    status(f"[sweep {study_name}] opening the study ({redacted(scfg.storage)})"
           f"{' and its MLflow parent run' if mlflow_on else ''}; {plural_count(n_trials, 'trial')} into {out}")
    with first_use_lock([str(scfg.storage), *([str(base.mlflow.tracking_uri)] if mlflow_on else [])]):
        study = open_study(scfg, study_name, space)
        checked_study(study, target, space, study_setup(base, space))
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

    run_status = "FAILED"
    try:
        if n_trials:
            study.optimize(objective, n_trials=n_trials, timeout=float(scfg.timeout_s) if scfg.timeout_s else None,
                           catch=(Exception,), callbacks=[guard, TrialLine(n_trials, space.objective, len(study.trials))])
        if guard.tripped:
            log.error("%d trials in a row failed: stopping; the last error follows", guard.in_a_row)
            raise guard.last_error or RuntimeError(f"{guard.in_a_row} trials in a row failed")
        if guard.all_failed:
            log.error("every trial of this run failed (%d); the last error follows", guard.finished)
            raise guard.last_error or RuntimeError(f"all {guard.finished} trials failed")
        run_status = "FINISHED"
    except KeyboardInterrupt:  # SIGINT / SIGTERM (pairint.training.callbacks.stop_signals): exit 130 / 143
        run_status = "KILLED"
        raise
    finally:
        summary, files = write_report(study, space, target, out)
        summary["storage"] = redacted(scfg.storage)
        if parent is not None:
            parent.close(summary, files, run_status)
            summary["mlflow_parent_run_id"] = parent.current_id()
        atomic_write_json(out / "summary.json", summary)  # what the command printed, kept beside the trials
    return summary
