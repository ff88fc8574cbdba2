"""Detect objects in one point cloud of one's own (``cornerpoint3d predict``).

The frame goes through the same code as ``cornerpoint3d test`` with the same target
integration (:func:`cornerpoint3d.engine.data_setup.target_integration`): the ground
z-shift, the ego / minimum-range removal, and for a KITTI-like target with a calib
the camera's front view and KITTI's rule that drops detections whose centre is
outside the image (:func:`cornerpoint3d.engine.target_eval.target_detections`), so
the KITTI rows are exactly those ``test`` writes for that frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.data.pipeline import evaluation_pipeline
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.engine.data_setup import target_integration, voxelizer_for
from cornerpoint3d.engine.distributed import resolve_device
from cornerpoint3d.engine.inference import FramePrediction, load_trained_model, predict_frames
from cornerpoint3d.engine.samples import FrameSamples
from cornerpoint3d.engine.target_eval import target_detections, target_protocol
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import normalize_yaw
from cornerpoint3d.geometry.calib import KittiCalib


@dataclass
class UserFrameDetections:
    """A checkpoint's detections in one user frame.

    Attributes:
        prediction: boxes ``(K, 7)`` in the frame of the input points (yaw in ``(-pi, pi]``), scores
            ``(K,)``, labels ``(K,)``.
        keep: ``(K,)`` bool, the detections the target's rules keep.
        objects: the kept detections as KITTI result rows (camera frame through the calib, else
            the pseudo-camera frame).
        class_names: the model's classes (``prediction.labels`` index them).
        point_range: the model's ``(x_min, y_min, z_min, x_max, y_max, z_max)``.
    """

    prediction: FramePrediction
    keep: np.ndarray
    objects: KittiObjects
    class_names: Sequence[str]
    point_range: Sequence[float]


def check_kitti_rows_can_be_evaluated(domain: Optional[str], has_calib: bool, writes_rows: bool) -> None:
    """Refuse KITTI result rows for ``domain`` ``kitti`` without a calib.

    Without a calib the rows are in the pseudo-camera frame with zero (0 x 0) 2D boxes: the
    KITTI protocol drops detections whose 2D box is lower than 25 px (the devkit's
    ``MIN_HEIGHT``), and the boxes are not in ``label_2``'s camera frame, so ``eval`` against
    KITTI labels would give AP 0 without a word (docs/predict.md).
    """
    if writes_rows and domain == "kitti" and not has_calib:
        raise InputError("--kitti-out with --domain kitti needs --calib: without it the rows are in the "
                         "pseudo-camera frame with 0x0 2D boxes, which the KITTI protocol drops (AP 0 "
                         "against label_2); give the frame's calib, or --z-shift for a sensor without a camera")


def detect_user_frame(ckpt: Union[str, Path], points: np.ndarray, points_path: Path, device: str = "auto",
                      domain: Optional[str] = None, z_shift: Optional[float] = None,
                      ego_radius: Optional[float] = None, calib: Optional[KittiCalib] = None,
                      fov_only: Optional[bool] = None) -> UserFrameDetections:
    """Run ``ckpt`` on ``points`` ``(N, F)`` (LiDAR-type frame) read from ``points_path``.

    ``domain`` (kitti, nuscenes, waymo or None) picks the target's rules; ``z_shift``,
    ``ego_radius`` and ``fov_only`` override them (``None``: the domain's).
    """
    dev = resolve_device(device)
    model, cfg = load_trained_model(ckpt, dev)
    integration = target_integration(cfg.data, cfg.grid, None, domain, str(points_path), z_shift=z_shift,
                                     fov_only=fov_only, ego_radius=ego_radius)
    frame = FrameSample(frame_id=points_path.stem, points=points, calib=calib, meta={"points_file": str(points_path)})
    samples = FrameSamples([frame], evaluation_pipeline(integration), voxelizer_for(cfg.data, cfg.grid, False),
                           cfg.data.class_names, seed=0, keep_sample=True)
    (pred,) = list(predict_frames(model, samples, dev, batch_size=1))
    fov_rule = target_protocol(None, domain) == "kitti" and cfg.eval.fov_filter_predictions
    image_size: Tuple[int, int] = tuple(integration.image_size)
    keep, objects = target_detections(pred, cfg.data.class_names, fov_rule, image_size)
    boxes = pred.boxes.copy()
    boxes[:, 6] = normalize_yaw(boxes[:, 6])  # a decoded yaw can leave (-pi, pi], e.g. 6.575
    return UserFrameDetections(replace(pred, boxes=boxes), keep, objects, cfg.data.class_names,
                               cfg.grid.point_range)
