"""Is a point file read with the right number of features? A plausibility check of its values.

A ``.bin`` point file does not store its width ``F`` (float32 values per point),
so a file read with the wrong ``F`` gives points whose columns are shuffled:
a nuScenes sweep (N x 5) read as N x 4 puts ring indices into x, y, z, and
intensities into the wrong column. When the byte size happens to be a multiple
of both widths, nothing fails and a detector still finds "objects".

:func:`implausible_values` looks at what real LiDAR points in a sensor-type frame
(x forward, y left, z up, metres; docs/data.md) never show in more than
:data:`MAX_ODD_SHARE` of the points: an intensity (column 4) outside
:data:`INTENSITY_RANGE`, a height outside :data:`Z_RANGE`, a BEV distance beyond
:data:`FAR_RANGE_M`. :func:`feature_count_warning` turns that into one line naming
the file and, where another width reads plausibly, the likely cause
("looks like N x 5 read as N x 4").
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional, Union

import numpy as np

PathLike = Union[str, Path]

#: Intensity / reflectance values seen in practice: KITTI 0..1, nuScenes 0..255.
INTENSITY_RANGE = (0.0, 255.0)
#: Heights (m) of returns in a sensor frame or a vehicle frame with the ground near z = 0.
Z_RANGE = (-10.0, 20.0)
#: BEV distance (m) beyond which a share of points means misread columns (KITTI's HDL-64: 120 m).
FAR_RANGE_M = 120.0
#: Share of points allowed outside each range before the file looks misread.
MAX_ODD_SHARE = 0.01
#: Widths tried as the likely cause, in this order (KITTI 4, nuScenes 5, Waymo 6, xyz only).
CANDIDATE_FEATURES = (4, 5, 6, 3)


def implausible_values(points: np.ndarray) -> List[str]:
    """What looks wrong in ``points`` ``(N, F)`` (x, y, z, [intensity, ...]); empty when plausible."""
    if len(points) == 0:
        return []
    reasons = []
    if points.shape[1] > 3:
        lo, hi = INTENSITY_RANGE
        share = float(np.mean((points[:, 3] < lo) | (points[:, 3] > hi)))
        if share > MAX_ODD_SHARE:
            reasons.append(f"{share:.0%} of the intensities outside [{lo:g}, {hi:g}]")
    lo, hi = Z_RANGE
    share = float(np.mean((points[:, 2] < lo) | (points[:, 2] > hi)))
    if share > MAX_ODD_SHARE:
        reasons.append(f"{share:.0%} of the z values outside [{lo:g}, {hi:g}] m")
    share = float(np.mean(np.hypot(points[:, 0], points[:, 1]) > FAR_RANGE_M))
    if share > MAX_ODD_SHARE:
        reasons.append(f"{share:.0%} of the points beyond {FAR_RANGE_M:g} m")
    return reasons


def likely_feature_count(values: np.ndarray, features: int) -> Optional[int]:
    """The first of :data:`CANDIDATE_FEATURES` (other than ``features``) that divides the flat float32
    ``values`` and reads them plausibly, else ``None``."""
    for other in CANDIDATE_FEATURES:
        if other != features and values.size % other == 0 and values.size >= other:
            if not implausible_values(values.reshape(-1, other)):
                return other
    return None


def feature_count_warning(points: np.ndarray, path: PathLike) -> Optional[str]:
    """One line naming ``path`` when ``points`` ``(N, F)``, as read with ``F`` features, look misread."""
    reasons = implausible_values(points)
    if not reasons:
        return None
    features = points.shape[1]
    other = likely_feature_count(np.ascontiguousarray(points).reshape(-1), features)
    cause = (f"looks like N x {other} read as N x {features} (set the feature count to {other}: --features {other})"
             if other is not None else
             f"wrong feature count (read as N x {features}) or points not in a LiDAR frame in metres")
    return f"{path}: implausible points ({'; '.join(reasons)}): {cause}"


def warn_if_misread(points: np.ndarray, path: PathLike) -> Optional[str]:
    """Print :func:`feature_count_warning` as one ``warning:`` line on stderr, if any; returns it."""
    message = feature_count_warning(points, path)
    if message is not None:
        print(f"warning: {message}", file=sys.stderr)
    return message
