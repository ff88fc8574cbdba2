"""The arrays of one vehicle mesh, compiled (numba): the construction that
:func:`cornerpoint3d.sim.vehicle_mesh.vehicle_mesh` describes (body loft, end faces, wheels,
interior block, mirrors), in one call per vehicle instead of a hundred numpy calls.

A family enters as :class:`Profile` (arrays and floats, see ``vehicle_mesh.Family``); every
figure is computed in the same order of operations as the numpy description in the
``vehicle_mesh`` docstring, so the vertices are those of that construction.
"""

from __future__ import annotations

from typing import NamedTuple, Tuple

import numba
import numpy as np

BODY, GLASS, WHEEL, LIGHT, INTERIOR = 0, 1, 2, 3, 4  # vehicle_mesh.MATERIALS
SECTION = 10  # vertices per body cross-section
WHEEL_SEGMENTS = 12
ARC_SIN = np.sin(np.linspace(0.0, np.pi / 2, 6))  # loft stations on a plan-view corner arc
ARCH_COS = np.cos(np.linspace(0.0, np.pi, 9))  # loft stations over a wheel arch
END_ZONE = 0.45  # metres (at most 0.2 l) at each end over which the end faces' slope is drawn in
_BOX_FACES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                       [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], dtype=np.int64)


class Profile(NamedTuple):
    """A family as the kernel takes it: ``top_x``/``top_z`` the top line (front first), the
    ranges as ``(lo, hi)`` arrays, ``pillars`` an array, the rest floats (fractions as in
    ``vehicle_mesh.Family``)."""

    top_x: np.ndarray
    top_z: np.ndarray
    windscreen: np.ndarray
    rear_window: np.ndarray
    side_glass: np.ndarray
    pillars: np.ndarray
    belt: float
    clearance: float
    tumblehome: float
    light_lo: float
    light_hi: float
    front_glass: bool
    rear_glass: bool
    nose_front: float
    nose_rear: float
    undercut: float
    sill_tuck: float


def unit_cylinder() -> Tuple[np.ndarray, np.ndarray]:
    """Unit ring ``(n, 2)`` (cos, sin from the bottom) and the faces of a closed cylinder of it."""
    n = WHEEL_SEGMENTS
    ang = -np.pi / 2 + 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    ring[0] = (0.0, -1.0)  # exactly on the ground
    k = np.arange(n)
    k1 = (k + 1) % n
    side = np.concatenate([np.column_stack([k, k1, n + k1]), np.column_stack([k, n + k1, n + k])])
    caps = np.concatenate([np.column_stack([np.full(n, 2 * n), k1, k]),
                           np.column_stack([np.full(n, 2 * n + 1), n + k, n + k1])])
    return ring, np.ascontiguousarray(np.concatenate([side, caps])[:, ::-1].astype(np.int64))  # outward


RING, CYLINDER_FACES = unit_cylinder()


@numba.njit(cache=True)
def _stations(p: Profile, l: float, r: float, axles: np.ndarray, radius: float, gap: float) -> np.ndarray:
    """Loft stations along x: the corner arcs, the profile's break points, the glass and pillar
    edges and the wheel arches (sorted, duplicates to 1e-9 m merged)."""
    n_arc, n_arch = len(ARC_SIN), len(ARCH_COS)
    x = np.empty(2 * n_arc + len(axles) * n_arch + len(p.top_x) + 6 + 2 * len(p.pillars) + 2)
    for i in range(n_arc):
        x[i] = l / 2 - r + r * ARC_SIN[i]
        x[n_arc + i] = -x[i]
    k = 2 * n_arc
    for a in range(len(axles)):
        for i in range(n_arch):
            x[k] = axles[a] + (radius + gap) * ARCH_COS[i]
            k += 1
    for v in p.top_x:
        x[k] = v * l
        k += 1
    for pair in (p.windscreen, p.rear_window, p.side_glass):
        x[k], x[k + 1] = pair[0] * l, pair[1] * l
        k += 2
    for v in p.pillars:
        x[k], x[k + 1] = v * l + -0.06, v * l + 0.06
        k += 2
    x[k], x[k + 1] = -l / 2, l / 2
    return np.unique(np.round(np.minimum(np.maximum(x, -l / 2), l / 2), 9))


@numba.njit(cache=True)
def _sections(p: Profile, x: np.ndarray, l: float, w: float, h: float, r: float, axles: np.ndarray,
              radius: float, gap: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Section vertices ``(S, 10, 3)``, top heights ``(S,)`` and belt heights ``(S,)``."""
    s = len(x)
    zt = np.interp(x, p.top_x[::-1] * l, p.top_z[::-1] * h)
    verts = np.empty((s, SECTION, 3))
    zs = np.empty(s)
    for i in range(s):
        into = max(abs(x[i]) - (l / 2 - r), 0.0)
        yb = w / 2 - r + np.sqrt(max(r * r - into * into, 0.0))
        d = np.abs(x[i] - axles).min()  # to the nearest axle
        arch = radius + np.sqrt(max((radius + gap) ** 2 - d * d, 0.0))
        zb = max(p.clearance * h, arch) if d < radius + gap else p.clearance * h
        zs[i] = min(p.belt * h, zt[i])
        zb = min(zb, zs[i])
        zl0 = min(max(p.light_lo * p.belt * h, zb), zs[i])
        zl1 = min(max(p.light_hi * p.belt * h, zl0), zs[i])
        rise = (zt[i] - zs[i]) / max(h * (1.0 - p.belt), 1e-9)
        yr = max(yb - p.tumblehome * w * rise, 0.3 * yb)
        for k in range(SECTION):
            verts[i, k, 0] = x[i]
            verts[i, k, 1] = yb if k < 4 else -yb
        verts[i, 4, 1], verts[i, 5, 1] = yr, -yr
        for k, z in enumerate((zb, zl0, zl1, zs[i], zt[i])):
            verts[i, k, 2] = z
            verts[i, SECTION - 1 - k, 2] = z
    return verts, zt, zs


@numba.njit(cache=True)
def _shape(p: Profile, sec: np.ndarray, l: float) -> None:
    """Draw the sections in where a real body is not at its box (in place, vertex heights kept).

    - Sides: the widest line is the light band's top (the shoulder); the sill vertex lies
      ``sill_tuck`` inside it, the light band's bottom half that.
    - Ends, in side view: the body reaches ``+-l/2`` only at the light band's bottom (the bumper
      line); the end face's top edge lies ``nose_front`` / ``nose_rear`` behind it, its bottom
      edge ``undercut`` (linear in height between). Over the last ``END_ZONE`` metres of each end
      the x of a vertex is compressed toward that end's line, so the stations keep their order.
    """
    zone = min(END_ZONE, 0.2 * l)
    a = l / 2 - zone
    tuck = (p.sill_tuck, 0.5 * p.sill_tuck)
    for i in range(sec.shape[0]):
        zb, zl0, zs = sec[i, 0, 2], sec[i, 1, 2], sec[i, 3, 2]
        for k in range(SECTION):
            j = k if k < SECTION // 2 else SECTION - 1 - k
            if j < 2:
                y = sec[i, k, 1]
                sec[i, k, 1] = y - np.sign(y) * min(tuck[j], 0.5 * abs(y))
            x = sec[i, k, 0]
            if abs(x) <= a:
                continue
            z = sec[i, k, 2]
            if z < zl0:
                rec = p.undercut * (zl0 - z) / max(zl0 - zb, 1e-9)
            else:
                rec = (p.nose_front if x > 0 else p.nose_rear) * min((z - zl0) / max(zs - zl0, 1e-9), 1.0)
            rec = min(rec, 0.8 * zone)
            sec[i, k, 0] = np.sign(x) * (a + (abs(x) - a) * (zone - rec) / zone)


@numba.njit(cache=True)
def _loft(p: Profile, x: np.ndarray, zt: np.ndarray, zs: np.ndarray, l: float, h: float, r: float
          ) -> Tuple[np.ndarray, np.ndarray]:
    """Faces ``((S - 1) * 20, 3)`` of the quads between consecutive sections (outward) and their
    materials: the light band at the corners, side glass between the pillars, windscreen and
    rear window on top."""
    s = len(x)
    faces = np.empty(((s - 1) * SECTION * 2, 3), np.int64)
    mat = np.full((s - 1) * SECTION * 2, BODY, np.int8)
    q = 0
    for i in range(s - 1):
        xm = (x[i] + x[i + 1]) / 2
        rise = (min(zt[i], zt[i + 1]) - max(zs[i], zs[i + 1])) > 0.05 * h
        side = (xm > p.side_glass[0] * l) and (xm < p.side_glass[1] * l) and rise
        for v in p.pillars:
            side = side and abs(xm - v * l) > 0.06
        top = ((xm > p.windscreen[0] * l) and (xm < p.windscreen[1] * l)) or \
              ((xm > p.rear_window[0] * l) and (xm < p.rear_window[1] * l))
        corner = abs(xm) > l / 2 - r
        for k in range(SECTION):
            k1 = (k + 1) % SECTION
            a, b = i * SECTION + k, i * SECTION + k1
            c, d = (i + 1) * SECTION + k1, (i + 1) * SECTION + k
            faces[q, 0], faces[q, 1], faces[q, 2] = a, b, c
            faces[q + 1, 0], faces[q + 1, 1], faces[q + 1, 2] = a, c, d
            m = BODY
            if corner and (k == 1 or k == 7):
                m = LIGHT
            if side and (k == 3 or k == 5):
                m = GLASS
            if top and k == 4:
                m = GLASS
            mat[q], mat[q + 1] = m, m
            q += 2
    return faces, mat


@numba.njit(cache=True)
def _cap(base: int, flip: bool) -> np.ndarray:
    """An end face of the loft: ladder quads ``(R_j, R_j+1, L_j+1, L_j)``, j = 0..3 (8 triangles)."""
    faces = np.empty((8, 3), np.int64)
    for j in range(4):
        rj, rj1, lj1, lj = j, j + 1, SECTION - 2 - j, SECTION - 1 - j
        faces[2 * j, 0], faces[2 * j, 1], faces[2 * j, 2] = rj, rj1, lj1
        faces[2 * j + 1, 0], faces[2 * j + 1, 1], faces[2 * j + 1, 2] = rj, lj1, lj
    if flip:
        faces = faces[:, ::-1].copy()
    return faces + base


@numba.njit(cache=True)
def _wheels(axles: np.ndarray, radius: float, y_ranges: np.ndarray, ring: np.ndarray, cylinder: np.ndarray
            ) -> Tuple[np.ndarray, np.ndarray]:
    """Closed cylinders across y of ``radius`` centred at height ``radius`` over every axle,
    one per ``(y0, y1)`` row of ``y_ranges``."""
    n = len(ring)
    per = 2 * n + 2
    m = len(axles) * len(y_ranges)
    verts = np.empty((m * per, 3))
    faces = np.empty((m * len(cylinder), 3), np.int64)
    w = 0
    for a in range(len(axles)):
        for yr in range(len(y_ranges)):
            cx, y0, y1 = axles[a], y_ranges[yr, 0], y_ranges[yr, 1]
            o = w * per
            for j in range(n):
                vx, vz = cx + radius * ring[j, 0], radius + radius * ring[j, 1]
                verts[o + j, 0], verts[o + j, 1], verts[o + j, 2] = vx, y0, vz
                verts[o + n + j, 0], verts[o + n + j, 1], verts[o + n + j, 2] = vx, y1, vz
            verts[o + 2 * n, 0], verts[o + 2 * n, 1], verts[o + 2 * n, 2] = cx, y0, radius
            verts[o + 2 * n + 1, 0], verts[o + 2 * n + 1, 1], verts[o + 2 * n + 1, 2] = cx, y1, radius
            faces[w * len(cylinder):(w + 1) * len(cylinder)] = cylinder + o
            w += 1
    return verts, faces


@numba.njit(cache=True)
def box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> Tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box (8 vertices, 12 triangles)."""
    verts = np.empty((8, 3))
    i = 0
    for z in (z0, z1):
        for y in (y0, y1):
            for x in (x0, x1):
                verts[i, 0], verts[i, 1], verts[i, 2] = x, y, z
                i += 1
    return verts, _BOX_FACES.copy()


@numba.njit(cache=True)
def _interior(p: Profile, x: np.ndarray, sec: np.ndarray, zt: np.ndarray, zs: np.ndarray, l: float, w: float,
              r: float) -> np.ndarray:
    """The interior block ``(x0, x1, y0, y1, z0, z1)``: along the side windows (between the
    corner arcs), 0.1 m in from the body's sides, from above the arches to halfway up the
    windows; empty where the cabin is too small for one."""
    x0 = max(p.side_glass[0] * l - 0.1, -l / 2 + r + 0.05)
    x1 = min(max(p.side_glass[1], p.windscreen[1]) * l - 0.1, l / 2 - r - 0.05)
    inside = (x >= x0) & (x <= x1)
    if x1 - x0 < 0.3 or not inside.any():
        return np.empty(0)
    idx = np.flatnonzero(inside)
    z0 = sec[idx, 0, 2].max() + 0.03
    z1 = zs[idx].min() + 0.5 * (zt[idx] - zs[idx]).min()
    half = min(0.38 * w, sec[idx, 4, 1].min() - 0.1)
    if z1 - z0 < 0.1 or half < 0.2:
        return np.empty(0)
    return np.array([x0, x1, -half, half, z0, z1])


@numba.njit(cache=True)
def build(p: Profile, l: float, w: float, h: float, r: float, axles: np.ndarray, radius: float, gap: float,
          mirror_overhang: float, ring: np.ndarray, cylinder: np.ndarray
          ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)``, faces ``(F, 3)`` and materials ``(F,)`` of one vehicle (parts in the
    order body loft, rear and front end faces, wheels, interior, mirrors)."""
    x = _stations(p, l, r, axles, radius, gap)
    sec, zt, zs = _sections(p, x, l, w, h, r, axles, radius, gap)
    _shape(p, sec, l)
    n = len(x)
    v_parts, f_parts, m_parts = [sec.reshape(-1, 3)], [], []
    lf, lm = _loft(p, x, zt, zs, l, h, r)
    f_parts.append(lf)
    m_parts.append(lm)
    for base, flip, glass in ((0, True, p.rear_glass), ((n - 1) * SECTION, False, p.front_glass)):
        m = np.full(8, BODY, np.int8)
        if glass and zt[base // SECTION] - zs[base // SECTION] > 0.05 * h:
            m[6:] = GLASS  # the quad between the belt and the top
        f_parts.append(_cap(base, flip))
        m_parts.append(m)
    count = n * SECTION
    width = min(0.3, 0.15 * w)
    y_out = w / 2 - 0.03
    wv, wf = _wheels(axles, radius, np.array([[y_out - width, y_out], [-y_out, -y_out + width]]), ring, cylinder)
    v_parts.append(wv)
    f_parts.append(wf + count)
    m_parts.append(np.full(len(wf), WHEEL, np.int8))
    count += len(wv)
    block = _interior(p, x, sec, zt, zs, l, w, r)
    if len(block):
        bv, bf = box(block[0], block[1], block[2], block[3], block[4], block[5])
        v_parts.append(bv)
        f_parts.append(bf + count)
        m_parts.append(np.full(len(bf), INTERIOR, np.int8))
        count += len(bv)
    if mirror_overhang > 0:
        xm = min(max(p.windscreen[1] * l, -l / 2 + 0.1), l / 2 - r)
        z0 = zs[min(max(np.searchsorted(x, xm), 0), n - 1)]
        z1 = min(z0 + 0.16, h)
        for side in (1.0, -1.0):
            y_in, y_far = side * (w / 2 - 0.05), side * (w / 2 + mirror_overhang)
            bv, bf = box(xm - 0.1, xm, min(y_in, y_far), max(y_in, y_far), z0, z1)
            v_parts.append(bv)
            f_parts.append(bf + count)
            m_parts.append(np.full(len(bf), BODY, np.int8))
            count += len(bv)
    return _stack(v_parts), _stack(f_parts), _stack(m_parts)


@numba.njit(cache=True)
def _stack(parts):
    """The arrays of ``parts`` (a list) one after the other along the first axis."""
    total = 0
    for a in parts:
        total += len(a)
    out = np.empty((total,) + parts[0].shape[1:], parts[0].dtype)
    k = 0
    for a in parts:
        out[k:k + len(a)] = a
        k += len(a)
    return out
