"""The MLflow store a training logs to (pairint.training.mlflow_logging)."""

import logging

import mlflow
import pytest

from pairint.config import load_config
from pairint.training.mlflow_logging import mlflow_logger


def _store(tmp_path, *extra):
    return load_config("stage1", [f"mlflow.tracking_uri=sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}",
                                  f"mlflow.artifact_location={tmp_path / 'mlruns' / 'artifacts'}", *extra])


def test_a_first_training_creates_its_experiment_without_a_warning(tmp_path, caplog):
    cfg = _store(tmp_path, "mlflow.experiment=first")
    with caplog.at_level(logging.INFO):
        logger = mlflow_logger(cfg, "run")
        logger.experiment  # noqa: B018  (Lightning creates the run on first access)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], [r.getMessage() for r in caplog.records]
    exp = mlflow.MlflowClient(str(cfg.mlflow.tracking_uri)).get_experiment_by_name("first")
    assert exp.experiment_id == logger.experiment_id
    assert exp.artifact_location == (tmp_path / "mlruns" / "artifacts").resolve().as_uri()


def test_a_deleted_experiment_is_named_with_how_to_get_it_back(tmp_path):
    cfg = _store(tmp_path, "mlflow.experiment=gone")
    client = mlflow.MlflowClient(str(cfg.mlflow.tracking_uri))
    client.delete_experiment(client.create_experiment("gone"))
    with pytest.raises(ValueError, match=r"mlflow.experiment=gone is deleted in sqlite:///.*mlflow experiments "
                                         r"restore"):
        mlflow_logger(cfg, "run")
