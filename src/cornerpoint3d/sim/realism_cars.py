"""Where a car's LiDAR points lie on its labelled box: the parts they hit, how much of the visible
faces return points, and how sharp the plan-view corner facing the sensor is. The same for real
and simulated cars (used by :mod:`cornerpoint3d.sim.realism_gap`).

Every figure works in the box frame (:func:`cornerpoint3d.geometry.boxes.to_local`: x along the
heading, y to the left, ``zb`` = height above the box bottom). A car's points are those inside
the box grown by :data:`MARGIN` in x and y, with ``0.1 m <= zb <= h + MARGIN`` (the lowest
0.1 m holds ground returns under the body, not the car).

Parts (:func:`car_parts`, cars with at least :data:`MIN_POINTS` points):

- ``end_share``: points with ``|x| > l/2 - 0.6 m`` (front or rear end, bumper and bonnet or
  boot lid) over all the car's points; the rest hit the sides;
- ``upper_share``: points with ``zb > 0.6 h`` (windows, pillars, roof) over all;
- ``upper_density``: points per metre of height above ``0.6 h`` over points per metre between
  0.1 m and ``0.6 h``: 1 for a surface that returns the same everywhere, below 1 when glass and
  the set-back cabin return fewer points than the body.

Face coverage (:func:`face_coverage`, unoccluded cars within :data:`COVERAGE_RANGE` with at
least 100 points): the vertical faces of the box that face the sensor at an incidence below
75 degrees are cut into cells of about 0.25 m x 0.25 m (0.25 m trimmed off each end; rows
from 0.1 m to ``0.6 h`` and from ``0.6 h`` to ``h``); a cell is covered when a point lies in it no deeper than 0.4 m behind the face. Within
25 m the HDL-64E's beams are at most 0.18 m apart on a face, so a fully returning surface
covers nearly every cell; ``upper``/``lower`` are the covered shares above / below ``0.6 h``
(the gap of glass and dark paint shows as a low upper share).

Corner (:func:`corner_sharpness`, cars seen as an L: the sensor lies outside both the end and
the side face's lines, with at least 8 points in each face's fit zone; only points at
``0.15 h <= zb <= 0.6 h``, the body below the windows and above the wheels' bottoms):

- the visible end face's position ``xe`` is the median ``|x|`` of its points at least 0.4 m
  from the side (``s_x x > l/2 - 0.6``, ``s_y y < w/2 - 0.4``); the side face's ``ys`` the
  median ``|y|`` of its points at least 0.8 m from both ends; ``(s_x xe, s_y ys)`` is the
  fitted L corner (``s_x``, ``s_y``: the signs of the sensor's local x and y);
- ``end_offset = l/2 - xe`` and ``side_offset = w/2 - ys``: how far inside the label box the
  surfaces lie (0 for a tight box of a box-shaped car);
- ``rounding``: the BEV distance from the fitted corner to the nearest point: a few cm for a
  sharp corner, the corner's radius times (sqrt 2 - 1) and more for a rounded one;
- ``label_gap``: the BEV distance from the label box's corner ``(s_x l/2, s_y w/2)`` to the
  nearest point: what a detector that looks at the nearest corner sees of it (offsets and
  rounding together);
- ``fill``: points within 0.3 m (BEV) of the fitted corner over the count a sharp L with the same
  points per metre on each face would put there (``0.3 n_end / w + 0.3 n_side / l``, a point
  counted on the face whose fitted line is nearer); about 1 for a sharp corner (a little more:
  the corner is the car's nearest part, where points are densest), lower when it is cut away.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from cornerpoint3d.geometry.boxes import to_local

#: grown box (m, in x and y) that gathers a car's points: real surfaces stick out of the
#: label by a few centimetres (mirrors, labelling noise).
MARGIN = 0.2
MIN_POINTS = 30
END_DEPTH = 0.6
UPPER_FRACTION = 0.6
GROUND_CLEARANCE = 0.1
COVERAGE_RANGE = 25.0
COVERAGE_CELL = 0.25
COVERAGE_DEPTH = 0.4
MAX_INCIDENCE_DEG = 75.0
CORNER_RADIUS = 0.3
MIN_FACE_POINTS = 8


@dataclass
class CarParts:
    end_share: float
    upper_share: float
    upper_density: float


@dataclass
class FaceCoverage:
    upper: float
    lower: float


@dataclass
class CornerSharpness:
    end_offset: float
    side_offset: float
    rounding: float
    label_gap: float
    fill: float


def car_points_local(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The car's points (see the module doc) in the box frame, z replaced by ``zb``."""
    b = np.asarray(box, dtype=np.float64)
    r = 0.5 * np.hypot(b[3], b[4]) + MARGIN
    crop = points[(np.abs(points[:, 0] - b[0]) <= r) & (np.abs(points[:, 1] - b[1]) <= r)]
    local = to_local(crop[:, :3], b)
    local[:, 2] += b[5] / 2
    keep = ((np.abs(local[:, 0]) <= b[3] / 2 + MARGIN) & (np.abs(local[:, 1]) <= b[4] / 2 + MARGIN)
            & (local[:, 2] >= GROUND_CLEARANCE) & (local[:, 2] <= b[5] + MARGIN))
    return local[keep]


def sensor_local(box: np.ndarray, sensor_xy: Sequence[float]) -> np.ndarray:
    """The sensor's BEV position in the box frame."""
    b = np.asarray(box, dtype=np.float64)
    return to_local(np.array([[sensor_xy[0], sensor_xy[1], b[2]]]), b)[0, :2]


def car_parts(local: np.ndarray, box: np.ndarray) -> Optional[CarParts]:
    """Part shares of one car's points ``local`` (from :func:`car_points_local`); ``None`` below
    :data:`MIN_POINTS` points."""
    if len(local) < MIN_POINTS:
        return None
    l, h = float(box[3]), float(box[5])
    end = np.abs(local[:, 0]) > l / 2 - END_DEPTH
    upper = local[:, 2] > UPPER_FRACTION * h
    lower_span = max(UPPER_FRACTION * h - GROUND_CLEARANCE, 1e-6)
    n_up, n_low = int(upper.sum()), int((~upper).sum())
    density = float((n_up / ((1 - UPPER_FRACTION) * h)) / (n_low / lower_span)) if n_low else float("nan")
    return CarParts(float(end.mean()), float(upper.mean()), density)


def _faces(box: np.ndarray):
    """The four vertical faces as (axis, sign, half extent along the axis, half length of the face)."""
    l, w = float(box[3]), float(box[4])
    return ((0, 1.0, l / 2, w / 2), (0, -1.0, l / 2, w / 2), (1, 1.0, w / 2, l / 2), (1, -1.0, w / 2, l / 2))


def _edges(lo: float, hi: float) -> np.ndarray:
    """Edges of cells of about :data:`COVERAGE_CELL` that split ``[lo, hi]`` evenly."""
    return np.linspace(lo, hi, max(1, int(round((hi - lo) / COVERAGE_CELL))) + 1)


def face_coverage(local: np.ndarray, box: np.ndarray, sensor: np.ndarray) -> Optional[FaceCoverage]:
    """Covered shares of the faces that face ``sensor`` (box frame, see the module doc); ``None``
    when no face faces it at an incidence below :data:`MAX_INCIDENCE_DEG`."""
    h = float(box[5])
    cos_min = np.cos(np.radians(MAX_INCIDENCE_DEG))
    covered = {True: 0, False: 0}
    cells = {True: 0, False: 0}
    for axis, sign, half, half_len in _faces(box):
        centre = np.zeros(2)
        centre[axis] = sign * half
        to_sensor = sensor - centre
        if sign * to_sensor[axis] / max(np.linalg.norm(to_sensor), 1e-9) < cos_min:
            continue
        depth = half - sign * local[:, axis]
        along = local[:, 1 - axis]
        on = (depth <= COVERAGE_DEPTH) & (np.abs(along) <= half_len - COVERAGE_CELL)
        if half_len <= 2 * COVERAGE_CELL:
            continue
        split = UPPER_FRACTION * h
        u_edges = _edges(-half_len + COVERAGE_CELL, half_len - COVERAGE_CELL)
        v_edges = np.r_[_edges(GROUND_CLEARANCE, split), _edges(split, h)[1:]]
        hist, _, _ = np.histogram2d(along[on], local[on, 2], bins=(u_edges, v_edges))
        v_mid = (v_edges[:-1] + v_edges[1:]) / 2
        for is_upper in (True, False):
            cols = (v_mid > split) == is_upper
            covered[is_upper] += int((hist[:, cols] > 0).sum())
            cells[is_upper] += int(hist[:, cols].size)
    if not cells[True] or not cells[False]:
        return None
    return FaceCoverage(covered[True] / cells[True], covered[False] / cells[False])


def corner_sharpness(local: np.ndarray, box: np.ndarray, sensor: np.ndarray) -> Optional[CornerSharpness]:
    """The plan-view corner facing ``sensor`` (box frame, see the module doc); ``None`` unless the
    car is seen as an L with enough points on both faces."""
    l, w, h = float(box[3]), float(box[4]), float(box[5])
    if abs(sensor[0]) <= l / 2 or abs(sensor[1]) <= w / 2:
        return None
    sx, sy = np.sign(sensor[0]), np.sign(sensor[1])
    band = local[(local[:, 2] >= 0.15 * h) & (local[:, 2] <= UPPER_FRACTION * h)]
    x, y = sx * band[:, 0], sy * band[:, 1]
    end_zone = (x > l / 2 - END_DEPTH) & (y < w / 2 - 0.4)
    side_zone = (y > w / 2 - END_DEPTH) & (np.abs(band[:, 0]) < l / 2 - 0.8)
    if end_zone.sum() < MIN_FACE_POINTS or side_zone.sum() < MIN_FACE_POINTS:
        return None
    xe, ys = float(np.median(x[end_zone])), float(np.median(y[side_zone]))
    d = np.hypot(x - xe, y - ys)
    on_end = (xe - x) < (ys - y)
    n_end, n_side = int(on_end.sum()), int((~on_end).sum())
    expected = CORNER_RADIUS * n_end / w + CORNER_RADIUS * n_side / l
    fill = float((d <= CORNER_RADIUS).sum() / expected) if expected > 0 else float("nan")
    label_gap = float(np.hypot(x - l / 2, y - w / 2).min())
    return CornerSharpness(l / 2 - xe, w / 2 - ys, float(d.min()), label_gap, fill)
