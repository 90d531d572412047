"""The frames and boxes the bench times: PETS 2009 vtest.avi with its CVML boxes, the demo scenes, or a
synthetic texture, each resized to ``width`` x ``height`` with exactly ``persons`` boxes per frame.

A builder is registered under its ``source`` name with :func:`workload`; ``source=auto`` picks vtest when its
files exist, else demo.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from omegaconf import DictConfig, OmegaConf

from pairint.config import load_config
from pairint.data.readers import existing_root, get_reader, scene_names
from pairint.data.video import FrameReader
from pairint.inference.sources import input_frames, read_box_file


class Workload:
    """``images`` (cycled), and per frame ``boxes`` (persons, 4) and ``ids`` (persons,)."""

    def __init__(self, images: list[np.ndarray], boxes: list[np.ndarray], ids: list[np.ndarray], source: str,
                 fps: float) -> None:
        self.images, self.boxes, self.ids, self.source, self.fps = images, boxes, ids, source, fps

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = i % len(self.images)
        return self.images[k], self.boxes[k], self.ids[k]


WorkloadBuilder = Callable[[DictConfig, int], Workload]
WORKLOADS: dict[str, WorkloadBuilder] = {}  # source name -> builder(cfg, n_images)


def workload(source: str) -> Callable[[WorkloadBuilder], WorkloadBuilder]:
    """Register a workload builder under ``source`` (the ``source=`` value of conf/bench.yaml)."""

    def register(builder: WorkloadBuilder) -> WorkloadBuilder:
        if source in WORKLOADS or source == "auto":
            raise ValueError(f"bench workload {source!r} is registered twice")
        WORKLOADS[source] = builder
        return builder

    return register


def padded_persons(ids: np.ndarray, boxes: np.ndarray, n: int, jitter: float, width: int, height: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Exactly ``n`` persons: the ``n`` lowest track ids, or all plus jittered copies of them (ids above
    every real id; a copy moves by up to ``jitter`` of its box size from its source) when there are fewer."""
    order = np.argsort(ids, kind="stable")[:n]
    ids, boxes = ids[order], boxes[order]
    if len(ids) >= n:
        return ids, boxes
    if len(ids) == 0:  # nobody in the frame: boxes of a typical size at random places
        h = height / 5.0
        src = np.array([[width / 2 - h / 5, height / 2 - h / 2, 0.4 * h, h]])
    else:
        src = boxes
    extra = n - len(ids)
    copies = src[np.arange(extra) % len(src)].copy()
    copies[:, 0] += rng.uniform(-jitter, jitter, extra) * copies[:, 2] * 3
    copies[:, 1] += rng.uniform(-jitter, jitter, extra) * copies[:, 3]
    copies[:, 0] = np.clip(copies[:, 0], 0, width - copies[:, 2])
    copies[:, 1] = np.clip(copies[:, 1], 0, height - copies[:, 3])
    pad_ids = 100000 + np.arange(extra)
    return np.concatenate([ids, pad_ids]), np.concatenate([boxes, copies])


@workload("vtest")
def vtest_workload(cfg: DictConfig, n_images: int) -> Workload:
    frames, info = input_frames(Path(cfg.video))
    box_frames, fps, tracked = read_box_file(Path(cfg.boxes), cfg, info)  # bench times ids as given
    if not tracked:  # a det.txt's -1s: every box a new person each frame, no track, no motion to time
        raise ValueError(f"bench: boxes={cfg.boxes} holds untracked detections (id -1); the end-to-end rows time "
                         "a Pipeline given track ids: give a tracked file (CVML, a MOT gt.txt)")
    w, h = int(cfg.width), int(cfg.height)
    sx, sy = w / info["width"], h / info["height"]
    rng = np.random.default_rng(int(cfg.seed))
    images, boxes, ids = [], [], []
    for pos, img in frames:
        if pos < int(cfg.start_frame):
            continue
        if len(images) >= n_images:
            break
        fid, fb = box_frames.get(pos, (np.zeros(0, np.int64), np.zeros((0, 4))))
        fb = fb * np.array([sx, sy, sx, sy])
        pid, pb = padded_persons(fid, fb, int(cfg.persons), float(cfg.jitter), w, h, rng)
        images.append(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA))
        boxes.append(pb)
        ids.append(pid)
    if not images:
        raise ValueError(f"bench: no frames read from {cfg.video}")
    return Workload(images, boxes, ids, f"vtest ({cfg.video}, resized to {w}x{h})", fps or info["fps"])


@workload("demo")
def demo_workload(cfg: DictConfig, n_images: int) -> Workload:
    data = load_config("dataset", ["data=demo"]).data
    if cfg.get("demo_root"):  # a folder read as it is: without its generator config it is never regenerated
        data = OmegaConf.create({k: v for k, v in OmegaConf.to_container(data, resolve=True).items() if k != "generator"}
                                | {"root": str(cfg.demo_root)})
    w, h = int(cfg.width), int(cfg.height)
    rng = np.random.default_rng(int(cfg.seed))
    images, boxes, ids = [], [], []
    reader_of, root = get_reader(str(data.reader)), existing_root(data)
    fps = None
    for name in scene_names(data, "all"):
        if len(images) >= n_images:
            break
        # one scene at a time: the bench holds a few hundred frames, the demo has 108 scenes of labels
        scene, = reader_of.read_scenes(root, [name], data)
        fps = fps or scene.frame_rate  # the frames' own rate: the demo's frame numbers count a 30 fps clock
        with FrameReader(scene) as reader:
            for frame in scene.frames:
                if len(images) >= n_images:
                    break
                img = reader.image(frame)
                sx, sy = w / img.shape[1], h / img.shape[0]
                pid, pb = padded_persons(frame.track_ids(), frame.boxes() * np.array([sx, sy, sx, sy]),
                                         int(cfg.persons), float(cfg.jitter), w, h, rng)
                images.append(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA))
                boxes.append(pb)
                ids.append(pid)
    return Workload(images, boxes, ids, f"demo scenes ({data.root}, resized to {w}x{h})", fps)


@workload("synthetic")
def synthetic_workload(cfg: DictConfig, n_images: int) -> Workload:
    """A smoothed random texture panning 2 px per frame with ``persons`` darker boxes walking across it."""
    w, h, n = int(cfg.width), int(cfg.height), int(cfg.persons)
    rng = np.random.default_rng(int(cfg.seed))
    big = cv2.GaussianBlur(rng.integers(0, 256, (h + 64, w + 4 * n_images + 64), dtype=np.uint8), (0, 0), 2.0)
    bh = h / 4.0
    start = np.stack([rng.uniform(0, w - bh / 2.5, n), rng.uniform(0, h - bh, n)], 1)
    vel = rng.uniform(-3, 3, (n, 2))
    images, boxes, ids = [], [], []
    for i in range(n_images):
        img = cv2.cvtColor(big[32:32 + h, 2 * i:2 * i + w].copy(), cv2.COLOR_GRAY2BGR)
        xy = np.abs((start + vel * i) % (2 * np.array([w - bh / 2.5, h - bh])))  # bounce inside the frame
        xy = np.minimum(xy, 2 * np.array([w - bh / 2.5, h - bh]) - xy)
        b = np.concatenate([xy, np.tile([bh / 2.5, bh], (n, 1))], 1)
        for x, y, bw, bhh in b.astype(int):
            img[y:y + bhh, x:x + bw] //= 2
        images.append(img)
        boxes.append(b)
        ids.append(np.arange(1, n + 1))
    return Workload(images, boxes, ids, f"synthetic ({w}x{h})", 15.0)


def bench_workload(cfg: DictConfig) -> Workload:
    """The workload of ``cfg.source``, with enough distinct images for the timed frames (up to ``max_images``)."""
    n_images = max(2, min(int(cfg.frames) + int(cfg.warmup) + 1, int(cfg.max_images)))
    source = str(cfg.source)
    if source == "auto":
        source = "vtest" if Path(cfg.video).is_file() and Path(cfg.boxes).is_file() else "demo"
    if source not in WORKLOADS:
        raise ValueError(f"bench source={source!r}: expected auto, {', '.join(WORKLOADS)}")
    return WORKLOADS[source](cfg, n_images)
