"""The dense heatmap head shared by CenterPoint and CornerPoint3D.

One module, parameterised by an :class:`~cornerpoint3d.models.heads.anchor_coding.AnchorCoder`:
the centre coder gives CenterPoint's head, the nearest-corner coder CornerPoint3D's
(its extra ``to_center`` branch is the paper's "additional separate head").
"""

from __future__ import annotations

from typing import Dict, List

import torch
import torch.nn.functional as F
from torch import nn

from cornerpoint3d.models.batch import Detections
from cornerpoint3d.models.config import HeadConfig
from cornerpoint3d.models.heads.anchor_coding import AnchorCoder
from cornerpoint3d.models.heads.losses import clamped_sigmoid, heatmap_focal_loss, masked_l1_loss
from cornerpoint3d.models.ops.nms import rotated_nms
from cornerpoint3d.models.heads.separate_head import SeparateHead
from cornerpoint3d.models.heads.targets import build_targets, gather_codes, neighbourhood_targets
from cornerpoint3d.models.heads.voting import vote_codes

HEATMAP = "heatmap"
SENSOR_DIRECTION_CHANNELS = 2


def sensor_direction_map(coder: AnchorCoder, like: torch.Tensor) -> torch.Tensor:
    """``(1, 2, H, W)`` unit BEV vector from the sensor (``coder.origin``) to each cell centre.

    A convolution cannot tell where the sensor is, but which corner of a box is the nearest
    depends on it (e.g. the two ends of the one visible side of a car abreast of the sensor);
    these two channels give the head that direction. Dtype and device of ``like``; zero at
    the sensor's own cell centre.
    """
    bm = coder.bev_map
    h, w = like.shape[-2:]
    ys, xs = torch.meshgrid(torch.arange(h, device=like.device, dtype=like.dtype) + 0.5,
                            torch.arange(w, device=like.device, dtype=like.dtype) + 0.5, indexing="ij")
    x = xs * bm.cell_x + bm.x_min - coder.origin[0]
    y = ys * bm.cell_y + bm.y_min - coder.origin[1]
    r = torch.sqrt(x * x + y * y).clamp(min=1e-6)
    return torch.stack([x / r, y / r])[None]


class DenseHead(nn.Module):
    """Heatmap + regression branches, their losses, and box decoding.

    Args:
        in_channels: C of the BEV features.
        num_classes: heatmap channels (one per class).
        coder: the anchor coder (its ``bev_map`` must match the feature map).
        cfg: head settings.
        post_center_range: ``(6,)`` decoded centres outside ``[min, max]`` are dropped.
    """

    def __init__(self, in_channels: int, num_classes: int, coder: AnchorCoder, cfg: HeadConfig,
                 post_center_range: List[float]):
        super().__init__()
        self.coder = coder
        self.cfg = cfg
        self.num_classes = num_classes
        branches = {HEATMAP: num_classes, **coder.branches}
        extra = SENSOR_DIRECTION_CHANNELS if cfg.sensor_direction else 0
        self.head = SeparateHead(in_channels + extra, cfg.head_channels, branches, cfg.num_conv,
                                 heatmap_branch=HEATMAP, hm_bias_init=cfg.hm_bias_init)
        weights = cfg.code_weights or [1.0] * coder.code_size
        self.register_buffer("code_weights", torch.tensor(weights, dtype=torch.float32), persistent=False)
        self.register_buffer("post_center_range", torch.tensor(post_center_range, dtype=torch.float32),
                             persistent=False)

    def forward(self, bev: torch.Tensor) -> Dict[str, torch.Tensor]:
        """``bev`` ``(B, C, H, W)`` -> ``{"heatmap": (B, classes, H, W) logits, "codes": (B, R, H, W)}``."""
        if self.cfg.sensor_direction:
            bev = torch.cat([bev, sensor_direction_map(self.coder, bev).expand(bev.shape[0], -1, -1, -1)], dim=1)
        out = self.head(bev)
        codes = torch.cat([out[name] for name in self.coder.branches], dim=1)
        return {HEATMAP: out[HEATMAP], "codes": codes}

    def loss(self, outputs: Dict[str, torch.Tensor], gt_boxes: List[torch.Tensor],
             gt_labels: List[torch.Tensor]) -> Dict[str, torch.Tensor]:
        """``{"loss", "hm_loss", "loc_loss"}`` of the head outputs against the ground truth."""
        hm_logits = outputs[HEATMAP]
        targets = build_targets(self.coder, gt_boxes, gt_labels, self.num_classes, self.cfg.gaussian_overlap,
                                self.cfg.min_radius, self.cfg.max_objects, hm_logits.device)
        hm_loss = heatmap_focal_loss(clamped_sigmoid(hm_logits), targets.heatmap)
        h, w = hm_logits.shape[-2:]
        reg = neighbourhood_targets(targets, self.cfg.regression_radius or 0, w, h)
        pred = gather_codes(outputs["codes"], reg.batch_index, reg.cells)
        loc_loss = masked_l1_loss(pred, reg.codes, self.code_weights)
        total = self.cfg.cls_weight * hm_loss + self.cfg.loc_weight * loc_loss
        return {"loss": total, "hm_loss": hm_loss.detach(), "loc_loss": loc_loss.detach()}

    @torch.no_grad()
    def decode(self, outputs: Dict[str, torch.Tensor]) -> List[Detections]:
        """Top-K heatmap peaks -> [codes voted over the peak's neighbours] -> boxes -> score / range
        filter -> rotated BEV NMS, per frame."""
        probs = torch.sigmoid(outputs[HEATMAP])
        scores_map = probs
        kernel = self.cfg.peak_kernel or 1
        if kernel > 1:  # keep local maxima only (see HeadConfig.peak_kernel)
            pooled = F.max_pool2d(scores_map, kernel, stride=1, padding=kernel // 2)
            scores_map = scores_map * (pooled == scores_map)
        b, c, h, w = scores_map.shape
        k = min(self.cfg.top_k, c * h * w)
        top_scores, top_idx = scores_map.reshape(b, -1).topk(k, dim=1)
        labels = top_idx // (h * w)
        flat_cell = top_idx % (h * w)
        cells = torch.stack([flat_cell % w, flat_cell // w], dim=-1)  # (B, K, 2) (x, y)
        results = []
        for i in range(b):
            code_i = vote_codes(outputs["codes"][i], probs[i], cells[i], labels[i], self.cfg.vote_radius or 0,
                                self.cfg.vote_gate)  # (K, R)
            boxes = self.coder.decode(cells[i], code_i)
            pr = self.post_center_range
            keep = (top_scores[i] > self.cfg.score_threshold)
            keep &= ((boxes[:, :3] >= pr[:3]) & (boxes[:, :3] <= pr[3:])).all(dim=1)
            boxes, sc, lab = boxes[keep], top_scores[i][keep], labels[i][keep]
            kept = rotated_nms(boxes, sc, self.cfg.nms_iou_threshold, self.cfg.nms_pre_max, self.cfg.nms_post_max)
            results.append(Detections(boxes=boxes[kept].float(), scores=sc[kept].float(), labels=lab[kept].long()))
        return results
