"""Writing: every scene's images and labels under root (optionally in worker processes), the marker that lets
``ensure_demo_scenes`` reuse a folder, and ``pairint data demo``."""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from pairint.data.schema import INTERACTION_TYPES, DataError
from pairint.data.synthetic.config import (EVENT_LABELS, GENERATOR_VERSION, IMAGES_DIR, LABELS_DIR, MARKER,
                                           ODOMETRY_DIR, SCENE_INFO_DIR, TOGETHER, TRUTH_DIR, _params, config_hash)
from pairint.data.synthetic.labels import scene_labels
from pairint.data.synthetic.motion import simulate_scene
from pairint.data.synthetic.render import _pixel_grid, _scene_assets, render_frame, scene_background
from pairint.io import atomic_write_text
from pairint.progress import Progress


def scene_truth(sim) -> dict:
    """The scene's ground truth in metres and seconds (the truth sidecar), for testing ground-plane and
    ground-speed estimators: per frame the camera pose and, for every labelled person, the ground position
    between the feet (world X, Z; Y is up, the ground is Y = 0), ground speed, heading and action.

    Heading ``h`` (degrees) means facing world direction (sin h, 0, cos h); ground speed is the speed of the
    ground position (central differences in time)."""
    cam = sim.camera
    T = len(sim.times)
    frames = {}
    speeds = {}
    for a in sim.agents:
        vel = np.gradient(a.ground_xz, sim.times, axis=0) if T > 1 else np.zeros_like(a.ground_xz)
        speeds[a.track_id] = np.linalg.norm(vel, axis=1)
    agents = {a.track_id: a for a in sim.agents}
    for k, (stem, figs) in enumerate(zip(sim.stems, sim.figures)):
        persons = {}
        for fig in sorted(figs, key=lambda f: f.track_id):
            a = agents[fig.track_id]
            x, z = (round(float(v), 4) for v in a.ground_xz[k])
            persons[str(a.track_id)] = {
                "foot_xz": [x, z], "ground_speed_mps": round(float(speeds[a.track_id][k]), 4),
                "heading_deg": round(math.degrees(float(a.heading[k])) % 360.0, 3), "action": a.action_at(k),
                "group": a.group, "role": a.role, "stature_m": round(a.stature, 4),
            }
        frames[stem] = {
            "time_s": round(float(sim.times[k]), 6),
            "camera": {"x": round(float(cam.C[k, 0]), 4), "z": round(float(cam.C[k, 2]), 4),
                       "height_m": round(float(cam.C[k, 1]), 4), "yaw_deg": round(math.degrees(cam.yaw[k]), 4),
                       "tilt_deg": round(math.degrees(cam.pitch[k]), 4), "roll_deg": round(math.degrees(cam.roll[k]), 4)},
            "persons": persons,
        }
    hfov = 360.0 if cam.panoramic else math.degrees(2 * math.atan(cam.width / 2.0 / cam.f))
    return {"scene": sim.name, "fps": sim.fps, "base_fps": int(sim.params["base_fps"]),
            "camera": {"profile": cam.profile, "panoramic": cam.panoramic, "width": cam.width, "height": cam.height,
                       "f_px": round(cam.f, 4), "hfov_deg": round(hfov, 4), "ego_motion": list(cam.kinds),
                       "projection": "cylindrical" if cam.panoramic else "pinhole"},
            "frames": frames}


def scene_odometry(sim) -> dict:
    """What a robot's odometry says per frame: the camera's ground pose (x, y, yaw) in the REP 103 convention of
    :data:`pairint.data.schema.EGO_POSE_DOC` (x forward, y left, yaw counter-clockwise), from the generator's
    world (X right, Z forward at the start, yaw turning toward +X): x = Z, y = -X, yaw = -yaw. A still camera
    keeps one pose; wobble's small yaw swing is in it, its pitch and roll are not (odometry is planar)."""
    cam = sim.camera
    return {"convention": "x forward, y left (metres), yaw counter-clockwise (radians), REP 103",
            "frames": {stem: [round(float(cam.C[k, 2]), 5), round(-float(cam.C[k, 0]), 5), round(-float(cam.yaw[k]), 6)]
                       for k, stem in enumerate(sim.stems)}}


def _write_scene(p: dict, index: int, root: str) -> str:
    sim = simulate_scene(p, index)
    root_p = Path(root)
    if p["render"]:
        img_dir = root_p / IMAGES_DIR / sim.name
        img_dir.mkdir(parents=True, exist_ok=True)
        assets = _scene_assets(sim)
        grid = None if sim.camera.panoramic else _pixel_grid(sim.camera)
        static_bg = scene_background(sim, assets, 0, grid) if sim.camera.static else None
        quality = [cv2.IMWRITE_JPEG_QUALITY, int(p["jpeg_quality"])]
        for k, stem in enumerate(sim.stems):
            bg = static_bg if static_bg is not None else scene_background(sim, assets, k, grid)
            img = render_frame(sim, k, background=bg)
            ok, buf = cv2.imencode(".jpg", img, quality)
            if not ok:
                raise DataError(f"{img_dir / stem}.jpg: JPEG encoding failed")
            (img_dir / f"{stem}.jpg").write_bytes(buf.tobytes())
    cam = sim.camera
    info = {"width": cam.width, "height": cam.height, "panoramic": cam.panoramic, "images": bool(p["render"])}
    if not cam.panoramic:  # the intrinsics a calibrated camera knows (a panorama's f is width / 2 pi anyway)
        info["focal_px"] = round(float(cam.f), 4)
    atomic_write_text(root_p / SCENE_INFO_DIR / f"{sim.name}.json", json.dumps(info, sort_keys=True) + "\n")
    atomic_write_text(root_p / TRUTH_DIR / f"{sim.name}.json", json.dumps(scene_truth(sim), separators=(",", ":")) + "\n")
    atomic_write_text(root_p / ODOMETRY_DIR / f"{sim.name}.json",
                      json.dumps(scene_odometry(sim), separators=(",", ":")) + "\n")
    # labels last and atomically: a scene's JSON exists only once its images do; key order is kept
    # (type key first in inter_labels), hence no sort_keys
    atomic_write_text(root_p / LABELS_DIR / f"{sim.name}.json",
                      json.dumps(scene_labels(sim), separators=(",", ":")) + "\n")
    return sim.name


def _worker_init() -> None:
    cv2.setNumThreads(1)  # one process per core already


def generate_demo_scenes(gen_cfg, root: Path, progress: bool = False, label: str | None = None) -> list[str]:
    """Simulate, render and write every demo scene under ``root`` (JRDB layout); return the scene names
    (``label``: the folder the progress lines name, when ``root`` is a temporary one).

    Deterministic in ``gen_cfg.seed``: the same config gives byte-identical JSON and the same images.
    """
    p = _params(gen_cfg)
    root = Path(root)
    (root / LABELS_DIR).mkdir(parents=True, exist_ok=True)
    for sub in (IMAGES_DIR, SCENE_INFO_DIR, TRUTH_DIR, ODOMETRY_DIR)[0 if p["render"] else 1:]:
        (root / sub).mkdir(parents=True, exist_ok=True)
    indices = list(range(int(p["n_scenes"])))
    workers = max(1, min(int(p["workers"]), len(indices) // 2))  # a process per scene only pays off for many
    # keepalive: one scene can take longer than the line interval on a busy machine
    bar = Progress(f"demo scenes -> {label or root.name}", total=len(indices), unit="scene", enabled=progress,
                   keepalive=True)
    names = []
    if workers == 1:
        for i in indices:
            names.append(_write_scene(p, i, str(root)))
            bar.update(1)
    else:
        # forkserver, not fork: a process that already runs OpenCV / torch thread pools can deadlock in a forked
        # child (seen in the test suite). Like spawn, it needs the caller's script to guard its __main__.
        ctx = multiprocessing.get_context("forkserver")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
            for name in pool.map(_write_scene, [p] * len(indices), indices, [str(root)] * len(indices)):
                names.append(name)
                bar.update(1)
    bar.close()
    return names


def _summary(root: Path, names: list[str]) -> dict:
    """Counts over the written label files (frames, boxes, listed pairs per type)."""
    frames = boxes = 0
    pairs: dict[str, set] = {key: set() for key in (*(TOGETHER[t] for t in INTERACTION_TYPES), *EVENT_LABELS.values())}
    for name in names:
        doc = json.loads((root / LABELS_DIR / f"{name}.json").read_text())
        for stem, entries in doc["labels"].items():
            frames += 1
            boxes += len(entries)
            for e in entries:
                a = int(e["label_id"].split(":")[1])
                for it in e["H-interaction"]:
                    b = int(it["pair"].split(":")[1])
                    for key in it["inter_labels"]:
                        if key in pairs:
                            pairs[key].add((name, stem, min(a, b), max(a, b)))
    return {"scenes": len(names), "frames": frames, "boxes": boxes,
            "pairs": {k.removesuffix(" together"): len(v) for k, v in pairs.items()}}


def _is_replaceable(root: Path) -> bool:
    """Only a previous demo folder (or an empty one) may be replaced: never delete someone's data."""
    if not root.exists():
        return True
    if not root.is_dir():
        return False
    if (root / MARKER).exists():
        return True
    ours = {"labels", "images", str(SCENE_INFO_DIR), str(TRUTH_DIR), str(ODOMETRY_DIR)}
    return {c.name for c in root.iterdir()} <= ours


def _read_marker(root: Path) -> dict | None:
    try:
        return json.loads((root / MARKER).read_text())
    except (OSError, ValueError):
        return None


def ensure_demo_scenes(data_cfg, force: bool = False, progress: bool = True) -> Path:
    """Generate the demo scenes under ``data_cfg.root`` unless a complete folder for this config is there
    (``force``: regenerate anyway; ``progress``: say so on stderr, with a bar or lines, see
    :class:`pairint.progress.Progress`); return root.

    Generation goes to a temporary folder next to root, which is renamed into place with the marker
    (``.complete``: config hash and counts) already inside, so a half-written root is never seen and an
    interrupted run leaves the previous folder (or none) behind.
    """
    import fcntl

    given = Path(data_cfg.root)
    root = given.resolve()
    gen = data_cfg.generator
    want = config_hash(gen)
    marker = _read_marker(root)
    if not force and marker is not None and marker.get("config_hash") == want:
        return given
    if not _is_replaceable(root):
        raise DataError(f"data.root={root} exists and is not a pairint demo folder (no {MARKER}, other files "
                        f"inside); refusing to overwrite it. Point data.root elsewhere.")
    root.parent.mkdir(parents=True, exist_ok=True)
    with open(root.parent / f".{root.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # a second process waits, then finds the folder ready
        marker = _read_marker(root)
        if not force and marker is not None and marker.get("config_hash") == want:
            return given
        # a run killed outright (kill -9, out of memory, power) left its folders: only a holder of this lock
        # makes them, so under it every one is stale
        for stale in [*root.parent.glob(f".{root.name}.tmp-*"), *root.parent.glob(f".{root.name}.old-*")]:
            shutil.rmtree(stale, ignore_errors=True)
        # mkdir, not mkdtemp: the folder becomes root and must get the usual (umask) permissions, not 0700
        tmp = root.parent / f".{root.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        try:
            t0 = time.perf_counter()
            if progress:
                print(f"generating the demo scenes into {given} (first use; once per config)", file=sys.stderr,
                      flush=True)
            names = generate_demo_scenes(gen, tmp, progress=progress, label=str(given))
            info = {"config_hash": want, "generator_version": GENERATOR_VERSION, "scene_names": names,
                    "seconds": round(time.perf_counter() - t0, 2), **_summary(tmp, names)}
            atomic_write_text(tmp / MARKER, json.dumps(info, indent=1, sort_keys=True) + "\n")
            old = None
            if root.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{root.name}.old-", dir=root.parent))
                os.replace(root, old / "prev")
            os.replace(tmp, root)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    return given


def demo_command(data_cfg, force: bool) -> str:
    """``pairint data demo``: (re)generate the demo scenes if needed; a one-line summary."""
    root = Path(data_cfg.root)
    before = None if force else _read_marker(root)
    ensure_demo_scenes(data_cfg, force=force)
    info = _read_marker(root) or {}
    reused = before is not None and before.get("config_hash") == info.get("config_hash")
    pairs = info.get("pairs", {})
    how = "up to date, reused" if reused else f"generated in {info.get('seconds', float('nan')):.1f} s"
    return (f"demo data at {root}: {info.get('scenes', 0)} scenes, {info.get('frames', 0)} frames, "
            f"{info.get('boxes', 0)} boxes, labelled pairs walking {pairs.get('walking', 0)} / standing "
            f"{pairs.get('standing', 0)} / sitting {pairs.get('sitting', 0)}, forming / breaking up "
            f"{pairs.get('joining', 0)} / {pairs.get('split up', 0)} ({how}; config {info.get('config_hash')})")
