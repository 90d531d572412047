"""`pairint bench` on a tiny workload: the report's structure and that every number is positive (no timing
assertions: speed depends on the machine)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pairint.bench import CASES, bench_command, padded_persons
from pairint.config import load_config


def test_bench_writes_every_row_and_the_machine(tmp_path):
    cfg = load_config("bench", [f"out={tmp_path}", "frames=5", "warmup=1", "source=synthetic", "detector_frames=2",
                                "backbone_frames=2", "flow_grid.scales=[1.0,0.5]", "crowd_persons=20"])
    table = bench_command(cfg)
    report = json.loads((tmp_path / "bench.json").read_text())
    assert {"end_to_end_fps", "end_to_end_ms_median", "end_to_end_stage_ms_median", "stage1_crowd_ms_median",
            "rows", "machine", "workload", "models", "config"} <= set(report)
    assert {"cpu_model", "cpu_cores", "torch_threads", "cv2_threads", "torch", "opencv", "numpy"} <= set(report["machine"])
    assert report["machine"]["torch_threads"] == cfg.threads.torch  # pinned from conf during the run
    names = [r["name"] for r in report["rows"]]
    for flow in ("farneback x1", "farneback x0.5", "dis x1", "dis x0.5"):
        assert f"flow {flow}" in names
    assert not any("x0.25" in n for n in names)  # the grid comes from conf
    for part in ("stage1 features", "stage2 flow-motion features", "stage1 network + grouping (20 persons, 190 pairs)",
                 "stage2 MLP, no backbone", "stage2 with backbone mobilenetv3", "detector hog", "tracker",
                 "end to end"):
        assert any(n.startswith(part) for n in names), part
    assert "random weights" in next(r["note"] for r in report["rows"] if "backbone mobilenetv3" in r["name"])
    for r in report["rows"]:
        assert r["median_ms"] > 0 and r["p90_ms"] >= r["median_ms"] and r["frames"] >= 2, r
    assert report["end_to_end_fps"] > 0 and report["workload"]["persons"] == 10 and report["workload"]["pairs"] == 45
    assert report["end_to_end_fps"] == 1000.0 / report["end_to_end_ms_median"]
    assert report["end_to_end_stage_ms_median"]["total"] > 0
    assert "end-to-end FPS" in table and "stage1 network + grouping" in table


def test_the_video_workload_takes_tracks_and_refuses_a_file_of_untracked_detections(tmp_path):
    # its end-to-end rows give the Pipeline the file's ids: a det.txt's -1s would be a new person every frame
    from pairint.bench.workloads import vtest_workload
    from tests.clips import write_mot, write_video

    video, tracks = write_video(tmp_path / "clip.mp4", 4), write_mot(tmp_path / "gt.txt", 4)
    det = tmp_path / "det.txt"
    det.write_text("".join(f"{r.split(',', 2)[0]},-1,{r.split(',', 2)[2]}\n" for r in tracks.read_text().split()))
    common = ["source=vtest", f"video={video}", "width=96", "height=72", "persons=4"]
    work = vtest_workload(load_config("bench", [*common, f"boxes={tracks}"]), 3)
    assert len(work.images) == 3 and all(len(ids) == 4 and (ids >= 0).all() for ids in work.ids)
    with pytest.raises(ValueError, match=r"det.txt holds untracked detections.*give a tracked file"):
        vtest_workload(load_config("bench", [*common, f"boxes={det}"]), 3)


def test_bench_flow_is_overridable(tmp_path):
    cfg = load_config("bench", [f"out={tmp_path}", "frames=3", "warmup=1", "source=synthetic", "~detector",
                                "backbone_name=none", "flow=farneback", "flow.scale=0.25", "flow_grid.backends=[dis]",
                                "flow_grid.scales=[0.25]", "crowd_persons=5"])
    bench_command(cfg)
    report = json.loads((tmp_path / "bench.json").read_text())
    assert report["default_config"]["flow"]["backend"] == "farneback"
    assert report["default_config"]["flow"]["scale"] == 0.25
    names = [r["name"] for r in report["rows"]]
    assert not any(n.startswith(("detector", "stage2 with backbone")) for n in names)  # switched off in conf


def test_bench_cases_run_a_subset_in_registry_order(tmp_path):
    cfg = load_config("bench", [f"out={tmp_path}", "frames=3", "warmup=1", "source=synthetic",
                                "cases=[tracker,stage1_crowd]", "crowd_persons=5"])
    table = bench_command(cfg)
    report = json.loads((tmp_path / "bench.json").read_text())
    names = [r["name"] for r in report["rows"]]
    assert list(CASES).index("stage1_crowd") < list(CASES).index("tracker")
    assert [n.split(" (")[0] for n in names] == ["stage1 network + grouping", "stage1 features + network + grouping", "tracker"]
    assert report["stage1_crowd_ms_median"] == report["rows"][0]["median_ms"]
    assert report["end_to_end_fps"] is None and "end-to-end FPS" not in table  # end_to_end did not run
    assert report["models"]["stage1"] and report["default_config"]["flow"]  # reported whichever cases ran
    with pytest.raises(ValueError, match="unknown \\['bogus'\\]"):
        bench_command(load_config("bench", [f"out={tmp_path / 'bad'}", "source=synthetic", "cases=[tracker,bogus]"]))
    assert not (tmp_path / "bad").exists()


def test_padding_keeps_the_lowest_ids_or_adds_jittered_copies():
    rng = np.random.default_rng(0)
    ids = np.array([7, 3, 9, 1])
    boxes = np.array([[10, 10, 20, 50], [100, 10, 20, 50], [200, 10, 20, 50], [300, 10, 20, 50]], float)
    kept_ids, kept = padded_persons(ids, boxes, 2, 0.3, 648, 486, rng)
    assert kept_ids.tolist() == [1, 3] and kept.tolist() == [boxes[3].tolist(), boxes[1].tolist()]
    more_ids, more = padded_persons(ids, boxes, 10, 0.3, 648, 486, rng)
    assert len(more_ids) == 10 == len(set(more_ids.tolist())) and more_ids.min() == 1
    assert more_ids[4:].min() > ids.max()
    copies = more[4:]
    assert np.all(copies[:, 2:] > 0) and np.all(copies[:, 0] >= 0) and np.all(copies[:, 0] + copies[:, 2] <= 648)
    assert not any((copies == b).all(1).any() for b in boxes)  # moved, not duplicated
    none_ids, none_boxes = padded_persons(np.zeros(0, np.int64), np.zeros((0, 4)), 3, 0.3, 648, 486, rng)
    assert len(none_ids) == 3 and none_boxes.shape == (3, 4)


def test_demo_workload_reads_only_the_scenes_it_needs(tiny_demo, monkeypatch):
    import pairint.bench.workloads as workloads
    from pairint.data.readers import get_reader

    root = next(o.split("=", 1)[1] for o in tiny_demo if o.startswith("data.root="))
    real = get_reader("jrdb").read_scenes
    read = []

    class Counting:  # the registered reader, recording which scenes the workload asks for
        def read_scenes(self, r, names, cfg):
            read.append(list(names))
            return real(r, names, cfg)

    monkeypatch.setattr(workloads, "get_reader", lambda name: Counting())
    cfg = load_config("bench", ["source=demo", f"demo_root={root}"])
    wl = workloads.demo_workload(cfg, 12)  # 10 frames a scene: two of the three scenes
    assert read == [["demo_000"], ["demo_001"]]
    assert len(wl.images) == 12 and wl.images[0].shape[:2] == (int(cfg.height), int(cfg.width))
    assert all(b.shape == (int(cfg.persons), 4) for b in wl.boxes) and wl.fps > 0


def test_bench_times_the_named_models_and_refuses_a_missing_one(tmp_path):
    from pairint.bench.cases import stage1_model, stage2_model
    from pairint.models.checkpoints import CheckpointError

    cfg = load_config("bench", [])
    assert cfg.stage1 is None and stage1_model(cfg)[1].startswith("untrained")  # the default: timing only
    shipped = load_config("bench", ["stage1=pretrained", "stage2=pretrained"])
    s1, note1 = stage1_model(shipped)
    s2, note2 = stage2_model(shipped)
    assert note1 == "checkpoint pretrained" and note2 == "checkpoint pretrained"
    assert s1.extra.get("selection") is not None and s2.extra["config"]["data"]["name"] == "mix"  # the shipped ones
    with pytest.raises(CheckpointError, match=r"stage1=.*typo.ckpt: no such checkpoint file"):
        stage1_model(load_config("bench", [f"stage1={tmp_path / 'typo.ckpt'}"]))


def test_bench_times_the_shipped_stage2_which_reads_no_pixels(tmp_path):
    cfg = load_config("bench", [f"out={tmp_path}", "frames=2", "warmup=1", "source=synthetic", "stage2=pretrained",
                                "cases=[flow,stage2_features,end_to_end]"])
    bench_command(cfg)
    report = json.loads((tmp_path / "bench.json").read_text())
    assert len(report["rows"]) >= 3 and report["end_to_end_fps"] > 0
