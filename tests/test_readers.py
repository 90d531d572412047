"""Per-reader behaviour on the hand-written fixtures (counts checked by hand) and on the real data in
../shared/data (skipped when absent)."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pairint.data.readers import get_reader, load_scenes, split_scene_names
from pairint.data.readers.jrdb import pair_type
from pairint.data.readers.social_cad import sequence_number
from pairint.data.schema import NO_TYPE, DataError
from pairint.data.stats import dataset_stats, format_stats, scene_stats
from pairint.data.video import FrameReader, frame_image

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "tests" / "fixtures"
SHARED = (REPO / ".." / "shared" / "data").resolve()  # same folder as conftest.shared_data; module-scoped here
WALK, STAND, SIT = 0, 1, 2
CAFE, HALL = "cafe-2019-01-01_0", "quiet-hall-2019-01-02_0"


def data_cfg(name: str, root: Path, **overrides):
    """conf/data/<name>.yaml as the ``data`` group (so ${data.*} interpolations resolve), root and keys overridden."""
    cfg = OmegaConf.create({"data": OmegaConf.load(REPO / "pairint" / "conf" / "data" / f"{name}.yaml")}).data
    cfg.root = str(root)
    for key, value in overrides.items():
        OmegaConf.update(cfg, key, value, merge=False)
    return cfg


def read(cfg, names=None):
    return get_reader(str(cfg.reader)).read_scenes(Path(cfg.root), names, cfg)


def by_name(scenes):
    return {s.name: s for s in scenes}


def persons(frame):
    return [p.track_id for p in frame.persons]


def write_video(path: Path, n: int, size=(64, 48), fps=12.0) -> None:
    """Frame i is a flat grey of value 40*i, so a read frame can be told apart from its neighbours."""
    fourcc = cv2.VideoWriter_fourcc(*("MJPG" if path.suffix == ".avi" else "mp4v"))
    writer = cv2.VideoWriter(str(path), fourcc, fps, size)
    assert writer.isOpened()
    for i in range(n):
        writer.write(np.full((size[1], size[0], 3), 40 * i, np.uint8))
    writer.release()


def grey_level(img: np.ndarray) -> int:
    return int(round(float(img.mean()) / 40.0))


# ----------------------------------------------------------------------------------------------- JRDB


@pytest.fixture
def jrdb_scenes():
    return by_name(read(data_cfg("jrdb", FIXTURES / "jrdb")))


def test_jrdb_reads_every_scene_with_hand_checked_pairs(jrdb_scenes):
    assert sorted(jrdb_scenes) == [CAFE, HALL]
    f0, f1, f2 = jrdb_scenes[CAFE].frames
    # luggage:1 is not a person
    assert persons(f0) == [1, 2, 3, 4, 5]
    # (1,2) listed on both; (3,4) only on the higher id 4 and its first key is "conversation";
    # (1,5) has only a non-three type.
    assert f0.interactions == {(1, 2): WALK, (1, 5): NO_TYPE, (3, 4): STAND}
    # standing+sitting -> sitting (priority walking, sitting, standing); "hugging" -> untyped
    assert persons(f1) == [1, 2, 3, 4, 5, 6]
    assert f1.interactions == {(1, 2): SIT, (3, 4): NO_TYPE, (4, 5): WALK}
    # HHI fallback key, two labels
    assert persons(f2) == [1, 2, 7]
    assert f2.interactions == {(1, 2): WALK}
    stats = scene_stats([jrdb_scenes[CAFE]])
    assert (stats["persons"], stats["positive"], stats["pairs"]) == (14, 7, 10 + 15 + 3)
    assert (stats["walking"], stats["standing"], stats["sitting"], stats["untyped"]) == (3, 1, 1, 2)


def test_jrdb_box_visibility_time_and_geometry(jrdb_scenes):
    f0, f1, f2 = jrdb_scenes[CAFE].frames
    assert f0.persons[0].box == (1000.0, 100.0, 50.0, 150.0)
    assert [p.visibility for p in f0.persons] == [1.0, 0.75, 0.25, 1.0, 1.0]
    assert f1.persons[2].visibility == 0.0  # Fully_occluded
    assert [p.visibility for p in f2.persons] == [None, None, 1.0]  # no occlusion attribute
    assert (f1.width, f1.height, f1.panoramic, f1.labelled) == (3760, 480, True, True)
    assert f1.time == pytest.approx(1 / 15)
    hall = jrdb_scenes[HALL]
    assert [f.index for f in hall.frames] == [0, 15]  # the file lists 000015 first
    assert [f.time for f in hall.frames] == pytest.approx([0.0, 1.0])


def test_jrdb_pair_type_rule():
    assert pair_type({"walking together", "standing together", "sitting together"}) == WALK
    assert pair_type({"standing together", "sitting together"}) == SIT
    assert pair_type({"conversation", "standing together"}) == STAND
    assert pair_type({"hugging"}) == NO_TYPE
    assert pair_type(set()) == NO_TYPE


def test_jrdb_missing_partner_is_a_counted_logged_skip(caplog):
    with caplog.at_level(logging.WARNING, logger="pairint.data.readers.jrdb"):
        read(data_cfg("jrdb", FIXTURES / "jrdb"), [CAFE])
    msgs = [r.getMessage() for r in caplog.records]
    assert any("skipped 1 interactions whose partner is not in the frame" in m and "pedestrian:9" in m for m in msgs)


def test_jrdb_occlusion_filter_drops_persons_and_their_pairs():
    cfg = data_cfg("jrdb", FIXTURES / "jrdb", **{"filters.occlusion": True})
    f0, f1, f2 = by_name(read(cfg))[CAFE].frames
    assert persons(f0) == [1, 2, 4, 5]
    assert f0.interactions == {(1, 2): WALK, (1, 5): NO_TYPE}
    assert persons(f1) == [1, 2, 4, 5, 6]
    assert f1.interactions == {(1, 2): SIT, (4, 5): WALK}
    assert persons(f2) == [7]  # no occlusion attribute counts as not visible
    assert f2.interactions == {}


def test_jrdb_edge_filter_drops_persons_near_the_panorama_border():
    cfg = data_cfg("jrdb", FIXTURES / "jrdb", **{"filters.edge": True, "filters.edge_margin": 200})
    f0, f1, _ = by_name(read(cfg))[CAFE].frames
    assert persons(f0) == [1, 2, 3, 4]  # x=100 < 200
    assert f0.interactions == {(1, 2): WALK, (3, 4): STAND}
    assert persons(f1) == [1, 2, 3, 4, 6]  # 3600+100 > 3760-200
    assert f1.interactions == {(1, 2): SIT, (3, 4): NO_TYPE}


def test_jrdb_frame_step_keeps_every_nth_annotated_frame():
    scenes = by_name(read(data_cfg("jrdb", FIXTURES / "jrdb", frame_step=2)))
    assert [f.index for f in scenes[CAFE].frames] == [0, 2]
    assert [f.index for f in scenes[HALL].frames] == [0]


def test_a_scenes_frame_rate_is_that_of_the_frames_kept():
    # the jrdb fixture's frame numbers count a 15 fps clock (conf/data/jrdb.yaml); every other frame is 7.5 fps
    cfg = data_cfg("jrdb", FIXTURES / "jrdb")
    full, half = by_name(read(cfg)), by_name(read(data_cfg("jrdb", FIXTURES / "jrdb", frame_step=2)))
    assert full[CAFE].fps == half[CAFE].fps == float(cfg.fps)
    assert full[CAFE].frame_rate == pytest.approx(float(cfg.fps))
    assert half[CAFE].frame_rate == pytest.approx(float(cfg.fps) / 2)
    assert len(half[HALL].frames) == 1 and half[HALL].frame_rate == float(cfg.fps)  # no spacing to read


def test_jrdb_image_path_is_set_and_read(tmp_path):
    root = tmp_path / "jrdb"
    shutil.copytree(FIXTURES / "jrdb", root)
    scene = by_name(read(data_cfg("jrdb", root)))[CAFE]
    expected = root / "images" / "image_stitched" / CAFE / "000001.jpg"
    assert scene.frames[1].image_path == expected and not expected.exists()
    expected.parent.mkdir(parents=True)
    cv2.imwrite(str(expected), np.full((48, 376, 3), 120, np.uint8))
    img = frame_image(scene, scene.frames[1])
    assert img.shape == (48, 376, 3) and img.dtype == np.uint8


def test_jrdb_named_scenes_only():
    scenes = read(data_cfg("jrdb", FIXTURES / "jrdb"), [HALL])
    assert [s.name for s in scenes] == [HALL]


def test_splits_that_share_a_scene_are_warned_about_once(caplog):
    cfg = data_cfg("jrdb", FIXTURES / "jrdb", splits={"train": [CAFE, HALL], "val": [HALL], "_dev": [CAFE, HALL]})
    with caplog.at_level("WARNING", logger="pairint.data.readers"):
        assert split_scene_names(cfg, "val") == [HALL]
        split_scene_names(cfg, "train")
    said = [r.getMessage() for r in caplog.records if "share" in r.getMessage()]
    assert said == [f"data=jrdb: data.splits.train and data.splits.val share 1 scene(s) ['{HALL}']: scores on one "
                    "are not held out from the other"]  # once, and a task's union (_dev) is no hold-out
    caplog.clear()
    with caplog.at_level("WARNING", logger="pairint.data.readers"):  # disjoint, or identical (a refit): nothing said
        split_scene_names(data_cfg("jrdb", FIXTURES / "jrdb", splits={"train": [CAFE], "val": [HALL]}), "val")
        split_scene_names(data_cfg("jrdb", FIXTURES / "jrdb", splits={"train": [CAFE, HALL], "val": [HALL, CAFE]}),
                          "val")
    assert not [r for r in caplog.records if "share" in r.getMessage()]


def test_cad_split_names_that_alias_one_sequence_are_an_overlap(caplog):
    cfg = data_cfg("cad", FIXTURES / "cad", splits={"train": [1, 2], "val": ["seq1"], "test": ["seq01_annotations.txt"]})
    with caplog.at_level("WARNING", logger="pairint.data.readers"):
        split_scene_names(cfg, "train")
    said = sorted(r.getMessage() for r in caplog.records if "share" in r.getMessage())
    assert len(said) == 2 and "data.splits.train and data.splits.val share 1 scene(s) ['seq1']" in said[1]
    assert "data.splits.train and data.splits.test share 1 scene(s) ['seq01_annotations.txt']" in said[0]


def test_a_rest_split_holds_the_scenes_no_other_split_lists():
    cfg = data_cfg("jrdb", FIXTURES / "jrdb", splits={"train": "rest", "val": [HALL]})
    assert split_scene_names(cfg, "val") == [HALL]
    assert split_scene_names(cfg, "train") == [CAFE]
    assert [s.name for s in load_scenes(cfg, "train")] == [CAFE]
    cfg.splits.test = None  # a split set to null lists nothing
    cfg.splits._dev = [CAFE, HALL]  # a union a task builds (cross-validation's _dev) is not a hold-out
    assert split_scene_names(cfg, "train") == [CAFE]


@pytest.mark.parametrize("splits, message", [
    ({"train": "rest", "val": "rest"}, "only one split can be 'rest'"),
    ({"train": "the others", "val": [HALL]}, "data.splits.train must list scene names or be 'rest'"),
    ({"train": "rest", "val": [HALL, CAFE]}, "data.splits.train=rest is empty"),
])
def test_a_bad_rest_split_is_a_data_error_naming_the_key(splits, message):
    cfg = data_cfg("jrdb", FIXTURES / "jrdb", splits=splits)
    with pytest.raises(DataError, match=message):
        split_scene_names(cfg, "train")


def test_demo_config_keys_work_with_the_jrdb_reader():
    cfg = data_cfg("demo", FIXTURES / "jrdb", box_margin=5.0)  # 3760-px panorama boxes in a 648-px frame
    scene = by_name(read(cfg))[CAFE]
    f = scene.frames[1]
    assert (f.width, f.height, f.panoramic) == (648, 486, False)
    assert scene.fps == 30 and f.time == pytest.approx(1 / 30)
    assert f.interactions == {(1, 2): SIT, (3, 4): NO_TYPE, (4, 5): WALK}


# ------------------------------------------------------------------------------------------------ CAD


@pytest.fixture
def cad_scenes():
    return by_name(read(data_cfg("cad", FIXTURES / "cad")))


def test_cad_hand_checked_groups_and_types(cad_scenes):
    assert sorted(cad_scenes) == ["1", "2"]  # 1_annotations.txt and seq02_annotations.txt (with a header line)
    f1, f11, f21 = cad_scenes["1"].frames
    assert [f.index for f in (f1, f11, f21)] == [1, 11, 21]
    assert f1.persons[0].box == (100.0, 100.0, 50.0, 150.0)  # x1y1x2y2 -> xywh
    assert f1.interactions == {(1, 2): WALK, (3, 4): STAND}  # Walking; Talking; 5 alone
    assert f1.groups == {1: 1, 2: 1, 3: 2, 4: 2, 5: 3}
    # group 1 now has 3 members; group 2 has Crossing(1) and Talking(5): tie -> smallest id 1 -> walking
    assert f11.interactions == {(1, 2): WALK, (1, 5): WALK, (2, 5): WALK, (3, 4): WALK}
    assert f21.interactions == {(1, 2): NO_TYPE}  # NA
    stats = scene_stats([cad_scenes["1"]])
    counts = [stats[k] for k in ("persons", "positive", "walking", "standing", "untyped")]
    assert counts == [13, 7, 5, 1, 1]
    assert cad_scenes["2"].frames[0].interactions == {(1, 2): STAND}  # Queuing


def test_cad_frame_geometry_time_and_image_path(cad_scenes):
    f11 = cad_scenes["1"].frames[1]
    assert (f11.width, f11.height, f11.panoramic) == (720, 480, False)
    assert f11.time == pytest.approx(11 / 30)
    assert f11.image_path == FIXTURES / "cad" / "seq01" / "frame0011.jpg"
    assert cad_scenes["2"].frames[0].image_path == FIXTURES / "cad" / "seq02" / "frame0001.jpg"


@pytest.mark.parametrize(
    "name, seq",
    [(30, 30), ("30", 30), ("seq30", 30), ("seq03", 3), ("03", 3), ("30_annotations.txt", 30),
     ("seq30_annotations.txt", 30)],
)
def test_cad_scene_name_forms(name, seq):
    assert sequence_number(name) == seq


def test_cad_scene_names_map_to_the_files():
    cfg = data_cfg("cad", FIXTURES / "cad")
    for name in ["1", "seq1", "01", "1_annotations.txt"]:
        assert [s.name for s in read(cfg, [name])] == ["1"]
    assert [s.name for s in read(cfg, ["seq02"])] == ["2"]
    with pytest.raises(DataError, match="not a sequence number"):
        sequence_number("cafe")


def test_cad_no_group_id_marks_persons_alone():
    f1 = by_name(read(data_cfg("cad", FIXTURES / "cad", no_group_id=2)))["1"].frames[0]
    assert f1.interactions == {(1, 2): WALK}
    assert f1.groups == {1: 1, 2: 1, 5: 3}


# ----------------------------------------------------------------------------------------------- CVML


@pytest.fixture
def cvml_scenes():
    return by_name(read(data_cfg("caviar", FIXTURES / "cvml" / "groups")))


def test_cvml_groups_give_pairs_and_types(cvml_scenes, caplog):
    assert sorted(cvml_scenes) == ["alone", "meet"]
    f0, f1, f2, f3 = cvml_scenes["meet"].frames
    assert f0.persons[0].box == (40.0, 70.0, 20.0, 60.0)  # centre (50, 100), 20x60
    assert f0.interactions == {(0, 1): WALK}  # moving
    assert f1.interactions == {(0, 1): WALK, (2, 3): STAND}  # interacting
    assert f2.interactions == {(1, 2): NO_TYPE, (1, 3): NO_TYPE, (2, 3): NO_TYPE}  # split up, 3 members
    assert f2.groups == {1: 1, 2: 1, 3: 1}
    assert f3.interactions == {}  # partner 7 is not in the frame
    assert [f.time for f in (f0, f3)] == pytest.approx([0.0, 3 / 25])
    alone = cvml_scenes["alone"]
    assert [len(f.persons) for f in alone.frames] == [2, 1]
    assert all(f.interactions == {} and f.groups == {} and f.labelled for f in alone.frames)


def test_cvml_member_not_in_frame_is_counted(caplog):
    with caplog.at_level(logging.WARNING, logger="pairint.data.readers.cvml"):
        read(data_cfg("caviar", FIXTURES / "cvml" / "groups"), ["meet"])
    assert any("skipped 1 group members not in the frame" in r.getMessage() for r in caplog.records)


def test_cvml_unlabelled_boxes_pets_style():
    cfg = data_cfg("pets2009", FIXTURES / "cvml" / "boxes", video=None)
    (scene,) = read(cfg)
    assert scene.name == "view" and scene.video_path is None
    assert [len(f.persons) for f in scene.frames] == [2, 3, 1]
    assert all(not f.labelled and f.interactions == {} and f.groups is None for f in scene.frames)
    assert scene.frames[1].time == pytest.approx(1 / 7)
    x, y, w, h = scene.frames[0].persons[0].box  # id 9: centre (500.125, 190.75), 30.5 x 70.25
    assert (x + w / 2, y + h / 2, w, h) == pytest.approx((500.125, 190.75, 30.5, 70.25))


def test_cvml_frames_folder_in_number_order(tmp_path):
    root = tmp_path / "cvml"
    shutil.copytree(FIXTURES / "cvml" / "groups", root)
    (root / "meet").mkdir()
    for i in range(12):  # img10 and img11 must come after img9, not after img1
        cv2.imwrite(str(root / "meet" / f"img{i}.jpg"), np.full((24, 32, 3), 40 * (i % 6), np.uint8))
    (scene,) = read(data_cfg("caviar", root, frames_dir="{scene}"), ["meet"])
    assert [f.image_path.name for f in scene.frames] == ["img0.jpg", "img1.jpg", "img2.jpg", "img3.jpg"]
    assert grey_level(frame_image(scene, scene.frames[2])) == 2


def test_cvml_frames_folder_with_a_missing_image_keeps_the_others_at_their_numbers(tmp_path):
    # img1 was never written: frame 2's boxes go with img2, not with the second image on disk (the old list
    # position); frame 1 has no image and is said to have none
    root = tmp_path / "cvml"
    shutil.copytree(FIXTURES / "cvml" / "groups", root)
    (root / "meet").mkdir()
    for i in (0, 2, 3):
        cv2.imwrite(str(root / "meet" / f"img{i}.jpg"), np.full((24, 32, 3), 40 * i, np.uint8))
    cfg = data_cfg("caviar", root, frames_dir="{scene}", skip_invalid=True)
    (scene,) = read(cfg, ["meet"])
    by_index = {f.index: f.image_path.name if f.image_path else None for f in scene.frames}
    assert by_index[0] == "img0.jpg" and by_index[2] == "img2.jpg" and by_index[3] == "img3.jpg"
    assert by_index.get(1) is None


def test_cvml_objects_of_a_non_person_role_are_left_out_of_persons_and_groups(tmp_path):
    # CAVIAR's left luggage: an object with role "leaving object", grouped with its owner
    def obj(oid, xc, role):
        return (f'<object id="{oid}"><box xc="{xc}" yc="100" w="20" h="40"/><hypothesislist><hypothesis id="1" '
                f'evaluation="1.0"><role evaluation="1.0">{role}</role></hypothesis></hypothesislist></object>')

    frame = (f'<frame number="0"><objectlist>{obj(0, 50, "walker")}{obj(1, 80, "leaving object")}'
             f'{obj(2, 200, "walker")}{obj(3, 230, "walker")}</objectlist><grouplist>'
             '<group id="0"><members>0,1</members><situation>leaving object</situation></group>'
             '<group id="1"><members>2,3</members><situation>moving</situation></group></grouplist></frame>')
    (tmp_path / "lb.xml").write_text(f'<?xml version="1.0"?><dataset>{frame}</dataset>')
    (scene,) = read(data_cfg("caviar", tmp_path), ["lb"])  # the data's own convention: the bag is a member
    assert persons(scene.frames[0]) == [0, 1, 2, 3] and set(scene.frames[0].interactions) == {(0, 1), (2, 3)}
    (scene,) = read(data_cfg("caviar", tmp_path, non_person_roles=["Leaving Object"]), ["lb"])
    assert persons(scene.frames[0]) == [0, 2, 3] and set(scene.frames[0].interactions) == {(2, 3)}


def test_cvml_video_frames(tmp_path):
    root = tmp_path / "cvml"
    shutil.copytree(FIXTURES / "cvml" / "boxes", root)
    write_video(root / "clip.avi", 3)
    (scene,) = read(data_cfg("pets2009", root, video="clip.avi"))
    assert scene.video_path == root / "clip.avi"
    assert [f.video_frame for f in scene.frames] == [0, 1, 2]
    assert grey_level(frame_image(scene, scene.frames[2])) == 2


# ------------------------------------------------------------------------------------------------ MOT


def test_mot_frames_confidence_and_time():
    cfg = data_cfg("mot", FIXTURES / "mot", image_width=640, image_height=480, fps=25.0, min_confidence=0.5)
    (scene,) = read(cfg)
    assert scene.name == "walk"
    assert [f.index for f in scene.frames] == [1, 2, 3, 5]
    assert [persons(f) for f in scene.frames] == [[1, 2], [1, 2], [1, 2, 3], [2]]  # conf 0.3 dropped
    assert [f.time for f in scene.frames] == pytest.approx([0, 1 / 25, 2 / 25, 4 / 25])
    assert all(not f.labelled and f.image_path is None and f.video_frame is None for f in scene.frames)
    assert scene.frames[3].persons[0].box == (58.0, 22.5, 30.5, 60.0)
    (scene,) = read(data_cfg("mot", FIXTURES / "mot", image_width=640, image_height=480, fps=25.0))
    assert persons(scene.frames[0]) == [1, 2, 3]  # min_confidence 0 keeps it


def test_mot_ground_truth_rows_keep_people_by_class_with_their_visibility(tmp_path):
    # MOT17 gt.txt: frame,id,x,y,w,h,flag,class,visibility; flag 0 marks what the benchmark does not score
    (tmp_path / "gt.txt").write_text("1,1,10,20,30,60,1,1,0.8\n"    # pedestrian
                                     "1,2,100,20,80,40,0,3,1.0\n"   # car
                                     "1,3,200,20,30,60,0,7,0.5\n"   # static person (not scored, still a person)
                                     "1,4,300,20,30,60,0,12,1.0\n"  # reflection
                                     "2,1,12,20,30,60,1,1,1.7\n")   # visibility read as at most 1
    common = dict(image_width=640, image_height=480, fps=25.0, files="gt.txt")
    (scene,) = read(data_cfg("mot", tmp_path, ground_truth=True, **common), ["gt"])
    assert [persons(f) for f in scene.frames] == [[1, 3], [1]]
    assert [p.visibility for p in scene.frames[0].persons] == [0.8, 0.5] and scene.frames[1].persons[0].visibility == 1
    (scene,) = read(data_cfg("mot", tmp_path, ground_truth=True, person_classes=[1], **common), ["gt"])
    assert [persons(f) for f in scene.frames] == [[1], [1]]
    # a tracker's 9-column output (boxmot: frame,id,x,y,w,h,conf,cls,-1) is not ground truth by default
    (tmp_path / "gt.txt").write_text("1,1,10,20,30,60,0.9,0,-1\n1,2,100,20,30,60,0.8,0,-1\n")
    (scene,) = read(data_cfg("mot", tmp_path, **common), ["gt"])
    assert persons(scene.frames[0]) == [1, 2] and scene.frames[0].persons[0].visibility is None
    (tmp_path / "gt.txt").write_text("1,1,10,20,30,60,0.9\n")
    with pytest.raises(DataError, match="data.ground_truth=true expects MOTChallenge ground truth, 9 columns"):
        read(data_cfg("mot", tmp_path, ground_truth=True, **common), ["gt"])


def test_reader_settings_of_the_wrong_kind_are_errors_naming_the_key():
    with pytest.raises(DataError, match="data.min_confidence must be a number"):
        read(data_cfg("mot", FIXTURES / "mot", image_width=640, image_height=480, fps=25.0, min_confidence=None))
    with pytest.raises(DataError, match="data.activity_types key 'Crossing'.*is not a number"):
        read(data_cfg("cad", FIXTURES / "cad", activity_types={"Crossing": "walking"}))


def test_a_comma_separated_cad_file_says_its_columns_not_no_frames(tmp_path):
    (tmp_path / "social_CAD").mkdir()
    (tmp_path / "social_CAD" / "3_annotations.txt").write_text("1,100,100,150,250,1,4,1,1\n" * 3)
    with pytest.raises(DataError, match=r"3_annotations.txt:1: expected 9 columns .* got 1"):
        read(data_cfg("cad", tmp_path), ["3"])


def test_mot_frame_step_keeps_every_nth_frame():
    cfg = data_cfg("mot", FIXTURES / "mot", image_width=640, image_height=480, fps=25.0, frame_step=2)
    (scene,) = read(cfg)
    assert [f.index for f in scene.frames] == [1, 3]
    assert [f.time for f in scene.frames] == pytest.approx([0, 2 / 25])
    assert scene.frame_rate == pytest.approx(12.5)


def test_mot_size_and_fps_from_the_video(tmp_path):
    shutil.copy(FIXTURES / "mot" / "walk.txt", tmp_path / "walk.txt")
    write_video(tmp_path / "walk.avi", 5, size=(128, 96), fps=12.0)  # walk.txt's boxes lie within 2x the frame
    (scene,) = read(data_cfg("mot", tmp_path))
    f5 = scene.frames[-1]
    assert (f5.width, f5.height, scene.fps) == (128, 96, 12.0)
    assert scene.video_path == tmp_path / "walk.avi"
    assert (f5.index, f5.video_frame, f5.time) == (5, 4, pytest.approx(4 / 12))
    assert grey_level(frame_image(scene, f5)) == 4


def test_mot_frames_folder(tmp_path):
    shutil.copy(FIXTURES / "mot" / "walk.txt", tmp_path / "walk.txt")
    (tmp_path / "walk").mkdir()
    for n in range(1, 6):
        cv2.imwrite(str(tmp_path / "walk" / f"{n:06d}.jpg"), np.full((96, 120, 3), 40 * n, np.uint8))
    (scene,) = read(data_cfg("mot", tmp_path, fps=10.0))
    assert (scene.frames[0].width, scene.frames[0].height) == (120, 96)
    assert scene.frames[-1].image_path == tmp_path / "walk" / "000005.jpg"
    assert grey_level(frame_image(scene, scene.frames[-1])) == 5


def test_a_frames_folder_cut_from_a_longer_clip_is_said_and_read_by_number_when_asked(tmp_path, caplog):
    # walk.txt labels MOT frames 1, 2, 3, 5; the folder holds images numbered 3..7, as extracted from a clip
    shutil.copy(FIXTURES / "mot" / "walk.txt", tmp_path / "walk.txt")
    (tmp_path / "walk").mkdir()
    for n in range(3, 8):
        cv2.imwrite(str(tmp_path / "walk" / f"{n:06d}.jpg"), np.full((96, 120, 3), 40 * (n - 2), np.uint8))
    with caplog.at_level("WARNING"):
        (scene,) = read(data_cfg("mot", tmp_path, fps=10.0, invalid="skip"))
    assert "first image is numbered 3" in caplog.text and "data.image_numbers=frame" in caplog.text
    assert scene.frames[0].image_path.name == "000003.jpg"  # the documented default: counted from the first
    (scene,) = read(data_cfg("mot", tmp_path, fps=10.0, invalid="skip", image_numbers="frame"))
    by_index = {f.index: f.image_path.name if f.image_path else None for f in scene.frames}
    assert by_index == {1: None, 2: None, 3: "000003.jpg", 5: "000005.jpg"}
    assert grey_level(frame_image(scene, scene.frames[-1])) == 3
    with pytest.raises(DataError, match="data.image_numbers must be one of position/frame"):
        read(data_cfg("mot", tmp_path, fps=10.0, image_numbers="name"))


def test_mot_without_media_or_sizes_is_an_error(tmp_path):
    shutil.copy(FIXTURES / "mot" / "walk.txt", tmp_path / "walk.txt")
    with pytest.raises(DataError, match=r"walk\.txt: cannot tell image_width, image_height, fps"):
        read(data_cfg("mot", tmp_path))


# ---------------------------------------------------------------------------------------------- video


def test_frame_reader_sequential_grab_and_seek_agree(tmp_path):
    shutil.copy(FIXTURES / "mot" / "walk.txt", tmp_path / "walk.txt")
    write_video(tmp_path / "walk.avi", 6, size=(128, 96))
    (scene,) = read(data_cfg("mot", tmp_path))
    frames = {f.video_frame: f for f in scene.frames}  # video frames 0, 1, 2, 4
    with FrameReader(scene, max_grab=1) as reader:
        levels = [grey_level(reader.image(frames[k])) for k in (0, 1, 2, 4, 0, 2)]  # sequential, grab, seek back
    assert levels == [0, 1, 2, 4, 0, 2]


# ---------------------------------------------------------------------------------------------- stats


def test_dataset_stats_and_table():
    cfg = data_cfg("jrdb", FIXTURES / "jrdb", splits={"train": [CAFE], "val": [HALL]})
    stats = dataset_stats(cfg, ["train", "val"])
    assert stats["train"]["positive"] == 7 and stats["train"]["frames"] == 3
    assert stats["val"] == {**stats["val"], "scenes": 1, "frames": 2, "persons": 3, "pairs": 1, "positive": 0}
    table = format_stats(stats).splitlines()
    assert len(table) == 3 and table[1].split()[:6] == ["train", "1", "3", "3", "14", "28"]
    assert len({len(line) for line in table}) == 1  # aligned
    mot = data_cfg("mot", FIXTURES / "mot", image_width=640, image_height=480, fps=25.0)
    assert list(dataset_stats(mot)) == ["all"]  # no splits in conf


# ------------------------------------------------------------------------------------------ real data

CAVIAR_CLIPS = {
    "br1gt", "br2gt", "br4gt", "bww1gt", "fcgt", "fomdgt1", "fomdgt3", "fra1gt", "lb1gt", "lbbcgt",
    "lbgt", "lbpugt", "ms3ggt", "mws1gt", "mwt2gt", "rffgt", "ricgt", "rwgt", "spgt", "wk1gt",
}
# from ../shared/data/README.md
CAVIAR_TYPED = {"lb1gt", "ms3ggt", "mws1gt", "mwt2gt", "rffgt", "rwgt", "spgt", "wk1gt"}
CAVIAR_UNTYPED_ONLY = {"fcgt", "fomdgt1", "fomdgt3", "fra1gt", "lbgt", "lbpugt"}


@pytest.fixture(scope="module")
def caviar():
    if not (SHARED / "caviar").is_dir():
        pytest.skip(f"real CAVIAR data not present at {SHARED / 'caviar'}")
    return data_cfg("caviar", SHARED / "caviar")


@pytest.fixture(scope="module")
def caviar_scenes(caviar):
    return by_name(load_scenes(caviar, "all"))


@pytest.mark.shared_data
def test_caviar_all_clips_and_which_have_positives(caviar_scenes):
    assert set(caviar_scenes) == CAVIAR_CLIPS
    typed, untyped_only, none = set(), set(), set()
    for name, scene in caviar_scenes.items():
        s = scene_stats([scene])
        assert s["sitting"] == 0
        if s["walking"] + s["standing"]:
            typed.add(name)
        elif s["positive"]:
            untyped_only.add(name)
        else:
            none.add(name)
    assert typed == CAVIAR_TYPED
    assert untyped_only == CAVIAR_UNTYPED_ONLY
    assert none == CAVIAR_CLIPS - CAVIAR_TYPED - CAVIAR_UNTYPED_ONLY


@pytest.mark.shared_data
def test_caviar_first_frame_of_lb1gt(caviar_scenes):
    f0 = caviar_scenes["lb1gt"].frames[0]
    assert persons(f0) == [0, 1, 2]
    assert f0.persons[0].box == (184 - 27.5, 204 - 15, 55, 30)  # xc=184 yc=204 w=55 h=30
    assert f0.interactions == {(1, 2): WALK} and f0.groups == {1: 0, 2: 0}


@pytest.mark.shared_data
def test_caviar_split_by_clip(caviar, caviar_scenes):
    train = set(map(str, caviar.splits.train))
    val = set(map(str, caviar.splits.val))
    assert not train & val
    assert train | val == set(caviar_scenes)
    s = dataset_stats(caviar, ["val"])["val"]
    assert s["walking"] > 0 and s["standing"] > 0


@pytest.fixture(scope="module")
def pets():
    if not (SHARED / "pets2009" / "PETS2009-S2L1.xml").is_file():
        pytest.skip(f"real PETS 2009 data not present at {SHARED / 'pets2009'}")
    return data_cfg("pets2009", SHARED / "pets2009")


@pytest.mark.shared_data
def test_pets2009_counts_and_video(pets):
    (scene,) = load_scenes(pets, "all")
    assert len(scene.frames) == 795
    assert len({p.track_id for f in scene.frames for p in f.persons}) == 19
    assert scene.n_persons == 4650
    assert not any(f.labelled for f in scene.frames)
    if not (SHARED / "pets2009" / "vtest.avi").is_file():
        pytest.skip("vtest.avi not present")
    img = frame_image(scene, scene.frames[0])
    assert img.shape == (576, 768, 3) and img.dtype == np.uint8
    with FrameReader(scene) as reader:
        later, again = reader.image(scene.frames[100]), reader.image(scene.frames[0])
    assert np.array_equal(again, img) and not np.array_equal(later, img)


def test_a_mix_keeps_what_each_component_accepts(tmp_path):
    # each component's reader checks its scenes with that dataset's own data.box_margin / data.invalid; read
    # through a mix they are not checked again with the mix's defaults
    shutil.copytree(FIXTURES / "cvml" / "groups", tmp_path / "g")
    clip = tmp_path / "g" / "alone.xml"
    clip.write_text(clip.read_text().replace('xc="100" yc="60"', 'xc="-600" yc="60"', 1))
    alone = read(data_cfg("caviar", tmp_path / "g", box_margin=5.0), ["alone"])[0]
    mix = data_cfg("mix", tmp_path)
    mix.components = OmegaConf.create({"caviar": {"weight": 1.0, "root": str(tmp_path / "g"), "box_margin": 5.0}})
    mixed = read(mix, ["caviar/alone"])[0]
    assert [p.box for p in mixed.frames[0].persons] == [p.box for p in alone.frames[0].persons]
    assert any(p.box[0] < 0 for p in mixed.frames[0].persons)
    mix.components.caviar.box_margin = 1.0  # the component's own check still holds
    with pytest.raises(DataError, match="data.box_margin=1"):
        read(mix, ["caviar/alone"])
