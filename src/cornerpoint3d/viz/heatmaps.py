"""The dense head's heatmap of a detector (centre or nearest corner), ready to draw."""

from __future__ import annotations

from typing import List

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
