"""A point cloud of one's own (``cornerpoint3d predict POINTS``): a ``.bin``, ``.npy`` or ``.pcd`` file.

``.bin``: float32, ``bin_features`` values per point (KITTI style; the width follows the
dataset kind, :mod:`cornerpoint3d.data.formats.feature_counts`); ``.npy``: an ``(N, F)``
numeric array, F >= 3; ``.pcd``: ASCII or binary (:mod:`cornerpoint3d.data.formats.pcd`).
x, y, z come first, in whatever LiDAR-type frame the file uses. A ``.bin`` whose values
look read with the wrong width gets one warning line
(:mod:`cornerpoint3d.data.formats.point_checks`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cornerpoint3d.errors import InputError


def read_user_points(path: Path, bin_features: int, drop_non_finite: bool = False) -> np.ndarray:
    """``(N, F)`` float32 points from a .bin, .npy or .pcd file (x, y, z first); never empty.

    Non-finite values are an error unless ``drop_non_finite``, which drops those points.
    """
    suffix = path.suffix.lower()
    if suffix == ".bin":
        from cornerpoint3d.data.formats.velodyne import read_points_bin

        from cornerpoint3d.data.formats.point_checks import warn_if_misread

        points = _finite_rows(read_points_bin(path, bin_features, allow_non_finite=True), path, drop_non_finite)
        warn_if_misread(points, path)
    elif suffix == ".pcd":
        from cornerpoint3d.data.formats.pcd import read_pcd

        points = read_pcd(path, drop_non_finite=drop_non_finite)[0]
    elif suffix == ".npy":
        points = _finite_rows(_read_npy(path), path, drop_non_finite)
    else:
        raise InputError(f"unknown point file type {suffix!r} (use .bin, .npy or .pcd)", path)
    if len(points) == 0:
        raise InputError("the point file holds no points" + (" with finite values" if drop_non_finite else ""),
                         path)
    return points


def _finite_rows(points: np.ndarray, path: Path, drop: bool) -> np.ndarray:
    """``points`` without its non-finite rows when ``drop``; else an error if there are any."""
    from cornerpoint3d.data.formats.velodyne import check_finite_points

    if drop:
        return points[np.isfinite(points).all(axis=1)]
    check_finite_points(points, path)
    return points


def _read_npy(path: Path) -> np.ndarray:
    """The ``(N, F>=3)`` float32 array of a ``.npy`` point file."""
    if not path.is_file():
        raise InputError("point file not found", path)
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as e:
        raise InputError(f"not a readable .npy array: {e}", path) from None
    if arr.ndim != 2 or arr.shape[1] < 3 or not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"expected a numeric (N, F>=3) array, got shape {arr.shape} dtype {arr.dtype}", path)
    return arr.astype(np.float32)
