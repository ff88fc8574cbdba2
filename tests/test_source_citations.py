"""Every reference in the code names a document in the repository or a public source.

A comment or docstring may cite the paper's sections, a public repository's file at a
commit (OpenPCDet, ST3D, the released EdgeHead code, the KITTI devkit) or the project's
own pages under ``docs/``; never notes kept outside the repository, which a reader of
the code cannot open.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, List

ROOT = Path(__file__).resolve().parents[1]
#: where the product's code, configs and scripts live
SCANNED = ("src", "configs", "benchmarks", ".ci", "Makefile")
TEXT_SUFFIXES = {".py", ".yaml", ".yml", ".md", ".txt", ".toml", ".cfg", ".json", ".sh", ""}

#: phrases that point at documents outside the repository (written with character classes so
#: that this list does not match itself)
OUTSIDE_DOCUMENTS = re.compile("|".join([
    r"\bteam contrac[t]s?\b",
    r"\bcontract [0-9]",
    r"\bpeers?'?s?'? fact[s]?\b",
    r"\.\./[s]hared\b",
    r"\b[s]hared/(?:reference|paper|data|DESIGN)",
    r"\breferenc[e]/[\w.-]+\.md\b",
    r"\bDESIG[N]\.md\b",
    r"\bedgehead_release[d]_code\b",
    r"\bpeer_fact[s]\b",
    r"\[OPCD\]",
    r"\bCEO\b",
    r"\bissue #\d+",
]), re.IGNORECASE)

#: files whose offending lines are still to be rewritten; each must still offend (a clean one
#: leaves this list) and none may gain a new offending line
STILL_TO_REWRITE: Dict[str, int] = {}


def _scanned_files() -> List[Path]:
    files: List[Path] = []
    for name in SCANNED:
        top = ROOT / name
        if top.is_file():
            files.append(top)
            continue
        for path in sorted(top.rglob("*")):
            parts = set(path.relative_to(ROOT).parts)
            if (path.is_file() and path.suffix in TEXT_SUFFIXES and "__pycache__" not in parts
                    and not any(p.endswith(".egg-info") for p in parts)):
                files.append(path)
    return files


def offending_lines(text: str) -> List[str]:
    """The lines of ``text`` that cite a document outside the repository."""
    return [line.strip() for line in text.splitlines() if OUTSIDE_DOCUMENTS.search(line)]


def test_the_pattern_catches_what_it_is_for():
    assert offending_lines("x  # the calib of team " + "contract 1") != []
    assert offending_lines('"""see ``' + "reference" + "/edgehead_" + 'released_code.md`` section 4"""') != []
    assert offending_lines("# (peers' facts section 3)") != []
    assert offending_lines("Checks (peer " + "facts): a car") != []
    assert offending_lines("# .." + "/" + "shared" + "/reference: notes") != []
    assert offending_lines("(see " + "DESIGN" + ".md, models/ops)") != []
    assert offending_lines("# OpenPCDet tools/cfgs/kitti_models/second.yaml at commit 8caccce") == []
    assert offending_lines("Determinism contract: the same seed gives the same weights") == []
    assert offending_lines("the paper's Section 3.1 (docs/evaluator.md)") == []


def test_no_reference_to_documents_outside_the_repository():
    found: Dict[str, List[str]] = {}
    for path in _scanned_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        lines = offending_lines(text)
        if lines:
            found[path.relative_to(ROOT).as_posix()] = lines
    new = {p: lines for p, lines in found.items() if len(lines) > STILL_TO_REWRITE.get(p, 0)}
    assert not new, "cite the paper, a public source at a commit or docs/ instead:\n" + "\n".join(
        f"{p}: {line}" for p, lines in new.items() for line in lines)
    clean = sorted(set(STILL_TO_REWRITE) - set(found))
    assert not clean, f"no longer offending, remove from STILL_TO_REWRITE: {clean}"
