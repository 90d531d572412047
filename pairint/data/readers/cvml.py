"""CVML XML ground truth (CAVIAR, PETS 2009), parsed with defusedxml.

One file per scene (``data.files`` with ``{scene}``)::

    <dataset><frame number="0">
      <objectlist><object id="1"><box xc="184" yc="204" w="55" h="30"/>...</object></objectlist>
      <grouplist><group id="0"><members>1,2</members>
        <hypothesislist><hypothesis evaluation="1.0"><situation>moving</situation></hypothesis></hypothesislist>
      </group></grouplist>
    </frame>...</dataset>

Boxes are given by their centre. Two persons form a positive pair in a frame iff both are members of one group
of that frame; the pair type is the group situation mapped through ``data.situation_types`` (a situation mapped
to null is a positive without a type). An unknown situation is a DataError naming file, frame and group, or
with ``data.skip_unknown_situations`` a counted, logged skip of the *type* only: the group's pairs stay
positives, without a type (dropping them would turn true pairs into negatives). ``data.labelled: false``
(PETS 2009 boxes) gives unlabelled frames and ignores any grouplist.

Pixels: ``data.frames_dir`` (a folder of numbered images; frame number k is the k-th image in number order, or
with ``data.image_numbers: frame`` the image numbered k)
and/or ``data.video`` (frame number k is video frame k).
"""

from __future__ import annotations

import logging
from itertools import combinations
from pathlib import Path
from xml.etree.ElementTree import Element, ParseError, TreeBuilder, XMLPullParser

import defusedxml
from defusedxml.ElementTree import DefusedXMLParser
from omegaconf import DictConfig

from pairint.data.readers import register
from pairint.data.readers._common import (
    MAX_INTEGER,
    Skips,
    configured_fps,
    flag,
    frame_step,
    images_by_position,
    numbered_images,
    person_box,
    scene_pattern_path,
    scenes_matching,
    skip_invalid,
    type_index,
)
from pairint.data.schema import NO_TYPE, DataError, Frame, Person, Scene, excerpt

log = logging.getLogger(__name__)

ROOT_TAG = "dataset"
CHUNK_BYTES = 1 << 16
MAX_DEPTH = 32
MAX_ELEMENTS_PER_FRAME = 200_000
MAX_BYTES_WITHOUT_ELEMENT = 1 << 20


def scene_names(root: Path, cfg: DictConfig) -> list[str]:
    return scenes_matching(Path(root), cfg.files)


def read_scenes(root: Path, names: list[str], cfg: DictConfig) -> list[Scene]:
    root = Path(root)
    situations = {
        str(k).strip().lower(): type_index(v, f"data.situation_types[{k!r}]") for k, v in cfg.situation_types.items()
    }
    return [read_scene(root, str(name), cfg, situations) for name in names]


def _refused(path: Path, exc: Exception) -> DataError:
    return DataError(
        f"{path}: refused to parse: the XML declares entities or external references ({excerpt(str(exc), 120)}); "
        "CVML files need none, and expanding them is unsafe (entity-expansion attack)"
    )


def _parsed_frames(path: Path):
    """Yield each <frame> element once it is complete, then drop it (memory stays flat).

    The file is fed to a defused expat parser in CHUNK_BYTES pieces, with bounds that reject junk early and
    keep the read time linear in the file size: the first non-blank byte must be '<', the root element must be
    <dataset>, elements nest at most MAX_DEPTH deep, one <frame> (or other child of the root) holds at most
    MAX_ELEMENTS_PER_FRAME elements, and at most MAX_BYTES_WITHOUT_ELEMENT bytes may pass without an element
    starting or ending (expat 2.5 rescans an unfinished token on every feed: a token of megabytes would make
    the parse quadratic; CVML tokens are tens of bytes).
    """
    parser = XMLPullParser(events=("start", "end"), _parser=DefusedXMLParser(target=TreeBuilder()))
    stack: list[Element] = []
    in_child = 0  # elements in the current child of the root
    since_event = 0
    with open(path, "rb") as f:
        first = True
        while True:
            chunk = f.read(CHUNK_BYTES)
            if first:
                body = chunk[3:] if chunk.startswith(b"\xef\xbb\xbf") else chunk
                if not body.lstrip().startswith(b"<"):
                    raise DataError(f"{path}: not a CVML (XML) file: it starts {excerpt(body.lstrip())}, not '<'")
                first = False
            try:
                if chunk:
                    parser.feed(chunk)
                else:
                    parser.close()
                events = list(parser.read_events())
            except defusedxml.DefusedXmlException as exc:
                raise _refused(path, exc) from None
            except ParseError as exc:
                raise DataError(f"{path}: malformed XML: {exc}") from None
            except RecursionError:  # pragma: no cover - expat does not recurse; kept as a guard
                raise DataError(f"{path}: malformed XML: nested too deeply") from None
            since_event = 0 if events else since_event + len(chunk)
            if since_event > MAX_BYTES_WITHOUT_ELEMENT:
                raise DataError(
                    f"{path}: over {MAX_BYTES_WITHOUT_ELEMENT >> 20} MiB without an XML element (by byte "
                    f"{f.tell()}): a text run or tag that long is not CVML"
                )
            for event, elem in events:
                if event == "start":
                    if not stack and elem.tag != ROOT_TAG:
                        raise DataError(f"{path}: not a CVML file: the root element is <{elem.tag[:40]}>, "
                                        f"expected <{ROOT_TAG}>")
                    stack.append(elem)
                    if len(stack) > MAX_DEPTH:
                        raise DataError(f"{path}: elements nest deeper than {MAX_DEPTH} levels (CVML needs 6)")
                    if len(stack) > 2:
                        in_child += 1
                        if in_child > MAX_ELEMENTS_PER_FRAME:
                            raise DataError(f"{path}: one <{stack[1].tag[:40]}> holds over "
                                            f"{MAX_ELEMENTS_PER_FRAME} elements: not CVML")
                    continue
                stack.pop()
                if elem.tag == "frame":
                    yield elem
                if len(stack) == 1:  # a child of the root is done: free it
                    elem.clear()
                    stack[0].remove(elem)
                    in_child = 0
            if not chunk:
                return


def read_scene(root: Path, name: str, cfg: DictConfig, situations: dict[str, int]) -> Scene:
    path = scene_pattern_path(root, cfg.files, name)
    if not path.is_file():
        raise DataError(f"cvml: scene {name}: file {path} does not exist (data.files={cfg.files})")
    fps = configured_fps(cfg, str(path))
    labelled = bool(cfg.labelled)
    skip_bad = skip_invalid(cfg)
    skip_unknown = flag(cfg, "skip_unknown_situations")
    skips = Skips(str(path))
    non_person_roles = {str(r).lower() for r in cfg.get("non_person_roles") or ()}

    images = None
    if cfg.get("frames_dir"):
        images = numbered_images(scene_pattern_path(root, cfg.frames_dir, name))
    # frame num (0-based) is the image at that position: its number counted from the first image's (gaps kept),
    # or with data.image_numbers=frame the image numbered num
    image_at = images_by_position(images, f"{path}: its frames folder", cfg, first_frame=0) if images else {}
    video = None
    if cfg.get("video"):
        video = scene_pattern_path(root, cfg.video, name)
        if not video.is_file():
            raise DataError(f"cvml: scene {name}: video {video} does not exist (data.video={cfg.video})")

    frames: dict[int, Frame] = {}
    for elem in _parsed_frames(path):
        num = _int_attr(elem, "number", f"{path}: <frame> #{len(frames)}")
        if num in frames and skip_bad:
            skips.add("frames whose number repeats", f"{path}: frame {num}")
            continue
        if num in frames:
            raise DataError(f"{path}: frame {num} appears twice")
        where = f"{path}: frame {num}"
        persons, objects = _persons(elem, where, skips, skip_bad, non_person_roles)
        interactions: dict[tuple[int, int], int] = {}
        groups: dict[int, int] | None = None
        if labelled:
            groups = {}
            for g in elem.iterfind("grouplist/group"):
                _add_group(g, where, persons, objects, situations, skip_unknown, skips, interactions, groups)
        image_path = None
        if images is not None:
            image_path = image_at.get(num)
            if image_path is None:
                skips.add(f"frames without an image in the frames folder ({len(images)} images)", where)
        frames[num] = Frame(
            index=num,
            time=num / fps,
            width=int(cfg.image_width),
            height=int(cfg.image_height),
            panoramic=bool(cfg.panoramic),
            image_path=image_path,
            video_frame=num if video is not None else None,
            persons=[persons[k] for k in sorted(persons)],
            interactions=dict(sorted(interactions.items())),
            groups=groups,
            labelled=labelled,
        )
    skips.log(log)
    kept = [frames[n] for n in sorted(frames)][:: frame_step(cfg, str(path))]
    return Scene(name=name, frames=kept, fps=fps, video_path=video, source=path)


def _int_attr(elem: Element, attr: str, where: str) -> int:
    value = elem.get(attr)
    try:
        if len(value) > 19:  # type: ignore[arg-type]
            raise ValueError("too long")
        number = int(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise DataError(f"{where}: <{elem.tag}> attribute {attr}={excerpt(value)} is not an integer") from None
    if abs(number) > MAX_INTEGER:
        raise DataError(f"{where}: <{elem.tag}> attribute {attr}={excerpt(value)} is too large (at most 2**62)")
    return number


def _persons(frame: Element, where: str, skips: Skips, skip_bad: bool,
             non_person_roles: set[str]) -> tuple[dict[int, Person], set[int]]:
    """The frame's persons by object id, and the ids of its objects that are not people (a role in
    ``data.non_person_roles``: CAVIAR's left luggage, role "leaving object")."""
    persons: dict[int, Person] = {}
    objects: set[int] = set()
    for obj in frame.iterfind("objectlist/object"):
        oid = _int_attr(obj, "id", where)
        record = f"{where} object {oid}"
        role = _best_hypothesis_text(obj, "role")
        if role is not None and role.lower() in non_person_roles:
            skips.add("objects whose role is in data.non_person_roles (not people)", f"{record} ({role})")
            objects.add(oid)
            continue
        if oid in persons and skip_bad:
            skips.add("persons whose track id repeats in the frame", f"{record}: the object id appears twice")
            continue
        if oid in persons:
            raise DataError(f"{record}: the object id appears twice in the frame")
        box = obj.find("box")
        if box is None:
            raise DataError(f"{record}: object has no <box>")
        try:
            xc, yc, w, h = (float(box.get(k)) for k in ("xc", "yc", "w", "h"))  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise DataError(f"{record}: <box> needs numeric xc, yc, w, h, got {excerpt(dict(box.attrib))}") from None
        checked = person_box((xc - w / 2.0, yc - h / 2.0, w, h), record, skips, skip_bad)
        if checked is not None:
            persons[oid] = Person(track_id=oid, box=checked)
    return persons, objects


def _best_hypothesis_text(elem: Element, tag: str) -> str | None:
    """``elem``'s direct <tag> text, else that of its best-scored hypothesis (None: neither)."""
    direct = elem.findtext(tag)
    if direct is not None:
        return direct.strip()
    best, best_score = None, float("-inf")
    for hyp in elem.iterfind("hypothesislist/hypothesis"):
        text = hyp.findtext(tag)
        try:
            score = float(hyp.get("evaluation", "0"))
        except ValueError:
            score = 0.0
        if text is not None and score > best_score:
            best, best_score = text.strip(), score
    return best


def _add_group(group, where, persons, objects, situations, skip_unknown, skips, interactions, groups) -> None:
    gid = _int_attr(group, "id", where)
    record = f"{where} group {gid}"
    text = group.findtext("members")
    try:
        members = sorted({int(m) for m in (text or "").split(",") if m.strip()})
    except ValueError:
        raise DataError(f"{record}: <members> must be a comma list of object ids, got {excerpt(text)}") from None
    situation = _best_hypothesis_text(group, "situation")  # a direct <situation>, else the best hypothesis's
    key = (situation or "").lower()
    if key in situations:
        kind = situations[key]
    elif skip_unknown:
        reason = "group situations not in data.situation_types (pairs kept, without a type)"
        skips.add(reason, f"{record} {excerpt(situation)}")
        kind = NO_TYPE
    else:
        raise DataError(
            f"{record}: situation {excerpt(situation)} is not in data.situation_types (known: {sorted(situations)}); "
            "add it there or set data.skip_unknown_situations=true"
        )
    present = []
    for m in members:
        if m in persons:
            present.append(m)
        elif m not in objects:  # an object that is not a person leaves the group without a word
            skips.add("group members not in the frame's objectlist", f"{record} member {m}")
    for m in present:
        groups.setdefault(m, gid)
    for a, b in combinations(present, 2):
        # A pair in two groups keeps the first group's type unless that one had none.
        if interactions.get((a, b), NO_TYPE) == NO_TYPE:
            interactions[(a, b)] = kind


def source_files(root: Path, names: list[str], cfg: DictConfig) -> list[Path]:
    """Each scene's CVML file and its video where ``data.video`` names one (a frames folder is not listed)."""
    patterns = [cfg.files, *([cfg.video] if cfg.get("video") else [])]
    return [scene_pattern_path(Path(root), pattern, str(name)) for name in names for pattern in patterns]


register("cvml", read_scenes, scene_names, source_files,
         looks_for=lambda cfg: f"CVML files data.files={cfg.files}")
