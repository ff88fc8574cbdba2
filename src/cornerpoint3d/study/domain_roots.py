"""Where a study's datasets are: ``${NAME}`` in a domain's ``root`` and ``--root NAME=PATH``.

A real dataset lives wherever its user keeps it, so a spec that ships with the project names
its roots through the environment (``root: ${KITTI_ROOT}``, docs/studies.md "Real datasets"),
and ``study list|run|report --root NAME=PATH`` replaces a domain's root outright (the variable
then need not be set). Both are resolved when the spec is read: an unset variable or a
``--root`` naming no domain of the spec is one error naming the file and the key.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence

from cornerpoint3d.errors import InputError

#: ``${NAME}``: an environment variable's name as POSIX shells spell it
_VARIABLE = re.compile(r"\$\{([^}]*)\}")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def expand_root(value: str, key: str, path: Path, environ: Optional[Mapping[str, str]] = None) -> str:
    """``value`` with every ``${NAME}`` replaced by the environment variable ``NAME``.

    Raises:
        InputError: naming ``path`` and ``key``, when a variable is unset (or empty) or a
            ``${...}`` holds no variable name.
    """
    env = os.environ if environ is None else environ

    def replace(match: re.Match) -> str:
        name = match.group(1)
        if not _NAME.match(name):
            raise InputError(f"{key}: ${{{name}}} is not an environment variable name", path)
        if not env.get(name):
            raise InputError(f"{key}: the environment variable {name} is not set (set it to the dataset's folder, "
                             f"or give study --root DOMAIN=PATH)", path)
        return env[name]

    return _VARIABLE.sub(replace, value)


def parse_roots(options: Optional[Sequence[str]]) -> Dict[str, str]:
    """``--root NAME=PATH`` options as ``{NAME: PATH}`` (a name given twice: the last one).

    Raises:
        InputError: an option without ``=``, an empty name or an empty path.
    """
    roots: Dict[str, str] = {}
    for option in options or ():
        name, sep, root = option.partition("=")
        if not sep or not name or not root:
            raise InputError(f"--root {option}: give DOMAIN=PATH, e.g. --root kitti=/data/kitti")
        roots[name] = root
    return roots


def check_root_names(roots: Mapping[str, str], domains: Sequence[str], path: Path) -> None:
    """Refuse a ``--root`` that names no domain of the spec at ``path``."""
    for name in roots:
        if name not in domains:
            raise InputError(f"--root {name}=...: names no domain of the study (domains: {', '.join(domains)})",
                             path)
