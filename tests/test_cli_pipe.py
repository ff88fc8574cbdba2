"""A command whose output reader goes away (``cornerpoint3d study status DIR | head -3``) ends quietly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: a `cornerpoint3d study list` whose body prints 200,000 lines, or breaks a pipe of its own
FLOOD = """
import sys
import cornerpoint3d.commands.study as study

def body(args):
    if sys.argv[1] == "own-pipe":
        raise BrokenPipeError(32, "a worker's pipe")
    for i in range(200000):
        print(f"line {i}")
    return 0

study.run = body
from cornerpoint3d.commands.main import main
raise SystemExit(main(["study", "list", "spec.yaml", "--out", "out"]))
"""


def _run(tmp_path: Path, mode: str, read_one: bool):
    script = tmp_path / "flood.py"
    script.write_text(FLOOD)
    proc = subprocess.Popen([sys.executable, str(script), mode], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONPATH=str(ROOT / "src")))
    if read_one:
        proc.stdout.readline()
        proc.stdout.close()  # the reader goes away, as `head -1` does
        out = b""
    else:
        out = proc.stdout.read()
    err = proc.stderr.read().decode()
    return proc.wait(timeout=300), out, err


def test_a_reader_that_goes_away_ends_the_command_without_a_traceback(tmp_path):
    code, _, err = _run(tmp_path, "flood", read_one=True)
    assert code == 1 and err == ""


def test_another_broken_pipe_is_still_an_error(tmp_path):
    code, out, err = _run(tmp_path, "own-pipe", read_one=False)
    assert code != 0 and "BrokenPipeError" in err and "a worker's pipe" in err
