"""The synthetic demo scene generator: determinism, the exact JRDB label format, label rules, geometry,
ego-motion, hard negatives, the ensure/reuse logic and the round trip through the JRDB reader."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pairint.data import synthetic
from pairint.data.synthetic.bodies import _overlap
from pairint.data.synthetic.render import _background, _pixel_grid, _scene_assets
from pairint.data.schema import INTERACTION_TYPES, NO_TYPE, DataError

REPO = Path(__file__).resolve().parents[1]
LABELS = synthetic.LABELS_DIR
IMAGES = synthetic.IMAGES_DIR


def data_cfg(root: Path | None = None, **gen):
    """The data=demo config group (interpolations resolved against a ``data`` root), generator overridden."""
    cfg = OmegaConf.create({"data": OmegaConf.load(REPO / "pairint" / "conf" / "data" / "demo.yaml")})
    for key, value in gen.items():
        OmegaConf.update(cfg, f"data.generator.{key}", value, merge=False)
    if root is not None:
        cfg.data.root = str(root)
    return cfg.data


def one_camera(**over) -> dict:
    """A single pinhole camera profile (robot height), for tests that need one kind of camera."""
    prof = dict(weight=1.0, panoramic=False, height_m=[0.8, 1.6], tilt_deg=[0, 8], hfov_deg=[55, 90],
                sizes=[[160, 120]], fps_choices=[10, 15, 30], ego_motion_prob=0.5, ego_kinds=["pan", "forward", "wobble"],
                distance_m=[2.5, 14.0])
    prof.update(over)
    return {"test": prof}


def tiny(root: Path | None = None, **gen):
    base = dict(n_scenes=2, frames_per_scene=6, width=160, height=120, workers=1)
    base.update(gen)
    return data_cfg(root, **base)


def read_labels(root: Path, name: str) -> dict:
    return json.loads((root / LABELS / f"{name}.json").read_text())


def listed_pairs(doc: dict) -> dict[str, dict[tuple[int, int], set[str]]]:
    """Per frame key: pair -> union of inter_labels keys over both persons' listings."""
    out = {}
    for key, entries in doc["labels"].items():
        pairs: dict[tuple[int, int], set[str]] = {}
        for e in entries:
            a = int(e["label_id"].split(":")[1])
            for it in e["H-interaction"]:
                b = int(it["pair"].split(":")[1])
                pairs.setdefault((min(a, b), max(a, b)), set()).update(it["inter_labels"])
        out[key] = pairs
    return out


@pytest.fixture(scope="module")
def default_sims():
    """The first 36 scenes of the default config (val, test and Stage 1's training scenes among them; all 108
    would triple these tests' time for the same per-scene checks), simulated (labels only, no pixels)."""
    g = data_cfg().generator
    return [synthetic.simulate_scene(g, i) for i in range(min(36, int(g.n_scenes)))]


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo_tiny") / "demo"
    names = synthetic.generate_demo_scenes(tiny().generator, root)
    assert names == ["demo_000", "demo_001"]
    return root


# --------------------------------------------------------------------------------------------- determinism


def test_same_seed_gives_identical_json_and_images(tmp_path, tiny_root):
    again = tmp_path / "again"
    synthetic.generate_demo_scenes(tiny().generator, again)
    for name in ("demo_000", "demo_001"):
        assert (again / LABELS / f"{name}.json").read_bytes() == (tiny_root / LABELS / f"{name}.json").read_bytes()
        imgs = sorted((tiny_root / IMAGES / name).iterdir())
        assert imgs and [p.name for p in imgs] == sorted(p.name for p in (again / IMAGES / name).iterdir())
        for p in imgs:
            assert (again / IMAGES / name / p.name).read_bytes() == p.read_bytes()


def test_different_seed_changes_the_scenes(tmp_path, tiny_root):
    other = tmp_path / "other"
    synthetic.generate_demo_scenes(tiny(seed=1).generator, other)
    assert (other / LABELS / "demo_000.json").read_bytes() != (tiny_root / LABELS / "demo_000.json").read_bytes()


def test_worker_processes_do_not_change_the_output(tmp_path, tiny_root):
    par = tmp_path / "par"
    synthetic.generate_demo_scenes(tiny(n_scenes=4, workers=2).generator, par)
    for name in ("demo_000", "demo_001"):
        assert (par / LABELS / f"{name}.json").read_bytes() == (tiny_root / LABELS / f"{name}.json").read_bytes()
    assert (par / LABELS / "demo_003.json").is_file()


# --------------------------------------------------------------------------------------------- format


def test_json_has_the_exact_jrdb_structure(tiny_root):
    occlusions = set(synthetic.OCCLUSION_NAMES)
    n_people = 0
    for name in ("demo_000", "demo_001"):
        doc = read_labels(tiny_root, name)
        assert set(doc) == {"labels"}
        assert doc["labels"], "a scene without frames"
        for key, entries in doc["labels"].items():
            assert re.fullmatch(r"\d{6}\.jpg", key)
            assert (tiny_root / IMAGES / name / key).is_file()
            ids = [e["label_id"] for e in entries]
            assert len(ids) == len(set(ids))
            for e in entries:
                n_people += 1
                assert set(e) == {"label_id", "box", "attributes", "action_label", "H-interaction"}
                assert re.fullmatch(r"pedestrian:\d+", e["label_id"])
                assert len(e["box"]) == 4 and all(isinstance(v, (int, float)) for v in e["box"])
                assert e["attributes"]["occlusion"] in occlusions
                assert e["attributes"]["truncated"] in ("true", "false")
                assert set(e["action_label"]) & {"walking", "standing", "sitting"}
                assert all(v == 1 for v in e["action_label"].values())
                for it in e["H-interaction"]:
                    assert set(it) == {"pair", "box_pair", "inter_labels"}
                    assert re.fullmatch(r"pedestrian:\d+", it["pair"]) and it["pair"] in ids
                    assert it["pair"] != e["label_id"]
                    partner = next(p for p in entries if p["label_id"] == it["pair"])
                    assert it["box_pair"] == partner["box"]
                    keys = list(it["inter_labels"])
                    # the type key comes first; a forming or breaking-up group's label stands alone
                    assert keys[0] in {f"{t} together" for t in INTERACTION_TYPES} or keys == [keys[0]] and (
                        keys[0] in synthetic.EVENT_LABELS.values())
                    assert all(v == 1 for v in it["inter_labels"].values())
    assert n_people > 0


def test_boxes_lie_inside_the_image_with_positive_size(tiny_root):
    W, H = 160, 120
    for name in ("demo_000", "demo_001"):
        for entries in read_labels(tiny_root, name)["labels"].values():
            for e in entries:
                x, y, w, h = e["box"]
                assert w >= 4 and h >= 4  # generator.min_box_px
                assert x >= 0 and y >= 0 and x + w <= W + 1e-6 and y + h <= H + 1e-6


def test_images_have_the_configured_size(tiny_root):
    img = cv2.imread(str(tiny_root / IMAGES / "demo_000" / "000000.jpg"))
    assert img is not None and img.shape == (120, 160, 3)


def test_stems_count_base_clock_ticks_and_frame_rates_vary(tiny_root, default_sims):
    g = tiny().generator
    for i, name in enumerate(("demo_000", "demo_001")):
        sim = synthetic.simulate_scene(g, i)
        step = g.base_fps // sim.fps
        stems = sorted(int(Path(k).stem) for k in read_labels(tiny_root, name)["labels"])
        assert stems == [k * step for k in range(g.frames_per_scene)]
        assert sorted(int(p.stem) for p in (tiny_root / IMAGES / name).iterdir()) == stems
    fps = {s.fps for s in default_sims}
    profiles = data_cfg().generator.camera_profiles
    assert len(fps) > 1 and fps <= {f for prof in profiles.values() for f in prof.fps_choices}
    for s in default_sims:
        assert s.fps in profiles[s.camera.profile].fps_choices
    for s in default_sims:
        assert s.stems[1] == f"{30 // s.fps:06d}"


def test_a_frame_rate_that_does_not_divide_the_base_clock_is_refused():
    with pytest.raises(DataError, match="fps_choices"):
        synthetic.simulate_scene(tiny(camera_profiles=one_camera(fps_choices=[7])).generator, 0)


def test_a_missing_generator_key_is_named():
    g = OmegaConf.to_container(tiny().generator)
    del g["group_size"]
    with pytest.raises(DataError, match="group_size"):
        synthetic.simulate_scene(g, 0)
    g = OmegaConf.to_container(tiny().generator)
    del g["camera_profiles"]["robot_mid"]["hfov_deg"]
    with pytest.raises(DataError, match="robot_mid: missing keys \\['hfov_deg'\\]"):
        synthetic.simulate_scene(g, 0)
    g = OmegaConf.to_container(tiny(group_types={"standing": 1.0}, join_split_prob=1.0).generator)
    assert any(a.role in ("joining", "splitting") for a in synthetic.simulate_scene(g, 0).agents)
    del g["join_split_s"]  # optional (configs before generator v8 have neither), but needed with join_split_prob
    with pytest.raises(DataError, match="join_split_s: needed when join_split_prob > 0"):
        synthetic.simulate_scene(g, 0)
    del g["join_split_prob"]  # such a config: no group forms or breaks up
    assert not any(a.role in ("joining", "splitting") for a in synthetic.simulate_scene(g, 0).agents)


def test_an_unknown_preset_is_named():
    with pytest.raises(DataError, match="preset='huge'"):
        synthetic.simulate_scene(tiny(preset="huge").generator, 0)


# --------------------------------------------------------------------------------------------- labels


def test_labelled_pairs_are_exactly_the_visible_same_group_pairs(default_sims):
    for sim in default_sims:
        group = sim.group_of()
        doc = synthetic.scene_labels(sim)
        for k, ((key, pairs), figs) in enumerate(zip(listed_pairs(doc).items(), sim.figures)):
            visible = sorted(f.track_id for f in figs)
            expected = {(a, b) for a, b in itertools.combinations(visible, 2)
                        if group[a] >= 0 and group[a] == group[b] and sim.group_type_at(group[a], k) is not None}
            assert set(pairs) == expected, f"{sim.name} {key}"
            for (a, b), keys in pairs.items():
                # the group's action in this frame: a walking group that pauses stands together meanwhile, a
                # forming or breaking-up group carries its event's label
                kind = sim.group_type_at(group[a], k)
                assert (synthetic.EVENT_LABELS.get(kind) or f"{kind} together") in keys
                assert sim.pair_type(a, b, k) == sim.group_type_at(group[a], k)
                assert sim.pair_type(a, b) == sim.group_types[group[a]]


def test_all_three_types_and_a_second_key_occur_in_the_default_config(default_sims):
    keys = set()
    for sim in default_sims:
        for pairs in listed_pairs(synthetic.scene_labels(sim)).values():
            for ks in pairs.values():
                keys |= ks
    assert {"walking together", "standing together", "sitting together", synthetic.SECOND_KEY} <= keys


def test_pairs_are_listed_on_one_or_both_persons(default_sims):
    counts = {"both": 0, "one": 0}
    for sim in default_sims:
        for entries in synthetic.scene_labels(sim)["labels"].values():
            listed = [(int(e["label_id"][11:]), int(it["pair"][11:])) for e in entries for it in e["H-interaction"]]
            seen = {(min(a, b), max(a, b)) for a, b in listed}
            for p in seen:
                n = sum(1 for a, b in listed if (min(a, b), max(a, b)) == p)
                counts["both" if n == 2 else "one"] += 1
    assert counts["both"] > 0 and counts["one"] > 0


def test_hard_negatives_exist(default_sims):
    """Some frame has a non-interacting pair closer in the image than an interacting pair of that frame."""
    found = 0
    for sim in default_sims:
        for figs in sim.figures:
            pos, neg = [], []
            for f, g in itertools.combinations(figs, 2):
                d = np.hypot(f.box[0] + f.box[2] / 2 - g.box[0] - g.box[2] / 2,
                             f.box[1] + f.box[3] / 2 - g.box[1] - g.box[3] / 2)
                (pos if sim.pair_type(f.track_id, g.track_id) else neg).append(d)
            if pos and neg and min(neg) < max(pos):
                found += 1
    assert found > 0
    roles = {a.role for s in default_sims for a in s.agents if a.group < 0}
    assert {"passer", "loner"} <= roles


def test_occluded_persons_have_a_nearer_person_over_them(default_sims):
    n_occluded = 0
    for sim in default_sims:
        for figs in sim.figures:
            for f in figs:
                if f.occlusion == synthetic.OCCLUSION_NAMES[0]:
                    continue
                n_occluded += 1
                assert any(g.depth < f.depth and _overlap(f.box, g.box) for g in figs)
    assert n_occluded > 0


def test_box_geometry_and_motion_carry_the_type(default_sims):
    """Seated boxes are squatter; walkers move more between frames than standing people (static cameras)."""
    aspect = {t: [] for t in INTERACTION_TYPES}
    speed = {"walking": [], "standing": []}
    for sim in default_sims:
        agents = {a.track_id: a for a in sim.agents}
        for k, figs in enumerate(sim.figures):
            for f in figs:
                aspect[agents[f.track_id].action_at(k)].append(f.box[3] / f.box[2])
        if not sim.camera.static:
            continue
        for k, (prev, cur) in enumerate(zip(sim.figures, sim.figures[1:]), start=1):
            before = {f.track_id: f.box for f in prev}
            action = {tid: a.action_at(k) for tid, a in agents.items()}
            for f in cur:
                if f.track_id in before and action[f.track_id] in speed and not f.truncated:
                    b = before[f.track_id]
                    move = np.hypot(f.box[0] + f.box[2] / 2 - b[0] - b[2] / 2, f.box[1] + f.box[3] - b[1] - b[3])
                    speed[action[f.track_id]].append(move * sim.fps / f.box[3])  # box heights per second
    assert np.median(aspect["sitting"]) < 0.8 * np.median(aspect["standing"])
    assert np.median(speed["walking"]) > 3 * np.median(speed["standing"])


# --------------------------------------------------------------------------------------------- ego-motion


def _background_flow(root: Path, name: str, sim) -> float:
    """90th percentile of the Farneback flow magnitude between the first and last frame, over pixels away from
    every person box (a percentile, not the median: under forward motion the sky and far ground stay put)."""
    files = [root / IMAGES / name / f"{s}.jpg" for s in sim.stems]
    a = cv2.cvtColor(cv2.imread(str(files[0])), cv2.COLOR_BGR2GRAY)
    b = cv2.cvtColor(cv2.imread(str(files[-1])), cv2.COLOR_BGR2GRAY)
    flow = cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 3, 15, 3, 5, 1.2, 0)
    mask = np.ones(a.shape, bool)
    for figs in (sim.figures[0], sim.figures[-1]):
        for f in figs:
            x, y, w, h = f.box
            mask[max(0, int(y) - 8):int(y + h) + 8, max(0, int(x) - 8):int(x + w) + 8] = False
    assert mask.mean() > 0.2
    return float(np.percentile(np.linalg.norm(flow[mask], axis=-1), 90))


@pytest.mark.parametrize("kind", ["pan", "forward", "wobble"])
def test_ego_motion_moves_the_whole_background(tmp_path, kind):
    over = dict(ego_motion=True, camera_profiles=one_camera(ego_motion_prob=1.0, ego_kinds=[kind], fps_choices=[10]),
                n_scenes=1, pan_deg_s=[8, 8], forward_mps=[1.0, 1.0], wobble_deg=[1.5, 1.5], wobble_hz=[1.0, 1.0],
                width=240, height=180, groups_per_scene=[1, 1], singles_per_scene=[1, 1])  # (the background shows)
    cfg = tiny(**over)
    synthetic.generate_demo_scenes(cfg.generator, tmp_path)
    sim = synthetic.simulate_scene(cfg.generator, 0)
    assert sim.camera.kinds == (kind,)
    assert _background_flow(tmp_path, "demo_000", sim) > 1.0


def test_a_static_camera_keeps_the_background_still(tmp_path):
    cfg = tiny(ego_motion=False, camera_profiles=one_camera(fps_choices=[10]), n_scenes=1, width=240, height=180)
    synthetic.generate_demo_scenes(cfg.generator, tmp_path)
    sim = synthetic.simulate_scene(cfg.generator, 0)
    assert sim.camera.static
    assert _background_flow(tmp_path, "demo_000", sim) < 0.1
    a, b = (cv2.imread(str(tmp_path / IMAGES / "demo_000" / f"{s}.jpg")) for s in (sim.stems[0], sim.stems[-1]))
    shift, _ = cv2.phaseCorrelate(np.float32(cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)),
                                  np.float32(cv2.cvtColor(b, cv2.COLOR_BGR2GRAY)))
    assert np.hypot(*shift) < 0.5


def test_pan_shifts_the_image_by_phase_correlation(tmp_path):
    cfg = tiny(ego_motion=True, camera_profiles=one_camera(ego_motion_prob=1.0, ego_kinds=["pan"], fps_choices=[10]),
               pan_deg_s=[8, 8], n_scenes=1, width=240, height=180)
    sim = synthetic.simulate_scene(cfg.generator, 0)
    assets = _scene_assets(sim)
    grid = _pixel_grid(sim.camera)
    a, b = (np.float32(cv2.cvtColor(_background(sim, assets, k, grid), cv2.COLOR_BGR2GRAY)) for k in (0, 5))
    shift, _ = cv2.phaseCorrelate(a, b)
    # 8 deg/s for 0.5 s seen with focal length f: about f * tan(4 deg) pixels sideways
    expected = sim.camera.f * np.tan(np.radians(4.0))
    assert abs(abs(shift[0]) - expected) < 0.25 * expected


# --------------------------------------------------------------------------------------------- ensure / CLI


def test_ensure_generates_once_and_reuses(tmp_path):
    cfg = tiny(tmp_path / "demo")
    root = synthetic.ensure_demo_scenes(cfg)
    assert root == tmp_path / "demo"
    marker = json.loads((root / synthetic.MARKER).read_text())
    assert marker["config_hash"] == synthetic.config_hash(cfg.generator)
    assert sorted(p.stem for p in (root / LABELS).glob("*.json")) == ["demo_000", "demo_001"]
    stamp = (root / LABELS / "demo_000.json").stat().st_mtime_ns
    synthetic.ensure_demo_scenes(cfg)
    assert (root / LABELS / "demo_000.json").stat().st_mtime_ns == stamp
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".demo.tmp")] == []
    assert root.stat().st_mode & 0o777 == 0o777 & ~_umask()  # a plain folder's permissions, not mkdtemp's 0700


def _umask() -> int:
    import os

    old = os.umask(0)
    os.umask(old)
    return old


def test_ensure_regenerates_when_the_config_changes(tmp_path):
    synthetic.ensure_demo_scenes(tiny(tmp_path / "demo"))
    before = (tmp_path / "demo" / LABELS / "demo_000.json").read_bytes()
    synthetic.ensure_demo_scenes(tiny(tmp_path / "demo", seed=5, n_scenes=1))
    assert sorted(p.stem for p in (tmp_path / "demo" / LABELS).glob("*.json")) == ["demo_000"]
    assert (tmp_path / "demo" / LABELS / "demo_000.json").read_bytes() != before
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".demo.") and not p.name.endswith(".lock")]
    assert leftovers == []


def test_folders_a_killed_generation_left_are_cleared_by_the_next_one(tmp_path):
    # kill -9 (or an out-of-memory kill) runs no cleanup: its temporary folder (hundreds of MB at the default
    # size) and a replaced folder caught between its two renames stayed beside data.root for good
    killed = [tmp_path / ".demo.tmp-99999-deadbeef", tmp_path / ".demo.old-abc123"]
    for folder in killed:
        (folder / "labels").mkdir(parents=True)
        (folder / "labels" / "demo_000.json").write_text("{}")
    other = tmp_path / ".other.tmp-1-cafe"  # another root's: not this generation's to clear
    other.mkdir()
    synthetic.ensure_demo_scenes(tiny(tmp_path / "demo"))
    assert not any(f.exists() for f in killed) and other.is_dir()
    assert (tmp_path / "demo" / synthetic.MARKER).is_file()

def test_ensure_refuses_to_replace_a_folder_that_is_not_a_demo(tmp_path):
    root = tmp_path / "mine"
    root.mkdir()
    (root / "notes.txt").write_text("keep me")
    with pytest.raises(DataError, match="not a pairint demo folder"):
        synthetic.ensure_demo_scenes(tiny(root))
    assert (root / "notes.txt").read_text() == "keep me"


def test_demo_command_summarises_and_force_regenerates(tmp_path):
    cfg = tiny(tmp_path / "demo")
    line = synthetic.demo_command(cfg, force=False)
    assert "\n" not in line and "2 scenes" in line and "12 frames" in line and "generated" in line
    assert "reused" in synthetic.demo_command(cfg, force=False)
    stamp = (tmp_path / "demo" / LABELS / "demo_000.json").stat().st_mtime_ns
    assert "generated" in synthetic.demo_command(cfg, force=True)
    assert (tmp_path / "demo" / LABELS / "demo_000.json").stat().st_mtime_ns != stamp


# --------------------------------------------------------------------------------------------- JRDB reader


def test_the_jrdb_reader_loads_the_written_scenes(tmp_path):
    from pairint.data.readers import load_scenes

    cfg = tiny(tmp_path / "demo")
    scenes = load_scenes(cfg, "all")  # generates on first use
    assert [s.name for s in scenes] == ["demo_000", "demo_001"]
    g = cfg.generator
    for i, scene in enumerate(scenes):
        sim = synthetic.simulate_scene(g, i)
        assert len(scene.frames) == g.frames_per_scene
        group = sim.group_of()
        for k, (frame, figs, stem) in enumerate(zip(scene.frames, sim.figures, sim.stems)):
            assert frame.time == pytest.approx(int(stem) / g.base_fps)
            assert (frame.width, frame.height) == (g.width, g.height)  # forced size, from scene_info
            assert frame.panoramic == sim.camera.panoramic
            assert frame.image_path is not None and frame.image_path.is_file()
            assert sorted(p.track_id for p in frame.persons) == sorted(f.track_id for f in figs)
            # the labelled boxes, annotation noise included (images are drawn from the exact figures)
            labelled = synthetic.scene_labels(sim)["labels"][f"{stem}.jpg"]
            boxes = {int(e["label_id"].split(":")[1]): tuple(e["box"]) for e in labelled}
            for p in frame.persons:
                assert p.box == pytest.approx(boxes[p.track_id])
            kinds = {(a, b): sim.pair_type(a, b, k) for a, b in itertools.combinations(sorted(boxes), 2)
                     if group[a] >= 0 and group[a] == group[b]}
            # a forming or breaking-up group's pairs are positives without a type; before (after) it, none
            expected = {pair: INTERACTION_TYPES.index(t) if t in INTERACTION_TYPES else NO_TYPE
                        for pair, t in kinds.items() if t is not None}
            assert frame.interactions == expected


def test_a_steep_narrow_camera_that_never_sees_the_horizon_renders(tmp_path):
    """A camera pitched ~55 degrees down with a 30-degree field of view: the top of its view lies below the
    horizon, which once gave the background panorama a negative height (a ValueError in np.linspace)."""
    cam = one_camera(height_m=[10.0, 10.0], tilt_deg=[50, 60], hfov_deg=[30, 30], distance_m=[6.0, 7.0],
                     ego_motion_prob=0.0, ego_kinds=["wobble"])
    g = tiny(n_scenes=1, frames_per_scene=2, camera_profiles=cam).generator
    assert synthetic.generate_demo_scenes(g, tmp_path / "demo") == ["demo_000"]
    assert len(list((tmp_path / "demo" / IMAGES).rglob("*.jpg"))) == 2
