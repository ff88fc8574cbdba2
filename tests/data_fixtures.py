"""Small KITTI-layout datasets written by tests (shared by the test_data_* files)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects, write_kitti_file
from cornerpoint3d.data.formats.velodyne import write_points_bin
from cornerpoint3d.geometry.boxes import points_in_boxes
from cornerpoint3d.geometry.calib import KittiCalib

REAL = Path(__file__).parent / "data" / "real"
REAL_KITTI = REAL / "kitti_object_vis" / "data" / "object"

#: The pseudo-camera calib of the nuscenes/waymo sim domains (``sim/calib.py``).
PSEUDO_CALIB = KittiCalib(P2=np.array([[700.0, 0, 600, 0], [0, 700, 180, 0], [0, 0, 1, 0]]), R0=np.eye(3),
                          Tr_velo_to_cam=np.array([[0.0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0]]))


def domain_dict(**changes) -> Dict:
    d = {
        "name": "waymo", "format_version": 1, "point_features": 4,
        "sensor": {"beams": 64, "mount_height": 2.0}, "points_frame": "vehicle_ground", "ground_z": 0.0,
        "z_shift": 0.0, "labels_fov_only": False, "eval_protocol": "overall", "classes": ["Car"],
        "size_stats": {"Car": {"mean": [4.8, 2.1, 1.8], "std": [0.5, 0.2, 0.2]}},
        "splits": {"train": 2, "val": 1}, "seed": 3,
    }
    d.update(changes)
    return d


def lidar_boxes_to_objects(boxes: np.ndarray, names: List[str], calib: KittiCalib) -> KittiObjects:
    cam = calib.lidar_boxes_to_camera(boxes)
    n = len(boxes)
    return KittiObjects(name=np.array(names, dtype=object), truncated=np.zeros(n), occluded=np.zeros(n, np.int64),
                        alpha=np.zeros(n), bbox=np.tile([10.0, 10, 50, 50], (n, 1)),
                        dimensions=cam[:, [4, 5, 3]], location=cam[:, :3], rotation_y=cam[:, 6])


def write_sim_dataset(root: Path, n_frames: int = 3, domain: Optional[Dict] = None, seed: int = 0,
                      features: int = 4) -> Dict[str, np.ndarray]:
    """A tiny sim-like dataset (pseudo-camera calib); returns the LiDAR boxes per frame."""
    rng = np.random.default_rng(seed)
    boxes_by_frame = {}
    for k in range(n_frames):
        fid = f"{k:06d}"
        boxes = np.array([[10.0 + k, 2.0, 0.9, 4.5, 2.0, 1.8, 0.3], [-15.0, -6.0, 0.8, 4.0, 1.9, 1.6, -2.0]])
        pts = np.column_stack([rng.uniform(-30, 30, (2000, 2)), rng.uniform(0, 2, 2000),
                               rng.uniform(0, 1, (2000, features - 3))]).astype(np.float32)
        write_points_bin(root / "training" / "velodyne" / f"{fid}.bin", pts)
        (root / "training" / "calib").mkdir(parents=True, exist_ok=True)
        (root / "training" / "calib" / f"{fid}.txt").write_text(PSEUDO_CALIB.to_text())
        write_kitti_file(root / "training" / "label_2" / f"{fid}.txt",
                         lidar_boxes_to_objects(boxes, ["Car", "Car"], PSEUDO_CALIB))
        boxes_by_frame[fid] = boxes
    (root / "ImageSets").mkdir(parents=True, exist_ok=True)
    ids = sorted(boxes_by_frame)
    (root / "ImageSets" / "train.txt").write_text("\n".join(ids[:-1]) + "\n")
    (root / "ImageSets" / "val.txt").write_text(ids[-1] + "\n")
    (root / "domain.json").write_text(json.dumps(domain_dict(point_features=features) if domain is None else domain))
    return boxes_by_frame


def count_in_boxes(points: np.ndarray, boxes: np.ndarray, margin: float = 0.0) -> np.ndarray:
    return points_in_boxes(points, boxes, margin).sum(axis=0)
