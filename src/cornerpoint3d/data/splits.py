"""Frame lists: ``ImageSets/<split>.txt`` files, explicit lists, or every frame on disk."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, List, Sequence, Tuple, Union

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import read_text_file

PathLike = Union[str, Path]

#: A frame id is a file stem: letters, digits, '_', '-', '.' (no path separators, no spaces).
_FRAME_ID = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_frame_id(frame_id: str, path: PathLike, line: int | None = None) -> str:
    """Return ``frame_id`` if it is a plain file stem, else raise :class:`InputError`."""
    if not _FRAME_ID.match(frame_id) or frame_id in (".", ".."):
        raise InputError(f"not a valid frame id: {frame_id!r}", path, line)
    return frame_id


def read_frame_list_with_lines(path: PathLike) -> List[Tuple[str, int]]:
    """Read a split file: ``(frame id, 1-based line)`` per listed frame.

    One frame id per line; blank lines are ignored; a malformed id or a frame
    listed twice is an :class:`InputError` naming the line (a duplicate would
    count the frame twice in any metric).
    """
    lines = read_text_file(path, "split file").splitlines()
    entries: List[Tuple[str, int]] = []
    seen: Dict[str, int] = {}
    for i, raw in enumerate(lines, 1):
        text = raw.strip()
        if not text:
            continue
        check_frame_id(text, path, i)
        if text in seen:
            raise InputError(f"frame {text!r} listed twice (first on line {seen[text]})", path, i)
        seen[text] = i
        entries.append((text, i))
    return entries


def read_frame_list(path: PathLike) -> List[str]:
    """The frame ids of a split file (see :func:`read_frame_list_with_lines`)."""
    return [frame_id for frame_id, _ in read_frame_list_with_lines(path)]


def frames_on_disk(directory: PathLike, suffix: str) -> List[str]:
    """Sorted stems of the ``*<suffix>`` files in ``directory``."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError("directory not found", directory)
    return sorted(p.name[: -len(suffix)] for p in directory.iterdir()
                  if p.name.endswith(suffix) and p.is_file())


def split_frames(frame_ids: Sequence[str], val_fraction: float, seed: int) -> tuple[List[str], List[str]]:
    """Deterministic random (train, val) partition of ``frame_ids`` (both sorted)."""
    import numpy as np

    if not 0.0 <= val_fraction <= 1.0:
        raise ValueError(f"val_fraction must be in [0, 1], got {val_fraction}")
    ids = sorted(frame_ids)
    order = np.random.default_rng(seed).permutation(len(ids))
    n_val = int(round(val_fraction * len(ids)))
    val = sorted(ids[i] for i in order[:n_val])
    train = sorted(ids[i] for i in order[n_val:])
    return train, val
