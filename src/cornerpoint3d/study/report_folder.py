"""The report folder of ``study report``: written only where the report wrote before.

``study report STUDY --out REPORT`` writes ``report.json``, ``report.md``, ``index.html``, a CSV
per table and sweep and ``figures/`` into ``REPORT``, and records every file it wrote in
``REPORT/.report_files.json``. A later report into the same folder replaces those files; a
non-empty folder holding any file not on that record (a folder the report did not make, or a
file someone put there) is refused before any work, so a report never overwrites a file it
did not write. A folder an earlier version wrote without a record is accepted when it holds
``report.json`` and only the kinds of files a report writes.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import List, Set

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import atomic_write_json

RECORD_FILE = ".report_files.json"
#: The files a report wrote before it kept a record: ``report.json``, ``report.md``,
#: ``index.html``, a CSV per table or sweep, pictures in ``figures/``.
_LEGACY_REPORT_FILE = re.compile(r"^(report\.json|report\.md|index\.html|[^/]+\.csv|figures/[^/]+\.png)$")
#: What ``atomic_open`` leaves when it is killed mid-write (``.NAME.XXXX.tmp``): never a result.
_TEMPORARY_SUFFIX = ".tmp"


def _files(folder: Path) -> List[str]:
    """Every file below ``folder`` (relative, ``/``-separated), the record and temporaries aside."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if not p.is_dir() and p.name != RECORD_FILE
                  and not (p.name.startswith(".") and p.name.endswith(_TEMPORARY_SUFFIX)))


def _recorded(folder: Path) -> Set[str]:
    path = folder / RECORD_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError("the report folder's record of its files cannot be read; choose another --out",
                         path) from None
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise InputError("not a record of a report's files; choose another --out", path)
    return set(files)


def check_report_folder(folder: Path) -> None:
    """Refuse ``folder`` when it is a file, or holds a file the report did not write."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError("--out names a file, not a folder", folder)
    if not folder.is_dir():
        return
    present = _files(folder)
    if not present and not (folder / RECORD_FILE).exists():
        return
    if (folder / RECORD_FILE).is_file():
        foreign = [f for f in present if f not in _recorded(folder)]
    elif "report.json" in present:  # a report written before the record existed: its kinds of files only
        foreign = [f for f in present if not _LEGACY_REPORT_FILE.match(f)]
    else:
        raise InputError(f"--out holds files that `study report` did not write (no {RECORD_FILE}); "
                         "it would overwrite them: choose another folder", folder)
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise InputError(f"--out holds {len(foreign)} file(s) that `study report` did not write ({shown}); "
                         "it would overwrite them: choose another folder", folder)


def record_report_files(folder: Path) -> None:
    """Write the record of the files in ``folder`` (all of them the report's: checked before)."""
    atomic_write_json(Path(folder) / RECORD_FILE, {"files": _files(Path(folder))})
