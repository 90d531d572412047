"""Domain randomisation of the synthetic generator: camera profiles (height, tilt, panoramas), crowd behaviours
(passers through groups, walkers toward the camera, stop-and-go), the ground truth sidecar, presets and
label-only generation (render: false)."""

from __future__ import annotations

import json
import math
import time

import cv2
import numpy as np
import pytest

from pairint.data import synthetic
from pairint.data.readers import load_scenes
from pairint.data.schema import INTERACTION_TYPES, NO_TYPE, DataError, pair_key
from pairint.data.synthetic.config import EVENT_LABELS, MOVING_MPS, SECOND_KEY, TRUTH_DIR, _params
from pairint.data.synthetic.motion import WALK_RAMP_S

from tests.test_demo import data_cfg as gen_cfg  # the data=demo group with generator overrides


def profile(**over) -> dict:
    """One static pinhole camera at person height."""
    prof = dict(weight=1.0, panoramic=False, height_m=[1.0, 1.2], tilt_deg=[0, 8], hfov_deg=[60, 70],
                sizes=[[200, 150]], fps_choices=[10], ego_motion_prob=0.0, ego_kinds=["pan"], distance_m=[3.0, 10.0])
    prof.update(over)
    return {"p": prof}


@pytest.fixture(scope="module")
def many_cameras():
    """40 short scenes of the default profiles (simulated only)."""
    g = gen_cfg(n_scenes=40, frames_per_scene=3, width=160, height=120).generator
    return g, [synthetic.simulate_scene(g, i) for i in range(40)]


def test_camera_heights_span_the_profiles_and_high_cameras_look_down(many_cameras):
    g, sims = many_cameras
    heights = [float(s.camera.C[0, 1]) for s in sims]
    lo = min(min(p.height_m) for p in g.camera_profiles.values())
    hi = max(max(p.height_m) for p in g.camera_profiles.values())
    assert lo <= min(heights) < 0.8 and 6.0 < max(heights) <= hi
    for s in sims:
        prof = g.camera_profiles[s.camera.profile]
        assert prof.height_m[0] - 0.02 <= s.camera.C[0, 1] <= prof.height_m[1] + 0.02  # (wobble)
        if s.camera.profile == "fixed_high":
            assert 20 <= math.degrees(s.camera.pitch[0]) <= 60
            assert np.mean([len(f) for f in s.figures]) >= 3  # people are placed where the camera looks
    assert len({s.camera.profile for s in sims}) >= 4


def test_a_ceiling_camera_sees_people_wider_than_tall_and_a_level_one_taller_than_wide():
    # the foreshortening of a camera looking nearly straight down (CAVIAR's lobby): boxes come from the
    # projected bodies, so the same people give short, wide boxes from above
    def aspects(**prof) -> np.ndarray:
        g = gen_cfg(n_scenes=3, frames_per_scene=4, camera_profiles=profile(**prof)).generator
        boxes = [f.box for i in range(3) for figs in synthetic.simulate_scene(g, i).figures for f in figs
                 if not f.truncated]
        assert len(boxes) >= 10
        return np.array([b[3] / b[2] for b in boxes])

    overhead = aspects(height_m=[5.0, 6.0], tilt_deg=[72, 78], distance_m=[0.5, 2.0], hfov_deg=[80, 90])
    level = aspects()
    assert np.median(overhead) < 1.0 < 2.0 < np.median(level)


def test_a_walker_toward_the_camera_grows_and_one_walking_away_shrinks():
    g = gen_cfg(n_scenes=6, frames_per_scene=30, camera_profiles=profile(),
                single_kinds={"radial": 1.0}, groups_per_scene=[1, 1], singles_per_scene=[3, 3]).generator
    grows = shrinks = 0
    for i in range(6):
        sim = synthetic.simulate_scene(g, i)
        cam_xz = sim.camera.C[0, [0, 2]]
        for a in (a for a in sim.agents if a.role == "radial"):
            heights = [f.box[3] for figs in sim.figures for f in figs if f.track_id == a.track_id and not f.truncated]
            if len(heights) < 10:
                continue
            fwd = np.array([math.sin(a.heading[0]), math.cos(a.heading[0])])
            if float(fwd @ (cam_xz - a.ground_xz[0])) > 0:  # toward the camera
                assert heights[-1] > 1.1 * heights[0]
                grows += 1
            else:
                assert heights[-1] < heights[0] / 1.1
                shrinks += 1
    assert grows and shrinks


def test_a_panorama_frame_is_3760_wide_panoramic_and_shows_people_all_around(tmp_path):
    prof = profile(panoramic=True, tilt_deg=[0, 0], sizes=[[3760, 480]], distance_m=[2.0, 6.0])
    cfg = gen_cfg(tmp_path / "demo", n_scenes=1, frames_per_scene=2, camera_profiles=prof)
    (scene,) = load_scenes(cfg, "all")
    frame = scene.frames[0]
    assert (frame.width, frame.height, frame.panoramic) == (3760, 480, True)
    assert cv2.imread(str(frame.image_path)).shape == (480, 3760, 3)
    centres = [p.box[0] + p.box[2] / 2 for p in frame.persons]
    behind = [abs(c - 3760 / 2) > 3760 / 4 for c in centres]  # the image centre column looks straight ahead
    assert any(behind) and not all(behind)  # people in front of and behind the robot
    truth = json.loads((tmp_path / "demo" / TRUTH_DIR / "demo_000.json").read_text())
    assert truth["camera"]["projection"] == "cylindrical" and truth["camera"]["hfov_deg"] == 360


def test_truth_sidecar_speeds_and_feet_match_the_motion_and_the_boxes(tmp_path):
    cfg = gen_cfg(tmp_path / "demo", n_scenes=2, frames_per_scene=20, render=False, camera_profiles=profile())
    synthetic.ensure_demo_scenes(cfg)
    checked_walk = checked_still = checked_feet = 0
    for i in range(2):
        sim = synthetic.simulate_scene(cfg.generator, i)
        truth = json.loads((tmp_path / "demo" / TRUTH_DIR / f"{sim.name}.json").read_text())
        assert truth["camera"]["width"] == 200 and truth["fps"] == sim.fps
        agents = {str(a.track_id): a for a in sim.agents}
        stems = sim.stems
        for k in range(1, len(stems) - 1):
            dt = sim.times[k + 1] - sim.times[k - 1]
            persons = truth["frames"][stems[k]]["persons"]
            prev, nxt = truth["frames"][stems[k - 1]]["persons"], truth["frames"][stems[k + 1]]["persons"]
            assert truth["frames"][stems[k]]["camera"]["height_m"] == pytest.approx(sim.camera.C[k, 1], abs=1e-3)
            for tid, rec in persons.items():
                a = agents[tid]
                if tid in prev and tid in nxt:  # the foot positions move at the stated speed
                    moved = np.hypot(*np.subtract(nxt[tid]["foot_xz"], prev[tid]["foot_xz"])) / dt
                    assert rec["ground_speed_mps"] == pytest.approx(moved, abs=0.05)
                if a.role in ("passer", "parallel", "radial"):
                    assert 0.7 <= rec["ground_speed_mps"] <= 1.75 and rec["action"] == "walking"
                    checked_walk += 1
                if a.role in ("loner", "standing", "sitting", "bench_stranger"):
                    assert rec["ground_speed_mps"] < MOVING_MPS
                    checked_still += 1
                fig = next(f for f in sim.figures[k] if f.track_id == a.track_id)
                if rec["action"] == "standing" and not fig.truncated and fig.occlusion == "Fully_visible":
                    # the foot point projects near the bottom centre of the person's box
                    uv, _ = sim.camera.project(np.array([rec["foot_xz"][0], 0.0, rec["foot_xz"][1]]), k)
                    x, y, w, h = fig.box
                    assert abs(uv[0] - (x + w / 2)) < 0.35 * w + 2 and abs(uv[1] - (y + h)) < 0.1 * h + 2
                    checked_feet += 1
    assert checked_walk and checked_still and checked_feet


def test_passers_by_come_close_to_groups():
    g = gen_cfg(n_scenes=8, frames_per_scene=24, width=160, height=120).generator
    close = passers = 0
    for i in range(8):
        sim = synthetic.simulate_scene(g, i)
        members = [a for a in sim.agents if a.group >= 0]
        for a in (a for a in sim.agents if a.role in ("passer", "slow", "stop_go")):
            passers += 1
            d = min(np.linalg.norm(a.ground_xz - m.ground_xz, axis=1).min() for m in members)
            close += d < 1.0
    assert passers >= 8 and close >= passers / 3


def test_a_stop_and_go_group_stands_together_while_it_pauses():
    # groups at walking pace: the frame-difference speed below blurs a stroller's short ramp into its pause
    g = gen_cfg(n_scenes=4, frames_per_scene=60, camera_profiles=profile(), group_types={"walking": 1.0},
                stop_go_group_prob=1.0, pause_s=[1.5, 2.0], width=160, height=120,
                group_walking_speed_mps=[0.8, 1.6]).generator
    seen = set()
    for i in range(4):
        sim = synthetic.simulate_scene(g, i)
        doc = synthetic.scene_labels(sim)
        for gid, acts in sim.group_actions.items():
            members = {a.track_id: a for a in sim.agents if a.group == gid}
            speed = np.linalg.norm(np.gradient(next(iter(members.values())).ground_xz, sim.times, axis=0), axis=1)
            for k, act in enumerate(acts):
                seen.add(act)
                if act == "standing":
                    assert speed[k] < MOVING_MPS + 0.1  # (plus the members' sway)
            for k, entries in enumerate(doc["labels"].values()):
                for e in entries:
                    if int(e["label_id"][11:]) in members:
                        assert list(e["action_label"])[0] == acts[k]
                        for it in e["H-interaction"]:
                            assert list(it["inter_labels"])[0] == f"{acts[k]} together"
    assert seen == {"walking", "standing"}


@pytest.mark.parametrize("fps, frames", [(10, 60), (30, 48)])  # 6 s scenes, and the demo's shortest (1.6 s)
def test_a_forming_group_is_together_only_as_its_members_walk_up_and_a_breaking_one_only_as_they_walk_off(
        tmp_path, fps, frames):
    # CAVIAR labels people walking up to meet (joining) and walking apart (split up) as groups: the demo has both
    cfg = gen_cfg(tmp_path / "demo", n_scenes=6, frames_per_scene=frames, render=False, group_types={"standing": 1.0},
                  camera_profiles=profile(fps_choices=[fps]), join_split_prob=1.0, join_split_s=[1.5, 2.0],
                  width=160, height=120)
    synthetic.ensure_demo_scenes(cfg)
    read = {s.name: s for s in load_scenes(cfg, "all")}
    seen = set()
    for i in range(6):
        sim = synthetic.simulate_scene(cfg.generator, i)
        frames = list(synthetic.scene_labels(sim)["labels"].values())
        for gid, acts in sim.group_actions.items():
            members = {a.track_id: a for a in sim.agents if a.group == gid}
            movers = [a for a in members.values() if a.role != "standing"]
            event = movers[0].role
            seen.add(event)
            assert {a.role for a in movers} == {event} and len(movers) >= len(members) - 1
            for k, entries in enumerate(frames):
                keys = {n for e in entries if int(e["label_id"][11:]) in members
                        for it in e["H-interaction"] for n in it["inter_labels"]}
                if acts[k] is None:  # not yet (or no longer) together: no pair listed
                    assert not keys
                elif keys:
                    assert keys <= ({EVENT_LABELS[event]} if acts[k] == event else {"standing together", SECOND_KEY})
                types = {t for pair, t in read[sim.name].frames[k].interactions.items() if set(pair) <= set(members)}
                standing = {INTERACTION_TYPES.index("standing")}
                assert types <= ({NO_TYPE} if acts[k] == event else standing if acts[k] else set())
                talking = {n for e in entries if int(e["label_id"][11:]) in members for n in e["action_label"]}
                assert "talking" not in talking or acts[k] == "standing"  # a conversation needs the group together
            during = [k for k, a in enumerate(acts) if a == event]
            span = sim.times[during[-1]] - sim.times[during[0]]
            assert span <= 2.0 and (span >= 1.5 - 0.1 or 0 in during or len(acts) - 1 in during)
            # every mover is seen walking and standing; the event ends where the last arrival stops (starts where
            # the first departure sets off), within the slowing-down ramp and a frame
            for m in movers:
                assert {m.action_at(k) for k in range(len(acts))} == {"walking", "standing"}
            edge = during[-1] + 1 if event == "joining" else during[0]
            still = range(edge, len(acts)) if event == "joining" else range(edge)
            assert all(m.action_at(k) == "standing" for m in movers for k in still)
            near = [k for k in range(len(acts)) if abs(sim.times[k] - sim.times[edge]) <= WALK_RAMP_S + 1.0 / fps]
            assert any(m.action_at(k) == "walking" for m in movers for k in near)
            # the gap to the group's centre shrinks as they walk up (grows as they walk off), and a walker faces
            # the way it walks
            centre = np.mean([a.ground_xz[-1 if event == "joining" else 0] for a in members.values()], 0)
            for m in movers:
                walking = [k for k in range(len(acts)) if m.action_at(k) == "walking"]
                gap = np.linalg.norm(m.ground_xz - centre, axis=1)
                assert (gap[walking[0]] > gap[-1] + 0.05) if event == "joining" else (gap[walking[-1]] > gap[0] + 0.05)
                velocity = np.gradient(m.ground_xz, sim.times, axis=0)
                fast = np.linalg.norm(velocity, axis=1) > 0.5
                facing = np.stack([np.sin(m.heading), np.cos(m.heading)], 1)
                cosine = (facing * velocity)[fast].sum(1) / np.linalg.norm(velocity[fast], axis=1)
                assert fast.any() and cosine.min() > math.cos(math.radians(15))
            # before it forms (after it breaks up) its pairs are negatives, not missing
            for k, a in enumerate(acts):
                if a is None:
                    frame = read[sim.name].frames[k]
                    ids = sorted(p.track_id for p in frame.persons if p.track_id in members)
                    assert all(pair_key(x, y) not in frame.interactions for x in ids for y in ids if x < y)
    assert seen == {"joining", "splitting"}


@pytest.mark.parametrize("group_speed", [[0.45, 0.55], None])
def test_walking_groups_stroll_at_their_own_speeds_and_people_alone_keep_theirs(group_speed):
    # None: a config written before generator v6, whose groups walk at walking_speed_mps
    g = gen_cfg(n_scenes=4, frames_per_scene=30, camera_profiles=profile(), group_types={"walking": 1.0},
                stop_go_group_prob=0.0, walking_speed_mps=[1.3, 1.4], group_walking_speed_mps=group_speed,
                single_kinds={"passer": 1.0}, width=160, height=120).generator
    lo, hi = group_speed or [1.3, 1.4]
    members = alone = 0
    for i in range(4):
        sim = synthetic.simulate_scene(g, i)
        for a in sim.agents:
            speed = float(np.median(np.linalg.norm(np.gradient(a.ground_xz, sim.times, axis=0), axis=1)))
            if a.group >= 0:
                assert lo - 0.1 <= speed <= hi + 0.1  # (plus the members' sway)
                members += 1
            elif a.role == "passer":
                assert 1.2 <= speed <= 1.5
                alone += 1
    assert members >= 8 and alone >= 4


def test_render_false_writes_no_images_is_faster_and_reads_without_frames(tmp_path):
    over = dict(n_scenes=2, frames_per_scene=8, camera_profiles=profile(sizes=[[640, 480]]))
    t0 = time.perf_counter()
    synthetic.ensure_demo_scenes(gen_cfg(tmp_path / "img", **over))
    with_images = time.perf_counter() - t0
    cfg = gen_cfg(tmp_path / "lab", render=False, **over)
    assert cfg.has_frames is False
    t0 = time.perf_counter()
    synthetic.ensure_demo_scenes(cfg)
    labels_only = time.perf_counter() - t0
    assert not (tmp_path / "lab" / synthetic.IMAGES_DIR).exists()
    assert labels_only < with_images / 2
    for name in ("demo_000", "demo_001"):  # the same labels with or without pixels
        assert ((tmp_path / "lab" / synthetic.LABELS_DIR / f"{name}.json").read_bytes()
                == (tmp_path / "img" / synthetic.LABELS_DIR / f"{name}.json").read_bytes())
    scenes = load_scenes(cfg, "all")
    assert all(f.image_path is None and f.width == 640 for s in scenes for f in s.frames)
    assert sum(len(f.persons) for s in scenes for f in s.frames) > 0


def test_the_large_preset_is_labels_only_and_longer():
    cfg = gen_cfg(preset="large")
    assert cfg.has_frames is False
    p = _params(cfg.generator)
    assert p["render"] is False and p["frames_per_scene"] > gen_cfg().generator.frames_per_scene
    assert _params(gen_cfg().generator)["render"] is True and gen_cfg().has_frames is True


@pytest.mark.parametrize("key, value, said", [
    ("group_size", [6, 2], "data.generator.group_size: need [low, high] with low <= high, got [6, 2]"),
    ("groups_per_scene", [5, 2], "data.generator.groups_per_scene: need [low, high] with low <= high"),
    ("base_fps", 0, "data.generator.base_fps=0 must be an integer >= 1"),
    ("texture_size_px", 0, "data.generator.texture_size_px=0 must be an integer >= 1"),
    ("texture_px_per_m", 0, "data.generator.texture_px_per_m=0.0 must be a number > 0"),
    ("person_height_m", [0, 0], "data.generator.person_height_m=0.0 must be a number in [0.5, 2.5]"),
    ("camera_profiles.robot_low.fps_choices", [0.5], "robot_low.fps_choices: 0.5 is not a whole number of frames"),
    ("camera_profiles.robot_low.fps_choices", [7.5], "robot_low.fps_choices: 7.5 is not a whole number of frames"),
])
def test_a_bad_generator_setting_is_one_sentence_naming_its_key(key, value, said):
    # each gave a ZeroDivisionError or OpenCV traceback, a bare "low >= high", or a 7.5 fps scene recorded as 7
    with pytest.raises(DataError) as caught:
        _params(gen_cfg(**{key: value}).generator)
    assert said in str(caught.value)


def test_box_noise_perturbs_the_labels_by_the_configured_spread(tmp_path):
    """Labelled boxes carry annotation noise (images stay exact): the height of a box changes by about
    white * sqrt(2) of itself between a noisy and a noise-free generation of the same scene."""
    from pairint.config import load_config
    from pairint.data.readers import load_scenes
    from pairint.data.synthetic import ensure_demo_scenes

    def boxes(root, noise):
        ov = [f"data.root={root}", "data.generator.n_scenes=1", "data.generator.frames_per_scene=12",
              "data.generator.render=false", "data.splits.train=[demo_000]", "data.splits.val=[demo_000]",
              f"data.generator.box_noise={{white: {noise}, drift: 0.0, drift_s: 1.0}}"]
        cfg = load_config("stage1", ov)
        ensure_demo_scenes(cfg.data)
        scene = load_scenes(cfg.data, "train")[0]
        return {(f.index, p.track_id): p.box for f in scene.frames for p in f.persons}

    exact, noisy = boxes(tmp_path / "exact", 0.0), boxes(tmp_path / "noisy", 0.05)
    common = sorted(set(exact) & set(noisy))
    assert len(common) > 20
    rel_h = np.array([noisy[k][3] / exact[k][3] - 1 for k in common])
    assert 0.04 < rel_h.std() < 0.11, rel_h.std()
    assert abs(rel_h.mean()) < 0.03  # unbiased
