"""Random but realistic KITTI-format evaluation sets (ground truth + detections).

The set is meant to exercise every rule of the KITTI object evaluation, not to
look like a particular detector:

* ground truth: Car, Van, Truck, Pedestrian, Person_sitting, Cyclist and
  DontCare rows; 3D boxes are placed on the ground in front of the LiDAR of a
  real KITTI calib, their 2D boxes are the projections of the 3D corners
  through P2 (clipped to the 1242 x 375 image), truncation is the part of the
  projection outside the image and occlusion comes from nearer 2D boxes;
* detections (16 columns, score last): noisy copies of the ground truth
  (position, size, yaw noise, class confusions, duplicates), missed objects,
  false positives (some inside DontCare areas), some too-small 2D boxes, some
  frames with an empty result file;
* a few 2D heights exactly at the 25 / 40 px thresholds (the ``<=`` vs ``<``
  rule) and a few empty ground-truth frames.

Layout written under ``DIR``::

    DIR/label_2/NNNNNN.txt        ground truth (15 columns)
    DIR/results/data/NNNNNN.txt   detections (16 columns)
    DIR/calib/NNNNNN.txt          the calib used (the same real calib per frame)
    DIR/split.txt                 the frame ids, one per line

Frame ids are a sorted random subset of ``0 .. 2N-1`` (like KITTI val), or
``0 .. N-1`` with ``contiguous=True``.

Usage::

    python benchmarks/kitti_synth.py --frames 200 --seed 1 --out /tmp/synth
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects, write_kitti_file
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import wrap_angle
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib
from cornerpoint3d.io_utils import atomic_write_text

REPO = Path(__file__).resolve().parents[1]
#: The real calib every synthetic frame uses by default (KITTI training 000001).
DEFAULT_CALIB = REPO / "tests/data/real/kitti_object_vis/data/object/training/calib/000001.txt"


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

#: Class mix of false positives (detectors mostly hallucinate the evaluated classes).
FP_CLASSES = (("Car", 0.6), ("Pedestrian", 0.2), ("Cyclist", 0.15), ("Van", 0.05))


@dataclass
class SynthConfig:
    """Knobs of the generator (defaults give a KITTI-val-like mix)."""

    frames: int = 100
    gt_per_frame: float = 9.0
    det_per_frame: float = 12.0
    seed: int = 0
    contiguous: bool = False
    calib_path: Path = DEFAULT_CALIB
    #: mean DontCare rows per frame (besides those put around false positives)
    dontcare_per_frame: float = 1.5
    #: chance a false positive gets a DontCare area drawn around it
    fp_in_dontcare: float = 0.25
    #: chance a frame's ground truth is empty
    empty_gt_frame: float = 0.02
    #: chance a frame's result file is empty / missing altogether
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


@dataclass
class SynthSummary:
    """What was written."""

    out: Path
    frame_ids: List[str]
    n_gt: int = 0
    n_dontcare: int = 0
    n_det: int = 0
    n_true_det: int = 0
    n_small_det: int = 0
    n_exact_height: int = 0
    empty_result_frames: List[str] = field(default_factory=list)
    missing_result_frames: List[str] = field(default_factory=list)
    gt_per_class: Dict[str, int] = field(default_factory=dict)

    def describe(self) -> str:
        classes = ", ".join(f"{k} {v}" for k, v in sorted(self.gt_per_class.items()))
        return (f"{len(self.frame_ids)} frames -> {self.out}: {self.n_gt} GT objects ({classes}), "
                f"{self.n_dontcare} DontCare, {self.n_det} detections ({self.n_true_det} from GT, "
                f"{self.n_small_det} shrunk 2D boxes), {self.n_exact_height} GT heights at exactly 25/40 px, "
                f"{len(self.empty_result_frames)} empty and {len(self.missing_result_frames)} missing result files")


# ---------------------------------------------------------------- helpers
def _choose(rng: np.random.Generator, pairs, n: int) -> List[str]:
    names = [p[0] for p in pairs]
    probs = np.array([p[1] for p in pairs], dtype=np.float64)
    return list(rng.choice(names, size=n, p=probs / probs.sum()))


def _sample_size(rng: np.random.Generator, cls: str) -> np.ndarray:
    prior = CLASS_PRIORS[cls]
    lwh = rng.normal(prior.mean_lwh, prior.std_lwh)
    return np.maximum(lwh, 0.3 * np.asarray(prior.mean_lwh))


def _ground_z(x: float, slope: float, sensor_height: float) -> float:
    """Ground height (LiDAR z) below a point ``x`` metres ahead."""
    return -sensor_height + slope * x


def _area(b: np.ndarray) -> np.ndarray:
    """Areas of 2D boxes ``(N, 4)`` = x1, y1, x2, y2."""
    return np.clip(b[..., 2] - b[..., 0], 0, None) * np.clip(b[..., 3] - b[..., 1], 0, None)


def _intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection areas of 2D boxes ``a`` (4,) and ``b`` (M, 4) -> (M,)."""
    w = np.minimum(a[2], b[:, 2]) - np.maximum(a[0], b[:, 0])
    h = np.minimum(a[3], b[:, 3]) - np.maximum(a[1], b[:, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)


@dataclass
class _Objects:
    """LiDAR boxes of one frame with their names, before they become KITTI rows."""

    names: List[str]
    boxes: np.ndarray  # (N, 7) LiDAR frame (x, y, z, l, w, h, yaw), z = centre


def _place_gt(rng: np.random.Generator, n: int, slope: float, sensor_height: float) -> _Objects:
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
            z = _ground_z(x, slope, sensor_height) + rng.normal(0, 0.05) + h / 2
            cand = np.array([x, y, z, l, w, h, wrap_angle(yaw)])
            radius = 0.5 * np.hypot(l, w)
            if all(np.hypot(*(b[:2] - cand[:2])) > 0.9 * (radius + 0.5 * np.hypot(b[3], b[4])) for b in boxes):
                boxes.append(cand)
                kept.append(cls)
                break
    return _Objects(kept, np.array(boxes).reshape(-1, 7))


def _occlusion_levels(rng: np.random.Generator, bbox: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Occlusion 0..3 from the part of each 2D box covered by nearer boxes (+ some unlabeled clutter)."""
    occ = np.zeros(len(bbox), dtype=np.int64)
    for i in range(len(bbox)):
        nearer = depth < depth[i]
        covered = _intersection(bbox[i], bbox[nearer]).sum() / max(_area(bbox[i]), 1e-9) if nearer.any() else 0.0
        occ[i] = 0 if covered < 0.15 else 1 if covered < 0.5 else 2 if covered < 0.85 else 3
    bump = rng.random(len(bbox)) < 0.12
    return np.minimum(occ + bump, 3)


def _kitti_rows(names: List[str], boxes: np.ndarray, calib: KittiCalib,
                truncated: np.ndarray, occluded: np.ndarray, bbox: np.ndarray,
                score: Optional[np.ndarray]) -> KittiObjects:
    cam = calib.lidar_boxes_to_camera(boxes)
    alpha = wrap_angle(cam[:, 6] - np.arctan2(cam[:, 0], cam[:, 2]))
    return KittiObjects(
        name=np.array(names, dtype=object), truncated=truncated, occluded=occluded, alpha=alpha,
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
@dataclass
class _Frame:
    gt: KittiObjects
    det: KittiObjects
    n_true_det: int
    n_small: int
    n_exact: int


def _make_frame(rng: np.random.Generator, cfg: SynthConfig, calib: KittiCalib) -> _Frame:
    width, height = KITTI_IMAGE_SIZE
    slope = rng.normal(0, 0.01)
    sensor_height = rng.normal(1.73, 0.05)
    n_gt = 0 if rng.random() < cfg.empty_gt_frame else rng.poisson(cfg.gt_per_frame * 1.05)  # ~5% fall outside the image
    objs = _place_gt(rng, n_gt, slope, sensor_height)

    # 2D boxes, FOV cut, truncation, occlusion
    clipped, raw = calib.lidar_boxes_to_image_boxes(objs.boxes)
    depth = calib.lidar_to_rect(objs.boxes[:, :3])[:, 2] if len(objs.boxes) else np.zeros(0)
    trunc = 1.0 - _area(clipped) / np.maximum(_area(raw), 1e-9)
    keep = (depth > 1.0) & (_area(clipped) > 4.0) & (trunc < 0.9)
    names = [n for n, k in zip(objs.names, keep) if k]
    boxes, clipped, depth, trunc = objs.boxes[keep], clipped[keep], depth[keep], np.round(trunc[keep], 2)
    occ = _occlusion_levels(rng, clipped, depth)

    # a few ground-truth heights exactly at the difficulty thresholds (exact in binary)
    gt_bbox = clipped.copy()
    exact = rng.random(len(gt_bbox)) < cfg.exact_threshold_height
    for i in np.flatnonzero(exact):
        target = rng.choice([25.0, 40.0])
        y1 = np.floor(min(gt_bbox[i, 1], height - 1 - target) * 4) / 4
        gt_bbox[i, 1], gt_bbox[i, 3] = y1, y1 + target
    gt_rows = _kitti_rows(names, boxes, calib, trunc, occ, gt_bbox, None)

    # detections: noisy copies of the ground truth
    det_names: List[str] = []
    det_boxes: List[np.ndarray] = []
    det_scores: List[float] = []
    for cls, box, o in zip(names, boxes, occ):
        prior = CLASS_PRIORS[cls]
        dist = float(np.hypot(box[0], box[1]))
        p_detect = prior.detect_rate * (1 - 0.12 * o) * (1 - dist / 200.0)
        if rng.random() >= p_detect:
            continue  # missed
        copies = 2 if rng.random() < cfg.duplicate else 1
        for k in range(copies):
            sigma_xy = (0.03 + 0.004 * dist) * (1.0 + 1.5 * k)
            noisy = box.copy()
            noisy[:2] += rng.normal(0, sigma_xy, 2)
            noisy[2] += rng.normal(0, 0.05 + 0.002 * dist)
            noisy[3:6] *= np.exp(rng.normal(0, 0.04, 3))
            noisy[6] += rng.normal(0, 0.08) + (np.pi if rng.random() < cfg.yaw_flip else 0.0)
            noisy[6] = wrap_angle(noisy[6])
            err = np.hypot(*(noisy[:2] - box[:2])) / (0.25 + 0.01 * dist)
            quality = np.exp(-err ** 2)
            score = 0.3 + 0.6 * quality - 0.1 * o - 0.25 * k + rng.normal(0, 0.08)
            label = cls
            r = rng.random()
            for other, p in prior.confusions:
                if r < p:
                    label = other
                    break
                r -= p
            det_names.append(label)
            det_boxes.append(noisy)
            det_scores.append(float(np.clip(score, 0.01, 0.999)))
    n_true = len(det_names)

    # false positives, some with a DontCare area drawn around them
    n_fp = rng.poisson(max(cfg.det_per_frame - n_true, 1.0)) if n_gt or len(names) else rng.poisson(2.0)
    fp_names = _choose(rng, FP_CLASSES, n_fp)
    for cls in fp_names:
        l, w, h = _sample_size(rng, cls)
        x = rng.uniform(4.0, 70.0)
        y = x * np.tan(rng.uniform(-0.7, 0.7))
        z = _ground_z(x, slope, sensor_height) + h / 2 + rng.normal(0, 0.2)
        det_names.append(cls)
        det_boxes.append(np.array([x, y, z, l, w, h, rng.uniform(-np.pi, np.pi)]))
        det_scores.append(float(rng.uniform(0.5, 0.95) if rng.random() < 0.1 else rng.beta(2, 5)))

    dboxes = np.array(det_boxes).reshape(-1, 7)
    dclip, _ = calib.lidar_boxes_to_image_boxes(dboxes)
    ddepth = calib.lidar_to_rect(dboxes[:, :3])[:, 2] if len(dboxes) else np.zeros(0)
    dkeep = (ddepth > 1.0) & (_area(dclip) > 1.0)
    is_fp = np.arange(len(dboxes)) >= n_true
    dontcare = []
    for i in np.flatnonzero(dkeep & is_fp):
        if rng.random() < cfg.fp_in_dontcare:
            pad = rng.uniform(0, 8, 4) * np.array([-1, -1, 1, 1])
            dontcare.append(np.clip(dclip[i] + pad, [0, 0, 0, 0], [width - 1, height - 1, width - 1, height - 1]))
    for _ in range(rng.poisson(cfg.dontcare_per_frame)):  # far, unlabeled clutter
        cx, cy = rng.uniform(0, width - 1), rng.uniform(150, 220)
        bw, bh = rng.uniform(8, 90), rng.uniform(8, 30)
        dontcare.append(np.clip([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], 0, [width - 1, height - 1] * 2))

    # some 2D boxes shrunk below the 25 px minimum height (a 3D detector's box is its projection;
    # this mimics tiny far projections without moving the 3D box)
    dbbox = dclip.copy()
    small = rng.random(len(dbbox)) < cfg.small_det_box
    for i in np.flatnonzero(small):
        cy = 0.5 * (dbbox[i, 1] + dbbox[i, 3])
        half = 0.5 * rng.uniform(8.0, 24.9)
        dbbox[i, 1], dbbox[i, 3] = cy - half, cy + half
    det_rows = _kitti_rows([n for n, k in zip(det_names, dkeep) if k], dboxes[dkeep],
                           calib, -np.ones(int(dkeep.sum())), -np.ones(int(dkeep.sum()), dtype=np.int64),
                           dbbox[dkeep], np.round(np.array(det_scores)[dkeep], 6))
    # KITTI result files list detections by descending score, as detectors write them
    order = np.argsort(-det_rows.score, kind="stable")
    det_rows = det_rows.select(order)
    gt_all = _concat([gt_rows, _dontcare_rows(dontcare)])
    return _Frame(gt_all, det_rows, int(dkeep[:n_true].sum()), int((small & dkeep).sum()), int(exact.sum()))


# ------------------------------------------------------------ the set
def generate_kitti_set(out: Path, cfg: SynthConfig) -> SynthSummary:
    """Write a synthetic KITTI evaluation set under ``out`` (see the module docstring)."""
    if cfg.frames <= 0:
        raise ValueError("frames must be positive")
    out = Path(out)
    rng = np.random.default_rng(cfg.seed)
    calib = KittiCalib.from_file(cfg.calib_path)
    calib_text = Path(cfg.calib_path).read_text(encoding="utf-8")
    if cfg.contiguous:
        ids = np.arange(cfg.frames)
    else:
        ids = np.sort(rng.choice(2 * cfg.frames, size=cfg.frames, replace=False))
    frame_ids = [f"{i:06d}" for i in ids]
    summary = SynthSummary(out=out, frame_ids=frame_ids)
    for fid in frame_ids:
        frame = _make_frame(rng, cfg, calib)
        write_kitti_file(out / "label_2" / f"{fid}.txt", frame.gt)
        atomic_write_text(out / "calib" / f"{fid}.txt", calib_text)
        r = rng.random()
        if r < cfg.missing_result_frame:
            summary.missing_result_frames.append(fid)
        elif r < cfg.missing_result_frame + cfg.empty_result_frame:
            write_kitti_file(out / "results" / "data" / f"{fid}.txt", KittiObjects.empty(with_score=True))
            summary.empty_result_frames.append(fid)
        else:
            write_kitti_file(out / "results" / "data" / f"{fid}.txt", frame.det)
            summary.n_det += len(frame.det)
            summary.n_true_det += frame.n_true_det
            summary.n_small_det += frame.n_small
        dc = frame.gt.name == "DontCare"
        summary.n_dontcare += int(dc.sum())
        summary.n_gt += int((~dc).sum())
        summary.n_exact_height += frame.n_exact
        for name in frame.gt.name[~dc]:
            summary.gt_per_class[name] = summary.gt_per_class.get(name, 0) + 1
    (out / "results" / "data").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "split.txt", "\n".join(frame_ids) + "\n")
    return summary


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--gt-per-frame", type=float, default=9.0)
    p.add_argument("--det-per-frame", type=float, default=12.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--contiguous", action="store_true", help="frame ids 000000..N-1 instead of a random subset")
    p.add_argument("--missing-results", type=float, default=0.0,
                   help="fraction of frames whose result file is not written at all")
    p.add_argument("--calib", type=Path, default=DEFAULT_CALIB)
    a = p.parse_args(argv)
    if a.frames <= 0:
        p.error("--frames must be positive")
    cfg = SynthConfig(frames=a.frames, gt_per_frame=a.gt_per_frame, det_per_frame=a.det_per_frame,
                      seed=a.seed, contiguous=a.contiguous, calib_path=a.calib,
                      missing_result_frame=a.missing_results)
    try:
        print(generate_kitti_set(a.out, cfg).describe())
    except InputError as e:
        print(f"kitti_synth: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
