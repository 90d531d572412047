"""Ground speed of standing and walking people on the demo scenes, by camera profile and camera motion.

usage: ``python scripts/demo_standing_speed.py [key=value ...]`` (Stage 2 config overrides, e.g.
``data.root=DIR features.person_motion.intrinsics=true``) runs
:class:`~pairint.features.person_motion.PersonMotionTracker` over every demo scene as Stage 2 does (boxes,
odometry and focal length from the JRDB reader) and splits the labelled persons by the generator's truth
sidecar (truth/<scene>.json): standing (true ground speed under 0.1 m/s) or moving, per camera profile and
ego-motion kinds (``still``, ``pan``, ``forward``, ``wobble`` and their combinations). Prints JSON: for each
group the number of person-frames with a speed estimate and the median and 90th percentile of that estimate
(m/s). A standing person reading as fast as the walkers is what Stage 2 then types as walking.
"""
import json
import sys
from collections import defaultdict
from pathlib import Path

# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(__doc__)
    sys.exit(0)

import numpy as np

from pairint.cli import script_errors
from pairint.config import load_config
from pairint.data.readers import load_scenes
from pairint.features.person_motion import PersonMotionTracker

STANDING_MPS = 0.1


def speeds_by_camera(scenes, person_motion: dict, root: Path) -> dict:
    """{"profile/kinds": {"standing": [...], "moving": [...]}} of 1 s ground-speed estimates (m/s)."""
    out: dict = defaultdict(lambda: {"standing": [], "moving": []})
    for scene in scenes:
        truth = json.loads((root / "truth" / f"{scene.name}.json").read_text())
        camera = truth["camera"]
        group = out[f"{camera['profile']}/{'+'.join(camera['ego_motion']) or 'still'}"]
        by_time = {round(f["time_s"], 4): f["persons"] for f in truth["frames"].values()}
        tracker = PersonMotionTracker(person_motion)
        for frame in scene.frames:
            ids = frame.track_ids()
            tracker.update(frame.time, ids, frame.boxes(), frame.width, frame.height, panoramic=frame.panoramic,
                           ego_pose=frame.ego_pose, focal_px=frame.focal_px)
            persons = by_time.get(round(frame.time, 4))
            if persons is None:  # another clock than the generator's (data.fps): nothing would match
                sys.exit(f"demo_standing_speed: {root / 'truth' / scene.name}.json has no frame at {frame.time:.4f} s")
            for tid, speed in zip(ids.tolist(), tracker.track_cues(ids)[:, 0].tolist()):
                p = persons.get(str(tid))
                if p is not None and speed > 0:  # 0: too little history yet
                    group["standing" if p["ground_speed_mps"] < STANDING_MPS else "moving"].append(speed)
    return out


def summary(values: list) -> dict:
    v = np.asarray(values)
    return ({"n": int(v.size), "median": round(float(np.median(v)), 3), "p90": round(float(np.percentile(v, 90)), 3)}
            if v.size else {"n": 0})


def main(argv: list[str]) -> dict:
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        sys.exit(0)
    cfg = load_config("stage2", ["data=demo", *argv])
    root = Path(cfg.data.root)
    speeds = speeds_by_camera(load_scenes(cfg.data, "all"), dict(cfg.features.person_motion), root)
    return {k: {kind: summary(v) for kind, v in groups.items()} for k, groups in sorted(speeds.items())}


if __name__ == "__main__":
    with script_errors(__file__):
        print(json.dumps(main(sys.argv[1:]), indent=1))
