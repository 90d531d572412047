"""MLflow set-up: one sqlite store under mlruns/ (MLflow 3 refuses a plain ./mlruns file store), artifacts
under mlruns/artifacts, and small helpers to log files and figures."""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from pathlib import Path

from omegaconf import DictConfig

from pairint.io import atomic_write_text, first_process

log = logging.getLogger(__name__)


def tracking_uri(cfg: DictConfig) -> str:
    uri = str(cfg.mlflow.tracking_uri)
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        Path(uri[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    return uri


def artifact_location(cfg: DictConfig) -> str:
    path = Path(str(cfg.mlflow.artifact_location)).resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path.as_uri()


def mlflow_logger(cfg: DictConfig, run_name: str, tags: dict | None = None, parent_run_id: str | None = None):
    """``instantiate(cfg.logger)`` (conf/logger/mlflow.yaml: Lightning's MLFlowLogger) on the project's store,
    as a child of ``parent_run_id`` when given; None with ``logger=none`` or ``mlflow.enabled=false``."""
    if not cfg.mlflow.get("enabled", True) or not cfg.get("logger"):
        return None
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    tags = dict(tags or {})
    if parent_run_id:
        tags["mlflow.parentRunId"] = parent_run_id
    resumed = resumed_run_id(cfg, Path(str(cfg.get("out") or ".")))
    if str(cfg.logger.get("_target_", "")).endswith("MLFlowLogger") and not resumed and first_process():
        import mlflow  # noqa: PLC0415

        # made here, quietly: Lightning's logger warns "Experiment ... not found" on every first training (as
        # Lightning does, the first process alone: two DDP ranks creating one name race)
        experiment_id(mlflow.MlflowClient(tracking_uri(cfg)), cfg, cfg.logger.get("experiment_name"))
    try:
        return instantiate(cfg.logger, run_name=run_name, tracking_uri=tracking_uri(cfg),
                           artifact_location=artifact_location(cfg), tags={k: str(v) for k, v in tags.items()},
                           **({"run_id": resumed} if resumed else {}))
    except InstantiationException as exc:
        raise ValueError(f"logger: {str(exc).splitlines()[-1][:400]}") from exc


RUN_ID_FILE = "mlflow_run_id"


def record_run_id(logger, out: Path) -> None:
    """Write the logger's MLflow run id into ``out`` (where ``resume=true`` finds the run again); called as
    fitting starts, so that a run that fails before then leaves no file behind."""
    run_id = getattr(logger, "run_id", None) if logger is not None else None
    if run_id and first_process():
        atomic_write_text(Path(out) / RUN_ID_FILE, f"{run_id}\n")


def resumed_run_id(cfg: DictConfig, out: Path) -> str | None:
    """The MLflow run a ``resume=true`` training continues (its epochs go on in the same run's history): the
    one recorded in ``out`` when there is a last.ckpt to resume from and the store still holds it, else None
    (a new run; a warning when the recorded run is not in this store)."""
    if not cfg.get("resume") or not (out / "checkpoints" / "last.ckpt").is_file():
        return None
    try:
        run_id = (out / RUN_ID_FILE).read_text().strip()
    except OSError:
        return None
    if not run_id:
        return None
    import mlflow  # noqa: PLC0415
    from mlflow.exceptions import MlflowException  # noqa: PLC0415

    try:
        mlflow.MlflowClient(tracking_uri(cfg)).get_run(run_id)
    except MlflowException:
        log.warning("resume=true: MLflow run %s (recorded in %s) is not in %s; the resumed epochs go to a new run",
                    run_id, out / RUN_ID_FILE, cfg.mlflow.tracking_uri)
        return None
    return run_id


def experiment_id(client, cfg: DictConfig, name: str | None = None) -> str:
    """Id of ``mlflow.experiment`` (or ``name``), created (with artifacts under ``mlflow.artifact_location``) on
    first use; a ValueError naming it when it was deleted (MLflow keeps the name, so it cannot be made again)."""
    name = str(cfg.mlflow.experiment if name is None else name)
    exp = client.get_experiment_by_name(name)
    if exp is None:
        return client.create_experiment(name, artifact_location=artifact_location(cfg))
    if exp.lifecycle_stage == "deleted":
        raise ValueError(f"mlflow.experiment={name} is deleted in {cfg.mlflow.tracking_uri}: restore it "
                         f"(MLFLOW_TRACKING_URI={cfg.mlflow.tracking_uri} mlflow experiments restore "
                         f"--experiment-id {exp.experiment_id}) or give another mlflow.experiment")
    return exp.experiment_id


@contextmanager
def parent_run(cfg: DictConfig, run_name: str, tags: dict):
    """An MLflow run that groups child runs (pass its id as ``parent_run_id=`` to train_stage1 / train_stage2): yields (client, run id),
    or (None, None) when ``mlflow.enabled=false``; marked FAILED if the block raises."""
    if not cfg.mlflow.get("enabled", True):
        yield None, None
        return
    import mlflow

    client = mlflow.MlflowClient(tracking_uri(cfg))
    run_id = client.create_run(experiment_id(client, cfg), run_name=run_name, tags={k: str(v) for k, v in tags.items()}).info.run_id
    try:
        yield client, run_id
    except BaseException:
        client.set_terminated(run_id, status="FAILED")
        raise
    client.set_terminated(run_id)


def log_artifacts(logger, paths: list[Path], artifact_path: str | None = None) -> None:
    if logger is None:
        return
    for p in paths:
        if Path(p).exists():
            logger.experiment.log_artifact(logger.run_id, str(p), artifact_path=artifact_path)


def log_metrics(logger, metrics: dict, prefix: str = "") -> None:
    if logger is None:
        return
    flat = {f"{prefix}{k}": float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and v == v}
    for k, v in flat.items():
        logger.experiment.log_metric(logger.run_id, k, v)


def flatten_params(d: dict, prefix: str = "") -> dict[str, str]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten_params(v, key + "."))
        else:
            out[key] = str(v)[:500]
    return out
