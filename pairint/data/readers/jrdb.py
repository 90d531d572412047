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
from pairint.data.readers._common import Skips, configured_fps, frame_step, inside_root, person_box, skip_invalid
from pairint.data.schema import (INTERACTION_TYPES, NO_TYPE, DataError, Frame, Person, Scene, checked_focal_px, excerpt,
                                 pair_key, read_ego_poses)

log = logging.getLogger(__name__)

SNIFF_BYTES = 1 << 16  # the head of a label file checked before the whole file is read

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


def _sniff(path: Path, head: bytes, whole: bool) -> None:
    """Reject a file that is not a JSON object from its first SNIFF_BYTES alone (junk of any size is refused
    in milliseconds): it must start with '{', be UTF-8, and parse up to where the head was cut."""
    body = head[3:] if head.startswith(b"\xef\xbb\xbf") else head
    if not body.lstrip().startswith(b"{"):
        raise DataError(f"{path}: not a JRDB label file: expected a JSON object starting with '{{', "
                        f"the file starts {excerpt(body.lstrip())}")
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        if whole or exc.start < len(body) - 4:  # not just a character cut at the end of the head
            raise DataError(f"{path}: not valid JSON: not UTF-8 at byte {exc.start}") from None
        text = body[: exc.start].decode("utf-8")
    try:
        json.loads(text)
    except json.JSONDecodeError as exc:
        cut = not whole and (exc.pos >= len(text) - 32 or exc.msg.startswith("Unterminated string"))
        if not cut:
            raise DataError(f"{path}: not valid JSON: {exc.msg}: line {exc.lineno} column {exc.colno} "
                            f"(char {exc.pos})") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise DataError(f"{path}: not valid JSON for pairint: {excerpt(str(exc), 200)}") from None
    except RecursionError:
        raise DataError(f"{path}: not valid JSON for pairint: nested too deeply") from None


def read_scene(root: Path, name: str, cfg: DictConfig) -> Scene:
    path = _scene_file(root, "labels_dir", name, cfg)
    if not path.is_file():
        raise DataError(f"jrdb: scene {name}: label file {path} does not exist")
    with open(path, "rb") as f:
        head = f.read(SNIFF_BYTES)
        rest = f.read(1)
        _sniff(path, head, whole=not rest)
        raw = head + rest + f.read() if rest else head
    try:
        data = json.loads(raw)
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, an integer of more than 4300 digits
        raise DataError(f"{path}: not valid JSON: {excerpt(str(exc), 200)}") from None
    except RecursionError:
        raise DataError(f"{path}: not valid JSON for pairint: nested too deeply (JRDB labels nest 6 levels)") from None
    del raw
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
    image_dir = (inside_root(root, Path(root) / cfg.images_dir / name, f"jrdb: scene {excerpt(name)} images")
                 if cfg.get("has_frames", True) else None)
    *size, focal_px = _scene_camera(Path(root), name, cfg)
    frames = [_frame(path, key, labels[key], cfg, fps, skips, image_dir, tuple(size)) for key in keys]
    for frame in frames:
        frame.focal_px = focal_px
    poses = _scene_odometry(Path(root), name, cfg)
    if poses is not None:
        for key, frame in zip(keys, frames):
            stem = Path(str(key)).stem
            if stem not in poses["frames"]:
                raise DataError(f"{poses['path']}: no pose for frame {stem} (label file {path})")
            frame.ego_pose = poses["frames"][stem]
    skips.log(log)
    return Scene(name=name, frames=frames, fps=fps, source=path)


def _scene_camera(root: Path, name: str, cfg: DictConfig) -> tuple[int, int, bool, float | None]:
    """Image width, height, panoramic flag and focal length in pixels (None: unknown) of a scene: from
    ``<root>/<scene_info_dir>/<scene>.json`` where data.scene_info_dir is set and the file exists (scenes of
    different cameras; ``focal_px`` is optional there, the demo writes it for its pinhole cameras), else from
    data.image_width / image_height / panoramic with no focal length."""
    path = _scene_file(root, "scene_info_dir", name, cfg)
    if path is None or not path.is_file():
        return int(cfg.image_width), int(cfg.image_height), bool(cfg.panoramic), None
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        size = int(info["width"]), int(info["height"]), bool(info["panoramic"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: expected an object with integer 'width', 'height' and boolean 'panoramic' "
                        f"({type(exc).__name__}: {exc})") from exc
    focal = info.get("focal_px")
    return (*size, None if focal is None else checked_focal_px(focal, str(path)))


def _scene_odometry(root: Path, name: str, cfg: DictConfig) -> dict | None:
    """The camera's pose per frame stem from ``<root>/<odometry_dir>/<scene>.json`` (``{"frames": {stem: [x, y,
    yaw]}}``, :data:`~pairint.data.schema.EGO_POSE_DOC`; a pairint sidecar the demo generator writes, not part of
    the JRDB labels) where data.odometry_dir is set and the file exists; None otherwise (no odometry: the
    camera is taken to stand still)."""
    path = _scene_file(root, "odometry_dir", name, cfg)
    if path is None:
        return None
    if not path.is_file():
        log.warning("jrdb: scene %s: no odometry file %s: its camera is taken to stand still", name, path)
        return None
    return {"path": path, "frames": read_ego_poses(path)}


def _frame_number(key, path: Path) -> int:
    key = str(key)
    # a frame key is a file name in the scene's image folder: no folders (so ../ cannot leave it)
    if "/" in key or "\\" in key or "\x00" in key:
        raise DataError(f"{path}: frame key {excerpt(key)}: must be a file name, not a path")
    stem = Path(key).stem
    if not (0 < len(stem) <= 18 and stem.isascii() and stem.isdigit()):
        raise DataError(f"{path}: frame key {excerpt(key)}: the file stem is not a frame number")
    return int(stem)


def _person_id(label_id: str, where: str) -> int:
    digits = label_id[len(PERSON_PREFIX) :]
    # ASCII digits only (int() would also take "٣", " 3", "3_0", "+3") and not absurdly many
    if not (0 < len(digits) <= 18 and digits.isascii() and digits.isdigit()):
        raise DataError(f"{where}: label id {excerpt(label_id)} is not '{PERSON_PREFIX}<integer>'")
    return int(digits)


def _label_names(inter_labels, where: str) -> set[str]:
    """All interaction labels of one listing (dict keys, or a list of names)."""
    if inter_labels is None:
        return set()
    if isinstance(inter_labels, dict):
        names = list(inter_labels.keys())
    elif isinstance(inter_labels, list) and all(isinstance(n, str) for n in inter_labels):
        names = inter_labels
    else:
        raise DataError(f"{where}: inter_labels must be an object of label -> value, got {excerpt(inter_labels)}")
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
    where_frame = f"{path}: frame {excerpt(key, 40) if len(str(key)) > 40 else key}"
    if not isinstance(entries, list):
        raise DataError(f"{where_frame}: expected a list of boxes, got {type(entries).__name__}")
    width, height, panoramic = size
    filters = cfg.filters
    visible = set(filters.visible) if filters.occlusion else None
    margin = float(filters.edge_margin) if filters.edge else None
    skip_bad = skip_invalid(cfg)

    seen: set[int] = set()  # every pedestrian id of the frame, kept or not
    kept: dict[int, Person] = {}
    listings: list[tuple[int, int, set[str], str]] = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or not isinstance(entry.get("label_id"), str):
            raise DataError(f"{where_frame} entry {i}: expected an object with a string 'label_id'")
        label_id = entry["label_id"]
        if not label_id.startswith(PERSON_PREFIX):
            continue
        where = f"{where_frame} {excerpt(label_id)}" if len(label_id) > 40 else f"{where_frame} {label_id}"
        pid = _person_id(label_id, where)
        if pid in seen and skip_bad:
            skips.add("persons whose track id repeats in the frame", f"{where}: listed twice")
            continue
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
            if len(partner) > 40:
                partner = excerpt(partner, 40)
            if not partner.startswith(PERSON_PREFIX):
                skips.add("interactions with a non-pedestrian partner", f"{where} pair {partner}")
                continue
            qid = _person_id(partner, f"{where} H-interaction[{j}]")
            names = _label_names(item.get("inter_labels"), f"{where} pair {partner}")
            listings.append((pid, qid, names, f"{where} pair {partner}"))

        box = person_box(entry.get("box"), where, skips, skip_bad)
        if box is None:
            continue
        attributes = entry.get("attributes")
        occlusion = attributes.get("occlusion") if isinstance(attributes, dict) else None
        if not isinstance(occlusion, str):  # a list or object here is not an occlusion level (nor hashable)
            occlusion = None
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


def _scene_file(root: Path, folder_key: str, name: str, cfg: DictConfig) -> Path | None:
    """``<root>/<data.FOLDER_KEY>/<scene>.json`` (labels_dir, scene_info_dir, odometry_dir); None where the key is
    unset. A scene name that would leave root is a DataError."""
    folder = cfg.get(folder_key)
    if not folder:
        return None
    what = f"jrdb: scene {excerpt(name)}" + ("" if folder_key == "labels_dir" else f" {folder_key}")
    return inside_root(root, Path(root) / str(folder) / f"{name}.json", what)


def source_files(root: Path, names: list[str], cfg: DictConfig) -> list[Path]:
    """Each scene's label file and its optional scene_info and odometry sidecars (the frames are not listed)."""
    files = (_scene_file(Path(root), key, str(name), cfg) for name in names
             for key in ("labels_dir", "scene_info_dir", "odometry_dir"))
    return [f for f in files if f is not None]


register("jrdb", read_scenes, scene_names, source_files,
         looks_for=lambda cfg: f"label files {cfg.labels_dir}/*.json")
