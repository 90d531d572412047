# Lightning's MLFlowLogger on the mlflow.* settings (tracking_uri, artifact_location, run name and tags are
# filled in by pairint.training.mlflow_logging). `logger=none` or `mlflow.enabled=false`: no logging.
_target_: lightning.pytorch.loggers.MLFlowLogger
experiment_name: ${mlflow.experiment}
