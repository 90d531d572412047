"""Score `pairint infer`'s groups on PETS 2009 S2L1 View 001 (vtest.avi with its ground-truth boxes) against
pairint's own hand labels of who is together there.

PETS 2009 ships no group labels. These were drawn by eye from the frames (stop 42, 2026-12-25), one interval
per pair, over the CVML file's person ids, and are a development proxy for the outdoor camera of issue #12,
not ground truth:

- persons 11 and 12 walk side by side through every frame both are in (21-361);
- persons 9 and 15 meet at the sign in the middle of the scene (15 walks up to 9 until about frame 30), stand
  facing each other until about frame 155, and walk off together until 15 leaves the view (205);
- every other pair is apart. Nearly all of them are walkers on the scene's crossing paths, who pass or follow
  one another a few metres apart. Persons 3 and 4 (frames 530-600) are the one doubtful case: they cross
  near the camera, one occluding the other, and walk side by side for about two seconds. They are scored as
  apart, and once more as together (``--lenient``).

A pair-frame is a frame in which both persons of a pair are present. Pair precision, recall and F1 count
the pair-frames called together (frames.jsonl's ``together``) against the labels above; the pairs called
together most are listed with their counts. Type accuracy is issue #13's: over the pair-frames labelled
walking or standing together (11-12 walking throughout; 9-15 standing in frames 30-154, walking in 160-205,
the five frames between untyped) that the run called together and typed, the share typed right.

    .venv/bin/pairint infer input=../shared/data/pets2009/vtest.avi \
        boxes=../shared/data/pets2009/PETS2009-S2L1.xml out=runs/pets write_video=false
    python scripts/pets_groups.py runs/pets/frames.jsonl [--lenient]
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

USAGE = "usage: python scripts/pets_groups.py FRAMES_JSONL [--lenient]"

# (person a, person b): (first frame, last frame) together, inclusive; the CVML file's ids
TOGETHER: dict[tuple[int, int], tuple[int, int]] = {(11, 12): (21, 361), (9, 15): (30, 205)}
DOUBTFUL: dict[tuple[int, int], tuple[int, int]] = {(3, 4): (530, 600)}
# (pair): [(first frame, last frame, type)], the interaction types of the labelled-together frames
TYPES: dict[tuple[int, int], list[tuple[int, int, str]]] = {
    (11, 12): [(21, 361, "walking")], (9, 15): [(30, 154, "standing"), (160, 205, "walking")]}


class FramesError(ValueError):
    """A frames file that is not `pairint infer`'s, named with its line."""


def labelled_together(pair: tuple[int, int], frame: int, lenient: bool = False) -> bool:
    spans = [TOGETHER.get(pair)] + ([DOUBTFUL.get(pair)] if lenient else [])
    return any(s is not None and s[0] <= frame <= s[1] for s in spans)


def labelled_type(pair: tuple[int, int], frame: int) -> str | None:
    return next((kind for lo, hi, kind in TYPES.get(pair, ()) if lo <= frame <= hi), None)


def score(frames_jsonl: Path, lenient: bool = False) -> dict:
    """Pair-frame precision / recall / F1 of the ``together`` calls in ``frames_jsonl`` against the labels,
    and the pairs called together most (``called``: pair -> pair-frames)."""
    tp = fp = fn = 0
    typed = typed_right = 0
    called: Counter = Counter()
    n_frames = 0
    with open(frames_jsonl, encoding="utf-8") as fh:
        for line_no, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
                frame = int(record["frame"])
                pairs = [(tuple(sorted(int(i) for i in p["ids"])), bool(p["together"]), p.get("type"))
                         for p in record["pairs"]]
            except (ValueError, KeyError, TypeError) as exc:
                raise FramesError(f"{frames_jsonl}:{line_no}: not a frames.jsonl record of `pairint infer` ({exc})") from None
            n_frames += 1
            for pair, together, kind in pairs:
                truth = labelled_together(pair, frame, lenient)
                truth_kind = labelled_type(pair, frame)
                if together and kind is not None and truth_kind is not None:
                    typed += 1
                    typed_right += kind == truth_kind
                tp += together and truth
                fp += together and not truth
                fn += truth and not together
                if together:
                    called[pair] += 1
    if n_frames == 0:
        raise FramesError(f"{frames_jsonl}: no frame records")
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"frames": n_frames, "true_positives": tp, "false_positives": fp, "false_negatives": fn,
            "pair_precision": precision, "pair_recall": recall, "pair_f1": f1,
            "typed": typed, "type_accuracy": typed_right / typed if typed else 0.0,
            "called": {f"{a}-{b}": n for (a, b), n in called.most_common()}}


def main(argv: list[str]) -> int:
    if any(a in ("-h", "--help") for a in argv):
        print(f"{USAGE}\n\n{__doc__}")
        return 0
    lenient = "--lenient" in argv
    paths = [a for a in argv if a != "--lenient"]
    if len(paths) != 1:
        print(USAGE, file=sys.stderr)
        return 2
    path = Path(paths[0])
    try:
        if not path.is_file():
            raise FramesError(f"{path}: no such file (a frames.jsonl written by `pairint infer`)")
        result = score(path, lenient)
    except UnicodeDecodeError as exc:  # a binary file given by mistake
        print(f"pets_groups.py: error: {path}: not UTF-8 text ({exc.reason} at byte {exc.start})", file=sys.stderr)
        return 2
    except (FramesError, OSError) as exc:
        print(f"pets_groups.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"{path}: {result['frames']} frames, labels {'lenient (3-4 together)' if lenient else 'strict'}")
    print(f"pair precision {result['pair_precision']:.3f}  recall {result['pair_recall']:.3f}  "
          f"F1 {result['pair_f1']:.3f}  (tp {result['true_positives']}, fp {result['false_positives']}, "
          f"fn {result['false_negatives']})")
    print(f"type accuracy {result['type_accuracy']:.3f} over {result['typed']} labelled, typed pair-frames")
    print("called together (pair-frames): " + ", ".join(f"{k} {v}" for k, v in list(result["called"].items())[:12]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
