"""Atomic file output: nothing already written is ever left half-overwritten.

Every result file, checkpoint and generated frame is written to a temporary
file in the same directory, flushed to disk and renamed over the target, so a
crash or a kill leaves either the old file or the new one, never a torn one.
The files get the permissions a plain ``open`` would give (``0666`` less the
umask), not ``mkstemp``'s private ``0600``. A whole output folder can be
written the same way (:func:`replaced_directory`), holding the folder's lock
(:mod:`cornerpoint3d.folder_lock`). The temporaries are hidden, ``.NAME.XXXXXXXX.tmp``;
the next writer of the folder removes those a kill left (:func:`remove_temporaries`).
A full disk is a one-line :class:`~cornerpoint3d.errors.DiskFullError` naming the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator, IO, List, Optional, Union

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


#: ``errno`` values of a write that failed for want of space or quota.
_NO_SPACE = frozenset(code for code in (getattr(errno, "ENOSPC", None), getattr(errno, "EDQUOT", None)) if code)


def is_disk_full(error: BaseException) -> bool:
    """Whether ``error`` is an ``OSError`` saying the disk (or the quota) is full."""
    return isinstance(error, OSError) and error.errno in _NO_SPACE


@contextlib.contextmanager
def disk_full_as_input_error(path: PathLike) -> Iterator[None]:
    """Turn a full disk (``ENOSPC``/``EDQUOT``) inside the block into a one-line
    :class:`~cornerpoint3d.errors.DiskFullError` naming ``path`` (other errors pass unchanged)."""
    from cornerpoint3d.errors import DiskFullError

    try:
        yield
    except OSError as e:
        if not is_disk_full(e):
            raise
        where = e.filename if isinstance(e.filename, str) else os.fspath(path)
        raise DiskFullError("no space left on device (the earlier output is kept; free some space and "
                            "rerun the same command)", where) from None


@contextlib.contextmanager
def atomic_open(path: PathLike, mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    if "r" in mode or "a" in mode or "+" in mode:
        raise ValueError(f"atomic_open only writes whole files, got mode {mode!r}")
    path = Path(path)
    with disk_full_as_input_error(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            _honour_umask(tmp, 0o666)
            with os.fdopen(fd, mode, **kwargs) as f:
                yield f
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException as e:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            if is_disk_full(e):  # the file being written, not a name an inner call gave
                e.filename = os.fspath(path)
            raise


@contextlib.contextmanager
def replaced_directory(path: PathLike) -> Iterator[Path]:
    """A new empty sibling folder to write into; on success it replaces ``path`` as a whole.

    What ``path`` held before (an earlier run's files) is gone afterwards, never
    mixed with the new files. Every file of the new folder is flushed to disk before it
    replaces ``path``, so its files may be written plainly (:func:`write_staged_text`): no
    reader ever sees the folder before they are whole. On an exception the new folder is removed and
    ``path`` is left as it was (or absent, if it was), and so are its parents: the
    folders this call created for it are removed again (:func:`_remove_created`).
    """
    from cornerpoint3d.folder_lock import lock_path

    path = Path(path)
    created = absent_ancestors(path)
    try:
        with _replaced_directory(path) as tmp:
            yield tmp
    except BaseException:
        _remove_created(created, lock_path(path))
        raise


def absent_ancestors(path: PathLike) -> List[Path]:
    """The ancestors of ``path`` that do not exist yet, nearest first."""
    out: List[Path] = []
    parent = Path(os.path.abspath(path)).parent
    while not parent.exists() and parent != parent.parent:
        out.append(parent)
        parent = parent.parent
    return out


def _remove_created(created: List[Path], lock: Path) -> None:
    """Remove the folders ``created`` (nearest first) for a write that failed, with the lock file it
    left in the nearest; a folder that holds anything else (another writer's file) stays."""
    if not created:
        return
    if lock.parent == created[0]:
        lock.unlink(missing_ok=True)
    for folder in created:
        try:
            folder.rmdir()
        except OSError:
            return


@contextlib.contextmanager
def _replaced_directory(path: Path) -> Iterator[Path]:
    """:func:`replaced_directory` without the removal of the parents it created."""
    from cornerpoint3d.errors import DiskFullError
    from cornerpoint3d.folder_lock import hold_folder

    path.parent.mkdir(parents=True, exist_ok=True)
    with hold_folder(path, "output folder"), disk_full_as_input_error(path):
        remove_temporaries(path.parent, of=path.name)  # a killed writer's new folder, or its .old
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
        try:
            _honour_umask(tmp, 0o777)
            yield tmp
            _flush_files(tmp)
        except BaseException as e:
            shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(e, DiskFullError) and e.path and Path(e.path).is_relative_to(tmp):
                raise DiskFullError(e.message, path / Path(e.path).relative_to(tmp)) from None  # as the user named it
            raise
        old = tmp.with_name(tmp.name + ".old")
        if path.exists():
            os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)


#: The temporaries :func:`atomic_open` and :func:`replaced_directory` name ``.NAME.XXXXXXXX.tmp``
#: (``tempfile``'s random characters), and ``.NAME.XXXXXXXX.tmp.old`` for a replaced folder.
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]+\.tmp(\.old)?$")


def is_temporary(name: str) -> bool:
    """Whether ``name`` is one of the temporaries an atomic write makes (never a result)."""
    return _TEMPORARY.match(name) is not None


def remove_temporaries(folder: PathLike, of: Optional[str] = None) -> int:
    """Delete the temporaries a killed atomic write left in ``folder`` (files and folders; ``of``:
    only those of the file or folder named so). Call it while holding the folder's lock
    (:mod:`cornerpoint3d.folder_lock`), so no writer's temporary is in use. Returns the count."""
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    removed = 0
    for entry in folder.iterdir():
        match = _TEMPORARY.match(entry.name)
        if match is None or (of is not None and match.group("name") != of):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed += 1
    return removed


def _flush_files(folder: Path) -> None:
    """``fsync`` every file under ``folder``."""
    for root, _, files in os.walk(folder):
        for name in files:
            fd = os.open(os.path.join(root, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def write_staged_text(path: PathLike, text: str) -> None:
    """Write ``text`` to ``path`` in place, for a file of a folder that :func:`replaced_directory`
    publishes as a whole (which flushes it to disk first): no temporary sibling and no flush of
    its own, which for a test's few hundred frame files cost more than their writing."""
    with disk_full_as_input_error(path), open(path, "w", encoding="utf-8") as f:
        f.write(text)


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
