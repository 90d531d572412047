"""Every registered reader, on its fixture, honours the one scene format (pairint/data/schema.py)."""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pairint.data import readers
from pairint.data.schema import INTERACTION_TYPES, NO_TYPE, Frame, Person, Scene

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "tests" / "fixtures"

for module in readers._MODULES.values():  # registration happens at import
    importlib.import_module(f"pairint.data.readers.{module}")

# case id -> (reader, conf/data file, fixture root, overrides)
CASES = {
    "jrdb": ("jrdb", "jrdb", FIXTURES / "jrdb", {}),
    "jrdb-filtered": ("jrdb", "jrdb", FIXTURES / "jrdb", {"filters.occlusion": True, "filters.edge": True}),
    # the JRDB fixture's 3760-px panorama boxes read with demo's 648 x 486 frame: allow them 5 frame widths
    "demo-conf-on-jrdb": ("jrdb", "demo", FIXTURES / "jrdb", {"box_margin": 5.0}),
    "social_cad": ("social_cad", "cad", FIXTURES / "cad", {}),
    "cvml-caviar": ("cvml", "caviar", FIXTURES / "cvml" / "groups", {}),
    "cvml-pets": ("cvml", "pets2009", FIXTURES / "cvml" / "boxes", {"video": None}),
    "mot": ("mot", "mot", FIXTURES / "mot", {"image_width": 640, "image_height": 480, "fps": 25.0}),
    "eth_ucy": ("eth_ucy", "eth_ucy", FIXTURES / "eth_ucy", {}),
    # two components read as one, scenes named COMPONENT/SCENE
    "mix": ("mix", "mix", FIXTURES, {"components": {
        "caviar": {"weight": 1.0, "root": str(FIXTURES / "cvml" / "groups")},
        "cad": {"weight": 2.0, "root": str(FIXTURES / "cad")}}}),
}
VALID_TYPES = {NO_TYPE, *range(len(INTERACTION_TYPES))}


def test_every_registered_reader_has_a_fixture_case():
    assert set(readers.READERS) <= {reader for reader, *_ in CASES.values()}


def data_cfg(case: str):
    reader, conf, root, overrides = CASES[case]
    cfg = OmegaConf.create({"data": OmegaConf.load(REPO / "pairint" / "conf" / "data" / f"{conf}.yaml")}).data
    cfg.root = str(root)
    for key, value in overrides.items():
        OmegaConf.update(cfg, key, value, merge=False)
    assert cfg.reader == reader
    return cfg


def scenes_of(case: str) -> list[Scene]:
    reader, _, root, _ = CASES[case]
    return readers.get_reader(reader).read_scenes(root, None, data_cfg(case))


@pytest.mark.parametrize("case", sorted(CASES))
def test_reader_output_follows_the_scene_format(case):
    scenes = scenes_of(case)
    assert isinstance(scenes, list) and scenes
    reader, _, root, _ = CASES[case]
    names = readers.get_reader(reader).scene_names(root, data_cfg(case))
    assert [s.name for s in scenes] == names
    for scene in scenes:
        assert isinstance(scene, Scene) and scene.frames and scene.fps > 0
        indices = [f.index for f in scene.frames]
        times = [f.time for f in scene.frames]
        assert indices == sorted(set(indices)), f"{scene.name}: frames not sorted by index"
        assert all(b > a for a, b in zip(times, times[1:])), f"{scene.name}: times not increasing"
        for frame in scene.frames:
            assert isinstance(frame, Frame)
            ids = [p.track_id for p in frame.persons]
            assert len(ids) == len(set(ids)), f"{scene.name} frame {frame.index}: duplicate track ids"
            boxless = [p.box is None for p in frame.persons]
            # a frame is all boxes (an image of that size) or all ground positions (ETH/UCY: no image)
            assert not any(boxless) or all(boxless), f"{scene.name} frame {frame.index}: mixes boxes and none"
            if not any(boxless):
                assert frame.width > 0 and frame.height > 0
            for p in frame.persons:
                assert isinstance(p, Person) and isinstance(p.track_id, int)
                if p.box is None:
                    assert p.ground is not None and all(math.isfinite(v) for v in p.ground)
                else:
                    assert len(p.box) == 4 and all(math.isfinite(v) for v in p.box)
                    assert p.box[2] > 0 and p.box[3] > 0
                assert p.visibility is None or 0.0 <= p.visibility <= 1.0
            for (a, b), kind in frame.interactions.items():
                assert a < b and a in ids and b in ids, f"{scene.name} frame {frame.index}: bad pair {(a, b)}"
                assert kind in VALID_TYPES
            if not frame.labelled:
                assert frame.interactions == {}
            if frame.groups is not None:
                assert set(frame.groups) <= set(ids)


def test_fixtures_exercise_positives_and_types():
    """The labelled fixtures together cover every type and untyped positives (so the contract is not vacuous)."""
    kinds = set()
    for case in ("jrdb", "social_cad", "cvml-caviar"):
        for scene in scenes_of(case):
            for frame in scene.frames:
                kinds.update(frame.interactions.values())
    assert kinds == VALID_TYPES


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_root_holding_none_of_the_readers_files_is_an_error_naming_it(case, tmp_path):
    """A mistyped data.root or data.files must not read as a dataset of no scenes (an empty split scores 0
    pairs, or nothing at all, as if that were a result)."""
    from pairint.data.schema import DataError

    reader, *_ = CASES[case]
    cfg = data_cfg(case)
    cfg.root = str(tmp_path / "root")
    for sub in ("labels_dir", "annotations_dir"):  # folders a reader needs before it lists anything
        if cfg.get(sub):
            (tmp_path / "root" / str(cfg[sub])).mkdir(parents=True)
    (tmp_path / "root").mkdir(exist_ok=True)
    for name in cfg.get("components") or {}:
        cfg.components[name].root = cfg.root
    with pytest.raises(DataError, match=f"no scenes under {tmp_path / 'root'}"):
        readers.get_reader(reader).read_scenes(Path(cfg.root), None, cfg)


def _copied_case(case: str, tmp_path: Path):
    """The case's config over a copy of its fixture folders (files may be edited)."""
    import shutil

    cfg = data_cfg(case)
    cfg.root = str(shutil.copytree(cfg.root, tmp_path / "root"))
    for name in cfg.get("components") or {}:
        comp = cfg.components[name]
        comp.root = str(shutil.copytree(comp.root, tmp_path / name))
    return cfg


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_cache_key_follows_the_contents_of_every_file_a_scene_is_read_from(case, tmp_path):
    """Each reader lists the files its scenes come from (the one each scene names as its source among them),
    and the feature cache's key of a dataset on disk changes with any of them, and only with their content."""
    from pairint.features.cache import cache_key

    reader, *_ = CASES[case]
    cfg = _copied_case(case, tmp_path)
    scenes = readers.get_reader(reader).read_scenes(Path(cfg.root), None, cfg)
    names = [s.name for s in scenes]
    listed = {name: readers.get_reader(reader).source_files(Path(cfg.root), [name], cfg) for name in names}
    for scene in scenes:
        if scene.source is not None:
            assert Path(scene.source) in listed[scene.name], f"{scene.name}: read from a file it does not list"
        assert any(p.is_file() for p in listed[scene.name]), f"{scene.name}: lists none of its files"
    if cfg.get("generator") is not None:
        return  # a generated dataset's tables are keyed by its generator's hash (test_stage1), not by its files
    before = cache_key("stage1", cfg, names, {})
    for path in sorted({p for files in listed.values() for p in files if p.is_file()}):
        original = path.read_bytes()
        path.write_bytes(original + b"\n")
        assert cache_key("stage1", cfg, names, {}) != before, f"{path.name} edited, key unchanged"
        path.write_bytes(original)  # same content, a new mtime: the tables still hold
        assert cache_key("stage1", cfg, names, {}) == before


def test_a_jrdb_sidecar_added_or_edited_changes_the_cache_key(tmp_path):
    """scene_info (image size, focal length) and odometry change a scene's features: adding one where there was
    none, or editing it, gives its tables a new key."""
    from pairint.features.cache import cache_key

    cfg = _copied_case("jrdb", tmp_path)
    cfg.scene_info_dir, cfg.odometry_dir = "scene_info", "odometry"
    names = readers.get_reader("jrdb").scene_names(Path(cfg.root), cfg)
    keys = [cache_key("stage1", cfg, names, {})]
    info = Path(cfg.root) / "scene_info" / f"{names[0]}.json"
    info.parent.mkdir()
    info.write_text('{"width": 3760, "height": 480, "panoramic": true}')
    keys.append(cache_key("stage1", cfg, names, {}))
    info.write_text('{"width": 3760, "height": 480, "panoramic": true, "focal_px": 600.0}')
    keys.append(cache_key("stage1", cfg, names, {}))
    assert readers.get_reader("jrdb").read_scenes(Path(cfg.root), [names[0]], cfg)[0].frames[0].focal_px == 600.0
    odometry = Path(cfg.root) / "odometry" / f"{names[0]}.json"
    odometry.parent.mkdir()
    odometry.write_text('{"frames": {}}')
    keys.append(cache_key("stage1", cfg, names, {}))
    assert len(set(keys)) == 4


def test_a_time_block_is_read_from_its_whole_scenes_files():
    cfg = data_cfg("eth_ucy")
    reader = readers.get_reader("eth_ucy")
    name = reader.scene_names(FIXTURES / "eth_ucy", cfg)[0]
    whole = reader.source_files(FIXTURES / "eth_ucy", [name], cfg)
    assert whole and all(p.is_file() for p in whole)
    assert reader.source_files(FIXTURES / "eth_ucy", [f"{name}/block0", f"{name}/block1"], cfg) == whole


def test_a_mot_scenes_video_is_keyed_by_its_content(tmp_path):
    """The frames a scene's flow is computed from come from its video: other frames, a new key."""
    import shutil

    import cv2
    import numpy as np

    from pairint.features.cache import cache_key

    root = tmp_path / "mot"
    root.mkdir()
    shutil.copy(FIXTURES / "mot" / "walk.txt", root / "walk.txt")
    cfg = data_cfg("mot")
    cfg.root, cfg.image_width, cfg.image_height, cfg.fps = str(root), None, None, None

    def write_video(level: int) -> None:
        writer = cv2.VideoWriter(str(root / "walk.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25, (640, 480))
        for _ in range(12):
            writer.write(np.full((480, 640, 3), level, np.uint8))
        writer.release()

    write_video(40)
    listed = readers.get_reader("mot").source_files(root, ["walk"], cfg)
    assert root / "walk.avi" in listed and root / "walk.txt" in listed
    assert readers.get_reader("mot").read_scenes(root, ["walk"], cfg)[0].video_path == root / "walk.avi"
    before = cache_key("stage2", cfg, ["walk"], {})
    write_video(200)
    assert cache_key("stage2", cfg, ["walk"], {}) != before
