"""Atomic writes never leave a torn file behind."""

import pytest

from cornerpoint3d.io_utils import atomic_open, atomic_write_text, replaced_directory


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


def test_a_failed_replaced_directory_removes_the_parents_it_made(tmp_path):
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError):
        with replaced_directory(tmp_path / "kept" / "made" / "deeper" / "out") as staging:
            (staging / "a.txt").write_text("x")
            raise RuntimeError("stop")
    assert list((tmp_path / "kept").iterdir()) == []
    with replaced_directory(tmp_path / "kept" / "made" / "out") as staging:  # success keeps them
        (staging / "a.txt").write_text("x")
    assert (tmp_path / "kept" / "made" / "out" / "a.txt").is_file()


def test_a_replaced_directory_flushes_every_file_before_it_is_published(tmp_path, monkeypatch):
    import os

    from cornerpoint3d.io_utils import write_staged_text

    flushed, published = [], []
    fsync, replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (flushed.append(os.readlink(f"/proc/self/fd/{fd}")), fsync(fd)))

    def replace_after_flush(src, dst):
        published.append((os.fspath(dst), sorted(flushed)))
        replace(src, dst)

    monkeypatch.setattr(os, "replace", replace_after_flush)
    out = tmp_path / "out"
    with replaced_directory(out) as staging:
        (staging / "predictions").mkdir()
        for name in ("predictions/000001.txt", "predictions/000002.txt", "metrics.json"):
            write_staged_text(staging / name, name)
        files = sorted(os.path.join(staging, n) for n in ("predictions/000001.txt", "predictions/000002.txt",
                                                            "metrics.json"))
    assert published == [(os.fspath(out), files)]
    assert (out / "predictions" / "000002.txt").read_text() == "predictions/000002.txt"
