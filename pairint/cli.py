"""`pairint` command line: parses the command and ``key=value`` overrides, then calls pairint.tasks.*.

    pairint data stats data=caviar data.root=../shared/data/caviar
    pairint data demo
    pairint train stage1|stage2 [key=value ...]
    pairint evaluate stage1|stage2 checkpoint=PATH [key=value ...]
    pairint sweep stage1|stage2 n_trials=N [sweep=NAME] [key=value ...]
    pairint ablation data=NAME out=DIR
    pairint cv stage1|stage2 data=NAME [key=value ...]
    pairint transfer stage1 sources=[demo,caviar] targets=[demo,caviar,eth_ucy]
    pairint infer input=VIDEO_OR_DIR [boxes=FILE] [detector=hog] out=DIR
    pairint bench out=DIR
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

COMMANDS = {
    "data": ("dataset statistics or demo scenes", ["stats", "demo"]),
    "train": ("train a stage, log the run to MLflow", ["stage1", "stage2"]),
    "evaluate": ("score a checkpoint, write metrics.json", ["stage1", "stage2"]),
    "sweep": ("Optuna hyperparameter search", ["stage1", "stage2"]),
    "ablation": ("the paper's Table I grid over feature sets, backbones and seeds", None),
    "cv": ("leave-one-scene-out cross-validation over the dev scenes", ["stage1", "stage2"]),
    "transfer": ("the cross-domain matrix: train on each source dataset, score every target", ["stage1"]),
    "infer": ("run trained models on a video or frames folder", None),
    "bench": ("measured per-stage latency and end-to-end FPS", None),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pairint", description="Who is together with whom, and how, around a robot.",
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_text, targets) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if targets:
            sp.add_argument("target", choices=targets)
        sp.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides (see conf/)")
    return p


def run(command: str, target: str | None, overrides: list[str]) -> dict | str:
    from pairint.config import load_config

    if command == "data":
        cfg = load_config("dataset", overrides)
        if target == "demo":
            from pairint.data.synthetic import demo_command

            return demo_command(cfg.data, force=bool(cfg.force))
        from pairint.data.stats import dataset_stats, format_stats

        splits = list(cfg.splits) if cfg.splits else (list(cfg.data.get("splits") or {}) or ["all"])
        return format_stats(dataset_stats(cfg.data, splits))
    if command in ("train", "evaluate"):
        cfg = load_config(target, overrides)
        if target == "stage1":
            from pairint.tasks import stage1 as task
        else:
            from pairint.tasks import stage2 as task
        if command == "train" and target == "stage1" and str(cfg.get("selection", "val")) == "cv":
            from pairint.tasks.cv import cross_validate_stage1

            return cross_validate_stage1(cfg)
        fn = getattr(task, f"{command}_{target}")
        return fn(cfg)
    if command == "sweep":
        from pairint.tasks.sweep import run_sweep

        return run_sweep(target, overrides)
    if command == "ablation":
        from pairint.tasks.ablation import run_ablation

        return run_ablation(load_config("ablation", overrides))
    if command == "cv":
        from pairint.tasks import cv

        if target == "stage1":
            return cv.cross_validate_stage1(load_config("stage1", ["selection=cv", *overrides]))
        return cv.cross_validate_stage2(load_config("cv", overrides))
    if command == "transfer":
        from pairint.tasks.transfer import run_transfer

        return run_transfer(load_config("transfer", overrides))
    if command == "infer":
        from pairint.inference.infer import infer_command

        return infer_command(load_config("infer", overrides))
    if command == "bench":
        from pairint.bench import bench_command

        return bench_command(load_config("bench", overrides))
    raise ValueError(command)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.command:
        build_parser().print_help()
        return 0
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if args.command in ("train", "evaluate", "sweep", "ablation", "cv", "transfer"):
        import lightning.pytorch  # noqa: F401  (it sets its loggers to INFO on import: quiet them after)
    for noisy in ("lightning", "lightning.pytorch", "lightning.fabric", "alembic", "mlflow"):
        logging.getLogger(noisy).setLevel(logging.WARNING if not args.verbose else logging.INFO)
    from pairint.data.schema import DataError

    try:
        result = run(args.command, getattr(args, "target", None), args.overrides)
    except (DataError, FileNotFoundError, KeyError, ValueError) as exc:
        print(f"pairint {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # Hydra's override / missing-key errors: show the message, not a traceback
        if type(exc).__module__.startswith(("hydra", "omegaconf")):
            print(f"pairint {args.command}: config error: {exc}", file=sys.stderr)
            return 2
        raise
    if isinstance(result, str):
        print(result)
    elif result is not None:
        print(json.dumps(result, indent=2, sort_keys=True, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
