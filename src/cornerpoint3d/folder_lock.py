"""One writer per output folder: an exclusive advisory lock, released by the kernel at exit.

``train`` (its run folder), ``test --out``, ``sim generate --out`` and ``study run --out``
each hold the lock of their folder while they write it; a second command on the same folder
fails at once with an :class:`~cornerpoint3d.errors.InputError` naming the holder's PID
(one line from the command line, exit status 1) instead of interleaving its files.

The lock is ``fcntl.flock`` on the file ``.<folder name>.lock`` beside the folder (in its
parent): the folder itself may be replaced as a whole (``test`` writes a new one and renames
it over the old) or removed (a new run that fails before its first checkpoint), and a lock
file inside would go with it. The kernel releases a ``flock`` when the last descriptor of it
closes, so a killed holder (even by SIGKILL) never leaves a stale lock; the file stays, holding
the last holder's PID. Processes forked by the holder (data-loader workers) share its lock
until they exit. Under ``torchrun`` only rank 0 takes it (the other ranks write nothing).
Where ``fcntl`` is missing (not POSIX) nothing is locked.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator, Optional, Union

from cornerpoint3d.errors import InputError

try:
    import fcntl
except ImportError:  # not POSIX: no advisory locks
    fcntl = None  # type: ignore[assignment]

PathLike = Union[str, "os.PathLike[str]"]

#: the kernel's table of the file locks held now (Linux; :func:`lock_holder`)
LOCKS_TABLE = Path("/proc/locks")


class FolderBusy(InputError):
    """Another process holds the lock of the folder this command would write."""


def lock_path(folder: PathLike) -> Path:
    """The lock file of ``folder``: ``.<name>.lock`` in its parent."""
    folder = Path(os.path.abspath(folder))
    return folder.parent / f".{folder.name}.lock"


def _holder(fd: int) -> Optional[int]:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except OSError:
        return None


def lock_holder(folder: PathLike) -> Optional[int]:
    """The process holding ``folder``'s lock now, ``None`` where none does; never takes the lock.

    On Linux ``/proc/locks`` (:data:`LOCKS_TABLE`) names the holder of the ``flock`` on the lock
    file's inode (the process that took it: a holder's forked workers share its lock). Elsewhere
    the PID the lock file names, while a process of that PID lives (a reused PID may pass for it).
    """
    path = lock_path(folder)
    try:
        st = os.stat(path)
    except OSError:
        return None
    try:
        table = LOCKS_TABLE.read_text(encoding="ascii", errors="replace")
    except OSError:
        table = None
    if table is not None:
        device = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}"
        held = {}  # "<major>:<minor>" -> pid of the flocks on an inode of this number
        for line in table.splitlines():
            fields = line.split()  # "1: FLOCK ADVISORY WRITE <pid> <major>:<minor>:<inode> 0 EOF" ("->": a waiter)
            if len(fields) >= 6 and fields[1] == "FLOCK" and fields[4].isdigit():
                dev, _, ino = fields[5].rpartition(":")
                if ino == str(st.st_ino):
                    held[dev] = int(fields[4])
        # a stacked file system (overlayfs) may report another device than stat does
        return held.get(device, next(iter(held.values())) if len(held) == 1 else None)
    try:
        text = path.read_text(encoding="ascii", errors="replace").strip()
    except OSError:
        return None
    if not text.isdigit():
        return None
    try:
        os.kill(int(text), 0)
    except ProcessLookupError:
        return None
    except OSError:
        pass  # it lives, under another user
    return int(text)


def _is_other_rank() -> bool:
    """True in a ``torchrun`` process other than rank 0 (it writes nothing of the run's)."""
    rank = os.environ.get("RANK")
    return rank is not None and rank.strip() not in ("", "0")


@contextlib.contextmanager
def hold_folder(folder: PathLike, what: str = "folder") -> Iterator[None]:
    """Hold the exclusive lock of ``folder`` (creating its parent) while the block runs.

    Raises:
        FolderBusy: another process holds it; the message names that process's PID and
            ``what`` the folder is (``run folder``, ``test output``, ...).
    """
    if fcntl is None or _is_other_rank():
        yield
        return
    path = lock_path(folder)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError as e:
        raise InputError(f"cannot create the lock file beside the {what} ({e.strerror}); choose a folder "
                         "whose parent you can write", path) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder(fd)
            who = f"process {pid}" if pid is not None else "another process"
            raise FolderBusy(f"{who} is writing this {what} (lock {path.name} held); wait for it to end "
                             "or choose another folder", folder) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield
    finally:
        os.close(fd)  # releases the lock
