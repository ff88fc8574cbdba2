"""The dense head's heatmap of a detector (centre or nearest corner), ready to draw."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
from torch import nn

from cornerpoint3d.errors import InputError
from cornerpoint3d.models.batch import VoxelBatch
from cornerpoint3d.viz.bev import HeatmapLayer


@torch.no_grad()
def model_heatmaps(model: nn.Module, batch: VoxelBatch, class_index: int = 0) -> List[HeatmapLayer]:
    """Per frame of ``batch``, the sigmoid heatmap of class ``class_index`` in the model's (shifted) frame.

    Needs a ``cornerpoint3d.models.detectors.single_stage.SingleStageDetector`` with a heatmap head
    (its ``extract``, ``bev_grid`` and ``dense_head``), or a two-stage detector on one (its first
    stage's heatmap is drawn). Anything else is an ``InputError``.
    """
    model.eval()
    model = getattr(model, "first_stage", model)
    head = model.dense_head
    if not hasattr(head, "coder"):
        raise InputError("--heatmap needs a heatmap detector (CenterPoint, CornerPoint3D or one with EdgeHead); "
                         "this checkpoint's head has no heatmap (SECOND's anchors)")
    outputs = head(model.extract(batch).bev)
    scores = torch.sigmoid(outputs["heatmap"][:, class_index]).float().cpu().numpy()  # (B, H, W)
    bm = model.bev_grid
    extent = (bm.x_min, bm.x_min + bm.cell_x * bm.width, bm.y_min, bm.y_min + bm.cell_y * bm.height)
    kind = "nearest-corner" if head.cfg.keypoint == "corner" else "centre"
    label = f"{kind} heatmap, {model.class_names[class_index]}"
    return [HeatmapLayer(values=np.asarray(s), extent=extent, label=label) for s in scores]


def model_outputs(ckpt: str | Path, data: str | Path, frame_ids: Sequence[str], domain: Optional[str] = None,
                  device: str = "cpu", heatmap: bool = True) -> Tuple[Dict[str, tuple], list]:
    """A checkpoint's detections (and heatmaps) on frames of a KITTI-layout folder.

    Returns:
        ``{frame id: (boxes (N, 7) in the points' frame, scores (N,), HeatmapLayer or None)}`` and the
        model's point range.
    """
    from cornerpoint3d.data.transforms import z_shift_of
    from cornerpoint3d.engine.collate import collate_voxel_samples
    from cornerpoint3d.engine.data_setup import evaluation_samples
    from cornerpoint3d.engine.distributed import resolve_device
    from cornerpoint3d.engine.inference import load_trained_model

    dev = resolve_device(device)
    model, cfg = load_trained_model(str(ckpt), dev)
    samples, _ = evaluation_samples(cfg.data, cfg.grid, str(data), None, domain, frames=list(frame_ids))
    results = {}
    for i in range(len(samples)):
        item = samples[i]
        batch = collate_voxel_samples([item]).batch.to(dev)
        det = model.predict(batch)[0]
        boxes = det.boxes.double().cpu().numpy().reshape(-1, 7).copy()
        boxes[:, 2] -= z_shift_of(item.sample)
        heat = model_heatmaps(model, batch)[0] if heatmap else None
        results[item.frame_id] = (boxes, det.scores.double().cpu().numpy(), heat)
    return results, cfg.grid.point_range


def heatmap_pictures(ckpt: str | Path, data: str | Path, frame_ids: Sequence[str], out_dir: str | Path,
                     prefix: str, title: str, domain: Optional[str] = None, device: str = "cpu") -> List[Path]:
    """One BEV picture per frame: points, ground truth, the model's boxes and its heatmap
    (``out_dir/<prefix>__<frame id>.png``), e.g. a centre and a nearest-corner model on the same frames."""
    from cornerpoint3d.data.dataset import KittiLayoutDataset
    from cornerpoint3d.viz.bev import render_bev

    outputs, model_range = model_outputs(ckpt, data, frame_ids, domain, device, heatmap=True)
    dataset = KittiLayoutDataset(str(data), split=None, frames=list(frame_ids))
    paths = []
    for fid in frame_ids:
        frame = dataset.load(fid)
        boxes, scores, heat = outputs[fid]
        path = Path(out_dir) / f"{prefix}__{fid}.png"
        render_bev(path, frame.points, frame.gt_boxes, boxes, scores, model_range=model_range, heatmap=heat,
                   gt_names=frame.gt_names, title=f"{title}, frame {fid}")
        paths.append(path)
    return paths
