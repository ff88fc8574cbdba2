"""Every relative link of the front page, the changelog and the manual names a path in the repository."""

from __future__ import annotations

import re
from pathlib import Path
from typing import List

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", *(ROOT / "docs").rglob("*.md")])

#: ``[text](target)`` and ``![alt](target "title")``; ``[label]: target`` reference definitions
_INLINE = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REFERENCE = re.compile(r"(?m)^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)")
_CODE = re.compile(r"(?ms)^ {0,3}(```|~~~).*?^ {0,3}\1[^\n]*$|`[^`\n]+`")


def relative_links(text: str) -> List[str]:
    """The link targets of Markdown ``text`` that are paths (no scheme, no bare ``#anchor``),
    outside code blocks and code spans, without their ``#anchor``."""
    text = _CODE.sub("", text)
    targets = _INLINE.findall(text) + _REFERENCE.findall(text)
    return [t.split("#", 1)[0] for t in targets
            if not re.match(r"[a-zA-Z][a-zA-Z0-9+.-]*:", t) and not t.startswith("#")]


def test_links_are_found_as_a_reader_sees_them():
    text = ("[a](docs/a.md) ![p](fig.png \"title\") [web](https://x.org/y) [top](#quickstart) [s](b.md#part)\n"
            "`[not](in-code.md)`\n```\n[nor](in-block.md)\n```\n[ref]: ref.md\n")
    assert relative_links(text) == ["docs/a.md", "fig.png", "b.md", "ref.md"]


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_relative_link_resolves_to_a_path_in_the_repository(page: Path):
    missing = []
    for target in relative_links(page.read_text(encoding="utf-8")):
        path = (page.parent / target).resolve()
        if not path.exists() or ROOT not in (path, *path.parents):
            missing.append(target)
    assert not missing, f"{page.relative_to(ROOT)} links to what the repository lacks: {', '.join(missing)}"
