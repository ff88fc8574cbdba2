"""``cornerpoint3d predict --ckpt CKPT POINTS``: detect objects in one point cloud of your own.

``POINTS`` is a ``.bin`` (float32, ``--features`` values per point, KITTI style),
``.npy`` (an ``(N, F)`` array) or ``.pcd`` (ASCII or binary). x, y, z must be in
a LiDAR-type frame (x forward, y left, z up, metres). The model was trained
with the ground at about z = 0 (data integration), so give the shift that puts
your ground there: ``--z-shift`` (metres added to z, about the sensor's mount
height for points with the origin at the sensor) or ``--domain`` (kitti 1.6,
nuscenes 1.8, waymo 0). ``--intensity-scale S`` divides column 4 by S (e.g. 255
for 8-bit intensities); the paper's models use x, y, z only.

Prints the boxes ``(x, y, z, l, w, h, yaw)`` in the frame of the input points;
``--kitti-out`` writes them as a KITTI result file (camera frame through
``--calib``, else the pseudo-camera frame x_cam = -y, y_cam = -z, z_cam = x with
zero 2D boxes); ``--png`` draws a BEV picture.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cornerpoint3d.errors import InputError

_GROUND_SHIFT_HELP = "metres added to z so the ground is near z = 0 (overrides --domain)"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("points", help="point cloud file: .bin, .npy or .pcd")
    parser.add_argument("--ckpt", required=True, help="a checkpoint written by `cornerpoint3d train`")
    parser.add_argument("--domain", choices=["kitti", "nuscenes", "waymo"], default=None,
                        help="take the ground z-shift of this dataset kind")
    parser.add_argument("--z-shift", type=float, default=None, help=_GROUND_SHIFT_HELP)
    parser.add_argument("--features", type=int, default=4, help="float32 values per point in a .bin file (4)")
    parser.add_argument("--intensity-scale", type=_positive_float, default=1.0,
                        help="divide the 4th column (intensity) by this")
    parser.add_argument("--calib", default=None, help="KITTI calib file for camera-frame --kitti-out")
    parser.add_argument("--kitti-out", default=None, help="write the detections as a KITTI result file")
    parser.add_argument("--png", default=None, help="write a BEV picture")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto")


def read_user_points(path: Path, bin_features: int) -> np.ndarray:
    """``(N, F)`` float32 points from a .bin, .npy or .pcd file (x, y, z first)."""
    suffix = path.suffix.lower()
    if suffix == ".bin":
        from cornerpoint3d.data.formats.velodyne import read_points_bin

        return read_points_bin(path, bin_features)
    if suffix == ".pcd":
        from cornerpoint3d.data.formats.pcd import read_pcd

        return read_pcd(path)[0]
    if suffix == ".npy":
        if not path.is_file():
            raise InputError("point file not found", path)
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as e:
            raise InputError(f"not a readable .npy array: {e}", path) from None
        if arr.ndim != 2 or arr.shape[1] < 3 or not np.issubdtype(arr.dtype, np.number):
            raise InputError(f"expected a numeric (N, F>=3) array, got shape {arr.shape} dtype {arr.dtype}", path)
        arr = arr.astype(np.float32)
        if not np.all(np.isfinite(arr)):
            raise InputError("the array holds NaN or infinite values", path)
        return arr
    raise InputError(f"unknown point file type {suffix!r} (use .bin, .npy or .pcd)", path)


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.data.integration import GROUND_Z_SHIFT, DataIntegration
    from cornerpoint3d.data.pipeline import evaluation_pipeline
    from cornerpoint3d.data.sample import FrameSample
    from cornerpoint3d.engine.data_setup import voxelizer_for
    from cornerpoint3d.engine.distributed import resolve_device
    from cornerpoint3d.engine.inference import load_trained_model, predict_frames
    from cornerpoint3d.engine.samples import FrameSamples
    from cornerpoint3d.geometry.calib import KittiCalib

    if args.z_shift is None and args.domain is None:
        raise InputError("give --z-shift (metres that bring your ground to z = 0) or --domain")
    z_shift = args.z_shift if args.z_shift is not None else GROUND_Z_SHIFT[args.domain]
    points_path = Path(args.points)
    points = read_user_points(points_path, args.features)
    if points.shape[1] > 3 and args.intensity_scale != 1.0:
        points = points.copy()
        points[:, 3] /= np.float32(args.intensity_scale)
    calib = KittiCalib.from_file(args.calib) if args.calib else None

    device = resolve_device(args.device)
    model, cfg = load_trained_model(args.ckpt, device)
    integration = DataIntegration(point_range=tuple(cfg.grid.point_range), z_shift=z_shift, fov_only=False,
                                  class_names=list(cfg.data.class_names), point_features=cfg.data.point_features)
    frame = FrameSample(frame_id=points_path.stem, points=points, calib=calib, meta={"points_file": str(points_path)})
    samples = FrameSamples([frame], evaluation_pipeline(integration), voxelizer_for(cfg.data, cfg.grid, False),
                           cfg.data.class_names, seed=0, keep_sample=True)
    (pred,) = list(predict_frames(model, samples, device, batch_size=1))
    names = [cfg.data.class_names[i] for i in pred.labels]

    print(f"{len(pred.boxes)} detections in {points_path} (x y z l w h yaw, input frame)")
    for box, score, name in zip(pred.boxes, pred.scores, names):
        print(f"{name:<10} {score:.3f}  " + " ".join(f"{v:8.3f}" for v in box))
    if args.kitti_out:
        from cornerpoint3d.data.formats.kitti import write_kitti_file
        from cornerpoint3d.engine.kitti_output import to_kitti_objects

        write_kitti_file(args.kitti_out, to_kitti_objects(pred.boxes, pred.scores, names, calib))
    if args.png:
        from cornerpoint3d.viz.bev import render_bev

        view = list(cfg.grid.point_range)
        view[2] -= z_shift
        view[5] -= z_shift
        render_bev(args.png, points, None, pred.boxes, pred.scores, view_range=view,
                   title=f"{points_path.name}: {len(pred.boxes)} detections")
    return 0
