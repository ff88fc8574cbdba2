"""Random but realistic KITTI-format evaluation sets (ground truth + detections).

The sets exercise every rule of the KITTI object evaluation, not a particular
detector. They serve the tests, the built-in example, the benchmarks and the
devkit comparison (``benchmarks/kitti_synth.py`` is the command line over
:func:`cornerpoint3d.metrics.synthetic_set.generate_kitti_set`):

* ground truth: Car, Van, Truck, Pedestrian, Person_sitting, Cyclist and
  DontCare rows; 3D boxes are placed on the ground in front of the LiDAR of a
  real KITTI calib, their 2D boxes are the projections of the 3D corners
  through P2 (clipped to the 1242 x 375 image), truncation is the part of the
  projection outside the image and occlusion comes from nearer 2D boxes;
  DontCare areas cover unlabeled objects and far clutter;
* detections (16 columns, score last): noisy copies of the ground truth
  (position, size, yaw noise, class confusions, duplicates), missed objects,
  false positives (some on the unlabeled objects inside DontCare areas), some
  too-small 2D boxes; on disk, some frames with an empty or missing result file;
* a few 2D heights exactly at the 25 / 40 px thresholds (the ``<=`` vs ``<``
  rule) and a few empty ground-truth frames.

The ground truth of a frame is drawn before, and independently of, its
detections (:func:`synth_ground_truth`, then :func:`synth_detections`), so
several simulated detectors can be run on the same labels. Detections drawn
from generators with the same seed make the same decisions (misses, false
positives, scores' noise) whatever ``det_noise`` is; only the box errors
scale. Everything is deterministic for a given ``numpy.random.Generator``.
:func:`random_set` gives whole sets in memory; ``synthetic_set`` writes them
in the KITTI layout. Nothing here imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.geometry.boxes import wrap_angle
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib
# The real calib of KITTI training frame 000001 (P2, R0_rect, Tr_velo_to_cam), embedded
# there as text with its source: the same numbers as
# tests/data/real/kitti_object_vis/data/object/training/calib/000001.txt.
from cornerpoint3d.geometry.kitti_reference_calib import kitti_reference_calib


@dataclass(frozen=True)
class ClassPrior:
    """How one ground-truth class is drawn.

    Attributes:
        freq: relative frequency among ground-truth objects.
        mean_lwh / std_lwh: size (l, w, h) in metres.
        max_range: farthest forward distance, metres.
        detect_rate: chance a detector finds a clear, near object of this class.
        confusions: (other class, probability) pairs for the detected label.
    """

    freq: float
    mean_lwh: Tuple[float, float, float]
    std_lwh: Tuple[float, float, float]
    max_range: float
    detect_rate: float
    confusions: Tuple[Tuple[str, float], ...] = ()


#: Sizes are close to the KITTI training statistics; frequencies are rounded.
CLASS_PRIORS: Dict[str, ClassPrior] = {
    "Car": ClassPrior(0.58, (3.88, 1.63, 1.53), (0.43, 0.10, 0.14), 75.0, 0.93, (("Van", 0.04),)),
    "Van": ClassPrior(0.07, (5.08, 1.90, 2.21), (0.60, 0.13, 0.32), 75.0, 0.85, (("Car", 0.25),)),
    "Truck": ClassPrior(0.03, (10.1, 2.59, 3.25), (2.00, 0.20, 0.40), 75.0, 0.70, (("Van", 0.2), ("Car", 0.2))),
    "Pedestrian": ClassPrior(0.20, (0.84, 0.66, 1.76), (0.23, 0.14, 0.11), 45.0, 0.82, (("Cyclist", 0.04),)),
    "Person_sitting": ClassPrior(0.02, (0.80, 0.59, 1.27), (0.20, 0.10, 0.10), 30.0, 0.60, (("Pedestrian", 0.5),)),
    "Cyclist": ClassPrior(0.10, (1.76, 0.60, 1.74), (0.18, 0.12, 0.09), 50.0, 0.82, (("Pedestrian", 0.05),)),
}

#: Class mix of false positives and of unlabeled objects (detectors mostly hallucinate the evaluated classes).
FP_CLASSES = (("Car", 0.6), ("Pedestrian", 0.2), ("Cyclist", 0.15), ("Van", 0.05))


@dataclass
class SynthConfig:
    """Knobs of the generator (defaults give a KITTI-val-like mix).

    ``calib_path`` ``None`` uses the embedded real KITTI calib (training frame 000001).
    """

    frames: int = 100
    gt_per_frame: float = 9.0
    det_per_frame: float = 12.0
    seed: int = 0
    contiguous: bool = False
    calib_path: Optional[Path] = None
    #: mean DontCare rows per frame that cover far, unlabeled clutter
    dontcare_per_frame: float = 1.5
    #: mean unlabeled objects per frame, each covered by a DontCare row
    unlabeled_per_frame: float = 1.5
    #: chance a detector fires on an unlabeled object (a false positive inside a DontCare area)
    detect_unlabeled: float = 0.7
    #: chance a frame's ground truth is empty
    empty_gt_frame: float = 0.02
    #: chance a frame's result file is empty / missing altogether (only on disk: synthetic_set)
    empty_result_frame: float = 0.03
    missing_result_frame: float = 0.0
    #: chance a detection's 2D box is shrunk below 25 px
    small_det_box: float = 0.04
    #: chance a ground-truth 2D box height is set exactly to 25 or 40 px
    exact_threshold_height: float = 0.03
    #: chance a true detection is duplicated (the copy is a false positive)
    duplicate: float = 0.05
    #: chance a true detection's heading is flipped by pi
    yaw_flip: float = 0.05
    #: scale of the detection position errors (1: about 0.03 m + 0.4 % of the distance, 1 sigma)
    det_noise: float = 1.0


# ---------------------------------------------------------------- helpers
def _choose(rng: np.random.Generator, pairs: Sequence[Tuple[str, float]], n: int) -> List[str]:
    names = [p[0] for p in pairs]
    probs = np.array([p[1] for p in pairs], dtype=np.float64)
    return list(rng.choice(names, size=n, p=probs / probs.sum()))


def _sample_size(rng: np.random.Generator, cls: str) -> np.ndarray:
    prior = CLASS_PRIORS[cls]
    lwh = rng.normal(prior.mean_lwh, prior.std_lwh)
    return np.maximum(lwh, 0.3 * np.asarray(prior.mean_lwh))


def _area(b: np.ndarray) -> np.ndarray:
    """Areas of 2D boxes ``(N, 4)`` = x1, y1, x2, y2."""
    return np.clip(b[..., 2] - b[..., 0], 0, None) * np.clip(b[..., 3] - b[..., 1], 0, None)


def _intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection areas of 2D boxes ``a`` (4,) and ``b`` (M, 4) -> (M,)."""
    w = np.minimum(a[2], b[:, 2]) - np.maximum(a[0], b[:, 0])
    h = np.minimum(a[3], b[:, 3]) - np.maximum(a[1], b[:, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)


@dataclass(frozen=True)
class GroundPlane:
    """The road of one frame: a plane ``z = -sensor_height + slope * x`` in the LiDAR frame."""

    slope: float
    sensor_height: float

    def z(self, x: float) -> float:
        return -self.sensor_height + self.slope * x


@dataclass
class SynthObjects:
    """LiDAR boxes of one frame with their names, before they become KITTI rows.

    Attributes:
        names: (N,) class names.
        boxes: (N, 7) LiDAR frame ``(x, y, z, l, w, h, yaw)``, ``z`` the box centre.
    """

    names: List[str]
    boxes: np.ndarray

    def select(self, mask: np.ndarray) -> "SynthObjects":
        return SynthObjects([n for n, k in zip(self.names, mask) if k], self.boxes[mask].reshape(-1, 7))


def _place_gt(rng: np.random.Generator, n: int, ground: GroundPlane) -> SynthObjects:
    """``n`` non-overlapping ground-truth boxes in front of the sensor (LiDAR frame)."""
    names = _choose(rng, [(k, p.freq) for k, p in CLASS_PRIORS.items()], n)
    boxes: List[np.ndarray] = []
    kept: List[str] = []
    for cls in names:
        prior = CLASS_PRIORS[cls]
        for _ in range(20):  # rejection sampling against overlaps
            l, w, h = _sample_size(rng, cls)
            x = 3.0 + (prior.max_range - 3.0) * rng.beta(1.6, 2.6)  # most objects within 40 m, as in KITTI
            y = x * np.tan(rng.uniform(-0.75, 0.75)) + rng.normal(0, 1.0)
            if cls in ("Car", "Van", "Truck") and rng.random() < 0.75:
                yaw = rng.choice([0.0, np.pi]) + rng.normal(0, 0.12)  # along the road
            else:
                yaw = rng.uniform(-np.pi, np.pi)
            z = ground.z(x) + rng.normal(0, 0.05) + h / 2
            cand = np.array([x, y, z, l, w, h, wrap_angle(yaw)])
            radius = 0.5 * np.hypot(l, w)
            if all(np.hypot(*(b[:2] - cand[:2])) > 0.9 * (radius + 0.5 * np.hypot(b[3], b[4])) for b in boxes):
                boxes.append(cand)
                kept.append(cls)
                break
    return SynthObjects(kept, np.array(boxes).reshape(-1, 7))


def _scatter(rng: np.random.Generator, n: int, ground: GroundPlane) -> SynthObjects:
    """``n`` boxes of the false-positive classes anywhere ahead, overlaps allowed (LiDAR frame)."""
    names = _choose(rng, FP_CLASSES, n)
    boxes = []
    for cls in names:
        l, w, h = _sample_size(rng, cls)
        x = rng.uniform(4.0, 70.0)
        y = x * np.tan(rng.uniform(-0.7, 0.7))
        z = ground.z(x) + h / 2 + rng.normal(0, 0.2)
        boxes.append(np.array([x, y, z, l, w, h, rng.uniform(-np.pi, np.pi)]))
    return SynthObjects(names, np.array(boxes).reshape(-1, 7))


def _occlusion_levels(rng: np.random.Generator, bbox: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Occlusion 0..3 from the part of each 2D box covered by nearer boxes (+ some unlabeled clutter)."""
    occ = np.zeros(len(bbox), dtype=np.int64)
    for i in range(len(bbox)):
        nearer = depth < depth[i]
        covered = _intersection(bbox[i], bbox[nearer]).sum() / max(_area(bbox[i]), 1e-9) if nearer.any() else 0.0
        occ[i] = 0 if covered < 0.15 else 1 if covered < 0.5 else 2 if covered < 0.85 else 3
    bump = rng.random(len(bbox)) < 0.12
    return np.minimum(occ + bump, 3)


@dataclass
class _Projection:
    """2D boxes of LiDAR boxes through P2: ``clipped`` / ``raw`` (N, 4) with and without the image
    clip, ``depth`` (N,) of the box centres in the rectified camera frame."""

    clipped: np.ndarray
    raw: np.ndarray
    depth: np.ndarray

    def in_view(self, min_area: float) -> np.ndarray:
        """Mask of boxes in front of the camera whose clipped 2D box exceeds ``min_area`` px^2."""
        return (self.depth > 1.0) & (_area(self.clipped) > min_area)


def _project(objs: SynthObjects, calib: KittiCalib) -> _Projection:
    clipped, raw = calib.lidar_boxes_to_image_boxes(objs.boxes)
    depth = calib.lidar_to_rect(objs.boxes[:, :3])[:, 2] if len(objs.boxes) else np.zeros(0)
    return _Projection(clipped, raw, depth)


def _kitti_rows(objs: SynthObjects, calib: KittiCalib, truncated: np.ndarray, occluded: np.ndarray,
                bbox: np.ndarray, score: Optional[np.ndarray]) -> KittiObjects:
    cam = calib.lidar_boxes_to_camera(objs.boxes)
    alpha = wrap_angle(cam[:, 6] - np.arctan2(cam[:, 0], cam[:, 2]))
    return KittiObjects(
        name=np.array(objs.names, dtype=object), truncated=truncated, occluded=occluded, alpha=alpha,
        bbox=bbox, dimensions=cam[:, [4, 5, 3]], location=cam[:, :3], rotation_y=cam[:, 6],
        score=score,
    )


def _dontcare_rows(boxes2d: List[np.ndarray]) -> KittiObjects:
    n = len(boxes2d)
    return KittiObjects(
        name=np.array(["DontCare"] * n, dtype=object), truncated=-np.ones(n),
        occluded=-np.ones(n, dtype=np.int64), alpha=np.full(n, -10.0),
        bbox=np.array(boxes2d).reshape(-1, 4), dimensions=-np.ones((n, 3)),
        location=np.full((n, 3), -1000.0), rotation_y=np.full(n, -10.0),
    )


def _concat(parts: List[KittiObjects]) -> KittiObjects:
    parts = [p for p in parts if len(p)]
    if not parts:
        return KittiObjects.empty()
    cat = lambda attr: np.concatenate([getattr(p, attr) for p in parts])
    return KittiObjects(name=cat("name"), truncated=cat("truncated"), occluded=cat("occluded"),
                        alpha=cat("alpha"), bbox=cat("bbox"), dimensions=cat("dimensions"),
                        location=cat("location"), rotation_y=cat("rotation_y"))


# ------------------------------------------------------------ one frame
def kitti_calib() -> KittiCalib:
    """The embedded real KITTI calib (training frame 000001) every synthetic frame uses by default."""
    return kitti_reference_calib()


@dataclass
class SynthFrame:
    """The ground truth of one frame and the 3D scene a simulated detector looks at.

    Attributes:
        gt: the label rows (labeled objects first, then DontCare rows).
        objects: the labeled objects (the non-DontCare rows of ``gt``, same order), LiDAR frame.
        occluded: (N,) their occlusion levels.
        unlabeled: objects the annotators covered with DontCare areas, LiDAR frame.
        ground: the road plane.
        n_exact: how many 2D heights were set exactly to 25 or 40 px.
    """

    gt: KittiObjects
    objects: SynthObjects
    occluded: np.ndarray
    unlabeled: SynthObjects
    ground: GroundPlane
    n_exact: int


def synth_ground_truth(rng: np.random.Generator, cfg: SynthConfig = SynthConfig(),
                       calib: Optional[KittiCalib] = None) -> SynthFrame:
    """One frame of ground truth through ``calib`` (default :func:`kitti_calib`)."""
    calib = calib if calib is not None else kitti_calib()
    width, height = KITTI_IMAGE_SIZE
    ground = GroundPlane(slope=rng.normal(0, 0.01), sensor_height=rng.normal(1.73, 0.05))
    n_gt = 0 if rng.random() < cfg.empty_gt_frame else rng.poisson(cfg.gt_per_frame * 1.05)  # ~5% fall outside the image
    objs = _place_gt(rng, n_gt, ground)

    # 2D boxes, FOV cut, truncation, occlusion
    proj = _project(objs, calib)
    trunc = 1.0 - _area(proj.clipped) / np.maximum(_area(proj.raw), 1e-9)
    keep = proj.in_view(min_area=4.0) & (trunc < 0.9)
    objs, clipped, depth, trunc = objs.select(keep), proj.clipped[keep], proj.depth[keep], np.round(trunc[keep], 2)
    occ = _occlusion_levels(rng, clipped, depth)

    # a few ground-truth heights exactly at the difficulty thresholds (exact in binary)
    gt_bbox = clipped.copy()
    exact = rng.random(len(gt_bbox)) < cfg.exact_threshold_height
    for i in np.flatnonzero(exact):
        target = rng.choice([25.0, 40.0])
        y1 = np.floor(min(gt_bbox[i, 1], height - 1 - target) * 4) / 4
        gt_bbox[i, 1], gt_bbox[i, 3] = y1, y1 + target
    gt_rows = _kitti_rows(objs, calib, trunc, occ, gt_bbox, None)

    # DontCare areas: around unlabeled objects (padded projections) and over far clutter
    unlabeled = _scatter(rng, rng.poisson(cfg.unlabeled_per_frame), ground)
    uproj = _project(unlabeled, calib)
    ukeep = uproj.in_view(min_area=1.0)
    unlabeled = unlabeled.select(ukeep)
    dontcare = []
    for box in uproj.clipped[ukeep]:
        pad = rng.uniform(0, 8, 4) * np.array([-1, -1, 1, 1])
        dontcare.append(np.clip(box + pad, [0, 0, 0, 0], [width - 1, height - 1, width - 1, height - 1]))
    for _ in range(rng.poisson(cfg.dontcare_per_frame)):
        cx, cy = rng.uniform(0, width - 1), rng.uniform(150, 220)
        bw, bh = rng.uniform(8, 90), rng.uniform(8, 30)
        dontcare.append(np.clip([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], 0, [width - 1, height - 1] * 2))
    return SynthFrame(_concat([gt_rows, _dontcare_rows(dontcare)]), objs, occ, unlabeled, ground, int(exact.sum()))


def _noisy_copy(rng: np.random.Generator, box: np.ndarray, k: int, occluded: int,
                cfg: SynthConfig) -> Tuple[np.ndarray, float]:
    """A detector's estimate of ``box`` (LiDAR frame) and its raw score; ``k`` > 0 for duplicates."""
    dist = float(np.hypot(box[0], box[1]))
    sigma_xy = (0.03 + 0.004 * dist) * (1.0 + 1.5 * k) * cfg.det_noise
    noisy = box.copy()
    noisy[:2] += rng.normal(0, sigma_xy, 2)
    noisy[2] += rng.normal(0, (0.05 + 0.002 * dist) * cfg.det_noise)
    noisy[3:6] *= np.exp(rng.normal(0, 0.04, 3))
    noisy[6] = wrap_angle(noisy[6] + rng.normal(0, 0.08) + (np.pi if rng.random() < cfg.yaw_flip else 0.0))
    err = np.hypot(*(noisy[:2] - box[:2])) / (0.25 + 0.01 * dist)
    quality = np.exp(-err ** 2)
    return noisy, 0.3 + 0.6 * quality - 0.1 * occluded - 0.25 * k + rng.normal(0, 0.08)


def _confused_label(rng: np.random.Generator, cls: str) -> str:
    r = rng.random()
    for other, p in CLASS_PRIORS[cls].confusions:
        if r < p:
            return other
        r -= p
    return cls


@dataclass
class SynthDetections:
    """The detections of one frame (rows by descending score) and what they are made of."""

    det: KittiObjects
    n_true: int
    n_small: int


def synth_detections(frame: SynthFrame, rng: np.random.Generator, cfg: SynthConfig = SynthConfig(),
                     calib: Optional[KittiCalib] = None) -> SynthDetections:
    """A simulated detector's results on ``frame`` (the same ``calib`` as its ground truth)."""
    calib = calib if calib is not None else kitti_calib()
    names: List[str] = []
    boxes: List[np.ndarray] = []
    scores: List[float] = []
    # noisy copies of the labeled objects
    for cls, box, o in zip(frame.objects.names, frame.objects.boxes, frame.occluded):
        dist = float(np.hypot(box[0], box[1]))
        if rng.random() >= CLASS_PRIORS[cls].detect_rate * (1 - 0.12 * o) * (1 - dist / 200.0):
            continue  # missed
        for k in range(2 if rng.random() < cfg.duplicate else 1):
            noisy, score = _noisy_copy(rng, box, k, int(o), cfg)
            names.append(_confused_label(rng, cls))
            boxes.append(noisy)
            scores.append(float(np.clip(score, 0.01, 0.999)))
    n_true = len(names)
    # false positives: on unlabeled objects (inside DontCare areas), then anywhere
    for cls, box in zip(frame.unlabeled.names, frame.unlabeled.boxes):
        if rng.random() < cfg.detect_unlabeled:
            noisy, score = _noisy_copy(rng, box, 0, 0, cfg)
            names.append(cls)
            boxes.append(noisy)
            scores.append(float(np.clip(score, 0.01, 0.999)))
    n_fp = rng.poisson(max(cfg.det_per_frame - len(names), 1.0)) if len(frame.objects.names) else rng.poisson(2.0)
    scattered = _scatter(rng, n_fp, frame.ground)
    names += scattered.names
    boxes += list(scattered.boxes)
    scores += [float(rng.uniform(0.5, 0.95) if rng.random() < 0.1 else rng.beta(2, 5)) for _ in range(n_fp)]

    dets = SynthObjects(names, np.array(boxes).reshape(-1, 7))
    dproj = _project(dets, calib)
    dkeep = dproj.in_view(min_area=1.0)
    # some 2D boxes shrunk below the 25 px minimum height (a 3D detector's box is its projection;
    # this mimics tiny far projections without moving the 3D box)
    dbbox = dproj.clipped.copy()
    small = rng.random(len(dbbox)) < cfg.small_det_box
    for i in np.flatnonzero(small):
        cy = 0.5 * (dbbox[i, 1] + dbbox[i, 3])
        half = 0.5 * rng.uniform(8.0, 24.9)
        dbbox[i, 1], dbbox[i, 3] = cy - half, cy + half
    n_kept = int(dkeep.sum())
    rows = _kitti_rows(dets.select(dkeep), calib, -np.ones(n_kept), -np.ones(n_kept, dtype=np.int64),
                       dbbox[dkeep], np.round(np.array(scores).reshape(-1)[dkeep], 6))
    # KITTI result files list detections by descending score, as detectors write them
    rows = rows.select(np.argsort(-rows.score, kind="stable"))
    return SynthDetections(rows, int(dkeep[:n_true].sum()), int((small & dkeep).sum()))


def random_set(n_frames: int, seed: int = 0,
               cfg: SynthConfig = SynthConfig()) -> Tuple[List[KittiObjects], List[KittiObjects]]:
    """``(gt, detections)`` of ``n_frames`` frames in memory (no empty or missing result frames)."""
    rng = np.random.default_rng(seed)
    calib = kitti_calib()
    gts, dets = [], []
    for _ in range(n_frames):
        frame = synth_ground_truth(rng, cfg, calib)
        gts.append(frame.gt)
        dets.append(synth_detections(frame, rng, cfg, calib).det)
    return gts, dets


def ground_truth_as_detections(gts: Sequence[KittiObjects]) -> List[KittiObjects]:
    """Every non-DontCare label as a detection, scored 0.99 down to 0.5 in label order.

    The perfect detector: fed to any protocol with enough objects per level, every
    metric must give AP 100 (a check the tests and users run on the evaluator).
    """
    dets = []
    for g in gts:
        d = g.select(g.name != "DontCare")
        d.score = np.linspace(0.99, 0.5, len(d)) if len(d) else np.zeros(0)
        dets.append(d)
    return dets
