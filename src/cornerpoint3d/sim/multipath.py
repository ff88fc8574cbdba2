"""Multipath ghosts of the lowest beams (``reflectivity.ghosts``), a sensor effect of real scans.

In the real KITTI frames of ``tests/data/real`` (docs/simulator.md, "Detailed scenery and
reflectivity") about half the frames hold 5-20 returns of the lowest beams (elevation -19 to
-23 deg), almost all within 15 deg of straight ahead or behind, reported 10-50 m away, i.e.
metres *below* the road, with an intensity of about 0: the beam, mirrored by the road or the
car's own bonnet, comes back over a longer path. Here a Poisson number of the lowest beams'
ground returns in those two cones (``GHOST_BEAMS`` of the beams, ``GHOST_HALF_ANGLE``) is
moved along its beam to ``GHOST_STRETCH`` times its range and darkened.
"""

from __future__ import annotations

import numpy as np

GHOST_BEAMS = 0.125
GHOST_HALF_ANGLE = np.radians(15.0)
GHOST_STRETCH = (2.5, 10.0)
GHOST_DARK = 0.1


def add_ghosts(xyz: np.ndarray, inten: np.ndarray, r: np.ndarray, a: np.ndarray, e: np.ndarray,
               candidates: np.ndarray, sensor_z: float, mean: float, rng: np.random.Generator) -> None:
    """Turn a Poisson(``mean``) number of the ``candidates`` (``(N,)`` mask of ground returns of
    the lowest beams, see the module doc) into ghosts, in place: ``xyz`` ``(N, 3)`` and ``inten``
    of returns at range ``r``, azimuth ``a`` and elevation ``e``."""
    pool = np.flatnonzero(candidates)
    ahead = np.abs(np.arctan2(np.sin(a[pool]), np.cos(a[pool])))
    pool = pool[(ahead <= GHOST_HALF_ANGLE) | (ahead >= np.pi - GHOST_HALF_ANGLE)]
    n = min(int(rng.poisson(mean)), len(pool))
    if n == 0:
        return
    pick = np.sort(rng.choice(pool, n, replace=False))
    rg = r[pick] * rng.uniform(*GHOST_STRETCH, n)
    ce = np.cos(e[pick])
    xyz[pick] = np.column_stack([rg * ce * np.cos(a[pick]), rg * ce * np.sin(a[pick]), sensor_z + rg * np.sin(e[pick])])
    inten[pick] *= GHOST_DARK


def lowest_beams(e: np.ndarray, elevations: np.ndarray) -> np.ndarray:
    """Mask ``(N,)`` of the returns of elevation ``e`` on the lowest :data:`GHOST_BEAMS` of the beams."""
    k = max(1, int(round(GHOST_BEAMS * len(elevations))))
    return e <= np.sort(elevations)[k - 1]
