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
  diagonal. The two end faces close the loft.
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

#: Material ids of the triangles.
MATERIALS = ("body", "glass", "wheel", "light", "interior")
BODY, GLASS, WHEEL, LIGHT, INTERIOR = range(len(MATERIALS))

_SECTION = 10  # vertices per body cross-section (see the module docstring)
_WHEEL_SEGMENTS = 12
_ARC_SIN = np.sin(np.linspace(0.0, np.pi / 2, 6))  # loft stations on a plan-view corner arc
_ARCH_COS = np.cos(np.linspace(0.0, np.pi, 9))  # loft stations over a wheel arch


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


FAMILIES: Dict[str, Family] = {
    "sedan": Family(top=((0.5, 0.5), (0.45, 0.57), (0.22, 0.63), (0.04, 1.0), (-0.2, 1.0), (-0.36, 0.67),
                         (-0.5, 0.62)),
                    belt=0.6, windscreen=(0.04, 0.22), rear_window=(-0.36, -0.2), side_glass=(-0.31, 0.16),
                    pillars=(-0.08,), front_glass=False, rear_glass=False, clearance=0.13, wheel_radius=0.32,
                    axles=(0.2, 0.21), corner=0.22, tumblehome=0.08),
    "hatchback": Family(top=((0.5, 0.52), (0.44, 0.58), (0.24, 0.64), (0.06, 1.0), (-0.38, 1.0), (-0.47, 0.72),
                             (-0.5, 0.5)),
                        belt=0.6, windscreen=(0.06, 0.24), rear_window=(-0.47, -0.38), side_glass=(-0.4, 0.17),
                        pillars=(-0.12,), front_glass=False, rear_glass=False, clearance=0.12, wheel_radius=0.3,
                        axles=(0.18, 0.16), corner=0.24, tumblehome=0.08),
    "suv": Family(top=((0.5, 0.58), (0.44, 0.63), (0.26, 0.67), (0.1, 1.0), (-0.46, 1.0), (-0.5, 0.9)),
                  belt=0.58, windscreen=(0.1, 0.26), rear_window=(-0.5, -0.46), side_glass=(-0.45, 0.2),
                  pillars=(-0.06, -0.3), front_glass=False, rear_glass=True, clearance=0.16, wheel_radius=0.37,
                  axles=(0.18, 0.18), corner=0.2, tumblehome=0.07),
    "van": Family(top=((0.5, 0.42), (0.43, 0.5), (0.3, 0.95), (0.26, 1.0), (-0.5, 1.0)),
                  belt=0.5, windscreen=(0.3, 0.43), rear_window=(-0.5, -0.5), side_glass=(0.1, 0.3),
                  pillars=(), front_glass=False, rear_glass=True, clearance=0.1, wheel_radius=0.34,
                  axles=(0.16, 0.17), corner=0.14, tumblehome=0.04),
    "pickup": Family(top=((0.5, 0.55), (0.42, 0.6), (0.24, 0.63), (0.08, 1.0), (-0.14, 1.0), (-0.16, 0.62),
                          (-0.5, 0.62)),
                     belt=0.6, windscreen=(0.08, 0.24), rear_window=(-0.16, -0.14), side_glass=(-0.13, 0.2),
                     pillars=(-0.03,), front_glass=False, rear_glass=False, clearance=0.2, wheel_radius=0.38,
                     axles=(0.17, 0.2), corner=0.15, tumblehome=0.06),
    "truck": Family(top=((0.5, 0.78), (0.47, 0.82), (0.28, 0.82), (0.275, 1.0), (-0.5, 1.0)),
                    belt=0.45, windscreen=(0.47, 0.5), rear_window=(-0.5, -0.5), side_glass=(0.33, 0.47),
                    pillars=(), front_glass=True, rear_glass=False, clearance=0.15, wheel_radius=0.5,
                    axles=(0.12, 0.15), corner=0.08, tumblehome=0.0, lights=(0.35, 0.6)),
    "bus": Family(top=((0.5, 0.92), (0.485, 1.0), (-0.49, 1.0), (-0.5, 0.95)),
                  belt=0.4, windscreen=(0.485, 0.5), rear_window=(-0.5, -0.5), side_glass=(-0.46, 0.44),
                  pillars=(0.3, 0.15, 0.0, -0.15, -0.3), front_glass=True, rear_glass=True, clearance=0.1,
                  wheel_radius=0.5, axles=(0.2, 0.25), corner=0.1, tumblehome=0.02, lights=(0.45, 0.8)),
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


def _half_width(x: np.ndarray, l: float, w: float, r: float) -> np.ndarray:
    """Plan-view half width at ``x``: w/2, rounded by a quarter circle of radius r at the ends."""
    into = np.maximum(np.abs(x) - (l / 2 - r), 0.0)
    return w / 2 - r + np.sqrt(np.maximum(r * r - into * into, 0.0))


def _axles(fam: Family, family: str, l: float) -> np.ndarray:
    front, rear = l / 2 - fam.axles[0] * l, -l / 2 + fam.axles[1] * l
    if family == "truck" and l > 8.0:
        return np.array([front, rear + 1.35, rear])  # a tandem rear axle
    return np.array([front, rear])


def _stations(fam: Family, l: float, r: float, axles: np.ndarray, radius: float, gap: float) -> np.ndarray:
    """Loft stations along x: the corner arcs, the profile's break points, the glass and pillar
    edges and the wheel arches."""
    arc = l / 2 - r + r * _ARC_SIN
    arches = (axles[:, None] + (radius + gap) * _ARCH_COS[None, :]).ravel()
    marks = [p[0] * l for p in fam.top] + [v * l for v in fam.windscreen + fam.rear_window + fam.side_glass]
    marks += [p * l + d for p in fam.pillars for d in (-0.06, 0.06)]
    x = np.concatenate([arc, -arc, arches, marks, [-l / 2, l / 2]])
    x = np.unique(np.round(np.clip(x, -l / 2, l / 2), 9))
    return x


def _top(fam: Family, x: np.ndarray, l: float, h: float) -> np.ndarray:
    px = np.array([p[0] for p in fam.top])[::-1] * l
    pz = np.array([p[1] for p in fam.top])[::-1] * h
    return np.interp(x, px, pz)


def _sections(fam: Family, x: np.ndarray, l: float, w: float, h: float, r: float, axles: np.ndarray,
              radius: float, gap: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Section vertices ``(S, 10, 3)``, top heights ``(S,)`` and belt heights ``(S,)``."""
    yb = _half_width(x, l, w, r)
    zt = _top(fam, x, l, h)
    d = np.abs(x[:, None] - axles[None, :]).min(axis=1)  # to the nearest axle
    arch = radius + np.sqrt(np.maximum((radius + gap) ** 2 - d * d, 0.0))
    zb = np.where(d < radius + gap, np.maximum(fam.clearance * h, arch), fam.clearance * h)
    zs = np.minimum(fam.belt * h, zt)
    zb = np.minimum(zb, zs)
    zl0 = np.clip(fam.lights[0] * fam.belt * h, zb, zs)
    zl1 = np.clip(fam.lights[1] * fam.belt * h, zl0, zs)
    rise = (zt - zs) / max(h * (1.0 - fam.belt), 1e-9)
    yr = np.maximum(yb - fam.tumblehome * w * rise, 0.3 * yb)
    verts = np.empty((len(x), _SECTION, 3))
    verts[:, :, 0] = x[:, None]
    verts[:, :4, 1] = yb[:, None]
    verts[:, 6:, 1] = -yb[:, None]
    verts[:, 4, 1], verts[:, 5, 1] = yr, -yr
    for k, z in enumerate((zb, zl0, zl1, zs, zt)):
        verts[:, k, 2] = verts[:, _SECTION - 1 - k, 2] = z
    return verts, zt, zs


def _loft_materials(fam: Family, x: np.ndarray, zt: np.ndarray, zs: np.ndarray, l: float, h: float,
                    r: float) -> np.ndarray:
    """Material ``(S - 1, 10)`` of the loft quad between stations i, i + 1 on section edge k."""
    xm = (x[:-1] + x[1:]) / 2
    rise = (np.minimum(zt[:-1], zt[1:]) - np.maximum(zs[:-1], zs[1:])) > 0.05 * h
    side = (xm > fam.side_glass[0] * l) & (xm < fam.side_glass[1] * l) & rise
    for p in fam.pillars:
        side &= np.abs(xm - p * l) > 0.06
    top = ((xm > fam.windscreen[0] * l) & (xm < fam.windscreen[1] * l)) | \
          ((xm > fam.rear_window[0] * l) & (xm < fam.rear_window[1] * l))
    corner = np.abs(xm) > l / 2 - r
    mat = np.full((len(xm), _SECTION), BODY, dtype=np.int8)
    for k in (1, 7):
        mat[corner, k] = LIGHT
    for k in (3, 5):
        mat[side, k] = GLASS
    mat[top, 4] = GLASS
    return mat


@lru_cache(maxsize=256)
def _loft_faces(n_stations: int) -> np.ndarray:
    """Quads between consecutive sections as triangles ``((S - 1) * 10 * 2, 3)``."""
    i = np.arange(n_stations - 1)[:, None]
    k = np.arange(_SECTION)[None, :]
    k1 = (k + 1) % _SECTION
    a, b = i * _SECTION + k, i * _SECTION + k1
    c, d = (i + 1) * _SECTION + k1, (i + 1) * _SECTION + k
    tri = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=2)  # (S-1, 10, 2, 3), outward
    faces = tri.reshape(-1, 3)
    faces.flags.writeable = False  # cached: shared by every mesh with this many stations
    return faces


@lru_cache(maxsize=2)
def _cap_template(flip: bool) -> np.ndarray:
    rows = []
    for j in range(4):
        rj, rj1, lj1, lj = j, j + 1, _SECTION - 2 - j, _SECTION - 1 - j
        rows += [[rj, rj1, lj1], [rj, lj1, lj]]
    faces = np.array(rows, dtype=np.int64)
    return faces[:, ::-1].copy() if flip else faces


def _cap_faces(base: int, flip: bool) -> np.ndarray:
    """An end face of the loft: ladder quads ``(R_j, R_j+1, L_j+1, L_j)``, j = 0..3 (8 triangles)."""
    return _cap_template(flip) + base


@lru_cache(maxsize=None)
def _unit_cylinder() -> Tuple[np.ndarray, np.ndarray]:
    """Unit ring ``(n, 2)`` (cos, sin from the bottom) and the faces of a closed cylinder of it."""
    n = _WHEEL_SEGMENTS
    ang = -np.pi / 2 + 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    ring[0] = (0.0, -1.0)  # exactly on the ground
    k = np.arange(n)
    k1 = (k + 1) % n
    side = np.concatenate([np.column_stack([k, k1, n + k1]), np.column_stack([k, n + k1, n + k])])
    caps = np.concatenate([np.column_stack([np.full(n, 2 * n), k1, k]),
                           np.column_stack([np.full(n, 2 * n + 1), n + k, n + k1])])
    return ring, np.concatenate([side, caps])[:, ::-1].astype(np.int64)  # outward


def _wheels(axles: np.ndarray, radius: float, y_ranges: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Closed cylinders across y (``_WHEEL_SEGMENTS`` sides, a vertex at the bottom) of ``radius``
    centred at height ``radius`` over every axle, one per ``(y0, y1)`` row of ``y_ranges``."""
    ring, faces = _unit_cylinder()
    n = len(ring)
    cx = np.repeat(axles, len(y_ranges))
    y0, y1 = np.tile(y_ranges[:, 0], len(axles)), np.tile(y_ranges[:, 1], len(axles))
    m = len(cx)
    verts = np.empty((m, 2 * n + 2, 3))
    verts[:, :n, 0] = verts[:, n:2 * n, 0] = cx[:, None] + radius * ring[None, :, 0]
    verts[:, :n, 2] = verts[:, n:2 * n, 2] = radius + radius * ring[None, :, 1]
    verts[:, :n, 1], verts[:, n:2 * n, 1] = y0[:, None], y1[:, None]
    verts[:, 2 * n:, 0] = cx[:, None]
    verts[:, 2 * n:, 2] = radius
    verts[:, 2 * n, 1], verts[:, 2 * n + 1, 1] = y0, y1
    offsets = (np.arange(m) * (2 * n + 2))[:, None, None]
    return verts.reshape(-1, 3), (faces[None] + offsets).reshape(-1, 3)


def _box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> Tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box (8 vertices, 12 triangles)."""
    verts = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=np.float64)
    faces = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                      [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], dtype=np.int64)
    return verts, faces


def _interior(fam: Family, x: np.ndarray, sec: np.ndarray, zt: np.ndarray, zs: np.ndarray, l: float, w: float,
              r: float) -> Tuple[float, float, float, float, float, float] | None:
    """The interior block ``(x0, x1, y0, y1, z0, z1)``: along the side windows (between the
    corner arcs), 0.1 m in from the body's sides, from above the arches to halfway up the
    windows; None where the cabin is too small for one."""
    x0 = max(fam.side_glass[0] * l - 0.1, -l / 2 + r + 0.05)
    x1 = min(max(fam.side_glass[1], fam.windscreen[1]) * l - 0.1, l / 2 - r - 0.05)
    inside = (x >= x0) & (x <= x1)
    if x1 - x0 < 0.3 or not inside.any():
        return None
    z0 = float(sec[inside, 0, 2].max()) + 0.03
    z1 = float(zs[inside].min() + 0.5 * (zt[inside] - zs[inside]).min())
    half = min(0.38 * w, float(sec[inside, 4, 1].min()) - 0.1)
    if z1 - z0 < 0.1 or half < 0.2:
        return None
    return x0, x1, -half, half, z0, z1


def box_mesh(hx: float, hy: float, hz: float) -> VehicleMesh:
    """An axis-aligned box centred on the origin, all ``body`` (for comparisons with the box caster)."""
    v, f = _box(-hx, hx, -hy, hy, -hz, hz)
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
    x = _stations(fam, l, r, axles, radius, gap)
    sec, zt, zs = _sections(fam, x, l, w, h, r, axles, radius, gap)
    n = len(x)
    verts = [sec.reshape(-1, 3)]
    faces = [_loft_faces(n)]
    mats = [_loft_materials(fam, x, zt, zs, l, h, r).repeat(2, axis=1).ravel()]
    for base, flip, glass in ((0, True, fam.rear_glass), ((n - 1) * _SECTION, False, fam.front_glass)):
        cap = _cap_faces(base, flip)
        m = np.full(len(cap), BODY, dtype=np.int8)
        if glass and zt[base // _SECTION] - zs[base // _SECTION] > 0.05 * h:
            m[6:] = GLASS  # the quad between the belt and the top
        faces.append(cap)
        mats.append(m)
    count = len(verts[0])
    width = min(0.3, 0.15 * w)
    y_out = w / 2 - 0.03
    v, f = _wheels(axles, radius, np.array([[y_out - width, y_out], [-y_out, -y_out + width]]))
    verts.append(v)
    faces.append(f + count)
    mats.append(np.full(len(f), WHEEL, dtype=np.int8))
    count += len(v)
    block = _interior(fam, x, sec, zt, zs, l, w, r)
    if block is not None:
        v, f = _box(*block)
        verts.append(v)
        faces.append(f + count)
        mats.append(np.full(len(f), INTERIOR, dtype=np.int8))
        count += len(v)
    if mirror_overhang > 0:
        xm = float(np.clip(fam.windscreen[1] * l, -l / 2 + 0.1, l / 2 - r))
        z0 = float(zs[np.searchsorted(x, xm).clip(0, n - 1)])
        z1 = min(z0 + 0.16, h)
        for side in (1.0, -1.0):
            y_in, y_out = side * (w / 2 - 0.05), side * (w / 2 + mirror_overhang)
            v, f = _box(xm - 0.1, xm, min(y_in, y_out), max(y_in, y_out), z0, z1)
            verts.append(v)
            faces.append(f + count)
            mats.append(np.full(len(f), BODY, dtype=np.int8))
            count += len(v)
    return VehicleMesh(np.concatenate(verts), np.concatenate(faces), np.concatenate(mats))
