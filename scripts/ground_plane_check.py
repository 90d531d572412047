"""Does each scene's boxes follow the ground-plane law (box height ~ foot row - horizon)?

usage: ``python scripts/ground_plane_check.py [caviar=DIR] [pets2009=DIR] [demo=DIR]`` fits
:class:`~pairint.features.ground_plane.GroundPlaneEstimator` on every box of each scene (as the person-motion
cues do online, but on the whole scene) and prints, per scene: whether the fit fell back to the prior, the
median relative residual |h - law| / h, the median box aspect h / w and whether the estimator calls the plane
reliable (the ``ground_plane_valid`` Stage 2 column). The numbers behind RELIABLE_RESIDUAL and UPRIGHT_ASPECT.
Datasets whose folder is missing are skipped with a line saying so.
"""
import sys
from pathlib import Path

# --help answers before the imports below, which take seconds (numpy, torch, Lightning, MLflow)
if __name__ == "__main__" and any(a in ("-h", "--help") for a in sys.argv[1:]):
    print(__doc__)
    sys.exit(0)

import numpy as np

from pairint.cli import script_errors
from pairint.config import load_config
from pairint.data.readers import load_scenes
from pairint.features.ground_plane import GroundPlaneEstimator

DEFAULT_ROOTS = {"caviar": "../shared/data/caviar", "pets2009": "../shared/data/pets2009", "demo": "data/demo"}


def scene_fit(scene) -> dict:
    est = GroundPlaneEstimator()
    aspects = []
    for frame in scene.frames:
        boxes = np.array([p.box for p in frame.persons], dtype=np.float64).reshape(-1, 4)
        if len(boxes):
            est.update(boxes, frame.width, frame.height)
            aspects.extend((boxes[:, 3] / boxes[:, 2]).tolist())
    return {"from_prior": bool(est.fit.from_prior), "relative_residual": round(est.relative_residual, 3),
            "aspect": round(float(np.median(aspects)), 2), "reliable": est.reliable}


def main(argv: list[str]) -> None:
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        sys.exit(0)
    roots = dict(DEFAULT_ROOTS)
    for arg in argv:
        key, _, value = arg.partition("=")
        if key not in roots:
            raise SystemExit(f"unknown dataset {key!r}: expected one of {sorted(roots)}")
        roots[key] = value
    print("| dataset | scene | fit from the prior | median relative residual | median aspect h/w | reliable |")
    print("|---|---|---|---|---|---|")
    for name, root in roots.items():
        if not Path(root).exists():
            print(f"({name}: {root} not found, skipped)", file=sys.stderr)
            continue
        cfg = load_config("stage2", [f"data={name}", f"data.root={root}"])
        for scene in load_scenes(cfg.data, "all"):
            r = scene_fit(scene)
            print(f"| {name} | {scene.name} | {r['from_prior']} | {r['relative_residual']} | {r['aspect']} | {r['reliable']} |")


if __name__ == "__main__":
    with script_errors(__file__):
        main(sys.argv[1:])
