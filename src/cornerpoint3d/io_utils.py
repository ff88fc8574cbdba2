"""Atomic file output: nothing already written is ever left half-overwritten.

Every result file, checkpoint and generated frame is written to a temporary
file in the same directory, flushed to disk and renamed over the target, so a
crash or a kill leaves either the old file or the new one, never a torn one.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator, IO, Union

PathLike = Union[str, os.PathLike]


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
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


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
