"""Intensity of a frame's returns on cars, on the ground and on the above-ground background: the
quartiles (25th, 50th, 75th percentiles) of each. The same for real and simulated frames (used by
:mod:`cornerpoint3d.sim.realism_gap`).

- ``car``: points inside a labelled ``Car`` box grown by ``stats.BOX_POINT_MARGIN`` (as
  ``sim stats`` counts them) and more than 0.1 m above the local ground;
- ``ground``: points of the labelled region (``realism_clusters.in_region``) outside every
  labelled box (grown by ``realism_clusters.BOX_MARGIN``) within 0.15 m of the local ground;
- ``background``: the same region and boxes, more than ``realism_clusters.MIN_HEIGHT`` above the
  ground (walls, vegetation, poles, unlabelled objects).

A category with fewer than :data:`MIN_POINTS` points in a frame has no quartiles there (nan).
"""

from __future__ import annotations

from typing import Dict, Sequence

import numpy as np

from cornerpoint3d.geometry.boxes import points_in_boxes
from cornerpoint3d.sim.realism_clusters import BOX_MARGIN, MIN_HEIGHT, in_region
from cornerpoint3d.sim.stats import BOX_POINT_MARGIN

CATEGORIES = ("car", "ground", "background")
QUARTILES = (25, 50, 75)
MIN_POINTS = 20
GROUND_BAND = 0.15
CAR_CLEARANCE = 0.1


def intensity_masks(points: np.ndarray, height: np.ndarray, boxes: np.ndarray, names: Sequence[str],
                    sensor_xy: Sequence[float] = (0.0, 0.0)) -> Dict[str, np.ndarray]:
    """Mask ``(N,)`` of each category's points (see the module doc)."""
    names = np.asarray(names, dtype=object)
    cars = boxes[names == "Car"]
    car = np.zeros(len(points), dtype=bool)
    if len(cars):
        car = points_in_boxes(points[:, :3], cars, margin=BOX_POINT_MARGIN).any(axis=1)
    car &= height > CAR_CLEARANCE
    free = in_region(points, sensor_xy)
    if len(boxes):
        idx = np.flatnonzero(free)
        free[idx[points_in_boxes(points[idx, :3], boxes, margin=BOX_MARGIN).any(axis=1)]] = False
    return {"car": car, "ground": free & (np.abs(height) <= GROUND_BAND), "background": free & (height > MIN_HEIGHT)}


def intensity_quartiles(intensity: np.ndarray, masks: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """The quartiles ``(3,)`` of each category's intensities (nan below :data:`MIN_POINTS` points)."""
    out = {}
    for name in CATEGORIES:
        v = intensity[masks[name]]
        out[name] = np.percentile(v, QUARTILES) if len(v) >= MIN_POINTS else np.full(len(QUARTILES), np.nan)
    return out
