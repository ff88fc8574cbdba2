"""First-hit ray casting of a spinning LiDAR against the scene primitives and the ground (numba).

All rays start at the sensor, ``(0, 0, sensor_z)`` in the world frame. Ray
``(j, i)`` has azimuth ``az[j]`` and elevation ``el[i]``; its unit direction is
``(cos el cos az, cos el sin az, sin el)``.

Prefilter: the ring is cut into ``n_sectors`` azimuth sectors. Each primitive's
BEV bounding circle spans an azimuth interval seen from the sensor; the
primitive is listed in every sector that interval touches, sorted by its
nearest horizontal distance ``d - r``. A ray walks its sector's list in that
order and stops as soon as the next primitive's nearest horizontal distance
exceeds the horizontal distance of the best hit so far, so a ray tests only
the few primitives in front of its first hit. Occlusion and self-occlusion are
nothing but this first hit: the far faces of an object are never reached.
The ground wins a tie with a primitive. Where the ground's range is sure to lie within the
sensor's (each fixed-point step below lands between the ranges of the plane shifted up and down
by the sum of the waves' amplitudes), the ray walks the primitives first, up to the far one of
those two ranges, and intersects the ground only when no primitive lies before the near one:
the same first hit, without the ground's sines on the rays that a building or a car stops.

Intersections: oriented boxes by the slab test in the box frame; vertical
cylinders by the quadratic on the side plus the two caps; the ground height
field by three fixed-point steps from the tilted plane (exact for a plane; the
waves are a few centimetres over tens of metres, so the steps converge fast).

Volumes (foliage, ``scene.VOLUME``): the ray's chord through the ellipsoid (the quadratic in
the frame where it is the unit sphere); the ray stops at an exponential depth of the volume's
mean free path past its entry, or passes through when that lies beyond the exit (Beer-Lambert
transmission ``exp(-chord / free path)``); a see-through panel (``scene.PANEL``: a fence of mesh
or railings) the same through its box, with the face's incidence. The depth and a foliage
return's |cos incidence| (a leaf's orientation: uniform) are hashes (splitmix64) of the volume's seed and the ray's
index, so a frame is the same for the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numba
import numpy as np

from cornerpoint3d.sim.scene import BOX, CYLINDER, VOLUME, Primitives

GROUND_HIT = -1
NO_HIT = -2
_EPS = 1e-9


@dataclass
class SectorIndex:
    """CSR lists of primitives per azimuth sector (sorted by near distance).

    Attributes:
        start: ``(S + 1,)`` offsets into ``items``.
        items: primitive indices.
        near: ``(P,)`` nearest horizontal distance of each primitive's bounding circle.
    """

    start: np.ndarray
    items: np.ndarray
    near: np.ndarray
    n_sectors: int


def build_sector_index(prims: Primitives, n_sectors: int) -> SectorIndex:
    """Bin primitives by the azimuth interval of their BEV bounding circle (vectorised)."""
    circles = prims.bev_circles()
    n = len(circles)
    width = 2 * np.pi / n_sectors
    if n == 0:
        return SectorIndex(np.zeros(n_sectors + 1, np.int64), np.zeros(0, np.int64), np.zeros(0), n_sectors)
    d = np.hypot(circles[:, 0], circles[:, 1])
    r = circles[:, 2]
    near = np.maximum(d - r, 0.0)
    inside = d <= r + 1e-9
    half = np.arcsin(np.clip(r / np.maximum(d, 1e-12), 0.0, 1.0))
    az = np.arctan2(circles[:, 1], circles[:, 0])
    first = np.floor((az - half + np.pi) / width).astype(np.int64)
    last = np.floor((az + half + np.pi) / width).astype(np.int64)
    count = np.where(inside, n_sectors, np.minimum(last - first + 1, n_sectors))
    first = np.where(inside, 0, first)
    owner = np.repeat(np.arange(n), count)
    offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    sector = (first[owner] + offset) % n_sectors
    order = np.lexsort((near[owner], sector))
    sector, owner = sector[order], owner[order]
    start = np.searchsorted(sector, np.arange(n_sectors + 1)).astype(np.int64)
    return SectorIndex(start, owner.astype(np.int64), near, n_sectors)


@numba.njit(cache=True, inline="always")
def _box_span(p, oz, dx, dy, dz):
    """Entry and exit distances and |cos incidence| at the entry of a ray from (0, 0, oz)
    through box ``p``; (-1, -1, 0) if it misses the box's line."""
    c, s = p[6], p[7]
    ox, oy, ozl = -p[0], -p[1], oz - p[2]
    lox = ox * c + oy * s
    loy = -ox * s + oy * c
    ldx = dx * c + dy * s
    ldy = -dx * s + dy * c
    o = (lox, loy, ozl)
    d = (ldx, ldy, dz)
    h = (p[3], p[4], p[5])
    tmin = -1e30
    tmax = 1e30
    axis = 0
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if abs(o[k]) > h[k]:
                return -1.0, -1.0, 0.0
        else:
            t1 = (-h[k] - o[k]) / d[k]
            t2 = (h[k] - o[k]) / d[k]
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > tmin:
                tmin = t1
                axis = k
            if t2 < tmax:
                tmax = t2
            if tmin > tmax:
                return -1.0, -1.0, 0.0
    return tmin, tmax, abs(d[axis])


@numba.njit(cache=True, inline="always")
def _hit_box(p, oz, dx, dy, dz):
    """Entry distance and |cos incidence| of a ray from (0, 0, oz) into box ``p``; (-1, 0) if missed."""
    tmin, tmax, cosi = _box_span(p, oz, dx, dy, dz)
    if tmin <= _EPS:
        return -1.0, 0.0
    return tmin, cosi


@numba.njit(cache=True, inline="always")
def _hit_cylinder(p, oz, dx, dy, dz):
    """Entry distance and |cos incidence| into vertical cylinder ``p``; (-1, 0) if missed."""
    ox, oy = -p[0], -p[1]
    z0, z1, r = p[2], p[3], p[4]
    if ox * ox + oy * oy <= r * r and z0 <= oz <= z1:
        return -1.0, 0.0  # the sensor inside: no surface faces it (as for boxes)
    best = 1e30
    cosi = 0.0
    a = dx * dx + dy * dy
    if a > 1e-12:
        b = 2.0 * (ox * dx + oy * dy)
        cc = ox * ox + oy * oy - r * r
        disc = b * b - 4.0 * a * cc
        if disc >= 0.0:
            t = (-b - np.sqrt(disc)) / (2.0 * a)
            if t > _EPS:
                z = oz + t * dz
                if z0 <= z <= z1:
                    best = t
                    hx = ox + t * dx
                    hy = oy + t * dy
                    cosi = abs(hx * dx + hy * dy) / r
    if abs(dz) > 1e-12:
        for zc in (z0, z1):
            t = (zc - oz) / dz
            if _EPS < t < best:
                hx = ox + t * dx
                hy = oy + t * dy
                if hx * hx + hy * hy <= r * r:
                    best = t
                    cosi = abs(dz)
    if best >= 1e30:
        return -1.0, 0.0
    return best, cosi


@numba.njit(cache=True, inline="always")
def _hash_uniform(seed: np.uint64, ray: np.uint64) -> float:
    """A uniform number in (0, 1) from a seed and a ray index (splitmix64 of their mix)."""
    z = seed * np.uint64(0x9E3779B97F4A7C15) + ray + np.uint64(0x632BE59BD9B4E019)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (float(z >> np.uint64(11)) + 0.5) / 9007199254740992.0


@numba.njit(cache=True, inline="always")
def _stop(t0, t1, medium, ray):
    """Where a ray that enters a volume at ``t0`` and leaves it at ``t1`` stops (an exponential
    depth of the volume's mean free path, ``medium[0]``, hashed from its seed and the ray), or -1
    when it passes through; and a second uniform number of the same ray."""
    seed = np.uint64(medium[1])
    r2 = np.uint64(2) * np.uint64(ray)
    t = max(t0, _EPS) - medium[0] * np.log(_hash_uniform(seed, r2))
    if t >= t1:
        return -1.0, 0.0
    return t, _hash_uniform(seed, r2 + np.uint64(1))


@numba.njit(cache=True, inline="always")
def _hit_volume(p, medium, ray, oz, dx, dy, dz):
    """Stopping distance and |cos incidence| (a leaf's: uniform) of a ray from (0, 0, oz) in
    volume ``p`` (an ellipsoid); (-1, 0) if it misses or passes."""
    c, s = p[6], p[7]
    ox, oy, ozl = -p[0], -p[1], oz - p[2]
    lox = (ox * c + oy * s) / p[3]
    loy = (-ox * s + oy * c) / p[4]
    loz = ozl / p[5]
    ldx = (dx * c + dy * s) / p[3]
    ldy = (-dx * s + dy * c) / p[4]
    ldz = dz / p[5]
    a = ldx * ldx + ldy * ldy + ldz * ldz
    b = lox * ldx + loy * ldy + loz * ldz
    cc = lox * lox + loy * loy + loz * loz - 1.0
    disc = b * b - a * cc
    if disc <= 0.0:
        return -1.0, 0.0
    root = np.sqrt(disc)
    t1 = (-b + root) / a
    if t1 <= _EPS:
        return -1.0, 0.0
    return _stop((-b - root) / a, t1, medium, ray)


@numba.njit(cache=True, inline="always")
def _hit_panel(p, medium, ray, oz, dx, dy, dz):
    """Stopping distance and |cos incidence| (the face's) of a ray from (0, 0, oz) in a
    see-through panel ``p`` (a box of mesh or railing); (-1, 0) if it misses or passes."""
    t0, t1, cosi = _box_span(p, oz, dx, dy, dz)
    if t1 <= _EPS:
        return -1.0, 0.0
    t, _ = _stop(t0, t1, medium, ray)
    return t, cosi


@numba.njit(cache=True, inline="always")
def _ground_height(g, x, y):
    z = g[0] * x + g[1] * y - g[2]
    for k in range((len(g) - 3) // 4):
        b = 3 + 4 * k
        z += g[b] * np.sin(g[b + 1] * x + g[b + 2] * y + g[b + 3])
    return z


@numba.njit(cache=True, inline="always")
def _hit_ground(g, oz, dx, dy, dz):
    denom = g[0] * dx + g[1] * dy - dz
    if denom <= 1e-9:
        return -1.0, 0.0
    t = (oz + g[2]) / denom
    for _ in range(3):
        z_wave = _ground_height(g, t * dx, t * dy) - (g[0] * t * dx + g[1] * t * dy - g[2])
        t = (oz + g[2] - z_wave) / denom
        if t <= 0:
            return -1.0, 0.0
    # Normal of the tilted plane (waves ignored for the incidence angle).
    n = np.sqrt(g[0] * g[0] + g[1] * g[1] + 1.0)
    return t, abs(denom) / n


@numba.njit(cache=True)
def _sector_range(azimuth: float, sec_start: np.ndarray) -> Tuple[int, int]:
    """``[lo, hi)`` slice of ``sec_items`` holding the primitives of ``azimuth``'s sector."""
    n_sec = len(sec_start) - 1
    sector = int(np.floor((azimuth + np.pi) / (2.0 * np.pi / n_sec))) % n_sec
    return sec_start[sector], sec_start[sector + 1]


@numba.njit(cache=True)
def _elevation_table(el: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Cosine and sine of each elevation, computed once for all the firings (a ray's direction is
    ``(cos el cos az, cos el sin az, sin el)``)."""
    cos_el, sin_el = np.empty(len(el)), np.empty(len(el))
    for i in range(len(el)):
        cos_el[i] = np.cos(el[i])
        sin_el[i] = np.sin(el[i])
    return cos_el, sin_el


@numba.njit(cache=True)
def cast_rays(az: np.ndarray, el: np.ndarray, sensor_z: float, sec_start: np.ndarray, sec_items: np.ndarray,
              near: np.ndarray, kind: np.ndarray, params: np.ndarray, medium: np.ndarray, z_low: np.ndarray,
              z_high: np.ndarray, ground: np.ndarray, max_range: float, out_t: np.ndarray, out_hit: np.ndarray,
              out_cos: np.ndarray) -> None:
    """First hit of every ray. Outputs are ``(n_az, n_el)``: range (or -1), primitive index
    (``GROUND_HIT`` = -1, ``NO_HIT`` = -2) and |cos| of the incidence angle. A primitive the ray
    passes above (rising, already above its top ``z_high`` at its nearest horizontal distance)
    or below (falling, already below its bottom ``z_low``) is not tested; the ground goes
    after the primitives where its range is bounded (see the module docstring)."""
    n_el = len(el)
    cos_el, sin_el = _elevation_table(el)
    waves = 0.0
    for b in range(3, len(ground), 4):
        waves += abs(ground[b])
    waves = waves * (1.0 + 1e-9) + 1e-9  # the steps' rounding
    for j in range(len(az)):
        ca = np.cos(az[j])
        sa = np.sin(az[j])
        lo, hi = _sector_range(az[j], sec_start)
        for i in range(len(el)):
            ce = cos_el[i]
            dx, dy, dz = ce * ca, ce * sa, sin_el[i]
            best = max_range
            hit = NO_HIT
            cosi = 0.0
            denom = ground[0] * dx + ground[1] * dy - dz
            t_near = -1.0
            if denom > 1e-9:
                t_near = (sensor_z + ground[2] - waves) / denom * (1.0 - 1e-12)
                t_far = (sensor_z + ground[2] + waves) / denom * (1.0 + 1e-12)
                if t_near > 0.0 and t_far < max_range:
                    best = t_far  # the ground is nearer than that: it is intersected after the primitives
                else:
                    t_near = -1.0
            if t_near < 0.0:
                t, c = _hit_ground(ground, sensor_z, dx, dy, dz)
                if 0.0 < t < best:
                    best = t
                    hit = GROUND_HIT
                    cosi = c
            slope = dz / ce
            for q in range(lo, hi):
                k = sec_items[q]
                if near[k] >= best * ce:
                    break
                z_near = sensor_z + near[k] * slope
                if (slope > 0.0 and z_near > z_high[k] + 1e-9) or (slope < 0.0 and z_near < z_low[k] - 1e-9):
                    continue
                if kind[k] == BOX:
                    t, c = _hit_box(params[k], sensor_z, dx, dy, dz)
                elif kind[k] == CYLINDER:
                    t, c = _hit_cylinder(params[k], sensor_z, dx, dy, dz)
                elif kind[k] == VOLUME:
                    t, c = _hit_volume(params[k], medium[k], j * n_el + i, sensor_z, dx, dy, dz)
                else:
                    t, c = _hit_panel(params[k], medium[k], j * n_el + i, sensor_z, dx, dy, dz)
                if 0.0 < t < best:
                    best = t
                    hit = k
                    cosi = c
            if t_near > 0.0 and (hit == NO_HIT or best >= t_near):
                t, c = _hit_ground(ground, sensor_z, dx, dy, dz)
                if hit == NO_HIT or t <= best:
                    best = t
                    hit = GROUND_HIT
                    cosi = c
            if hit == NO_HIT:
                out_t[j, i] = -1.0
            else:
                out_t[j, i] = best
            out_hit[j, i] = hit
            out_cos[j, i] = cosi


@numba.njit(cache=True)
def count_unoccluded_rays(az: np.ndarray, el: np.ndarray, sensor_z: float, sec_start: np.ndarray,
                          sec_items: np.ndarray, kind: np.ndarray, params: np.ndarray, owner: np.ndarray,
                          n_objects: int, min_range: float, max_range: float) -> np.ndarray:
    """Rays ``(n_objects,)`` that would hit each object if it were alone in the world (each ray
    counted once per object; range limits as for real returns). Only object primitives are given."""
    counts = np.zeros(n_objects, dtype=np.int64)
    last = np.full(n_objects, -1, dtype=np.int64)
    n_el = len(el)
    cos_el, sin_el = _elevation_table(el)
    for j in range(len(az)):
        ca = np.cos(az[j])
        sa = np.sin(az[j])
        lo, hi = _sector_range(az[j], sec_start)
        if lo == hi:
            continue
        for i in range(n_el):
            ce = cos_el[i]
            dx, dy, dz = ce * ca, ce * sa, sin_el[i]
            ray = j * n_el + i
            for q in range(lo, hi):
                k = sec_items[q]
                o = owner[k]
                if last[o] == ray:
                    continue
                if kind[k] == BOX:
                    t, c = _hit_box(params[k], sensor_z, dx, dy, dz)
                else:
                    t, c = _hit_cylinder(params[k], sensor_z, dx, dy, dz)
                if min_range <= t < max_range:
                    counts[o] += 1
                    last[o] = ray
    return counts


def cast(prims: Primitives, ground_packed: np.ndarray, az: np.ndarray, el: np.ndarray, sensor_z: float,
         max_range: float, n_sectors: int = 720) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cast all rays: returns range ``(n_az, n_el)`` (-1 = none), hit index and |cos incidence|."""
    index = build_sector_index(prims, n_sectors)
    shape = (len(az), len(el))
    out_t = np.empty(shape)
    out_hit = np.empty(shape, dtype=np.int64)
    out_cos = np.empty(shape)
    z_low, z_high = prims.z_range()
    cast_rays(az, el, sensor_z, index.start, index.items, index.near, prims.kind, prims.params, prims.medium,
              z_low, z_high, ground_packed, max_range, out_t, out_hit, out_cos)
    return out_t, out_hit, out_cos


def unoccluded_counts(prims: Primitives, n_objects: int, az: np.ndarray, el: np.ndarray, sensor_z: float,
                      min_range: float, max_range: float, n_sectors: int = 720) -> np.ndarray:
    """Per-object ray counts with everything else removed (see :func:`count_unoccluded_rays`)."""
    objs = prims.select(prims.owner >= 0)
    if n_objects == 0:
        return np.zeros(0, dtype=np.int64)
    index = build_sector_index(objs, n_sectors)
    return count_unoccluded_rays(az, el, sensor_z, index.start, index.items, objs.kind, objs.params,
                                 objs.owner.astype(np.int64), n_objects, min_range, max_range)
