"""Atomic writes never leave a torn file behind."""

import pytest

from cornerpoint3d.io_utils import atomic_open, atomic_write_text


def test_atomic_write_replaces_whole_file(tmp_path):
    p = tmp_path / "a" / "out.txt"
    atomic_write_text(p, "first")
    atomic_write_text(p, "second")
    assert p.read_text() == "second"
    assert [q.name for q in p.parent.iterdir()] == ["out.txt"]


def test_failed_write_keeps_old_content(tmp_path):
    p = tmp_path / "out.txt"
    atomic_write_text(p, "old")
    with pytest.raises(RuntimeError):
        with atomic_open(p, "w") as f:
            f.write("half")
            raise RuntimeError("crash")
    assert p.read_text() == "old"
    assert len(list(tmp_path.iterdir())) == 1
