"""Random KITTI-like ground truth and detections, for tests, the built-in example and benchmarks.

Objects are placed in a camera frame (x right, z forward, bottom at y ~ 1.65 m),
with a pinhole-like 2D box (focal 720 px) so the difficulty rules see plausible
heights, and detections are noisy copies of the GT plus false positives.
Deterministic for a given ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects

_FOCAL = 720.0
_CX, _CY = 610.0, 175.0
#: class -> (probability, mean (h, w, l), std (h, w, l))
_CLASSES = {
    "Car": (0.62, (1.53, 1.63, 3.88), (0.14, 0.10, 0.43)),
    "Pedestrian": (0.12, (1.76, 0.66, 0.84), (0.11, 0.14, 0.23)),
    "Cyclist": (0.06, (1.74, 0.60, 1.76), (0.09, 0.12, 0.18)),
    "Van": (0.06, (2.21, 1.90, 5.08), (0.32, 0.14, 0.45)),
    "Truck": (0.03, (3.25, 2.59, 10.1), (0.40, 0.20, 2.00)),
    "DontCare": (0.11, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
}


@dataclass
class SynthSettings:
    """Knobs of the generator (means per frame, noise scales)."""

    gt_per_frame: float = 9.0
    fp_per_frame: float = 3.0
    recall: float = 0.85
    pos_sigma: float = 0.15
    size_sigma: float = 0.08
    yaw_sigma: float = 0.04
    max_range: float = 70.0


def _image_box(x: np.ndarray, y: np.ndarray, z: np.ndarray, h: np.ndarray, w: np.ndarray,
               l: np.ndarray) -> np.ndarray:
    """Rough 2D boxes (N, 4) of camera boxes: projected extent, clipped to a 1242 x 375 image."""
    half = 0.5 * np.maximum(w, l)
    zc = np.maximum(z, 1.0)
    x1 = _CX + _FOCAL * (x - half) / zc
    x2 = _CX + _FOCAL * (x + half) / zc
    y1 = _CY + _FOCAL * (y - h) / zc
    y2 = _CY + _FOCAL * y / zc
    box = np.stack([x1, y1, x2, y2], -1)
    box[:, [0, 2]] = np.clip(box[:, [0, 2]], 0.0, 1241.0)
    box[:, [1, 3]] = np.clip(box[:, [1, 3]], 0.0, 374.0)
    return np.round(box, 2)


def random_gt_frame(rng: np.random.Generator, settings: SynthSettings = SynthSettings()) -> KittiObjects:
    """One frame of KITTI-like labels (DontCare rows carry the -1 / -1000 / -10 placeholders)."""
    n = int(rng.poisson(settings.gt_per_frame))
    names = list(_CLASSES)
    probs = np.array([v[0] for v in _CLASSES.values()])
    cls = rng.choice(len(names), size=n, p=probs / probs.sum())
    name = np.array([names[c] for c in cls], dtype=object)
    mean = np.array([_CLASSES[names[c]][1] for c in cls]).reshape(-1, 3)
    std = np.array([_CLASSES[names[c]][2] for c in cls]).reshape(-1, 3)
    dims = np.round(np.maximum(mean + std * rng.standard_normal((n, 3)), 0.3), 2)
    z = rng.uniform(3.0, settings.max_range, n)
    x = rng.uniform(-0.6, 0.6, n) * z
    y = rng.normal(1.65, 0.1, n)
    loc = np.round(np.stack([x, y, z], -1), 2)
    ry = np.round(rng.uniform(-np.pi, np.pi, n), 2)
    bbox = _image_box(loc[:, 0], loc[:, 1], loc[:, 2], dims[:, 0], dims[:, 1], dims[:, 2])
    trunc = np.round(np.where(rng.random(n) < 0.8, 0.0, rng.uniform(0, 0.7, n)), 2)
    occ = rng.choice(4, size=n, p=[0.55, 0.25, 0.15, 0.05]).astype(np.int64)
    alpha = np.round(ry - np.arctan2(loc[:, 0], loc[:, 2]), 2)
    dc = name == "DontCare"
    dims[dc] = -1.0
    loc[dc] = -1000.0
    ry[dc] = -10.0
    alpha[dc] = -10.0
    trunc[dc] = -1.0
    occ[dc] = -1
    if dc.any():
        k = int(dc.sum())
        xs = np.sort(rng.uniform(0, 1240, (k, 2)), 1)
        ys = np.sort(rng.uniform(0, 374, (k, 2)), 1)
        bbox[dc] = np.round(np.column_stack([xs[:, 0], ys[:, 0], xs[:, 1], ys[:, 1]]), 2)
    return KittiObjects(name=name, truncated=trunc, occluded=occ, alpha=alpha, bbox=bbox,
                        dimensions=dims, location=loc, rotation_y=ry)


def noisy_detections(gt: KittiObjects, rng: np.random.Generator,
                     settings: SynthSettings = SynthSettings()) -> KittiObjects:
    """Detections for one frame: noisy copies of (most of) the non-DontCare GT plus false positives."""
    keep = (gt.name != "DontCare") & (rng.random(len(gt)) < settings.recall)
    src = gt.select(keep)
    n = len(src)
    dims = np.maximum(src.dimensions * (1 + settings.size_sigma * rng.standard_normal((n, 3))), 0.2)
    loc = src.location + settings.pos_sigma * rng.standard_normal((n, 3)) * np.array([1.0, 0.3, 1.0])
    ry = src.rotation_y + settings.yaw_sigma * rng.standard_normal(n)
    score = np.clip(0.9 - 0.5 * rng.random(n), 0.0, 1.0)
    name = src.name.copy()
    n_fp = int(rng.poisson(settings.fp_per_frame))
    fp_names = rng.choice(np.array(["Car", "Car", "Car", "Pedestrian", "Cyclist"], dtype=object), size=n_fp)
    fp_dims = np.array([_CLASSES[c][1] for c in fp_names]).reshape(-1, 3)
    fz = rng.uniform(3.0, settings.max_range, n_fp)
    fp_loc = np.stack([rng.uniform(-0.6, 0.6, n_fp) * fz, rng.normal(1.65, 0.1, n_fp), fz], -1)
    name = np.concatenate([name, fp_names]).astype(object)
    dims = np.round(np.concatenate([dims, fp_dims]), 2)
    loc = np.round(np.concatenate([loc, fp_loc]), 2)
    ry = np.round(np.concatenate([ry, rng.uniform(-np.pi, np.pi, n_fp)]), 2)
    score = np.round(np.concatenate([score, 0.6 * rng.random(n_fp)]), 4)
    m = len(name)
    bbox = _image_box(loc[:, 0], loc[:, 1], loc[:, 2], dims[:, 0], dims[:, 1], dims[:, 2])
    alpha = np.round(ry - np.arctan2(loc[:, 0], loc[:, 2]), 2)
    return KittiObjects(name=name, truncated=np.zeros(m), occluded=np.zeros(m, dtype=np.int64), alpha=alpha,
                        bbox=bbox, dimensions=dims, location=loc, rotation_y=ry, score=score)


def random_set(n_frames: int, seed: int = 0,
               settings: SynthSettings = SynthSettings()) -> Tuple[List[KittiObjects], List[KittiObjects]]:
    """``(gt, detections)`` lists of ``n_frames`` random frames."""
    rng = np.random.default_rng(seed)
    gts = [random_gt_frame(rng, settings) for _ in range(n_frames)]
    dets = [noisy_detections(g, rng, settings) for g in gts]
    return gts, dets
