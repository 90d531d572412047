"""Hostile input at run time: checkpoints (pickles that would run code, the wrong stage, truncated, empty, text,
foreign safetensors, renamed features), Pipeline.step fed anything, settings out of range, unusable out=, and
`pairint infer` stopped by SIGTERM or killed. Each case is a message naming the file or key (CheckpointError,
DataError or ValueError; exit code 2 from the CLI), a counted skip, or a valid result: never a traceback, code
run from a checkpoint, or a silent wrong result."""

from __future__ import annotations

import copy
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safetensors.torch import save_file

from pairint.cli import main
from pairint.config import load_config
from pairint.data.schema import DataError
from pairint.inference.infer import infer_command
from pairint.inference.pipeline import Pipeline
from pairint.inference.recording import SEGMENTS_DIR, Interrupted
from pairint.inference.results import FrameResult
from pairint.models.checkpoints import CheckpointError, load_stage1, load_stage2
from pairint.models.temporal_smoothing import StreamingPairSmoother
from pairint.perception.iou_tracker import IouTracker
from tests.clips import write_mot, write_video
from tests.fuzz.checkpoints import write_stage1, write_stage2

pytestmark = pytest.mark.timeout(120)
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("ckpts")
    return {"stage1": write_stage1(d / "s1.ckpt"), "stage2": write_stage2(d / "s2.ckpt"),
            "stage2_geometry": write_stage2(d / "s2g.ckpt", ["features=geometry"])}


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("clip")
    return write_video(d / "clip.mp4", 30), write_mot(d / "clip.txt", 30)


# ------------------------------------------------------------------------------------------ checkpoints
class MakesMarker:
    """Unpickling this calls os.system: a checkpoint that would run code on load."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


@pytest.mark.parametrize("force_unsafe", [False, True])
def test_a_pickle_that_runs_code_is_refused_and_runs_nothing(force_unsafe, clip, tmp_path, monkeypatch):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"in_dim": 7}, "payload": MakesMarker(marker)}, path)
    if force_unsafe:  # torch's switch for "load everything": pairint must not follow it
        monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")
    with pytest.raises(CheckpointError, match=f"checkpoint={path}: refused"):
        load_stage1(path)
    assert main(["infer", f"input={clip[0]}", f"boxes={clip[1]}", f"stage1={path}", "stage2=null"]) == 2
    assert not marker.exists()


def test_the_wrong_stage_is_named(ckpts, capsys):
    with pytest.raises(CheckpointError, match=f"checkpoint={ckpts['stage2']}: a stage2 checkpoint where a stage1"):
        load_stage1(ckpts["stage2"])
    with pytest.raises(CheckpointError, match=f"checkpoint={ckpts['stage1']}: a stage1 checkpoint where a stage2"):
        load_stage2(ckpts["stage1"])
    assert main(["evaluate", "stage1", f"checkpoint={ckpts['stage2']}", "data=demo"]) == 2
    assert main(["evaluate", "stage2", f"checkpoint={ckpts['stage1']}", "data=demo"]) == 2
    err = capsys.readouterr().err
    assert f"{ckpts['stage2']}: a stage2 checkpoint where a stage1 one is needed" in err
    assert f"{ckpts['stage1']}: a stage1 checkpoint where a stage2 one is needed" in err


def broken_checkpoints(good: Path, d: Path) -> dict[str, tuple[Path, str]]:
    data = good.read_bytes()
    cases = {
        "empty": (b"", "the file is empty"),
        "truncated": (data[: len(data) // 2], "not a readable PyTorch checkpoint"),
        "one-byte": (data[:1], "not a readable PyTorch checkpoint"),
        "text": (b"error: 101\n", "not a readable PyTorch checkpoint"),
        "json": (b'{"state_dict": {}}', "not a readable PyTorch checkpoint"),
    }
    out = {}
    for name, (content, reason) in cases.items():
        path = d / f"{name}.ckpt"
        path.write_bytes(content)
        out[name] = (path, reason)
    foreign = d / "foreign.safetensors"  # tensors, but no pairint header
    save_file({"w": torch.zeros(2)}, str(foreign))
    out["safetensors-no-header"] = (foreign, "not a pairint safetensors model")
    junk = d / "junk.safetensors"
    junk.write_bytes(b"\xff" * 64)
    out["safetensors-junk"] = (junk, "not a pairint safetensors model")
    out["missing"] = (d / "no" / "such.ckpt", "no such file")
    out["folder"] = (d, "a folder, not a checkpoint file")
    return out


@pytest.mark.parametrize("case", ["empty", "truncated", "one-byte", "text", "json", "safetensors-no-header",
                                  "safetensors-junk", "missing", "folder"])
def test_a_broken_checkpoint_is_one_sentence_naming_it(case, ckpts, clip, tmp_path, capsys):
    path, reason = broken_checkpoints(ckpts["stage1"], tmp_path)[case]
    for load in (load_stage1, load_stage2):
        with pytest.raises(CheckpointError) as info:
            load(path)
        assert f"checkpoint={path}" in str(info.value) and reason in str(info.value)
    given = [f"input={clip[0]}", f"boxes={clip[1]}", f"out={tmp_path / 'out'}"]
    assert main(["infer", *given, f"stage1={path}", "stage2=null"]) == 2
    assert main(["infer", *given, f"stage1={ckpts['stage1']}", f"stage2={path}"]) == 2
    err = capsys.readouterr().err
    assert err.count(str(path)) == 2 and "Traceback" not in err  # each message names the file
    assert f"stage1={path}: " in err and f"stage2={path}: " in err  # by the key the user typed


def _edited(ckpt: dict, edit) -> dict:
    ckpt = copy.deepcopy(ckpt)
    edit(ckpt)
    return ckpt


# pickle-free checkpoints whose entries were edited by hand or written by something else: each is refused
# naming the file and what is wrong (they gave AttributeErrors, or loaded: a threshold no pair meets, a platt
# map without its numbers read as the identity). Case -> (edit, {suffix: what the message says})
EDITED = {
    "extras-not-a-mapping": (lambda c: c.__setitem__("pairint", "x"),
                             {".ckpt": "its 'pairint' entry is a str, not a mapping",
                              ".safetensors": "its 'pairint' entry is a str, not a mapping"}),
    "hparams-a-list": (lambda c: c.__setitem__("hyper_parameters", [1, 2]),
                       {".ckpt": "its 'hyper_parameters' entry is a list, not a mapping",
                        ".safetensors": "its 'pairint' header has no hyper_parameters"}),
    "state-a-list": (lambda c: c.__setitem__("state_dict", [1]), {".ckpt": "'state_dict' entry is a list"}),
    "state-not-tensors": (lambda c: c["state_dict"].__setitem__("extra", [1.0]),
                          {".ckpt": "state_dict entries that are not tensors: ['extra']"}),
    "format-a-word": (lambda c: c["pairint"].__setitem__("format", "v2"),
                      dict.fromkeys((".ckpt", ".safetensors"), "its format 'v2' is not a version number")),
    "threshold-2": (lambda c: c["pairint"].__setitem__("threshold", 2.0),
                    dict.fromkeys((".ckpt", ".safetensors"), "threshold=2.0: must be a probability in [0, 1]")),
    "platt-without-numbers": (lambda c: c["pairint"].__setitem__("calibration", {"method": "platt"}),
                              dict.fromkeys((".ckpt", ".safetensors"), "calibration.method=platt without its a and b")),
}


@pytest.mark.parametrize(("case", "suffix"), [(c, s) for c, (_, said) in sorted(EDITED.items()) for s in said])
def test_a_checkpoint_with_edited_entries_is_refused_naming_them(case, suffix, ckpts, tmp_path):
    from pairint.models.checkpoints import write_safetensors

    edit, said = EDITED[case]
    ckpt = _edited(torch.load(ckpts["stage1"], map_location="cpu", weights_only=True), edit)
    path = tmp_path / f"edited{suffix}"
    torch.save(ckpt, path) if suffix == ".ckpt" else write_safetensors(ckpt, path)
    with pytest.raises(CheckpointError, match=f"checkpoint={re.escape(str(path))}: .*{re.escape(said[suffix])}"):
        load_stage1(path)


def cli_without_torch(args: list[str]) -> tuple[list[str], str]:
    """``main(args)`` in a fresh interpreter: (its exit code and whether torch got imported, its stderr)."""
    code = f"import sys; from pairint.cli import main; rc = main({args!r}); print(rc, 'torch' in sys.modules)"
    env = {**os.environ, "PYTHONPATH": str(REPO), "CI": "true"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60,
                          check=False)
    return done.stdout.split(), done.stderr.strip()


def test_infer_checks_every_named_file_before_any_heavy_import(clip, tmp_path):
    # each answer comes before torch is imported: that is what makes it take well under a second (speed
    # itself is not asserted in a unit test); a text file as checkpoint is named before the missing boxes
    readme = REPO / "README.md"
    cases = [([f"stage1={readme}"], f"stage1={readme}: not a readable PyTorch checkpoint (it starts with b'# pairint"),
             (["stage1=pretrained"], "no boxes: give boxes=FILE (CVML .xml / MOT .txt) or detector=hog|yolo"),
             ([f"boxes={clip[1]}", f"input={readme}"], f"input={readme}: OpenCV cannot open this video"),
             ([f"boxes={tmp_path / 'none.txt'}"], f"boxes={tmp_path / 'none.txt'}: no such box file")]
    for extra, message in cases:
        (rc, torch_loaded), err = cli_without_torch(["infer", f"input={clip[0]}", *extra, f"out={tmp_path / 'o'}"])
        assert (rc, torch_loaded) == ("2", "False"), err
        assert err.startswith(f"pairint infer: error: {message}") and len(err.splitlines()) == 1, err


def test_renamed_features_in_a_checkpoint_are_named(tmp_path):
    good = write_stage1(tmp_path / "good.ckpt")
    names = load_stage1(good).hparams.feature_names
    swapped = [names[1], names[0], *names[2:]]
    renamed = ["old_feature", *names[1:]]
    for label, feature_names, detail in (("swapped", swapped, "the same names in another order"),
                                         ("renamed", renamed, "missing here ['old_feature']")):
        path = write_stage1(tmp_path / f"{label}.ckpt", feature_names=feature_names)
        with pytest.raises(CheckpointError) as info:
            Pipeline.from_checkpoints(path)
        message = str(info.value)
        assert f"checkpoint={path}" in message and detail in message, message


# ------------------------------------------------------------------------------------------ Pipeline.step
IMG = np.zeros((120, 160, 3), np.uint8)
TWO = [[10, 10, 20, 50], [40, 10, 20, 50]]


def test_step_refuses_boxes_the_readers_refuse(ckpts):
    pipe = Pipeline.from_checkpoints(ckpts["stage1"], ckpts["stage2_geometry"])
    for t in (0.0, 0.1, 0.2):
        pipe.step(IMG, TWO, [1, 2], time=t)
    for boxes, reason in (([[10, 10, 1e30, 50]], "not inside the 160x120 frame grown by pipeline.box_margin=1"),
                          ([[-5000, 10, 20, 50]], "not inside"), ([[10, 10, -20, 50]], "zero or negative size"),
                          ([[10, np.nan, 20, 50]], "non-finite")):
        with pytest.raises(DataError, match=reason):
            pipe.step(IMG, boxes, [1], time=0.3)
    # the refused frames left no trace: the next good frame scores as if they never came
    after = pipe.step(IMG, TWO, [1, 2], time=0.3).pairs[0].probability
    fresh = Pipeline.from_checkpoints(ckpts["stage1"], ckpts["stage2_geometry"])
    expected = [fresh.step(IMG, TWO, [1, 2], time=t) for t in (0.0, 0.1, 0.2, 0.3)][-1].pairs[0].probability
    assert after == pytest.approx(expected)


def test_step_skip_policy_counts_what_it_leaves_out(ckpts, caplog):
    pipe = Pipeline.from_checkpoints(ckpts["stage1"], invalid="skip")
    res = pipe.step(IMG, [*TWO, [40, 10, 1e30, 50], [50, 10, 20, 50]], [1, 2, 3, 2], time=0.0)
    assert res.track_ids.tolist() == [1, 2] and len(res.pairs) == 1
    assert pipe.skipped_counts == {"persons with a box far outside the frame": 1,
                                   "persons whose track id repeats in the frame": 1}
    res = pipe.step(IMG, TWO, [1, 2], time=1.7e18)  # nanoseconds: the frame is dropped, counted
    assert res.pairs == [] and pipe.skipped_counts["frames with a bad size or time"] == 1
    assert "frame time 1.7e+18 s is beyond" in caplog.text


def test_a_clock_that_jumps_back_restarts_the_stream_under_skip(ckpts, caplog):
    # a replayed log or a clock reset: small steps back are skipped frames, a jump of restart_after_s or more
    # starts afresh instead of blanking every later frame
    pipe = Pipeline.from_checkpoints(ckpts["stage1"], invalid="skip", threshold=0.0)
    for t in (100.0, 100.1, 100.2):
        assert pipe.step(IMG, TWO, [1, 2], time=t).pairs
    assert pipe.step(IMG, TWO, [1, 2], time=100.15).pairs == []  # jitter: this frame is dropped
    restarted = [pipe.step(IMG, TWO, [1, 2], time=t) for t in (0.0, 0.1)]
    assert all(r.pairs for r in restarted) and "a new sequence" in caplog.text
    assert pipe.skipped_counts["restarts after the time jumped back"] == 1
    fresh = Pipeline.from_checkpoints(ckpts["stage1"], threshold=0.0)
    expected = [fresh.step(IMG, TWO, [1, 2], time=t) for t in (0.0, 0.1)][-1].pairs[0].probability
    assert restarted[-1].pairs[0].probability == pytest.approx(expected)  # nothing of the old run carried over
    never = Pipeline.from_checkpoints(ckpts["stage1"], invalid="skip", threshold=0.0, restart_after_s=None)
    for t in (100.0, 100.1):
        never.step(IMG, TWO, [1, 2], time=t)
    assert never.step(IMG, TWO, [1, 2], time=0.0).pairs == []


def test_nanosecond_timestamps_are_named_not_an_index_error(ckpts):
    pipe = Pipeline.from_checkpoints(ckpts["stage1"], smoothing_s=0.5)
    with pytest.raises(DataError, match="1.7e\\+18 s is beyond .* nanoseconds"):
        pipe.step(IMG, TWO, [1, 2], time=1.7e18)
    # the smoother itself keeps the newest value even where time - window rounds to time
    smoother = StreamingPairSmoother(0.5)
    for k in range(3):
        assert smoother.update(1.7e18 + k, [1], [2], [0.25 * (k + 1)]).tolist() == [0.25 * (k + 1)]


def test_settings_out_of_range_name_the_key(ckpts):
    for key, value, reason in (("threshold", -1, "threshold=-1 must be a number in [0, 1]"),
                               ("min_group_size", -5, "min_group_size=-5 must be an integer >= 2"),
                               ("smoothing_s", -1.0, "smoothing_s=-1.0 must be"),
                               ("invalid", "maybe", "invalid='maybe' must be one of"),
                               ("tracker", {"max_tracks": 0}, "tracker.max_tracks=0 must be an integer >= 1")):
        with pytest.raises(ValueError, match=reason.replace("[", "\\[").replace("]", "\\]")):
            Pipeline.from_checkpoints(ckpts["stage1"], **{key: value})


def test_the_tracker_never_cuts_detections_silently():
    tracker = {"min_iou": 0.2, "confirm_hits": 1, "max_coast_s": 0.2, "velocity_smoothing_s": 0.15, "max_tracks": 256}
    boxes = np.array([[i % 30 * 20.0, i // 30 * 40.0, 10, 30] for i in range(500)])
    with pytest.raises(DataError, match="500 detections in one frame but tracker.max_tracks=256"):
        IouTracker(**tracker).update(boxes, 0.0)

    class Count:
        def __init__(self):
            self.n = 0

        def add(self, reason, record):
            self.n += 1

    counted = Count()
    tr = IouTracker(**tracker, invalid="skip", skips=counted)
    ids, rows = tr.update(boxes, 0.0)
    assert len(ids) == 256 and rows.max() < 256 and counted.n == 244 and tr.dropped == 244


@st.composite
def frames(draw):
    """1-3 frames, each either valid (2-5 boxes inside the image, unique ids or none, time going on: these reach
    the pairs and groups) or of hostile boxes, ids and times."""
    special = st.sampled_from([np.nan, np.inf, -np.inf, 1e30, -1e30, 0.0, -5.0, 1e-300, 5e3])
    number = st.one_of(st.floats(-300, 300), special)
    out, now = [], 0.0
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.integers(0, 4)) < 3:
            n = draw(st.integers(2, 5))
            boxes = np.array([[draw(st.floats(0, 250)), draw(st.floats(0, 150)), draw(st.floats(10, 60)),
                               draw(st.floats(20, 80))] for _ in range(n)])
            ids = draw(st.none() | st.permutations(range(1, 7)).map(lambda order, n=n: order[:n]))
            now += draw(st.floats(0.05, 0.5))
            out.append((boxes, ids, now))
            continue
        n = draw(st.sampled_from([0, 1, 2, 3, 5, 300]))
        if n == 300:  # a crowd beyond tracker.max_tracks (256): an error, or a counted skip
            boxes = np.tile([[10.0, 10.0, 20.0, 40.0]], (n, 1)) + np.arange(n)[:, None] * 0.1
        else:
            boxes = np.array([[draw(number) for _ in range(4)] for _ in range(n)]).reshape(n, 4)
        ids = draw(st.one_of(st.none(), st.lists(st.integers(-3, 6), min_size=n, max_size=n)))
        if ids is None and n == 300 and draw(st.booleans()):
            ids = list(range(n))
        t = draw(st.one_of(st.none(), st.floats(-1, 5), st.sampled_from([1.7e18, np.nan, -np.inf, 1e10])))
        out.append((boxes, ids, t))
    return out


@pytest.fixture(scope="module")
def fuzz_pipelines(ckpts):
    return {policy: Pipeline.from_checkpoints(ckpts["stage1"], ckpts["stage2_geometry"], invalid=policy, fps=10.0)
            for policy in ("error", "skip")}


@given(seq=frames(), policy=st.sampled_from(["error", "skip"]))
def test_step_on_anything_is_a_valid_result_or_a_clear_error(seq, policy, fuzz_pipelines):
    pipe = fuzz_pipelines[policy]
    pipe.reset()
    for boxes, ids, t in seq:
        try:
            res = pipe.step(IMG, boxes, ids, time=t)
        except ValueError as exc:  # DataError is one
            assert str(exc) and ("Pipeline.step frame" in str(exc) or "tracker.max_tracks" in str(exc)), str(exc)
            continue
        assert isinstance(res, FrameResult) and math.isfinite(res.time)
        assert len(set(res.track_ids.tolist())) == len(res.track_ids) == len(res.boxes)
        if len(res.boxes):
            x, y, w, h = res.boxes.T
            assert np.isfinite(res.boxes).all() and (w > 0).all() and (h > 0).all()
            assert (x >= -160).all() and (x + w <= 320).all() and (y >= -120).all() and (y + h <= 240).all()
        assert all(0.0 <= p.probability <= 1.0 for p in res.pairs)
        n = len(res.track_ids)
        assert len(res.pairs) == n * (n - 1) // 2
        assert all(len(g.members) >= 2 for g in res.groups)


def test_the_frame_strategy_reaches_scored_pairs_under_both_policies(fuzz_pipelines):
    # were every drawn frame refused or empty, the test above would check error messages alone
    from hypothesis import find, settings

    def scores_pairs(seq, policy) -> bool:
        pipe = fuzz_pipelines[policy]
        pipe.reset()
        scored = False
        for boxes, ids, t in seq:
            try:
                scored |= len(pipe.step(IMG, boxes, ids, time=t).pairs) > 0
            except ValueError:
                continue
        return scored

    for policy in ("error", "skip"):
        find(frames(), lambda seq, policy=policy: scores_pairs(seq, policy),
             settings=settings(max_examples=200, database=None, deadline=None))


# --------------------------------------------------------------------------------------- pairint infer
def infer_args(ckpts, video: Path, boxes: Path, out: Path, *extra) -> list[str]:
    return ["infer", f"input={video}", f"boxes={boxes}", f"stage1={ckpts['stage1']}", "stage2=null", f"out={out}",
            "progress=false", *extra]


@pytest.mark.parametrize("override, reason", [
    ("max_frames=-1", "conf/infer.yaml and the command line): max_frames=-1 must be an integer >= 1"),
    ("start_frame=30", "start_frame=30: input="),
    ("pipeline.threshold=-1", "conf/infer.yaml and the command line): pipeline.threshold=-1 must be a number in [0, 1]"),
    ("pipeline.min_group_size=-5", "pipeline.min_group_size=-5 must be an integer >= 2"),
    ("pipeline.tracker.max_tracks=0", "pipeline.tracker.max_tracks=0 must be"),
    ("threads.torch=-2", "threads.torch=-2 must be"),
    ("track=sometimes", "track='sometimes' must be one of ['auto', 'always']"),
])
def test_infer_settings_out_of_range(override, reason, ckpts, clip, tmp_path, capsys):
    assert main(infer_args(ckpts, *clip, tmp_path / "out", override)) == 2
    err = capsys.readouterr().err
    assert reason in err and "Traceback" not in err, err


def test_infer_boxes_only_past_the_video_end(ckpts, clip, tmp_path, capsys):
    late = write_mot(tmp_path / "late.txt", 10, first_frame=100)
    assert main(infer_args(ckpts, clip[0], late, tmp_path / "out")) == 2
    assert f"boxes={late}: its boxes are on frames 99..108 (0-based) but the frames processed are 0..29" \
        in capsys.readouterr().err


def test_infer_boxes_past_max_frames_of_a_frames_folder_with_gaps(ckpts, tmp_path, capsys):
    # every tenth frame of 0..990 as images: the first 5 images are positions 0..40, the boxes start at 99
    folder = tmp_path / "frames"
    folder.mkdir()
    for number in range(0, 1000, 10):
        cv2.imwrite(str(folder / f"{number:06d}.jpg"), np.zeros((48, 64, 3), np.uint8))
    late = write_mot(tmp_path / "late.txt", 10, first_frame=100)
    assert main(infer_args(ckpts, folder, late, tmp_path / "out", "max_frames=5", "fps=10")) == 2
    assert f"boxes={late}: its boxes are on frames 99..108 (0-based) but the frames processed are 0..40" \
        in capsys.readouterr().err


def test_infer_out_is_a_file_or_under_one(ckpts, clip, tmp_path, capsys):
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    assert main(infer_args(ckpts, *clip, a_file)) == 2
    assert main(infer_args(ckpts, *clip, a_file / "out")) == 2
    err = capsys.readouterr().err
    assert f"out={a_file}: is an existing file" in err and "Traceback" not in err
    assert f"out={a_file / 'out'}: cannot create the output folder ({a_file} is a file)" in err  # said before any work
    assert a_file.read_text() == "x"


def test_infer_out_read_only(ckpts, clip, tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as root: a read-only folder is writable")
        assert main(infer_args(ckpts, *clip, locked / "out")) == 2
        assert main(infer_args(ckpts, *clip, locked)) == 2
    finally:
        locked.chmod(0o700)
    err = capsys.readouterr().err
    assert f"out={locked / 'out'}: cannot create the output folder" in err
    assert f"out={locked}: the output folder is not writable" in err


def test_trainer_epochs_out_of_range_are_named(capsys):
    assert main(["train", "stage1", "trainer.max_epochs=-3"]) == 2
    assert "conf/stage1.yaml: trainer.max_epochs=-3 must be an integer >= 1" in capsys.readouterr().err


def test_infer_writes_one_video_from_its_segments(ckpts, clip, tmp_path):
    cfg = load_config("infer", infer_args(ckpts, *clip, tmp_path / "out", "video_segment_frames=7")[1:])
    summary = infer_command(cfg)
    cap = cv2.VideoCapture(str(tmp_path / "out" / "annotated.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == summary["frames"] == 30 and summary["interrupted"] is False
    assert not (tmp_path / "out" / SEGMENTS_DIR).exists()


def _run_until(ckpts, tmp_path, n_lines: int, sig: int) -> tuple[subprocess.Popen, Path, str]:
    video = write_video(tmp_path / "long.mp4", 3000)
    boxes = write_mot(tmp_path / "long.txt", 3000)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "pairint.cli",
                             *infer_args(ckpts, video, boxes, out, "video_segment_frames=20")],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env, text=True)
    jsonl = out / "frames.jsonl"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        if jsonl.is_file() and jsonl.read_text().count("\n") >= n_lines:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before the signal: make the clip longer"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc, out, err


@pytest.mark.slow
def test_sigterm_stops_infer_with_its_summary_and_video(ckpts, tmp_path):
    proc, out, err = _run_until(ckpts, tmp_path, 50, signal.SIGTERM)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "stopped by SIGTERM" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["signal"] == "SIGTERM"
    assert 50 <= summary["frames"] < 3000
    assert (out / "frames.jsonl").read_text().count("\n") == summary["frames"]
    cap = cv2.VideoCapture(str(out / "annotated.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == summary["frames"]


@pytest.mark.slow
def test_after_sigkill_the_closed_segments_play(ckpts, tmp_path):
    proc, out, _ = _run_until(ckpts, tmp_path, 65, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    segments = sorted((out / SEGMENTS_DIR).glob("annotated-*.mp4"))
    assert len(segments) >= 3  # 65 frames written in segments of 20: three closed, one open
    for seg in segments[:-1]:  # the last one was open when the process died
        cap = cv2.VideoCapture(str(seg))
        n = 0
        while cap.read()[0]:
            n += 1
        assert n == 20, seg
    lines = (out / "frames.jsonl").read_text().splitlines()
    assert all(json.loads(line)["frame"] >= 0 for line in lines)  # every line complete
    assert json.loads((out / "summary.json").read_text())["running"] is True  # no finished run's summary


def test_interrupted_is_a_clean_exit_code():
    exc = Interrupted(signal.SIGTERM)
    assert isinstance(exc, SystemExit) and exc.code == 143
