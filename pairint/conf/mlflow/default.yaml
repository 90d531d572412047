# MLflow store shared by every command (one sqlite file; MLflow 3 refuses a plain ./mlruns file store)
enabled: true
tracking_uri: sqlite:///mlruns/mlflow.db
artifact_location: mlruns/artifacts
experiment: ???           # set by each stage config (pairint-stage1, pairint-stage2)
run_name: null
