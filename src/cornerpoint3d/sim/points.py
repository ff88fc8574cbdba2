"""The kept returns of a frame as points, in one numba pass each instead of numpy temporaries.

:func:`kept_points` turns the ranges of the kept rays into ``(x, y, z)``, and
:func:`pack_points` writes the float32 ``(x, y, z, intensity)`` rows. They do the arithmetic of
the numpy expressions they replace in :func:`cornerpoint3d.sim.frame.simulate_scene`, in the
same order and in float64, and take the sines and cosines of the azimuths and elevations from
numpy (one value per firing and per beam), so the points are the same to the last bit; the
random draws stay with the caller.
"""

from __future__ import annotations

from typing import Tuple

import numba
import numpy as np


def kept_points(t: np.ndarray, idx: np.ndarray, noise: np.ndarray, az: np.ndarray, el: np.ndarray,
                sensor_z: float, on_ground: np.ndarray, roughness: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Range ``r = t[idx] + noise`` ``(N,)`` of the kept rays ``idx`` (flattened ``(n_az, n_el)``
    indices) and their points ``(N, 3)``: ``(r cos e cos a, r cos e sin a, sensor_z + r sin e)``,
    plus, on the ground returns ``on_ground`` ``(N,)``, the height noise ``roughness`` (one value
    per ground return, in order; empty for none)."""
    return _kept_points(t, idx, noise, np.cos(az), np.sin(az), np.cos(el), np.sin(el), float(sensor_z),
                        on_ground, roughness, len(roughness) > 0)


@numba.njit(cache=True)
def _kept_points(t, idx, noise, cos_az, sin_az, cos_el, sin_el, sensor_z, on_ground, roughness, rough):
    n, n_el = len(idx), len(cos_el)
    r = np.empty(n)
    xyz = np.empty((n, 3))
    g = 0
    for k in range(n):
        j, i = idx[k] // n_el, idx[k] % n_el
        rk = t[idx[k]] + noise[k]
        rc = rk * cos_el[i]
        r[k] = rk
        xyz[k, 0] = rc * cos_az[j]
        xyz[k, 1] = rc * sin_az[j]
        z = sensor_z + rk * sin_el[i]
        if rough and on_ground[k]:
            z += roughness[g]
            g += 1
        xyz[k, 2] = z
    return r, xyz


@numba.njit(cache=True)
def pack_points(xyz: np.ndarray, inten: np.ndarray, noise: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``(N, 4)`` float32 rows ``(xyz + offset, clip(inten + noise, 0, 1))``."""
    n = len(xyz)
    out = np.empty((n, 4), np.float32)
    for k in range(n):
        out[k, 0] = np.float32(xyz[k, 0] + offset[0])
        out[k, 1] = np.float32(xyz[k, 1] + offset[1])
        out[k, 2] = np.float32(xyz[k, 2] + offset[2])
        out[k, 3] = np.float32(min(max(inten[k] + noise[k], 0.0), 1.0))
    return out
