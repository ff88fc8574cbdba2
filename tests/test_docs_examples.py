"""The runnable example at the top of every manual page (docs/*.md) is made of real commands.

Each page starts with a shell block a user pastes into a fresh clone. This test reads that
first block, parses every ``cornerpoint3d ...`` invocation in it with the command line's own
parser (so an unknown command, sub-command or flag, a missing required flag or a bad value
fails here) and checks that every repository file it names (a checkpoint, a config, a test
fixture) exists. It runs none of the commands.
"""

from __future__ import annotations

import argparse
import glob
import re
import shlex
from pathlib import Path
from typing import Dict, Iterator, List, Tuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: the pages of the manual, each with a runnable example on top
PAGES = ("evaluator", "simulator", "data", "detectors", "training", "predict", "studies", "reproducing",
         "performance", "commands")
#: pages that describe the code rather than a task, with no example to paste
NO_EXAMPLE = ("architecture",)
#: every page checked: the ones above and any other page of docs/ (not docs/results/, which is generated)
CHECKED = sorted(set(PAGES) | {p.stem for p in DOCS.glob("*.md")} - set(NO_EXAMPLE))
#: folders of the repository that an example may name
REPO_FOLDERS = ("checkpoints/", "configs/", "tests/", "src/", "benchmarks/")
#: shell tokens that end one command
SEPARATORS = {"|", "||", "&&", ";", "&", ">", ">>", "<", "2>", "2>&1"}


def build_parser(argv: List[str]) -> argparse.ArgumentParser:
    """The ``cornerpoint3d`` parser with ``argv``'s command loaded (the one import of the CLI)."""
    from cornerpoint3d.commands.main import build_parser as cli_build_parser

    return cli_build_parser(argv)


def first_shell_block(text: str) -> str:
    """The body of the page's first fenced block; it must be a ``sh`` block."""
    m = re.search(r"^```(\w*)\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL)
    assert m is not None, "the page has no code block"
    assert m.group(1) == "sh", f"the first code block is {m.group(1) or 'untyped'!r}, not a sh block"
    return m.group(2)


def _shell_lines(block: str) -> Iterator[str]:
    """Logical lines (continuations joined), here-documents left out."""
    lines = block.replace("\\\n", " ").splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        heredoc = re.search(r"<<-?\s*'?\"?(\w+)", line)
        yield line
        i += 1
        if heredoc:
            while i < len(lines) and lines[i].strip() != heredoc.group(1):
                i += 1
            i += 1


def commands_of(block: str) -> Tuple[List[List[str]], Dict[str, str]]:
    """The ``cornerpoint3d`` argument lists of a shell block and its ``NAME=value`` assignments."""
    variables: Dict[str, str] = {}
    found: List[List[str]] = []
    for line in _shell_lines(block):
        lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
        lexer.whitespace_split = True
        lexer.commenters = "#"
        tokens = list(lexer)
        command: List[str] = []
        for tok in tokens + [";"]:
            if tok in SEPARATORS or set(tok) <= set("|&;<>"):
                if command and command[0] == "cornerpoint3d":
                    found.append(command[1:])
                elif len(command) == 1 and re.fullmatch(r"[A-Za-z_]\w*=\S*", command[0]):
                    name, value = command[0].split("=", 1)
                    variables[name] = value
                command = []
            else:
                command.append(tok)
    return found, variables


def _expand(token: str, variables: Dict[str, str]) -> str:
    return re.sub(r"\$\{?(\w+)\}?", lambda m: variables.get(m.group(1), m.group(0)), token)


def _parse(argv: List[str]) -> None:
    """Parse like the command line does; ``--help`` / ``--version`` exit 0, anything else is an error."""
    try:
        build_parser(argv).parse_args(argv)
    except SystemExit as e:
        if e.code not in (0, None):
            raise AssertionError(f"`cornerpoint3d {' '.join(argv)}` does not parse (exit {e.code})") from None


def _missing_repo_files(argv: List[str]) -> List[str]:
    """The repository paths (``checkpoints/...``, ``configs/...``, ...) an argument list names that do not exist."""
    parts = [part for token in argv for part in token.split("=") if part.startswith(REPO_FOLDERS)]
    return [part for part in parts if not glob.glob(str(ROOT / part))]


@pytest.mark.parametrize("page", CHECKED)
def test_first_block_is_real_commands_on_real_files(page, capsys):
    block = first_shell_block((DOCS / f"{page}.md").read_text(encoding="utf-8"))
    commands, variables = commands_of(block)
    assert commands, f"docs/{page}.md: the first block runs no cornerpoint3d command"
    for argv in commands:
        argv = [_expand(t, variables) for t in argv]
        _parse(argv)
        missing = _missing_repo_files(argv)
        assert not missing, f"docs/{page}.md names {missing}, not in the repository"
    capsys.readouterr()  # the --help output of commands.md's example


def test_the_checker_catches_a_wrong_flag_and_a_missing_file():
    commands, variables = commands_of("EX=configs/x\ncornerpoint3d eval --gt a --pred b --bogus 1 | head\n"
                                      "cornerpoint3d sim generate --domain kitti --frames 2 --out o \\\n  --seed 1\n")
    assert commands == [["eval", "--gt", "a", "--pred", "b", "--bogus", "1"],
                        ["sim", "generate", "--domain", "kitti", "--frames", "2", "--out", "o", "--seed", "1"]]
    assert variables == {"EX": "configs/x"}
    with pytest.raises(AssertionError, match="does not parse"):
        _parse(commands[0])
    _parse(commands[1])
    with pytest.raises(AssertionError, match="does not parse"):
        _parse(["train", "configs/cpu/centerpoint_sim-waymo.yaml"])  # --out is required
    assert _missing_repo_files(["test", "--ckpt", "checkpoints/no_such_model.pt", "--set", "x=configs/cpu"]) == \
        ["checkpoints/no_such_model.pt"]
    assert _missing_repo_files(["eval", "--gt", "src/cornerpoint3d/examples/kitti_small/label_2"]) == []
    here = commands_of("cat > f <<'EOF'\ncornerpoint3d nothing --here\nEOF\ncornerpoint3d demo --skip-models\n")[0]
    assert here == [["demo", "--skip-models"]]


def test_every_page_of_the_manual_is_there():
    assert [p for p in PAGES if not (DOCS / f"{p}.md").is_file()] == []
