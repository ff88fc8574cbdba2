"""Neighbourhood voting of the regression codes at decoding (see ``HeatmapHeadConfig.vote_radius``).

A head trained with ``regression_radius`` r > 0 predicts the same object from every cell within
r of its keypoint cell, each with the sub-cell offset measured from itself. Reading all of them
and averaging, weighted by the heatmap, lowers the variance of the decoded box compared with
reading the peak cell alone (the same idea as averaging the heads of an ensemble).
"""

from __future__ import annotations

import torch

#: first two code channels: the keypoint's sub-cell offset (feature cells); see ``keypoint_coding``
OFFSET = slice(0, 2)


def neighbourhood_offsets(radius: int, device=None) -> torch.Tensor:
    """``((2r+1)^2, 2)`` int64 ``(dx, dy)`` offsets of the cells within Chebyshev distance ``radius``."""
    r = torch.arange(-radius, radius + 1, device=device)
    dy, dx = torch.meshgrid(r, r, indexing="ij")
    return torch.stack([dx.reshape(-1), dy.reshape(-1)], dim=1)


def vote_codes(code_map: torch.Tensor, score_map: torch.Tensor, cells: torch.Tensor, labels: torch.Tensor,
               radius: int, gate: float) -> torch.Tensor:
    """``(K, R)`` codes of the peaks ``cells`` averaged over their neighbourhoods, in the peaks' own frame.

    Args:
        code_map: ``(R, H, W)`` regression codes of one frame; channels 0-1 are the sub-cell
            offset of the keypoint, the rest are averaged as they are (z, log sizes, cos/sin yaw,
            and for the corner head the corner-to-centre vector in metres).
        score_map: ``(C, H, W)`` heatmap probabilities (the weights; channel ``labels``).
        cells: ``(K, 2)`` int64 ``(x, y)`` peak cells.
        labels: ``(K,)`` int64 class of each peak.
        radius: neighbourhood radius in cells (0: the peak's codes unchanged).
        gate: a neighbour whose keypoint (cell + offset) lies more than this many cells from the
            peak's keypoint along x or y is left out: it predicts another object.

    Returns:
        codes whose offset is relative to the peak cell, so ``coder.decode(cells, codes, grid)`` applies.
    """
    h, w = code_map.shape[-2:]
    peak_codes = code_map[:, cells[:, 1], cells[:, 0]].T.float()  # (K, R)
    if radius <= 0 or cells.shape[0] == 0:
        return peak_codes
    nb = cells[:, None, :] + neighbourhood_offsets(radius, cells.device)[None]  # (K, N, 2)
    inside = (nb[..., 0] >= 0) & (nb[..., 0] < w) & (nb[..., 1] >= 0) & (nb[..., 1] < h)
    nx, ny = nb[..., 0].clamp(0, w - 1), nb[..., 1].clamp(0, h - 1)
    nb_codes = code_map[:, ny, nx].permute(1, 2, 0).float()  # (K, N, R)
    keypoints = torch.stack([nx, ny], dim=-1).to(nb_codes.dtype) + nb_codes[..., OFFSET]  # (K, N, 2)
    peak_keypoint = cells.to(nb_codes.dtype) + peak_codes[:, OFFSET]
    same_object = (keypoints - peak_keypoint[:, None, :]).abs().amax(dim=-1) <= gate
    weight = score_map[labels[:, None], ny, nx].float() * (inside & same_object)  # (K, N)
    total = weight.sum(dim=1)
    values = torch.cat([keypoints, nb_codes[..., 2:]], dim=-1)  # absolute keypoint, then the other codes
    mean = (weight[..., None] * values).sum(dim=1) / total.clamp(min=1e-12)[:, None]
    voted = torch.cat([mean[:, OFFSET] - cells.to(mean.dtype), mean[:, 2:]], dim=1)
    # a peak with zero weight everywhere (a zero heatmap) keeps its own codes
    return torch.where((total > 0)[:, None], voted, peak_codes)
