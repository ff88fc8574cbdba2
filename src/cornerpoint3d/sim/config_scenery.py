"""The opt-in scenery and reflectivity sections of a domain (``scenery:``, ``reflectivity:``).

Both default to the simulator's version-2 output: a domain that leaves them out is simulated
byte for byte as before. YAML fields::

    scenery:
      model: boxes | detailed       # version-2 boxes and cylinders, or the detailed scenery below
      crown_free_path: [min, max]   # detailed: mean free path (m) of a ray in a tree crown
      crown_base: [min, max]        #   height (m) of a street tree's crown above the ground
      hedge_free_path: [min, max]   #   ... in a hedge or a bush
      fence_prob: float             #   share of the wall pieces that are see-through fences
      fence_free_path: [min, max]   #   ... their mean free path (m): mesh, railings
      furniture_per_100m: float     #   extra street furniture (signs, bollards, bins, posts)
      facade_recess: [min, max]     #   depth (m) of the windows behind a building's face
      tree_line_prob: float         #   share of the far background slots that are a tree line
    reflectivity:
      paint_power: float            # an object's paint: lo + (hi - lo) u^power over its range
      vehicle_paint: [min, max]     # the range of the cars, vans and trucks (default: the entry's)
      ground: [min, max]            # the asphalt's reflectivity, per frame
      ground_texture: float         # per-return spread of the ground's (log-normal sigma)
      structures: float             # factor on the reflectivity of everything else
      angle_floor: float            # intensity = reflectivity (floor + (1 - floor) |cos incidence|)
      object_angle: [floor, power]  # on the labelled objects: floor + (1 - floor) |cos|^power
                                    #   (glossy paint returns little off the normal; default: as above)
      object_dark: float            # share of the returns on labelled objects that are on dark
                                    #   trim (black plastic, rubber, tinted glass): reflectivity x 0.1
      ghosts: float                 # multipath ghosts of the lowest beams per frame (sim/multipath.py)

With ``scenery.model: detailed`` (:mod:`cornerpoint3d.sim.scenery`) tree crowns, hedges,
bushes and tree lines are volumes a ray enters and stops in at a random depth (exponential,
of the mean free path: the returns scatter through the foliage, and a ray may pass through),
building faces have window recesses between piers and floor bands, and more, smaller street
furniture stands on the sidewalks. The labelled objects, their sizes and poses are those of
``boxes`` for the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional, Tuple

import numpy as np


def _check_pair(name: str, pair: Tuple[float, float], lo: float = 0.0) -> None:
    if pair[0] < lo or pair[1] < pair[0]:
        raise ValueError(f"{name} must be [min, max] with {lo} <= min <= max, got {list(pair)}")


@dataclass
class SceneryConfig:
    """How the scenery is built (see the module docstring)."""

    model: Literal["boxes", "detailed"] = "boxes"
    crown_free_path: Tuple[float, float] = (1.5, 4.0)
    crown_base: Tuple[float, float] = (2.0, 3.0)
    hedge_free_path: Tuple[float, float] = (0.5, 2.0)
    fence_prob: float = 0.5
    fence_free_path: Tuple[float, float] = (0.1, 0.4)
    furniture_per_100m: float = 25.0
    facade_recess: Tuple[float, float] = (0.25, 0.6)
    tree_line_prob: float = 0.6

    def __post_init__(self) -> None:
        _check_pair("crown_free_path", self.crown_free_path)
        _check_pair("crown_base", self.crown_base)
        _check_pair("hedge_free_path", self.hedge_free_path)
        _check_pair("facade_recess", self.facade_recess)
        _check_pair("fence_free_path", self.fence_free_path)
        if min(self.crown_free_path[0], self.hedge_free_path[0], self.fence_free_path[0]) <= 0:
            raise ValueError("the free paths must be > 0")
        if self.furniture_per_100m < 0:
            raise ValueError("furniture_per_100m must be >= 0")
        for name in ("tree_line_prob", "fence_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must lie in [0, 1]")

    @property
    def detailed(self) -> bool:
        return self.model == "detailed"


@dataclass
class ReflectivityConfig:
    """The reflectivity and intensity model (see the module docstring)."""

    #: The factor of a return on dark trim (``object_dark``).
    DARK_TRIM = 0.1

    paint_power: float = 1.0
    vehicle_paint: Optional[Tuple[float, float]] = None
    ground: Tuple[float, float] = (0.18, 0.4)
    ground_texture: float = 0.0
    structures: float = 1.0
    angle_floor: float = 0.35
    object_angle: Optional[Tuple[float, float]] = None
    object_dark: float = 0.0
    ghosts: float = 0.0

    def __post_init__(self) -> None:
        if self.paint_power <= 0:
            raise ValueError("paint_power must be > 0")
        _check_pair("ground", self.ground)
        if self.vehicle_paint is not None:
            _check_pair("vehicle_paint", self.vehicle_paint)
        if self.ground[1] > 1:
            raise ValueError("ground must lie in [0, 1]")
        if self.ground_texture < 0 or self.structures < 0:
            raise ValueError("ground_texture and structures must be >= 0")
        if not 0 <= self.angle_floor <= 1:
            raise ValueError("angle_floor must lie in [0, 1]")
        if self.ghosts < 0:
            raise ValueError("ghosts must be >= 0")
        if not 0 <= self.object_dark <= 1:
            raise ValueError("object_dark must lie in [0, 1]")
        if self.object_angle is not None and not (0 <= self.object_angle[0] <= 1 and self.object_angle[1] > 0):
            raise ValueError("object_angle must be [floor in [0, 1], power > 0]")

    def angle_factor(self, cos: np.ndarray, on_object: np.ndarray) -> np.ndarray:
        """The intensity's factor ``(N,)`` of returns with ``|cos incidence|`` ``cos``, ``on_object``
        those on labelled objects."""
        floor = self.angle_floor
        out = floor + (1.0 - floor) * cos
        if self.object_angle is not None:
            f, p = self.object_angle
            out[on_object] = f + (1.0 - f) * cos[on_object] ** p
        return out

    def paint(self, lo: float, hi: float, u: float) -> float:
        """The paint reflectivity of an object whose range is ``[lo, hi]`` for the uniform draw ``u``."""
        return lo + (hi - lo) * u ** self.paint_power
