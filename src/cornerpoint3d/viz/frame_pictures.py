"""BEV pictures of dataset frames (``cornerpoint3d viz``): points, ground truth, and the
detections of a result folder or of a checkpoint, with its heatmap.

A result folder holds KITTI result files (``NNNNNN.txt``, score last) of any detector:
they are read as ``cornerpoint3d eval`` reads them and put into the LiDAR frame through
each frame's calib. A checkpoint's boxes come from :func:`cornerpoint3d.viz.heatmaps.model_outputs`.
Every picture of a frame has the same view, with or without the heatmap: the points'
extent, bounded by the model's range when a checkpoint is given.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.geometry.calib import KittiCalib

PathLike = Union[str, Path]
#: Metres ahead to which the camera's field of view is drawn (beyond any model range).
FOV_REACH = 200.0


def read_result_boxes(pred_dir: Path, frame_id: str, calib: KittiCalib) -> Tuple[np.ndarray, np.ndarray]:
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


def draw_frames(data: PathLike, frame_ids: Sequence[str], out: PathLike, pred_dir: Optional[Path] = None,
                ckpt: Optional[PathLike] = None, heatmap: bool = False, domain: Optional[str] = None,
                device: str = "cpu", score_threshold: float = 0.0) -> List[Path]:
    """Write ``out/<frame id>.png`` for each frame of the KITTI-layout folder ``data``; returns the paths.

    The boxes drawn are those of ``pred_dir`` when given, else the checkpoint's, scoring at least
    ``score_threshold``; ``heatmap`` (needs ``ckpt``) draws the checkpoint's dense-head heatmap
    under the points. Where the data's labels exist only in the camera's view (KITTI: its
    ``domain.json``, or ``domain``) and a frame has a calib, that view is drawn and the picture
    fits it.
    """
    from cornerpoint3d.data.dataset import KittiLayoutDataset
    from cornerpoint3d.data.integration import FOV_ONLY_DATASETS
    from cornerpoint3d.viz.bev import camera_fov_polygon, render_bev

    dataset = KittiLayoutDataset(str(data), split=None, frames=list(frame_ids))
    fov_only = dataset.domain.labels_fov_only if dataset.domain is not None else domain in FOV_ONLY_DATASETS
    model_outputs: Dict[str, tuple] = {}
    model_range = None
    if ckpt:
        from cornerpoint3d.viz.heatmaps import model_outputs as checkpoint_outputs

        model_outputs, model_range = checkpoint_outputs(ckpt, data, frame_ids, domain, device, heatmap=heatmap)
    paths = []
    for fid in frame_ids:
        frame = dataset.load(fid)
        boxes, scores = (np.zeros((0, 7)), np.zeros(0))
        heat = None
        if pred_dir is not None:
            boxes, scores = read_result_boxes(pred_dir, fid, frame.calib)
        if fid in model_outputs:
            m_boxes, m_scores, heat = model_outputs[fid]
            if pred_dir is None:
                boxes, scores = m_boxes, m_scores
        shown = np.asarray(scores).reshape(-1) >= score_threshold
        fov = camera_fov_polygon(frame.calib, FOV_REACH) if fov_only and frame.calib is not None else None
        path = Path(out) / f"{fid}.png"
        title = f"{Path(data).name} {fid}" + (f", score >= {score_threshold:g}" if score_threshold > 0 else "")
        render_bev(path, frame.points, frame.gt_boxes, np.asarray(boxes).reshape(-1, 7)[shown],
                   np.asarray(scores).reshape(-1)[shown], model_range=model_range,
                   heatmap=heat if heatmap else None, gt_names=frame.gt_names, title=title, fov=fov)
        paths.append(path)
    return paths
