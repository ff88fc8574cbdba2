"""Where a simulated domain differs from real KITTI: the shape figures of cars, the above-ground
clusters and the intensities, each real figure beside its simulated counterpart with a tolerance
(printed by ``benchmarks/sim_realism.py``, checked by ``tests/test_sim_realism_gap.py``).

The figures (definitions in :mod:`~cornerpoint3d.sim.realism_cars`,
:mod:`~cornerpoint3d.sim.realism_clusters` and :mod:`~cornerpoint3d.sim.realism_intensity`):

==============================  =========================================  ===========  =====
figure                          sample (one value per ...)                 statistic    floor
==============================  =========================================  ===========  =====
car end share                   car with >= 30 points                      mean         0.05
car upper share                 car with >= 30 points                      mean         0.05
car upper/lower density         car with >= 30 points                      mean         0.10
face coverage upper / lower     unoccluded car within 25 m, >= 100 points  mean         0.05
corner end / side offset (m)    car seen as an L                           mean         0.05
corner rounding (m)             car seen as an L                           mean         0.03
corner gap to label (m)         car seen as an L                           mean         0.05
corner fill                     car seen as an L                           mean         0.10
clusters per frame              frame                                      mean         3
cluster log10 points            cluster                                    mean         0.10
cluster BEV length (m)          cluster                                    mean         0.50
cluster height (m)              cluster                                    mean         0.20
cluster scattering              cluster with a voxel of >= 8 points        mean         0.02
car scattering                  car with >= 30 points (and such a voxel)   mean         0.02
intensity <cat> p25/p50/p75     frame with >= 20 points of the category    mean         0.03
==============================  =========================================  ===========  =====

**Tolerance.** A figure is the mean of its samples; the real and the simulated means agree when
they differ by at most ``max(floor, 2 sqrt(se_real^2 + se_sim^2))``, ``se`` the standard error of
a mean (sample standard deviation / sqrt(n)). Twice the standard error of the difference is the
95 % range of two means drawn from one population, so with the 14 real frames (17 cars with 30
points or more, 8 of them seen as an L) a figure fails only for a gap the few real samples resolve; the floor is
the difference that does not matter for a detector (a cell of the 0.5 m grid, a labelling error
of a few cm, the simulator's intensity noise of 0.03, 5 % of a car's points). A figure with no
sample on either side fails (it cannot be checked).

**Known failures.** :data:`EXPECTED_FAILURES` lists, per ``SIMULATOR_VERSION``, the figures the
simulated ``kitti`` domain (frames 0-39 of seed 0) fails against the 14 real frames of
``tests/data/real`` (``kitti_object_vis`` and ``kitti_tiny_3d``); ``tests/test_sim_realism_gap.py``
holds the list exact, so a figure that starts to pass must leave it and a new version starts
with the list its own measurement gives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Dict, FrozenSet, List, Sequence, Tuple

import numpy as np

from cornerpoint3d.sim.realism import Check
from cornerpoint3d.sim.realism_cars import (COVERAGE_RANGE, CarParts, CornerSharpness, FaceCoverage, car_parts,
                                            car_points_local, corner_sharpness, face_coverage, sensor_local)
from cornerpoint3d.sim.realism_clusters import Cluster, above_ground_clusters, local_ground, voxel_scattering
from cornerpoint3d.sim.realism_frames import LabelledFrame
from cornerpoint3d.sim.realism_intensity import CATEGORIES, QUARTILES, intensity_masks, intensity_quartiles

COVERAGE_MIN_POINTS = 100


@dataclass
class GapFrame:
    parts: List[CarParts] = field(default_factory=list)
    coverage: List[FaceCoverage] = field(default_factory=list)
    corners: List[CornerSharpness] = field(default_factory=list)
    clusters: List[Cluster] = field(default_factory=list)
    car_scattering: List[float] = field(default_factory=list)
    intensity: Dict[str, np.ndarray] = field(
        default_factory=lambda: {c: np.full(len(QUARTILES), np.nan) for c in CATEGORIES})


def gap_frame_metrics(frame: LabelledFrame) -> GapFrame:
    """The shape, cluster and intensity figures' samples of one frame."""
    pts = np.asarray(frame.points, dtype=np.float64)
    height = pts[:, 2] - local_ground(pts)
    out = GapFrame()
    for box, level in zip(frame.boxes[frame.names == "Car"], frame.occluded[frame.names == "Car"]):
        local = car_points_local(pts, box)
        sensor = sensor_local(box, frame.sensor_xy)
        parts = car_parts(local, box)
        if parts is None:
            continue
        out.parts.append(parts)
        out.car_scattering.append(voxel_scattering(local))
        if level == 0 and len(local) >= COVERAGE_MIN_POINTS and np.hypot(*sensor) <= COVERAGE_RANGE:
            cov = face_coverage(local, box, sensor)
            if cov is not None:
                out.coverage.append(cov)
        corner = corner_sharpness(local, box, sensor)
        if corner is not None:
            out.corners.append(corner)
    out.clusters = above_ground_clusters(pts, height, frame.boxes, frame.sensor_xy)
    out.intensity = intensity_quartiles(pts[:, 3], intensity_masks(pts, height, frame.boxes, frame.names,
                                                                   frame.sensor_xy))
    return out


Samples = Callable[[Sequence[GapFrame]], np.ndarray]


def _per(attr: str, item: str) -> Samples:
    return lambda frames: np.array([getattr(x, item) for f in frames for x in getattr(f, attr)], dtype=np.float64)


def _intensity(category: str, k: int) -> Samples:
    return lambda frames: np.array([f.intensity[category][k] for f in frames], dtype=np.float64)


#: (figure name, samples, floor, format of the values)
FIGURES: List[Tuple[str, Samples, float, str]] = [
    ("car end share", _per("parts", "end_share"), 0.05, ".3f"),
    ("car upper share", _per("parts", "upper_share"), 0.05, ".3f"),
    ("car upper/lower density", _per("parts", "upper_density"), 0.10, ".3f"),
    ("face coverage upper", _per("coverage", "upper"), 0.05, ".3f"),
    ("face coverage lower", _per("coverage", "lower"), 0.05, ".3f"),
    ("corner end offset (m)", _per("corners", "end_offset"), 0.05, ".3f"),
    ("corner side offset (m)", _per("corners", "side_offset"), 0.05, ".3f"),
    ("corner rounding (m)", _per("corners", "rounding"), 0.03, ".3f"),
    ("corner gap to label (m)", _per("corners", "label_gap"), 0.05, ".3f"),
    ("corner fill", _per("corners", "fill"), 0.10, ".3f"),
    ("clusters per frame", lambda frames: np.array([len(f.clusters) for f in frames], dtype=np.float64), 3.0, ".1f"),
    ("cluster log10 points", lambda frames: np.log10(_per("clusters", "points")(frames)), 0.10, ".3f"),
    ("cluster BEV length (m)", _per("clusters", "length"), 0.50, ".2f"),
    ("cluster height (m)", _per("clusters", "height"), 0.20, ".2f"),
    ("cluster scattering", _per("clusters", "scattering"), 0.02, ".3f"),
    ("car scattering", lambda frames: np.array([v for f in frames for v in f.car_scattering], dtype=np.float64),
     0.02, ".3f"),
] + [(f"intensity {c} p{q}", _intensity(c, k), 0.03, ".3f") for c in CATEGORIES for k, q in enumerate(QUARTILES)]

#: The figures the simulated ``kitti`` domain of each simulator version fails (see the module doc).
EXPECTED_FAILURES: Dict[int, FrozenSet[str]] = {
    2: frozenset({
        # box-shaped cars: flat ends flush with the label, an upright cabin set back from the ends
        # that returns as much as the body, plane faces
        "car end share", "car upper share", "car upper/lower density", "face coverage upper", "car scattering",
        # sharp plan-view corners on the label's corner
        "corner end offset (m)", "corner side offset (m)", "corner rounding (m)", "corner gap to label (m)",
        # box and cylinder scenery: fewer, larger, taller and flatter clusters
        "clusters per frame", "cluster log10 points", "cluster BEV length (m)", "cluster height (m)",
        "cluster scattering",
        # reflectivity: cars far brighter, the road darker, the background's dark end brighter
        "intensity car p25", "intensity car p50", "intensity car p75", "intensity ground p50",
        "intensity ground p75", "intensity background p25",
    }),
}


def mean_and_se(values: np.ndarray) -> Tuple[float, float, int]:
    """Mean, standard error and count of the finite values (nan, nan, 0 when there is none)."""
    v = values[np.isfinite(values)]
    if len(v) == 0:
        return float("nan"), float("nan"), 0
    se = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("inf")
    return float(v.mean()), se, int(len(v))


def compare_gap(real: Sequence[GapFrame], sim: Sequence[GapFrame]) -> List[Check]:
    """One :class:`~cornerpoint3d.sim.realism.Check` per figure of :data:`FIGURES` (module doc)."""
    checks = []
    for name, samples, floor, fmt in FIGURES:
        r, r_se, r_n = mean_and_se(samples(real))
        s, s_se, s_n = mean_and_se(samples(sim))
        if r_n == 0 or s_n == 0:
            checks.append(Check(name, f"{r:{fmt}} (n={r_n})", f"{s:{fmt}} (n={s_n})", "no sample", False))
            continue
        tol = max(floor, 2.0 * float(np.hypot(r_se, s_se)))
        band = f"[{r - tol:{fmt}}, {r + tol:{fmt}}]" if np.isfinite(tol) else "any"
        checks.append(Check(name, f"{r:{fmt}} (n={r_n})", f"{s:{fmt}} (n={s_n})", band, bool(abs(s - r) <= tol),
                            abs(s - r), tol))
    return checks
