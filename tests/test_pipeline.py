"""Streaming Pipeline (robots), stable group ids, drawing, and `pairint infer` on videos, frame folders, box files
and the HOG detector (PETS 2009 when ../shared/data is there)."""

from __future__ import annotations

import json
import re
import os
import tracemalloc
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.sparse.csgraph import connected_components

from pairint.cli import main
from pairint.config import load_config
from pairint.data.readers import load_scenes
from pairint.data.schema import INTERACTION_TYPES, DataError
from pairint.data.video import FrameReader
from pairint.inference.infer import infer_command
from pairint.inference.pipeline import Pipeline, default_pipeline_config, pipeline_config
from pairint.models.checkpoints import CheckpointError, load_stage1, load_stage2
from pairint.inference.results import FrameResult, GroupIds, GroupResult, PairResult
from pairint.inference.viz import FrameDrawer
from tests.conftest import fast_training

REPO = Path(__file__).resolve().parents[1]
PETS = (REPO / ".." / "shared" / "data" / "pets2009").resolve()
DEMO_STAGE1 = REPO / "runs" / "demo" / "stage1" / "best.ckpt"
DEMO_STAGE2 = REPO / "runs" / "demo" / "stage2" / "best.ckpt"


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """As `pairint infer` pins it (conf/infer.yaml threads.torch): tiny networks, no thread wake-ups."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def models(tiny_demo, tmp_path_factory) -> tuple[Path, Path]:
    """Stage 1 and Stage 2 (flow motion, no backbone) trained for seconds on the tiny demo set, once."""
    tmp = tmp_path_factory.mktemp("pipeline-models")
    cwd = os.getcwd()
    os.chdir(tmp)
    try:
        assert main(["train", "stage1", *tiny_demo, *fast_training(tmp / "s1")]) == 0
        s1 = tmp / "s1" / "run" / "best.ckpt"
        assert main(["train", "stage2", *tiny_demo, *fast_training(tmp / "s2")]) == 0
    finally:
        os.chdir(cwd)
    return s1, tmp / "s2" / "run" / "best.ckpt"


@pytest.fixture(scope="session")
def demo_scene(tiny_demo):
    """The tiny demo's test scene with its frames in memory: (scene, [images])."""
    data = load_config("stage1", tiny_demo).data
    scene = load_scenes(data, "test")[0]
    with FrameReader(scene) as reader:
        images = [reader.image(f) for f in scene.frames]
    return scene, images


def components(ids: list[int], pairs: list[PairResult]) -> list[set[int]]:
    """Connected components of the together-pairs, computed independently of pairint.data.grouping."""
    pos = {t: i for i, t in enumerate(ids)}
    n = len(ids)
    adj = np.zeros((n, n), bool)
    for p in pairs:
        if p.together:
            adj[pos[p.track_a], pos[p.track_b]] = True
    _, lab = connected_components(adj, directed=False)
    comps: dict[int, set[int]] = {}
    for t, lab_i in zip(ids, lab):
        comps.setdefault(int(lab_i), set()).add(t)
    return [c for c in comps.values() if len(c) >= 2]


# ------------------------------------------------------------------------------------------- streaming
def test_step_scores_every_pair_groups_the_together_ones_and_types_them(models, demo_scene):
    scene, images = demo_scene
    pipe = Pipeline.from_checkpoints(*models, threshold=0.3)
    typed_frames = 0
    for k, (frame, img) in enumerate(zip(scene.frames, images)):
        res = pipe.step(img, frame.boxes(), frame.track_ids(), time=frame.time)
        ids = sorted(frame.track_ids().tolist())
        n = len(ids)
        assert res.track_ids.tolist() == ids
        assert len(res.pairs) == n * (n - 1) // 2
        assert all(p.track_a < p.track_b for p in res.pairs)
        assert all(0.0 <= p.probability <= 1.0 and p.together == (p.probability >= 0.3) for p in res.pairs)
        assert sorted(map(sorted, components(ids, res.pairs))) == sorted(g.members for g in res.groups)
        assert len({g.group_id for g in res.groups}) == len(res.groups)
        for p in res.pairs:
            if k == 0 or not p.together:  # flow features need a previous frame; only together-pairs get typed
                assert p.type is None and p.type_probabilities is None
            else:
                assert p.type in INTERACTION_TYPES
                assert sum(p.type_probabilities.values()) == pytest.approx(1.0, abs=1e-5)
                assert p.type == max(p.type_probabilities, key=p.type_probabilities.get)
        for g in res.groups:
            inside = [p for p in res.pairs if p.type and p.track_a in g.members and p.track_b in g.members]
            if inside:
                votes = [p.type for p in inside]
                best = max(votes.count(t) for t in INTERACTION_TYPES)
                assert g.type == next(t for t in INTERACTION_TYPES if votes.count(t) == best)  # ties: lowest index
                typed_frames += 1
        assert res.timings["total"] > 0 and {"stage1", "stage1_features", "grouping"} <= set(res.timings)
        record = json.loads(json.dumps(res.to_record()))
        assert [g["members"] for g in record["groups"]] == [[int(m) for m in g.members] for g in res.groups]
    assert typed_frames > 0


def test_a_stream_of_an_average_linkage_model_puts_together_the_pairs_of_one_group(models, demo_scene, tmp_path):
    """A Stage 1 checkpoint chosen with grouping=average: on every frame of a real scene the stream's together
    pairs are the pairs of one group of a plain average-linkage agglomeration of its probabilities, and its
    groups those groups."""
    import torch

    from tests.test_linkage import naive_average_linkage

    ckpt = torch.load(models[0], map_location="cpu", weights_only=True)
    ckpt["pairint"]["temporal"]["grouping"] = "average"
    linked = tmp_path / "average.ckpt"
    torch.save(ckpt, linked)
    scene, images = demo_scene
    pipe = Pipeline.from_checkpoints(linked, models[1], threshold=0.3)
    differs = 0
    for frame, img in zip(scene.frames, images):
        res = pipe.step(img, frame.boxes(), frame.track_ids(), time=frame.time)
        ids = res.track_ids.tolist()
        pos = {t: i for i, t in enumerate(ids)}
        p = np.zeros((len(ids), len(ids)))
        for r in res.pairs:
            p[pos[r.track_a], pos[r.track_b]] = p[pos[r.track_b], pos[r.track_a]] = r.probability
        groups = naive_average_linkage(len(ids), p, 0.3)
        label = {i: g for g, members in enumerate(groups) for i in members}
        assert [r.together for r in res.pairs] == [label[pos[r.track_a]] == label[pos[r.track_b]] for r in res.pairs]
        assert sorted(g.members for g in res.groups) == sorted(sorted(ids[i] for i in g) for g in groups if len(g) >= 2)
        differs += any(r.together != (r.probability >= 0.3) for r in res.pairs)
    assert differs > 0  # frames where average linkage is not the components of the pairs above 0.3


def test_type_every_pair_scores_the_apart_pairs_and_leaves_the_stream_as_it_was(models, demo_scene):
    import torch

    scene, images = demo_scene
    runs, batches = [], []
    for every in (False, True):
        pipe = Pipeline.from_checkpoints(*models, threshold=0.3, type_smoothing_s=0.5, type_every_pair=every)
        seen = []
        scored = pipe.stage2_probabilities

        def recording(x, a=None, b=None, scored=scored, seen=seen):
            seen.append(x.clone())
            return scored(x, a, b)

        pipe.stage2_probabilities = recording
        runs.append([pipe.step(img, f.boxes(), f.track_ids(), time=f.time) for f, img in zip(scene.frames, images)])
        batches.append(seen)
    # the stream's batches reach the network as they were, each on its own: float32 products depend on the
    # batch (the shipped Stage 2 gives up to 4e-8 apart for 3 rows alone or among 200), so scoring the together
    # pairs among the apart ones would change the stream's output. (Two runs' features themselves can differ by
    # a float32 step, 6e-8, from the memory alignment of numpy's reductions: close, not equal.)
    assert len(batches[1]) == 2 * len(batches[0]) > 0  # each frame: the stream's batch, then the apart pairs'
    for plain_batch, every_batch in zip(batches[0], batches[1][0::2]):
        assert plain_batch.shape == every_batch.shape
        torch.testing.assert_close(every_batch, plain_batch, atol=1e-6, rtol=1e-6)
    apart_typed = 0
    for plain_frame, every_frame in zip(*runs):
        for p, q in zip(plain_frame.pairs, every_frame.pairs):
            # the same up to the 1e-16 that an input's memory alignment can make in a float32 product
            assert (p.probability, p.together, p.type) == (q.probability, q.together, q.type)
            if p.type_probabilities is not None:
                assert q.type_probabilities == pytest.approx(p.type_probabilities, rel=1e-9, abs=1e-12)
            assert (p.frame_type_probabilities is not None) == (p.type is not None)
            if plain_frame.index > 0:  # flow needs a previous frame
                assert q.frame_type_probabilities is not None
                apart_typed += not q.together
        assert [g.to_record() for g in plain_frame.groups] == [g.to_record() for g in every_frame.groups]
    assert apart_typed > 0


def test_a_robots_epoch_clock_gives_the_stream_of_a_clock_from_zero(models, demo_scene):
    """Stamps in seconds since 1970 (float64 steps of 2.4e-7 s) against the same frames timed from 0: the same
    tracks, pairs, groups and types; probabilities within what 1e-7 s does to a speed."""
    scene, images = demo_scene
    runs = []
    for offset in (0.0, 1.7e9):
        pipe = Pipeline.from_checkpoints(*models, threshold=0.3, type_smoothing_s=0.5, group_memory_s=0.2,
                                         tracker={"confirm_hits": 2, "max_coast_s": 0.2})
        runs.append([pipe.step(img, f.boxes(), None, time=offset + f.time) for f, img in zip(scene.frames, images)])
    assert any(r.groups for r in runs[0])
    for a, b in zip(*runs):
        assert a.track_ids.tolist() == b.track_ids.tolist()
        assert [(p.track_a, p.track_b, p.together, p.type) for p in a.pairs] == \
               [(p.track_a, p.track_b, p.together, p.type) for p in b.pairs]
        np.testing.assert_allclose([p.probability for p in a.pairs], [p.probability for p in b.pairs], atol=1e-4)
        assert [(g.group_id, g.members) for g in a.groups] == [(g.group_id, g.members) for g in b.groups]


def test_threshold_extremes_put_everyone_together_or_no_one(models, demo_scene):
    scene, images = demo_scene
    frame = next(f for f in scene.frames if len(f.persons) >= 3)
    img = images[scene.frames.index(frame)]
    everyone = Pipeline.from_checkpoints(models[0], threshold=0.0).step(img, frame.boxes(), frame.track_ids(), 0.0)
    assert [g.members for g in everyone.groups] == [sorted(frame.track_ids().tolist())]
    assert everyone.groups[0].type is None  # no Stage 2 model given
    no_one = Pipeline.from_checkpoints(models[0], threshold=1.0).step(img, frame.boxes(), frame.track_ids(), 0.0)
    assert no_one.groups == [] and not any(p.together for p in no_one.pairs)


def test_group_keeps_its_id_across_frames_in_the_pipeline(models, demo_scene):
    scene, images = demo_scene
    pipe = Pipeline.from_checkpoints(models[0], threshold=0.0, group_memory_s=0.0)
    ids = set()
    for frame, img in zip(scene.frames, images):
        if len(frame.persons) >= 2:
            ids.update(g.group_id for g in pipe.step(img, frame.boxes(), frame.track_ids(), frame.time).groups)
    # everyone is one group each frame, and the members overlap from frame to frame: one id
    assert ids == {"g1"}


def test_streaming_state_and_memory_stay_bounded(models):
    pipe = Pipeline.from_checkpoints(*models, smoothing_s=0.5, type_smoothing_s=0.5, threshold=0.2,
                                     group_memory_s=0.3)
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (144, 192, 3), dtype=np.uint8)
    sizes = []
    mem = []
    tracemalloc.start()
    try:
        for t in range(360):
            base = (t // 7) * 4  # every 7 frames four new persons replace the old ones, so ids never repeat
            ids = np.arange(base, base + 4)
            boxes = np.stack([20 + 30 * np.arange(4) + (t % 7), np.full(4, 40.0), np.full(4, 15.0), np.full(4, 45.0)], 1)
            pipe.step(img, boxes, ids, time=t / 10)
            sizes.append(pipe.state_size())
            if t in (120, 359):
                mem.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    for key in sizes[0]:
        early = max(s[key] for s in sizes[:180])
        late = max(s[key] for s in sizes[180:])
        assert late <= early, f"{key} grew from {early} to {late}"
    # 6 pairs a frame, forgotten 0.5 s (5 frames) after they were last seen: this cohort's and the last one's
    assert max(s["smoothed_pairs"] for s in sizes) <= 12 and max(s["smoothed_typed_pairs"] for s in sizes) <= 12
    assert max(s["group_ids"] for s in sizes) <= 4
    assert mem[1] - mem[0] < 1_000_000, f"memory grew by {mem[1] - mem[0]} bytes over 240 frames"


def test_boxes_without_ids_are_tracked(models, demo_scene):
    scene, images = demo_scene
    pipe = Pipeline.from_checkpoints(models[0], tracker={"confirm_hits": 2})
    frames = [f for f in scene.frames if len(f.persons) >= 2][:4]
    out = [pipe.step(images[scene.frames.index(f)], f.boxes(), None, f.time) for f in frames]
    assert len(out[0].track_ids) == 0  # tentative on the first frame
    assert "tracking" in out[1].timings
    for k in (1, 2, 3):  # confirmed from the second frame on, one track per person
        assert len(out[k].track_ids) == len(frames[k].persons)
        if set(frames[k].track_ids().tolist()) == set(frames[1].track_ids().tolist()):
            assert out[k].track_ids.tolist() == out[1].track_ids.tolist()  # same people, same ids


def test_stage2_with_an_appearance_backbone_types_the_together_pairs(models, demo_scene):
    from pairint.config import resolved
    from pairint.models.stage2_module import Stage2Module
    from pairint.models.checkpoints import load_stage1
    from pairint.models.components import build_network
    from pairint.tasks.stage2 import resolve_motion

    c2 = load_config("stage2", ["backbone=mobilenetv3", "backbone.pretrained=false", "features=geometry"])
    resolve_motion(c2)
    net = build_network(c2.model.relation_net, person_dim=int(c2.backbone.feature_dim), spatial_dim=5,
                        hidden_dims=[64, 32, 16])
    stage2 = Stage2Module(net=net)
    stage2.extra = {"config": resolved(c2)}
    pcfg = load_config("infer").pipeline
    pcfg.threshold = 0.0
    pipe = Pipeline(load_stage1(models[0]), stage2, pcfg)
    scene, images = demo_scene
    frame = next(f for f in scene.frames if len(f.persons) >= 2)
    res = pipe.step(images[scene.frames.index(frame)], frame.boxes(), frame.track_ids(), 0.0)
    assert all(p.type in INTERACTION_TYPES for p in res.pairs)  # geometry needs no previous frame
    assert res.timings["appearance"] > 0 and res.groups[0].type in INTERACTION_TYPES


def test_frames_with_nobody_or_one_person_give_no_pairs(models):
    pipe = Pipeline.from_checkpoints(*models)
    img = np.zeros((60, 80, 3), np.uint8)
    for t, (boxes, ids) in enumerate([(np.zeros((0, 4)), []), ([[5, 5, 10, 30]], [4]), (np.zeros((0, 4)), None)]):
        res = pipe.step(img, boxes, ids, time=t * 0.1)
        assert res.pairs == [] and res.groups == [] and len(res.track_ids) == len(ids or [])


def test_frame_counted_settings_get_their_seconds_names(models):
    from pairint.config import load_config

    for old, new in (("pipeline.group_memory_frames=5", "pipeline.group_memory_s"),
                     ("pipeline.tracker.max_misses=5", "pipeline.tracker.max_coast_s")):
        with pytest.raises(ValueError, match=f"was renamed: use {new} \\(seconds\\)"):
            load_config("infer", [old])
    with pytest.raises(ValueError, match="pipeline.group_memory_frames was renamed: use pipeline.group_memory_s"):
        Pipeline.from_checkpoints(models[0], group_memory_frames=5)
    with pytest.raises(ValueError, match="pipeline.tracker.max_misses was renamed: use pipeline.tracker.max_coast_s"):
        Pipeline.from_checkpoints(models[0], tracker={"max_misses": 5})
    with pytest.raises(ValueError, match=r"features.hfov_deg=180.0 must be"):
        load_config("stage1", ["features.hfov_deg=180.0"])


def test_a_checkpoint_saved_mid_training_is_refused_naming_the_finished_one(models):
    # OUT/checkpoints/{best,last}.ckpt hold an epoch's weights without the run's config, threshold,
    # calibration or window: scored as a model, they ran another feature set at threshold 0.5, uncalibrated
    from pairint.models.checkpoints import CheckpointError, load_stage1, load_stage2

    for final, load in zip(models, (load_stage1, load_stage2)):
        for epoch_file in (final.parent / "checkpoints").glob("*.ckpt"):
            with pytest.raises(CheckpointError, match=r"checkpoints/\w+\.ckpt: a checkpoint Lightning saved "
                                                      r"during training.*OUT/best.ckpt"):
                load(epoch_file)
            assert load(epoch_file, epoch_state=True).training is False  # a fold's raw probabilities read it
        assert load(final).training is False
    assert [len(list((m.parent / "checkpoints").glob("*.ckpt"))) for m in models] == [2, 2]  # best and last each


def test_a_missing_checkpoint_is_named_by_the_argument_it_was_given_as(models, tmp_path):
    from pairint.models.checkpoints import CheckpointError

    missing = tmp_path / "nope" / "s2.ckpt"
    with pytest.raises(CheckpointError, match=rf"^stage2_path={re.escape(str(missing))}: no such file"):
        Pipeline.from_checkpoints(models[0], missing)
    with pytest.raises(CheckpointError, match=r"^stage1_path="):
        Pipeline.from_checkpoints(missing)


def test_bad_stream_input_is_refused(models):
    pipe = Pipeline.from_checkpoints(models[0])
    img = np.zeros((50, 60, 3), np.uint8)
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        pipe.step(img, np.zeros((2, 3)), [1, 2])
    with pytest.raises(ValueError, match="2 track ids for 1 boxes"):
        pipe.step(img, [[0, 0, 5, 10]], [1, 2])
    with pytest.raises(ValueError, match="duplicate"):
        pipe.step(img, [[0, 0, 5, 10], [9, 0, 5, 10]], [3, 3])
    with pytest.raises(ValueError, match=r"track id -1: ids must be >= 0.*pass track_ids=None"):  # a det.txt's ids
        pipe.step(img, [[0, 0, 5, 10], [9, 0, 5, 10]], [-1, -1])
    with pytest.raises(ValueError, match="uint8"):
        pipe.step(img.astype(np.float32), [[0, 0, 5, 10]], [1])
    pipe.step(img, [[0, 0, 5, 10]], [1], time=2.0)
    with pytest.raises(ValueError, match="not after the previous frame's 2 s"):
        pipe.step(img, [[0, 0, 5, 10]], [1], time=1.0)
    with pytest.raises(ValueError, match=r"frame \d+: ego pose must be \(x, y, yaw\)"):
        pipe.step(img, [[0, 0, 5, 10]], [1], time=3.0, ego_pose=(1.0, 2.0))
    with pytest.raises(ValueError, match="ego pose .* not finite"):
        pipe.step(img, [[0, 0, 5, 10]], [1], time=3.0, ego_pose=(1.0, float("nan"), 0.0))
    with pytest.raises(ValueError, match="unknown settings"):
        Pipeline.from_checkpoints(models[0], thresold=0.5)
    for focal in (0, -500.0, "wide"):
        with pytest.raises(ValueError, match="focal_px"):
            Pipeline.from_checkpoints(models[0], focal_px=focal)
    with pytest.raises(CheckpointError, match=r"no/such.ckpt: no such file"):
        Pipeline.from_checkpoints("no/such.ckpt")


def test_under_skip_a_glitch_of_odometry_is_an_unknown_pose_not_a_stop(models):
    pipe = Pipeline.from_checkpoints(models[0], invalid="skip")
    img = np.zeros((50, 60, 3), np.uint8)
    boxes = [[0, 0, 5, 10], [9, 0, 5, 10]]
    pipe.step(img, boxes, [1, 2], time=0.0, ego_pose=(0.0, 0.0, 0.0))
    result = pipe.step(img, boxes, [1, 2], time=0.1, ego_pose=(0.0, float("nan"), 0.0))
    assert result.track_ids.tolist() == [1, 2] and not result.dropped
    assert pipe.skipped_counts == {"ego poses that are not finite or out of range (taken as unknown)": 1}
    with pytest.raises(ValueError, match="ego pose must be"):  # not three numbers: the caller's bug, said
        pipe.step(img, boxes, [1, 2], time=0.2, ego_pose=(1.0, 2.0))


def test_a_change_of_image_size_mid_stream_is_a_new_view_not_motion():
    # five people standing still; at 1.5 s the frames (and boxes) double in size: read in the old image's
    # pixels, their histories would make them walk at the speed cap. Afresh, they stand as after a reset
    persons = np.array([[100, 200, 48, 120], [160, 205, 48, 125], [400, 150, 30, 80], [500, 260, 60, 160],
                        [250, 180, 40, 100]], float)

    def speeds(reset_at_switch: bool) -> list[float]:
        pipe = Pipeline.from_pretrained(threshold=0.0)
        col = pipe.stage2_featurizer.names.index("ground_speed_mps_max")
        inner, seen = pipe.stage2_featurizer.features, []
        pipe.stage2_featurizer.features = lambda *a: seen.append(inner(*a)[:, col].max()) or inner(*a)
        rng = np.random.default_rng(0)
        for k in range(30):
            scale = 1 if k < 15 else 2
            if k == 15 and reset_at_switch:
                pipe.reset()
            boxes = persons * scale + rng.normal(0, 0.3, persons.shape) * scale
            pipe.step(np.zeros((480 * scale, 640 * scale, 3), np.uint8), boxes, [1, 2, 3, 4, 5], time=0.1 * k)
        return seen

    kept, reset = speeds(False), speeds(True)
    assert max(kept[15:]) < 0.2 and kept == reset


# ------------------------------------------------------------------------------------------- group ids
def test_group_ids_follow_member_overlap():
    gids = GroupIds(memory_s=0.1)
    a, b = gids.assign([{1, 2}, {5, 6}], 0.0)
    assert (a, b) == ("g1", "g2")
    assert gids.assign([{5, 6}, {1, 2}], 0.1) == ["g2", "g1"]  # order does not matter
    assert gids.assign([{1, 2, 3}, {5, 6}], 0.2) == ["g1", "g2"]  # someone joins
    assert gids.assign([{2, 3}, {6, 7}], 0.3) == ["g1", "g2"]  # members change but overlap
    # split: the part sharing more members keeps the id, the rest is a new group
    assert gids.assign([{2, 3, 8, 9}, {6, 7}], 0.4) == ["g1", "g2"]
    assert gids.assign([{8}, {2, 3, 9}, {6, 7}], 0.5) == ["g3", "g1", "g2"]
    # merge: the merged group keeps the id of the one it shares most with
    assert gids.assign([{2, 3, 9, 6}, {7}], 0.6) == ["g1", "g2"]
    tie = GroupIds(memory_s=0.0)
    tie.assign([{3, 4}], 0.0)
    assert tie.assign([{1, 2}, {3, 4}], 0.1) == ["g2", "g1"]
    assert tie.assign([{1, 2, 3, 4}], 0.2) == ["g1"]  # two members from each: the older group's id


@pytest.mark.parametrize("fps", [5.0, 30.0])
def test_vanished_group_keeps_its_id_only_within_the_memory_in_seconds(fps):
    gids = GroupIds(memory_s=0.4)
    frame = iter(range(10_000))

    def at(groups):
        return gids.assign(groups, next(frame) / fps)

    assert at([{1, 2}]) == ["g1"]
    for _ in range(round(0.4 * fps) - 1):
        at([])
    assert at([{1, 2}]) == ["g1"]  # back 0.4 s after it was last seen (2 frames at 5 fps, 12 at 30): remembered
    for _ in range(round(0.4 * fps)):
        at([])
    assert at([{1, 2}]) == ["g2"]  # back one frame later than that: a new group
    assert len(gids) == 1
    assert gids.assign([{1, 2}], 100.0) == ["g2"]  # the previous frame's group, however long the gap
    gids.reset()
    assert gids.assign([{1, 2}], 0.0) == ["g3"]  # a new sequence: a new group, and no id given out twice
    with pytest.raises(ValueError):
        GroupIds(memory_s=-1)


# ------------------------------------------------------------------------------------------------ viz
def test_drawing_uses_the_type_colours():
    cfg = load_config("infer").viz
    img = np.zeros((120, 160, 3), np.uint8)
    res = FrameResult(0, 0.0, np.array([1, 2, 3]), np.array([[10, 20, 20, 50], [40, 20, 20, 50], [120, 20, 20, 50]], float),
                      [PairResult(1, 2, 0.9, True, "walking", {"walking": 0.8, "standing": 0.1, "sitting": 0.1}),
                       PairResult(1, 3, 0.1, False), PairResult(2, 3, 0.1, False)],
                      [GroupResult("g1", [1, 2], "walking", {"walking": 0.8, "standing": 0.1, "sitting": 0.1})])
    cfg.legend = False
    drawer = FrameDrawer(cfg)
    for _ in range(int(cfg.type_hold_frames)):  # a type is drawn once it has held this many frames
        canvas = drawer.draw(img, res)
    assert canvas.shape == img.shape and not img.any()  # the input is left as it was
    walking = np.all(canvas == np.array(cfg.colors.walking, np.uint8), axis=2)
    white = np.all(canvas == np.array(cfg.person_color, np.uint8), axis=2)
    assert walking[15:80, 5:70].sum() > 100  # the group's boxes, edge and outline
    assert white[15:75, 115:145].sum() > 50 and not walking[15:75, 115:145].any()  # the loner in person colour
    cfg.legend = True
    legend_drawer = FrameDrawer(cfg)
    for _ in range(int(cfg.type_hold_frames)):
        with_legend = legend_drawer.draw(np.zeros((300, 400, 3), np.uint8), res)
    for kind in INTERACTION_TYPES:  # a swatch per type in the legend (top left)
        assert np.all(with_legend[:150, :40] == np.array(cfg.colors[kind], np.uint8), axis=2).sum() > 20


def test_a_group_across_a_panoramas_seam_is_drawn_the_short_way_round():
    cfg = load_config("infer").viz
    cfg.legend = False
    img = np.zeros((160, 1280, 3), np.uint8)
    # person 1 at the right edge, person 2 15 px further on, past the seam at the left edge
    res = FrameResult(0, 0.0, np.array([1, 2]), np.array([[1230, 40, 40, 100], [5, 40, 40, 100]], float),
                      [PairResult(1, 2, 0.9, True)], [GroupResult("g1", [1, 2], None, None)])
    drawn = {}
    for panoramic in (False, True):
        canvas = FrameDrawer(cfg, panoramic=panoramic).draw(img, res)
        drawn[panoramic] = np.flatnonzero(canvas[60:120].any(axis=(0, 2)))  # columns drawn over the persons
    assert len(drawn[False]) > 1000  # an ordinary image's outline and edge span the whole width between them
    assert len(drawn[True]) < 200 and drawn[True].min() == 0 and drawn[True].max() == 1279  # both edges, not between
    assert not np.any((drawn[True] > 200) & (drawn[True] < 1100))


# ---------------------------------------------------------------------------------------------- infer
def write_inputs(scene, images, folder: Path) -> tuple[Path, Path, Path]:
    """The scene as an mp4 video, a folder of PNG frames and a MOT track file (frames 1-based)."""
    folder.mkdir(parents=True, exist_ok=True)
    video = folder / "clip.mp4"
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (w, h))
    frames_dir = folder / "frames"
    frames_dir.mkdir()
    rows = []
    for k, (frame, img) in enumerate(zip(scene.frames, images)):
        writer.write(img)
        cv2.imwrite(str(frames_dir / f"frame{k}.png"), img)
        for p in frame.persons:
            rows.append(f"{k + 1},{p.track_id},{','.join(repr(float(v)) for v in p.box)},1")  # boxes to the last bit
    writer.release()
    mot = folder / "clip.txt"
    mot.write_text("\n".join(rows) + "\n")
    return video, frames_dir, mot


def test_infer_writes_video_jsonl_and_summary(models, demo_scene, tmp_path):
    scene, images = demo_scene
    video, frames_dir, mot = write_inputs(scene, images, tmp_path / "in")
    s1, s2 = models
    summary = infer_command(load_config("infer", [f"input={video}", f"boxes={mot}", f"out={tmp_path / 'out'}",
                                                  f"stage1={s1}", f"stage2={s2}", "progress=false"]))
    n = len(scene.frames)
    assert summary["frames"] == n and summary["fps_video"] == 10.0 and summary["fps_measured"] > 0
    assert summary["persons"] == len({p.track_id for f in scene.frames for p in f.persons})
    lines = (tmp_path / "out" / "frames.jsonl").read_text().splitlines()
    assert len(lines) == n
    recs = [json.loads(line) for line in lines]
    for rec, frame in zip(recs, scene.frames):
        assert sorted(p["id"] for p in rec["persons"]) == sorted(frame.track_ids().tolist())
        assert len(rec["pairs"]) == len(frame.persons) * (len(frame.persons) - 1) // 2
        for g in rec["groups"]:
            assert isinstance(g["group_id"], str) and all(isinstance(m, int) for m in g["members"])
    assert summary["groups_seen"] == len({g["group_id"] for r in recs for g in r["groups"]})
    assert sum(summary["group_type_counts"].values()) == sum(len(r["groups"]) for r in recs)
    saved = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert saved["frames"] == n and "running" not in saved
    cap = cv2.VideoCapture(str(tmp_path / "out" / "annotated.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == n
    assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == images[0].shape[1::-1]
    cap.release()
    # the frames folder gives the same Stage 1 probabilities (boxes and times only; the video is lossy)
    summary2 = infer_command(load_config("infer", [f"input={frames_dir}", f"boxes={mot}", f"out={tmp_path / 'out2'}",
                                                   f"stage1={s1}", "stage2=null", "fps=10", "write_video=false",
                                                   "progress=false", "max_frames=4"]))
    assert summary2["frames"] == 4 and not (tmp_path / "out2" / "annotated.mp4").exists()
    recs2 = [json.loads(line) for line in (tmp_path / "out2" / "frames.jsonl").read_text().splitlines()]
    np.testing.assert_allclose([p["probability"] for r in recs[:4] for p in r["pairs"]],
                               [p["probability"] for r in recs2 for p in r["pairs"]], atol=1e-6)
    infer_command(load_config("infer", [f"input={frames_dir}", f"boxes={mot}", f"out={tmp_path / 'out3'}",
                                        f"stage1={s1}", "stage2=null", "fps=10", "write_video=false",
                                        "progress=false", "start_frame=2", "max_frames=2"]))
    recs3 = [json.loads(line) for line in (tmp_path / "out3" / "frames.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in recs] == list(range(n)) and [r["frame"] for r in recs3] == [2, 3]  # input positions
    assert [p["id"] for p in recs3[0]["persons"]] == [p["id"] for p in recs[2]["persons"]]


def test_stage_times_give_the_medians_and_means_of_every_frame_in_bounded_memory():
    from pairint.inference.infer import StageTimes

    rng = np.random.default_rng(0)
    times = StageTimes()
    exact: dict[str, list[float]] = {"total": [], "stage2": [], "flow": []}
    for k in range(5001):
        frame = {"total": float(rng.lognormal(1.0, 0.8))}
        if k % 3 == 0:  # run on every third frame only: 0 ms on the others
            frame["stage2"] = float(rng.lognormal(-1.0, 1.5))
        if k >= 4000:  # first run late in the video
            frame["flow"] = float(rng.uniform(5, 6))
        times.add(frame)
        for stage in exact:
            exact[stage].append(frame.get(stage, 0.0))
    summary = times.summary()
    assert summary["frames"] == 5001
    for stage, values in exact.items():
        assert summary["median"][stage] == pytest.approx(np.median(values), rel=5e-4, abs=1e-4)
        assert summary["mean"][stage] == pytest.approx(np.mean(values), rel=1e-9, abs=1e-4)
        assert summary["frames_run"][stage] == np.count_nonzero(values)
    assert summary["median"]["flow"] == 0.0 and summary["frames_run"]["flow"] == 1001
    steady = StageTimes()  # what it holds grows with the spread of the times, not with the number of frames
    for _ in range(20000):
        steady.add({"total": 5.0, "stage1": 0.25})
    assert [len(b) for b in steady.bins.values()] == [1, 1]
    assert steady.summary()["median"]["total"] == pytest.approx(5.0, rel=5e-4)


def test_a_frames_folder_of_every_second_image_plays_its_video_at_half_the_rate(models, demo_scene, tmp_path):
    import shutil

    scene, images = demo_scene
    _, frames_dir, mot = write_inputs(scene, images, tmp_path / "in")
    sparse = tmp_path / "in" / "every_second"
    sparse.mkdir()
    for k in range(0, len(scene.frames), 2):
        shutil.copy(frames_dir / f"frame{k}.png", sparse / f"frame{k}.png")
    summary = infer_command(load_config("infer", [f"input={sparse}", f"boxes={mot}", f"out={tmp_path / 'out'}",
                                                  f"stage1={models[0]}", "stage2=null", "fps=10", "progress=false"]))
    cap = cv2.VideoCapture(str(tmp_path / "out" / "annotated.mp4"))
    n, rate = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), cap.get(cv2.CAP_PROP_FPS)
    cap.release()
    assert n == summary["frames"] == len(range(0, len(scene.frames), 2))
    assert rate == pytest.approx(5.0, abs=0.01) and summary["annotated_video_fps"] == pytest.approx(5.0)
    assert summary["fps_video"] == 10.0  # the times, and every speed and window, still follow fps=


def test_while_infer_runs_its_summary_says_so_not_an_earlier_runs(models, demo_scene, tmp_path, monkeypatch):
    # a run killed outright (kill -9, out of memory) writes nothing at its end: what it leaves must not be the
    # previous run's summary, which would claim its frames.jsonl finished
    from pairint.inference.pipeline import Pipeline as RunPipeline

    scene, images = demo_scene
    _, frames_dir, mot = write_inputs(scene, images, tmp_path / "in")
    out = tmp_path / "out"
    args = [f"input={frames_dir}", f"boxes={mot}", f"out={out}", f"stage1={models[0]}", "stage2=null", "fps=10",
            "write_video=false", "progress=false"]
    infer_command(load_config("infer", args))
    seen = []
    step = RunPipeline.step

    def step_and_look(self, *a, **k):
        seen.append(json.loads((out / "summary.json").read_text()))
        return step(self, *a, **k)

    monkeypatch.setattr(RunPipeline, "step", step_and_look)
    infer_command(load_config("infer", [*args, "max_frames=2"]))
    assert seen and all(s["running"] is True and "frames" not in s for s in seen)
    assert json.loads((out / "summary.json").read_text())["frames"] == 2
    # a run that fails after its frames (here the offline pass: a full disk) says so, not "running"
    import pairint.inference.infer as infer_module

    def disk_full(*_, **__):
        raise OSError("No space left on device")

    monkeypatch.setattr(infer_module, "write_offline", disk_full)
    with pytest.raises(OSError):
        infer_command(load_config("infer", [*args, "max_frames=2", "offline.enabled=true"]))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == "No space left on device" and "running" not in summary and summary["frames"] == 2


def test_a_second_signal_while_the_video_is_joined_keeps_its_segments_and_the_summary(models, demo_scene, tmp_path,
                                                                                    monkeypatch):
    import signal

    from pairint.inference.recording import Interrupted, SegmentedVideoWriter

    scene, images = demo_scene
    video, _, mot = write_inputs(scene, images, tmp_path / "in")

    def join_cut_short(self):  # Ctrl-C pressed again while the segments are re-encoded into annotated.mp4
        self._close_segment()
        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(SegmentedVideoWriter, "close", join_cut_short)
    with pytest.raises(Interrupted) as stopped:
        infer_command(load_config("infer", [f"input={video}", f"boxes={mot}", f"out={tmp_path / 'out'}",
                                            f"stage1={models[0]}", "stage2=null", "progress=false",
                                            "video_segment_frames=2"]))
    assert stopped.value.code == 130
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    n = len(scene.frames)
    assert summary["interrupted"] is True and summary["signal"] == "SIGINT" and summary["frames"] == n
    counts = []
    for seg in sorted(Path(summary["outputs"]["video"]).glob("*.mp4")):  # the segments, each playable
        cap = cv2.VideoCapture(str(seg))
        counts.append(int(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        cap.release()
    assert len(counts) == -(-n // 2) and sum(counts) == n


def test_pipeline_invalid_skip_covers_the_rows_of_the_box_and_odometry_files(models, demo_scene, tmp_path, caplog):
    scene, images = demo_scene
    _, frames_dir, mot = write_inputs(scene, images, tmp_path / "in")
    rows = mot.read_text().split()
    bad = tmp_path / "in" / "bad.txt"  # one detector row of zero width, the rest as they were
    bad.write_text("\n".join(rows + ["2,99,10.0,10.0,0.0,30.0,1"]) + "\n")
    odometry = tmp_path / "in" / "odo.json"  # one pose that is not finite
    poses = {str(k): [0.0, 0.0, 0.0] for k in range(len(scene.frames))}
    poses["1"] = [float("nan"), 0.0, 0.0]
    odometry.write_text(json.dumps({"frames": poses}))  # NaN, as Python writes it
    common = [f"input={frames_dir}", f"stage1={models[0]}", "stage2=null", "fps=10", "write_video=false",
              "progress=false", f"odometry={odometry}"]
    with pytest.raises(DataError, match=r"bad.txt:\d+ .*zero or negative size"):
        infer_command(load_config("infer", [*common, f"boxes={bad}", f"out={tmp_path / 'strict'}"]))
    with pytest.raises(DataError, match=r"odo.json: frame '1': ego pose \[nan.*not finite"):
        infer_command(load_config("infer", [*common, f"boxes={mot}", f"out={tmp_path / 'strict2'}"]))
    with caplog.at_level("WARNING"):
        summary = infer_command(load_config("infer", [*common, f"boxes={bad}", f"out={tmp_path / 'skip'}",
                                                      "pipeline.invalid=skip"]))
    assert summary["frames"] == len(scene.frames)
    recs = [json.loads(line) for line in (tmp_path / "skip" / "frames.jsonl").read_text().splitlines()]
    assert all(p["id"] != 99 for r in recs for p in r["persons"])
    said = " ".join(r.getMessage() for r in caplog.records)
    assert "bad.txt: skipped 1" in said and "odo.json: 1 ego poses not finite" in said


def test_infer_tracks_a_mot_file_of_untracked_detections(models, demo_scene, tmp_path):
    scene, images = demo_scene
    _, frames_dir, mot = write_inputs(scene, images, tmp_path / "in")
    det = tmp_path / "in" / "det.txt"  # MOTChallenge det.txt: the same boxes, every id -1
    det.write_text("".join(f"{r.split(',', 2)[0]},-1,{r.split(',', 2)[2]}\n" for r in mot.read_text().split()))
    s1, _ = models
    common = [f"input={frames_dir}", f"stage1={s1}", "stage2=null", "fps=10", "write_video=false", "progress=false"]
    infer_command(load_config("infer", [*common, f"boxes={det}", f"out={tmp_path / 'det'}"]))
    infer_command(load_config("infer", [*common, f"boxes={mot}", f"out={tmp_path / 'tracked'}", "track=always"]))
    recs = [[{k: v for k, v in json.loads(line).items() if k != "timings_ms"}
             for line in (tmp_path / d / "frames.jsonl").read_text().splitlines()] for d in ("det", "tracked")]
    # the same tracker, fed the same boxes (in another order, so other id numbers): the untracked file gives
    # what re-tracking the tracked one gives
    for a, b in zip(*recs):
        assert sorted(p["box"] for p in a["persons"]) == sorted(p["box"] for p in b["persons"])
        assert sorted(q["probability"] for q in a["pairs"]) == sorted(q["probability"] for q in b["pairs"])
    confirmed = [r for r in recs[0] if r["persons"]]
    assert confirmed and all(p["id"] >= 0 for r in confirmed for p in r["persons"])
    assert 1 < len(confirmed[-1]["persons"]) <= len(scene.frames[-1].persons)  # newcomers still unconfirmed
    # the det.txt's detector threshold: every row has conf 1, so 2 drops them all, which is an error naming
    # the file (never an empty success)
    with pytest.raises(DataError, match=r"det.txt: no boxes left.*below boxes_min_confidence=2"):
        infer_command(load_config("infer", [*common, f"boxes={det}", f"out={tmp_path / 'strict'}",
                                            "boxes_min_confidence=2"]))


def test_infer_reports_bad_inputs(models, tmp_path):
    s1 = models[0]
    with pytest.raises(ValueError, match="input="):
        infer_command(load_config("infer", [f"stage1={s1}"]))
    with pytest.raises(ValueError, match="no such video"):
        infer_command(load_config("infer", [f"input={tmp_path / 'nope.mp4'}", f"stage1={s1}", "boxes=x.txt"]))
    (tmp_path / "frames").mkdir()
    cv2.imwrite(str(tmp_path / "frames" / "0.png"), np.zeros((20, 20, 3), np.uint8))
    bad = tmp_path / "boxes.csv"
    bad.write_text("1,1,0,0,5,5\n")
    with pytest.raises(ValueError, match="unknown box file type"):
        infer_command(load_config("infer", [f"input={tmp_path / 'frames'}", f"boxes={bad}", f"stage1={s1}", "fps=5",
                                            f"out={tmp_path / 'o'}"]))
    with pytest.raises(ValueError, match="boxes=FILE"):
        infer_command(load_config("infer", [f"input={tmp_path / 'frames'}", f"stage1={s1}", "fps=5",
                                            f"out={tmp_path / 'o'}"]))
    with pytest.raises(ValueError, match="frame rate"):
        mot = tmp_path / "b.txt"
        mot.write_text("1,1,0,0,5,5\n")
        infer_command(load_config("infer", [f"input={tmp_path / 'frames'}", f"boxes={mot}", f"stage1={s1}",
                                            f"out={tmp_path / 'o'}"]))


def small_frames_and_tracks(folder: Path, n_frames: int) -> Path:
    """``n_frames`` black images under folder/frames and a MOT file of two persons in each: the file."""
    (folder / "frames").mkdir()
    for k in range(n_frames):
        cv2.imwrite(str(folder / "frames" / f"{k}.png"), np.zeros((60, 80, 3), np.uint8))
    mot = folder / "b.txt"
    mot.write_text("".join(f"{k + 1},{t},{10 + 30 * t},10,12,30,1\n" for k in range(n_frames) for t in (0, 1)))
    return mot


def test_infer_passes_each_frames_odometry_and_names_a_missing_one(models, tmp_path, monkeypatch):
    mot = small_frames_and_tracks(tmp_path, 3)
    odo = tmp_path / "odo.json"
    odo.write_text(json.dumps({"frames": {str(k): [0.5 * k, 0.0, 0.1 * k] for k in range(3)}}))
    seen = []
    step = Pipeline.step
    monkeypatch.setattr(Pipeline, "step", lambda self, *a, **kw: seen.append(kw.get("ego_pose")) or step(self, *a, **kw))
    common = [f"input={tmp_path / 'frames'}", f"boxes={mot}", f"stage1={models[0]}", f"stage2={models[1]}", "fps=5",
              "write_video=false", "progress=false"]
    infer_command(load_config("infer", [*common, f"odometry={odo}", f"out={tmp_path / 'o'}"]))
    assert seen == [(0.0, 0.0, 0.0), (0.5, 0.0, 0.1), (1.0, 0.0, 0.2)]
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["fps_video"] == 5.0 and summary["fps_source"] == "fps="
    odo.write_text(json.dumps({"frames": {"0": [0, 0, 0], "2": [1, 0, 0]}}))
    seen.clear()
    with pytest.raises(DataError, match=rf"odometry={re.escape(str(odo))}: no pose for frame 1"):
        infer_command(load_config("infer", [*common, f"odometry={odo}", f"out={tmp_path / 'o2'}"]))
    assert seen == []  # said before the first frame, not when frame 1 is reached


def test_a_run_that_fails_midway_leaves_a_summary_that_says_so(models, tmp_path, monkeypatch):
    mot = small_frames_and_tracks(tmp_path, 4)
    common = [f"input={tmp_path / 'frames'}", f"boxes={mot}", f"stage1={models[0]}", f"stage2={models[1]}", "fps=5",
              "write_video=false", "progress=false", f"out={tmp_path / 'o'}"]
    infer_command(load_config("infer", common))  # an earlier, whole run into the same folder
    step, calls = Pipeline.step, []

    def fails_on_the_third(self, *a, **kw):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("the camera driver went away")
        return step(self, *a, **kw)

    monkeypatch.setattr(Pipeline, "step", fails_on_the_third)
    with pytest.raises(RuntimeError):
        infer_command(load_config("infer", common))
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    lines = (tmp_path / "o" / "frames.jsonl").read_text().splitlines()
    assert summary["failed"] == "the camera driver went away" and summary["frames"] == len(lines) == 2


def test_infer_with_the_shipped_models_reports_no_flow_it_did_not_compute(tmp_path):
    mot = small_frames_and_tracks(tmp_path, 3)
    summary = infer_command(load_config("infer", [
        f"input={tmp_path / 'frames'}", f"boxes={mot}", "fps=5", "write_video=false", "progress=false",
        f"out={tmp_path / 'o'}"]))  # the shipped Stage 2 types from box tracks
    assert summary["stage2"] == "pretrained" and summary["flow"] is None


# ------------------------------------------------------------------------------------- PETS 2009 (real)
def pets_available() -> None:
    if not ((PETS / "vtest.avi").is_file() and (PETS / "PETS2009-S2L1.xml").is_file()):
        pytest.skip(f"PETS 2009 files absent under {PETS}")


@pytest.mark.shared_data
@pytest.mark.parametrize("models_from", ["shipped", "make train"])
def test_pets_persons_11_and_12_walk_together(tmp_path, models_from):
    """Persons 11 and 12 walk side by side through about frames 16-366: with the shipped models (and the
    demo-trained ones, where `make train` made them) they should be one group walking in most frames where
    both are present."""
    pets_available()
    stage1, stage2 = ("pretrained", "pretrained") if models_from == "shipped" else (DEMO_STAGE1, DEMO_STAGE2)
    if models_from == "make train" and not (DEMO_STAGE1.is_file() and DEMO_STAGE2.is_file()):
        pytest.skip(f"demo-trained models absent ({DEMO_STAGE1}, {DEMO_STAGE2}): `make train` first")
    summary = infer_command(load_config("infer", [
        f"input={PETS / 'vtest.avi'}", f"boxes={PETS / 'PETS2009-S2L1.xml'}", f"out={tmp_path}",
        f"stage1={stage1}", f"stage2={stage2}", "start_frame=20", "max_frames=60", "progress=false",
        "write_video=false"]))
    assert summary["fps_video"] == 7.0  # from conf/data/pets2009.yaml, not the AVI header's 10
    both = together = walking = 0
    for line in (tmp_path / "frames.jsonl").read_text().splitlines():
        rec = json.loads(line)
        ids = {p["id"] for p in rec["persons"]}
        if {11, 12} <= ids:
            both += 1
            g = next((g for g in rec["groups"] if {11, 12} <= set(g["members"])), None)
            together += g is not None
            walking += g is not None and g.get("type") == "walking"
    assert both >= 50
    assert together / both > 0.5, f"11 and 12 together in {together} of {both} frames"
    if models_from == "shipped":  # the README's figure for them: typed walking in 90 % of the frames
        assert walking / both > 0.5, f"11 and 12 typed walking in {walking} of {both} frames"


@pytest.mark.shared_data
@pytest.mark.slow
def test_pets_with_the_hog_detector_and_tracker(models, tmp_path):
    pets_available()
    summary = infer_command(load_config("infer", [
        f"input={PETS / 'vtest.avi'}", "detector=hog", f"out={tmp_path}", f"stage1={models[0]}", "stage2=null",
        "start_frame=100", "max_frames=6", "pipeline.tracker.confirm_hits=2", "progress=false", "fps=7"]))
    assert summary["boxes"] == "detector:hog" and summary["persons"] >= 3
    recs = [json.loads(line) for line in (tmp_path / "frames.jsonl").read_text().splitlines()]
    assert len(recs[0]["persons"]) == 0 and len(recs[-1]["persons"]) >= 3  # tracks confirmed after 2 hits
    assert "detection" in recs[-1]["timings_ms"]


@pytest.mark.parametrize("split", ["test", "val"])
def test_pipeline_computes_the_features_training_tables_hold(models, tiny_demo, tmp_path, split):
    # test: a still camera; val: a robot camera that drives, whose odometry the tables and the stream both use
    from pairint.tasks.stage1 import stage1_table
    from pairint.tasks.stage2 import stage2_table

    scene = load_scenes(load_config("stage1", tiny_demo).data, split)[0]
    with FrameReader(scene) as reader:
        images = [reader.image(f) for f in scene.frames]
    poses = np.asarray([f.ego_pose for f in scene.frames])
    assert (np.ptp(poses[:, :2], axis=0).max() > 0.1) == (split == "val")
    s1, s2 = models
    pipe = Pipeline.from_checkpoints(s1, s2, threshold=0.0)  # every pair together: Stage 2 sees them all
    seen = {1: {}, 2: {}}

    def recording(stage, featurizer):
        inner = featurizer.features

        def features(ia, ib, *args):
            x = inner(ia, ib, *args)
            for a, b, row in zip(featurizer._ids[ia], featurizer._ids[ib], x):
                seen[stage][(frame_index, *sorted((int(a), int(b))))] = row
            return x
        featurizer.features = features

    recording(1, pipe.stage1_featurizer)
    recording(2, pipe.stage2_featurizer)
    for frame, image in zip(scene.frames, images):
        frame_index = frame.index
        pipe.step(image, frame.boxes(), frame.track_ids(), time=frame.time, ego_pose=frame.ego_pose)
    for stage, table in ((1, stage1_table(load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path}"]), split)),
                         (2, stage2_table(load_config("stage2", [*tiny_demo, f"cache.dir={tmp_path}"]), split))):
        rows = {(int(f), *sorted((int(a), int(b)))): x for f, a, b, x in zip(table.frame, table.track_a, table.track_b, table.x)}
        common = sorted(set(rows) & set(seen[stage]))
        assert len(common) == len(rows) > 0  # every training row was computed online too
        np.testing.assert_allclose([seen[stage][k] for k in common], [rows[k] for k in common], rtol=1e-5, atol=1e-5)


def test_frames_jsonl_matches_the_shipped_schema_and_outputs_agree(models, demo_scene, tmp_path):
    """Every frames.jsonl line validates against the shipped JSON Schema (ids are ints everywhere), the
    summary's per-stage medians and means cover the same frames, a contact sheet is written and every output
    file has one mode."""
    from pairint.inference.infer import FRAMES_SCHEMA
    from tests.test_ux import validate

    scene, images = demo_scene
    video, _, mot = write_inputs(scene, images, tmp_path / "in")
    s1, s2 = models
    out = tmp_path / "out"
    assert main(["infer", f"input={video}", f"boxes={mot}", f"out={out}", f"stage1={s1}", f"stage2={s2}",
                 "progress=false"]) == 0
    schema = json.loads(FRAMES_SCHEMA.read_text())
    records = [json.loads(line) for line in (out / "frames.jsonl").read_text().splitlines()]
    assert records and any(r["groups"] for r in records)
    for rec in records:
        validate(rec, schema)
    broken = dict(records[-1], groups=[{"group_id": "g1", "members": ["1", "2"], "type": None,
                                        "type_probabilities": None}])
    with pytest.raises(AssertionError, match="members"):  # the schema does catch string member ids
        validate(broken, schema)
    summary = json.loads((out / "summary.json").read_text())
    stages = summary["stage_ms"]
    assert stages["frames"] == len(records) == summary["frames"]
    assert set(stages["median"]) == set(stages["mean"]) and "total" in stages["median"]
    assert stages["median"]["total"] >= max(v for k, v in stages["median"].items() if k != "total") * 0.999
    assert (out / "contact_sheet.png").is_file()
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir() if p.is_file()}
    assert len(set(modes.values())) == 1, modes


def test_a_box_file_from_another_camera_is_flagged(tmp_path, caplog):
    # every .xml takes PETS 2009's settings (7 fps, 768x576); a CVML file of a 384x288 camera (CAVIAR's, 25
    # fps) would silently run at 7 fps. The image size tells the cameras apart (PETS' own AVI header says 10 fps)
    import logging

    from pairint.inference.sources import read_box_file

    xml = Path(__file__).parent / "fixtures" / "cvml" / "groups" / "meet.xml"
    cfg = load_config("infer", [f"input={tmp_path / 'clip.avi'}", f"boxes={xml}"])
    with caplog.at_level(logging.WARNING, logger="pairint.inference.sources"):
        frames, fps, _ = read_box_file(xml, cfg, {"width": 768, "height": 576, "fps": 10.0, "n_frames": 5})
        assert frames and fps == 7.0 and not caplog.records  # PETS' own camera: nothing to say
        read_box_file(xml, cfg, {"width": 384, "height": 288, "fps": 25.0, "n_frames": 5})
    assert len(caplog.records) == 1
    message = caplog.records[0].getMessage()
    assert "meet.xml" in message and "768x576" in message and "7 fps" in message and "box_formats.xml.data" in message
    caplog.clear()
    other = load_config("infer", [f"input={tmp_path / 'clip.avi'}", f"boxes={xml}", "box_formats.xml.data=caviar"])
    with caplog.at_level(logging.WARNING, logger="pairint.inference.sources"):
        assert read_box_file(xml, other, {"width": 384, "height": 288, "fps": 25.0, "n_frames": 5})[1] == 25.0
    assert not caplog.records


def test_the_flow_direction_is_always_the_checkpoints(models, tmp_path, capsys):
    # backend and scale are speed settings a user may swap; the direction the flow is laid out in is part of
    # what Stage 2 learned: conf/flow's default does not replace the checkpoint's, and an override that
    # would is refused (it was dropped without a word before), by the Pipeline and by `pairint infer`
    trained = load_stage2(models[1]).extra["config"]["flow"]["direction"]
    other = {"forward": "backward", "backward": "forward"}[trained]
    for default_direction in ("forward", "backward"):  # whatever conf/flow says, the checkpoint's direction runs
        cfg = load_config("infer", [f"flow.direction={default_direction}"])
        pipe = Pipeline(load_stage1(models[0]), load_stage2(models[1]), pipeline_config(cfg))
        assert pipe.flow_config["direction"] == trained == pipe.stage2_featurizer._flow.cfg.direction
    pipe = Pipeline.from_checkpoints(*models, flow={"scale": 0.25, "direction": trained})
    assert pipe.flow_config["scale"] == 0.25 and pipe.flow_config["direction"] == trained
    with pytest.raises(ValueError, match=f"flow direction '{other}': the Stage 2 model was trained on {trained} flow"):
        Pipeline.from_checkpoints(*models, flow={"scale": 0.25, "direction": other})
    rc = main(["infer", f"input={tmp_path}", f"flow.direction={other}", f"stage1={models[0]}", f"stage2={models[1]}"])
    assert rc == 2 and f"flow.direction={other}: the flow's direction is the Stage 2 model's own" in capsys.readouterr().err


def test_only_a_flow_override_that_changes_a_trained_setting_warns(models, caplog):
    # a checkpoint written before the direction key: the direction filled in for it is no change a user made
    import logging

    stage1, stage2 = load_stage1(models[0]), load_stage2(models[1])
    trained = stage2.extra["config"]["flow"]
    trained.pop("direction")
    same = {"backend": trained["backend"], "scale": trained["scale"]}
    with caplog.at_level(logging.WARNING, logger="pairint.inference.pipeline"):
        cfg = OmegaConf.merge(default_pipeline_config(), {"flow": same})
        assert Pipeline(stage1, stage2, cfg).flow_config["direction"] == "forward"
        assert "Stage 2 was trained on" not in caplog.text
        cfg = OmegaConf.merge(default_pipeline_config(), {"flow": {**same, "scale": trained["scale"] / 2}})
        Pipeline(stage1, stage2, cfg)
    assert "Stage 2 was trained on" in caplog.text



def test_hand_made_settings_take_the_defaults_for_the_keys_they_leave_out(models, demo_scene):
    # a robot's own few settings: the rest as conf/infer.yaml has them, and a misspelt key refused when the
    # pipeline is built (not at the first frame, or never)
    scene, images = demo_scene
    stage1, stage2 = load_stage1(models[0]), load_stage2(models[1])
    pipe = Pipeline(stage1, stage2, {"threshold": 0.0})
    frame = scene.frames[0]
    result = pipe.step(images[0], frame.boxes(), frame.track_ids(), time=frame.time)
    assert result.pairs and all(p.together for p in result.pairs)  # threshold 0: every pair
    # the flow as Pipeline(stage1, stage2) and from_checkpoints run it (infer's), or with flow None the trained one
    assert pipe.flow_config == Pipeline(stage1, stage2).flow_config
    assert pipe.flow_config == Pipeline.from_checkpoints(*models, threshold=0.0).flow_config
    trained = dict(stage2.extra["config"]["flow"])
    assert Pipeline(stage1, stage2, {"flow": None}).flow_config == {**trained, "direction": trained.get("direction", "forward")}
    with pytest.raises(ValueError, match=r"Pipeline: unknown settings \['panoramc'\]"):
        Pipeline(stage1, stage2, {"panoramc": True})


@pytest.mark.parametrize("intrinsics", [False, True])
def test_the_cameras_focal_length_reaches_a_stage2_trained_to_read_it(models, demo_scene, intrinsics, caplog):
    # pipeline.focal_px is the camera's intrinsics: a Stage 2 trained with person_motion.intrinsics places people
    # on the ground with it; one trained on the field-of-view prior keeps that prior, as in its training. Either
    # mismatch (a focal length the model does not read, or none for one that does) is warned about
    import logging

    scene, images = demo_scene
    stage1, stage2 = load_stage1(models[0]), load_stage2(models[1])
    stage2.extra["config"]["features"]["person_motion"]["intrinsics"] = intrinsics
    focal = {}
    for given in (None, 1234.5):
        with caplog.at_level(logging.WARNING, logger="pairint.inference.pipeline"):
            caplog.clear()
            pipe = Pipeline(stage1, stage2, OmegaConf.merge(default_pipeline_config(), {"focal_px": given, "threshold": 0.0}))
        assert ("not read" in caplog.text) == (given is not None and not intrinsics)
        assert ("pipeline.focal_px is not set" in caplog.text) == (given is None and intrinsics)
        for frame, image in zip(scene.frames[:3], images[:3]):
            pipe.step(image, frame.boxes(), frame.track_ids(), time=frame.time)
        focal[given] = pipe.stage2_featurizer.person.ground.focal_px()
    assert focal[1234.5] == (1234.5 if intrinsics else focal[None]) and focal[None] != 1234.5


def test_an_image_size_override_is_refused_where_stage2_reads_the_pixels(models, demo_scene):
    scene, images = demo_scene
    frame, img = scene.frames[0], images[0]
    h, w = img.shape[:2]
    flow_model = Pipeline.from_checkpoints(*models, image_width=2 * w, image_height=2 * h)
    with pytest.raises(ValueError, match=rf"image_width x image_height is {2 * w}x{2 * h} but the frame is {w}x{h}"):
        flow_model.step(img, frame.boxes(), frame.track_ids(), 0.0)
    # the shipped box-track models read no pixels: a robot may pass a placeholder frame with the true size
    boxes_only = Pipeline.from_pretrained(image_width=w, image_height=h)
    assert not boxes_only.reads_pixels and flow_model.reads_pixels
    result = boxes_only.step(np.zeros((8, 8, 3), np.uint8), frame.boxes(), frame.track_ids(), 0.0)
    assert list(result.track_ids) == frame.track_ids().tolist()


def test_a_frames_folder_with_gaps_places_each_image_at_its_number(tmp_path, caplog):
    # every fifth frame extracted: each image sits at its own frame number (counted from the first), so boxes
    # and odometry keyed by frame number, and time = position / fps, stay on the right images
    import logging

    from pairint.inference.sources import input_frames

    for number in (3, 8, 13):
        cv2.imwrite(str(tmp_path / f"frame{number:04d}.png"), np.full((12, 16, 3), number, np.uint8))
    with caplog.at_level(logging.WARNING, logger="pairint.inference.sources"):
        frames, info = input_frames(tmp_path)
    got = [(pos, int(img[0, 0, 0])) for pos, img in frames]
    assert got == [(0, 3), (5, 8), (10, 13)] and info["n_frames"] == 11 and info["positions"] == [0, 5, 10]
    frames, info = input_frames(tmp_path, start=4)
    assert [pos for pos, _ in frames] == [5, 10] and info["positions"] == [0, 5, 10]
    assert "numbered with 2 gap(s) (first: 3 -> 8)" in caplog.text  # said, in case they are time stamps
    assert "its first image is numbered 3" in caplog.text and "give the whole video" in caplog.text  # a cut clip?
    caplog.clear()
    cv2.imwrite(str(tmp_path / "cover.jpg"), np.zeros((12, 16, 3), np.uint8))  # no number: left out, said
    with caplog.at_level(logging.WARNING, logger="pairint.inference.sources"):
        frames, info = input_frames(tmp_path)
    assert [pos for pos, _ in frames] == [0, 5, 10]
    assert "without a frame number left out (first: cover.jpg)" in caplog.text


def test_a_frames_folder_whose_names_end_in_one_number_is_taken_in_name_order(tmp_path, caplog):
    import logging

    from pairint.inference.sources import input_frames

    for k in (2, 0, 1):
        cv2.imwrite(str(tmp_path / f"shot_{k:03d}_1080p.png"), np.full((12, 16, 3), k, np.uint8))
    with caplog.at_level(logging.WARNING, logger="pairint.inference.sources"):
        frames, info = input_frames(tmp_path)
    assert [(pos, int(img[0, 0, 0])) for pos, img in frames] == [(0, 0), (1, 1), (2, 2)]
    assert "3 image names end in the same number 1080" in caplog.text


def test_infer_offline_writes_what_evaluation_scores_offline(models, demo_scene, tiny_demo, tmp_path, capsys):
    """offline.enabled=true: frames.offline.jsonl holds, for each pair and frame, the centred mean that
    evaluation's offline_centered scores on the training table (same features, same window, the checkpoint's
    threshold), its groups are the components of its together-pairs, and the causal frames.jsonl is unchanged."""
    from pairint.inference.infer import FRAMES_SCHEMA
    from pairint.tasks.stage1 import smoothed, stage1_table
    from tests.test_ux import validate

    scene, images = demo_scene
    video, frames_dir, mot = write_inputs(scene, images, tmp_path / "in")
    s1, s2 = models
    times = np.array([f.time for f in scene.frames])
    # position / fps is each frame's time up to the last bit (15.000000000000002 fps): whether a track has a
    # velocity yet must not hang on that bit (it did: the training tables and the stream differed on frame 3)
    fps = scene.frame_rate
    assert np.allclose(times, np.arange(len(times)) / fps)
    common = [f"input={frames_dir}", f"boxes={mot}", f"stage1={s1}", f"stage2={s2}", f"fps={fps}",
              "write_video=false", "progress=false"]
    assert main(["infer", *common, f"out={tmp_path / 'off'}", "offline.enabled=true"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "off" / "summary.json").read_text())
    assert (f"offline (centred 4 s window, future frames used): groups_seen {summary['offline']['groups_seen']} in "
            f"{tmp_path / 'off' / 'frames.offline.jsonl'}") in printed
    infer_command(load_config("infer", [*common, f"out={tmp_path / 'causal'}"]))

    def records(path: Path) -> list[dict]:
        return [json.loads(line) for line in path.read_text().splitlines()]

    def without_timings(recs: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "timings_ms"} for r in recs]

    # typing every pair for the offline pass leaves the streaming output as it was
    assert without_timings(records(tmp_path / "off" / "frames.jsonl")) == without_timings(records(tmp_path / "causal" / "frames.jsonl"))
    offline = records(tmp_path / "off" / "frames.offline.jsonl")
    schema = json.loads(FRAMES_SCHEMA.read_text())
    for rec in offline:
        validate(rec, schema)
    stored = load_stage1(s1).extra["temporal"]["offline"]
    assert summary["offline"]["window_s"] == stored["window_s"] == 4.0
    assert summary["offline"]["threshold"] == stored["threshold"]
    assert summary["offline"]["type_window_s"] == 1.0  # conf/stage2.yaml temporal.offline_window_s

    cfg = load_config("stage1", [*tiny_demo, f"cache.dir={tmp_path / 'cache'}"])
    table = stage1_table(cfg, "test")
    table = table.subset(table.scene == table.scene_names.index(scene.name))
    model = load_stage1(s1)
    expected = smoothed(table, model.predict_proba(table.x), stored["window_s"], centered=True)
    index_of = {f.index: k for k, f in enumerate(scene.frames)}  # table frame -> position in the input
    got = {(r["frame"], *p["ids"]): p for r in offline for p in r["pairs"]}
    keys = [(index_of[int(f)], *sorted((int(a), int(b)))) for f, a, b in zip(table.frame, table.track_a, table.track_b)]
    assert len(keys) > 0 and all(k in got for k in keys)
    np.testing.assert_allclose([got[k]["probability"] for k in keys], expected, atol=1e-4)
    assert all(p["together"] == (p["probability"] >= stored["threshold"] - 1e-4) or
               abs(p["probability"] - stored["threshold"]) < 1e-4 for p in got.values())
    for rec in offline:
        ids = sorted(p["id"] for p in rec["persons"])
        pairs = [PairResult(*p["ids"], p["probability"], p["together"]) for p in rec["pairs"]]
        assert sorted(map(sorted, components(ids, pairs))) == sorted(g["members"] for g in rec["groups"])
        for p in rec["pairs"]:
            assert (p["type"] is not None) <= p["together"]  # only together-pairs are typed
    assert any(p["type"] for p in got.values())
    assert summary["offline"]["groups_seen"] == len({g["group_id"] for r in offline for g in r["groups"]})


def test_infer_check_refuses_offline_with_a_stage1_model_that_has_no_offline_threshold(models, demo_scene, tmp_path,
                                                                                         capsys):
    """`--check` says a Stage 1 model trained without an offline window cannot decide offline, and the run says so
    before it reads the video (it said so only after the boxes were read and the models loaded)."""
    import torch

    scene, images = demo_scene
    video, _, mot = write_inputs(scene, images, tmp_path / "in")
    s1, s2 = models
    ckpt = torch.load(s1, map_location="cpu", weights_only=True)
    del ckpt["pairint"]["temporal"]["offline"]
    older = tmp_path / "older.ckpt"
    torch.save(ckpt, older)
    common = [f"input={video}", f"boxes={mot}", f"stage2={s2}", f"out={tmp_path / 'out'}", "offline.enabled=true"]
    assert main(["infer", "--check", f"stage1={s1}", *common]) == 0
    capsys.readouterr()
    assert main(["infer", "--check", f"stage1={older}", *common]) == 2
    assert f"stage1={older}: this Stage 1 checkpoint has no offline threshold" in capsys.readouterr().err
    assert main(["infer", f"stage1={older}", *common]) == 2
    assert not (tmp_path / "out" / "frames.jsonl").exists()
    # both settings given: the older model decides offline with them
    assert main(["infer", "--check", f"stage1={older}", *common, "offline.window_s=2", "offline.threshold=0.5"]) == 0


def test_infer_offline_draws_its_own_video_and_a_later_run_names_what_it_left(models, demo_scene, tmp_path, caplog):
    scene, images = demo_scene
    video, _, mot = write_inputs(scene, images, tmp_path / "in")
    s1, s2 = models
    out = tmp_path / "out"
    args = [f"input={video}", f"boxes={mot}", f"out={out}", f"stage1={s1}", f"stage2={s2}", "progress=false",
            "max_frames=8"]
    summary = infer_command(load_config("infer", [*args, "offline.enabled=true", "video_segment_frames=3"]))
    offline = [json.loads(line) for line in (out / "frames.offline.jsonl").read_text().splitlines()]
    assert summary["offline"]["video"] == str(out / "annotated.offline.mp4")
    cap = cv2.VideoCapture(str(out / "annotated.offline.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(offline) == 8
    cap.release()
    assert not (out / "annotated.offline.segments").exists() and not (out / "annotated.segments").exists()
    # the offline video draws the offline groups: it differs from the stream's where their decisions differ
    causal = [json.loads(line) for line in (out / "frames.jsonl").read_text().splitlines()]
    differ = [k for k, (a, b) in enumerate(zip(causal, offline)) if a["groups"] != b["groups"]]
    readers = [cv2.VideoCapture(str(out / name)) for name in ("annotated.mp4", "annotated.offline.mp4")]
    drawn = [[r.read()[1] for _ in range(8)] for r in readers]
    for r in readers:
        r.release()
    assert differ  # the tiny models' centred decisions do differ from the stream's on some frames
    for k in differ:
        assert np.abs(drawn[0][k].astype(int) - drawn[1][k].astype(int)).max() > 50
    caplog.clear()
    infer_command(load_config("infer", [*args, "write_video=false"]))
    warned = [r.getMessage() for r in caplog.records if "from an earlier run" in r.getMessage()]
    assert len(warned) == 1 and all(name in warned[0] for name in ("annotated.mp4", "frames.offline.jsonl",
                                                                   "annotated.offline.mp4", "contact_sheet.png"))
    assert (out / "frames.offline.jsonl").exists()  # kept, not deleted
    # a run stopped while it drew its offline video leaves the earlier run's beside its own frames.offline.jsonl
    import signal

    import pairint.inference.infer as infer_module
    from pairint.inference.recording import Interrupted

    def stopped_drawing(*_, **__):
        raise Interrupted(signal.SIGINT)

    caplog.clear()
    with pytest.MonkeyPatch.context() as patch, pytest.raises(Interrupted):
        patch.setattr(infer_module, "write_offline_video", stopped_drawing)
        infer_command(load_config("infer", [*args, "offline.enabled=true"]))
    assert any("annotated.offline.mp4 is an earlier run's" in r.getMessage() for r in caplog.records)
