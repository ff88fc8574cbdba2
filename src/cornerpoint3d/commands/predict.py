"""``cornerpoint3d predict --ckpt CKPT POINTS``: detect objects in one point cloud of your own.

``POINTS`` is a ``.bin`` (float32, ``--features`` values per point, KITTI style),
``.npy`` (an ``(N, F)`` array) or ``.pcd`` (ASCII or binary). x, y, z must be in
a LiDAR-type frame (x forward, y left, z up, metres). The model was trained
with the ground at about z = 0 (data integration), so give the shift that puts
your ground there: ``--z-shift`` (metres added to z, about the sensor's mount
height for points with the origin at the sensor) or ``--domain`` (kitti 1.6,
nuscenes 1.8, waymo 0). ``--intensity-scale S`` divides column 4 by S (e.g. 255
for 8-bit intensities); the paper's models use x, y, z only.

The frame goes through the same code as ``cornerpoint3d test`` with the same
target integration: for ``--domain kitti`` with ``--calib`` only the points in
the camera's view are used and detections whose centre is outside the image are
dropped (KITTI's front-view rule), and the dataset's ego / minimum-range removal
applies (``--ego-radius``), so ``--kitti-out`` holds exactly the rows ``test``
writes for that frame.

Prints the boxes ``(x, y, z, l, w, h, yaw)`` with a score >= ``--score-threshold``
(default 0.3) in the frame of the input points; ``--png`` draws the same boxes in a
BEV picture; ``--kitti-out`` writes every detection the model keeps (scores down to
the model's own threshold, as ``test`` does, which AP needs) as a KITTI result file
(camera frame through ``--calib``, else the pseudo-camera frame x_cam = -y, y_cam
= -z, z_cam = x with zero 2D boxes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from cornerpoint3d.commands.arg_types import int_at_least, non_negative_float
from cornerpoint3d.errors import InputError

_GROUND_SHIFT_HELP = "metres added to z so the ground is near z = 0 (overrides --domain)"
#: Default of ``--score-threshold``: what is printed and drawn.
DEFAULT_SCORE_THRESHOLD = 0.3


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
    parser.add_argument("--features", type=int_at_least(3), default=4,
                        help="float32 values per point in a .bin file, >= 3 (default 4)")
    parser.add_argument("--intensity-scale", type=_positive_float, default=1.0,
                        help="divide the 4th column (intensity) by this")
    parser.add_argument("--drop-non-finite", action="store_true",
                        help="drop points with NaN or infinite values (organised .pcd clouds mark missing "
                             "returns so) instead of refusing the file")
    parser.add_argument("--ego-radius", type=non_negative_float, default=None, metavar="M",
                        help="drop points closer than M metres (BEV) to the sensor, the sensor vehicle's own "
                             "returns (default: the --domain's: kitti 2.5, nuscenes 2.0, waymo 0; else 0)")
    parser.add_argument("--calib", default=None,
                        help="KITTI calib file: camera-frame --kitti-out and, with --domain kitti, the "
                             "front-view rule")
    parser.add_argument("--score-threshold", type=non_negative_float, default=DEFAULT_SCORE_THRESHOLD,
                        metavar="S", help=f"print and draw the detections scoring >= S (default "
                                          f"{DEFAULT_SCORE_THRESHOLD}; --kitti-out keeps all)")
    parser.add_argument("--kitti-out", default=None, help="write the detections as a KITTI result file")
    parser.add_argument("--png", default=None, help="write a BEV picture")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto",
                        help="where the model runs (default auto: cuda when available)")


def read_user_points(path: Path, bin_features: int, drop_non_finite: bool = False) -> np.ndarray:
    """``(N, F)`` float32 points from a .bin, .npy or .pcd file (x, y, z first); never empty.

    Non-finite values are an error unless ``drop_non_finite``, which drops those points.
    """
    suffix = path.suffix.lower()
    if suffix == ".bin":
        from cornerpoint3d.data.formats.velodyne import read_points_bin

        points = _finite_rows(read_points_bin(path, bin_features, allow_non_finite=True), path, drop_non_finite)
    elif suffix == ".pcd":
        from cornerpoint3d.data.formats.pcd import read_pcd

        points = read_pcd(path, drop_non_finite=drop_non_finite)[0]
    elif suffix == ".npy":
        points = _finite_rows(_read_npy(path), path, drop_non_finite)
    else:
        raise InputError(f"unknown point file type {suffix!r} (use .bin, .npy or .pcd)", path)
    if len(points) == 0:
        raise InputError("the point file holds no points" + (" with finite values" if drop_non_finite else ""),
                         path)
    return points


def _finite_rows(points: np.ndarray, path: Path, drop: bool) -> np.ndarray:
    """``points`` without its non-finite rows when ``drop``; else an error if there are any."""
    from cornerpoint3d.data.formats.velodyne import check_finite_points

    if drop:
        return points[np.isfinite(points).all(axis=1)]
    check_finite_points(points, path)
    return points


def _read_npy(path: Path) -> np.ndarray:
    """The ``(N, F>=3)`` float32 array of a ``.npy`` point file."""
    if not path.is_file():
        raise InputError("point file not found", path)
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as e:
        raise InputError(f"not a readable .npy array: {e}", path) from None
    if arr.ndim != 2 or arr.shape[1] < 3 or not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"expected a numeric (N, F>=3) array, got shape {arr.shape} dtype {arr.dtype}", path)
    return arr.astype(np.float32)


def _integration(cfg, args: argparse.Namespace, calib, points_path: Path):
    """The target integration of the user's frame (the same rules ``test`` applies)."""
    from cornerpoint3d.engine.data_setup import target_integration

    fov_only = None
    if args.domain is None:
        fov_only = False  # a sensor of one's own: no front-view rule
    elif calib is None and args.domain == "kitti":
        fov_only = False
        print("predict: no --calib, so KITTI's front-view rule is not applied", file=sys.stderr)
    return target_integration(cfg.data, cfg.grid, None, args.domain, str(points_path), z_shift=args.z_shift,
                              fov_only=fov_only, ego_radius=args.ego_radius)


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.data.pipeline import evaluation_pipeline
    from cornerpoint3d.data.sample import FrameSample
    from cornerpoint3d.engine.data_setup import voxelizer_for
    from cornerpoint3d.engine.distributed import resolve_device
    from cornerpoint3d.engine.inference import load_trained_model, predict_frames
    from cornerpoint3d.engine.samples import FrameSamples
    from cornerpoint3d.engine.target_eval import target_detections, target_protocol
    from cornerpoint3d.geometry.calib import KittiCalib
    from cornerpoint3d.io_utils import check_output_file

    check_output_file(args.kitti_out, "--kitti-out")
    check_output_file(args.png, "--png")
    if args.z_shift is None and args.domain is None:
        raise InputError("give --z-shift (metres that bring your ground to z = 0) or --domain")
    points_path = Path(args.points)
    points = read_user_points(points_path, args.features, args.drop_non_finite)
    if points.shape[1] > 3 and args.intensity_scale != 1.0:
        points = points.copy()
        points[:, 3] /= np.float32(args.intensity_scale)
    calib = KittiCalib.from_file(args.calib) if args.calib else None

    device = resolve_device(args.device)
    model, cfg = load_trained_model(args.ckpt, device)
    integration = _integration(cfg, args, calib, points_path)
    frame = FrameSample(frame_id=points_path.stem, points=points, calib=calib, meta={"points_file": str(points_path)})
    samples = FrameSamples([frame], evaluation_pipeline(integration), voxelizer_for(cfg.data, cfg.grid, False),
                           cfg.data.class_names, seed=0, keep_sample=True)
    (pred,) = list(predict_frames(model, samples, device, batch_size=1))
    fov_rule = target_protocol(None, args.domain) == "kitti" and cfg.eval.fov_filter_predictions
    keep, objects = target_detections(pred, cfg.data.class_names, fov_rule, tuple(integration.image_size))
    shown = np.flatnonzero(keep & (pred.scores >= args.score_threshold))
    names = [cfg.data.class_names[i] for i in pred.labels]

    print(f"{len(shown)} detections in {points_path} with score >= {args.score_threshold:g} "
          f"(x y z l w h yaw, input frame; {int(keep.sum())} in all)")
    for i in shown:
        print(f"{names[i]:<10} {pred.scores[i]:.3f}  " + " ".join(f"{v:8.3f}" for v in pred.boxes[i]))
    if args.kitti_out:
        from cornerpoint3d.data.formats.kitti import write_kitti_file

        write_kitti_file(args.kitti_out, objects)
    if args.png:
        from cornerpoint3d.viz.bev import render_bev

        render_bev(args.png, points, None, pred.boxes[shown], pred.scores[shown], model_range=cfg.grid.point_range,
                   title=f"{points_path.name}, score >= {args.score_threshold:g}")
    return 0
