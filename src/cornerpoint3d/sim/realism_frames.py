"""Labelled LiDAR frames for the realism figures: the same record for a real KITTI frame, a
frame of a dataset written by ``sim generate`` and a frame simulated in memory.

A :class:`LabelledFrame` holds the points ``(N, 4)`` (x, y, z, intensity) in the frame's points
frame, the labelled boxes ``(M, 7)`` in the same frame (``DontCare`` rows dropped), their class
names and KITTI occlusion levels, and the sensor's BEV position (the origin for real KITTI).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, List, Sequence

import numpy as np

from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.sim.config import DomainConfig
from cornerpoint3d.sim.stats import domain_facts, frame_ids


@dataclass
class LabelledFrame:
    points: np.ndarray
    boxes: np.ndarray
    names: np.ndarray
    occluded: np.ndarray
    sensor_xy: np.ndarray


def read_kitti_frame(root: Path, frame_id: str) -> LabelledFrame:
    """Frame ``frame_id`` of a dataset in the KITTI layout (``root/training/...``); the sensor
    position comes from ``root/domain.json`` when there is one (a simulated set), else the origin."""
    root = Path(root)
    pts = np.fromfile(root / "training" / "velodyne" / f"{frame_id}.bin", dtype="<f4").reshape(-1, 4)
    objs = read_kitti_file(root / "training" / "label_2" / f"{frame_id}.txt")
    objs = objs.select(objs.name != "DontCare")
    calib = KittiCalib.from_file(root / "training" / "calib" / f"{frame_id}.txt")
    boxes = calib.camera_boxes_to_lidar(objs.camera_boxes()) if len(objs) else np.zeros((0, 7))
    _, sensor_xy = domain_facts(root)
    return LabelledFrame(pts, np.asarray(boxes, dtype=np.float64).reshape(-1, 7), np.asarray(objs.name, dtype=object),
                         np.asarray(objs.occluded, dtype=np.int64), np.asarray(sensor_xy, dtype=np.float64))


def read_kitti_frames(roots: Iterable[Path]) -> List[LabelledFrame]:
    """Every labelled frame of every root (in the order of the roots, frames sorted by id)."""
    return [read_kitti_frame(Path(r), i) for r in roots for i in frame_ids(Path(r))]


def simulated_frame(cfg: DomainConfig, seed: int, index: int) -> LabelledFrame:
    """Simulated frame ``index`` with its *labelled* objects, as ``sim generate`` writes them."""
    from cornerpoint3d.sim.calib import domain_calib
    from cornerpoint3d.sim.frame import frame_rng, simulate_frame
    from cornerpoint3d.sim.labels import frame_labels

    frame = simulate_frame(cfg, frame_rng(seed, index))
    calib = domain_calib(cfg.camera)
    objs = frame_labels(cfg, calib, frame)
    objs = objs.select(objs.name != "DontCare")
    boxes = calib.camera_boxes_to_lidar(objs.camera_boxes()) if len(objs) else np.zeros((0, 7))
    return LabelledFrame(frame.points, np.asarray(boxes, dtype=np.float64).reshape(-1, 7),
                         np.asarray(objs.name, dtype=object), np.asarray(objs.occluded, dtype=np.int64),
                         np.asarray(frame.sensor_position[:2], dtype=np.float64))


def existing_roots(roots: Sequence[Path]) -> List[Path]:
    """The roots that hold a ``training/label_2`` folder (a fixture that is not there is skipped)."""
    return [Path(r) for r in roots if (Path(r) / "training" / "label_2").is_dir()]
