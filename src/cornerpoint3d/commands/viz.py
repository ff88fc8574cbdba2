"""``cornerpoint3d viz --data DIR --frames ID[,ID...] --out DIR``: BEV pictures of frames.

Draws the points and ground truth of each frame; ``--pred DIR`` adds the KITTI
result files of a detector (any detector: they are read like ``cornerpoint3d
eval`` reads them and put into the LiDAR frame through the frame's calib);
``--ckpt CKPT`` runs a trained model instead (when ``--pred`` is not given) and
``--heatmap`` draws its dense head's heatmap (centre for CenterPoint, nearest
corner for CornerPoint3D) under the points. Writes ``OUT/<frame id>.png``.

Every picture of a frame has the same view, with or without ``--heatmap``: the
points' extent, bounded by the model's range when ``--ckpt`` is given (drawn as
a rectangle; the model ignores the points beyond it). Ground truth is coloured by
class (Car green, Pedestrian purple, Cyclist orange, other classes blue dotted);
the title counts what lies in the view. Predictions scoring under ``--score-threshold`` are
not drawn. Where the labels exist only in the camera's view (KITTI) and a frame has a calib,
the view is drawn and the picture fits the points inside it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List

from cornerpoint3d.commands.arg_types import non_negative_float
from cornerpoint3d.commands.predict import DEFAULT_SCORE_THRESHOLD
from cornerpoint3d.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="dataset root (KITTI layout)")
    parser.add_argument("--frames", required=True, help="comma-separated frame ids, e.g. 000001,000007")
    parser.add_argument("--pred", default=None, help="folder of KITTI result files (NNNNNN.txt)")
    parser.add_argument("--ckpt", default=None, help="a trained checkpoint: its predictions (and --heatmap)")
    parser.add_argument("--heatmap", action="store_true", help="draw the model's heatmap (needs --ckpt)")
    parser.add_argument("--domain", choices=["kitti", "nuscenes", "waymo"], default=None,
                        help="real-data preset for --ckpt when DATA has no domain.json")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="cpu",
                        help="where --ckpt's model runs (default cpu)")
    parser.add_argument("--score-threshold", type=non_negative_float, default=DEFAULT_SCORE_THRESHOLD, metavar="S",
                        help=f"draw the predictions scoring >= S (default {DEFAULT_SCORE_THRESHOLD:g}, as predict)")
    parser.add_argument("--out", required=True, help="output folder for the PNGs")


def _frame_ids(text: str) -> List[str]:
    from cornerpoint3d.data.splits import check_frame_id

    ids = [s.strip() for s in text.split(",") if s.strip()]
    if not ids:
        raise InputError("--frames lists no frame id")
    return [check_frame_id(i, "--frames") for i in ids]


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.viz.frame_pictures import draw_frames

    if args.heatmap and not args.ckpt:
        raise InputError("--heatmap needs --ckpt (the model whose heatmap to draw)")
    pred_dir = Path(args.pred) if args.pred else None
    if pred_dir is not None and not pred_dir.is_dir():
        raise InputError("prediction folder not found", pred_dir)
    ids = _frame_ids(args.frames)
    draw_frames(args.data, ids, args.out, pred_dir=pred_dir, ckpt=args.ckpt, heatmap=args.heatmap,
                domain=args.domain, device=args.device, score_threshold=args.score_threshold)
    print(f"viz: {len(ids)} picture(s) in {Path(args.out)}")
    return 0
