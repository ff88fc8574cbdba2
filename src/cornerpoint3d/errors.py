"""User-facing errors.

Every problem caused by the user's input (a malformed file, a bad config key,
an unknown domain) is raised as an :class:`InputError`. The CLI turns it into a
one-line message and exit status 1; nothing else should escape as a traceback.
"""

from __future__ import annotations

import re
from os import PathLike
from typing import Optional, Union

PathType = Union[str, "PathLike[str]"]


class InputError(Exception):
    """Bad user input, located as precisely as possible.

    Args:
        message: what is wrong, in words a user understands.
        path: the file the problem is in, if any.
        line: the 1-based line number in ``path``, if known.
    """

    def __init__(self, message: str, path: Optional[PathType] = None, line: Optional[int] = None):
        if path is None and line is None:
            message = _unwrap_worker_message(message)
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path + (f":{self.line}" if self.line is not None else "") + ": "
        return where + self.message


#: The last traceback line of an InputError (or subclass) raised in a DataLoader worker.
_WORKER_LAST_LINE = re.compile(r"^cornerpoint3d\.[\w.]+: (.+)$")


def _unwrap_worker_message(message: str) -> str:
    """The original one-line message of an error re-raised from a DataLoader worker.

    torch re-creates an exception raised in a worker process as
    ``type(error)("Caught X in DataLoader worker process N. Original Traceback
    ...")``; the user needs the last line only (``FILE:LINE: what is wrong``).
    Any other message is returned unchanged.
    """
    if not message.startswith("Caught ") or "Original Traceback" not in message:
        return message
    for line in reversed(message.strip().splitlines()):
        match = _WORKER_LAST_LINE.match(line.strip())
        if match:
            return match.group(1)
    return message


class ConfigError(InputError):
    """A config file (YAML) has an unknown key, a wrong type or a bad value."""


class MissingDependencyError(InputError):
    """An optional dependency (spconv, nuscenes-devkit, ...) is not installed."""


class DiskFullError(InputError):
    """A write failed for want of space (``ENOSPC``) or quota (``EDQUOT``); names the file.

    What was written before stays as it was: every result file is written atomically
    (:mod:`cornerpoint3d.io_utils`), so a failed write leaves the earlier file, never a torn one.
    """
