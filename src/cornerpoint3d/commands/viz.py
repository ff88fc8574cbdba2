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
the title counts what lies in the view.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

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
    parser.add_argument("--out", required=True, help="output folder for the PNGs")


def _frame_ids(text: str) -> List[str]:
    from cornerpoint3d.data.splits import check_frame_id

    ids = [s.strip() for s in text.split(",") if s.strip()]
    if not ids:
        raise InputError("--frames lists no frame id")
    return [check_frame_id(i, "--frames") for i in ids]


def _read_predictions(pred_dir: Path, frame_id: str, calib) -> Optional[tuple]:
    """``(boxes (K, 7) LiDAR frame, scores (K,))`` from ``pred_dir/frame_id.txt``; empty if absent."""
    from cornerpoint3d.data.formats.kitti import read_kitti_file

    path = pred_dir / f"{frame_id}.txt"
    if not path.is_file():
        return np.zeros((0, 7)), np.zeros(0)
    objects = read_kitti_file(path, require_score=True)
    objects = objects.select(objects.name != "DontCare")
    if len(objects) == 0:
        return np.zeros((0, 7)), np.zeros(0)
    return calib.camera_boxes_to_lidar(objects.camera_boxes()), objects.score


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.data.dataset import KittiLayoutDataset
    from cornerpoint3d.viz.bev import render_bev

    if args.heatmap and not args.ckpt:
        raise InputError("--heatmap needs --ckpt (the model whose heatmap to draw)")
    pred_dir = Path(args.pred) if args.pred else None
    if pred_dir is not None and not pred_dir.is_dir():
        raise InputError("prediction folder not found", pred_dir)
    ids = _frame_ids(args.frames)
    dataset = KittiLayoutDataset(args.data, split=None, frames=ids)
    model_outputs: Dict[str, tuple] = {}
    model_range = None
    if args.ckpt:
        model_outputs, model_range = _model_outputs(args, ids)
    out = Path(args.out)
    for fid in ids:
        frame = dataset.load(fid)
        boxes, scores = (np.zeros((0, 7)), np.zeros(0))
        heat = None
        if pred_dir is not None:
            boxes, scores = _read_predictions(pred_dir, fid, frame.calib)
        if fid in model_outputs:
            m_boxes, m_scores, heat = model_outputs[fid]
            if pred_dir is None:
                boxes, scores = m_boxes, m_scores
        render_bev(out / f"{fid}.png", frame.points, frame.gt_boxes, boxes, scores, model_range=model_range,
                   heatmap=heat if args.heatmap else None, gt_names=frame.gt_names,
                   title=f"{Path(args.data).name} {fid}")
    print(f"viz: {len(ids)} picture(s) in {out}")
    return 0


def _model_outputs(args: argparse.Namespace, ids: List[str]):
    """Per frame id: ``(boxes in the points frame, scores, heatmap layer)`` of the checkpoint's model."""
    from cornerpoint3d.viz.heatmaps import model_outputs

    return model_outputs(args.ckpt, args.data, ids, args.domain, args.device, heatmap=args.heatmap)
