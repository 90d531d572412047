"""`pairint` command line: parses the command and ``key=value`` overrides, then calls pairint.tasks.*.

    pairint data stats data=caviar data.root=../shared/data/caviar
    pairint data demo
    pairint train stage1|stage2 [key=value ...]
    pairint evaluate stage1|stage2 checkpoint=PATH [key=value ...]
    pairint sweep stage1|stage2 n_trials=N [sweep=NAME] [key=value ...]
    pairint ablation data=NAME out=DIR
    pairint cv stage1|stage2 data=NAME [key=value ...]
    pairint transfer stage1 'sources=[demo,caviar]' 'targets=[demo,caviar,eth_ucy]'
    pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    pairint infer input=VIDEO_OR_DIR [boxes=FILE] [detector=hog] out=DIR
    pairint bench out=DIR
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import logging
import numbers
import re
import shlex
import shutil
import sys
import textwrap
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path

COMMANDS = {
    "data": ("dataset statistics or demo scenes", ["stats", "demo"]),
    "train": ("train a stage, log the run to MLflow", ["stage1", "stage2"]),
    "evaluate": ("score a checkpoint, write metrics.json", ["stage1", "stage2"]),
    "sweep": ("Optuna hyperparameter search", ["stage1", "stage2"]),
    "ablation": ("the paper's Table I grid over feature sets, backbones and seeds", None),
    "cv": ("leave-one-scene-out (or cv.folds=K) cross-validation over the dev scenes", ["stage1", "stage2"]),
    "transfer": ("the cross-domain matrix: train on each source dataset, score every target", ["stage1", "stage2"]),
    "infer": ("run trained models on a video or frames folder", None),
    "bench": ("measured per-stage latency and end-to-end FPS", None),
}
# commands that train (Lightning, MLflow): stopped by SIGINT / SIGTERM they exit 130 / 143
TRAINING = ("train", "evaluate", "sweep", "ablation", "cv", "transfer")
# the modules behind the commands that run models without training, imported under a "loading" line
RUNTIME_MODULES = {"infer": "pairint.inference.infer", "bench": "pairint.bench.runner"}


def command_module(command: str, target: str | None) -> str | None:
    """The module a heavy command runs from (imported under the "loading" line, 5-15 s on a busy machine)."""
    if command in RUNTIME_MODULES:
        return RUNTIME_MODULES[command]
    if command in ("train", "evaluate"):
        return f"pairint.tasks.{target}"
    return f"pairint.tasks.{command}" if command in TRAINING else None


def config_name(command: str, target: str | None) -> str:
    """The conf/<name>.yaml a command composes."""
    if command == "data":
        return "dataset"
    if command in ("train", "evaluate"):
        return str(target)
    if command == "cv":
        return "stage1" if target == "stage1" else "cv"
    if command == "transfer":
        return "transfer" if target == "stage1" else "transfer_stage2"
    return command


# ------------------------------------------------------------------------------------------------ help
_TOP = re.compile(r"^(?P<key>[A-Za-z_][\w@]*):(?P<value>[^#]*?)\s*(?:#\s?(?P<comment>.*))?$")
_CHILD = re.compile(r"^  (?P<key>[A-Za-z_]\w*):(?P<value>[^#]*?)\s*(?:#\s?(?P<comment>.*))?$")
_GROUP = re.compile(r"^  - (?P<group>[\w@]+):\s*(?P<choice>[^#\s]+)\s*(?:#\s?(?P<comment>.*))?$")
_COMMENT_ONLY = re.compile(r"^(?P<indent>\s+)#\s?(?P<text>.*)$")


def _comments_joined(lines: list[str]) -> list[str]:
    """The YAML lines with each comment's continuation lines (a ``#`` in the same column on the lines right
    below) joined onto it, so that a key's help is its whole sentence, not its first line."""
    out: list[str] = []
    column = None  # where the last key line's comment starts
    for line in lines:
        m = _COMMENT_ONLY.match(line)
        if m and out and column is not None and len(m.group("indent")) == column:
            out[-1] = f"{out[-1].rstrip()} {m.group('text').strip()}"
            continue
        out.append(line)
        at = line.find("#")
        column = at if at > 0 and line[:at].strip() else None
    return out


def config_help(name: str, command: str | None = None, target: str | None = None) -> tuple[str | None, str]:
    """(the example command of conf/<name>.yaml's header comment -- the first for ``command`` where given,
    as `train` and `evaluate` share a file --, its main keys: one entry each with the default and the file's
    own comment, wrapped, and its config groups with their choices). Read from the YAML text itself so that
    it cannot drift; a top-level key the command sets itself (:func:`command_overrides`) shows that value."""
    from pairint.config import conf_dir, group_choices  # noqa: PLC0415  (hydra: only when help is asked for)

    path = conf_dir() / f"{name}.yaml"
    if not path.is_file():
        return None, ""
    raw = path.read_text().splitlines()
    head = " ".join(line.lstrip("# ").strip() for line in raw[:6] if line.startswith("#"))
    found = [m for m in re.findall(r"`(pairint [^`]+)`", head) if command is None or m.startswith(f"pairint {command} ")]
    example = re.sub(r"\s+", " ", found[0]) if found else None
    own = dict(o.split("=", 1) for o in command_overrides(str(command), target))
    rows: list[tuple[str, str]] = []
    section = None
    for line in _comments_joined(raw):
        if m := _GROUP.match(line):
            group = m.group("group")
            choices = group_choices(group.split("@")[0])
            rows.append((f"{group}={m.group('choice')}", f"one of {', '.join(choices)}" if choices else ""))
            continue
        if m := _TOP.match(line):
            key, value = m.group("key"), m.group("value").strip()
            section = None if value else key
            if key in own:
                value = own[key]
                rows.append((f"{key}={_short(value)}", f"(pairint {command} {target} sets it) " + (m.group("comment") or "")))
            elif key != "defaults" and value:
                rows.append((f"{key}={_short(value)}", m.group("comment") or ""))
            continue
        if section and (m := _CHILD.match(line)) and m.group("comment") and m.group("value").strip():
            rows.append((f"{section}.{m.group('key')}={_short(m.group('value').strip())}", m.group("comment")))
    width = min(40, max((len(k) for k, _ in rows), default=0))
    # wrapped to the terminal (COLUMNS), never cut: a comment is a sentence
    columns = max(60, shutil.get_terminal_size((100, 24)).columns - 2)
    body = []
    for key, comment in rows:
        if not comment:
            body.append(f"  {key}")
            continue
        text = textwrap.wrap(comment, max(20, columns - width - 4), break_on_hyphens=False) or [""]
        first = f"  {key:<{width}}  {text[0]}" if len(key) <= width else f"  {key}\n  {'':<{width}}  {text[0]}"
        body.append("\n".join([first, *(f"  {'':<{width}}  {t}" for t in text[1:])]))
    keys = (f"main keys of conf/{name}.yaml (key=default  what it is; any nested key works as a.b.c=value):\n"
            + "\n".join(body))
    return example, keys


def _short(value: str) -> str:
    return value if len(value) <= 30 else value[:27] + "..."


def _command_help(command: str, targets) -> tuple[str, str]:
    """(the examples, shown right under the usage line; the main keys of each config the command reads)."""
    names = {"sweep": None} if command == "sweep" else {config_name(command, t): t for t in (targets or [None])}
    examples, keys = [], []
    for name, target in names.items():
        example, text = config_help(name, command, target)
        if example:  # a long one wrapped like a shell line continued
            columns = max(60, shutil.get_terminal_size((100, 24)).columns - 2)
            examples.append(" \\\n".join(textwrap.wrap(example, columns - 6, initial_indent="  ",
                                                          subsequent_indent="      ", break_on_hyphens=False)))
        if text:
            keys.append(text)
    return ("example:\n" + "\n".join(examples) if examples else ""), "\n\n".join(keys)


def build_parser(command_help: str | None = None, help_target: str | None = None) -> argparse.ArgumentParser:
    """``command_help``: the subcommand whose key list goes into its --help (read from conf/ only then);
    ``help_target``: its target when given (`train stage2 --help` lists Stage 2's keys alone)."""
    p = argparse.ArgumentParser(prog="pairint", description="Who is together with whom, and how, around a robot.",
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_text, targets) in COMMANDS.items():
        shown = [help_target] if targets and help_target in targets else targets
        examples, keys = _command_help(name, shown) if name == command_help else ("", None)
        sp = sub.add_parser(name, help=help_text, description=f"{help_text}\n\n{examples}".strip(),
                            formatter_class=argparse.RawDescriptionHelpFormatter, epilog=keys)
        if targets:
            sp.add_argument("target", choices=targets)
        sp.add_argument("overrides", nargs="*", metavar="key=value",
                        help="config overrides; the main keys are listed below")
        sp.add_argument("--check", action="store_true",
                        help="check the config, the files it names and backbone weights, then stop")
        sp.add_argument("--json", action="store_true", help="print the full result as JSON (default: a short summary)")
    return p


# --------------------------------------------------------------------------------------------- checks
def _named_file(cfg, key: str, what: str, allow=("pretrained",)) -> None:
    from omegaconf import OmegaConf  # noqa: PLC0415

    value = OmegaConf.select(cfg, key, default=None)
    if value in (None, "") or str(value) in allow:
        return
    if not Path(str(value)).exists():
        raise FileNotFoundError(f"{key}={value}: no such {what}")


def _onnx_weights(detector) -> None:
    """An ONNX detector (yolo) needs the user's weights file: said before anything loads."""
    if detector is not None and str(detector.get("kind", "")) == "onnx":
        if not detector.get("weights"):
            raise ValueError(f"detector={detector.get('name')} needs its ONNX weights: set "
                             "detector.weights=PATH/yolov8n.onnx (nothing is downloaded)")
        if not Path(str(detector.weights)).is_file():
            raise FileNotFoundError(f"detector.weights={detector.weights}: no such ONNX weights file")


def _named_checkpoint(cfg, key: str, *kind) -> None:
    """A checkpoint (or, with ``kind`` = (what, safetensors kind), another model file) named by ``key``: its
    first bytes say whether it can be one (no torch import: fast); ``~`` is expanded, as the loaders do."""
    from omegaconf import OmegaConf  # noqa: PLC0415

    from pairint.io import checkpoint_file_problem  # noqa: PLC0415

    value = OmegaConf.select(cfg, key, default=None)
    if value in (None, "") or str(value) == "pretrained":
        return
    problem = checkpoint_file_problem(Path(str(value)).expanduser(), *kind)
    if problem is not None:
        raise FileNotFoundError(f"{key}={value}: {problem}")


def _offline_threshold(cfg) -> None:
    """``offline.enabled``: the Stage 1 checkpoint holds a threshold for the offline window (or both are given),
    said before the video is read rather than after (loads torch and the small Stage 1 model)."""
    from pairint.progress import status  # noqa: PLC0415

    status("pairint infer: checking the Stage 1 model's offline threshold (loading torch)")
    from pairint.inference.offline import OfflineSettings  # noqa: PLC0415
    from pairint.models.checkpoints import load_stage1  # noqa: PLC0415  (torch)

    OfflineSettings.from_models(load_stage1(cfg.stage1, key="stage1"), None, cfg.offline.window_s,
                                cfg.offline.threshold, source=f"stage1={cfg.stage1}")


def _openable_video(path: Path) -> None:
    """A video file OpenCV opens (a frames folder is checked when read); cv2 alone imports in a fraction of a
    second, unlike the inference stack behind it."""
    if not path.is_file():
        return
    import cv2  # noqa: PLC0415

    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            raise ValueError(f"input={path}: OpenCV cannot open this video")
    finally:
        capture.release()


# `pairint infer` / `bench` keys that the Stage 2 checkpoint fixes: an override would have no effect, so it is refused
FIXED_BY_CHECKPOINT = {"flow.direction": "the flow's direction is the Stage 2 model's own (its motion features read "
                                         "the flow laid out that way); train a model with flow.direction=... instead"}


def refuse_fixed_keys(command: str, overrides: list[str]) -> None:
    if command not in ("infer", "bench"):
        return
    for line in overrides:
        key = line.split("=", 1)[0].lstrip("+~")
        if key in FIXED_BY_CHECKPOINT:
            raise ValueError(f"{line}: {FIXED_BY_CHECKPOINT[key]}")


def preflight(command: str, target: str | None, cfg, given: frozenset[str] = frozenset()) -> None:
    """Everything that can be checked before any work: the files the config names and, for a backbone,
    that its pretrained weights are found locally (so a missing weight stops before anything is trained).
    ``given``: the keys set on the command line."""
    if command == "infer":
        from pairint.inference.settings import check_infer_settings  # noqa: PLC0415  (no torch)

        check_infer_settings(cfg)
        _named_checkpoint(cfg, "stage1")
        _named_checkpoint(cfg, "stage2")
        if not cfg.get("input"):
            raise ValueError("no input: give input=VIDEO_FILE_OR_FRAMES_DIR")
        _named_file(cfg, "input", "video file or frames folder")
        _openable_video(Path(str(cfg.input)))
        if cfg.get("offline") is not None and cfg.offline.enabled:  # after the cheap checks: it loads torch
            _offline_threshold(cfg)
        detector = cfg.get("detector")
        _onnx_weights(detector)
        if not detector:
            if not cfg.get("boxes"):
                raise ValueError("no boxes: give boxes=FILE (CVML .xml / MOT .txt) or detector=hog|yolo")
            _named_file(cfg, "boxes", "box file")
            from pairint.inference.sources import box_format  # noqa: PLC0415  (no torch: said before it loads)

            box_format(Path(str(cfg.boxes)), cfg.get("box_formats"))
        _named_file(cfg, "odometry", "odometry file")
    if command == "bench":  # a checkpoint to time (null: untrained modules)
        from pairint.bench.settings import BENCH_RANGES, BENCH_SETTINGS  # noqa: PLC0415  (no torch)
        from pairint.config import check_ranges, group_choices  # noqa: PLC0415

        check_ranges(cfg, BENCH_RANGES, where=BENCH_SETTINGS)
        _named_checkpoint(cfg, "stage1")
        _named_checkpoint(cfg, "stage2")
        chosen = None  # null cases: every row
        if cfg.get("cases") is not None:
            from pairint.bench.cases import selected_cases  # noqa: PLC0415  (torch: only when cases are named)

            chosen = set(selected_cases(cfg))  # a single name or a list, as the run takes it
        # the settings only some rows read, said now (for the rows that run) rather than when that row is
        # reached, after the others' timings
        if chosen is None or "flow" in chosen:
            for backend in (cfg.get("flow_grid") or {}).get("backends") or ():
                if str(backend) not in group_choices("flow"):
                    raise ValueError(f"flow_grid.backends: unknown flow backend {str(backend)!r}; known: "
                                     f"{group_choices('flow')}")
        name = cfg.get("backbone_name")
        if (chosen is None or "stage2_backbone" in chosen) and name is not None and str(name) != "none" \
                and str(name) not in group_choices("backbone"):
            raise ValueError(f"backbone_name={name}: unknown backbone; known: {group_choices('backbone')} "
                             "(none: skip the row)")
        if chosen is None or "detector" in chosen:
            _onnx_weights(cfg.get("detector"))
        if str(cfg.get("source")) == "demo":  # a demo_root given is read as it is, not generated
            _named_file(cfg, "demo_root", "folder of demo scenes")
        # source=auto times the demo when the default PETS files are absent, not when the user named others
        if str(cfg.get("source")) == "vtest" or given & {"video", "boxes"}:
            _named_file(cfg, "video", "video file or frames folder")
            if Path(str(cfg.boxes)).is_dir():
                raise FileNotFoundError(f"boxes={cfg.boxes}: a folder, not a box file (CVML .xml / MOT .txt)")
            _named_file(cfg, "boxes", "box file")
    if cfg.get("out") is not None:  # an existing file, or a folder that cannot be made: said before any work
        from pairint.io import output_dir  # noqa: PLC0415

        output_dir(str(cfg.out), "out", create=False)
    if command == "evaluate" and not cfg.get("checkpoint"):
        raise ValueError(f"no checkpoint: give checkpoint=PATH/best.ckpt (what `pairint train {target}` wrote)")
    if command == "transfer":  # every dataset named, and every root given, before the first source trains
        from pairint.config import conf_dir, group_choices  # noqa: PLC0415

        known = group_choices("data")
        for key in ("sources", "targets"):
            unknown = [str(d) for d in cfg.get(key) or () if str(d) not in known]
            if unknown:
                raise ValueError(f"{key}: unknown dataset {unknown}; known: {known}")
        from omegaconf import OmegaConf  # noqa: PLC0415

        for name, root in (cfg.get("roots") or {}).items():
            generated = name in known and "generator" in OmegaConf.load(conf_dir() / "data" / f"{name}.yaml")
            if root is not None and not generated and not Path(str(root)).exists():  # the demo: made on first use
                raise FileNotFoundError(f"roots.{name}={root}: no such folder")
    if command in ("train", "cv", "transfer") and cfg.get("calibration") is not None:
        from pairint.models.calibration import METHODS  # noqa: PLC0415  (numpy only)

        if str(cfg.calibration.get("method")) not in METHODS:
            raise ValueError(f"calibration.method={cfg.calibration.get('method')!r}: expected one of {METHODS}")
    if command in ("train", "cv", "transfer") and target == "stage1" and cfg.get("features") is not None:
        from pairint.features.pair_features import stage1_feature_set  # noqa: PLC0415

        stage1_feature_set(cfg.features.get("set"))
    if command in ("train", "cv", "transfer") and cfg.get("grouping") is not None:  # Stage 1: said before training
        from pairint.data.grouping import check_grouping  # noqa: PLC0415  (no torch)

        check_grouping(str(cfg.grouping))
    if command in ("train", "cv") and (cfg.get("data") or {}).get("components"):
        from pairint.data.readers.mix import dataset_weights  # noqa: PLC0415  (no torch)

        # numbers >= 0, and stage2_weight on every component or on none: said before training
        dataset_weights(cfg.data, 2 if target == "stage2" else 1)
    if command in ("train", "evaluate", "cv"):
        _named_checkpoint(cfg, "checkpoint")
        _named_checkpoint(cfg, "stage1_checkpoint")
    if command in ("train", "evaluate", "cv", "data"):  # the folder, or a generated set's generator settings
        from pairint.data.readers import check_data_root  # noqa: PLC0415  (no torch)

        check_data_root(cfg.get("data"))
    backbone = cfg.get("backbone") if command in ("train", "evaluate", "cv") else None
    if backbone is not None and str(backbone.get("name", "none")) != "none":
        # an empty or foreign weights file is said now, not when Stage 2 builds its backbone
        _named_checkpoint(cfg, "backbone.weights", "weights file", "safetensors file")
        if backbone.get("pretrained", True) and not backbone.get("weights"):
            from pairint.progress import status  # noqa: PLC0415

            status(f"pairint {command}: looking for backbone {backbone.get('name')}'s pretrained weights "
                   "(loading torch first)")
            from pairint.features.appearance import find_backbone_weights  # noqa: PLC0415  (torch)

            find_backbone_weights(backbone)


def _quiet_libraries(verbose: bool) -> None:
    import lightning.pytorch  # noqa: F401, PLC0415  (it sets its loggers to INFO on import: quiet them after)

    for noisy in ("lightning", "lightning.pytorch", "lightning.fabric", "alembic", "mlflow"):
        logging.getLogger(noisy).setLevel(logging.INFO if verbose else logging.WARNING)
    # the "lightning" logger brings its own stderr handler and propagates to the root's too: each of its
    # warnings came out twice. The root's (main's basicConfig) alone prints them, as Lightning does itself
    # for lightning.pytorch when the root has a handler.
    lightning_logger = logging.getLogger("lightning")
    if logging.getLogger().hasHandlers():
        for handler in list(lightning_logger.handlers):
            lightning_logger.removeHandler(handler)
    if not verbose:  # Lightning's own use of a torch API it deprecates: nothing a user can act on
        warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\).*")


# ------------------------------------------------------------------------------------------------ run
def record_command(cfg, command: str, target: str | None, overrides: list[str]) -> None:
    """Fill the config's ``command`` (``cv.command`` for cv), the line the results table shows beside a
    run's row, with this invocation where it is unset, so a row keeps the overrides that made it."""
    node = cfg.cv if command == "cv" else cfg
    if node is None or "command" not in node or node.command:
        return
    node.command = " ".join(["pairint", command, *([target] if target else []), *map(shlex.quote, overrides)])


def command_overrides(command: str, target: str | None, overrides: Sequence[str] = ()) -> list[str]:
    """Overrides a command puts before the user's: `cv stage1` is `train stage1 selection=cv`, writing to a folder
    of its own so that it never replaces a `train stage1` model in the default runs/stage1 (a saved config's
    ``config=PATH`` keeps the out folder it names, as `train` keeps it)."""
    if (command, target) != ("cv", "stage1"):
        return []
    return ["selection=cv"] + ([] if any(str(o).startswith("config=") for o in overrides) else ["out=runs/cv-stage1"])


def run(command: str, target: str | None, overrides: list[str], cfg=None) -> dict | str:
    """Run a command; ``cfg``: its config when already composed (see :func:`config_name`)."""
    from pairint.config import load_config

    if cfg is None and command != "sweep":
        cfg = load_config(config_name(command, target), command_overrides(command, target, overrides) + list(overrides))
    if command in ("cv", "transfer", "ablation"):
        record_command(cfg, command, target, overrides)
    if command == "data":
        if target == "demo":
            from pairint.data.synthetic import demo_command

            return demo_command(cfg.data, force=bool(cfg.force))
        from pairint.data.stats import dataset_stats, format_stats

        splits = list(cfg.splits) if cfg.splits else (list(cfg.data.get("splits") or {}) or ["all"])
        return format_stats(dataset_stats(cfg.data, splits))
    if command in ("train", "evaluate"):
        if target == "stage1":
            from pairint.tasks import stage1 as task
        else:
            from pairint.tasks import stage2 as task
        if command == "train" and target == "stage1":  # selection=cv or val
            from pairint.tasks.cv import train_stage1_as_selected

            return train_stage1_as_selected(cfg)
        fn = getattr(task, f"{command}_{target}")
        return fn(cfg)
    if command == "sweep":
        from pairint.tasks.sweep import run_sweep

        return run_sweep(target, overrides)
    if command == "ablation":
        from pairint.tasks.ablation import run_ablation

        return run_ablation(cfg)
    if command == "cv":
        from pairint.tasks import cv

        if target == "stage1":
            return cv.cross_validate_stage1(cfg)
        return cv.cross_validate_stage2(cfg)
    if command == "transfer":
        from pairint.tasks.transfer import run_transfer, run_transfer_stage2

        return run_transfer(cfg) if target == "stage1" else run_transfer_stage2(cfg)
    if command == "infer":
        from pairint.inference.infer import infer_command

        return infer_command(cfg)
    if command == "bench":
        from pairint.bench import bench_command

        return bench_command(cfg)
    raise ValueError(command)


# the figures a person wants first; everything else is in the JSON file named below them
SUMMARY_KEYS = ("membership_accuracy", "group_f1", "pair_f1", "pair_ap", "threshold", "macro_f1", "accuracy", "mpca",
                "frames", "persons", "groups_seen", "fps_measured", "best_value", "n_trials", "best_epoch", "mlflow_run_id")


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def short_summary(command: str, result: dict, out: str | None) -> str:
    """A few lines: the headline figures and where the full JSON is."""
    lines = [f"{k}: {result[k]:.4g}" if isinstance(result[k], float) else f"{k}: {result[k]}"
             for k in SUMMARY_KEYS if k in result and not isinstance(result[k], (dict, list))]
    if not lines:  # (next and command are said last, below)
        lines = [f"{k}: {v}" for k, v in list(result.items())[:8]
                 if not isinstance(v, (dict, list)) and k not in ("next", "command")]
    per_frame = result.get("per_frame")
    if isinstance(per_frame, dict) and result.get("window_s"):  # a training's epoch lines score single frames
        figures = ", ".join(f"{k} {float(per_frame[k]):.4g}" for k in ("membership_accuracy", "pair_f1", "macro_f1",
                                                                        "accuracy") if _is_number(per_frame.get(k)))
        window = (f"a centred {float(result['window_s']):g} s window" if result.get("centered")
                  else f"the last {float(result['window_s']):g} s")
        if figures:
            lines.append(f"(the figures above average the probabilities over {window}, temporal.window_s; "
                         f"per frame: {figures})")
    offline = result.get("offline_centered")
    if isinstance(offline, dict) and offline.get("window_s"):  # recorded video: beside the causal figures above
        figures = ", ".join(f"{k} {offline[k]:.4g}" for k in ("membership_accuracy", "pair_f1", "macro_f1") if k in offline)
        lines.append(f"offline (centred {float(offline['window_s']):g} s window, future frames used): {figures}")
    infer_offline = result.get("offline")
    if isinstance(infer_offline, dict) and infer_offline.get("frames"):  # pairint infer offline.enabled=true
        lines.append(f"offline (centred {float(infer_offline['window_s']):g} s window, future frames used): "
                     f"groups_seen {infer_offline['groups_seen']} in {infer_offline['frames']}")
    for extra in ("next", "command"):
        if isinstance(result.get(extra), str):
            lines.append(f"{extra}: {result[extra]}")
    if out:
        files = [f for f in ("metrics.json", "summary.json", "cv.json", "transfer.json", "bench.json", "ablation.json",
                             "sweep.json") if (Path(out) / f).is_file()]
        if files:
            lines.append(f"full results: {Path(out) / files[0]}")
    return "\n".join(lines)


def _only_empty_dirs(path: Path) -> bool:
    return path.is_dir() and all(p.is_dir() for p in path.rglob("*"))


# an error of what the user gave (a file, a record, a key): one line naming it, exit 2; DataError and ConfigError
# are ValueErrors
INPUT_ERRORS = (FileNotFoundError, KeyError, ValueError)


def _dispatch(args, target: str | None, where: dict) -> tuple[int, object]:
    """(exit code, result). The config and the files it names are checked first, before any heavy import
    (a bad key answers in well under a second); ``where["out"]`` is set to the output folder once known."""
    try:
        cfg = None
        if args.command != "sweep":
            from pairint.config import load_config

            extra = command_overrides(args.command, target, args.overrides)
            for line in args.overrides:  # Hydra's own answer is a parser error ("missing EQUAL at '<EOF>'")
                if "=" not in line and not line.startswith("~"):
                    raise ValueError(f"{line!r}: settings are given as key=value (e.g. input=clip.mp4 max_frames=30)")
            cfg = load_config(config_name(args.command, target), extra + list(args.overrides))
            refuse_fixed_keys(args.command, list(args.overrides))
            if cfg.get("out"):
                where["out"] = Path(str(cfg.out))
                where["existed"] = where["out"].exists()
            preflight(args.command, target, cfg, frozenset(o.split("=", 1)[0].lstrip("+~") for o in args.overrides))
        elif args.check:  # a sweep's configs are composed by the sweep itself: check them as it would
            from pairint.tasks.sweep.runner import checked_sweep  # noqa: PLC0415  (Optuna, torch)

            checked_sweep(target, list(args.overrides))
        if args.check:
            print(f"pairint {args.command}: config and files ok", file=sys.stderr)
            return 0, None
        if args.command in TRAINING or args.command in RUNTIME_MODULES:
            from pairint.progress import Progress, status  # noqa: PLC0415

            # the imports below take 5-15 s on a busy machine: say what is happening first, then every 5 s
            training = args.command in TRAINING
            libraries = ("torch, Lightning, MLflow" + (" and Optuna" if args.command == "sweep" else "")
                         if training else "torch, OpenCV and the pipeline")
            name = f"pairint {args.command}{f' {target}' if target else ''}"
            status(f"{name}: starting (loading {libraries})")
            with Progress(f"{name}: loading {libraries}", total=None, quiet_s=5.0, keepalive=True, lines=True):
                if training:
                    _quiet_libraries(args.verbose)
                # the command's module: torch, OpenCV, Lightning, SciPy, MLflow behind it
                importlib.import_module(command_module(args.command, target))
        if args.command in TRAINING:
            from pairint.training.callbacks import stop_signals

            with stop_signals():
                return 0, run(args.command, target, args.overrides, cfg)
        return 0, run(args.command, target, args.overrides, cfg)
    except KeyboardInterrupt as exc:
        code = getattr(exc, "exit_code", 130)
        print(f"pairint {args.command}: {exc or 'interrupted'} (exit {code})", file=sys.stderr)
        return code, None
    except INPUT_ERRORS as exc:
        _traceback_if_verbose(args.verbose)
        print(f"pairint {args.command}: error: {_said(exc)}", file=sys.stderr)
        return 2, None
    except OSError as exc:  # a path the system refused (a file where a folder goes, no permission, a full disk)
        path = f"{exc.filename}: " if exc.filename else ""
        _traceback_if_verbose(args.verbose)  # an OSError raised by a bug or the network reads as one line too
        print(f"pairint {args.command}: error: {path}{exc.strerror or exc}", file=sys.stderr)
        return 2, None
    except Exception as exc:  # Hydra's override / missing-key errors: show the message, not a traceback
        if type(exc).__module__.startswith(("hydra", "omegaconf")):
            print(f"pairint {args.command}: config error: {exc}", file=sys.stderr)
            return 2, None
        raise


@contextlib.contextmanager
def script_errors(script: str):
    """For the repository's evidence scripts (scripts/*.py): an error of the input they were given (a missing
    file, a DataError naming a record, a bad key) ends in one line naming it and exit code 2, as pairint's own
    commands end; anything else is a bug and keeps its traceback."""
    try:
        yield
    except INPUT_ERRORS as exc:
        print(f"{Path(script).name}: error: {_said(exc)}", file=sys.stderr)
        raise SystemExit(2) from None


def _said(exc: Exception) -> object:
    """What an input error says (a KeyError's own message, not its repr in quotes)."""
    return exc.args[0] if isinstance(exc, KeyError) and exc.args else exc


def _traceback_if_verbose(verbose: bool) -> None:
    """Under -v an error that is printed as one line also shows where it came from."""
    if verbose:
        traceback.print_exc(file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # argparse takes no flag between a subcommand's positionals: `train stage2 --check k=v` -> `train --check stage2 k=v`
    cmd_at = next((i for i, a in enumerate(argv) if a in COMMANDS), None)
    if cmd_at is not None:
        flags = [a for a in argv[cmd_at + 1:] if a in ("--check", "--json")]
        verbose = [a for a in argv[cmd_at + 1:] if a in ("-v", "--verbose")]  # pairint's own flag, before the command
        argv = (verbose + argv[:cmd_at + 1] + flags
                + [a for a in argv[cmd_at + 1:] if a not in ("--check", "--json", "-v", "--verbose")])
        cmd_at += len(verbose)
    wants_help = next((a for a in argv if a in COMMANDS), None) if any(a in ("-h", "--help") for a in argv) else None
    help_target = next((a for a in argv if any(a in (t or []) for _, t in COMMANDS.values())), None)
    dashed = next((a for a in argv if a.startswith("--") and "=" in a and a.split("=")[0] not in ("--check", "--json")), None)
    if dashed is not None:  # argparse would say only "unrecognized arguments"
        print(f"pairint: error: {dashed}: settings are key=value without dashes ({dashed.lstrip('-')})", file=sys.stderr)
        return 2
    targets = COMMANDS[argv[cmd_at]][1] if cmd_at is not None else None
    if targets and not wants_help and all("=" in a or a.startswith("-") for a in argv[cmd_at + 1:]):
        # argparse would also call the optional key=value "required"
        print(f"pairint {argv[cmd_at]}: error: which one? pairint {argv[cmd_at]} {'|'.join(targets)} [key=value ...]",
              file=sys.stderr)
        return 2
    args = build_parser(wants_help, help_target if wants_help else None).parse_args(argv)
    if not args.command:
        build_parser().print_help()
        return 0
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    target = getattr(args, "target", None)
    where: dict = {"out": None, "existed": True}
    code = 1
    try:
        code, result = _dispatch(args, target, where)
    finally:
        out_dir = where["out"]
        # a failed command leaves no empty output folder behind (files it did write stay)
        if code != 0 and out_dir is not None and not where["existed"] and _only_empty_dirs(out_dir):
            shutil.rmtree(out_dir, ignore_errors=True)
    if code != 0:
        return code
    if isinstance(result, str):
        print(result)
    elif result is not None:
        if args.json:
            print(json.dumps(result, indent=2, sort_keys=True, default=str))
        else:
            print(short_summary(args.command, result, str(where["out"]) if where["out"] else None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
