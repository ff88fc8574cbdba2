"""What a simulated frame contains: ray-castable primitives, the ground and the labelled objects.

Everything here is in the *world frame* of one frame: x forward along the ego
vehicle, y left, z up, origin on the ground directly below the sensor (so the
sensor sits at ``(0, 0, mount_height)``). :mod:`cornerpoint3d.sim.frame` moves
points and boxes to the domain's points frame at the end.

Primitives are stored as flat arrays for the numba ray caster:

- ``kind (P,)`` int8: ``BOX`` (an oriented box, yaw about z), ``CYLINDER`` (vertical) or
  ``VOLUME`` (an ellipsoid of foliage, yaw about z, that a ray enters and stops in at a random
  depth; ``scenery.model: detailed``) or ``PANEL`` (a see-through box, a fence: the same
  through the box);
- ``params (P, 8)`` float64: box ``(cx, cy, cz, hx, hy, hz, cos yaw, sin yaw)``,
  cylinder ``(cx, cy, z_bottom, z_top, radius, 0, 0, 0)``, volume as a box with the
  ellipsoid's half axes, panel as a box;
- ``reflectivity (P,)`` in [0, 1];
- ``owner (P,)`` int32: index of the labelled object the primitive belongs to, or -1;
- ``medium (P, 2)`` float64: a volume's or panel's mean free path (m) and the seed of its per-ray depths
  (0, 0 for a solid).

With ``vehicles.model: meshes`` the vehicles are not primitives but :class:`VehicleMeshes`:
the triangles of every vehicle of the frame (:mod:`cornerpoint3d.sim.vehicle_mesh`), ray cast
by :mod:`cornerpoint3d.sim.mesh_raycast`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from cornerpoint3d.sim.vehicle_mesh import MATERIALS, VehicleMesh

BOX = 0
CYLINDER = 1
VOLUME = 2
PANEL = 3


@dataclass
class Ground:
    """Height field ``z = slope_x * x + slope_y * y + sum_k amp_k sin(kx_k x + ky_k y + phase_k) - offset``.

    ``offset`` makes the height 0 at the origin (below the sensor). ``waves`` is
    ``(K, 4)`` rows ``(amp, kx, ky, phase)``. ``roughness`` is the per-point
    height noise (1 sigma) applied to ground returns, ``reflectivity`` the asphalt's.
    """

    slope_x: float = 0.0
    slope_y: float = 0.0
    waves: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    roughness: float = 0.0
    reflectivity: float = 0.25

    @functools.cached_property
    def offset(self) -> float:
        """The waves' height at the origin (computed once: the layout asks the height of every object)."""
        return float(np.sum(self.waves[:, 0] * np.sin(self.waves[:, 3]))) if len(self.waves) else 0.0

    @functools.cached_property
    def _wave_rows(self) -> tuple:
        return tuple(tuple(float(v) for v in row) for row in self.waves)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ground height at ``(x, y)`` (any matching shapes)."""
        if isinstance(x, float) and isinstance(y, float):  # one point (the layout's): the same sums on floats
            z = self.slope_x * x + self.slope_y * y - self.offset
            for amp, kx, ky, ph in self._wave_rows:
                z = z + amp * np.sin(kx * x + ky * y + ph)
            return np.float64(z)
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        z = self.slope_x * x + self.slope_y * y - self.offset
        for amp, kx, ky, ph in self.waves:
            z = z + amp * np.sin(kx * x + ky * y + ph)
        return z

    def packed(self) -> np.ndarray:
        """``(3 + 4K,)`` array for the ray caster: slope_x, slope_y, offset, then the waves."""
        return np.concatenate([[self.slope_x, self.slope_y, self.offset], self.waves.ravel()]).astype(np.float64)


class PrimitiveBuilder:
    """Collects primitives, then freezes them into arrays (:meth:`build`)."""

    def __init__(self) -> None:
        self._kind: List[int] = []
        self._params: List[List[float]] = []
        self._refl: List[float] = []
        self._owner: List[int] = []
        self._medium: List[List[float]] = []

    def add_box(self, cx: float, cy: float, cz: float, hx: float, hy: float, hz: float, yaw: float,
                reflectivity: float, owner: int = -1) -> None:
        self._kind.append(BOX)
        self._params.append([cx, cy, cz, hx, hy, hz, float(np.cos(yaw)), float(np.sin(yaw))])
        self._refl.append(reflectivity)
        self._owner.append(owner)
        self._medium.append([0.0, 0.0])

    def add_cylinder(self, cx: float, cy: float, z0: float, z1: float, radius: float, reflectivity: float,
                     owner: int = -1) -> None:
        self._kind.append(CYLINDER)
        self._params.append([cx, cy, z0, z1, radius, 0.0, 0.0, 0.0])
        self._refl.append(reflectivity)
        self._owner.append(owner)
        self._medium.append([0.0, 0.0])

    def add_volume(self, cx: float, cy: float, cz: float, rx: float, ry: float, rz: float, yaw: float,
                   reflectivity: float, free_path: float, seed: Optional[int] = None, panel: bool = False) -> None:
        """An ellipsoid of foliage (half axes ``rx, ry, rz``), or with ``panel`` a see-through box
        of those half sizes: a ray that enters it stops after an exponential depth of mean
        ``free_path`` (drawn per ray from ``seed``; by default a hash of the place and size,
        Python's float hashing being the same in every run), or passes through."""
        if seed is None:
            seed = hash((cx, cy, cz, rx, ry, rz)) & (2 ** 52 - 1)
        self._kind.append(PANEL if panel else VOLUME)
        self._params.append([cx, cy, cz, rx, ry, rz, float(np.cos(yaw)), float(np.sin(yaw))])
        self._refl.append(reflectivity)
        self._owner.append(-1)
        self._medium.append([free_path, float(seed)])

    def add_parts(self, parts: np.ndarray, x: float, y: float, z_bottom: float, yaw: float,
                  reflectivity: float, owner: int) -> None:
        """Place object parts ``(K, 7)`` (see :mod:`cornerpoint3d.sim.shapes`) at a pose."""
        c, s = np.cos(yaw), np.sin(yaw)
        for px, py, pz, hx, hy, hz, rscale in parts:
            self.add_box(x + px * c - py * s, y + px * s + py * c, z_bottom + pz, hx, hy, hz, yaw,
                         float(np.clip(reflectivity * rscale, 0.0, 1.0)), owner)

    def build(self) -> "Primitives":
        n = len(self._kind)
        return Primitives(
            kind=np.array(self._kind, dtype=np.int8).reshape(n),
            params=np.array(self._params, dtype=np.float64).reshape(n, 8),
            reflectivity=np.array(self._refl, dtype=np.float64).reshape(n),
            owner=np.array(self._owner, dtype=np.int32).reshape(n),
            medium=np.array(self._medium, dtype=np.float64).reshape(n, 2),
        )


@dataclass
class Primitives:
    kind: np.ndarray
    params: np.ndarray
    reflectivity: np.ndarray
    owner: np.ndarray
    medium: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        if self.medium is None:
            self.medium = np.zeros((len(self.kind), 2))

    def __len__(self) -> int:
        return len(self.kind)

    def bev_circles(self) -> np.ndarray:
        """Bounding circles ``(P, 3)`` = (cx, cy, radius) in BEV, for the azimuth prefilter."""
        p = self.params
        r = np.where((self.kind == BOX) | (self.kind == PANEL), np.hypot(p[:, 3], p[:, 4]), p[:, 4])
        r = np.where(self.kind == VOLUME, np.maximum(p[:, 3], p[:, 4]), r)
        return np.column_stack([p[:, 0], p[:, 1], r])

    def z_range(self) -> "tuple[np.ndarray, np.ndarray]":
        """The lowest and highest z ``(P,)`` of each primitive (boxes turn about z only)."""
        p = self.params
        cyl = self.kind == CYLINDER
        return np.where(cyl, p[:, 2], p[:, 2] - p[:, 5]), np.where(cyl, p[:, 3], p[:, 2] + p[:, 5])

    def select(self, mask: np.ndarray) -> "Primitives":
        return Primitives(self.kind[mask], self.params[mask], self.reflectivity[mask], self.owner[mask],
                          self.medium[mask])


@dataclass
class VehicleMeshes:
    """The vehicle triangles of one frame, world frame.

    A *surface* is one material of one vehicle: surface ``K * i + m`` is material ``m`` of the
    i-th vehicle added (K = ``len(vehicle_mesh.MATERIALS)``).

    Attributes:
        vertices: ``(V, 3)`` float32.
        faces: ``(F, 3)`` int32.
        surface: ``(F,)`` int64, the surface of each triangle.
        surface_reflectivity: ``(K N,)`` the vehicle's paint reflectivity (material factors
            are applied by the ray caster).
        surface_owner: ``(K N,)`` int32, the labelled object of each surface.
        circles: ``(N, 3)`` BEV bounding circles (cx, cy, r) of the vehicles.
        bounds: ``(N, 2, 3)`` the axis-aligned bounding box (lower, upper corner) of each vehicle.
        azimuths: ``(N, 2)`` the azimuth range seen from the sensor's axis (from its vertices:
            the azimuth is monotonic along a straight edge), lower end first; ``(-pi, pi)``
            when the vehicle stands around the axis.
    """

    vertices: np.ndarray
    faces: np.ndarray
    surface: np.ndarray
    surface_reflectivity: np.ndarray
    surface_owner: np.ndarray
    circles: np.ndarray
    bounds: np.ndarray
    azimuths: np.ndarray

    def __len__(self) -> int:
        return len(self.circles)

    @property
    def material(self) -> np.ndarray:
        """``(F,)`` material id of each triangle."""
        return self.surface % len(MATERIALS)

    @property
    def vehicle(self) -> np.ndarray:
        """``(F,)`` index (order added) of the vehicle of each triangle."""
        return self.surface // len(MATERIALS)


class VehicleMeshBuilder:
    """Collects vehicle meshes and their poses, then places and concatenates them (:meth:`build`)."""

    def __init__(self) -> None:
        self._meshes: List[VehicleMesh] = []
        self._poses: List[List[float]] = []
        self._refl: List[float] = []
        self._owner: List[int] = []

    def add(self, mesh: VehicleMesh, x: float, y: float, z_bottom: float, yaw: float, reflectivity: float,
            owner: int) -> None:
        self._meshes.append(mesh)
        self._poses.append([x, y, z_bottom, yaw])
        self._refl.append(reflectivity)
        self._owner.append(owner)

    def build(self) -> VehicleMeshes:
        n = len(self._owner)
        k = len(MATERIALS)
        refl = np.repeat(np.array(self._refl, dtype=np.float64), k)
        owner = np.repeat(np.array(self._owner, dtype=np.int32), k)
        if n == 0:
            return VehicleMeshes(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32), np.zeros(0, np.int64),
                                 refl, owner, np.zeros((0, 3)), np.zeros((0, 2, 3)), np.zeros((0, 2)))
        counts = np.array([len(m.vertices) for m in self._meshes])
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        pose = np.repeat(np.array(self._poses, dtype=np.float64), counts, axis=0)  # per vertex
        local = np.concatenate([m.vertices for m in self._meshes])
        c, s = np.cos(pose[:, 3]), np.sin(pose[:, 3])
        verts = np.column_stack([pose[:, 0] + local[:, 0] * c - local[:, 1] * s,
                                 pose[:, 1] + local[:, 0] * s + local[:, 1] * c, pose[:, 2] + local[:, 2]])
        faces = np.concatenate([m.faces + o for m, o in zip(self._meshes, start)])
        surface = np.concatenate([i * k + m.material.astype(np.int64) for i, m in enumerate(self._meshes)])
        centre = np.array(self._poses, dtype=np.float64)[:, :2]
        r = np.maximum.reduceat(np.hypot(verts[:, 0] - pose[:, 0], verts[:, 1] - pose[:, 1]), start)
        bounds = np.stack([np.minimum.reduceat(verts, start), np.maximum.reduceat(verts, start)], axis=1)
        heading = np.arctan2(centre[:, 1], centre[:, 0])
        rel = (np.arctan2(verts[:, 1], verts[:, 0]) - np.repeat(heading, counts) + np.pi) % (2 * np.pi) - np.pi
        azimuths = heading[:, None] + np.column_stack([np.minimum.reduceat(rel, start),
                                                       np.maximum.reduceat(rel, start)])
        around = np.hypot(centre[:, 0], centre[:, 1]) <= r
        azimuths[around] = [-np.pi, np.pi]
        return VehicleMeshes(vertices=verts.astype(np.float32), faces=faces.astype(np.int32), surface=surface,
                             surface_reflectivity=refl, surface_owner=owner,
                             circles=np.column_stack([centre, r]), bounds=bounds, azimuths=azimuths)


@dataclass
class Scene:
    """One frame's world.

    Attributes:
        primitives: everything the rays can hit except the ground.
        ground: the ground height field.
        boxes: ``(M, 7)`` tight label boxes of the objects, world frame.
        names: ``(M,)`` class names.
        meshes: the vehicles as triangle meshes (``vehicles.model: meshes``), else None (the
            vehicles are primitives).
    """

    primitives: Primitives
    ground: Ground
    boxes: np.ndarray
    names: np.ndarray
    meshes: Optional[VehicleMeshes] = None
