"""Hostile inputs, built here (a corpus of regression cases): each must be a DataError naming the file and
saying why, or (for the skip policy) a counted skip; never a traceback, a hang or an empty success."""

from __future__ import annotations

import json
import logging
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from pairint.data.readers import get_reader
from pairint.data.schema import DataError, Frame, Person, Scene, check_frame, excerpt, validate_scene
from pairint.features.cache import cached_pair_table
from pairint.io import atomic_write_text, remove_stale_temp_files, safe_name
from tests.fuzz.harness import LAYOUT, data_cfg, read_outcome, write_input

pytestmark = pytest.mark.timeout(60)

GOOD_MOT = b"1,1,10,20,30,60,0.9\n"
GOOD_CAD = b"1 100 100 150 250 1 4 1 1\n"


def cvml(body: str, root: str = "dataset", prolog: str = '<?xml version="1.0"?>') -> bytes:
    return f"{prolog}<{root}>{body}</{root}>".encode()


def cvml_obj(oid=1, xc="50", w="20", h="40") -> str:
    return f'<frame number="0"><objectlist><object id="{oid}"><box xc="{xc}" yc="50" w="{w}" h="{h}"/></object>' \
           "</objectlist></frame>"


def jrdb(box, key="000001.jpg", label="pedestrian:1") -> bytes:
    return json.dumps({"labels": {key: [{"label_id": label, "box": box}]}}).encode()


BILLION_LAUGHS = ('<?xml version="1.0"?><!DOCTYPE dataset [<!ENTITY a "aaaaaaaaaa">'
                  + "".join(f'<!ENTITY {c} "{("&" + p + ";") * 10}">' for p, c in zip("abcdefgh", "bcdefghi"))
                  + ']><dataset name="&i;"><frame number="0"/></dataset>').encode()
XXE = b'<?xml version="1.0"?><!DOCTYPE dataset [<!ENTITY x SYSTEM "file:///etc/passwd">]><dataset>&x;</dataset>'

# id -> (reader, file content, what the message must say)
CASES = {
    "jrdb-deep-json": ("jrdb", b'{"labels": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", "nested too deeply"),
    "jrdb-deep-json-cut": ("jrdb", b'{"labels": ' + b"[" * 200_000, "not valid JSON"),
    "jrdb-bool-box": ("jrdb", jrdb([True, True, True, True]), "box must be 4 numbers"),
    "jrdb-string-box": ("jrdb", jrdb(["1", "2", "3", "4"]), "box must be 4 numbers"),
    "jrdb-1e30-box": ("jrdb", jrdb([10, 10, 1e30, 50]), "not inside the 3760x480 frame"),
    "jrdb-far-box": ("jrdb", jrdb([40_000, 10, 20, 50]), "not inside"),
    "jrdb-empty-file": ("jrdb", b"", "expected a JSON object"),
    "jrdb-empty-labels": ("jrdb", b'{"labels": {}}', "no frames"),
    "jrdb-no-persons": ("jrdb", json.dumps({"labels": {"000001.jpg": []}}).encode(), "no person boxes"),
    "jrdb-not-utf8": ("jrdb", b'{"labels": {"\xff\xfe": []}}', "not UTF-8"),
    "jrdb-html": ("jrdb", b"<!DOCTYPE html><html><body>404</body></html>", "expected a JSON object"),
    "jrdb-traversal-key": ("jrdb", jrdb([1, 1, 5, 5], key="../../../etc/000001.jpg"), "must be a file name"),
    "jrdb-huge-int": ("jrdb", b'{"labels": {"000001.jpg": [{"label_id": "pedestrian:1", "box": [' + b"9" * 5000
                      + b', 1, 2, 3]}]}}', "not valid JSON"),
    "jrdb-huge-label": ("jrdb", jrdb([1, 1, 5, 5], label="pedestrian:" + "7" * 100_000), "is not 'pedestrian:"),
    "cvml-billion-laughs": ("cvml", BILLION_LAUGHS, "entity-expansion"),
    "cvml-xxe": ("cvml", XXE, "entities or external references"),
    "cvml-html": ("cvml", b"<!DOCTYPE html><html><head><title>x</title></head><body></body></html>",
                  "root element is <html>"),
    "cvml-wrong-root": ("cvml", cvml(cvml_obj(), root="dataset2"), "root element is <dataset2>"),
    "cvml-text": ("cvml", b"lorem ipsum " * 1000, "not a CVML (XML) file"),
    "cvml-empty-file": ("cvml", b"", "not a CVML (XML) file"),
    "cvml-empty-dataset": ("cvml", cvml(""), "no frames"),
    "cvml-1e30-box": ("cvml", cvml(cvml_obj(w="1e30")), "not inside"),
    "cvml-far-box": ("cvml", cvml(cvml_obj(xc="-90000")), "not inside"),
    "cvml-deep": ("cvml", cvml("<a>" * 100 + "</a>" * 100), "nest deeper than"),
    "cvml-huge-attribute": ("cvml", b'<dataset name="' + b"x" * 3_000_000 + b'"></dataset>', "without an XML element"),
    "cvml-huge-id": ("cvml", cvml(cvml_obj(oid="9" * 30)), "is not an integer"),
    "cvml-not-utf8": ("cvml", b'<?xml version="1.0" encoding="UTF-8"?><dataset name="\xff"></dataset>', "malformed XML"),
    "mot-empty-file": ("mot", b"", "no frames"),
    "mot-comments-only": ("mot", b"# nothing\n" * 5, "no frames"),
    "mot-not-utf8": ("mot", GOOD_MOT + b"2,1,\xff\xfe,20,30,60\n", "not UTF-8"),
    "mot-one-huge-line": ("mot", b"1," * 2_000_000, "line longer than 64 KiB"),
    "mot-1e30-box": ("mot", b"1,1,10,20,1e30,60\n", "not inside the 640x480 frame"),
    "mot-far-box": ("mot", b"1,1,-5000,20,30,60\n", "not inside"),
    "mot-huge-id": ("mot", b"1,1e30,10,20,30,60\n", "too large"),
    "mot-junk-lines": ("mot", b"#\n" * 5000, "no data row in the first 1000 lines"),
    "cad-empty-file": ("social_cad", b"", "no frames"),
    "cad-text-junk": ("social_cad", b"lorem ipsum dolor\n" * 5000, "expected 9 columns"),
    "cad-header-junk": ("social_cad", b"a b c d e f g h i\n" * 5000, "no data row in the first 1000 lines"),
    "cad-not-utf8": ("social_cad", b"\x80\x81\x82 junk\n", "not UTF-8"),
    "cad-1e30-box": ("social_cad", b"1 100 100 1e30 250 1 4 1 1\n", "not inside the 720x480 frame"),
    "cad-one-huge-line": ("social_cad", b"1 " * 1_000_000, "line longer than 64 KiB"),
    "eth-empty-file": ("eth_ucy", b"", "holds no observations"),
    "eth-long-row": ("eth_ucy", b"10 1 " + b"2.5 " * 10_000 + b"\n", "expected 8 columns"),
    "eth-long-bad-numbers": ("eth_ucy", b"10 1 1 0 x 0 0 " + b"y" * 40_000 + b"\n", "must be numbers"),
    "eth-nan-row": ("eth_ucy", b"10 1 nan 0 2 0 0 " + b"0" * 40_000 + b"\n", "non-finite"),
    "eth-not-utf8": ("eth_ucy", b"10 1 1 0 2 \xff 0 0\n", "not UTF-8"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_file_is_a_clear_error(case, tmp_path):
    reader, content, reason = CASES[case]
    path = write_input(reader, tmp_path, content)
    cfg = data_cfg(reader, tmp_path)
    t0 = time.perf_counter()
    with pytest.raises(DataError) as info:
        get_reader(reader).read_scenes(tmp_path, [LAYOUT[reader][2]], cfg)
    assert time.perf_counter() - t0 < 5.0
    message = str(info.value)
    assert str(path) in message and reason in message, message[:400]
    assert len(message) < 600, f"message of {len(message)} chars: {message[:200]}"


@pytest.mark.parametrize("reader, name", [("cvml", "../outside"), ("cvml", "/etc/passwd"), ("mot", "../outside"),
                                          ("jrdb", "../../../outside"), ("jrdb", "/tmp/x")])
def test_scene_names_cannot_leave_the_data_root(reader, name, tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    (tmp_path / "outside.xml").write_bytes(cvml(cvml_obj()))
    (tmp_path / "outside.txt").write_bytes(GOOD_MOT)
    (tmp_path / "outside.json").write_bytes(jrdb([1, 1, 5, 5]))
    with pytest.raises(DataError, match="outside data.root"):
        get_reader(reader).read_scenes(root, [name], data_cfg(reader, root))


def test_skip_policy_counts_far_boxes_and_repeated_ids(tmp_path, caplog):
    path = write_input("mot", tmp_path, GOOD_MOT + b"1,2,1e30,20,30,60\n1,1,50,20,30,60\n2,3,10,20,30,60\n")
    with caplog.at_level(logging.WARNING):
        (scene,) = get_reader("mot").read_scenes(tmp_path, ["run"], data_cfg("mot", tmp_path, invalid="skip"))
    assert [f.track_ids().tolist() for f in scene.frames] == [[1], [3]]
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert f"{path}: skipped 1 persons with a box far outside the frame" in text
    assert f"{path}: skipped 1 persons whose track id repeats in the frame" in text
    assert "left out 1 invalid records in 1 scenes" in text  # the summary (the validator's skips)


def test_skip_policy_still_refuses_an_all_invalid_file(tmp_path):
    path = write_input("mot", tmp_path, b"1,2,1e30,20,30,60\n")
    with pytest.raises(DataError, match=re.escape(str(path)) + ".*no person boxes"):
        get_reader("mot").read_scenes(tmp_path, ["run"], data_cfg("mot", tmp_path, invalid="skip"))


def test_unknown_invalid_policy(tmp_path):
    write_input("mot", tmp_path, GOOD_MOT)
    with pytest.raises(DataError, match="data.invalid='maybe'"):
        get_reader("mot").read_scenes(tmp_path, ["run"], data_cfg("mot", tmp_path, invalid="maybe"))


def test_reader_output_passes_on_a_good_file(tmp_path):
    path = write_input("social_cad", tmp_path, GOOD_CAD + b"1 200 100 250 250 1 4 2 1\n")
    assert read_outcome("social_cad", tmp_path, path) == "ok"


# ----------------------------------------------------------------------------------- check_frame itself


def test_check_frame_rules():
    boxes = np.array([[10, 10, 20, 40], [10, 10, 20, 40], [1e30, 0, 5, 5], [5, 5, 0, 5], [np.nan, 1, 2, 3]])
    ids = np.array([1, 1, 2, 3, 4])
    with pytest.raises(DataError, match="f box 1 \\(id 1\\): track id 1 appears twice"):
        check_frame(boxes[:2], ids[:2], 0.0, 100, 100, "f")

    class Count:
        def __init__(self):
            self.reasons = []

        def add(self, reason, record):
            self.reasons.append(reason)

    skips = Count()
    keep = check_frame(boxes, ids, 0.0, 100, 100, "f", invalid="skip", skips=skips)
    assert keep.tolist() == [True, False, False, False, False]
    assert sorted(set(skips.reasons)) == ["persons whose track id repeats in the frame",
                                          "persons with a bad box", "persons with a box far outside the frame"]
    # a box partly outside the frame is fine; one more than a frame size beyond it is not
    assert check_frame([[-90, -90, 100, 100]], [1], 0.0, 100, 100, "f").tolist() == [True]
    with pytest.raises(DataError, match="not inside"):
        check_frame([[-101, 0, 10, 10]], [1], 0.0, 100, 100, "f")
    assert check_frame([[-101, 0, 10, 10]], [1], 0.0, 100, 100, "f", box_margin=2.0).tolist() == [True]
    with pytest.raises(DataError, match="time 0.5 s is not after the previous frame's 0.5 s"):
        check_frame([], [], 0.5, 100, 100, "f", prev_time=0.5)
    with pytest.raises(DataError, match="not finite"):
        check_frame([], [], float("nan"), 100, 100, "f")
    assert check_frame([], [], 0.1, 0, 100, "f", invalid="skip", skips=skips) is None


def test_validate_scene_drops_pairs_of_skipped_persons():
    frame = Frame(index=0, time=0.0, width=100, height=100,
                  persons=[Person(1, (10, 10, 10, 10)), Person(2, (500, 10, 10, 10)), Person(3, (30, 10, 10, 10))],
                  interactions={(1, 2): 0, (1, 3): 1}, groups={1: 0, 2: 0, 3: 0})

    class Count:
        def add(self, reason, record):
            pass

    scene = validate_scene(Scene("s", [frame], 10.0, source=Path("f.txt")), invalid="skip", skips=Count())
    assert [p.track_id for p in scene.frames[0].persons] == [1, 3]
    assert scene.frames[0].interactions == {(1, 3): 1} and scene.frames[0].groups == {1: 0, 3: 0}


def test_excerpt_is_short():
    assert len(excerpt("x" * 10**6)) == 80 and excerpt("ab") == "'ab'"
    assert len(excerpt([[1] * 1000] * 1000)) <= 80


# ------------------------------------------------------------------------------- cache paths and temps


def test_orphaned_temp_file_of_a_killed_write_is_removed(tmp_path):
    pid = os.fork()
    if pid == 0:  # a child that "dies" between writing its temp file and renaming it
        os._exit(0)
    os.waitpid(pid, 0)
    orphan = tmp_path / f".t.json.{pid}.abcd1234.tmp.json"
    orphan.write_text("half")
    live = tmp_path / f".t.json.{os.getppid()}.abcd1234.tmp.json"  # our parent runs: its write is in flight
    live.write_text("busy")
    atomic_write_text(tmp_path / "t.json", "{}")
    assert not orphan.exists() and live.exists()
    assert (tmp_path / "t.json").read_text() == "{}"
    assert remove_stale_temp_files(tmp_path) == []


def test_another_machines_temp_file_is_judged_by_its_age_not_by_a_pid_of_ours(tmp_path):
    # cache shards built by workers on other machines (or containers) into one shared folder: a pid means
    # nothing outside its own machine, so a live write there must not be taken for an orphan here
    from pairint.io import HOST, OLD_TEMP_AGE_S

    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)  # a pid that runs nothing here
    other = "0" * 8 if HOST != "0" * 8 else "1" * 8
    busy = tmp_path / f".t.json.{other}-{pid}.abcd1234.tmp.json"
    busy.write_text("another machine writes it now")
    ours = tmp_path / f".t.json.{HOST}-{pid}.abcd1234.tmp.json"
    ours.write_text("our killed write")
    atomic_write_text(tmp_path / "t.json", "{}")
    assert busy.exists() and not ours.exists()
    old = time.time() - OLD_TEMP_AGE_S - 60
    os.utime(busy, (old, old))  # an hour without its rename: that machine's writer died
    assert remove_stale_temp_files(tmp_path) == [busy]
    # this machine's own temporary files carry its name and the writer's pid, for the next write to judge
    from pairint.io import atomic_write

    names = []
    atomic_write(tmp_path / "t2.json", lambda p: names.append(p.name) or p.write_text("{}"))
    assert names[0].startswith(f".t2.json.{HOST}-{os.getpid()}.") and names[0].endswith(".tmp.json")


def test_cache_dir_refuses_names_that_leave_it(tmp_path):
    cfg = data_cfg("mot", tmp_path)
    (tmp_path / "s.txt").write_text("1,1,10,10,20,40,1,-1,-1,-1\n")  # one scene to list (an empty root is refused first)
    cfg.name = "../../x"
    from omegaconf import OmegaConf

    with pytest.raises(ValueError, match="data.name='../../x'"):
        cached_pair_table("stage1", cfg, "all", {}, OmegaConf.create({"dir": str(tmp_path / "cache")}),
                          lambda: [], lambda scenes: None)
    assert not (tmp_path / "x").exists()
    for bad in ("..", "", "a/b", "/abs"):
        with pytest.raises(ValueError):
            safe_name(bad, "data.name")
    assert safe_name("caviar", "data.name") == "caviar"
