"""Drive a locally built official KITTI object devkit and read its precision curves.

The devkit (the 3D-era server ``evaluate_object.cpp``, built offline by
``/tmp/kitti_devkit/BUILD.sh``; never part of this repository) is called as::

    evaluate_object_3d GT_LABEL_DIR RESULT_DIR N_FRAMES

and reads ``GT_LABEL_DIR/%06d.txt`` and ``RESULT_DIR/data/%06d.txt`` for
*every* frame ``0 .. N_FRAMES-1``; a missing file aborts the whole run. Our
sets name frames by a split file with arbitrary ids, so :func:`stage_for_devkit`
links the split's frames, in split order, to ``000000 .. N-1`` and writes an
empty result file where a frame has none (the devkit treats an empty file as
"no detections", which is what a missing file means to us).

It writes, per evaluated class (``car``, ``pedestrian``, ``cyclist``; a class
is evaluated only if it is detected at least once), ``RESULT_DIR/stats_<cls>_
{detection, orientation, detection_ground, detection_3d}.txt``: three lines
(easy, moderate, hard) of 41 precision values at recall 0, 1/40, ..., 1. It
prints no AP; :func:`ap_from_curve` computes R11 (every 4th point, /11) and R40
(points 1..40, /40), in percent.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from proc_timing import ProcResult, run_measured

#: devkit stats file suffix -> our metric name
DEVKIT_METRICS = {"detection": "2d", "orientation": "aos", "detection_ground": "bev", "detection_3d": "3d"}
DEVKIT_CLASSES = {"car": "Car", "pedestrian": "Pedestrian", "cyclist": "Cyclist"}
DIFFICULTIES = ("easy", "moderate", "hard")
RECALLS = ("R11", "R40")
N_SAMPLE_PTS = 41


class APKey(NamedTuple):
    """One AP figure: class (``Car``), metric (``bev``), recall rule (``R40``), difficulty (``easy``)."""

    cls: str
    metric: str
    recall: str
    difficulty: str


@dataclass
class DevkitRun:
    """The outcome of one devkit run."""

    ap: Dict[APKey, float]
    curves: Dict[Tuple[str, str], np.ndarray]  # (class, metric) -> (3, 41) precision
    proc: ProcResult
    n_frames: int
    result_dir: Path
    notes: List[str] = field(default_factory=list)


def read_split(data_dir: Path) -> List[str]:
    split = Path(data_dir) / "split.txt"
    ids = [line.strip() for line in split.read_text(encoding="utf-8").splitlines() if line.strip()]
    if not ids:
        raise ValueError(f"{split}: empty split")
    return ids


def stage_for_devkit(data_dir: Path, stage_dir: Path,
                     gt_sub: str = "label_2", pred_sub: str = "results/data") -> int:
    """Link ``data_dir``'s split frames to ``stage_dir/{label_2,results/data}/000000..N-1``.

    Returns the number of frames N. A missing ground-truth file is an error; a
    missing result file becomes an empty one.
    """
    data_dir, stage_dir = Path(data_dir).resolve(), Path(stage_dir)
    ids = read_split(data_dir)
    gt_out, det_out = stage_dir / "label_2", stage_dir / "results" / "data"
    gt_out.mkdir(parents=True, exist_ok=True)
    det_out.mkdir(parents=True, exist_ok=True)
    for k, fid in enumerate(ids):
        name = f"{k:06d}.txt"
        gt = data_dir / gt_sub / f"{fid}.txt"
        if not gt.is_file():
            raise FileNotFoundError(f"{gt}: ground truth of split frame {fid} is missing")
        os.symlink(gt, gt_out / name)
        det = data_dir / pred_sub / f"{fid}.txt"
        if det.is_file():
            os.symlink(det, det_out / name)
        else:
            (det_out / name).write_text("")
    return len(ids)


def ap_from_curve(precision: np.ndarray) -> Tuple[float, float]:
    """(R11, R40) AP in percent from a 41-point precision curve."""
    p = np.asarray(precision, dtype=np.float64)
    if p.shape[-1] != N_SAMPLE_PTS:
        raise ValueError(f"expected {N_SAMPLE_PTS} precision values, got {p.shape[-1]}")
    return float(p[..., 0::4].sum(-1) / 11 * 100), float(p[..., 1:].sum(-1) / 40 * 100)


def read_devkit_curves(result_dir: Path) -> Dict[Tuple[str, str], np.ndarray]:
    """All ``stats_<cls>_<metric>.txt`` files -> {(Class, metric): (3, 41) array}."""
    curves: Dict[Tuple[str, str], np.ndarray] = {}
    for cls_low, cls in DEVKIT_CLASSES.items():
        for suffix, metric in DEVKIT_METRICS.items():
            path = Path(result_dir) / f"stats_{cls_low}_{suffix}.txt"
            if not path.is_file():
                continue
            rows = [[float(v) for v in line.split()] for line in path.read_text().splitlines() if line.strip()]
            arr = np.array(rows, dtype=np.float64)
            if arr.shape != (3, N_SAMPLE_PTS):
                raise ValueError(f"{path}: expected 3 lines of {N_SAMPLE_PTS} values, got shape {arr.shape}")
            curves[(cls, metric)] = arr
    return curves


def curves_to_ap(curves: Dict[Tuple[str, str], np.ndarray]) -> Dict[APKey, float]:
    ap: Dict[APKey, float] = {}
    for (cls, metric), arr in curves.items():
        for d, diff in enumerate(DIFFICULTIES):
            r11, r40 = ap_from_curve(arr[d])
            ap[APKey(cls, metric, "R11", diff)] = r11
            ap[APKey(cls, metric, "R40", diff)] = r40
    return ap


def run_devkit(devkit: Path, data_dir: Path, work_dir: Optional[Path] = None) -> DevkitRun:
    """Stage ``data_dir`` (split.txt, label_2/, results/data/), run the devkit, read its curves.

    ``work_dir`` keeps the staged copy and the devkit's outputs; by default a
    temporary directory is used and removed.
    """
    devkit = Path(devkit).resolve()
    if not os.access(devkit, os.X_OK):
        raise FileNotFoundError(f"{devkit}: not an executable devkit binary")
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="kitti_devkit_") as tmp:
            return _run_devkit_in(devkit, Path(data_dir), Path(tmp))
    Path(work_dir).mkdir(parents=True, exist_ok=True)
    return _run_devkit_in(devkit, Path(data_dir), Path(work_dir))


def _run_devkit_in(devkit: Path, data_dir: Path, work: Path) -> DevkitRun:
    n = stage_for_devkit(data_dir, work)
    result_dir = work / "results"
    proc = run_measured([str(devkit), str(work / "label_2"), str(result_dir), str(n)])
    if proc.returncode != 0:
        raise RuntimeError(f"devkit failed (exit {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    curves = read_devkit_curves(result_dir)
    notes = []
    for cls in DEVKIT_CLASSES.values():
        if (cls, "bev") not in curves:
            notes.append(f"devkit did not evaluate {cls} BEV/3D (no {cls} detection in the results)")
    if not any(metric == "aos" for _, metric in curves):
        notes.append("devkit computed no AOS (some alpha == -10, or no 2D evaluation)")
    return DevkitRun(curves_to_ap(curves), curves, proc, n, result_dir, notes)
