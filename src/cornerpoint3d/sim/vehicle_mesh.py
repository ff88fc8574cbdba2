"""Parametric triangle meshes of vehicles whose tight box is exactly (l, w, h) (pure numpy).

A mesh is built in the object's frame (as :mod:`cornerpoint3d.sim.shapes`): origin at the
bottom centre of the label box, x along the heading, y to the left, z up. It has three closed
parts:

- the **body**, lofted through cross-sections at stations along x. Each section is a
  10-vertex polygon in (y, z): the sill at the bottom (raised over the wheels: the wheel
  arches), vertical sides up to the belt line (with the light band in between), then the
  greenhouse drawn in by the tumblehome up to the top line. The top line (bonnet,
  windscreen, roof, rear window, boot or tailgate) is the family's side profile; in plan view
  the half width follows a quarter circle of radius ``corner_radius`` at the four corners,
  so the body's BEV outline at a box corner lies ``r (1 - 1/sqrt 2)`` inside it along the
  diagonal. The two end faces close the loft. A real body meets its box only along a few
  lines, and the family's ``nose``, ``undercut`` and ``sill_tuck`` draw the rest in: the ends
  reach ``+-l/2`` only at the bumper line (the light band's bottom), the fascia and the boot
  panel slope back above it and the apron below; the sides are widest at the shoulder (the
  light band's top) and the sill lies inside it (``vehicle_loft._shape``).
- four (or, for long trucks, six) **wheels**: 12-sided cylinders across y, touching the
  ground (z = 0) under the arches, inside the body's length and width.
- with ``mirror_overhang`` > 0, two side **mirrors** that stand that far beyond the sides
  (the label rule decides whether the label includes them, see ``layout.generate_scene``).
- the **interior**: a block inside the cabin from above the wheel arches to halfway up the
  windows (seats, dashboard, load), set in from the body, so a ray that passes the glass
  meets something (only seen through glass).

So the mesh spans exactly ``[-l/2, l/2] x [-w/2, w/2] x [0, h]`` (plus the mirrors in y).
Each part is closed (every edge joins two triangles) and wound with its normals outward.
Every triangle carries a material id (:data:`MATERIALS`): ``glass`` on the windscreen, the
side windows (between the pillars) and the rear window, ``light`` on the light band around
the four corners, ``wheel`` on the wheels, ``interior`` inside, ``body`` elsewhere. Seven families
(:data:`FAMILIES`) differ by their side profile and proportions; all figures are fractions
of l and h except the wheel radius (metres, clamped for small vehicles). Generation has no
randomness: the same arguments give the same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Dict, Tuple

import numpy as np

from cornerpoint3d.sim import vehicle_loft

#: Material ids of the triangles.
MATERIALS = ("body", "glass", "wheel", "light", "interior")
BODY, GLASS, WHEEL, LIGHT, INTERIOR = range(len(MATERIALS))



@dataclass(frozen=True)
class Family:
    """Side profile and proportions of one vehicle family.

    Attributes:
        top: ``(x / l, z / h)`` points of the top line from the front (x = 0.5) to the rear.
        belt: z / h of the belt line (window sill); the body is full width below it.
        windscreen: x / l range ``(lo, hi)`` where the top surface is the windscreen.
        rear_window: x / l range where the top surface is the rear window.
        side_glass: x / l range of the side windows (above the belt line).
        pillars: x / l centres of the pillars between side windows (0.12 m wide strips of body).
        front_glass, rear_glass: the end face above the belt line is glass (upright windscreen,
            rear door windows).
        clearance: z / h of the sill away from the wheels.
        wheel_radius: metres (at most 0.23 h).
        axles: front and rear axle distance from the ends, x / l.
        corner: plan-view corner radius, fraction of w.
        tumblehome: how far the greenhouse is drawn in at the roof on each side, fraction of w.
        lights: z range of the light band as fractions of the belt height.
        nose: how far (m) the top edge of the front / rear end face lies behind the bumper line
            (the light band's bottom, the only height at which the body reaches its box's ends):
            a sloped fascia and boot panel.
        undercut: how far (m) the end faces' bottom edge lies behind the bumper line.
        sill_tuck: how far (m) the sill lies inside the shoulder line (the light band's top,
            where the body is widest).
    """

    top: Tuple[Tuple[float, float], ...]
    belt: float
    windscreen: Tuple[float, float]
    rear_window: Tuple[float, float]
    side_glass: Tuple[float, float]
    pillars: Tuple[float, ...]
    front_glass: bool
    rear_glass: bool
    clearance: float
    wheel_radius: float
    axles: Tuple[float, float]
    corner: float
    tumblehome: float
    lights: Tuple[float, float] = (0.6, 0.85)
    nose: Tuple[float, float] = (0.0, 0.0)
    undercut: float = 0.0
    sill_tuck: float = 0.0


FAMILIES: Dict[str, Family] = {
    "sedan": Family(top=((0.5, 0.5), (0.45, 0.57), (0.22, 0.63), (0.04, 1.0), (-0.2, 1.0), (-0.36, 0.67),
                         (-0.5, 0.62)),
                    belt=0.6, windscreen=(0.04, 0.22), rear_window=(-0.36, -0.2), side_glass=(-0.31, 0.16),
                    pillars=(-0.08,), front_glass=False, rear_glass=False, clearance=0.13, wheel_radius=0.32,
                    axles=(0.2, 0.21), corner=0.22, tumblehome=0.08,
                    nose=(0.28, 0.18), undercut=0.1, sill_tuck=0.08),
    "hatchback": Family(top=((0.5, 0.52), (0.44, 0.58), (0.24, 0.64), (0.06, 1.0), (-0.38, 1.0), (-0.47, 0.72),
                             (-0.5, 0.5)),
                        belt=0.6, windscreen=(0.06, 0.24), rear_window=(-0.47, -0.38), side_glass=(-0.4, 0.17),
                        pillars=(-0.12,), front_glass=False, rear_glass=False, clearance=0.12, wheel_radius=0.3,
                        axles=(0.18, 0.16), corner=0.24, tumblehome=0.08,
                        nose=(0.28, 0.14), undercut=0.1, sill_tuck=0.08),
    "suv": Family(top=((0.5, 0.58), (0.44, 0.63), (0.26, 0.67), (0.1, 1.0), (-0.46, 1.0), (-0.5, 0.9)),
                  belt=0.58, windscreen=(0.1, 0.26), rear_window=(-0.5, -0.46), side_glass=(-0.45, 0.2),
                  pillars=(-0.06, -0.3), front_glass=False, rear_glass=True, clearance=0.16, wheel_radius=0.37,
                  axles=(0.18, 0.18), corner=0.2, tumblehome=0.07,
                  nose=(0.22, 0.1), undercut=0.1, sill_tuck=0.08),
    "van": Family(top=((0.5, 0.42), (0.43, 0.5), (0.3, 0.95), (0.26, 1.0), (-0.5, 1.0)),
                  belt=0.5, windscreen=(0.3, 0.43), rear_window=(-0.5, -0.5), side_glass=(0.1, 0.3),
                  pillars=(), front_glass=False, rear_glass=True, clearance=0.1, wheel_radius=0.34,
                  axles=(0.16, 0.17), corner=0.14, tumblehome=0.04,
                  nose=(0.16, 0.05), undercut=0.08, sill_tuck=0.05),
    "pickup": Family(top=((0.5, 0.55), (0.42, 0.6), (0.24, 0.63), (0.08, 1.0), (-0.14, 1.0), (-0.16, 0.62),
                          (-0.5, 0.62)),
                     belt=0.6, windscreen=(0.08, 0.24), rear_window=(-0.16, -0.14), side_glass=(-0.13, 0.2),
                     pillars=(-0.03,), front_glass=False, rear_glass=False, clearance=0.2, wheel_radius=0.38,
                     axles=(0.17, 0.2), corner=0.15, tumblehome=0.06,
                     nose=(0.22, 0.05), undercut=0.1, sill_tuck=0.06),
    "truck": Family(top=((0.5, 0.78), (0.47, 0.82), (0.28, 0.82), (0.275, 1.0), (-0.5, 1.0)),
                    belt=0.45, windscreen=(0.47, 0.5), rear_window=(-0.5, -0.5), side_glass=(0.33, 0.47),
                    pillars=(), front_glass=True, rear_glass=False, clearance=0.15, wheel_radius=0.5,
                    axles=(0.12, 0.15), corner=0.08, tumblehome=0.0, lights=(0.35, 0.6),
                    nose=(0.06, 0.0), undercut=0.05, sill_tuck=0.02),
    "bus": Family(top=((0.5, 0.92), (0.485, 1.0), (-0.49, 1.0), (-0.5, 0.95)),
                  belt=0.4, windscreen=(0.485, 0.5), rear_window=(-0.5, -0.5), side_glass=(-0.46, 0.44),
                  pillars=(0.3, 0.15, 0.0, -0.15, -0.3), front_glass=True, rear_glass=True, clearance=0.1,
                  wheel_radius=0.5, axles=(0.2, 0.25), corner=0.1, tumblehome=0.02, lights=(0.45, 0.8),
                  nose=(0.04, 0.02), undercut=0.05, sill_tuck=0.02),
}


@dataclass
class VehicleMesh:
    """A triangle mesh: vertices ``(V, 3)`` float64, faces ``(F, 3)`` int64, material ``(F,)`` int8."""

    vertices: np.ndarray
    faces: np.ndarray
    material: np.ndarray

    def placed(self, x: float, y: float, z_bottom: float, yaw: float) -> np.ndarray:
        """The vertices at a pose (bottom centre at ``(x, y, z_bottom)``, heading ``yaw``)."""
        c, s = np.cos(yaw), np.sin(yaw)
        v = self.vertices
        return np.column_stack([x + v[:, 0] * c - v[:, 1] * s, y + v[:, 0] * s + v[:, 1] * c, z_bottom + v[:, 2]])


def default_corner_radius(family: str, l: float, w: float) -> float:
    """The family's plan-view corner radius for a ``l x w`` footprint (metres)."""
    return FAMILIES[family].corner * w if w > 0 else 0.0


def _axles(fam: Family, family: str, l: float) -> np.ndarray:
    front, rear = l / 2 - fam.axles[0] * l, -l / 2 + fam.axles[1] * l
    if family == "truck" and l > 8.0:
        return np.array([front, rear + 1.35, rear])  # a tandem rear axle
    return np.array([front, rear])


@lru_cache(maxsize=None)
def _profile(family: str) -> vehicle_loft.Profile:
    """The family as :func:`cornerpoint3d.sim.vehicle_loft.build` takes it."""
    fam = FAMILIES[family]
    return vehicle_loft.Profile(
        top_x=np.array([p[0] for p in fam.top]), top_z=np.array([p[1] for p in fam.top]),
        windscreen=np.array(fam.windscreen, dtype=np.float64), rear_window=np.array(fam.rear_window, dtype=np.float64),
        side_glass=np.array(fam.side_glass, dtype=np.float64), pillars=np.array(fam.pillars, dtype=np.float64),
        belt=fam.belt, clearance=fam.clearance, tumblehome=fam.tumblehome, light_lo=fam.lights[0],
        light_hi=fam.lights[1], front_glass=fam.front_glass, rear_glass=fam.rear_glass,
        nose_front=float(fam.nose[0]), nose_rear=float(fam.nose[1]), undercut=float(fam.undercut),
        sill_tuck=float(fam.sill_tuck))


def box_mesh(hx: float, hy: float, hz: float) -> VehicleMesh:
    """An axis-aligned box centred on the origin, all ``body`` (for comparisons with the box caster)."""
    v, f = vehicle_loft.box(-hx, hx, -hy, hy, -hz, hz)
    return VehicleMesh(v, f, np.full(len(f), BODY, dtype=np.int8))


def vehicle_mesh(family: str, l: float, w: float, h: float, corner_radius: float | None = None,
                 mirror_overhang: float = 0.0) -> VehicleMesh:
    """The mesh of one vehicle of ``family`` whose body spans ``l x w x h`` (see the module docstring).

    Args:
        family: one of :data:`FAMILIES`.
        corner_radius: plan-view corner radius (m); None: the family's (:func:`default_corner_radius`).
            Clamped to 0.45 of the smaller of l and w.
        mirror_overhang: how far (m) each side mirror stands out beyond the body's side.
    """
    fam = FAMILIES[family]
    r = default_corner_radius(family, l, w) if corner_radius is None else float(corner_radius)
    r = min(max(r, 1e-3), 0.45 * min(l, w))
    axles = _axles(fam, family, l)
    gap = 0.03 + 0.04 * fam.wheel_radius
    inset = min(fam.axles) * l
    radius = min(fam.wheel_radius, 0.23 * h, inset - gap)
    v, f, m = vehicle_loft.build(_profile(family), float(l), float(w), float(h), r, axles, float(radius), gap,
                                 float(mirror_overhang), vehicle_loft.RING, vehicle_loft.CYLINDER_FACES)
    return VehicleMesh(v, f, m)
