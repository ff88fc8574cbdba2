"""User-facing errors.

Every problem caused by the user's input (a malformed file, a bad config key,
an unknown domain) is raised as an :class:`InputError`. The CLI turns it into a
one-line message and exit status 1; nothing else should escape as a traceback.
"""

from __future__ import annotations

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
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path + (f":{self.line}" if self.line is not None else "") + ": "
        return where + self.message


class ConfigError(InputError):
    """A config file (YAML) has an unknown key, a wrong type or a bad value."""


class MissingDependencyError(InputError):
    """An optional dependency (spconv, nuscenes-devkit, ...) is not installed."""
