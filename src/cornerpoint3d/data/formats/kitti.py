"""KITTI object labels and detection results (the 15/16-column text files).

A label line has 15 columns::

    type truncated occluded alpha x1 y1 x2 y2 h w l x y z rotation_y

``(x, y, z)`` is the bottom centre in the rectified camera frame. A result
(detection) line adds a 16th column, the score. ``DontCare`` rows carry the
placeholders -1 / -1000 / -10 in their 3D fields, which is allowed only for them.

Parsing is strict: every problem is an :class:`InputError` naming the file and
line. Nothing here needs torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Union

import numpy as np

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import atomic_write_text, read_text_file, write_staged_text

PathLike = Union[str, Path]


@dataclass
class KittiObjects:
    """The objects of one frame, as a structure of arrays (N objects).

    Attributes:
        name: (N,) class names as written (``Car``, ``Van``, ``DontCare``, ...).
        truncated: (N,) float in [0, 1] (-1 for DontCare).
        occluded: (N,) int 0-3 (-1 for DontCare).
        alpha: (N,) observation angle, radians.
        bbox: (N, 4) 2D box ``x1, y1, x2, y2`` in image_2 pixels.
        dimensions: (N, 3) ``h, w, l`` in metres.
        location: (N, 3) bottom centre ``x, y, z`` in the rectified camera frame.
        rotation_y: (N,) rotation about camera y, radians.
        score: (N,) detection scores, or ``None`` for ground truth.
    """

    name: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=object))
    truncated: np.ndarray = field(default_factory=lambda: np.zeros(0))
    occluded: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bbox: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    dimensions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    location: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rotation_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    score: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return len(self.name)

    def select(self, mask: np.ndarray) -> "KittiObjects":
        """The subset of objects where ``mask`` (bool or index array) holds."""
        return KittiObjects(
            name=self.name[mask], truncated=self.truncated[mask], occluded=self.occluded[mask],
            alpha=self.alpha[mask], bbox=self.bbox[mask], dimensions=self.dimensions[mask],
            location=self.location[mask], rotation_y=self.rotation_y[mask],
            score=None if self.score is None else self.score[mask],
        )

    def camera_boxes(self) -> np.ndarray:
        """Evaluation boxes ``(N, 7)`` = ``(x, y, z, l, h, w, ry)`` (see ``geometry.frames``)."""
        h, w, l = self.dimensions.T if len(self) else (np.zeros(0),) * 3
        return np.column_stack([self.location, l, h, w, self.rotation_y]).reshape(-1, 7)

    @classmethod
    def empty(cls, with_score: bool = False) -> "KittiObjects":
        return cls(score=np.zeros(0) if with_score else None)


_NUMERIC_NAMES = ["truncated", "occluded", "alpha", "x1", "y1", "x2", "y2",
                  "h", "w", "l", "x", "y", "z", "rotation_y", "score"]


def parse_kitti_lines(lines: List[str], path: PathLike, require_score: bool) -> KittiObjects:
    """Parse label/result lines; ``require_score`` demands the 16th column.

    Raises:
        InputError: naming ``path`` and the 1-based line of the first problem.
    """
    names: List[str] = []
    rows: List[List[float]] = []
    has_score: List[bool] = []
    line_numbers: List[int] = []
    for i, raw in enumerate(lines, 1):
        parts = raw.split()
        if not parts:
            continue
        n = len(parts)
        if require_score and n != 16:
            if n == 15:
                raise InputError("result line has no score (15 columns; a result needs 16, score last)", path, i)
            raise InputError(f"expected 16 columns (type, 14 numbers, score), got {n}", path, i)
        if not require_score and n not in (15, 16):
            raise InputError(f"expected 15 columns (16 with a score), got {n}", path, i)
        cls_name = parts[0]
        try:
            float(cls_name)
            raise InputError(f"first column must be a class name, got the number {cls_name!r}", path, i)
        except ValueError:
            pass
        values = []
        for col, text in enumerate(parts[1:]):
            try:
                v = float(text)
            except ValueError:
                raise InputError(f"column {col + 2} ({_NUMERIC_NAMES[col]}) is not a number: {text!r}",
                                 path, i) from None
            if not math.isfinite(v):
                raise InputError(f"column {col + 2} ({_NUMERIC_NAMES[col]}) is not finite: {text!r}", path, i)
            values.append(v)
        if cls_name != "DontCare":
            h, w, l = values[7:10]
            if h <= 0 or w <= 0 or l <= 0:
                raise InputError(f"box size must be positive, got h={h:g} w={w:g} l={l:g}", path, i)
            x1, y1, x2, y2 = values[3:7]
            if x2 < x1 or y2 < y1:
                raise InputError(f"2D box has x2 < x1 or y2 < y1: {x1:g} {y1:g} {x2:g} {y2:g}", path, i)
        names.append(cls_name)
        has_score.append(n == 16)
        line_numbers.append(i)
        rows.append(values + ([0.0] if n == 15 else []))
    if has_score and any(has_score) and not all(has_score):
        # report the first line whose column count differs from the first line's
        odd = has_score.index(not has_score[0])
        raise InputError("some lines have a score and some do not", path, line_numbers[odd])
    arr = np.array(rows, dtype=np.float64).reshape(-1, 15)
    with_score = require_score or (bool(has_score) and all(has_score))
    return KittiObjects(
        name=np.array(names, dtype=object),
        truncated=arr[:, 0].copy(),
        occluded=arr[:, 1].astype(np.int64),
        alpha=arr[:, 2].copy(),
        bbox=arr[:, 3:7].copy(),
        dimensions=arr[:, 7:10].copy(),
        location=arr[:, 10:13].copy(),
        rotation_y=arr[:, 13].copy(),
        score=arr[:, 14].copy() if with_score else None,
    )


def read_kitti_file(path: PathLike, require_score: bool = False) -> KittiObjects:
    """Read one KITTI label (``require_score=False``) or result file (``True``)."""
    return parse_kitti_lines(read_text_file(path).splitlines(), Path(path), require_score)


def format_kitti_objects(objs: KittiObjects) -> str:
    """KITTI text for ``objs`` (16 columns when scores are present)."""
    out = []
    for k in range(len(objs)):
        h, w, l = objs.dimensions[k]
        x, y, z = objs.location[k]
        x1, y1, x2, y2 = objs.bbox[k]
        line = (f"{objs.name[k]} {objs.truncated[k]:.2f} {int(objs.occluded[k])} {objs.alpha[k]:.4f} "
                f"{x1:.2f} {y1:.2f} {x2:.2f} {y2:.2f} {h:.4f} {w:.4f} {l:.4f} "
                f"{x:.4f} {y:.4f} {z:.4f} {objs.rotation_y[k]:.4f}")
        if objs.score is not None:
            line += f" {objs.score[k]:.6f}"
        out.append(line)
    return "\n".join(out) + ("\n" if out else "")


def as_written(objs: KittiObjects) -> KittiObjects:
    """``objs`` as a KITTI text file holds them (its rounding: 2D boxes and truncation to 0.01,
    sizes, positions and angles to 1e-4, scores to 1e-6). Metrics computed on these equal what
    ``cornerpoint3d eval`` finds in the written files: a 3D IoU or a 2D box height next to a
    threshold can fall on either side of it before and after rounding."""
    return parse_kitti_lines(format_kitti_objects(objs).splitlines(), "<in memory>",
                             require_score=objs.score is not None)


def write_kitti_file(path: PathLike, objs: KittiObjects, staged: bool = False) -> None:
    """Write ``objs`` in KITTI text layout: atomically, or with ``staged`` in place, for a file of a
    folder published as a whole (``io_utils.replaced_directory``)."""
    (write_staged_text if staged else atomic_write_text)(path, format_kitti_objects(objs))
