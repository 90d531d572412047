"""JRDB social labels (JRDB-Act / JRDB-Social format), also used for pairint's synthetic demo scenes.

Layout: ``<root>/<labels_dir>/<scene>.json`` and images ``<root>/<images_dir>/<scene>/<frame file>``::

    {"labels": {"000000.jpg": [{"label_id": "pedestrian:6", "box": [x, y, w, h],
                                "attributes": {"occlusion": "Fully_visible", ...},
                                "H-interaction": [{"pair": "pedestrian:7",
                                                   "inter_labels": {"walking together": 1, ...}}]}]}}

Label rules (deliberately different from the reference code, see reference notes 5.1 and 8.9):

* every key of ``inter_labels`` is read, not only the first;
* an interaction listed on either person's entry counts; a pair listed on both is one pair whose labels are
  the union of both listings;
* the type is walking / standing / sitting from "walking together" / "standing together" / "sitting together";
  when several of the three are present the first of :data:`TYPE_PRIORITY` wins (walking, then sitting, then
  standing: the more specific state beats plain standing, and a pair labelled as moving is moving);
* a listed pair with none of the three (e.g. only "conversation") is a positive without a type (NO_TYPE);
* only ``pedestrian:`` ids are persons; a pair whose partner is not in the frame is a counted, logged skip.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from omegaconf import DictConfig

from pairint.data.readers import register
from pairint.data.readers._common import Skips, configured_fps, flag, frame_step, person_box
from pairint.data.schema import INTERACTION_TYPES, NO_TYPE, DataError, Frame, Person, Scene, pair_key

log = logging.getLogger(__name__)

PERSON_PREFIX = "pedestrian:"
# JRDB interaction label -> pairint type name (labels are compared lower-cased and stripped).
TYPE_OF_LABEL = {"walking together": "walking", "standing together": "standing", "sitting together": "sitting"}
TYPE_PRIORITY = ("walking", "sitting", "standing")
# JRDB occlusion attribute -> visibility (1 fully visible .. 0 hidden); anything else -> None.
VISIBILITY_OF_OCCLUSION = {
    "Fully_visible": 1.0,
    "Mostly_visible": 0.75,
    "Severely_occluded": 0.25,
    "Fully_occluded": 0.0,
}


def scene_names(root: Path, cfg: DictConfig) -> list[str]:
    labels = Path(root) / cfg.labels_dir
    if not labels.is_dir():
        raise DataError(f"jrdb: labels folder {labels} does not exist (data.labels_dir={cfg.labels_dir})")
    return sorted(p.stem for p in labels.glob("*.json"))


def read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]:
    root = Path(root)
    return [read_scene(root, str(name), cfg) for name in names]


def read_scene(root: Path, name: str, cfg: DictConfig) -> Scene:
    path = Path(root) / cfg.labels_dir / f"{name}.json"
    if not path.is_file():
        raise DataError(f"jrdb: scene {name}: label file {path} does not exist")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid JSON: {exc}") from exc
    labels = data.get("labels") if isinstance(data, dict) else None
    if not isinstance(labels, dict):
        raise DataError(f"{path}: expected an object with a 'labels' mapping of frame file -> list of boxes")

    fps = configured_fps(cfg, str(path))
    numbered = {}
    for key in labels:
        num = _frame_number(key, path)
        if num in numbered:
            raise DataError(f"{path}: frame keys {numbered[num]!r} and {key!r} have the same frame number {num}")
        numbered[num] = key
    keys = [numbered[n] for n in sorted(numbered)][:: frame_step(cfg, str(path))]

    skips = Skips(str(path))
    # no frames (data.has_frames false: labels without images): image_path None
    image_dir = Path(root) / cfg.images_dir / name if cfg.get("has_frames", True) else None
    size = _scene_size(Path(root), name, cfg)
    frames = [_frame(path, key, labels[key], cfg, fps, skips, image_dir, size) for key in keys]
    skips.log(log)
    return Scene(name=name, frames=frames, fps=fps)


def _scene_size(root: Path, name: str, cfg: DictConfig) -> tuple[int, int, bool]:
    """Image width, height and panoramic flag of a scene: from ``<root>/<scene_info_dir>/<scene>.json`` where
    data.scene_info_dir is set and the file exists (scenes of different cameras), else from data.image_width /
    image_height / panoramic."""
    info_dir = cfg.get("scene_info_dir")
    path = root / str(info_dir) / f"{name}.json" if info_dir else None
    if path is None or not path.is_file():
        return int(cfg.image_width), int(cfg.image_height), bool(cfg.panoramic)
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        return int(info["width"]), int(info["height"]), bool(info["panoramic"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: expected an object with integer 'width', 'height' and boolean 'panoramic' "
                        f"({type(exc).__name__}: {exc})") from exc


def _frame_number(key, path: Path) -> int:
    stem = Path(str(key)).stem
    if not stem.isdigit():
        raise DataError(f"{path}: frame key {key!r}: the file stem is not a frame number")
    return int(stem)


def _person_id(label_id: str, where: str) -> int:
    try:
        return int(label_id[len(PERSON_PREFIX) :])
    except ValueError:
        raise DataError(f"{where}: label id {label_id!r} is not '{PERSON_PREFIX}<integer>'") from None


def _label_names(inter_labels, where: str) -> set[str]:
    """All interaction labels of one listing (dict keys, or a list of names)."""
    if inter_labels is None:
        return set()
    if isinstance(inter_labels, dict):
        names = list(inter_labels.keys())
    elif isinstance(inter_labels, list) and all(isinstance(n, str) for n in inter_labels):
        names = inter_labels
    else:
        raise DataError(f"{where}: inter_labels must be an object of label -> value, got {inter_labels!r}")
    return {str(n).strip().lower() for n in names}


def pair_type(label_names: set[str]) -> int:
    """Type index of a positive pair from its JRDB interaction labels (see the module docstring)."""
    present = {TYPE_OF_LABEL[n] for n in label_names if n in TYPE_OF_LABEL}
    for name in TYPE_PRIORITY:
        if name in present:
            return INTERACTION_TYPES.index(name)
    return NO_TYPE


def _frame(path: Path, key: str, entries, cfg: DictConfig, fps: float, skips: Skips, image_dir: Path | None,
           size: tuple[int, int, bool]) -> Frame:
    where_frame = f"{path}: frame {key}"
    if not isinstance(entries, list):
        raise DataError(f"{where_frame}: expected a list of boxes, got {type(entries).__name__}")
    width, height, panoramic = size
    filters = cfg.filters
    visible = set(filters.visible) if filters.occlusion else None
    margin = float(filters.edge_margin) if filters.edge else None
    skip_bad = flag(cfg, "skip_bad_boxes")

    seen: set[int] = set()  # every pedestrian id of the frame, kept or not
    kept: dict[int, Person] = {}
    listings: list[tuple[int, int, set[str], str]] = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or not isinstance(entry.get("label_id"), str):
            raise DataError(f"{where_frame} entry {i}: expected an object with a string 'label_id'")
        label_id = entry["label_id"]
        if not label_id.startswith(PERSON_PREFIX):
            continue
        where = f"{where_frame} {label_id}"
        pid = _person_id(label_id, where)
        if pid in seen:
            raise DataError(f"{where}: the same person is listed twice in the frame")
        seen.add(pid)

        inter = entry.get("H-interaction") if "H-interaction" in entry else entry.get("HHI")
        if inter is None:
            inter = []
        if not isinstance(inter, list):
            raise DataError(f"{where}: H-interaction must be a list, got {type(inter).__name__}")
        for j, item in enumerate(inter):
            partner = item.get("pair") if isinstance(item, dict) else None
            if not isinstance(partner, str):
                raise DataError(f"{where}: H-interaction[{j}] has no string 'pair'")
            if not partner.startswith(PERSON_PREFIX):
                skips.add("interactions with a non-pedestrian partner", f"{where} pair {partner}")
                continue
            qid = _person_id(partner, f"{where} H-interaction[{j}]")
            names = _label_names(item.get("inter_labels"), f"{where} pair {partner}")
            listings.append((pid, qid, names, f"{where} pair {partner}"))

        box = person_box(entry.get("box"), where, skips, skip_bad)
        if box is None:
            continue
        occlusion = (entry.get("attributes") or {}).get("occlusion")
        if visible is not None and occlusion not in visible:
            continue
        if margin is not None and (box[0] < margin or box[0] + box[2] > width - margin):
            continue
        kept[pid] = Person(track_id=pid, box=box, visibility=VISIBILITY_OF_OCCLUSION.get(occlusion))

    labels_of_pair: dict[tuple[int, int], set[str]] = {}
    for a, b, names, record in listings:
        if a == b:
            skips.add("interactions of a person with itself", record)
            continue
        if b not in seen:
            skips.add("interactions whose partner is not in the frame", record)
            continue
        if a in kept and b in kept:  # a filtered person takes its pairs with it
            labels_of_pair.setdefault(pair_key(a, b), set()).update(names)

    num = _frame_number(key, path)
    return Frame(
        index=num,
        time=num / fps,
        width=width,
        height=height,
        panoramic=panoramic,
        image_path=image_dir / str(key) if image_dir is not None else None,
        persons=[kept[k] for k in sorted(kept)],
        interactions={k: pair_type(v) for k, v in sorted(labels_of_pair.items())},
        labelled=True,
    )


register("jrdb", read_scenes, scene_names)
