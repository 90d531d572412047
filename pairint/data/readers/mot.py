"""Your own tracks in MOTChallenge format, with a video or a folder of frames. Unlabelled.

Track files ``<root>/`` + ``data.files`` (``{scene}.txt``) with rows ``frame,id,x,y,w,h,conf,...`` (comma
separated, frames 1-based, x/y the top-left corner); pixels from ``data.video`` (a pattern, or a list of
patterns tried in order, with ``{scene}``) or else ``data.frames_dir`` (a folder of numbered images; MOT frame n
is the n-th image in number order, or with ``data.image_numbers: frame`` the image numbered n).

With ``data.ground_truth: true`` the rows are MOTChallenge ground truth (MOT16/17/20 ``gt.txt``, 9 columns
``frame,id,x,y,w,h,flag,class,visibility``): a row is kept when its class is in ``data.person_classes``
(default 1, 2, 7: pedestrian, person on a vehicle, static person), with its visibility; its 0/1 flag marks what
the benchmark scores and is not read as a confidence. Off by default: a tracker's 9-column output (boxmot:
``frame,id,x,y,w,h,conf,cls,-1``, COCO classes) is not ground truth, and the column count cannot tell them apart.

``Frame.index`` is the MOT frame number as written in the file (so outputs can be matched back to it);
``video_frame`` is the 0-based position ``n - 1`` and ``time = (n - 1) / fps``. Rows with a confidence below
``data.min_confidence`` are dropped; a row without the conf column is kept. Image size and fps come from conf
or, when null there, from the video (fps) / video or first image (size). A negative id (``det.txt``'s -1 for
untracked detections) is an error unless ``data.untracked_ids=detections``: then each such row is its own
one-frame track, numbered -1, -2, ... through the file (nothing links two frames; a tracker must). Rows dropped
for their confidence are counted in one warning.
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
from omegaconf import DictConfig, ListConfig

from pairint.data.readers import register
from pairint.data.readers._common import (
    Preamble,
    Skips,
    frame_step,
    images_by_position,
    integer,
    numbered_images,
    person_box,
    positive_fps,
    scene_pattern_path,
    scenes_matching,
    skip_invalid,
    text_lines,
)
from pairint.data.schema import DataError, Frame, Person, Scene, excerpt

log = logging.getLogger(__name__)

MIN_COLUMNS = 6  # frame, id, x, y, w, h
CONF_COLUMN = 6
# MOTChallenge ground truth (MOT16/17/20 gt.txt): frame, id, x, y, w, h, consider flag, class, visibility
GT_COLUMNS = 9
GT_CLASS_COLUMN, GT_VISIBILITY_COLUMN = 7, 8
DEFAULT_PERSON_CLASSES = (1, 2, 7)  # pedestrian, person on a vehicle, static person


def scene_names(root: Path, cfg: DictConfig) -> list[str]:
    return scenes_matching(Path(root), cfg.files)


def read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]:
    root = Path(root)
    return [read_scene(root, str(name), cfg) for name in names]


def _video_patterns(cfg: DictConfig) -> list[str]:
    video = cfg.get("video")
    if not video:
        return []
    return [str(v) for v in video] if isinstance(video, (list, ListConfig)) else [str(video)]


def read_scene(root: Path, name: str, cfg: DictConfig) -> Scene:
    path = scene_pattern_path(root, cfg.files, name)
    if not path.is_file():
        raise DataError(f"mot: scene {name}: track file {path} does not exist")
    # the key a user set it by: data.min_confidence, or pairint infer's boxes_min_confidence (plumbing key)
    conf_key = str(cfg.get("_min_confidence_key") or "data.min_confidence")
    try:
        min_conf = float(cfg.min_confidence)
    except (TypeError, ValueError):
        raise DataError(f"mot: scene {name}: {conf_key} must be a number (0 keeps every row), "
                        f"got {cfg.min_confidence!r}") from None
    ground_truth = bool(cfg.get("ground_truth", False))
    classes = cfg.get("person_classes")
    person_classes = {integer(str(c), "data.person_classes entry", str(path))
                      for c in (DEFAULT_PERSON_CLASSES if classes is None else classes)}
    untracked = str(cfg.get("untracked_ids") or "error")
    if untracked not in ("error", "detections"):
        raise DataError(f"mot: data.untracked_ids={untracked!r}: expected error or detections")
    skip_bad = skip_invalid(cfg)
    skips = Skips(str(path))
    next_untracked = -1
    preamble = Preamble(path, "MOT track")

    rows: dict[int, dict[int, Person]] = {}
    for lineno, line in text_lines(path, "MOT track"):
        if not line.strip() or line.lstrip().startswith("#"):
            preamble.skip(lineno)
            continue
        preamble.done = True
        where = f"{path}:{lineno}"
        tokens = line.split(",")
        if len(tokens) < MIN_COLUMNS:
            raise DataError(
                f"{where}: expected at least {MIN_COLUMNS} comma-separated columns frame,id,x,y,w,h, "
                f"got {excerpt(line.strip())}"
            )
        frame = integer(tokens[0], "frame", where)
        track = integer(tokens[1], "id", where)
        if frame < 1:
            raise DataError(f"{where}: frame {frame}: MOT frames are numbered from 1")
        where = f"{where} (frame {frame}, id {track})"
        visibility = None
        if ground_truth:  # a class, not a confidence (its 0/1 flag marks what is scored)
            if len(tokens) != GT_COLUMNS:
                raise DataError(f"{where}: data.ground_truth=true expects MOTChallenge ground truth, {GT_COLUMNS} "
                                f"columns frame,id,x,y,w,h,flag,class,visibility; got {len(tokens)}")
            object_class = integer(tokens[GT_CLASS_COLUMN], "class", where)
            if object_class not in person_classes:
                skips.add(f"ground-truth rows of a class not in data.person_classes={sorted(person_classes)}", where)
                continue
            try:
                visibility = min(max(float(tokens[GT_VISIBILITY_COLUMN]), 0.0), 1.0)
            except ValueError:
                raise DataError(f"{where}: visibility {excerpt(tokens[GT_VISIBILITY_COLUMN].strip())} is not a "
                                "number") from None
        elif len(tokens) > CONF_COLUMN and tokens[CONF_COLUMN].strip():
            try:
                conf = float(tokens[CONF_COLUMN])
            except ValueError:
                raise DataError(f"{where}: conf {excerpt(tokens[CONF_COLUMN].strip())} is not a number") from None
            if not conf >= min_conf:  # NaN confidence fails too
                skips.add(f"rows with conf below {conf_key}={min_conf:g}", where)
                continue
        try:
            box_values = [float(t) for t in tokens[2:6]]
        except ValueError:
            raise DataError(f"{where}: box x,y,w,h must be numbers, got {excerpt([t.strip() for t in tokens[2:6]])}") from None
        box = person_box(box_values, where, skips, skip_bad)
        if box is None:
            continue
        if track < 0 and untracked != "detections":
            raise DataError(f"{where}: id {track} is negative: untracked detections (det.txt's -1) have no track "
                            "to follow; run a tracker first, or set data.untracked_ids=detections")
        persons = rows.setdefault(frame, {})
        if track < 0:
            track, next_untracked = next_untracked, next_untracked - 1
        if track in persons and skip_bad:
            skips.add("persons whose track id repeats in the frame", f"{where}: id {track} appears twice")
            continue
        if track in persons:
            raise DataError(f"{where}: id {track} appears twice in frame {frame}")
        persons[track] = Person(track_id=track, box=box, visibility=visibility)

    if not rows and skips.counts:  # say why nothing is left (the validator would only say "no frames")
        reasons = ", ".join(f"{n} {reason}" for reason, n in sorted(skips.counts.items()))
        raise DataError(f"{path}: no boxes left: {reasons}")
    video, images = _media(root, name, cfg)
    width, height, fps = _geometry(cfg, video, images, path)
    # frame n (1-based) is the image at position n - 1: its number counted from the first image's (gaps kept),
    # or with data.image_numbers=frame the image numbered n
    image_at = images_by_position(images, f"{path}: its frames folder", cfg, first_frame=1) if images else {}
    frames = []
    for n in sorted(rows)[:: frame_step(cfg, str(path))]:
        image_path = None
        if images is not None:
            image_path = image_at.get(n - 1)
            if image_path is None:
                skips.add(f"frames without an image in the frames folder ({len(images)} images)", f"{path}: frame {n}")
        persons = rows[n]
        frames.append(
            Frame(
                index=n,
                time=(n - 1) / fps,
                width=width,
                height=height,
                panoramic=bool(cfg.panoramic),
                image_path=image_path,
                video_frame=n - 1 if video is not None else None,
                persons=[persons[k] for k in sorted(persons)],
                labelled=False,
            )
        )
    skips.log(log)
    return Scene(name=name, frames=frames, fps=fps, video_path=video, source=path)


def _media(root: Path, name: str, cfg: DictConfig) -> tuple[Path | None, list[Path] | None]:
    """The scene's video, else its frames folder; (None, None) when neither exists."""
    for pattern in _video_patterns(cfg):
        video = scene_pattern_path(root, pattern, name)
        if video.is_file():
            return video, None
    if cfg.get("frames_dir"):
        folder = scene_pattern_path(root, cfg.frames_dir, name)
        if folder.is_dir():
            return None, numbered_images(folder)
    return None, None


def _geometry(cfg: DictConfig, video: Path | None, images: list[Path] | None, path: Path) -> tuple[int, int, float]:
    """(width, height, fps) from conf, filling nulls from the video or the first image."""
    width, height, fps = cfg.image_width, cfg.image_height, cfg.fps
    if video is not None and (width is None or height is None or fps is None):
        cap = cv2.VideoCapture(str(video))
        try:
            if not cap.isOpened():
                raise DataError(f"{video}: cannot open the video (for {path})")
            width = width if width is not None else int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
            height = height if height is not None else int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
            fps = fps if fps is not None else cap.get(cv2.CAP_PROP_FPS)
        finally:
            cap.release()
    elif images and (width is None or height is None):
        img = cv2.imread(str(images[0]), cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(f"{images[0]}: not a readable image (first frame for {path})")
        height = height if height is not None else img.shape[0]
        width = width if width is not None else img.shape[1]
    missing = [k for k, v in (("image_width", width), ("image_height", height), ("fps", fps)) if v is None or v == 0]
    if missing:
        tried = ", ".join(_video_patterns(cfg) + ([str(cfg.frames_dir)] if cfg.get("frames_dir") else []))
        raise DataError(
            f"{path}: cannot tell {', '.join(missing)}: no readable video or frames folder found (tried {tried}); "
            f"set data.{missing[0]} or provide the video"
        )
    return int(width), int(height), positive_fps(fps, str(path))


def source_files(root: Path, names: list[str], cfg: DictConfig) -> list[Path]:
    """Each scene's track file and video (a frames folder is not listed: its images are not hashed)."""
    patterns = [cfg.files, *_video_patterns(cfg)]
    return [scene_pattern_path(Path(root), pattern, str(name)) for name in names for pattern in patterns]


register("mot", read_scenes, scene_names, source_files,
         looks_for=lambda cfg: f"box files data.files={cfg.files}")
