"""Run hostile CLI / API cases in subprocesses and report, per case: the exit code, whether a Python traceback
reached stderr, the first line of the message, and whether the case passed (a non-zero exit without a
traceback whose message names the file or key it should; for the SIGTERM case exit 143 with
summary.json "interrupted": true; and no marker file from a pickle that would run code).

    PYTHONPATH=$PWD python scripts/hostile_cases.py [--out results/hostile_cases.json] [--jobs 2]

Checkpoints are untrained but well-formed (tests/fuzz/checkpoints.py), inputs small synthetic clips.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

def arguments() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="write the per-case results as JSON here")
    ap.add_argument("--jobs", type=int, default=2)
    return ap


# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    arguments().parse_args()

import cv2
import numpy as np
import torch
from safetensors.torch import save_file

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.fuzz.checkpoints import write_stage1, write_stage2


class MakesMarker:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def write_video(path: Path, n: int) -> Path:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (96, 72))
    base = np.random.default_rng(0).integers(0, 255, (72, 96, 3), dtype=np.uint8)
    for i in range(n):
        w.write(np.roll(base, i, axis=1))
    w.release()
    return path


def mot_rows(n: int, first: int = 1, ids=(1, 2), extra: str = "") -> str:
    rows = [f"{i},{k},{5 + 30 * (k % 3) + i % 50 * 0.2:.1f},10,18,40,1" for i in range(first, first + n) for k in ids]
    return "\n".join(rows) + "\n" + extra


def build_fixtures(d: Path) -> dict[str, Path]:
    f = {"s1": write_stage1(d / "s1.ckpt"), "s2": write_stage2(d / "s2.ckpt"),
         "video": write_video(d / "clip.mp4", 30), "long": write_video(d / "long.mp4", 3000)}
    (d / "clip.txt").write_text(mot_rows(30))
    f["boxes"] = d / "clip.txt"
    (d / "long.txt").write_text(mot_rows(3000))
    f["long_boxes"] = d / "long.txt"
    data = f["s1"].read_bytes()
    for name, content in {"empty": b"", "truncated": data[: len(data) // 2], "text": b"error: 101\n",
                          "json": b'{"state_dict": {}}'}.items():
        (d / f"{name}.ckpt").write_bytes(content)
        f[name] = d / f"{name}.ckpt"
    f["marker"] = d / "PWNED"
    torch.save({"state_dict": {}, "hyper_parameters": {"in_dim": 8}, "x": MakesMarker(f["marker"])}, d / "evil.ckpt")
    f["evil"] = d / "evil.ckpt"
    save_file({"w": torch.zeros(2)}, str(d / "foreign.safetensors"))
    f["foreign"] = d / "foreign.safetensors"
    f["renamed"] = write_stage1(d / "renamed.ckpt", feature_names=[f"old_{i}" for i in range(8)])
    (d / "a_file").write_text("keep me")
    f["a_file"] = d / "a_file"
    for name, text in {"late": mot_rows(10, first=100), "huge": "1,1,10,20,1e30,40,1\n" + mot_rows(5, first=2),
                       "far": "1,1,-9000,20,18,40,1\n" + mot_rows(5, first=2),
                       "crowd": mot_rows(3, ids=[-1] * 500), "notutf8": mot_rows(3) + "4,1,\xff\xfe,1,1,1\n"}.items():
        p = d / f"{name}.txt"
        p.write_bytes(text.encode("latin-1") if name == "notutf8" else text.encode())
        f[name] = p
    return f


def cases(f: dict[str, Path], d: Path) -> list[dict]:
    """id, argv (after `python -m pairint.cli`) or code (python -c), what the message must contain."""
    infer = ["infer", f"input={f['video']}", f"boxes={f['boxes']}", "stage2=null", "progress=false"]

    def inf(*extra, out="out"):
        return [*infer, f"stage1={f['s1']}", f"out={d / out}", *extra]

    def ck(key, path):  # a checkpoint case through `pairint infer`
        base = [a for a in infer if not a.startswith("stage2=")]
        s1 = f["s1"] if key == "stage2" else path
        s2 = path if key == "stage2" else "null"
        return [*base, f"stage1={s1}", f"stage2={s2}", f"out={d / 'out'}"]

    api = ("import numpy as np; from pairint.inference.pipeline import Pipeline; "
           f"p = Pipeline.from_checkpoints({str(f['s1'])!r}); img = np.zeros((120, 160, 3), np.uint8); ")
    return [
        {"id": "evaluate-stage1-given-stage2", "argv": ["evaluate", "stage1", f"checkpoint={f['s2']}", "data=demo"],
             "expect": f"{f['s2']}: a stage2 checkpoint where a stage1"},
        {"id": "evaluate-stage2-given-stage1", "argv": ["evaluate", "stage2", f"checkpoint={f['s1']}", "data=demo"],
             "expect": f"{f['s1']}: a stage1 checkpoint where a stage2"},
        {"id": "infer-stage1-given-stage2", "argv": ck("stage1", f["s2"]), "expect": f"{f['s2']}: a stage2 checkpoint"},
        {"id": "infer-stage2-given-stage1", "argv": ck("stage2", f["s1"]), "expect": f"{f['s1']}: a stage1 checkpoint"},
        {"id": "ckpt-empty", "argv": ck("stage1", f["empty"]), "expect": f"{f['empty']}: the file is empty"},
        {"id": "ckpt-truncated", "argv": ck("stage1", f["truncated"]), "expect": f"{f['truncated']}: not a readable"},
        {"id": "ckpt-text-error-101", "argv": ck("stage1", f["text"]), "expect": f"{f['text']}: not a readable"},
        {"id": "ckpt-json", "argv": ck("stage2", f["json"]), "expect": f"{f['json']}: not a readable"},
        {"id": "ckpt-malicious-pickle", "argv": ck("stage1", f["evil"]), "expect": f"{f['evil']}: refused"},
        {"id": "ckpt-malicious-pickle-force-unsafe-env", "argv": ck("stage1", f["evil"]), "expect": f"{f['evil']}: refused",
             "env": {"TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD": "1"}},
        {"id": "ckpt-safetensors-no-header", "argv": ck("stage1", f["foreign"]),
             "expect": f"{f['foreign']}: not a pairint safetensors"},
        {"id": "ckpt-missing", "argv": ck("stage1", d / "nope.ckpt"), "expect": "nope.ckpt: no such Stage 1 checkpoint"},
        {"id": "ckpt-feature-names-differ", "argv": ck("stage1", f["renamed"]), "expect": f"{f['renamed']}: Stage 1 was trained"},
        {"id": "out-is-a-file", "argv": [*infer, f"stage1={f['s1']}", f"out={f['a_file']}"], "expect": "is an existing file"},
        {"id": "out-under-a-file", "argv": [*infer, f"stage1={f['s1']}", f"out={f['a_file'] / 'x'}"],
             "expect": "cannot create the output folder"},
        {"id": "train-max-epochs-negative", "argv": ["train", "stage1", "trainer.max_epochs=-3"],
             "expect": "trainer.max_epochs=-3 must be"},
        {"id": "threshold-negative", "argv": inf("pipeline.threshold=-1"), "expect": "pipeline.threshold=-1 must be"},
        {"id": "min-group-size-negative", "argv": inf("pipeline.min_group_size=-5"), "expect": "pipeline.min_group_size=-5"},
        {"id": "max-frames-negative", "argv": inf("max_frames=-1"), "expect": "max_frames=-1 must be"},
        {"id": "start-frame-past-end", "argv": inf("start_frame=999"), "expect": "start_frame=999: input="},
        {"id": "fps-negative", "argv": inf("fps=-5"), "expect": "fps=-5 must be"},
        {"id": "tracker-max-tracks-zero", "argv": inf("pipeline.tracker.max_tracks=0"), "expect": "max_tracks=0 must be"},
        {"id": "track-unknown", "argv": inf("track=sometimes"), "expect": "track='sometimes' must be one of"},
        {"id": "invalid-unknown", "argv": inf("pipeline.invalid=maybe"), "expect": "pipeline.invalid='maybe' must be"},
        {"id": "bench-frames-zero", "argv": ["bench", "frames=0", f"out={d / 'bench'}"], "expect": "frames=0 must be"},
        {"id": "boxes-past-video-end", "argv": [*inf(), f"boxes={f['late']}"], "expect": f"boxes={f['late']}: its boxes"},
        {"id": "boxes-1e30", "argv": [*inf(), f"boxes={f['huge']}"], "expect": f"{f['huge']}: frame 1 box 0"},
        {"id": "boxes-far-outside", "argv": [*inf(), f"boxes={f['far']}"], "expect": "not inside"},
        {"id": "boxes-500-untracked", "argv": [*inf(), f"boxes={f['crowd']}"], "expect": "500 persons in one frame"},
        {"id": "boxes-not-utf8", "argv": [*inf(), f"boxes={f['notutf8']}"], "expect": f"{f['notutf8']}"},
        {"id": "api-step-box-1e30", "code": api + "p.step(img, [[10, 10, 1e30, 50]], [1], time=0.0)",
             "expect": "Pipeline.step frame 0 box 0 (id 1)"},
        {"id": "api-step-time-ns", "code": api + "p.step(img, [[10, 10, 20, 50]], [1], time=1.7e18)",
             "expect": "1.7e+18 s is beyond"},
        {"id": "api-step-time-backwards",
             "code": api + "p.step(img, [[10, 10, 20, 50]], [1], time=1.0); p.step(img, [[10, 10, 20, 50]], [1], time=0.5)",
             "expect": "not after the previous frame"},
        {"id": "api-threshold-negative", "code": api.replace("Pipeline.from_checkpoints(", "Pipeline.from_checkpoints(threshold=-1, stage1_path="),
             "expect": "threshold=-1 must be"},
        {"id": "infer-sigterm", "argv": [*infer, f"stage1={f['s1']}", f"out={d / 'sig'}", f"input={f['long']}",
                                       f"boxes={f['long_boxes']}", "video_segment_frames=20"],
             "signal_after_lines": (d / "sig" / "frames.jsonl", 40), "expect": "stopped by SIGTERM"},
    ]


def run_case(case: dict, env: dict, marker: Path) -> dict:
    cmd = [sys.executable, "-m", "pairint.cli", *case["argv"]] if "argv" in case else \
        [sys.executable, "-c", (f"from pairint.data.schema import DataError\ntry:\n    {case['code']}\n"
                               "except ValueError as exc:\n    import sys; print(f'error: {exc}', file=sys.stderr); sys.exit(2)")]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**env, **case.get("env", {})}, cwd=tempfile.mkdtemp(prefix="hostile-"))
    if "signal_after_lines" in case:
        path, n = case["signal_after_lines"]
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            if path.is_file() and path.read_text().count("\n") >= n:
                proc.send_signal(signal.SIGTERM)
                break
            time.sleep(0.05)
    try:
        _, err = proc.communicate(timeout=300)
        hung = False
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        hung = True
    lines = [ln for ln in err.splitlines() if ln.strip() and "Warning" not in ln and not ln.startswith("  ")]
    message = next((ln for ln in lines if "error" in ln.lower() or "stopped" in ln), lines[0] if lines else "")
    traceback = "Traceback (most recent call last)" in err
    rc = proc.returncode
    if "signal_after_lines" in case:
        summary = case["signal_after_lines"][0].parent / "summary.json"
        interrupted = summary.is_file() and json.loads(summary.read_text()).get("interrupted") is True
        ok = rc == 143 and interrupted and not traceback
    else:
        ok = rc not in (0, None) and not traceback and not hung and case["expect"] in err
    ok = ok and not marker.exists()
    return {"id": case["id"], "rc": rc, "traceback": traceback, "hung": hung, "ok": ok,
            "message": message[:300], "seconds": round(time.perf_counter() - t0, 1)}


def main() -> int:
    args = arguments().parse_args()
    with tempfile.TemporaryDirectory(prefix="hostile-cases-") as tmp:
        d = Path(tmp)
        fixtures = build_fixtures(d)
        env = {**os.environ, "PYTHONPATH": str(REPO), "PAIRINT_CONF": str(REPO / "pairint" / "conf")}
        todo = cases(fixtures, d)
        with ThreadPoolExecutor(args.jobs) as pool:
            results = list(pool.map(lambda c: run_case(c, env, fixtures["marker"]), todo))
        code_ran = fixtures["marker"].exists()
    for r in results:
        print(f"{'ok  ' if r['ok'] else 'FAIL'} rc={r['rc']!s:>4} tb={'yes' if r['traceback'] else 'no ':3} "
              f"{r['id']:42s} {r['message'][:150]}")
    counts = {"cases": len(results), "ok": sum(r["ok"] for r in results),
              "tracebacks": sum(r["traceback"] for r in results), "hangs": sum(r["hung"] for r in results),
              "exit_0": sum(r["rc"] == 0 for r in results), "code_executed_from_checkpoint": int(code_ran)}
    print(json.dumps(counts))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"counts": counts, "cases": results}, indent=2) + "\n")
    return 0 if counts["ok"] == counts["cases"] and not code_ran else 1


if __name__ == "__main__":
    sys.exit(main())
