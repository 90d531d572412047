"""The measured rows of ``pairint bench``, one function per row or row family, registered with
:func:`bench_case` in the order they run (``cases=[flow,end_to_end]`` in conf/bench.yaml runs a subset).

A case takes the shared :class:`BenchContext` (config, workload, models and the Pipeline, built on first use)
and returns its rows (:func:`pairint.bench.timing.row`); a case whose part is switched off in the config
returns none. Cases that feed report keys outside the rows (end-to-end FPS, the crowd median) put them in
``ctx.summary``.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from pairint.bench.timing import row, timed_ms
from pairint.bench.workloads import Workload
from pairint.config import conf_dir, load_config, resolved
from pairint.features.appearance import build_backbone, extract_person_features
from pairint.features.flow import FlowConfig, dense_flow
from pairint.features.motion import Stage2FeatureConfig, pair_motion_features
from pairint.features.pair_features import Stage1Featurizer, Stage2Featurizer
from pairint.features.tables import resolve_motion
from pairint.inference.pipeline import Pipeline, pipeline_config
from pairint.models.components import build_network
from pairint.models.checkpoints import CheckpointError, checkpoint_path, load_stage1, load_stage2
from pairint.models.predictors import Stage1Predictor, Stage2Predictor
from pairint.perception.detectors import build_detector
from pairint.perception.iou_tracker import IouTracker

BenchCase = Callable[["BenchContext"], list[dict]]
CASES: dict[str, BenchCase] = {}  # name -> case, in the order they run


def bench_case(name: str) -> Callable[[BenchCase], BenchCase]:
    """Register a case under ``name`` (a ``cases=[...]`` entry); cases run in registration order."""

    def register(case: BenchCase) -> BenchCase:
        if name in CASES:
            raise ValueError(f"bench case {name!r} is registered twice")
        CASES[name] = case
        return case

    return register


def selected_cases(cfg: DictConfig) -> list[str]:
    """``cfg.cases`` (null: every case) as registered names, in run order; an unknown name is an error."""
    wanted = cfg.get("cases")
    if wanted is None:
        return list(CASES)
    wanted = [str(wanted)] if isinstance(wanted, str) else [str(c) for c in wanted]
    unknown = [c for c in wanted if c not in CASES]
    if unknown:
        raise ValueError(f"bench cases={wanted}: unknown {unknown}; known: {list(CASES)}")
    if not wanted:
        raise ValueError(f"bench cases=[]: nothing to measure; known: {list(CASES)}")
    return [c for c in CASES if c in wanted]


# ------------------------------------------------------------------------------------------------- models
def timed_checkpoint(cfg: DictConfig, key: str) -> Path | None:
    """The checkpoint ``cfg[key]`` names (``pretrained``: the shipped one), or None for null (untrained modules,
    timing only). A path that is not a file is an error, not a silent fall back to untrained modules."""
    value = cfg.get(key)
    if value is None or str(value) == "":
        return None
    path = checkpoint_path(value, key)
    if not path.is_file():
        raise CheckpointError(f"{key}={value}: no such checkpoint file (null times untrained modules)")
    return path


def stage1_model(cfg: DictConfig) -> tuple[Stage1Predictor, str]:
    """The configured Stage 1 checkpoint (``stage1``), else (null) an untrained module of conf/stage1.yaml's
    architecture."""
    path = timed_checkpoint(cfg, "stage1")
    if path is not None:
        return load_stage1(path, key="stage1"), f"checkpoint {cfg.stage1}"
    c = load_config("stage1", [])
    in_dim = len(Stage1Featurizer(c.features, c.get("motion_features")).names)
    model = Stage1Predictor(build_network(c.model.net, "model.net", in_dim=in_dim), extras={"config": resolved(c)})
    model.eval()
    return model, "untrained (conf/stage1.yaml architecture; timing only)"


def stage2_model(cfg: DictConfig, backbone: str = "none") -> tuple[Stage2Predictor, str]:
    """The configured Stage 2 checkpoint (``stage2``; no backbone), else (null, or a backbone row) an untrained
    module with ``backbone``."""
    path = timed_checkpoint(cfg, "stage2") if backbone == "none" else None
    if path is not None:
        return load_stage2(path, key="stage2"), f"checkpoint {cfg.stage2}"
    c = load_config("stage2", [f"backbone={backbone}", *[f"backbone.{k}={v}" for k, v in cfg.backbone_overrides.items()]])
    resolve_motion(c)  # as training does: flow motion where the data has frames
    spatial = len(Stage2Featurizer(c.features, c.flow).names)
    person_dim = int(c.backbone.feature_dim or 0)
    net = (build_network(c.model.relation_net, "model.relation_net", person_dim=person_dim, spatial_dim=spatial)
           if person_dim else build_network(c.model.net, "model.net", in_dim=spatial))
    model = Stage2Predictor(net, extras={"config": resolved(c)})
    model.eval()
    return model, f"untrained ({'backbone ' + backbone if person_dim else 'no backbone'}; timing only)"


def flow_config_at(backend: str, scale: float) -> DictConfig:
    """conf/flow/<backend>.yaml at working ``scale``."""
    cfg = OmegaConf.load(conf_dir() / "flow" / f"{backend}.yaml")
    cfg.scale = float(scale)
    return cfg  # type: ignore[return-value]


# ------------------------------------------------------------------------------------------------ context
class BenchContext:
    """What the cases share: the config, the workload and its pair indices, and (built on first use, so a
    subset of cases builds only what it needs) the models, the default-config Pipeline and the Stage 2
    featurizer."""

    def __init__(self, cfg: DictConfig, workload: Workload) -> None:
        self.cfg, self.workload = cfg, workload
        self.frames, self.warmup = int(cfg.frames), int(cfg.warmup)
        self.fps = float(workload.fps)
        self.persons = int(cfg.persons)
        self.ia, self.ib = np.triu_indices(self.persons, k=1)
        self.width, self.height = int(cfg.width), int(cfg.height)
        self.summary: dict = {}  # report keys outside the rows, set by the cases that measure them

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.workload.frame(i)

    def timed(self, fn: Callable[[int], object], frames: int | None = None, warmup: int | None = None) -> np.ndarray:
        return timed_ms(fn, self.frames if frames is None else frames, self.warmup if warmup is None else warmup)

    @property
    def n_distinct(self) -> int:
        """Frames whose per-frame inputs are precomputed (every distinct image the timed loop visits)."""
        return min(len(self.workload.images), self.frames + self.warmup)

    @cached_property
    def stage1(self) -> tuple[Stage1Predictor, str]:
        return stage1_model(self.cfg)

    @cached_property
    def stage2(self) -> tuple[Stage2Predictor, str]:
        return stage2_model(self.cfg)

    @cached_property
    def pipeline_cfg(self) -> DictConfig:
        return pipeline_config(self.cfg)

    @cached_property
    def pipeline(self) -> Pipeline:
        return Pipeline(self.stage1[0], self.stage2[0], self.pipeline_cfg)

    @property
    def flow_config(self) -> dict:
        return self.pipeline.flow_config

    @cached_property
    def stage2_features_cfg(self) -> DictConfig:
        return OmegaConf.create(self.stage2[0].extra["config"]["features"])

    @cached_property
    def stage2_featurizer(self) -> Stage2Featurizer:
        return Stage2Featurizer(self.stage2_features_cfg, OmegaConf.create(self.flow_config))

    def stage1_features(self, i: int) -> np.ndarray:
        """Frame ``i`` through the Pipeline's Stage 1 featurizer (times must increase: reset to replay)."""
        _, boxes, ids = self.frame(i)
        f1 = self.pipeline.stage1_featurizer
        f1.update(i / self.fps, ids, boxes, width=self.width, height=self.height)
        return f1.features(self.ia, self.ib, self.width, self.height, False)

    def stage1_groups(self, x: np.ndarray, ids: np.ndarray, pa: np.ndarray, pb: np.ndarray):
        """Exactly the Pipeline's Stage 1 + grouping."""
        pipe = self.pipeline
        return pipe.grouped(ids, pa, pb, pipe.stage1_probabilities(x))

    def stage2_pair_features(self) -> torch.Tensor:
        """Stage 2 features of every pair of the featurizer's last frame (after the stage2_features case, its
        last timed frame; otherwise the featurizer first sees frames 0 and 1)."""
        f2 = self.stage2_featurizer
        if not f2.has_previous:
            for i in (0, 1):
                img, boxes, ids = self.frame(i)
                f2.update(i / self.fps, ids, boxes, img)
        return torch.from_numpy(f2.features(self.ia, self.ib, self.height))


# -------------------------------------------------------------------------------------------------- cases
@bench_case("flow")
def flow_rows(ctx: BenchContext) -> list[dict]:
    """Dense flow for every backend x working scale of ``flow_grid`` (ego-motion compensation included)."""
    rows = []
    for backend in ctx.cfg.flow_grid.backends:
        for scale in ctx.cfg.flow_grid.scales:
            fcfg = FlowConfig.from_config(flow_config_at(str(backend), float(scale)))  # parsed once, not per call
            ms = ctx.timed(lambda i, fcfg=fcfg: dense_flow(ctx.frame(i)[0], ctx.frame(i + 1)[0], fcfg, ctx.frame(i + 1)[1]))
            rows.append(row(f"flow {backend} x{float(scale):g}", ms, f"compensation={fcfg.compensation}"))
    return rows


@bench_case("stage1_features")
def stage1_features_row(ctx: BenchContext) -> list[dict]:
    ctx.pipeline.stage1_featurizer.reset()
    note = f"features.set={ctx.stage1[0].extra['config']['features']['set']}"
    return [row(f"stage1 features ({len(ctx.ia)} pairs)", ctx.timed(ctx.stage1_features), note)]


@bench_case("stage2_motion_features")
def stage2_motion_features_row(ctx: BenchContext) -> list[dict]:
    """Flow-motion pair features on precomputed flow fields (the flow itself is the flow rows' business)."""
    fields = {i: dense_flow(ctx.frame(i)[0], ctx.frame(i + 1)[0], ctx.flow_config, ctx.frame(i + 1)[1])
              for i in range(ctx.n_distinct)}
    f2cfg = Stage2FeatureConfig.from_config(ctx.stage2_features_cfg)  # parsed once, as a caller in a loop does
    ms = ctx.timed(lambda i: pair_motion_features(fields[i % len(fields)], ctx.frame(i + 1)[1], ctx.ia, ctx.ib,
                                                  1.0 / ctx.fps, ctx.height, f2cfg))
    return [row(f"stage2 flow-motion features ({len(ctx.ia)} pairs, flow given)", ms,
                "pairint.features.motion.pair_motion_features")]


@bench_case("stage2_features")
def stage2_features_row(ctx: BenchContext) -> list[dict]:
    f2, flow, f2cfg = ctx.stage2_featurizer, ctx.flow_config, ctx.stage2_features_cfg

    def features(i):
        img, boxes, ids = ctx.frame(i)
        f2.update(i / ctx.fps, ids, boxes, img)
        return f2.features(ctx.ia, ctx.ib, ctx.height) if f2.has_previous else None

    return [row(f"stage2 features incl. flow ({len(ctx.ia)} pairs)", ctx.timed(features),
                f"flow {flow['backend']} x{flow['scale']:g}, set={f2cfg.set}, motion={f2cfg.motion}")]


@bench_case("stage1")
def stage1_row(ctx: BenchContext) -> list[dict]:
    """Stage 1's network + grouping on the frame's pairs (features precomputed)."""
    ctx.pipeline.stage1_featurizer.reset()  # replay the frames from the start (track histories need increasing times)
    x1 = {i: ctx.stage1_features(i) for i in range(ctx.n_distinct)}
    ms = ctx.timed(lambda i: ctx.stage1_groups(x1[i % len(x1)], ctx.frame(i)[2], ctx.ia, ctx.ib))
    return [row(f"stage1 network + grouping ({len(ctx.ia)} pairs)", ms,
                f"{type(ctx.stage1[0].net).__name__}; {ctx.stage1[1]}")]


@bench_case("stage1_crowd")
def stage1_crowd_rows(ctx: BenchContext) -> list[dict]:
    """Stage 1 + grouping on a ``crowd_persons`` crowd, without and with its features."""
    crowd, w, h = int(ctx.cfg.crowd_persons), ctx.width, ctx.height
    rng = np.random.default_rng(int(ctx.cfg.seed))
    ca, cb = np.triu_indices(crowd, k=1)
    cboxes = np.stack([rng.uniform(0, w - 30, crowd), rng.uniform(0, h - 80, crowd),
                       rng.uniform(15, 30, crowd), rng.uniform(40, 80, crowd)], 1)
    cids = np.arange(1, crowd + 1)
    s1cfg = ctx.stage1[0].extra["config"]
    motion = s1cfg.get("motion_features")
    cf1 = Stage1Featurizer(OmegaConf.create(s1cfg["features"]), OmegaConf.create(motion) if motion else None)
    cf1.update(0.0, cids, cboxes, width=w, height=h)
    cx = cf1.features(ca, cb, w, h, False)
    ms = ctx.timed(lambda i: ctx.stage1_groups(cx, cids, ca, cb))
    met = "met" if float(np.median(ms)) < 1.0 else "MISSED"
    net = row(f"stage1 network + grouping ({crowd} persons, {len(ca)} pairs)", ms,
              f"target < 1 ms: {met} ({type(ctx.stage1[0].net).__name__})")

    def with_features(i):
        cf1.update(float(i + 1), cids, cboxes, width=w, height=h)
        return ctx.stage1_groups(cf1.features(ca, cb, w, h, False), cids, ca, cb)

    ctx.summary["stage1_crowd_ms_median"] = net["median_ms"]
    return [net, row(f"stage1 features + network + grouping ({crowd} persons, {len(ca)} pairs)",
                     ctx.timed(with_features), "")]


@bench_case("stage2")
def stage2_row(ctx: BenchContext) -> list[dict]:
    """Stage 2 on every pair of the frame (worst case: all of them together)."""
    x2 = ctx.stage2_pair_features()
    return [row(f"stage2 MLP, no backbone ({len(ctx.ia)} pairs)",
                ctx.timed(lambda i: ctx.pipeline.stage2_probabilities(x2)), ctx.stage2[1])]


@bench_case("stage2_backbone")
def stage2_backbone_row(ctx: BenchContext) -> list[dict]:
    """Stage 2 with the ``backbone_name`` appearance backbone on every person crop (none: no row)."""
    name = ctx.cfg.get("backbone_name")
    if not name or str(name) == "none":
        return []
    x2 = ctx.stage2_pair_features()
    model, note = stage2_model(ctx.cfg, str(name))
    bb = build_backbone(model.extra["config"]["backbone"])
    batch = int(model.extra["config"]["backbone"].get("batch_size") or 64)
    ia, ib = ctx.ia, ctx.ib

    def with_backbone(i):
        img, boxes, _ = ctx.frame(i)
        feats = torch.from_numpy(extract_person_features(bb, [(img, boxes)], batch))
        with torch.inference_mode():
            return torch.softmax(model(x2, feats[ia], feats[ib]), -1)

    weights = "random weights (backbone.pretrained=false)" if bb.weights_source == "random" else bb.weights_source
    ms = ctx.timed(with_backbone, min(ctx.frames, int(ctx.cfg.backbone_frames)), min(ctx.warmup, 3))
    return [row(f"stage2 with backbone {bb.name} ({ctx.persons} crops {bb.input_size[1]}px + {len(ia)} pairs)", ms,
                f"{weights}; {note}")]


@bench_case("detector")
def detector_row(ctx: BenchContext) -> list[dict]:
    """The configured person detector on the full frame (``~detector``: no row)."""
    dcfg = ctx.cfg.get("detector")
    if not dcfg:
        return []
    det = build_detector(dcfg)
    ms = ctx.timed(lambda i: det.detect(ctx.frame(i)[0]), min(ctx.frames, int(ctx.cfg.detector_frames)),
                   min(ctx.warmup, 2))
    return [row(f"detector {dcfg.name} ({ctx.width}x{ctx.height}, upscale {dcfg.get('upscale', 1)})", ms, "")]


@bench_case("tracker")
def tracker_row(ctx: BenchContext) -> list[dict]:
    tracker = IouTracker.from_config(ctx.pipeline_cfg.tracker)
    return [row(f"tracker ({ctx.persons} boxes)", ctx.timed(lambda i: tracker.update(ctx.frame(i)[1], i / ctx.fps)), "")]


@bench_case("end_to_end")
def end_to_end_row(ctx: BenchContext) -> list[dict]:
    """The whole Pipeline step with boxes and ids given, default configuration; its median is the report's
    ``end_to_end_fps``, its per-stage timings the breakdown."""
    pipe = ctx.pipeline
    pipe.reset()
    results = []

    def step(i):
        img, boxes, ids = ctx.frame(i)
        results.append(pipe.step(img, boxes, ids, time=i / ctx.fps))

    ms = ctx.timed(step)
    kept = results[ctx.warmup:]
    together = float(np.mean([sum(p.together for p in r.pairs) for r in kept]))
    breakdown: dict[str, list[float]] = {}
    for r in kept:
        for k, v in r.timings.items():
            breakdown.setdefault(k, []).append(v)
    flow = ctx.flow_config
    e2e = row("end to end: Pipeline.step, boxes given", ms,
              f"flow {flow['backend']} x{flow['scale']:g}; {together:.1f} together-pairs/frame typed")
    ctx.summary.update({
        "end_to_end_fps": e2e["fps"],
        "end_to_end_fps_mean": 1000.0 / e2e["mean_ms"],
        "end_to_end_ms_median": e2e["median_ms"],
        "end_to_end_stage_ms_median": {k: float(np.median(v)) for k, v in sorted(breakdown.items())},
    })
    return [e2e]
