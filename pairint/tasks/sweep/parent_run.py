"""The study's MLflow parent run: one per study (its id is a study user attr, so a resumed study reuses it);
trial runs become its children, tagged with their trial, and it gets the sweep's report files at the end."""

from __future__ import annotations

import json
import time
from pathlib import Path

import optuna
from mlflow import MlflowClient
from mlflow.entities import Metric, RunTag
from mlflow.entities import Param as MlflowParam
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState

from pairint.io import atomic_write_text
from pairint.tasks.sweep.space import SearchSpace
from pairint.tasks.sweep.study import PARENT_RUN_ATTR, redacted
from pairint.training.mlflow_logging import experiment_id, tracking_uri


class ParentRun:
    """The study's MLflow parent run; trial runs become its children (tag mlflow.parentRunId)."""

    def __init__(self, client, run_id: str, study: optuna.Study, created: bool):
        self.client, self.run_id, self.study, self.created = client, run_id, study, created

    @classmethod
    def open(cls, study: optuna.Study, cfg: DictConfig, scfg: DictConfig, space: SearchSpace, out: Path) -> ParentRun | None:
        """Reuse the run named in the study's user attrs, else start one (None with mlflow.enabled=false)."""
        if not cfg.mlflow.get("enabled", True):
            return None
        client = MlflowClient(tracking_uri=tracking_uri(cfg))
        run_id = study.user_attrs.get(PARENT_RUN_ATTR)
        if run_id and run_alive(client, run_id):
            client.update_run(run_id, status="RUNNING")
            return cls(client, run_id, study, created=False)
        run = client.create_run(experiment_id(client, cfg), run_name=f"sweep-{study.study_name}", tags={
            "pairint.sweep": "parent", "optuna.study": study.study_name, "stage": space.target[-1]})
        run_id = run.info.run_id
        study.set_user_attr(PARENT_RUN_ATTR, run_id)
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
    return int(time.time() * 1000)
