"""Object shapes as unions of oriented boxes ("parts") whose tight box is exactly (l, w, h).

Every shape is built in the object's frame: origin at the *bottom centre* of the
label box, x along the heading, y to the left, z up. A part is one row
``(cx, cy, cz, hx, hy, hz, reflectivity_scale)``: centre and half sizes in the
object frame, and a factor applied to the object's paint reflectivity (glass
and tyres are darker). For every shape the union of the parts spans exactly
``[-l/2, l/2] x [-w/2, w/2] x [0, h]``, so the label is the tight box of what
the LiDAR sees (tested in ``tests/test_sim_scene.py``) -- except for the side
mirrors of vehicles: with ``mirror_overhang`` > 0 two small mirror parts stand out
that far beyond each side, so the union spans ``w + 2 * mirror_overhang``. Whether
the *label* includes them is the dataset's rule (``labels.mirrors``; see
``layout.generate_scene``).

- car: a body between the ground clearance and the belt line, a narrower and
  shorter cabin (glass, darker) set slightly back, and four wheels (which
  reach the ground and so the bottom of the box).
- van: a low bonnet and a long, almost full-width cabin.
- truck: a chassis, a cab at the front and a full-width, tall cargo box.
- pedestrian: legs (stride along x), torso (full width), head.
- cyclist: the bicycle (full length, narrow), the rider's torso (full width), head.
- mirrors (car, van, truck): a 0.1 m x 0.16 m plate on each side at the front of the
  cabin, just above the belt line (:data:`MIRROR_OVERHANG` metres beyond the body).
"""

from __future__ import annotations

from typing import Callable, Dict

import numpy as np

#: How far (m) the side mirrors stand out beyond each side of the body, per shape:
#: typical passenger cars are about 0.2-0.25 m wider across the mirrors than across
#: the body, vans and trucks a little more.
MIRROR_OVERHANG: Dict[str, float] = {"car": 0.11, "van": 0.13, "truck": 0.18}


def _part(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, refl: float) -> list:
    return [(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2, (x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2, refl]


def _wheels(l: float, w: float, clearance: float, axle_inset: float, radius: float) -> list:
    radius = min(radius, axle_inset)  # a wheel never sticks out of the body's length
    rows = []
    for ax in (l / 2 - axle_inset, -l / 2 + axle_inset):
        for side in (1.0, -1.0):
            y_out = side * (w / 2 - 0.03)
            y_in = side * (w / 2 - 0.03 - min(0.24, 0.15 * w))
            rows.append(_part(ax - radius, ax + radius, min(y_out, y_in), max(y_out, y_in), 0.0,
                              clearance + 0.12, 0.15))
    return rows


def car_parts(l: float, w: float, h: float) -> np.ndarray:
    clearance = 0.12 * h
    belt = 0.58 * h
    radius = min(0.34, 0.2 * l)
    cabin_len = 0.52 * l
    cabin_x = -0.06 * l
    rows = [
        _part(-l / 2, l / 2, -w / 2, w / 2, clearance, belt, 1.0),
        _part(cabin_x - cabin_len / 2, cabin_x + cabin_len / 2, -0.42 * w, 0.42 * w, belt, h, 0.45),
    ]
    return np.array(rows + _wheels(l, w, clearance, 0.19 * l, radius))


def van_parts(l: float, w: float, h: float) -> np.ndarray:
    clearance = 0.1 * h
    bonnet = 0.45 * h
    radius = min(0.36, 0.15 * l)
    rows = [
        _part(-l / 2, l / 2, -w / 2, w / 2, clearance, bonnet, 1.0),
        _part(-l / 2, l / 2 - 0.2 * l, -0.47 * w, 0.47 * w, bonnet, h, 0.85),
    ]
    return np.array(rows + _wheels(l, w, clearance, 0.16 * l, radius))


def truck_parts(l: float, w: float, h: float) -> np.ndarray:
    clearance = 0.12 * h
    cab_len = min(2.4, 0.3 * l)
    gap = 0.1
    radius = 0.5
    rows = [
        _part(-l / 2, l / 2, -0.4 * w, 0.4 * w, clearance, 0.35 * h, 0.6),
        _part(l / 2 - cab_len, l / 2, -0.47 * w, 0.47 * w, clearance, 0.8 * h, 1.0),
        _part(-l / 2, l / 2 - cab_len - gap, -w / 2, w / 2, 0.3 * h, h, 1.0),
    ]
    return np.array(rows + _wheels(l, w, clearance, min(1.2, 0.12 * l), radius))


def pedestrian_parts(l: float, w: float, h: float) -> np.ndarray:
    return np.array([
        _part(-l / 2, l / 2, -0.3 * w, 0.3 * w, 0.0, 0.48 * h, 0.8),
        _part(-0.3 * l, 0.3 * l, -w / 2, w / 2, 0.48 * h, 0.86 * h, 1.0),
        _part(-0.15 * l, 0.15 * l, -0.18 * w, 0.18 * w, 0.86 * h, h, 0.6),
    ])


def cyclist_parts(l: float, w: float, h: float) -> np.ndarray:
    return np.array([
        _part(-l / 2, l / 2, -0.1 * w, 0.1 * w, 0.0, 0.6 * h, 0.7),
        _part(-0.3 * l, 0.12 * l, -w / 2, w / 2, 0.52 * h, 0.87 * h, 1.0),
        _part(-0.12 * l, 0.02 * l, -0.2 * w, 0.2 * w, 0.87 * h, h, 0.6),
    ])


SHAPE_BUILDERS: Dict[str, Callable[[float, float, float], np.ndarray]] = {
    "car": car_parts, "van": van_parts, "truck": truck_parts,
    "pedestrian": pedestrian_parts, "cyclist": cyclist_parts,
}


#: Where the mirrors sit, per shape: (x of the mirror's front as a fraction of l from the
#: centre, bottom z as a fraction of h); the front of the cabin, just above the belt line.
_MIRROR_PLACE: Dict[str, tuple] = {"car": (0.20, 0.58), "van": (0.30, 0.45), "truck": (0.45, 0.55)}


def mirror_parts(shape: str, l: float, w: float, h: float, overhang: float) -> np.ndarray:
    """The two side-mirror parts ``(2, 7)`` of a vehicle whose body is ``w`` wide."""
    fx, fz = _MIRROR_PLACE[shape]
    x1 = fx * l
    z0 = fz * h
    return np.array([_part(x1 - 0.1, x1, w / 2, w / 2 + overhang, z0, z0 + 0.16, 0.6),
                     _part(x1 - 0.1, x1, -w / 2 - overhang, -w / 2, z0, z0 + 0.16, 0.6)])


def shape_parts(shape: str, l: float, w: float, h: float, mirror_overhang: float = 0.0) -> np.ndarray:
    """Parts ``(K, 7)`` of one object of body size ``(l, w, h)`` (see the module docstring)."""
    parts = SHAPE_BUILDERS[shape](l, w, h)
    if mirror_overhang > 0 and shape in _MIRROR_PLACE:
        parts = np.vstack([parts, mirror_parts(shape, l, w, h, mirror_overhang)])
    return parts
