"""Raw point files: KITTI-style ``velodyne/*.bin`` (float32 rows of a declared width).

A ``.bin`` file is a flat little-endian float32 array, ``F`` values per point.
The width ``F`` is not stored in the file, so every reader declares it (KITTI:
4 = x, y, z, reflectance; nuScenes sweeps: 5 = ... , ring). A file whose size is
not a multiple of ``4 * F`` bytes, or that holds NaN/inf, is an
:class:`~cornerpoint3d.errors.InputError` naming the file: never silently
misaligned columns.
"""

from __future__ import annotations

from pathlib import Path
from typing import Union

import numpy as np

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import atomic_write_bytes, read_bytes_file

PathLike = Union[str, Path]

_FLOAT32_LE = np.dtype("<f4")


def check_finite_points(points: np.ndarray, path: PathLike) -> None:
    """Raise :class:`InputError` naming ``path`` and the first bad point if any value is NaN/inf."""
    finite = np.isfinite(points)
    if not finite.all():
        bad_rows = np.flatnonzero(~finite.all(axis=1))
        raise InputError(f"{len(bad_rows)} point(s) have NaN or infinite values "
                         f"(first at point index {int(bad_rows[0])})", path)


def read_points_bin(path: PathLike, point_features: int = 4, allow_non_finite: bool = False) -> np.ndarray:
    """Read a ``.bin`` point file.

    Args:
        path: the file.
        point_features: the declared number of float32 values per point (>= 3).
        allow_non_finite: return NaN/inf values instead of refusing them (the caller filters).

    Returns:
        ``(P, point_features)`` float32 array (native byte order), columns as stored.

    Raises:
        InputError: missing/unreadable file, size not a multiple of ``4 * point_features``,
            or non-finite values.
    """
    path = Path(path)
    if point_features < 3:
        raise ValueError(f"point_features must be >= 3 (x, y, z first), got {point_features}")
    raw = read_bytes_file(path, "point file")
    row_bytes = 4 * point_features
    if len(raw) % row_bytes:
        raise InputError(f"file size {len(raw)} bytes is not a multiple of {row_bytes} "
                         f"(float32 x {point_features} features per point); wrong feature count or a "
                         f"truncated file", path)
    points = np.frombuffer(raw, dtype=_FLOAT32_LE).reshape(-1, point_features).astype(np.float32)
    if not allow_non_finite:
        check_finite_points(points, path)
    return points


def write_points_bin(path: PathLike, points: np.ndarray) -> None:
    """Write ``(P, F)`` points as little-endian float32 ``.bin``, atomically."""
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] < 3:
        raise ValueError(f"points must be (P, F>=3), got {p.shape}")
    atomic_write_bytes(path, np.ascontiguousarray(p, dtype=_FLOAT32_LE).tobytes())
