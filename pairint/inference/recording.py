"""What keeps ``pairint infer``'s outputs usable when it is stopped: the annotated video as segment files
(each closed when full, so a hard kill loses at most the open segment) joined into one file at the end, and
SIGINT / SIGTERM turned into a flag the frame loop checks, so it stops between frames and writes its summary.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from pathlib import Path

import cv2

from pairint.io import atomic_write

log = logging.getLogger(__name__)

SEGMENTS_DIR = "annotated.segments"  # under out/: annotated-000.mp4, annotated-001.mp4, ... while running
# (a video at out/NAME.mp4 is written as out/NAME.segments/NAME-NNN.mp4: annotated.offline.mp4 has its own)


def _open_writer(path: Path, fps: float, size: tuple[int, int]) -> cv2.VideoWriter:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), size)
    if not writer.isOpened():
        raise ValueError(f"{path}: OpenCV cannot write an mp4v video here")
    return writer


class SegmentedVideoWriter:
    """Frames to ``out/annotated.segments/annotated-NNN.mp4`` (for ``path`` out/annotated.mp4; NAME.mp4 gets
    NAME.segments/NAME-NNN.mp4), ``segment_frames`` per file, each file closed
    (and so playable) as soon as it is full; :meth:`close` joins them into ``path`` (atomically) and removes
    them. After a hard kill the closed segments stay, readable by any player or cv2.VideoCapture."""

    def __init__(self, path: Path, fps: float, segment_frames: int) -> None:
        if int(segment_frames) < 1:
            raise ValueError(f"video_segment_frames={segment_frames}: must be >= 1")
        self.path = Path(path)
        self.fps = float(fps)
        self.segment_frames = int(segment_frames)
        self.dir = self.path.parent / f"{self.path.stem}.segments"
        self.dir.mkdir(parents=True, exist_ok=True)
        for old in self.dir.glob(f"{self.path.stem}-*.mp4"):  # an earlier run's leftovers must not be joined in
            old.unlink()
        self.segments: list[Path] = []
        self._writer: cv2.VideoWriter | None = None
        self._in_segment = 0
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def write(self, canvas) -> None:
        h, w = canvas.shape[:2]
        if self._size is None:
            self._size = (w, h)
        elif (w, h) != self._size:
            raise ValueError(f"{self.path}: frame size {w}x{h} differs from the first frame's "
                             f"{self._size[0]}x{self._size[1]}")
        if self._writer is None:
            seg = self.dir / f"{self.path.stem}-{len(self.segments):03d}.mp4"
            self._writer = _open_writer(seg, self.fps, self._size)
            self.segments.append(seg)
        self._writer.write(canvas)
        self.frames += 1
        self._in_segment += 1
        if self._in_segment >= self.segment_frames:
            self._close_segment()

    def _close_segment(self) -> None:
        if self._writer is not None:
            self._writer.release()
        self._writer = None
        self._in_segment = 0

    def close(self) -> Path | None:
        """Close the open segment and join all of them into ``path``; None when no frame was written."""
        self._close_segment()
        if not self.segments:
            return None
        if len(self.segments) == 1:
            os.replace(self.segments[0], self.path)
        else:
            atomic_write(self.path, self._join)
            for seg in self.segments:
                seg.unlink(missing_ok=True)
        try:
            self.dir.rmdir()
        except OSError:
            pass  # not empty (someone else's file): leave it
        return self.path

    def _join(self, target: Path) -> None:
        # OpenCV has no stream copy: the segments are decoded and encoded once more (mp4v)
        writer = _open_writer(target, self.fps, self._size)
        try:
            for seg in self.segments:
                cap = cv2.VideoCapture(str(seg))
                try:
                    while True:
                        ok, img = cap.read()
                        if not ok:
                            break
                        writer.write(img)
                finally:
                    cap.release()
        finally:
            writer.release()


class StopSignals:
    """Context manager: while active, SIGINT and SIGTERM set :attr:`signum` instead of killing the process,
    so a loop can stop between frames (check :attr:`stopped`); a second signal stops at once. Only the main
    thread can install handlers: elsewhere this does nothing."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def stopped(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str | None:
        return signal.Signals(self.signum).name if self.signum is not None else None

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:  # asked twice: do not wait for the frame to finish
            raise Interrupted(signum)
        self.signum = signum
        log.warning("%s received: stopping after this frame (send it again to stop at once)",
                    signal.Signals(signum).name)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous.clear()


class Interrupted(SystemExit):
    """Raised after an interrupted run wrote its outputs: exits with 128 + the signal number (130 for SIGINT,
    143 for SIGTERM), as a shell reports a process stopped by that signal, without a traceback."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + int(signum))
        self.signum = int(signum)
