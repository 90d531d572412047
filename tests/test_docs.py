"""The documentation's links: every relative link of the README, docs/ and the model card names a file of the
checkout, and every #anchor a heading of that file (GitHub's slugs), so moving a section breaks a test, not a
reader's click."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md")), REPO / "pairint/models/pretrained/MODEL_CARD.md"]
# link text may wrap over lines; the target may carry a "title"
LINK = re.compile(r"\[[^\]]*\]\(<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~)")


def _prose(path: Path) -> list[str]:
    """The file's lines outside fenced code blocks, where a bracket is code, not a link."""
    lines, fenced = [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line.strip()):
            fenced = not fenced
        elif not fenced:
            lines.append(line)
    return lines


def link_targets(path: Path) -> list[str]:
    """Every inline link's target, outside code (fences, `spans`) and HTML comments, as GitHub renders them."""
    text = re.sub(r"<!--.*?-->", "", "\n".join(_prose(path)), flags=re.S)
    text = re.sub(r"(`+).*?\1", "", text, flags=re.S)
    return LINK.findall(text)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped (hyphens and underscores kept), spaces to
    hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in _prose(path):
        out.update(re.findall(r"""<a\s+(?:id|name)=["']([^"']+)["']""", line))  # an HTML anchor
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")  # a repeated heading gets -1, -2, ...
    return out


def test_links_are_found_where_github_renders_them(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("A [link that\nwraps](a.md#b) and [one](<c.md> \"title\").\n`[code](no.md)` <!-- [gone](no.md) -->\n"
                   "```\n[fenced](no.md)\n```\n")
    assert link_targets(doc) == ["a.md#b", "c.md"]


def test_slug_follows_github():
    assert slug("ETH/UCY: group detection from positions in metres") == "ethucy-group-detection-from-positions-in-metres"
    assert slug("The demo scenes: why `make train` typed standing as sitting") == \
        "the-demo-scenes-why-make-train-typed-standing-as-sitting"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(doc: Path):
    broken = []
    for target in link_targets(doc):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto: are not checked here (no network)
            continue
        file_part, _, anchor = target.partition("#")
        dest = (REPO / file_part.lstrip("/") if file_part.startswith("/") else doc.parent / file_part).resolve() \
            if file_part else doc
        if not dest.exists():
            broken.append(f"{target}: no file {dest}")
        elif anchor and dest.suffix == ".md" and unquote(anchor) not in anchors(dest):
            broken.append(f"{target}: no heading with anchor #{anchor} in {dest.relative_to(REPO)}")
    assert not broken, f"{doc.relative_to(REPO)}: broken links:\n" + "\n".join(broken)


def test_comments_point_at_files_that_exist():
    """Code and config cite docs/*.md for their figures: each cited file must be there."""
    cited = set()
    for path in [*REPO.glob("pairint/**/*.py"), *REPO.glob("pairint/conf/**/*.yaml"), *REPO.glob("scripts/*.py"),
                 REPO / "Makefile"]:
        cited.update(re.findall(r"docs/[\w\-]+\.md", path.read_text(encoding="utf-8")))
    assert cited, "no code cites docs/ any more: drop this test"
    missing = sorted(c for c in cited if not (REPO / c).exists())
    assert not missing, f"cited but absent: {missing}"
