""":func:`infer_command` (``pairint infer``) runs the pipeline over a video file or a folder of frames, with
person boxes from a CVML / MOT file or from a detector plus :class:`pairint.perception.iou_tracker.IouTracker`, and writes an
annotated video, one JSON line per frame and a summary; for recorded video, optionally the same decided again
over centred windows (:mod:`pairint.inference.offline`).
"""

from __future__ import annotations

import json
import logging
import math
import time as _time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import torch
from omegaconf import DictConfig

from pairint.data.schema import DataError, read_ego_poses
from pairint.inference.offline import OfflineRecorder, OfflineSettings
from pairint.inference.pipeline import Pipeline, pipeline_config
from pairint.inference.settings import check_infer_settings
from pairint.inference.recording import Interrupted, SegmentedVideoWriter, StopSignals
from pairint.inference.results import FrameResult
from pairint.inference.sources import input_frames, read_box_file
from pairint.inference.viz import FrameDrawer
from pairint.io import atomic_write, atomic_write_json, output_dir
from pairint.models.checkpoints import load_stage1, load_stage2
from pairint.perception.detectors import build_detector
from pairint.progress import Progress

log = logging.getLogger(__name__)
# the JSON Schema of one frames.jsonl line, shipped with the package
FRAMES_SCHEMA = Path(__file__).with_name("frames.schema.json")

def set_threads(cfg) -> tuple[int, int]:
    """Pin torch and OpenCV threads to the configured counts; returns the previous ones."""
    before = (torch.get_num_threads(), cv2.getNumThreads())
    if cfg.get("torch"):
        torch.set_num_threads(int(cfg.torch))
    if cfg.get("cv2") is not None:
        cv2.setNumThreads(int(cfg.cv2))
    return before


def infer_command(cfg: DictConfig) -> dict:
    """``pairint infer``: run the pipeline over ``input`` and write ``out/`` (annotated video, frames.jsonl,
    summary.json; with ``offline.enabled`` also frames.offline.jsonl and its video). Returns the summary."""
    check_infer_settings(cfg)
    if not cfg.get("input"):
        raise ValueError("pairint infer needs input=VIDEO_FILE_OR_FRAMES_DIR")
    out = output_dir(cfg.out, "out")
    # an earlier run's outputs this run does not write are kept (nothing written is deleted), but named
    not_written = ([] if cfg.write_video else ["annotated.mp4", "contact_sheet.png"]) + \
        ([] if cfg.offline.enabled else ["frames.offline.jsonl"]) + \
        ([] if cfg.offline.enabled and cfg.write_video else ["annotated.offline.mp4"])
    stale = [name for name in not_written if (out / name).exists()]
    if stale:
        log.warning("out=%s: %s from an earlier run stay beside this run's frames.jsonl (this run's settings "
                    "write none of them)", out, ", ".join(stale))
    before = set_threads(cfg.threads)
    try:
        frames, info = input_frames(Path(cfg.input), int(cfg.start_frame))
        detector = None
        box_frames = None
        data_fps = None
        tracked = False  # a detector's boxes have no ids
        if cfg.get("detector"):
            if cfg.get("boxes"):
                log.warning("detector=%s given: boxes=%s is ignored", cfg.detector.name, cfg.boxes)
            detector = build_detector(cfg.detector)
            source = f"detector:{cfg.detector.name}"
        elif cfg.get("boxes"):
            box_frames, data_fps, tracked = read_box_file(Path(cfg.boxes), cfg, info)
            source = f"file:{cfg.boxes}"
        else:
            raise ValueError("pairint infer needs boxes=FILE (CVML .xml / MOT .txt) or detector=hog|yolo")
        invalid = str(cfg.pipeline.get("invalid", "error"))  # the input files' bad records, as step()'s
        poses = read_ego_poses(Path(cfg.odometry), invalid) if cfg.get("odometry") else None
        fps = float(cfg.fps or data_fps or info["fps"] or 0)
        if not fps > 0:
            raise ValueError(f"input={cfg.input}: cannot tell the frame rate; set fps=...")
        # every time, speed and window follows from it: said, and kept in summary.json
        fps_source = "fps=" if cfg.fps else ("the box file's data config" if data_fps else "the video header")
        log.info("pairint infer: %g fps, from %s", fps, fps_source)
        pcfg = pipeline_config(cfg)
        pcfg.fps = fps
        stage1 = load_stage1(cfg.stage1, key="stage1")
        stage2 = load_stage2(cfg.stage2, key="stage2") if cfg.get("stage2") else None
        recorder = None
        if cfg.offline.enabled:  # recorded video: decided again over centred windows once every frame is in
            recorder = OfflineRecorder(OfflineSettings.from_models(
                stage1, stage2, cfg.offline.window_s, cfg.offline.threshold, cfg.offline.type_window_s,
                int(pcfg.min_group_size), float(pcfg.group_memory_s), source=f"stage1={cfg.stage1}"))
            pcfg.type_every_pair = True  # a pair the centred window groups needs its type on frames it was apart
        pipeline = Pipeline(stage1, stage2, pcfg)
        # boxes without track ids (a detector's, or a MOT file of untracked detections) go through the tracker
        retrack = str(cfg.track) == "always" or not tracked
        if str(cfg.track) not in ("auto", "always"):
            raise ValueError(f"track={cfg.track!r}: expected auto (track detections only) or always")

        span = info["n_frames"] - int(cfg.start_frame)  # positions from start_frame on
        if info["n_frames"] > 0 and span <= 0:
            raise ValueError(f"start_frame={int(cfg.start_frame)}: input={cfg.input} has {info['n_frames']} frames "
                             f"(positions 0..{info['n_frames'] - 1})")
        # the positions it will give: a frames folder's may miss some, a video gives every one (None)
        given = None if info["positions"] is None else [p for p in info["positions"] if p >= int(cfg.start_frame)]
        total = span if given is None else len(given)
        if cfg.get("max_frames"):
            total = min(total, int(cfg.max_frames)) if total > 0 else int(cfg.max_frames)
        if box_frames is not None and info["n_frames"] > 0:
            first = int(cfg.start_frame)
            last = first + total - 1 if given is None else given[:total][-1]
            if not any(first <= pos <= last for pos in box_frames):
                raise DataError(f"boxes={cfg.boxes}: its boxes are on frames {min(box_frames)}..{max(box_frames)} "
                                f"(0-based) but the frames processed are {first}..{last} of input={cfg.input}")
        if poses is not None and total > 0:  # a missing pose is said before the first frame, not at it
            # a video's last: its header may count one frame more than it holds (then checked when reached)
            planned = (given[:total] if given is not None else
                       range(int(cfg.start_frame), int(cfg.start_frame) + total - 1) if info["n_frames"] > 0 else [])
            missing = [pos for pos in planned if str(pos) not in poses]
            if missing:
                raise DataError(f"odometry={cfg.odometry}: no pose for frame {missing[0]} (0-based position in "
                                f"input={cfg.input}; {len(missing)} of the {len(planned)} frames to process have none)")
        # a frames folder holding every k-th image plays its video at fps / k, so that it lasts as the scene did
        steps = np.diff(given[:total]) if given is not None and total > 1 else np.ones(1)
        video_fps = fps / max(float(np.median(steps)), 1.0)
        drawer = FrameDrawer(cfg.viz, panoramic=bool(pipeline.cfg.panoramic))
        sheet = ContactSheet(int(cfg.viz.get("contact_sheet", 0) or 0))
        writer = None
        video_path = None  # what the run leaves: annotated.mp4, or its segments folder when a signal cut the join
        type_counts: Counter[str] = Counter()
        groups_seen: set[str] = set()
        persons_seen: set[int] = set()
        stage_ms = StageTimes()
        n = 0
        t0 = _time.perf_counter()
        jsonl = out / "frames.jsonl"
        # replaced when the run ends (or fails): a run killed outright (out of memory, kill -9) leaves this, not
        # an earlier run's summary beside its own frames.jsonl
        atomic_write_json(out / "summary.json", {"running": True, "input": str(cfg.input), "boxes": source,
                                                 "outputs": {"frames": str(jsonl)}})

        # a bar on a terminal, a line every 5 s in CI or a log (pairint.progress), not a bar redrawn per frame
        bar = Progress("pairint infer", total=max(total, 0) or None, unit="frame", enabled=bool(cfg.progress))
        try:  # any failure from here on replaces the "running" marker with the failed summary
            with open(jsonl, "w", encoding="utf-8") as fh, StopSignals() as stop, bar:
                try:
                    for pos, image in frames:
                        if stop.stopped or (cfg.get("max_frames") and n >= int(cfg.max_frames)):
                            break
                        t_det = _time.perf_counter()
                        if detector is not None:
                            boxes, _ = detector.detect(image)
                            ids = None
                        else:
                            ids, boxes = box_frames.get(pos, (np.zeros(0, np.int64), np.zeros((0, 4))))
                            ids = None if retrack else ids
                        det_ms = (_time.perf_counter() - t_det) * 1e3
                        pose = None
                        if poses is not None:
                            pose = poses.get(str(pos))  # None where the file's pose was unusable (invalid=skip)
                            if str(pos) not in poses:
                                raise DataError(f"odometry={cfg.odometry}: no pose for frame {pos} (0-based position in "
                                                f"input={cfg.input})")
                        result = pipeline.step(image, boxes, ids, time=pos / fps, ego_pose=pose)
                        result.index = pos  # the frame's position in the input (0-based), not the step count
                        if detector is not None:
                            result.timings["detection"] = det_ms
                        record = result.to_record()
                        fh.write(json.dumps(record) + "\n")
                        if recorder is not None:
                            recorder.add(result)
                        stage_ms.add(result.timings)  # a stage not run on a frame counts 0 ms there
                        persons_seen.update(int(t) for t in result.track_ids)
                        for g in result.groups:
                            groups_seen.add(g.group_id)
                            type_counts[g.type or "untyped"] += 1
                        if cfg.write_video:
                            canvas = drawer.draw(image, result)
                            if writer is None:
                                writer = SegmentedVideoWriter(out / "annotated.mp4", video_fps,
                                                              int(cfg.video_segment_frames))
                            writer.write(canvas)
                            sheet.add(pos, canvas)
                        n += 1
                        fh.flush()  # a killed run leaves its frames.jsonl lines complete
                        bar.update(1)
                except Interrupted as exc:  # a second signal during a frame: stop now, still write the outputs
                    stop.signum = exc.signum
                finally:
                    if hasattr(frames, "close"):
                        frames.close()  # releases the video capture
                    if writer is not None:
                        try:
                            video_path = writer.close()
                        except Interrupted as exc:  # a second signal while the segments are joined: each stays
                            stop.signum = exc.signum  # playable in its folder, and the summary is still written
                            video_path = writer.dir
            elapsed = _time.perf_counter() - t0
            if n == 0 and not stop.stopped:
                raise DataError(f"input={cfg.input}: no frame could be read from position {int(cfg.start_frame)}")
            sheet_path = sheet.write(out / "contact_sheet.png")
            offline = None
            if recorder is not None:
                with stop:  # signals stop between frames here too; summary.json is still written
                    try:
                        offline = write_offline(recorder, jsonl, out / "frames.offline.jsonl", stopped=stop.stopped)
                        if cfg.write_video and n and not stop.stopped:
                            # a second pass over the input: the video of the decisions made with future frames
                            video = write_offline_video(cfg, Path(offline["frames"]), out / "annotated.offline.mp4",
                                                        video_fps, n, stop)
                            offline["video"] = str(video) if video else None
                    except Interrupted as exc:  # a second signal: the offline outputs so far are kept
                        stop.signum = exc.signum
                offline_video = out / "annotated.offline.mp4"
                if cfg.write_video and not (offline or {}).get("video") and offline_video.exists():
                    log.warning("out=%s: annotated.offline.mp4 is an earlier run's (this run stopped before it wrote "
                                "its own)", out)
            summary = {
                "input": str(cfg.input), "boxes": source, "frames": n, "fps_video": fps, "fps_source": fps_source,
                "annotated_video_fps": video_fps if cfg.write_video else None,  # fps_video / a frames folder's step
                "persons": len(persons_seen), "groups_seen": len(groups_seen),
                "group_type_counts": dict(sorted(type_counts.items())),  # group-frames per type
                # end to end: reading, detection, the pipeline, drawing and writing the video
                "fps_measured": n / elapsed if elapsed > 0 else None,
                "ms_per_frame_wall": elapsed * 1e3 / n if n else None,
                # per stage over the same frames (a stage not run on a frame counts 0 ms there), so the medians
                # and means of the stages and of "total" (Pipeline.step) can be compared
                "stage_ms": stage_ms.summary(),
                # the flow the Stage 2 model read; none where it reads no pixels (its motion from the box tracks)
                "stage1_threshold": pipeline.threshold, "flow": pipeline.flow_config if pipeline.reads_pixels else None,
                "stage1": str(cfg.stage1), "stage2": str(cfg.stage2) if cfg.stage2 else None,
                "outputs": {"frames": str(jsonl), "video": str(video_path) if video_path else None,
                            "contact_sheet": str(sheet_path) if sheet_path else None,
                            "frames_schema": str(FRAMES_SCHEMA)},
                "offline": offline,  # frames.offline.jsonl's settings and counts (offline.enabled), else null
                "interrupted": stop.stopped, "signal": stop.name,
                "skipped": pipeline.skipped_counts,  # boxes / frames left out under pipeline.invalid=skip, by reason
            }
            atomic_write_json(out / "summary.json", summary)
        except Exception as exc:  # this run's frames.jsonl replaced an earlier one's: so does its summary
            atomic_write_json(out / "summary.json", {"failed": str(exc), "input": str(cfg.input), "boxes": source,
                                                     "frames": n, "outputs": {"frames": str(jsonl)}})
            raise
        if stop.stopped:
            log.warning("pairint infer: stopped by %s after %d frames; the outputs so far are in %s", stop.name, n, out)
            raise Interrupted(stop.signum)
        return summary
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])



def write_offline(recorder: OfflineRecorder, causal: Path, path: Path, stopped: bool = False) -> dict:
    """Write ``path`` (frames.offline.jsonl) from the causal ``frames.jsonl`` and the recorded probabilities, in
    one atomic write; returns its settings and group counts for summary.json. ``stopped``: the run was
    interrupted, and a signal between writing a frame's line and recording it may leave one more on either
    side: both are cut to the frames they share."""
    groups_seen: set[str] = set()
    type_counts: Counter[str] = Counter()
    limit = None
    if stopped:
        with open(causal, encoding="utf-8") as src:
            limit = min(sum(1 for _ in src), len(recorder))
        recorder.keep_first(limit)

    def write(tmp: Path) -> None:
        with open(causal, encoding="utf-8") as src, open(tmp, "w", encoding="utf-8") as dst:
            lines = (json.loads(line) for k, line in enumerate(src) if limit is None or k < limit)
            for record in recorder.records(lines):
                dst.write(json.dumps(record) + "\n")
                for g in record["groups"]:
                    groups_seen.add(g["group_id"])
                    type_counts[g["type"] or "untyped"] += 1

    atomic_write(path, write)
    s = recorder.settings
    return {"frames": str(path), "video": None, "window_s": s.window_s, "threshold": s.threshold,
            "type_window_s": s.type_window_s, "groups_seen": len(groups_seen),
            "group_type_counts": dict(sorted(type_counts.items()))}


def write_offline_video(cfg: DictConfig, records: Path, path: Path, fps: float, total: int, stop: StopSignals) -> Path | None:
    """Draw frames.offline.jsonl's decisions on the input's frames again into ``path``; stops between frames
    when ``stop`` is signalled (the frames so far are kept and joined). Returns the video, None when no frame
    was drawn."""
    frames, _ = input_frames(Path(cfg.input), int(cfg.start_frame))
    # its own type hold: the offline types are not the stream's
    drawer = FrameDrawer(cfg.viz, panoramic=bool(cfg.pipeline.get("panoramic")))
    writer = None
    bar = Progress("pairint infer (offline video)", total=total, unit="frame", enabled=bool(cfg.progress))
    try:
        with open(records, encoding="utf-8") as fh, bar:
            record = _next_record(fh)
            for pos, image in frames:
                if record is None or stop.stopped:
                    break
                if pos != record["frame"]:  # not processed in the first pass (before its first frame)
                    continue
                if writer is None:
                    writer = SegmentedVideoWriter(path, fps, int(cfg.video_segment_frames))
                writer.write(drawer.draw(image, FrameResult.from_record(record)))
                bar.update(1)
                record = _next_record(fh)
            if record is not None and not stop.stopped:
                log.warning("%s: the input ended before frame %d of %s: the offline video stops there", path,
                            record["frame"], records.name)
    finally:
        if hasattr(frames, "close"):
            frames.close()
        video = writer.close() if writer is not None else None  # joined, also when stopped
    return video


def _next_record(fh) -> dict | None:
    line = fh.readline()
    return json.loads(line) if line else None


class StageTimes:
    """Each stage's milliseconds over every frame (0 where it did not run), in memory that does not grow with
    the run: the exact sum and count, and for the median a log-spaced histogram whose bins are 0.05 % wide (a
    day of 25 fps video kept as lists took about 0.4 GB)."""

    LO_MS, RATIO = 1e-4, 1.0005

    def __init__(self) -> None:
        self.frames = 0
        self.sums: dict[str, float] = {}
        self.bins: dict[str, Counter[int]] = {}

    def add(self, timings: dict[str, float]) -> None:
        self.frames += 1
        for stage, ms in timings.items():
            ms = float(ms)
            self.sums[stage] = self.sums.get(stage, 0.0) + ms
            bins = self.bins.setdefault(stage, Counter())
            if ms > 0:
                bins[max(0, int(math.floor(math.log(ms / self.LO_MS) / math.log(self.RATIO))))] += 1

    def _value(self, stage: str, rank: int) -> float:
        """The ``rank``-th smallest of the stage's per-frame times (0-based), to the histogram's bin width."""
        bins = self.bins[stage]
        seen = self.frames - sum(bins.values())  # the frames it did not run on, at 0 ms
        if rank < seen:
            return 0.0
        for index in sorted(bins):
            seen += bins[index]
            if rank < seen:
                return self.LO_MS * self.RATIO ** (index + 0.5)
        raise IndexError(rank)

    def summary(self) -> dict:
        """Median and mean milliseconds of each stage over every frame and the number of frames it ran on."""
        n, stages = self.frames, sorted(self.sums)
        def median(stage):
            return (self._value(stage, (n - 1) // 2) + self._value(stage, n // 2)) / 2
        return {"frames": n,
                "median": {k: round(median(k), 4) for k in stages},
                "mean": {k: round(self.sums[k] / n, 4) for k in stages},
                "frames_run": {k: int(sum(self.bins[k].values())) for k in stages}}


class ContactSheet:
    """Up to ``n`` annotated frames spread over the run, tiled into one PNG for a quick look: frames are kept
    at a stride that doubles whenever 2n are held, so memory stays bounded without knowing the length."""

    def __init__(self, n: int, thumb_width: int = 320) -> None:
        self.n, self.thumb_width = n, thumb_width
        self.kept: list[tuple[int, np.ndarray]] = []
        self.stride, self.seen = 1, 0

    def add(self, pos: int, canvas: np.ndarray) -> None:
        if self.n <= 0:
            return
        if self.seen % self.stride == 0:
            h, w = canvas.shape[:2]
            scale = self.thumb_width / w
            thumb = cv2.resize(canvas, (self.thumb_width, max(1, int(round(h * scale)))), interpolation=cv2.INTER_AREA)
            self.kept.append((pos, thumb))
            if len(self.kept) >= 2 * self.n:
                self.kept = self.kept[::2]
                self.stride *= 2
        self.seen += 1

    def write(self, path: Path) -> Path | None:
        if not self.kept:
            return None
        pick = np.linspace(0, len(self.kept) - 1, min(self.n, len(self.kept))).round().astype(int)
        thumbs = [self.kept[i][1] for i in sorted(set(pick.tolist()))]
        cols = min(4, len(thumbs))
        h = max(t.shape[0] for t in thumbs)
        rows = [thumbs[i:i + cols] for i in range(0, len(thumbs), cols)]
        blank = np.zeros((h, self.thumb_width, 3), np.uint8)
        grid = np.vstack([np.hstack([np.pad(t, ((0, h - t.shape[0]), (0, 0), (0, 0))) for t in r]
                                    + [blank] * (cols - len(r))) for r in rows])
        ok, png = cv2.imencode(".png", grid)
        if not ok:
            raise RuntimeError(f"{path}: OpenCV cannot encode the contact sheet")
        atomic_write(path, lambda p: p.write_bytes(png.tobytes()))
        return path


