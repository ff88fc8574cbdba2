"""benchmarks/baseline_tree.py: a baseline revision beside the working tree, and nothing left after."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from baseline_tree import worktree  # noqa: E402

needs_git = pytest.mark.skipif(subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"],
                                              capture_output=True).returncode != 0, reason="not a git checkout")


@needs_git
def test_the_worktree_and_its_folder_are_gone_afterwards():
    with worktree("HEAD", prefix="cp3d_test_tree_") as path:
        assert (path / "src" / "cornerpoint3d").is_dir()
        folder = path.parent
    assert not folder.exists()
    listed = subprocess.run(["git", "-C", str(ROOT), "worktree", "list"], capture_output=True, text=True).stdout
    assert str(folder) not in listed


@needs_git
def test_an_unknown_revision_fails_and_leaves_nothing(tmp_path, monkeypatch):
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(subprocess.CalledProcessError):
        with worktree("no-such-revision-xyz", prefix="cp3d_test_tree_"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_no_revision_checks_out_nothing():
    with worktree(None) as path:
        assert path is None
