"""``cornerpoint3d predict --ckpt CKPT POINTS``: detect objects in one point cloud of your own.

``POINTS`` is a ``.bin`` (float32, ``--features`` values per point; default: the
``domain.json`` of the KITTI layout it sits in, else the ``--domain``'s, kitti 4,
nuscenes 5, waymo 6),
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
= -z, z_cam = x with zero 2D boxes; refused for ``--domain kitti``, whose protocol
would drop them all).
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
    parser.add_argument("--features", type=int_at_least(3), default=None, metavar="K",
                        help="float32 values per point in a .bin file, >= 3 (default: the domain.json of the "
                             "KITTI layout the file sits in, else the --domain's: kitti 4, nuscenes 5, waymo 6; "
                             "else 4)")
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


def _fov_only(args: argparse.Namespace, has_calib: bool):
    """``fov_only`` of the target integration: ``False`` where the front-view rule cannot or must not apply,
    else ``None`` (the domain's rule)."""
    if args.domain is None:
        return False  # a sensor of one's own: no front-view rule
    if not has_calib and args.domain == "kitti":
        print("predict: no --calib, so KITTI's front-view rule is not applied", file=sys.stderr)
        return False
    return None


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.data.formats.feature_counts import point_features_for
    from cornerpoint3d.data.formats.user_points import read_user_points
    from cornerpoint3d.engine.user_frame import check_kitti_rows_can_be_evaluated, detect_user_frame
    from cornerpoint3d.geometry.calib import KittiCalib
    from cornerpoint3d.io_utils import check_output_file

    check_output_file(args.kitti_out, "--kitti-out")
    check_output_file(args.png, "--png")
    if args.z_shift is None and args.domain is None:
        raise InputError("give --z-shift (metres that bring your ground to z = 0) or --domain")
    check_kitti_rows_can_be_evaluated(args.domain, bool(args.calib), bool(args.kitti_out))
    points_path = Path(args.points)
    features = args.features or point_features_for(points_path, args.domain)
    points = read_user_points(points_path, features, args.drop_non_finite)
    if points.shape[1] > 3 and args.intensity_scale != 1.0:
        points = points.copy()
        points[:, 3] /= np.float32(args.intensity_scale)
    calib = KittiCalib.from_file(args.calib) if args.calib else None

    fov_only = _fov_only(args, calib is not None)
    result = detect_user_frame(args.ckpt, points, points_path, args.device, args.domain, args.z_shift,
                               args.ego_radius, calib, fov_only)
    pred, keep = result.prediction, result.keep
    shown = np.flatnonzero(keep & (pred.scores >= args.score_threshold))
    names = [result.class_names[i] for i in pred.labels]

    print(f"{len(shown)} detections in {points_path} with score >= {args.score_threshold:g} "
          f"(x y z l w h yaw, input frame; {int(keep.sum())} in all)")
    for i in shown:
        print(f"{names[i]:<10} {pred.scores[i]:.3f}  " + " ".join(f"{v:8.3f}" for v in pred.boxes[i]))
    if args.kitti_out:
        from cornerpoint3d.data.formats.kitti import write_kitti_file

        write_kitti_file(args.kitti_out, result.objects)
    if args.png:
        from cornerpoint3d.data.integration import FOV_ONLY_DATASETS
        from cornerpoint3d.viz.bev import camera_fov_polygon, render_bev
        from cornerpoint3d.viz.frame_pictures import FOV_REACH

        # the camera's view where the model was limited to it (KITTI's rule, with a calib)
        fov = camera_fov_polygon(calib, FOV_REACH) \
            if calib is not None and fov_only is None and args.domain in FOV_ONLY_DATASETS else None
        render_bev(args.png, points, None, pred.boxes[shown], pred.scores[shown], model_range=result.point_range,
                   title=f"{points_path.name}, score >= {args.score_threshold:g}", fov=fov)
    return 0
