"""Bad input: a DataError whose message names the file and the record, or a counted, logged skip where
skipping is the documented choice."""

from __future__ import annotations

import json
import logging
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from pairint.data.readers import load_scenes
from pairint.data.schema import NO_TYPE, DataError, Frame, Scene
from pairint.data.video import FrameReader, frame_image
from tests.test_readers import data_cfg, read

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "tests" / "fixtures"
LABELS = "labels/labels_2d_activity_social_stitched"


def raises_naming(*parts: str):
    """pytest.raises(DataError) whose message contains every part (file, record, reason)."""
    return pytest.raises(DataError, match=".*".join(re.escape(p) for p in parts))


# ----------------------------------------------------------------------------------------------- JRDB


def jrdb_file(tmp_path: Path, text: str) -> tuple[object, Path]:
    path = tmp_path / LABELS / "s.json"
    path.parent.mkdir(parents=True)
    path.write_text(text)
    return data_cfg("jrdb", tmp_path), path


def one_person(box, label_id="pedestrian:1", **extra) -> str:
    return json.dumps({"labels": {"000003.jpg": [{"label_id": label_id, "box": box, **extra}]}})


def test_jrdb_malformed_json(tmp_path):
    cfg, path = jrdb_file(tmp_path, '{"labels": {"000000.jpg": [')
    with raises_naming(str(path), "not valid JSON"):
        read(cfg)


def test_jrdb_without_labels_mapping(tmp_path):
    cfg, path = jrdb_file(tmp_path, '{"frames": []}')
    with raises_naming(str(path), "'labels'"):
        read(cfg)


@pytest.mark.parametrize(
    "box, reason",
    [([10, 10, 0, 50], "zero or negative size"), ([10, 10, 20, -5], "zero or negative size"),
     ([10, 10, 20], "4 numbers"), ("oops", "4 numbers")],
)
def test_jrdb_bad_box(tmp_path, box, reason):
    cfg, path = jrdb_file(tmp_path, one_person(box))
    with raises_naming(str(path), "frame 000003.jpg pedestrian:1", reason):
        read(cfg)


def test_jrdb_nan_coordinates(tmp_path):
    cfg, path = jrdb_file(tmp_path, '{"labels": {"000003.jpg": [{"label_id": "pedestrian:1", "box": [NaN, 1, 2, 3]}]}}')
    with raises_naming(str(path), "frame 000003.jpg pedestrian:1", "non-finite"):
        read(cfg)


@pytest.mark.parametrize(
    "odometry, reason",
    [('{"frames": {"000003": [1.0, 2.0]}}', "ego pose must be"),
     ('{"frames": {"000003": [1.0, NaN, 0.0]}}', "not finite"),
     ('{"frames": {"000003": [1.0, "2", 0.0]}}', "ego pose must be"),
     ('{"frames": {"000004": [1.0, 2.0, 0.0]}}', "no pose for frame 000003"),
     ('{"frames": [[1.0, 2.0, 0.0]]}', "'frames'"),
     ('{"poses": {}}', "'frames'"),
     ('not json', "'frames'"),
     ('{"frames": {"000003": [1' + '0' * 400 + ', 0, 0]}}', "ego pose must be"),  # beyond a float
     ('{"frames": ' + '[' * 100000 + ']' * 100000 + '}', "'frames'")],  # nested past the parser's recursion
)
def test_jrdb_bad_odometry_names_the_file_and_frame(tmp_path, odometry, reason):
    # the camera's pose per frame (a robot's odometry, odometry_dir): a bad record is an error naming the file
    cfg, _ = jrdb_file(tmp_path, one_person([10, 10, 20, 50]))
    cfg.odometry_dir = "odometry"
    odo = tmp_path / "odometry" / "s.json"
    odo.parent.mkdir()
    odo.write_text(odometry)
    with raises_naming(str(odo), reason):
        read(cfg)


def test_every_readers_ego_pose_is_checked():
    # validate_scene (every registered reader's scenes pass it) refuses a bad pose whatever the reader
    from pairint.data.schema import Person, validate_scene

    def scene(pose):
        frame = Frame(index=3, time=0.0, width=100, height=80, persons=[Person(1, (10.0, 10.0, 20.0, 40.0))],
                      ego_pose=pose)
        return Scene(name="s", frames=[frame], fps=10.0, source=Path("my/odometry.csv"))

    assert validate_scene(scene([1, 2, 0.5])).frames[0].ego_pose == (1.0, 2.0, 0.5)
    with raises_naming("my/odometry.csv: frame 3", "ego pose", "not finite"):
        validate_scene(scene((0.0, float("inf"), 0.0)))


def test_pairs_and_groups_must_name_persons_of_their_frame():
    # a reader (or a hand-made Scene) whose labels name a track without a box in that frame
    from pairint.data.schema import Person, validate_scene

    def scene(interactions=None, groups=None):
        frame = Frame(index=3, time=0.0, width=100, height=80, interactions=interactions or {}, groups=groups,
                      persons=[Person(1, (10.0, 10.0, 20.0, 40.0)), Person(2, (50.0, 10.0, 20.0, 40.0))])
        return Scene(name="s", frames=[frame], fps=10.0, source=Path("my/labels.json"))

    assert validate_scene(scene({(1, 2): 0}, {1: 0, 2: 0})).frames[0].groups == {1: 0, 2: 0}
    with raises_naming("my/labels.json: frame 3", "pair (1, 9)"):
        validate_scene(scene({(1, 9): 0}))
    with raises_naming("my/labels.json: frame 3", "track 9"):
        validate_scene(scene(groups={1: 0, 9: 0}))


def test_jrdb_odometry_is_read_per_frame_and_optional(tmp_path):
    cfg, _ = jrdb_file(tmp_path, one_person([10, 10, 20, 50]))
    assert read(cfg)[0].frames[0].ego_pose is None  # no odometry_dir
    cfg.odometry_dir = "odometry"
    assert read(cfg)[0].frames[0].ego_pose is None  # no file for the scene: a still camera
    (tmp_path / "odometry").mkdir()
    (tmp_path / "odometry" / "s.json").write_text('{"frames": {"000003": [1.5, -2, 0.25]}}')
    assert read(cfg)[0].frames[0].ego_pose == (1.5, -2.0, 0.25)


def test_jrdb_focal_length_comes_from_scene_info_and_is_optional(tmp_path):
    # a calibrated camera's focal length (the demo writes it for its pinhole cameras), on every frame of the scene
    cfg, _ = jrdb_file(tmp_path, one_person([10, 10, 20, 50]))
    cfg.scene_info_dir = "scene_info"
    info = tmp_path / "scene_info" / "s.json"
    info.parent.mkdir()
    info.write_text('{"width": 640, "height": 480, "panoramic": false}')
    assert read(cfg)[0].frames[0].focal_px is None
    info.write_text('{"width": 640, "height": 480, "panoramic": false, "focal_px": 554.3}')
    assert read(cfg)[0].frames[0].focal_px == 554.3


@pytest.mark.parametrize("focal", ['"500"', "0", "-3", "NaN", "true", "1" + "0" * 400])
def test_jrdb_bad_focal_length_names_the_scene_info_file(tmp_path, focal):
    cfg, _ = jrdb_file(tmp_path, one_person([10, 10, 20, 50]))
    cfg.scene_info_dir = "scene_info"
    info = tmp_path / "scene_info" / "s.json"
    info.parent.mkdir()
    info.write_text('{"width": 640, "height": 480, "panoramic": false, "focal_px": %s}' % focal)
    with raises_naming(str(info), "focal_px"):
        read(cfg)


def test_jrdb_bad_box_skip_is_counted(tmp_path, caplog):
    text = json.dumps({"labels": {"000003.jpg": [
        {"label_id": "pedestrian:1", "box": [10, 10, 0, 50],
         "H-interaction": [{"pair": "pedestrian:2", "inter_labels": {"walking together": 1}}]},
        {"label_id": "pedestrian:2", "box": [40, 10, 20, 50]},
        {"label_id": "pedestrian:3", "box": [90, 10, 20, -1]},
    ]}})
    cfg, path = jrdb_file(tmp_path, text)
    cfg.invalid = "skip"
    with caplog.at_level(logging.WARNING, logger="pairint.data.readers.jrdb"):
        (scene,) = read(cfg)
    assert [p.track_id for p in scene.frames[0].persons] == [2]
    assert scene.frames[0].interactions == {}  # its pair went with the dropped person
    assert any(f"{path}: skipped 2 persons with a bad box" in r.getMessage() for r in caplog.records)


def test_jrdb_unknown_label_id_form(tmp_path):
    cfg, path = jrdb_file(tmp_path, one_person([1, 1, 5, 5], label_id="pedestrian:abc"))
    with raises_naming(str(path), "frame 000003.jpg", "'pedestrian:abc'", "not 'pedestrian:<integer>'"):
        read(cfg)


def test_jrdb_bad_inter_labels(tmp_path):
    text = one_person([1, 1, 5, 5], **{"H-interaction": [{"pair": "pedestrian:2", "inter_labels": 3}]})
    cfg, path = jrdb_file(tmp_path, text)
    with raises_naming(str(path), "pedestrian:1 pair pedestrian:2", "inter_labels"):
        read(cfg)


def test_jrdb_frame_key_not_a_number(tmp_path):
    cfg, path = jrdb_file(tmp_path, json.dumps({"labels": {"left.jpg": []}}))
    with raises_naming(str(path), "'left.jpg'", "not a frame number"):
        read(cfg)


def test_jrdb_person_listed_twice(tmp_path):
    text = json.dumps({"labels": {"000000.jpg": [
        {"label_id": "pedestrian:4", "box": [1, 1, 5, 5]}, {"label_id": "pedestrian:4", "box": [9, 1, 5, 5]}]}})
    cfg, path = jrdb_file(tmp_path, text)
    with raises_naming(str(path), "frame 000000.jpg pedestrian:4", "twice"):
        read(cfg)


def test_jrdb_missing_scene_file(tmp_path):
    cfg, path = jrdb_file(tmp_path, json.dumps({"labels": {}}))
    with raises_naming("scene nowhere", str(tmp_path / LABELS / "nowhere.json")):
        read(cfg, ["nowhere"])


def test_missing_root_names_the_setting(tmp_path):
    with raises_naming("data.root=", str(tmp_path / "absent")):
        load_scenes(data_cfg("jrdb", tmp_path / "absent"), "all")


# ------------------------------------------------------------------------------------------------ CAD


def cad_file(tmp_path: Path, rows: str):
    path = tmp_path / "social_CAD" / "7_annotations.txt"
    path.parent.mkdir(parents=True)
    path.write_text(rows)
    return data_cfg("cad", tmp_path), path


GOOD_CAD_ROW = "1 100 100 150 250 1 4 1 1\n"


@pytest.mark.parametrize(
    "row, reason",
    [
        ("1 100 100 150 250 1 4 2\n", "expected 9 columns"),
        ("1 100 100 100 250 1 4 2 1\n", "zero or negative size"),
        ("1 100 100 90 250 1 4 2 1\n", "zero or negative size"),
        ("1 nan 100 150 250 1 4 2 1\n", "non-finite"),
        ("1 100 100 150 250 1 9 2 1\n", "social_activity_id 9 is not in data.activity_types"),
        ("1 100 100 150 250 1 4 two 1\n", "track_id 'two' is not a number"),
        ("1 100 100 150 250 1 4 2.5 1\n", "track_id '2.5' is not an integer"),
    ],
)
def test_cad_bad_rows_name_file_and_line(tmp_path, row, reason):
    cfg, path = cad_file(tmp_path, GOOD_CAD_ROW + row)
    with raises_naming(f"{path}:2", reason):
        read(cfg)


def test_cad_track_twice_in_a_frame(tmp_path):
    cfg, path = cad_file(tmp_path, GOOD_CAD_ROW + GOOD_CAD_ROW)
    with raises_naming(f"{path}:", "track 1 appears twice in frame 1"):
        read(cfg)


def test_cad_bad_box_skip_is_counted(tmp_path, caplog):
    cfg, path = cad_file(tmp_path, GOOD_CAD_ROW + "1 100 100 100 250 1 4 2 1\n1 200 100 250 250 1 4 3 1\n")
    cfg.invalid = "skip"
    with caplog.at_level(logging.WARNING, logger="pairint.data.readers.social_cad"):
        (scene,) = read(cfg)
    assert scene.frames[0].interactions == {(1, 3): 0}
    assert any(f"{path}: skipped 1 persons with a bad box" in r.getMessage() and f"{path}:2" in r.getMessage()
               for r in caplog.records)


def test_cad_split_with_a_missing_sequence(tmp_path):
    cfg, _ = cad_file(tmp_path, GOOD_CAD_ROW)
    with raises_naming("no annotation file for sequence 30", "30_annotations.txt"):
        load_scenes(cfg, "train")


def test_cad_unknown_type_name_in_conf(tmp_path):
    cfg, _ = cad_file(tmp_path, GOOD_CAD_ROW)
    cfg.activity_types[4] = "dancing"
    with raises_naming("data.activity_types[4]", "'dancing'"):
        read(cfg)


# ----------------------------------------------------------------------------------------------- CVML

FRAME = '<frame number="{n}"><objectlist>{objects}</objectlist><grouplist>{groups}</grouplist></frame>'
OBJ = '<object id="{i}"><box xc="{xc}" yc="50" w="{w}" h="40"/></object>'


def cvml_file(tmp_path: Path, body: str, name="clip", **overrides):
    path = tmp_path / f"{name}.xml"
    path.write_text(f'<?xml version="1.0" encoding="UTF-8"?><dataset>{body}</dataset>')
    return data_cfg("caviar", tmp_path, **overrides), path


def group(gid, members, situation):
    return (f'<group id="{gid}"><members>{members}</members><hypothesislist><hypothesis evaluation="1.0">'
            f"<situation>{situation}</situation></hypothesis></hypothesislist></group>")


def two_people(situation="moving", w1="20", xc1="30"):
    objects = OBJ.format(i=1, xc=xc1, w=w1) + OBJ.format(i=2, xc=80, w=20)
    return FRAME.format(n=5, objects=objects, groups=group(3, "1,2", situation))


def test_cvml_malformed_xml(tmp_path):
    path = tmp_path / "clip.xml"
    path.write_text('<dataset><frame number="0"><objectlist></frame></dataset>')
    with raises_naming(str(path), "malformed XML", "line 1"):
        read(data_cfg("caviar", tmp_path))


def test_cvml_billion_laughs_is_refused(tmp_path):
    entities = ['<!ENTITY lol0 "lol">'] + [f'<!ENTITY lol{i} "{("&lol%d;" % (i - 1)) * 10}">' for i in range(1, 10)]
    path = tmp_path / "clip.xml"
    path.write_text(
        '<?xml version="1.0"?><!DOCTYPE dataset [' + "".join(entities) + ']><dataset name="&lol9;">'
        '<frame number="0"><objectlist/></frame></dataset>'
    )
    with raises_naming(str(path), "entities", "entity-expansion"):
        read(data_cfg("caviar", tmp_path))


@pytest.mark.parametrize(
    "w1, xc1, reason",
    [("0", "30", "zero or negative size"), ("-4", "30", "zero or negative size"), ("20", "nan", "non-finite"),
     ("20", "", "needs numeric xc, yc, w, h")],
)
def test_cvml_bad_box(tmp_path, w1, xc1, reason):
    cfg, path = cvml_file(tmp_path, two_people(w1=w1, xc1=xc1))
    with raises_naming(str(path), "frame 5 object 1", reason):
        read(cfg)


def test_cvml_unknown_situation_is_an_error(tmp_path):
    cfg, path = cvml_file(tmp_path, two_people("dancing"))
    with raises_naming(str(path), "frame 5 group 3", "situation 'dancing' is not in data.situation_types"):
        read(cfg)


def test_cvml_unknown_situation_skip_keeps_the_pair_untyped(tmp_path, caplog):
    cfg, path = cvml_file(tmp_path, two_people("dancing"), skip_unknown_situations=True)
    with caplog.at_level(logging.WARNING, logger="pairint.data.readers.cvml"):
        (scene,) = read(cfg)
    assert scene.frames[0].interactions == {(1, 2): NO_TYPE}
    assert any(f"{path}: skipped 1 group situations not in data.situation_types" in r.getMessage()
               and "'dancing'" in r.getMessage() for r in caplog.records)


def test_cvml_bad_ids_and_members(tmp_path):
    bad_id = '<object id="x"><box xc="1" yc="1" w="2" h="2"/></object>'
    cfg, path = cvml_file(tmp_path, FRAME.format(n=2, objects=bad_id, groups=""))
    with raises_naming(str(path), "frame 2", "id='x' is not an integer"):
        read(cfg)
    one = OBJ.format(i=1, xc=5, w=2)
    cfg, path = cvml_file(tmp_path, FRAME.format(n=2, objects=one, groups=group(0, "1;2", "moving")))
    with raises_naming(str(path), "frame 2 group 0", "<members>"):
        read(cfg)
    cfg, path = cvml_file(tmp_path, FRAME.format(n="two", objects="", groups=""))
    with raises_naming(str(path), "number='two' is not an integer"):
        read(cfg)


def test_cvml_duplicate_frame(tmp_path):
    frame = FRAME.format(n=4, objects=OBJ.format(i=1, xc=5, w=2), groups="")
    cfg, path = cvml_file(tmp_path, frame + frame)
    with raises_naming(str(path), "frame 4 appears twice"):
        read(cfg)


def test_cvml_configured_video_missing(tmp_path):
    cfg, path = cvml_file(tmp_path, two_people(), video="{scene}.avi")
    with raises_naming("scene clip", str(tmp_path / "clip.avi"), "does not exist"):
        read(cfg)


# ------------------------------------------------------------------------------------------------ MOT


def mot_file(tmp_path: Path, rows: str):
    path = tmp_path / "run.txt"
    path.write_text(rows)
    return data_cfg("mot", tmp_path, image_width=100, image_height=80, fps=10.0), path


GOOD_MOT_ROW = "1,1,10,20,30,60,0.9,-1,-1,-1\n"


@pytest.mark.parametrize(
    "row, reason",
    [
        ("1,2,10,20,30\n", "at least 6 comma-separated columns"),
        ("1,2,10,20,0,60,0.9\n", "zero or negative size"),
        ("1,2,nan,20,30,60,0.9\n", "non-finite"),
        ("1,2,10,20,30,abc,0.9\n", "box x,y,w,h must be numbers"),
        ("0,2,10,20,30,60,0.9\n", "numbered from 1"),
        ("1,1,10,20,30,60,0.9\n", "id 1 appears twice in frame 1"),
        ("1,two,10,20,30,60,0.9\n", "id 'two' is not a number"),
    ],
)
def test_mot_bad_rows_name_file_and_line(tmp_path, row, reason):
    cfg, path = mot_file(tmp_path, GOOD_MOT_ROW + row)
    with raises_naming(f"{path}:2", reason):
        read(cfg)


def test_mot_untracked_detections_hint(tmp_path):
    # one -1 a frame is no track either: read as one, it would be a person jumping between detections
    cfg, path = mot_file(tmp_path, "1,-1,10,20,30,60,0.9\n2,-1,200,20,30,60,0.8\n")
    with raises_naming(f"{path}:1", "id -1 is negative", "run a tracker first"):
        read(cfg)


def test_mot_untracked_detections_are_read_as_separate_persons_when_asked(tmp_path):
    cfg, path = mot_file(tmp_path, "1,-1,10,20,30,60,0.9\n1,-1,50,20,30,60,0.8\n2,-1,12,20,30,60,0.9\n")
    cfg.untracked_ids = "detections"
    frames = read(cfg)[0].frames
    # one-frame tracks numbered through the file: no id links two detections
    assert [sorted(f.track_ids().tolist()) for f in frames] == [[-2, -1], [-3]]
    np.testing.assert_allclose(frames[0].boxes()[frames[0].track_ids() == -2][0], [50, 20, 30, 60])
    cfg.untracked_ids = "drop"
    with raises_naming("mot", "untracked_ids='drop'"):
        read(cfg)


# ---------------------------------------------------------------------------------------------- video


def image_scene(path: Path) -> tuple[Scene, Frame]:
    frame = Frame(index=0, time=0.0, width=10, height=10, image_path=path)
    return Scene(name="s", frames=[frame], fps=10.0), frame


def test_missing_frame_image_names_the_file(tmp_path):
    scene, frame = image_scene(tmp_path / "000000.jpg")
    with raises_naming(str(tmp_path / "000000.jpg"), "does not exist"):
        frame_image(scene, frame)


def test_unreadable_frame_image_names_the_file(tmp_path):
    (tmp_path / "000000.jpg").write_bytes(b"not a jpeg at all")
    scene, frame = image_scene(tmp_path / "000000.jpg")
    with raises_naming(str(tmp_path / "000000.jpg"), "not a readable image"):
        frame_image(scene, frame)


def test_video_frame_past_the_end(tmp_path):
    video = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 24))
    for _ in range(3):
        writer.write(np.zeros((24, 32, 3), np.uint8))
    writer.release()
    frame = Frame(index=9, time=0.9, width=32, height=24, video_frame=9)
    scene = Scene(name="v", frames=[frame], fps=10.0, video_path=video)
    with FrameReader(scene) as reader, raises_naming(str(video), "cannot read video frame 9", "3 frames"):
        reader.image(frame)


def test_frame_without_any_image_source():
    frame = Frame(index=3, time=0.3, width=10, height=10)
    with raises_naming("scene s frame 3", "no image file and no video"):
        frame_image(Scene(name="s", frames=[frame], fps=10.0), frame)


def test_bad_fps_in_conf(tmp_path):
    shutil.copytree(FIXTURES / "cvml" / "groups", tmp_path / "c")
    with raises_naming("meet.xml", "data.fps must be a positive number"):
        read(data_cfg("caviar", tmp_path / "c", fps=0), ["meet"])


def test_skip_bad_boxes_is_the_older_spelling_of_invalid_skip(tmp_path):
    cfg, path = cad_file(tmp_path, GOOD_CAD_ROW + "1 100 100 100 250 1 4 2 1\n")
    with raises_naming(f"{path}:2", "zero or negative size"):
        read(cfg)
    cfg.skip_bad_boxes = True
    (scene,) = read(cfg)
    assert [p.track_id for p in scene.frames[0].persons] == [1]


def test_mot_error_quotes_only_an_excerpt_of_a_long_row(tmp_path):
    cfg, path = mot_file(tmp_path, GOOD_MOT_ROW + "1," + "x" * 5000 + "\n")
    with pytest.raises(DataError) as info:
        read(cfg)
    assert f"{path}:2" in str(info.value) and len(str(info.value)) < len(str(path)) + 200
