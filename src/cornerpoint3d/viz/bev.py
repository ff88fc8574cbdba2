"""Bird's-eye-view pictures: points, ground-truth and predicted boxes, an optional heatmap.

Everything is drawn in one LiDAR-type frame (x forward to the right of the
picture, y left to its top, metres), the frame the boxes are given in. The PNG
is written atomically (matplotlib's Agg backend; no display needed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.geometry.boxes import as_boxes, corners_bev
from cornerpoint3d.io_utils import atomic_save_with

PathLike = Union[str, Path]
GT_COLOUR = "#1a9641"
PRED_COLOUR = "#d7191c"


@dataclass
class HeatmapLayer:
    """A heatmap drawn under the points.

    Attributes:
        values: ``(H, W)`` in [0, 1]; row ``j`` is y cell ``j``, column ``i`` is x cell ``i``.
        extent: ``(x_min, x_max, y_min, y_max)`` metres covered by the map.
        label: colour-bar label (e.g. "nearest-corner heatmap, Car").
    """

    values: np.ndarray
    extent: Tuple[float, float, float, float]
    label: str = "heatmap"


def _draw_boxes(ax, boxes: np.ndarray, colour: str, scores: Optional[np.ndarray] = None,
                linestyle: str = "-") -> None:
    b = as_boxes(boxes)
    if len(b) == 0:
        return
    corners = corners_bev(b)  # (K, 4, 2) CCW from front-left
    for k in range(len(b)):
        ring = np.vstack([corners[k], corners[k][:1]])
        ax.plot(ring[:, 0], ring[:, 1], color=colour, linewidth=1.0, linestyle=linestyle)
        front = corners[k][[0, 3]].mean(axis=0)  # mid-point of the front edge shows the heading
        ax.plot([b[k, 0], front[0]], [b[k, 1], front[1]], color=colour, linewidth=1.0)
        if scores is not None:
            ax.text(corners[k][0, 0], corners[k][0, 1], f"{scores[k]:.2f}", color=colour, fontsize=6)


def render_bev(path: PathLike, points: np.ndarray, gt_boxes: Optional[np.ndarray] = None,
               pred_boxes: Optional[np.ndarray] = None, pred_scores: Optional[np.ndarray] = None,
               view_range: Optional[Sequence[float]] = None, heatmap: Optional[HeatmapLayer] = None,
               title: str = "", dpi: int = 150) -> None:
    """Write a BEV PNG.

    Args:
        path: output ``.png``.
        points: ``(P, >=2)`` x, y (further columns ignored).
        gt_boxes: ``(M, 7)`` ground truth (green).
        pred_boxes: ``(K, 7)`` predictions (red, dashed), with ``pred_scores`` ``(K,)`` written beside them.
        view_range: ``(x_min, y_min, x_max, y_max)`` or a 6-value point range; default: the points' extent.
        heatmap: drawn under everything.
        title: picture title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    try:
        if heatmap is not None:
            im = ax.imshow(heatmap.values, origin="lower", extent=heatmap.extent, cmap="viridis", vmin=0.0,
                           vmax=max(1e-6, float(np.max(heatmap.values))), interpolation="nearest", alpha=0.9)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=heatmap.label)
        pts = np.asarray(points)
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=0.2, c="#555555" if heatmap is None else "white",
                       alpha=0.5, linewidths=0, rasterized=True)
        if gt_boxes is not None:
            _draw_boxes(ax, gt_boxes, GT_COLOUR)
        if pred_boxes is not None:
            _draw_boxes(ax, pred_boxes, PRED_COLOUR,
                        None if pred_scores is None else np.asarray(pred_scores).reshape(-1), "--")
        if view_range is not None:
            r = list(view_range)
            x0, y0, x1, y1 = (r[0], r[1], r[3], r[4]) if len(r) == 6 else r
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
        ax.plot([0], [0], marker="^", color="black", markersize=6)  # the sensor / frame origin
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        handles = [plt.Line2D([], [], color=GT_COLOUR, label="ground truth"),
                   plt.Line2D([], [], color=PRED_COLOUR, linestyle="--", label="prediction")]
        ax.legend(handles=handles, loc="upper right", fontsize=7)
        if title:
            ax.set_title(title, fontsize=9)
        fig.tight_layout()
        atomic_save_with(path, lambda f: fig.savefig(f, format="png", dpi=dpi))
    finally:
        plt.close(fig)
