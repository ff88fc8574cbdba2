"""The returns of a frame and their points, in one numba pass each instead of numpy temporaries.

:func:`ray_returns` finds the rays that return (in range, not dropped out), :func:`kept_points`
turns the ranges of the kept rays into ``(x, y, z)``, and :func:`pack_points` writes the float32
``(x, y, z, intensity)`` rows. They do the arithmetic of the numpy expressions they replace in
:func:`cornerpoint3d.sim.frame.simulate_scene` (see its module docstring for the model), in the
same order and in float64, and take the sines and cosines of the azimuths and elevations from
numpy (one value per firing and per beam), so the points are the same to the last bit; the
random draws stay with the caller.
"""

from __future__ import annotations

from typing import Tuple

import numba
import numpy as np

from cornerpoint3d.sim.raycast import GROUND_HIT, NO_HIT


@numba.njit(cache=True)
def ray_returns(t: np.ndarray, hit: np.ndarray, u: np.ndarray, refl_all: np.ndarray, owner_all: np.ndarray,
                ground: int, min_range: float, dropout: float, dropout_dark: float, dark_range: float,
                lost: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per ray (flattened ``(n_az, n_el)``): the reflectivity of its hit (``refl_all[hit]``, the
    ground's, index ``ground``, for the ground and for rays without a valid hit), the object it
    hits (``owner_all[hit]``, -1 for none) and whether it returns: a hit (``hit`` not
    ``NO_HIT``) at ``t >= min_range`` whose uniform draw ``u`` is at least the loss probability
    ``dropout + dropout_dark (1 - refl) min((t / dark_range)^2, 1)``, not ``lost`` (empty: none)."""
    n = len(t)
    refl = np.empty(n)
    owner = np.empty(n, np.int64)
    keep = np.empty(n, np.bool_)
    has_lost = len(lost) > 0
    for k in range(n):
        valid = hit[k] != NO_HIT and t[k] >= min_range
        p = hit[k] if valid and hit[k] != GROUND_HIT else ground
        refl[k] = refl_all[p]
        owner[k] = owner_all[p] if valid else -1
        fade = t[k] / dark_range
        fade = min(fade * fade, 1.0)
        p_lost = dropout + dropout_dark * (1.0 - refl[k]) * fade
        keep[k] = valid and u[k] >= p_lost and not (has_lost and lost[k])
    return refl, owner, keep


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
