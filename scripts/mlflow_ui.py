"""`make ui`: the MLflow UI over the project's store, answering within seconds on a 2-core machine.

`mlflow ui` imports MLflow twice (its CLI, then the uvicorn worker it spawns) and, by default, starts job
executor processes for MLflow's GenAI jobs, which import it again: 36-43 s to the first HTTP 200 on this
repository's 2-core machine (load average 6.6-8.6). This runs the same FastAPI app in one process, with
the settings `mlflow ui` would hand its worker and job execution off (comparing runs needs none): 9.9-10.1 s
for `make ui` under the same load, of which importing mlflow.server.fastapi_app alone is 8-9 s.

    .venv/bin/python scripts/mlflow_ui.py [--store sqlite:///mlruns/mlflow.db] [--host H] [--port P] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import sys


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", default="sqlite:///mlruns/mlflow.db", help="the MLflow backend store URI")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=5000)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    print(f"MLflow UI starting on http://{args.host}:{args.port} (store {args.store}; Ctrl-C stops it)",
          file=sys.stderr, flush=True)
    os.environ.setdefault("MLFLOW_SERVER_ENABLE_JOB_EXECUTION", "false")
    try:
        # the variables `mlflow ui` passes to its server process
        from mlflow.server import constants
    except ImportError:  # an MLflow without them: its own CLI, slower but the same UI
        os.execv(sys.executable, [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", args.store,
                                  "--host", args.host, "--port", str(args.port), "--workers", str(args.workers)])
    os.environ[constants.BACKEND_STORE_URI_ENV_VAR] = args.store
    os.environ[constants.REGISTRY_STORE_URI_ENV_VAR] = args.store
    # as `mlflow ui` defaults: new experiments' artifacts served by the server from ./mlartifacts
    os.environ[constants.SERVE_ARTIFACTS_ENV_VAR] = "true"
    os.environ[constants.ARTIFACT_ROOT_ENV_VAR] = "mlflow-artifacts:/"
    os.environ[constants.ARTIFACTS_DESTINATION_ENV_VAR] = os.path.abspath("mlartifacts")
    import uvicorn

    # its "Uvicorn running on ..." line says when the UI answers
    uvicorn.run("mlflow.server.fastapi_app:app", host=args.host, port=args.port, workers=args.workers)


if __name__ == "__main__":
    main()
