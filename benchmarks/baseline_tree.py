"""A baseline revision checked out beside the working tree, for benchmarks that time both."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def worktree(revision: Optional[str], prefix: str = "baseline_") -> Iterator[Optional[Path]]:
    """A detached git worktree of ``revision`` in a temporary folder, removed afterwards with the
    folder (``None`` for no revision: nothing is checked out)."""
    if revision is None:
        yield None
        return
    path = Path(tempfile.mkdtemp(prefix=prefix)) / "tree"
    try:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), revision],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        yield path
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)], check=False)
        shutil.rmtree(path.parent, ignore_errors=True)
