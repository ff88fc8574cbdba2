"""The detailed scenery of ``scenery.model: detailed``: foliage volumes, building facades with
window recesses, and street furniture (see ``sim/config_scenery.py``).

Real LiDAR scans of streets (docs/simulator.md, "Where the simulation differs from real KITTI")
show trees and hedges as returns scattered through a volume and walls with recesses, and many
small clusters (posts, signs, bins, bollards) beside the road. Here, in the world frame of
``scene.py``:

- **foliage** (:func:`crown`, :func:`hedge`, :func:`bush`, :func:`tree_line`): ellipsoid
  volumes (``scene.VOLUME``) with a mean free path drawn from the config's range; a tree crown
  is a main ellipsoid and two smaller lobes set off it, a hedge a row of overlapping
  ellipsoids of varying height, a tree line a row of trees (trunk and crown) behind the road;
- **walls** (:func:`wall`): pieces with gates, solid or see-through fences (``scene.PANEL``);
- **facade** (:func:`facade`): the building's block set back by the recess depth (the window
  plane, darker: glass), piers and floor bands at the face between the windows;
- **street furniture** (:func:`furniture`): a sign (a thin post and a bright plate), a
  bollard, a bin, a utility post or a small bush, standing on the sidewalk.

A volume's seed of its per-ray depths is a hash of its place and size (``PrimitiveBuilder.add_volume``).
Every function draws from the generator it is given (the frame's scenery generator, spawned
from the frame's), so the labelled objects stay those of ``scenery.model: boxes``.
"""

from __future__ import annotations

import math
from typing import List, Tuple

import numpy as np

from cornerpoint3d.sim.config_scenery import SceneryConfig
from cornerpoint3d.sim.scene import PrimitiveBuilder

#: Darkening of the window plane behind a facade's piers (glass returns little at 905 nm).
GLASS_FACTOR = 0.35
#: Street furniture kinds and their shares.
FURNITURE = {"sign": 0.3, "bollard": 0.25, "post": 0.2, "bin": 0.15, "bush": 0.1}


def _at(x: float, y: float, heading: float, along: float, across: float) -> Tuple[float, float]:
    """World point ``along`` metres ahead of and ``across`` to the left of ``(x, y)`` along ``heading``."""
    c, s = math.cos(heading), math.sin(heading)
    return x + along * c - across * s, y + along * s + across * c


def crown(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float,
          z0: float, z1: float, radius: float, reflectivity: float) -> None:
    """A tree crown between heights ``z0`` and ``z1``, ``radius`` wide: a main ellipsoid and two lobes."""
    rz = (z1 - z0) / 2
    lo, hi = sc.crown_free_path
    u = rng.random(13)
    path = lo + (hi - lo) * u[0]
    builder.add_volume(x, y, z0 + rz, radius, radius, rz, 0.0, reflectivity, path)
    for a, d, r, dz, h, f in u[1:].reshape(2, 6):
        a, d, r = 2 * math.pi * a, (0.2 + 0.3 * d) * radius, (0.45 + 0.25 * r) * radius
        builder.add_volume(x + d * math.cos(a), y + d * math.sin(a), z0 + rz * (0.6 + 0.8 * dz), r, r,
                           rz * (0.5 + 0.3 * h), 0.0, reflectivity * (0.8 + 0.4 * f), path)


def hedge(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float, z0: float,
          height: float, half_length: float, half_depth: float, yaw: float, reflectivity: float) -> None:
    """A planted strip from ground height ``z0`` along ``yaw``: hedge pieces of 3-9 m with gaps of
    0.6-3 m (driveways, paths, gaps in the planting), each a :func:`hedge_piece`."""
    along = -half_length
    while along < half_length - 0.5:
        piece = min(float(rng.uniform(3.0, 9.0)), half_length - along)
        cx, cy = _at(x, y, yaw, along + piece / 2, 0.0)
        hedge_piece(builder, sc, rng, cx, cy, z0, height * rng.uniform(0.8, 1.25), piece / 2, half_depth, yaw,
                    reflectivity)
        along += piece + rng.uniform(0.6, 3.0)


def hedge_piece(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float,
                z0: float, height: float, half_length: float, half_depth: float, yaw: float,
                reflectivity: float) -> None:
    """A hedge from ground height ``z0``: overlapping ellipsoids along its length (heading ``yaw``)."""
    path = float(rng.uniform(*sc.hedge_free_path))
    a = min(half_length, float(rng.uniform(0.8, 1.6)))
    n = max(1, int(np.ceil((2 * half_length - 2 * a) / (1.3 * a))) + 1)
    for k in range(n):
        along = 0.0 if n == 1 else -half_length + a + k * (2 * half_length - 2 * a) / (n - 1)
        cx, cy = _at(x, y, yaw, along, 0.0)
        rz = height * rng.uniform(0.85, 1.15) / 2
        builder.add_volume(cx, cy, z0 + rz, a * 1.15, half_depth, rz + 0.1, yaw,
                           float(np.clip(reflectivity * rng.uniform(0.85, 1.15), 0.0, 1.0)), path)


def wall(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float, z0: float,
         height: float, half_length: float, half_depth: float, yaw: float, reflectivity: float) -> None:
    """A boundary from ground height ``z0`` along ``yaw``: pieces of 3-12 m with gates of 1-4 m,
    each (``fence_prob``) a fence, posts every 2-3 m and a see-through panel (mesh, railings:
    free path ``fence_free_path``), else a solid wall."""
    along = -half_length
    while along < half_length - 0.5:
        piece = min(float(rng.uniform(3.0, 12.0)), half_length - along)
        cx, cy = _at(x, y, yaw, along + piece / 2, 0.0)
        if rng.random() < sc.fence_prob:
            posts = max(2, int(round(piece / rng.uniform(2.0, 3.0))) + 1)
            for k in range(posts):
                px, py = _at(x, y, yaw, along + 0.05 + k * (piece - 0.1) / (posts - 1), 0.0)
                builder.add_cylinder(px, py, z0 - 0.1, z0 + height, 0.05, reflectivity)
            builder.add_volume(cx, cy, z0 + height / 2, piece / 2, 0.03, height / 2, yaw, reflectivity,
                               float(rng.uniform(*sc.fence_free_path)), panel=True)
        else:
            builder.add_box(cx, cy, z0 + height / 2 - 0.1, piece / 2, half_depth, height / 2 + 0.1, yaw, reflectivity)
        along += piece + rng.uniform(1.0, 4.0)


def bush(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float, z0: float,
         size: Tuple[float, float], height: float, yaw: float, reflectivity: float) -> None:
    """A bush (one ellipsoid) on the ground at ``z0``."""
    rz = height / 2
    builder.add_volume(x, y, z0 + rz, size[0] / 2, size[1] / 2, rz + 0.05, yaw, reflectivity,
                       float(rng.uniform(*sc.hedge_free_path)))


def tree_line(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float,
              z0: float, height: float, half_length: float, half_depth: float, heading: float,
              reflectivity: float) -> None:
    """A row of trees filling a ``2 half_length x 2 half_depth`` plot up to ``height`` above ``z0``."""
    along = -half_length + rng.uniform(0.5, 3.0)
    while along < half_length:
        r = min(float(rng.uniform(1.5, 3.5)), half_depth, max(height / 2 - 0.5, 0.5))
        tx, ty = _at(x, y, heading, along, rng.uniform(-1.0, 1.0) * max(half_depth - r, 0.0))
        base = z0 + rng.uniform(1.2, 2.5)
        top = max(z0 + height * rng.uniform(0.7, 1.0), base + 2 * r)
        builder.add_cylinder(tx, ty, z0 - 0.1, base + 0.5, rng.uniform(0.12, 0.3), reflectivity * 0.5)
        crown(builder, sc, rng, tx, ty, base, top, r, reflectivity)
        along += rng.uniform(1.2, 2.2) * r


def facade(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, x: float, y: float, z0: float,
           height: float, half_length: float, half_depth: float, heading: float, street_side: float,
           reflectivity: float) -> None:
    """A building block (centre ``x, y``, bottom ``z0``, ``height`` tall) whose face toward the
    street (local ``-street_side`` across ``heading``) has window recesses between piers and
    floor bands. The block with its piers fills exactly the block's box."""
    recess = min(float(rng.uniform(*sc.facade_recess)), half_depth)
    face = -street_side * half_depth  # the face's offset across the street, from the centre
    hz = height / 2
    bx, by = _at(x, y, heading, 0.0, street_side * recess / 2)
    builder.add_box(bx, by, z0 + hz, half_length, half_depth - recess / 2, hz, heading,
                    reflectivity * GLASS_FACTOR)
    across = face + street_side * recess / 2
    pier = float(rng.uniform(0.4, 1.0))
    spacing = float(rng.uniform(2.2, 4.0))
    n = max(2, int(round(2 * half_length / spacing)) + 1)
    for k in range(n):
        along = -half_length + pier / 2 + k * (2 * half_length - pier) / (n - 1)
        px, py = _at(x, y, heading, along, across)
        builder.add_box(px, py, z0 + hz, pier / 2, recess / 2, hz, heading, reflectivity)
    floor = float(rng.uniform(2.8, 3.6))
    sill = float(rng.uniform(0.8, 1.6))
    bottom = z0
    top = z0 + height
    z = bottom + 0.5 + rng.uniform(0.0, 0.8)  # the plinth: the building stands 0.5 m into the ground
    builder.add_box(*_at(x, y, heading, 0.0, across), (bottom + z) / 2, half_length, recess / 2, (z - bottom) / 2,
                    heading, reflectivity)
    z += floor - sill
    while z + sill < top:
        builder.add_box(*_at(x, y, heading, 0.0, across), z + sill / 2, half_length, recess / 2, sill / 2, heading,
                        reflectivity)
        z += floor
    if z < top:  # the parapet
        builder.add_box(*_at(x, y, heading, 0.0, across), (z + top) / 2, half_length, recess / 2, (top - z) / 2,
                        heading, reflectivity)


def furniture(builder: PrimitiveBuilder, sc: SceneryConfig, rng: np.random.Generator, kind: str, x: float,
              y: float, z0: float, heading: float) -> None:
    """One piece of street furniture of ``kind`` (:data:`FURNITURE`) standing at ``(x, y, z0)``;
    a sign's plate faces along ``heading``."""
    if kind == "sign":
        top = z0 + rng.uniform(2.0, 3.2)
        builder.add_cylinder(x, y, z0 - 0.1, top, rng.uniform(0.03, 0.05), rng.uniform(0.2, 0.5))
        half = rng.uniform(0.25, 0.45)
        builder.add_box(x, y, top - half, 0.02, half, half, heading, rng.uniform(0.6, 0.95))
    elif kind == "bollard":
        builder.add_cylinder(x, y, z0 - 0.1, z0 + rng.uniform(0.7, 1.1), rng.uniform(0.05, 0.1), rng.uniform(0.2, 0.6))
    elif kind == "post":
        builder.add_cylinder(x, y, z0 - 0.1, z0 + rng.uniform(4.0, 8.0), rng.uniform(0.06, 0.12), rng.uniform(0.2, 0.5))
    elif kind == "bin":
        builder.add_cylinder(x, y, z0 - 0.1, z0 + rng.uniform(0.9, 1.2), rng.uniform(0.25, 0.35), rng.uniform(0.1, 0.4))
    else:
        size = rng.uniform(0.5, 1.2, 2)
        bush(builder, sc, rng, x, y, z0 - 0.1, (float(size[0]), float(size[1])), float(rng.uniform(0.5, 1.2)),
             float(rng.uniform(0, np.pi)), float(rng.uniform(0.3, 0.6)))


_KINDS = list(FURNITURE)
_CUMULATIVE = np.cumsum([FURNITURE[n] for n in _KINDS]) / sum(FURNITURE.values())


def furniture_kinds(rng: np.random.Generator, n: int) -> List[str]:
    """``n`` kinds of :data:`FURNITURE` drawn by their shares."""
    pick = np.minimum(np.searchsorted(_CUMULATIVE, rng.random(n), side="right"), len(_KINDS) - 1)
    return [_KINDS[int(i)] for i in pick]
