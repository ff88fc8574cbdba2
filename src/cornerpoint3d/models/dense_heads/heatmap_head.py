"""The dense heatmap head shared by CenterPoint and CornerPoint3D (``type: centre_heatmap |
corner_heatmap``).

One module, parameterised by a :class:`~cornerpoint3d.models.dense_heads.keypoint_coding.KeypointCoder`
chosen by the config's keypoint: the centre coder gives CenterPoint's head, the nearest-corner
coder CornerPoint3D's (its extra ``to_center`` branch is the paper's "additional separate head").
The optional heading and score branches (``heading_coding: pi_periodic``, ``corner_loss_weight``,
``iou_score``) are :mod:`~cornerpoint3d.models.dense_heads.box_branches`; off, the head is the same.
The detector's BEV grid is handed to :meth:`HeatmapHead.loss` and :meth:`HeatmapHead.decode`.
"""

from __future__ import annotations

from typing import Dict, List

import torch
import torch.nn.functional as F
from torch import nn

from cornerpoint3d.models.batch import Detections
from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.config import HeatmapHeadConfig, PostProcessConfig
from cornerpoint3d.models.dense_heads.box_branches import box_losses, extra_branches, front_back_at, rescore, weighted_total
from cornerpoint3d.models.dense_heads.keypoint_coding import make_coder
from cornerpoint3d.models.dense_heads.losses import clamped_sigmoid, heatmap_focal_loss, masked_l1_loss
from cornerpoint3d.models.dense_heads.separate_head import SeparateHead
from cornerpoint3d.models.dense_heads.targets import build_targets, gather_codes, neighbourhood_targets
from cornerpoint3d.models.dense_heads.voting import vote_codes
from cornerpoint3d.models.ops.postprocess import select

HEATMAP = "heatmap"


class HeatmapHead(nn.Module):
    """Heatmap + regression branches, their losses, and box decoding.

    Args:
        in_channels: C of the BEV features (the sensor-direction channels included, when a neck adds them).
        num_classes: heatmap channels (one per class).
        cfg: head settings; ``cfg.keypoint`` picks the coder.
        post_centre_range: ``(6,)`` decoded centres outside ``[min, max]`` are dropped.

    Attributes:
        in_channels, num_classes, cfg, coder: as given / chosen.
    """

    def __init__(self, in_channels: int, num_classes: int, cfg: HeatmapHeadConfig, post_centre_range: List[float]):
        super().__init__()
        self.coder = make_coder(cfg.keypoint, cfg.corner_origin, cfg.yaw_from_vector or 0.0,
                                nearest_only=cfg.candidates == "nearest_only", heading=cfg.heading_coding)
        self.cfg = cfg
        self.in_channels, self.num_classes = in_channels, num_classes
        self.extra = extra_branches(cfg)
        branches = {HEATMAP: num_classes, **self.coder.branches, **self.extra}
        self.head = SeparateHead(in_channels, cfg.head_channels, branches, cfg.num_conv,
                                 heatmap_branch=HEATMAP, hm_bias_init=cfg.hm_bias_init)
        weights = cfg.code_weights or [1.0] * self.coder.code_size
        self.register_buffer("code_weights", torch.tensor(weights, dtype=torch.float32), persistent=False)
        self.register_buffer("post_centre_range", torch.tensor(post_centre_range, dtype=torch.float32),
                             persistent=False)

    def forward(self, bev: torch.Tensor) -> Dict[str, torch.Tensor]:
        """``bev`` ``(B, C, H, W)`` -> ``{"heatmap": (B, classes, H, W) logits, "codes": (B, R, H, W)}``,
        plus ``"dir"`` ``(B, 2, H, W)`` / ``"iou"`` ``(B, 1, H, W)`` when those branches are on."""
        out = self.head(bev)
        codes = torch.cat([out[name] for name in self.coder.branches], dim=1)
        return {HEATMAP: out[HEATMAP], "codes": codes, **{name: out[name] for name in self.extra}}

    def loss(self, outputs: Dict[str, torch.Tensor], gt_boxes: List[torch.Tensor],
             gt_labels: List[torch.Tensor], grid: BEVGrid) -> Dict[str, torch.Tensor]:
        """``{"loss", "hm_loss", "loc_loss"}`` of the head outputs on ``grid`` against the ground truth
        (per frame ``(M_i, 7)`` boxes and ``(M_i,)`` class indices), plus ``"dir_loss"``,
        ``"corner_loss"``, ``"iou_loss"`` (unweighted) for the options that are on."""
        hm_logits = outputs[HEATMAP]
        targets = build_targets(self.coder, grid, gt_boxes, gt_labels, self.num_classes, self.cfg.gaussian_overlap,
                                self.cfg.min_radius, self.cfg.max_objects, hm_logits.device)
        hm_loss = heatmap_focal_loss(clamped_sigmoid(hm_logits), targets.heatmap)
        h, w = hm_logits.shape[-2:]
        reg = neighbourhood_targets(targets, self.cfg.regression_radius or 0, w, h)
        pred = gather_codes(outputs["codes"], reg.batch_index, reg.cells)
        loc_loss = masked_l1_loss(pred, reg.codes, self.code_weights)
        total = self.cfg.cls_weight * hm_loss + self.cfg.loc_weight * loc_loss
        extra = box_losses(self.cfg, self.coder, outputs, reg, pred, grid)
        total = weighted_total(self.cfg, extra, total)
        return {"loss": total, "hm_loss": hm_loss.detach(), "loc_loss": loc_loss.detach(),
                **{name: value.detach() for name, value in extra.items()}}

    @torch.no_grad()
    def decode(self, outputs: Dict[str, torch.Tensor], grid: BEVGrid) -> List[Detections]:
        """Top-K heatmap peaks -> [codes voted over the peak's neighbours] -> boxes [front/back from the
        ``dir`` branch; score rectified by the ``iou`` branch] -> range filter, ``cfg.postprocess``
        (``ops.postprocess.select``), per frame (boxes in metres, the frame of ``grid``)."""
        return self._decode(outputs, grid, self.cfg.postprocess)

    @torch.no_grad()
    def proposals(self, outputs: Dict[str, torch.Tensor], grid: BEVGrid,
                  budget: PostProcessConfig) -> List[Detections]:
        """RoIs for a second stage: :meth:`decode` with ``budget`` in place of ``cfg.postprocess``
        (the released CenterPoint-EdgeHead: the head's own boxes, NMS 0.7)."""
        return self._decode(outputs, grid, budget)

    def _decode(self, outputs: Dict[str, torch.Tensor], grid: BEVGrid, post: PostProcessConfig) -> List[Detections]:
        probs = torch.sigmoid(outputs[HEATMAP])
        scores_map = probs
        kernel = self.cfg.peak_kernel or 1
        if kernel > 1:  # keep local maxima only (see HeatmapHeadConfig.peak_kernel)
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
            boxes = self.coder.decode(cells[i], code_i, grid, front_back_at(outputs, i, cells[i]))
            scores = rescore(top_scores[i], outputs, i, cells[i], self.cfg.iou_score_beta)
            kept = select(boxes, scores, labels[i], post, centre_range=self.post_centre_range)
            results.append(Detections(boxes=boxes[kept].float(), scores=scores[kept].float(),
                                      labels=labels[i][kept].long()))
        return results
