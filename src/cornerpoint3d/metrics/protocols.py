"""Which ground truth and detections count: the KITTI and the overall protocols.

Both return the flag arrays the matching kernel reads (see ``matching``):
``ignored_gt`` (G,) int8 in {0 valid, 1 ignored, -1 not considered} and
``ignored_det`` (D,) int8 in {0 valid, 1 too small, -1 not considered}.

KITTI protocol (the official devkit's ``cleanData``)
----------------------------------------------------
- Class names are compared case-insensitively. A GT of the evaluated class is
  valid; a *neighbour* class is ignored (``Van`` for ``Car``,
  ``Person_sitting`` for ``Pedestrian``); every other class (``DontCare``,
  ``Truck``, ...) is not considered, so a detection on it is a false positive.
- A GT of the class is ignored when it is harder than the difficulty:
  occlusion > max, truncation > max, or 2D height ``y2 - y1 <= min`` (pixels).

  ==========  ==========  =========  ==========
  level       min height  max occl.  max trunc.
  ==========  ==========  =========  ==========
  easy        40          0          0.15
  moderate    25          1          0.30
  hard        25          2          0.50
  ==========  ==========  =========  ==========

- A detection whose 2D box height, **truncated to an int** as the devkit does,
  is below the level's minimum is "too small" (1) whatever its class; otherwise
  0 for the evaluated class and -1 for any other. The 2D boxes are the ones in
  the result file.

Overall protocol (nuScenes/Waymo-style targets in the pseudo-camera frame)
--------------------------------------------------------------------------
As the released EdgeHead evaluation for Waymo/nuScenes targets: every object
gets truncation = occlusion = 0 and a dummy 50 px box, so no difficulty filter
and no too-small rule apply. The class rules stay the KITTI ones (a neighbour
class is ignored, other classes are not considered, DontCare areas suppress),
because the released code runs the same class filter on the mapped names.

Distance bands (overall protocol only): the BEV range of an object is
``sqrt(x^2 + z^2)`` of its (bottom-)centre in the evaluation frame. In band
``[lo, hi)`` a GT of the class outside the band is *ignored* (a detection
matched to it is consumed, not a false positive) and a detection outside the
band is *not considered* (it can neither match nor be a false positive): each
detection counts in the band of its own range.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from cornerpoint3d.metrics.frameset import FlatObjects

#: Neighbour class (lower case) ignored when evaluating a class (lower case).
NEIGHBOUR_CLASSES: Dict[str, str] = {"car": "van", "pedestrian": "person_sitting"}


@dataclass(frozen=True)
class Difficulty:
    """A KITTI difficulty level: 2D height, occlusion and truncation limits."""

    name: str
    min_height: int
    max_occlusion: int
    max_truncation: float


KITTI_DIFFICULTIES: Tuple[Difficulty, ...] = (
    Difficulty("easy", 40, 0, 0.15),
    Difficulty("moderate", 25, 1, 0.30),
    Difficulty("hard", 25, 2, 0.50),
)


@dataclass(frozen=True)
class RangeBand:
    """A BEV range band ``[lo, hi)`` in metres (``hi = inf`` for the last)."""

    name: str
    lo: float
    hi: float


OVERALL_BANDS: Tuple[RangeBand, ...] = (
    RangeBand("overall", 0.0, np.inf),
    RangeBand("0-30m", 0.0, 30.0),
    RangeBand("30-50m", 30.0, 50.0),
    RangeBand("50m+", 50.0, np.inf),
)


def class_validity(names_lower: np.ndarray, cls: str) -> np.ndarray:
    """(N,) int8: 1 the class, 0 its neighbour class, -1 anything else (case-insensitive)."""
    c = cls.lower()
    out = np.full(len(names_lower), -1, dtype=np.int8)
    out[names_lower == c] = 1
    neighbour = NEIGHBOUR_CLASSES.get(c)
    if neighbour is not None:
        out[names_lower == neighbour] = 0
    return out


def is_dontcare(gt: FlatObjects) -> np.ndarray:
    """(G,) bool: DontCare areas (case-insensitive, as the devkit)."""
    return gt.name_lower == "dontcare"


def _gt_flags(valid_class: np.ndarray, ignore: np.ndarray) -> np.ndarray:
    flags = np.full(len(valid_class), -1, dtype=np.int8)
    flags[(valid_class == 1) & ~ignore] = 0
    flags[(valid_class == 0) | ((valid_class == 1) & ignore)] = 1
    return flags


def kitti_flags(gt: FlatObjects, det: FlatObjects, cls: str, level: Difficulty) -> Tuple[np.ndarray, np.ndarray]:
    """``(ignored_gt (G,), ignored_det (D,))`` of the KITTI protocol for one class and difficulty."""
    height = gt.bbox[:, 3] - gt.bbox[:, 1]
    ignore = ((gt.occluded > level.max_occlusion) | (gt.truncated > level.max_truncation)
              | (height <= level.min_height))
    ignored_gt = _gt_flags(class_validity(gt.name_lower, cls), ignore)
    det_valid = det.name_lower == cls.lower()
    # the devkit stores fabs(y1 - y2) in an int32 (truncation toward zero)
    det_height = np.trunc(np.abs(det.bbox[:, 1] - det.bbox[:, 3]))
    ignored_det = np.where(det_height < level.min_height, 1, np.where(det_valid, 0, -1)).astype(np.int8)
    return ignored_gt, ignored_det


def bev_range(boxes: np.ndarray) -> np.ndarray:
    """(N,) BEV range ``sqrt(x^2 + z^2)`` of camera boxes (N, 7) from the frame origin."""
    return np.hypot(boxes[:, 0], boxes[:, 2])


def overall_flags(gt: FlatObjects, det: FlatObjects, cls: str,
                  band: Optional[RangeBand] = None) -> Tuple[np.ndarray, np.ndarray]:
    """``(ignored_gt, ignored_det)`` of the overall protocol, optionally restricted to a range band."""
    valid_class = class_validity(gt.name_lower, cls)
    det_flags = np.where(det.name_lower == cls.lower(), 0, -1).astype(np.int8)
    if band is None or (band.lo <= 0.0 and np.isinf(band.hi)):
        return _gt_flags(valid_class, np.zeros(len(gt), dtype=bool)), det_flags
    r_gt = bev_range(gt.boxes)
    outside = ~((r_gt >= band.lo) & (r_gt < band.hi))
    r_det = bev_range(det.boxes)
    det_flags = np.where((r_det >= band.lo) & (r_det < band.hi), det_flags, -1).astype(np.int8)
    return _gt_flags(valid_class, outside), det_flags
