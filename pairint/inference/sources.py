"""Where the frames and boxes of ``pairint infer`` come from: a video file or a folder of numbered images,
and person boxes from a CVML / MOT file read by pairint's own readers."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
from omegaconf import DictConfig, OmegaConf

from pairint.config import conf_dir
from pairint.data.readers import get_reader
from pairint.data.readers._common import frame_positions, numbered_images
from pairint.data.schema import DataError
from pairint.data.video import read_image

log = logging.getLogger(__name__)


def input_frames(path: Path, start: int = 0) -> tuple[Iterator[tuple[int, np.ndarray]], dict]:
    """Frames of a video file or a folder of numbered images, from position ``start``: an iterator of
    (position, BGR image) and the source's properties (``n_frames``: positions 0 .. n_frames - 1,
    ``positions``: a folder's image positions, which may miss some (None for a video: every one), ``fps`` (None
    for a folder), ``width``, ``height``). A folder's image sits at the position its number gives, counted from
    the first image's."""
    path = Path(path)
    if path.is_dir():
        files = numbered_images(path)
        if not files:
            raise DataError(f"input={path}: the folder holds no images (.jpg, .png, .bmp)")
        files, positions = frame_positions(files, f"input={path}", cut_hint=(
            "(the first frame of the boxes and the odometry). If the numbers are a longer clip's frame numbers, "
            "give the whole video, or a folder that starts at its first frame"))
        first = read_image(files[0])
        info = {"n_frames": positions[-1] + 1, "positions": positions, "fps": None, "width": first.shape[1],
                "height": first.shape[0]}

        def folder():
            for pos, f in zip(positions, files):
                if pos >= start:
                    yield pos, read_image(f)

        return folder(), info
    if not path.is_file():
        raise DataError(f"input={path}: no such video file or frames folder")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DataError(f"input={path}: OpenCV cannot open this video")
    info = {"n_frames": int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), "positions": None,
            "fps": cap.get(cv2.CAP_PROP_FPS) or None, "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))}

    def video():
        try:
            if start:
                cap.set(cv2.CAP_PROP_POS_FRAMES, start)
            pos = start
            while True:
                ok, img = cap.read()
                if not ok or img is None:
                    if 0 < info["n_frames"] and pos < info["n_frames"] - 1:  # headers may overcount by one
                        log.warning("input=%s: no frame could be decoded at position %d of the %d the header "
                                    "gives; the run ends there", path, pos, info["n_frames"])
                    return
                yield pos, img
                pos += 1
        finally:
            cap.release()

    return video(), info


def box_format(path: Path, formats) -> DictConfig:
    """The ``box_formats`` entry that reads a box file, by its suffix; a DataError naming the file and the known
    suffixes for any other."""
    fmt = (formats or {}).get(Path(path).suffix.lower().lstrip("."))
    if fmt is None:
        raise DataError(f"boxes={path}: unknown box file type {Path(path).suffix!r}; known: "
                        f"{sorted('.' + k for k in (formats or {}))} (CVML XML or MOT text)")
    return fmt


def _warn_if_another_camera(path: Path, fmt: DictConfig, dcfg: DictConfig, info: dict, cfg: DictConfig) -> None:
    """Every file of a suffix takes one data config's settings (``box_formats``): a CAVIAR .xml read with
    PETS 2009's would run at PETS' 7 fps. Say so where that config's image size is not the input's, the sign
    of another camera (not its frame rate: a header can be wrong, as PETS' AVI says 10 fps for 7)."""
    size = (dcfg.get("image_width"), dcfg.get("image_height"))
    if not (all(size) and info.get("width")) or (int(size[0]), int(size[1])) == (int(info["width"]), int(info["height"])):
        return
    suffix = path.suffix.lower().lstrip(".")
    rate = f" and {float(dcfg.fps):g} fps" if dcfg.get("fps") and not cfg.get("fps") else ""
    log.warning("boxes=%s: read as data=%s (box_formats.%s), whose config says %dx%d images%s, but input=%s is "
                "%sx%s: another camera's file? Its frame rate is used unless fps=... is given; "
                "box_formats.%s.data=NAME reads it with conf/data/NAME.yaml", path, fmt.data, suffix, int(size[0]),
                int(size[1]), rate, cfg.input, info["width"], info["height"], suffix)


def read_box_file(path: Path, cfg: DictConfig, info: dict) -> tuple[dict[int, tuple[np.ndarray, np.ndarray]], float | None, bool]:
    """Person boxes of a CVML (.xml) or MOT (.txt) file, by 0-based frame position: ``{pos: (ids, boxes)}``,
    the fps its data config gives (None when it has none), and whether its ids are tracks (False when any box
    is an untracked detection, a negative id, so a tracker must link them). The reader's settings come from
    the data config named in ``box_formats`` (``conf/data/<name>.yaml``)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"boxes={path}: no such file")
    fmt = box_format(path, cfg.box_formats)
    data_file = conf_dir() / "data" / f"{fmt.data}.yaml"
    dcfg = OmegaConf.create({"data": OmegaConf.load(data_file)}).data  # wrapped so ${data.*} resolves
    fps = dcfg.get("fps")
    _warn_if_another_camera(path, fmt, dcfg, info, cfg)
    dcfg.root = str(path.parent)
    dcfg.files = "{scene}" + path.suffix
    dcfg.video = None
    dcfg.frames_dir = None
    dcfg.labelled = False
    if "invalid" in dcfg:  # a bad row of the file is what pipeline.invalid says of a bad box given to step()
        dcfg.invalid = str(cfg.pipeline.get("invalid", "error"))
    if "untracked_ids" in dcfg:
        dcfg.untracked_ids = "detections"  # negative ids are detections without a track: the pipeline tracks them
    if cfg.get("boxes_min_confidence") is not None and "min_confidence" in dcfg:
        dcfg.min_confidence = float(cfg.boxes_min_confidence)  # the detector threshold, for a det.txt
        dcfg._min_confidence_key = "boxes_min_confidence"  # what the reader's messages name
    # the frames come from input=, so the reader needs the size and rate from there when its conf has none
    for key, value in (("image_width", info["width"]), ("image_height", info["height"]),
                       ("fps", cfg.fps or fps or info["fps"] or 1.0)):
        if dcfg.get(key) is None:
            dcfg[key] = value
    scenes = get_reader(str(fmt.reader)).read_scenes(path.parent, [path.stem], dcfg)
    first = int(fmt.first_frame)
    frames = {frame.index - first: (frame.track_ids(), frame.boxes()) for frame in scenes[0].frames}
    n_untracked = sum(int((ids < 0).sum()) for ids, _ in frames.values())
    n_boxes = sum(len(ids) for ids, _ in frames.values())
    if 0 < n_untracked < n_boxes:  # a file mixing tracks and detections is tracked whole
        log.warning("boxes=%s: %d of %d boxes are untracked detections (negative ids): the tracker links all of "
                    "them, the file's own track ids are not used", path, n_untracked, n_boxes)
    elif n_untracked:
        log.info("boxes=%s: untracked detections (negative ids): the tracker links them", path)
    return frames, (float(fps) if fps else None), n_untracked == 0
