"""``pairint bench``: measured per-stage latency and end-to-end FPS on the robot-sized workload.

The workload is ``width`` x ``height`` frames (648x486, the paper's robot camera) with ``persons`` boxes each
(10, so 45 pairs): PETS 2009 vtest.avi frames resized with their CVML boxes scaled, the 10 lowest ids kept
and missing persons padded with jittered copies of present ones; or the demo scenes; or (``source=synthetic``)
a moving random texture with moving boxes. Every row is the median (and 90th percentile) over ``frames``
frames after ``warmup`` frames. Torch and OpenCV threads are pinned from conf (``threads``).

Rows: dense flow for each backend x working scale (ego-motion compensation included), the Stage 1 and
Stage 2 features, Stage 1 (+ grouping) on 45 pairs and on 100 persons (4,950 pairs), Stage 2 without and with
an appearance backbone, the HOG detector, the tracker, and the whole :class:`pairint.inference.pipeline.Pipeline` step
(boxes given) in the default configuration: ``end_to_end_fps`` = 1000 / its median milliseconds.
Models are the configured checkpoints when they exist, else untrained modules of the configured
architecture (timing does not depend on the weights; the output says which).
"""

from __future__ import annotations

import logging
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------------------------- workload
class Workload:
    """``images`` (cycled), and per frame ``boxes`` (persons, 4) and ``ids`` (persons,)."""

    def __init__(self, images: list[np.ndarray], boxes: list[np.ndarray], ids: list[np.ndarray], source: str,
                 fps: float) -> None:
        self.images, self.boxes, self.ids, self.source, self.fps = images, boxes, ids, source, fps

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = i % len(self.images)
        return self.images[k], self.boxes[k], self.ids[k]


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


def _vtest_workload(cfg: DictConfig, n_images: int) -> Workload:
    from pairint.inference.sources import input_frames, read_box_file

    frames, info = input_frames(Path(cfg.video))
    box_frames, fps, _ = read_box_file(Path(cfg.boxes), cfg, info)  # bench times ids as given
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


def _demo_workload(cfg: DictConfig, n_images: int) -> Workload:
    from pairint.config import load_config
    from pairint.data.readers import load_scenes
    from pairint.data.video import FrameReader

    data = load_config("dataset", ["data=demo"]).data
    scenes = load_scenes(data, "all")
    w, h = int(cfg.width), int(cfg.height)
    rng = np.random.default_rng(int(cfg.seed))
    images, boxes, ids = [], [], []
    for scene in scenes:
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
    return Workload(images, boxes, ids, f"demo scenes ({data.root}, resized to {w}x{h})", scenes[0].fps)


def _synthetic_workload(cfg: DictConfig, n_images: int) -> Workload:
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
    n_images = max(2, min(int(cfg.frames) + int(cfg.warmup) + 1, int(cfg.max_images)))
    source = str(cfg.source)
    if source == "auto":
        source = "vtest" if Path(cfg.video).is_file() and Path(cfg.boxes).is_file() else "demo"
    builders = {"vtest": _vtest_workload, "demo": _demo_workload, "synthetic": _synthetic_workload}
    if source not in builders:
        raise ValueError(f"bench source={source!r}: expected auto, vtest, demo or synthetic")
    return builders[source](cfg, n_images)


# ------------------------------------------------------------------------------------------------- models
def _stage1_model(cfg: DictConfig):
    from pairint.config import load_config, resolved
    from pairint.features.pair_features import Stage1Featurizer
    from pairint.models.stage1_module import Stage1Module
    from pairint.models.checkpoints import load_stage1
    from pairint.models.components import build_network

    if cfg.get("stage1") and Path(cfg.stage1).is_file():
        return load_stage1(cfg.stage1), f"checkpoint {cfg.stage1}"
    c = load_config("stage1", [])
    in_dim = len(Stage1Featurizer(c.features, c.get("motion_features")).names)
    model = Stage1Module(net=build_network(c.model.net, "model.net", in_dim=in_dim))
    model.extra = {"config": resolved(c)}
    model.eval()
    return model, "untrained (conf/stage1.yaml architecture; timing only)"


def _stage2_model(cfg: DictConfig, backbone: str = "none"):
    from pairint.config import load_config, resolved
    from pairint.features.pair_features import Stage2Featurizer
    from pairint.models.stage2_module import Stage2Module
    from pairint.models.components import build_network
    from pairint.features.tables import resolve_motion
    from pairint.models.checkpoints import load_stage2

    if backbone == "none" and cfg.get("stage2") and Path(cfg.stage2).is_file():
        return load_stage2(cfg.stage2), f"checkpoint {cfg.stage2}"
    c = load_config("stage2", [f"backbone={backbone}", *[f"backbone.{k}={v}" for k, v in cfg.backbone_overrides.items()]])
    resolve_motion(c)  # as training does: flow motion where the data has frames
    spatial = len(Stage2Featurizer(c.features, c.flow).names)
    person_dim = int(c.backbone.feature_dim or 0)
    net = (build_network(c.model.relation_net, "model.relation_net", person_dim=person_dim, spatial_dim=spatial)
           if person_dim else build_network(c.model.net, "model.net", in_dim=spatial))
    model = Stage2Module(net=net)
    model.extra = {"config": resolved(c)}
    model.eval()
    return model, f"untrained ({'backbone ' + backbone if person_dim else 'no backbone'}; timing only)"


# -------------------------------------------------------------------------------------------- measuring
def timed_ms(fn: Callable[[int], object], frames: int, warmup: int) -> np.ndarray:
    """Milliseconds of ``fn(i)`` for i = 0 .. warmup + frames - 1, warm-up calls left out."""
    out = np.empty(frames)
    for i in range(warmup + frames):
        t = time.perf_counter()
        fn(i)
        if i >= warmup:
            out[i - warmup] = (time.perf_counter() - t) * 1e3
    return out


def _row(name: str, ms: np.ndarray, note: str = "") -> dict:
    med = float(np.median(ms))
    return {"name": name, "median_ms": med, "p90_ms": float(np.percentile(ms, 90)), "mean_ms": float(ms.mean()),
            "fps": 1000.0 / med if med > 0 else None, "frames": int(len(ms)), "note": note}


def machine_info() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    import scipy

    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"cpu_model": cpu, "load_average_1m_5m_15m": load, "cpu_cores": os.cpu_count(), "cpu_cores_usable": usable,
            "torch_threads": torch.get_num_threads(), "cv2_threads": cv2.getNumThreads(),
            "platform": platform.platform(), "python": sys.version.split()[0], "torch": torch.__version__,
            "opencv": cv2.__version__, "numpy": np.__version__, "scipy": scipy.__version__}


def _flow_cfg(backend: str, scale: float) -> DictConfig:
    from pairint.config import conf_dir

    cfg = OmegaConf.load(conf_dir() / "flow" / f"{backend}.yaml")
    cfg.scale = float(scale)
    return cfg  # type: ignore[return-value]


def run_bench(cfg: DictConfig) -> dict:
    """All rows (see the module docstring) as a dict ready for ``bench.json``."""
    from pairint.perception.detectors import build_detector
    from pairint.features.flow import dense_flow
    from pairint.features.motion import pair_motion_features
    from pairint.features.pair_features import Stage1Featurizer, Stage2Featurizer
    from pairint.inference.pipeline import Pipeline, pipeline_config
    from pairint.perception.iou_tracker import IouTracker

    frames, warmup = int(cfg.frames), int(cfg.warmup)
    wl = bench_workload(cfg)
    fps = float(wl.fps)
    n = int(cfg.persons)
    ia, ib = np.triu_indices(n, k=1)
    w, h = int(cfg.width), int(cfg.height)
    rows: list[dict] = []

    def frame(i):
        return wl.frame(i)

    # dense flow: every backend x working scale, as configured in conf/flow (ego-motion compensation included)
    for backend in cfg.flow_grid.backends:
        for scale in cfg.flow_grid.scales:
            fcfg = _flow_cfg(str(backend), float(scale))
            ms = timed_ms(lambda i: dense_flow(frame(i)[0], frame(i + 1)[0], fcfg, frame(i + 1)[1]), frames, warmup)
            rows.append(_row(f"flow {backend} x{float(scale):g}", ms, f"compensation={fcfg.compensation}"))

    stage1, s1_note = _stage1_model(cfg)
    stage2, s2_note = _stage2_model(cfg)
    pcfg = pipeline_config(cfg)
    pipe = Pipeline(stage1, stage2, pcfg)
    flow_cfg = pipe.flow_config
    thr = pipe.threshold

    # features
    f1 = pipe.stage1_featurizer

    def s1_features(i):
        img, b, ids = frame(i)
        f1.update(i / fps, ids, b)
        return f1.features(ia, ib, w, h, False)

    f1.reset()
    rows.append(_row(f"stage1 features ({len(ia)} pairs)", timed_ms(s1_features, frames, warmup),
                     f"features.set={stage1.extra['config']['features']['set']}"))
    fields = {}
    for i in range(min(len(wl.images), frames + warmup)):
        fields[i] = dense_flow(frame(i)[0], frame(i + 1)[0], flow_cfg, frame(i + 1)[1])
    f2cfg = OmegaConf.create(stage2.extra["config"]["features"])
    rows.append(_row(f"stage2 flow-motion features ({len(ia)} pairs, flow given)", timed_ms(
        lambda i: pair_motion_features(fields[i % len(fields)], frame(i + 1)[1], ia, ib, 1.0 / fps, h, f2cfg),
        frames, warmup), "pairint.features.motion.pair_motion_features"))
    f2 = Stage2Featurizer(f2cfg, OmegaConf.create(flow_cfg))

    def s2_features(i):
        img, b, ids = frame(i)
        f2.update(i / fps, ids, b, img)
        return f2.features(ia, ib, h) if f2.has_previous else None

    rows.append(_row(f"stage2 features incl. flow ({len(ia)} pairs)", timed_ms(s2_features, frames, warmup),
                     f"flow {flow_cfg['backend']} x{flow_cfg['scale']:g}, set={f2cfg.set}, motion={f2cfg.motion}"))

    # Stage 1 + grouping on the 45 pairs and on a 100-person crowd (4,950 pairs)
    f1.reset()  # replay the frames from the start (track histories need increasing times)
    x1 = {i: s1_features(i) for i in range(min(len(wl.images), frames + warmup))}

    def s1_groups(x, ids, pa, pb):  # exactly the Pipeline's Stage 1 + grouping
        return pipe.grouped(ids, pa, pb, pipe.stage1_probabilities(x))

    rows.append(_row(f"stage1 MLP + grouping ({len(ia)} pairs)", timed_ms(
        lambda i: s1_groups(x1[i % len(x1)], frame(i)[2], ia, ib), frames, warmup), s1_note))
    crowd = int(cfg.crowd_persons)
    rng = np.random.default_rng(int(cfg.seed))
    ca, cb = np.triu_indices(crowd, k=1)
    cboxes = np.stack([rng.uniform(0, w - 30, crowd), rng.uniform(0, h - 80, crowd),
                       rng.uniform(15, 30, crowd), rng.uniform(40, 80, crowd)], 1)
    cids = np.arange(1, crowd + 1)
    motion = stage1.extra["config"].get("motion_features")
    cf1 = Stage1Featurizer(OmegaConf.create(stage1.extra["config"]["features"]),
                           OmegaConf.create(motion) if motion else None)
    cf1.update(0.0, cids, cboxes)
    cx = cf1.features(ca, cb, w, h, False)
    rows.append(_row(f"stage1 MLP + grouping ({crowd} persons, {len(ca)} pairs)",
                     timed_ms(lambda i: s1_groups(cx, cids, ca, cb), frames, warmup), "target < 1 ms"))

    def crowd_all(i):
        cf1.update(float(i + 1), cids, cboxes)
        return s1_groups(cf1.features(ca, cb, w, h, False), cids, ca, cb)

    rows.append(_row(f"stage1 features + MLP + grouping ({crowd} persons, {len(ca)} pairs)",
                     timed_ms(crowd_all, frames, warmup), ""))

    # Stage 2 on every pair of the frame (worst case: all 45 together)
    x2 = torch.from_numpy(f2.features(ia, ib, h))  # the last timed frame's features (f2 has a previous frame)
    rows.append(_row(f"stage2 MLP, no backbone ({len(ia)} pairs)",
                     timed_ms(lambda i: pipe.stage2_probabilities(x2), frames, warmup), s2_note))
    if cfg.get("backbone_name") and str(cfg.backbone_name) != "none":
        from pairint.features.appearance import build_backbone, extract_person_features

        s2b, s2b_note = _stage2_model(cfg, str(cfg.backbone_name))
        bb = build_backbone(s2b.extra["config"]["backbone"])
        bb_frames = min(frames, int(cfg.backbone_frames))
        batch = int(s2b.extra["config"]["backbone"].get("batch_size") or 64)

        def with_backbone(i):
            img, b, _ = frame(i)
            feats = torch.from_numpy(extract_person_features(bb, [(img, b)], batch))
            with torch.inference_mode():
                return torch.softmax(s2b(x2, feats[ia], feats[ib]), -1)

        weights = "random weights (backbone.pretrained=false)" if bb.weights_source == "random" else bb.weights_source
        rows.append(_row(f"stage2 with backbone {bb.name} ({n} crops {bb.input_size[1]}px + {len(ia)} pairs)",
                         timed_ms(with_backbone, bb_frames, min(warmup, 3)), f"{weights}; {s2b_note}"))

    # detector and tracker
    det_frames = min(frames, int(cfg.detector_frames))
    if cfg.get("detector"):
        det = build_detector(cfg.detector)
        rows.append(_row(f"detector {cfg.detector.name} ({w}x{h}, upscale {cfg.detector.get('upscale', 1)})",
                         timed_ms(lambda i: det.detect(frame(i)[0]), det_frames, min(warmup, 2)), ""))
    tracker = IouTracker.from_config(pcfg.tracker)
    rows.append(_row(f"tracker ({n} boxes)", timed_ms(lambda i: tracker.update(frame(i)[1]), frames, warmup), ""))

    # end to end: the Pipeline step with boxes and ids given, default configuration
    pipe.reset()
    results = []

    def e2e(i):
        img, b, ids = frame(i)
        results.append(pipe.step(img, b, ids, time=i / fps))

    ms = timed_ms(e2e, frames, warmup)
    kept = results[warmup:]
    together = float(np.mean([sum(p.together for p in r.pairs) for r in kept]))
    breakdown = {}
    for r in kept:
        for k, v in r.timings.items():
            breakdown.setdefault(k, []).append(v)
    e2e_row = _row("end to end: Pipeline.step, boxes given", ms,
                   f"flow {flow_cfg['backend']} x{flow_cfg['scale']:g}; {together:.1f} together-pairs/frame typed")
    rows.append(e2e_row)
    return {
        "end_to_end_fps": e2e_row["fps"],
        "end_to_end_fps_mean": 1000.0 / e2e_row["mean_ms"],
        "end_to_end_ms_median": e2e_row["median_ms"],
        "end_to_end_stage_ms_median": {k: float(np.median(v)) for k, v in sorted(breakdown.items())},
        "stage1_crowd_ms_median": next(r["median_ms"] for r in rows if r["name"].startswith(f"stage1 MLP + grouping ({crowd}")),
        "rows": rows,
        "workload": {"source": wl.source, "width": w, "height": h, "persons": n, "pairs": int(len(ia)),
                     "frames": frames, "warmup": warmup, "distinct_images": len(wl.images), "fps": fps},
        "models": {"stage1": s1_note, "stage2": s2_note, "stage1_threshold": thr},
        "default_config": {"flow": flow_cfg, "stage1_features": stage1.extra["config"]["features"],
                           "stage2_features": stage2.extra["config"]["features"]},
    }


def format_table(report: dict) -> str:
    lines = [f"pairint bench: {report['workload']['source']}, {report['workload']['persons']} persons "
             f"({report['workload']['pairs']} pairs) per frame",
             f"machine: {report['machine']['cpu_model']}, {report['machine']['cpu_cores_usable']} cores, "
             f"torch threads {report['machine']['torch_threads']}, cv2 threads {report['machine']['cv2_threads']}, "
             f"load average at start {_load(report['machine']['load_average_at_start'])}, "
             f"at end {_load(report['machine']['load_average_1m_5m_15m'])}",
             "", f"{'stage':<62} {'median ms':>10} {'p90 ms':>8} {'fps':>8} {'frames':>6}  note", "-" * 120]
    for r in report["rows"]:
        fps = f"{r['fps']:.0f}" if r["fps"] else "-"
        lines.append(f"{r['name']:<62} {r['median_ms']:>10.3f} {r['p90_ms']:>8.3f} {fps:>8} {r['frames']:>6}  {r['note']}")
    lines += ["", f"end-to-end FPS (default config, boxes given): {report['end_to_end_fps']:.1f} "
              f"(median {report['end_to_end_ms_median']:.2f} ms; mean-based {report['end_to_end_fps_mean']:.1f})",
              "end-to-end breakdown (median ms): " + ", ".join(
                  f"{k} {v:.3f}" for k, v in report["end_to_end_stage_ms_median"].items())]
    return "\n".join(lines)


def _load(values) -> str:
    return "/".join(f"{v:.1f}" for v in values) if values else "n/a"


def bench_command(cfg: DictConfig) -> str:
    """``pairint bench``: run, write ``out/bench.json``, return the table."""
    from pairint.io import atomic_write_json
    from pairint.inference.infer import set_threads

    before = set_threads(cfg.threads)
    try:
        load_before = machine_info()["load_average_1m_5m_15m"]  # other work on the machine skews timings
        report = run_bench(cfg)
        report["machine"] = machine_info()
        report["machine"]["load_average_at_start"] = load_before
        report["config"] = OmegaConf.to_container(cfg, resolve=True)
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])
    out = Path(cfg.out)
    atomic_write_json(out / "bench.json", report)
    return format_table(report) + f"\nwrote {out / 'bench.json'}"
