"""The ETH/UCY reader on a hand-written fixture (counts checked by hand) and on ../shared/data/eth_ucy."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pairint.data.readers import get_reader, load_scenes
from pairint.data.schema import NO_TYPE, DataError

REPO = Path(__file__).resolve().parents[1]
FIXTURE = REPO / "tests" / "fixtures" / "eth_ucy"
SHARED = (REPO / ".." / "shared" / "data" / "eth_ucy").resolve()
# The data README's sizes: persons / groups per scene
README_COUNTS = {"seq_eth": (360, 61), "seq_hotel": (390, 41), "students03": (428, 104), "zara01": (148, 45),
                 "zara02": (204, 58)}


def cfg(root: Path, **overrides):
    c = OmegaConf.create({"data": OmegaConf.load(REPO / "pairint" / "conf" / "data" / "eth_ucy.yaml")}).data
    c.root = str(root)
    for k, v in overrides.items():
        OmegaConf.update(c, k, v, merge=False)
    return c


def read(root: Path, names=None, **overrides):
    c = cfg(root, **overrides)
    return {s.name: s for s in get_reader("eth_ucy").read_scenes(Path(c.root), names, c)}


def test_fixture_frames_persons_and_ground():
    scenes = read(FIXTURE)
    assert set(scenes) == {"plaza", "square"}
    plaza = scenes["plaza"]
    assert [f.index for f in plaza.frames] == [10, 20, 50]
    assert [f.time for f in plaza.frames] == pytest.approx([0.4, 0.8, 2.0])  # frame numbers at 25 per second
    assert plaza.fps == 2.5
    f20 = plaza.frames[1]
    assert [p.track_id for p in f20.persons] == [1, 2, 3, 4]
    assert f20.persons[2].ground == (7.52, 5.0) and f20.persons[2].ground_velocity == (-1.2, 0.0)
    assert all(p.box is None for p in f20.persons)
    assert f20.ground_positions().shape == (4, 2)
    with pytest.raises(DataError, match="without a box"):
        f20.boxes()


def test_frame_step_keeps_every_nth_annotated_frame():
    plaza = read(FIXTURE, frame_step=2)["plaza"]
    assert [f.index for f in plaza.frames] == [10, 50]
    assert [f.time for f in plaza.frames] == pytest.approx([0.4, 2.0])
    with pytest.raises(DataError, match="frame_step must be a positive integer"):
        read(FIXTURE, frame_step=0)


def test_fixture_groups_are_positive_pairs_where_both_are_present(caplog):
    plaza = read(FIXTURE)["plaza"]
    f10, f20, f50 = plaza.frames
    assert f10.interactions == {(1, 2): NO_TYPE}
    assert f20.interactions == {(1, 2): NO_TYPE, (3, 4): NO_TYPE}
    assert f50.interactions == {(3, 4): NO_TYPE}  # person 5's one-member group gives no pair
    assert f20.groups[1] == f20.groups[2] != f20.groups[3] == f20.groups[4]
    assert 5 not in f50.groups
    assert f20.pair_type(2, 3) is None  # co-present, not in one group: a negative


def test_a_person_in_two_groups_links_them_into_one_frame_group():
    (f,) = read(FIXTURE, ["square"])["square"].frames
    assert set(f.interactions) == {(7, 8), (8, 9)}  # (7, 9) was never listed together
    assert len({f.groups[7], f.groups[8], f.groups[9]}) == 1


def test_frame_numbers_per_second_and_group_type_from_conf():
    (f,) = read(FIXTURE, ["square"], **{"frame_numbers_per_second": {"square": 15.0, "default": 25.0},
                                        "group_type": "walking"})["square"].frames
    assert f.time == pytest.approx(6 / 15)
    assert set(f.interactions.values()) == {0}


@pytest.mark.parametrize(
    "obsmat, message",
    [
        ("10 1 1.0 0.0 2.0 0.0 0.0\n", r"obsmat.txt:1: expected 8 columns"),
        ("10 1 1.0 0.0 2.0 0.0 0.0 0.0\n10 1 1.0 0.0 2.0 0.0 0.0 x\n", r"obsmat.txt:2: positions and velocities"),
        ("10 1 1.0 0.0 2.0 0.0 0.0 0.0\n10 1 3.0 0.0 2.0 0.0 0.0 0.0\n", r"obsmat.txt:2: pedestrian 1 appears twice"),
        ("10.5 1 1.0 0.0 2.0 0.0 0.0 0.0\n", r"obsmat.txt:1: frame number '10.5' is not an integer"),
        ("10 1 nan 0.0 2.0 0.0 0.0 0.0\n", r"obsmat.txt:1: non-finite"),
    ],
)
def test_bad_obsmat_names_file_and_line(tmp_path, obsmat, message):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "obsmat.txt").write_text(obsmat)
    (tmp_path / "s" / "groups.txt").write_text("")
    with pytest.raises(DataError, match=message):
        read(tmp_path, ["s"])


def test_under_skip_bad_obsmat_rows_are_counted_and_left_out(tmp_path, caplog):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "obsmat.txt").write_text("10 1 1.0 0.0 2.0 0.0 0.0 0.0\n10 1 3.0 0.0 2.0 0.0 0.0 0.0\n"
                                               "10 2 nan 0.0 2.0 0.0 0.0 0.0\n10 3 4.0 0.0 2.0 0.0 0.0 0.0\n")
    (tmp_path / "s" / "groups.txt").write_text("")
    (f,) = read(tmp_path, ["s"], invalid="skip")["s"].frames
    assert f.track_ids().tolist() == [1, 3] and f.persons[0].ground == (1.0, 2.0)  # the first row of 1 kept
    assert "obsmat.txt:2" in caplog.text and "obsmat.txt:3" in caplog.text


def test_a_file_that_is_not_text_and_a_bad_position_name_the_file(tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "obsmat.txt").write_bytes(b"10 1 1.0 0.0 2.0 0.0 0.0 0.0\n# caf\xe9\n")
    (tmp_path / "s" / "groups.txt").write_text("")
    with pytest.raises(DataError, match=r"obsmat.txt:2: not UTF-8 text"):
        read(tmp_path, ["s"])
    # what the scene validation refuses (a position 20 km away) names the file it came from
    (tmp_path / "s" / "obsmat.txt").write_text("10 1 20000.0 0.0 2.0 0.0 0.0 0.0\n10 2 1.0 0.0 2.0 0.0 0.0 0.0\n")
    with pytest.raises(DataError, match=r"s/obsmat.txt: frame 10 .*not finite and sane"):
        read(tmp_path, ["s"])


def test_bad_groups_line_and_missing_files(tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "obsmat.txt").write_text("10 1 1.0 0.0 2.0 0.0 0.0 0.0\n")
    with pytest.raises(DataError, match="groups.txt does not exist"):
        read(tmp_path, ["s"])
    (tmp_path / "s" / "groups.txt").write_text("1 2\n1 two\n")
    with pytest.raises(DataError, match=r"groups.txt:2: pedestrian id 'two' is not a number"):
        read(tmp_path, ["s"])
    with pytest.raises(DataError, match="scene folder .*nowhere does not exist"):
        read(tmp_path, ["nowhere"])


def test_unknown_group_member_is_a_counted_logged_skip(tmp_path, caplog):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "obsmat.txt").write_text("10 1 1.0 0.0 2.0 0.0 0.0 0.0\n10 2 1.5 0.0 2.0 0.0 0.0 0.0\n")
    (tmp_path / "s" / "groups.txt").write_text("1 2 99\n")
    (f,) = read(tmp_path, ["s"])["s"].frames
    assert f.interactions == {(1, 2): NO_TYPE}
    assert "group members never seen in obsmat.txt" in caplog.text


@pytest.mark.shared_data
def test_shared_eth_ucy_counts_match_the_readme():
    if not SHARED.is_dir():
        pytest.skip(f"real ETH/UCY data not present at {SHARED}")
    scenes = {s.name: s for s in load_scenes(cfg(SHARED), "all")}
    assert set(scenes) == set(README_COUNTS)
    for name, (n_persons, n_groups) in README_COUNTS.items():
        ids = {p.track_id for f in scenes[name].frames for p in f.persons}
        assert len(ids) == n_persons, name
        lines = [ln for ln in (SHARED / name / "groups.txt").read_text().splitlines() if ln.split()]
        assert len(lines) == n_groups, name
        assert any(f.interactions for f in scenes[name].frames)
    # annotation every 0.4 s: the commonest step between frame times
    times = [f.time for f in scenes["seq_eth"].frames]
    steps = sorted(round(b - a, 3) for a, b in zip(times, times[1:]))
    assert steps[len(steps) // 2] == pytest.approx(0.4)


def test_time_blocks_cut_each_scene_into_contiguous_blocks_of_frames_with_pairs():
    # plaza's three frames all hold >= 2 persons: two blocks of 1 and 2 frames (the last takes the rest)
    scenes = read(FIXTURE, ["plaza/block0", "plaza/block1", "plaza"], time_blocks=2)
    assert [f.index for f in scenes["plaza/block0"].frames] == [10]
    assert [f.index for f in scenes["plaza/block1"].frames] == [20, 50]
    assert [f.index for f in scenes["plaza"].frames] == [10, 20, 50]  # a plain name still reads the whole scene
    assert scenes["plaza/block1"].frames[0].interactions == {(1, 2): NO_TYPE, (3, 4): NO_TYPE}
    c = cfg(FIXTURE, time_blocks=2)
    assert get_reader("eth_ucy").scene_names(FIXTURE, c) == ["plaza/block0", "plaza/block1", "square/block0",
                                                             "square/block1"]
    assert get_reader("eth_ucy").scene_names(FIXTURE, cfg(FIXTURE)) == ["plaza", "square"]


def test_time_blocks_refuse_bad_blocks():
    with pytest.raises(DataError, match="no such time block"):
        read(FIXTURE, ["plaza/block2"], time_blocks=2)
    with pytest.raises(DataError, match="data.time_blocks is 1"):
        read(FIXTURE, ["plaza/block0"])
    with pytest.raises(DataError, match="fewer than data.time_blocks=4"):
        read(FIXTURE, ["plaza/block0"], time_blocks=4)
    with pytest.raises(DataError, match="whole number"):
        read(FIXTURE, ["plaza/block0"], time_blocks=0)


@pytest.mark.parametrize("feature_set", ["scale_free", "geometry", "scale_free+ground"])
def test_a_box_feature_set_on_positions_only_names_the_scene_and_the_set_that_fits(feature_set):
    # a transfer matrix scores every target: one without boxes must say so (its cell is left out), not crash
    from pairint.config import load_config
    from pairint.features.tables import build_stage1_table

    scenes = list(read(FIXTURE).values())
    c = load_config("stage1", [f"features.set={feature_set}"])
    with pytest.raises(DataError, match=rf"scene plaza frame 10: stage 1 features.set={re.escape(feature_set)} "
                                        r"reads person boxes.*use features.set=ground"):
        build_stage1_table(scenes, c.features, c.motion_features)
    c.features.set = "ground"
    table = build_stage1_table(scenes, c.features, c.motion_features)
    assert len(table) > 0 and "ground_distance_m" in table.feature_names
