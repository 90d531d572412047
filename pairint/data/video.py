"""Pixels of a frame: from its image file, or from the scene's video at ``frame.video_frame``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pairint.data.schema import DataError, Frame, Scene


def read_image(path: Path) -> np.ndarray:
    """BGR uint8 image of a file; DataError naming the file when it is missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: image file does not exist")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DataError(f"{path}: not a readable image")
    return img


def frame_image(scene: Scene, frame: Frame) -> np.ndarray:
    """BGR uint8 image of one frame. For many frames of one video use :class:`FrameReader` (keeps it open)."""
    with FrameReader(scene) as reader:
        return reader.image(frame)


class FrameReader:
    """Reads frames of one scene, keeping its video open between calls.

    Consecutive video frames are read sequentially; a short jump forward (at most ``max_grab`` frames) is
    walked with ``grab()``, which decodes less than a seek; anything else seeks.
    """

    def __init__(self, scene: Scene, max_grab: int = 16) -> None:
        self.scene = scene
        self.max_grab = max_grab
        self._cap: cv2.VideoCapture | None = None
        self._next: int | None = 0  # index of the frame the next read() returns; None: unknown

    def __enter__(self) -> FrameReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def image(self, frame: Frame) -> np.ndarray:
        if frame.image_path is not None:
            return read_image(frame.image_path)
        if self.scene.video_path is None or frame.video_frame is None:
            raise DataError(f"scene {self.scene.name} frame {frame.index}: no image file and no video frame to read")
        return self._video_frame(int(frame.video_frame), frame)

    def _open(self) -> cv2.VideoCapture:
        if self._cap is None:
            video = self.scene.video_path
            if video is None or not Path(video).is_file():
                raise DataError(f"{video}: video file does not exist (scene {self.scene.name})")
            cap = cv2.VideoCapture(str(video))
            if not cap.isOpened():
                raise DataError(f"{video}: cannot open the video (scene {self.scene.name})")
            self._cap, self._next = cap, 0
        return self._cap

    def _video_frame(self, pos: int, frame: Frame) -> np.ndarray:
        cap = self._open()
        if pos < 0:
            raise DataError(f"{self.scene.video_path}: frame {frame.index}: negative video frame {pos}")
        if self._next is not None and self._next < pos <= self._next + self.max_grab:
            while self._next < pos and cap.grab():
                self._next += 1
        if pos != self._next:
            cap.set(cv2.CAP_PROP_POS_FRAMES, pos)
            self._next = pos
        ok, img = cap.read()
        if not ok or img is None:
            self._next = None  # position unknown: the next call seeks
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            raise DataError(
                f"{self.scene.video_path}: cannot read video frame {pos} (frame {frame.index}; "
                f"the video reports {n} frames)"
            )
        self._next = pos + 1
        return img
