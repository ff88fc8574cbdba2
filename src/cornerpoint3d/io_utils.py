"""Atomic file output: nothing already written is ever left half-overwritten.

Every result file, checkpoint and generated frame is written to a temporary
file in the same directory, flushed to disk and renamed over the target, so a
crash or a kill leaves either the old file or the new one, never a torn one.
The files get the permissions a plain ``open`` would give (``0666`` less the
umask), not ``mkstemp``'s private ``0600``. A whole output folder can be
written the same way (:func:`replaced_directory`).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator, IO, Optional, Union

PathLike = Union[str, os.PathLike]


def current_umask() -> int:
    """The process umask (read without changing it where ``/proc`` allows)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _honour_umask(path: PathLike, full_mode: int) -> None:
    """Give ``path`` (made private by ``mkstemp``/``mkdtemp``) the mode ``full_mode`` less the umask."""
    os.chmod(path, full_mode & ~current_umask())


@contextlib.contextmanager
def atomic_open(path: PathLike, mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    if "r" in mode or "a" in mode or "+" in mode:
        raise ValueError(f"atomic_open only writes whole files, got mode {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        _honour_umask(tmp, 0o666)
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def replaced_directory(path: PathLike) -> Iterator[Path]:
    """A new empty sibling folder to write into; on success it replaces ``path`` as a whole.

    What ``path`` held before (an earlier run's files) is gone afterwards, never
    mixed with the new files. On an exception the new folder is removed and
    ``path`` is left as it was (or absent, if it was).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        _honour_umask(tmp, 0o777)
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = tmp.with_name(tmp.name + ".old")
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def atomic_write_text(path: PathLike, text: str) -> None:
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(text)


def atomic_write_bytes(path: PathLike, data: bytes) -> None:
    with atomic_open(path, "wb") as f:
        f.write(data)


def atomic_write_json(path: PathLike, obj: Any, indent: int = 2) -> None:
    atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=False) + "\n")


def atomic_save_with(path: PathLike, writer: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` atomically through ``writer(file_object)`` (e.g. ``torch.save``)."""
    with atomic_open(path, "wb") as f:
        writer(f)


def check_output_file(path: Optional[PathLike], flag: str) -> None:
    """Refuse, before any work, an output file path that names a folder.

    An existing directory, or a path ending in ``/`` (which ``Path`` would
    silently drop), is an :class:`~cornerpoint3d.errors.InputError` naming ``flag``.
    """
    from cornerpoint3d.errors import InputError

    if path is None:
        return
    text = os.fspath(path)
    if text.endswith(("/", os.sep)):
        raise InputError(f"{flag} must name a file, not a folder (it ends with '/')", text)
    if Path(text).is_dir():
        raise InputError(f"{flag} names an existing folder; give a file path", text)


def read_bytes_file(path: PathLike, what: str = "file") -> bytes:
    """The bytes of ``path``; a missing or unreadable file is an :class:`~cornerpoint3d.errors.InputError`
    naming it as ``what`` (``"point file"``, ``"info pickle"``, ...)."""
    from cornerpoint3d.errors import InputError

    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{what} not found", path) from None
    except OSError as e:
        raise InputError(f"cannot read {what}: {e}", path) from None


def read_text_file(path: PathLike, what: str = "file") -> str:
    """The UTF-8 text of ``path`` (errors as :func:`read_bytes_file`)."""
    from cornerpoint3d.errors import InputError

    data = read_bytes_file(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"cannot read {what}: {e}", path) from None
