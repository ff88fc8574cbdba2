"""First hits of the LiDAR rays on vehicle meshes (Embree, through ``embreex``), merged with the
hits of the box caster on everything else.

The structures, the pedestrians, the cyclists and the ground stay with
:func:`cornerpoint3d.sim.raycast.cast` (numba, exact ground); the vehicle triangles
(:class:`cornerpoint3d.sim.scene.VehicleMeshes`) go into one Embree scene. Only the rays
inside a vehicle's window (the azimuths of its BEV bounding circle, the elevations of its
height range) are cast against it; a ray keeps the nearer of its two first hits. The choice
of Embree, and its speed against the box caster and Open3D, are in docs/simulator.md
("Ray tracing against meshes"; ``benchmarks/mesh_raycast_speed.py``).

Materials (``vehicles.materials``): a ray whose first hit is a surface with ``transmit`` /
``drop`` > 0 draws one uniform number u: u < transmit passes it through (the ray goes on from
just behind the hit, up to :data:`MAX_PASSES` times), transmit <= u < transmit + drop loses the
return (the ray still counts as hitting the object for the visible fraction). The draws come
from the generator passed in, in ray order, so a frame is deterministic per seed.

The rays an object would receive alone (the occlusion label): its first hits, plus each
window ray whose first hit is another vehicle cast again from where it enters the object's
bounding box (see :func:`_alone_counts`).

Embree casts in single precision (vertices and ray in float32): first hits agree with the
box caster's float64 slab test to about 1e-5 m at 40 m (benchmarks/mesh_raycast_speed.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

import numba
import numpy as np

from cornerpoint3d.errors import InputError
from cornerpoint3d.sim import embree
from cornerpoint3d.sim.config import VehicleConfig
from cornerpoint3d.sim.scene import VehicleMeshes
from cornerpoint3d.sim.vehicle_mesh import MATERIALS

#: How often a ray goes on through a surface (glass).
MAX_PASSES = 8
#: How many other vehicles' surfaces a ray is walked through inside an object's bounding box.
WALK_PASSES = 16
#: How far behind a hit a ray that goes on restarts (m).
STEP = 1e-3

_DEVICE: Dict[str, object] = {}


def _embree():
    """The ``embreex`` modules, imported on first use (one clear line when it is missing)."""
    try:
        from embreex import rtcore, rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError:
        raise InputError("vehicles.model: meshes needs the Embree ray tracer: "
                         "pip install 'cornerpoint3d[sim3]' (or: pip install embreex)") from None
    return rtcore, rtcore_scene, TriangleMesh


def require_embree(source: Optional[Union[str, Path]] = None) -> None:
    """Raise the :class:`InputError` of :func:`_embree`, naming ``source`` (the domain file) if
    given, when ``embreex`` does not import."""
    try:
        _embree()
    except InputError as e:
        raise InputError(e.message, source) from None


class MeshScene:
    """One Embree scene of a frame's vehicle triangles; :meth:`first_hits` casts rays.

    The triangles go to Embree as shared buffers and the rays are cast from a numba loop
    (:mod:`cornerpoint3d.sim.embree`); where that binding does not find the library, through
    ``embreex`` (the same library, the triangles as they are: the same hits to float32 rounding).
    """

    def __init__(self, meshes: VehicleMeshes) -> None:
        rtcore, rtcore_scene, triangle_mesh = _embree()
        self.meshes = meshes
        self.vehicle = meshes.vehicle  # (F,) vehicle of each triangle
        self.empty = len(meshes.faces) == 0
        self._shared = None
        if self.empty:
            return
        vertices = np.ascontiguousarray(meshes.vertices, np.float32)
        if embree.load() is not None:
            self._shared = embree.SharedScene(vertices, meshes.faces, meshes.surface)
            return
        if "device" not in _DEVICE:
            _DEVICE["device"] = rtcore.EmbreeDevice()
        self._scene = rtcore_scene.EmbreeScene(_DEVICE["device"])
        triangle_mesh(self._scene, vertices, np.ascontiguousarray(meshes.faces, np.int32))

    def _run(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray
             ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Embree's (tfar, primID, Ng) of float32 rays."""
        if self._shared is not None:
            return self._shared.run(origins, directions, tfar)
        out = self._scene.run(origins, directions, dists=tfar.copy(), output=1)
        return out["tfar"], out["primID"].astype(np.int64), out["Ng"]

    def first_hits(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray
                   ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance (float64, inf = none), triangle (-1 = none) and |cos incidence| of each ray."""
        n = len(origins)
        if self.empty or n == 0:
            return np.full(n, np.inf), np.full(n, -1, np.int64), np.zeros(n)
        t32, tri, ng32 = self._run(np.ascontiguousarray(origins, np.float32),
                                   np.ascontiguousarray(directions, np.float32),
                                   np.ascontiguousarray(tfar, np.float32))
        t, cosi = _distance_and_cos(t32, tri, ng32, np.ascontiguousarray(directions, np.float64))
        return t, tri, cosi


@numba.njit(cache=True)
def _distance_and_cos(t32: np.ndarray, tri: np.ndarray, ng32: np.ndarray, directions: np.ndarray
                      ) -> Tuple[np.ndarray, np.ndarray]:
    """Embree's float32 hit distances as float64 (inf where no hit) and |cos| between the
    geometric normal and the (float64) direction (0 where no hit)."""
    n = len(tri)
    t, cosi = np.full(n, np.inf), np.zeros(n)
    for k in range(n):
        if tri[k] >= 0:
            x, y, z = np.float64(ng32[k, 0]), np.float64(ng32[k, 1]), np.float64(ng32[k, 2])
            norm = max(np.sqrt(x * x + y * y + z * z), 1e-30)
            t[k] = np.float64(t32[k])
            cosi[k] = abs(x * directions[k, 0] + y * directions[k, 1] + z * directions[k, 2]) / norm
    return t, cosi


def ray_windows(meshes: VehicleMeshes, az: np.ndarray, el: np.ndarray, sensor_z: float
                ) -> List[Tuple[np.ndarray, int, int]]:
    """Per vehicle, the rays that can reach it: azimuth indices (its azimuth range, one firing
    wider each side) and the elevation index range ``[lo, hi)`` of its bounding circle and height
    (``az`` evenly spaced and increasing, ``el`` decreasing)."""
    n_az, n_el = len(az), len(el)
    step = 2 * np.pi / n_az
    c = meshes.circles
    d, r = np.hypot(c[:, 0], c[:, 1]), c[:, 2]
    first = np.floor((meshes.azimuths[:, 0] - az[0]) / step).astype(np.int64) - 1
    last = np.ceil((meshes.azimuths[:, 1] - az[0]) / step).astype(np.int64) + 1
    dist = np.stack([d - r, d + r], axis=1)  # near, far
    angles = np.arctan2(meshes.bounds[:, :, 2, None] - sensor_z, dist[:, None, :]).reshape(len(d), 4)
    inside = (el[None, :] >= angles.min(axis=1)[:, None] - 1e-9) & (el[None, :] <= angles.max(axis=1)[:, None] + 1e-9)
    any_inside = inside.any(axis=1)
    lo = np.where(any_inside, inside.argmax(axis=1), 0)
    hi = np.where(any_inside, n_el - inside[:, ::-1].argmax(axis=1), 0)
    out = []
    for k in range(len(d)):
        if d[k] <= r[k] + 1e-6:
            out.append((np.arange(n_az), 0, n_el))
        else:
            out.append((_azimuth_run(int(first[k]), int(last[k]), n_az), int(lo[k]), int(hi[k])))
    return out


def _azimuth_run(first: int, last: int, n_az: int) -> np.ndarray:
    """The sorted distinct azimuth indices ``[first, last]`` modulo ``n_az``."""
    m = last - first + 1
    if m >= n_az:
        return np.arange(n_az)
    if m <= 0:
        return np.arange(0)
    a = first % n_az
    if a + m <= n_az:
        return np.arange(a, a + m)
    return np.concatenate([np.arange(a + m - n_az), np.arange(a, n_az)])


@dataclass
class MeshHits:
    """The vehicle hits that replace the box caster's, if any, of the rays cast at the vehicles
    (``rays``, the rays of their windows); the same per ray (flattened ``(n_az * n_el,)``, all
    ``n_rays``) are the properties :attr:`t`, :attr:`surface`, :attr:`triangle`, :attr:`cosi`
    and :attr:`lost`.

    Attributes:
        rays: ``(R,)`` the rays cast (flattened indices, increasing).
        n_rays: how many rays the frame has.
        ray_t: ``(R,)`` range of the final hit on a vehicle (inf where the box caster's hit stands).
        ray_surface: the surface hit (-1 where none).
        ray_triangle: the triangle hit (-1 where none).
        ray_cosi: |cos incidence| of that hit.
        ray_lost: whether a surface dropped the return (``drop``).
        alone: ``(N,)`` rays that would hit each vehicle if it stood alone.
    """

    rays: np.ndarray
    n_rays: int
    ray_t: np.ndarray
    ray_surface: np.ndarray
    ray_triangle: np.ndarray
    ray_cosi: np.ndarray
    ray_lost: np.ndarray
    alone: np.ndarray

    def _full(self, values: np.ndarray, fill: object) -> np.ndarray:
        out = np.full(self.n_rays, fill, dtype=values.dtype)
        out[self.rays] = values
        return out

    @property
    def t(self) -> np.ndarray:
        """Per ray: range of the final hit on a vehicle (inf where the box caster's hit stands)."""
        return self._full(self.ray_t, np.inf)

    @property
    def surface(self) -> np.ndarray:
        """Per ray: the surface hit (-1 where none)."""
        return self._full(self.ray_surface, -1)

    @property
    def triangle(self) -> np.ndarray:
        """Per ray: the triangle hit (-1 where none)."""
        return self._full(self.ray_triangle, -1)

    @property
    def cosi(self) -> np.ndarray:
        """Per ray: |cos incidence| of the hit (0 where none)."""
        return self._full(self.ray_cosi, 0.0)

    @property
    def lost(self) -> np.ndarray:
        """Per ray: whether a surface dropped the return."""
        return self._full(self.ray_lost, False)

    def merge_into(self, t: np.ndarray, hit: np.ndarray, cosi: np.ndarray, first: int) -> None:
        """Put the vehicle hits into the box caster's flattened ``t``, ``hit`` and ``cosi``, in
        place: where a ray hits a surface, its range, ``first + surface`` and its |cos incidence|."""
        _merge(self.rays, self.ray_t, self.ray_surface, self.ray_cosi, first, t, hit, cosi)


@numba.njit(cache=True)
def _merge(rays, m_t, m_surface, m_cosi, first, t, hit, cosi):
    for k in range(len(rays)):
        if m_surface[k] >= 0:
            t[rays[k]], hit[rays[k]], cosi[rays[k]] = m_t[k], first + m_surface[k], m_cosi[k]


def _material_table(vehicles: VehicleConfig) -> Tuple[np.ndarray, np.ndarray]:
    mats = [vehicles.material(m) for m in MATERIALS]
    return np.array([m.transmit for m in mats]), np.array([m.drop for m in mats])


def cast_meshes(meshes: VehicleMeshes, vehicles: VehicleConfig, az: np.ndarray, el: np.ndarray, sensor_z: float,
                t_other: np.ndarray, min_range: float, max_range: float, rng: np.random.Generator) -> MeshHits:
    """Vehicle hits of every ray nearer than the box caster's ``t_other`` (flattened, -1 = none).

    See the module docstring for the materials and the counts of rays an object would get alone.
    """
    n_el = len(el)
    n_rays = len(az) * n_el
    if len(meshes) == 0:
        none = np.zeros(0, dtype=np.int64)
        return MeshHits(none, n_rays, np.zeros(0), none, none, np.zeros(0), np.zeros(0, dtype=bool), none)
    scene = MeshScene(meshes)
    windows = ray_windows(meshes, az, el, sensor_z)
    grid = np.zeros((len(az), n_el), dtype=bool)
    for idx, lo, hi in windows:
        grid[idx, lo:hi] = True
    rays = np.flatnonzero(grid.ravel())
    j, i = rays // n_el, rays % n_el
    cos_e = np.cos(el)
    dirs = np.column_stack([cos_e[i] * np.cos(az)[j], cos_e[i] * np.sin(az)[j], np.sin(el)[i]])
    sensor = np.array([0.0, 0.0, sensor_z])
    t, tri, cosi = scene.first_hits(np.broadcast_to(sensor, dirs.shape), dirs, np.full(len(rays), max_range))
    alone = _alone_counts(scene, windows, n_el, rays, dirs, t, tri, sensor, min_range, max_range)
    t_out = np.full(len(rays), np.inf)
    surf_out = np.full(len(rays), -1, np.int64)
    tri_out = np.full(len(rays), -1, np.int64)
    cos_out = np.zeros(len(rays))
    lost = np.zeros(len(rays), dtype=bool)

    limit = np.where(t_other[rays] >= 0, t_other[rays], max_range)
    transmit, drop = _material_table(vehicles)
    base = np.zeros(len(rays))  # distance walked so far along each ray
    active = np.arange(len(rays))
    out = (t_out, surf_out, tri_out, cos_out)
    for _ in range(MAX_PASSES):
        active, total, mat, chance = _record(active, t, tri, cosi, base, limit, meshes.surface, len(MATERIALS),
                                             transmit, drop, *out)
        if len(active) == 0:
            break
        u = np.ones(len(active))
        u[chance] = rng.random(int(chance.sum()))
        active = _go_on(active, total, mat, u, transmit, drop, base, STEP, lost, *out)
        if len(active) == 0:
            break
        d = dirs[active]
        t, tri, cosi = scene.first_hits(sensor + base[active, None] * d, d, limit[active] - base[active])
    return MeshHits(rays, n_rays, t_out, surf_out, tri_out, cos_out, lost, alone)


@numba.njit(cache=True)
def _record(active, t, tri, cosi, base, limit, surface_of, n_materials, transmit, drop, t_out, surf_out, tri_out,
            cos_out):
    """One pass of :func:`cast_meshes`: of the ``active`` rays (positions among the cast rays),
    those whose hit (range ``t`` from ``base``) lies before their ``limit``, the hit written to the
    outputs (indexed as the cast rays); returns them, their ranges, their hits' materials and
    whether those may pass or drop."""
    keep = np.empty(len(active), np.int64)
    total = np.empty(len(active))
    mat = np.empty(len(active), np.int64)
    chance = np.empty(len(active), np.bool_)
    m = 0
    for k in range(len(active)):
        a = active[k]
        if not (np.isfinite(t[k]) and base[a] + t[k] < limit[a]):
            continue
        surface = surface_of[tri[k]]
        keep[m], total[m], mat[m] = a, base[a] + t[k], surface % n_materials
        t_out[a], surf_out[a], tri_out[a], cos_out[a] = total[m], surface, tri[k], cosi[k]
        chance[m] = (transmit[mat[m]] + drop[mat[m]]) > 0
        m += 1
    return keep[:m].copy(), total[:m].copy(), mat[:m].copy(), chance[:m].copy()


@numba.njit(cache=True)
def _go_on(active, total, mat, u, transmit, drop, base, step, lost, t_out, surf_out, tri_out, cos_out):
    """After :func:`_record`, the draws ``u``: a return lost (``transmit <= u < transmit + drop``),
    or the ray going on (``u < transmit``: its hit cleared, its ``base`` just behind the hit);
    returns the rays that go on."""
    on = np.empty(len(active), np.int64)
    m = 0
    for k in range(len(active)):
        ray = active[k]
        lost[ray] = u[k] >= transmit[mat[k]] and u[k] < transmit[mat[k]] + drop[mat[k]]
        if u[k] < transmit[mat[k]]:
            t_out[ray], surf_out[ray], tri_out[ray], cos_out[ray] = np.inf, -1, -1, 0.0
            on[m] = active[k]
            base[active[k]] = total[k] + step
            m += 1
    return on[:m].copy()


def _alone_counts(scene: MeshScene, windows: List[Tuple[np.ndarray, int, int]], n_el: int, rays: np.ndarray,
                  dirs: np.ndarray, t: np.ndarray, tri: np.ndarray, sensor: np.ndarray, min_range: float,
                  max_range: float) -> np.ndarray:
    """Rays ``(N,)`` that would hit each vehicle alone: its first hits, plus the window rays that
    reach it behind other vehicles. Those are cast again from where they enter the vehicle's
    axis-aligned bounding box, which holds no other vehicle when the boxes are apart (the layout's
    occupancy keeps them apart); a hit on another vehicle inside it is walked through."""
    meshes = scene.meshes
    if not windows:
        return np.zeros(0, dtype=np.int64)
    w_idx = np.concatenate([idx for idx, _, _ in windows]).astype(np.int64)
    w_start = np.cumsum([0] + [len(idx) for idx, _, _ in windows]).astype(np.int64)
    w_el = np.array([(lo, hi) for _, lo, hi in windows], dtype=np.int64).reshape(len(windows), 2)
    counts, pv, pr, base, end = _window_counts(w_idx, w_start, w_el, n_el, rays, tri, scene.vehicle, t, min_range,
                                               max_range, meshes.bounds, dirs, sensor, STEP)
    for _ in range(WALK_PASSES):
        if len(pv) == 0:
            break
        d = dirs[pr]
        tt, tr, _ = scene.first_hits(sensor + base[:, None] * d, d, np.maximum(end - base, 1e-6))
        found = tr >= 0
        hv = np.where(found, scene.vehicle[np.maximum(tr, 0)], -1)
        total = base + tt
        mine = found & (hv == pv)
        ok = mine & (total >= min_range) & (total < max_range)
        np.add.at(counts, pv[ok], 1)
        more = found & ~mine
        pv, pr, base, end = pv[more], pr[more], total[more] + STEP, end[more]
    return counts


@numba.njit(cache=True)
def _window_counts(w_idx, w_start, w_el, n_el, rays, tri, vehicle, t, min_range, max_range, bounds, dirs, sensor, step):
    """The first hits of each vehicle ``k`` among its window's rays (azimuth indices
    ``w_idx[w_start[k]:w_start[k + 1]]``, elevation indices ``w_el[k]``), and its window rays whose
    first hit is another vehicle, as (vehicle, cast ray) pairs ``pv, pr`` with the ranges ``base,
    end`` where the ray is inside the vehicle's bounding box (grown by ``step``; the slab test, an
    axis the ray runs along bounding nothing), those that pass through it."""
    n = len(w_start) - 1
    counts = np.zeros(n, np.int64)
    slot = np.empty(rays.max() + 1 if len(rays) else 0, np.int64)
    for p in range(len(rays)):
        slot[rays[p]] = p  # ray id -> position among the cast rays (the windows read no other)
    size = 0
    for k in range(n):
        size += (w_start[k + 1] - w_start[k]) * max(w_el[k, 1] - w_el[k, 0], 0)
    pv, pr = np.empty(size, np.int64), np.empty(size, np.int64)
    base, end = np.empty(size), np.empty(size)
    big = np.finfo(np.float64).max
    m = 0
    for k in range(n):
        for q in range(w_start[k], w_start[k + 1]):
            for e in range(w_el[k, 0], w_el[k, 1]):
                p = slot[w_idx[q] * n_el + e]
                if tri[p] < 0:
                    continue
                hv = vehicle[tri[p]]
                if hv == k:
                    if min_range <= t[p] < max_range:
                        counts[k] += 1
                    continue
                enter, leave = -np.inf, np.inf
                for a in range(3):
                    inv = 1.0 / dirs[p, a] if dirs[p, a] != 0.0 else (np.inf if not np.signbit(dirs[p, a]) else -np.inf)
                    t1 = (bounds[k, 0, a] - step - sensor[a]) * inv
                    t2 = (bounds[k, 1, a] + step - sensor[a]) * inv
                    t1 = -np.inf if np.isnan(t1) else (big if t1 == np.inf else (-big if t1 == -np.inf else t1))
                    t2 = np.inf if np.isnan(t2) else (big if t2 == np.inf else (-big if t2 == -np.inf else t2))
                    enter = max(enter, min(t1, t2))
                    leave = min(leave, max(t1, t2))
                if leave > max(enter, 0.0):
                    pv[m], pr[m], base[m], end[m] = k, p, max(enter, 0.0), leave
                    m += 1
    return counts, pv[:m].copy(), pr[:m].copy(), base[:m].copy(), end[:m].copy()
