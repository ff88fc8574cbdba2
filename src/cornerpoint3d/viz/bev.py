"""Bird's-eye-view pictures: points, ground-truth and predicted boxes, an optional heatmap.

Everything is drawn in one LiDAR-type frame (x forward to the right of the
picture, y left to its top, metres), the frame the boxes are given in. The PNG
is written atomically (matplotlib's Agg backend; no display needed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.geometry.boxes import as_boxes, corners_bev
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib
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


#: Ground-truth colours per class; any other class is drawn in OTHER_COLOUR, dotted.
CLASS_COLOURS = {"Car": GT_COLOUR, "Pedestrian": "#7b3294", "Cyclist": "#e66101"}
OTHER_COLOUR = "#4393c3"
#: Margin around the view, as a share of its larger side (at least 1 m).
VIEW_MARGIN = 0.05
#: With at least this many points the view spans their 0.2-99.8 % quantiles, not the extremes:
#: a few returns 80 m away do not shrink the scene to a corner of the picture.
ROBUST_VIEW_POINTS = 1000
FOV_COLOUR = "#2b83ba"


def camera_fov_polygon(calib: KittiCalib, reach: float, image_size: Tuple[int, int] = KITTI_IMAGE_SIZE
                       ) -> np.ndarray:
    """``(3, 2)`` LiDAR-frame ``(x, y)`` of the image_2 camera's horizontal field of view: the camera
    centre, then the left and right image edges ``reach`` metres ahead (depth in the camera frame)."""
    p2 = calib.P2
    fx, cx, bx = p2[0, 0], p2[0, 2], p2[0, 3]
    width = float(image_size[0])
    # u = (fx X + cx Z + bx) / Z in the rectified frame, so the edge pixel u at depth Z has X = ((u - cx) Z - bx) / fx
    rect = np.array([[-bx / fx, 0.0, 0.0],
                     [((0.0 - cx) * reach - bx) / fx, 0.0, reach],
                     [((width - cx) * reach - bx) / fx, 0.0, reach]])
    return calib.rect_to_lidar(rect)[:, :2]


def inside_polygon(xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: the points ``(N, 2)`` inside the convex ``polygon`` ``(K, 2)`` (either orientation)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    edges = np.roll(polygon, -1, axis=0) - polygon
    cross = edges[None, :, 0] * (xy[:, None, 1] - polygon[None, :, 1]) \
        - edges[None, :, 1] * (xy[:, None, 0] - polygon[None, :, 0])
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def bev_view(points: np.ndarray, model_range: Optional[Sequence[float]] = None,
             fov: Optional[np.ndarray] = None) -> Tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` of a picture: the points' BEV extent, clipped to the model's range.

    With ``model_range`` (a 6-value point range) the view never reaches further
    than that range plus a small margin, so the part the model sees fills the
    picture and the points beyond it show at the edge. With ``fov`` (a polygon, e.g.
    :func:`camera_fov_polygon`) only the points inside it count: a 360-degree scan of which the
    model sees the camera's view is drawn around that view. Dense clouds
    (:data:`ROBUST_VIEW_POINTS`) span their 0.2-99.8 % quantiles.
    """
    xy = np.asarray(points, dtype=np.float64).reshape(len(points), -1)[:, :2]
    if fov is not None:
        xy = xy[inside_polygon(xy, fov)]
    if len(xy) >= ROBUST_VIEW_POINTS:
        lo, hi = np.quantile(xy, 0.002, axis=0), np.quantile(xy, 0.998, axis=0)
    else:
        lo, hi = (xy.min(axis=0), xy.max(axis=0)) if len(xy) else (np.full(2, -1.0), np.full(2, 1.0))
    if fov is not None:  # the camera itself stays in view
        lo, hi = np.minimum(lo, fov[0]), np.maximum(hi, fov[0])
    if model_range is not None:
        r = np.asarray(model_range, dtype=np.float64)
        lo, hi = np.maximum(lo, r[[0, 1]]), np.minimum(hi, r[[3, 4]])
        if np.any(hi <= lo):  # no point inside the range: show the range
            lo, hi = r[[0, 1]], r[[3, 4]]
    margin = max(1.0, VIEW_MARGIN * float(np.max(hi - lo)))
    return lo[0] - margin, lo[1] - margin, hi[0] + margin, hi[1] + margin


def in_view(boxes: np.ndarray, view: Sequence[float]) -> np.ndarray:
    """``(K,)`` bool: the box centre lies inside ``view`` ``(x_min, y_min, x_max, y_max)``."""
    b = as_boxes(boxes)
    x0, y0, x1, y1 = view
    return (b[:, 0] >= x0) & (b[:, 0] <= x1) & (b[:, 1] >= y0) & (b[:, 1] <= y1)


def _label_position(x: float, y: float, view: Sequence[float]) -> Tuple[float, float, str, str]:
    """Where a score label at ``(x, y)`` goes so that it stays inside ``view``: the point, moved
    inwards by a small inset where it is near an edge, and the alignment that keeps the text in."""
    x0, y0, x1, y1 = view
    inset = 0.01 * max(x1 - x0, y1 - y0)
    ha = "right" if x > x1 - 6 * inset else "left"
    va = "top" if y > y1 - 2 * inset else "bottom"
    return (min(max(x, x0 + inset), x1 - inset), min(max(y, y0 + inset), y1 - inset), ha, va)


def _draw_boxes(ax, boxes: np.ndarray, colour: str, scores: Optional[np.ndarray] = None,
                linestyle: str = "-", view: Optional[Sequence[float]] = None) -> None:
    from matplotlib import patheffects

    b = as_boxes(boxes)
    if len(b) == 0:
        return
    corners = corners_bev(b)  # (K, 4, 2) CCW from front-left
    halo = [patheffects.withStroke(linewidth=2.0, foreground="white")]  # readable on points and heatmaps
    for k in range(len(b)):
        ring = np.vstack([corners[k], corners[k][:1]])
        ax.plot(ring[:, 0], ring[:, 1], color=colour, linewidth=1.0, linestyle=linestyle)
        front = corners[k][[0, 3]].mean(axis=0)  # mid-point of the front edge shows the heading
        ax.plot([b[k, 0], front[0]], [b[k, 1], front[1]], color=colour, linewidth=1.0)
        if scores is not None and (view is None or in_view(b[k:k + 1], view)[0]):
            x, y, ha, va = (corners[k][0, 0], corners[k][0, 1], "left", "bottom") if view is None \
                else _label_position(corners[k][0, 0], corners[k][0, 1], view)
            ax.text(x, y, f"{scores[k]:.2f}", color=colour, fontsize=6, ha=ha, va=va, clip_on=True,
                    path_effects=halo)


def _draw_ground_truth(ax, boxes: np.ndarray, names: Optional[Sequence[str]], view: Sequence[float]) -> List:
    """Ground truth in ``view``, one colour per class (see ``CLASS_COLOURS``); returns the legend handles."""
    import matplotlib.pyplot as plt

    b = as_boxes(boxes)
    labels = np.array(["Car"] * len(b) if names is None else [str(n) for n in names], dtype=object)
    seen = in_view(b, view)
    b, labels = b[seen], labels[seen]
    handles = []
    for name in dict.fromkeys(labels.tolist()):
        colour = CLASS_COLOURS.get(name, OTHER_COLOUR)
        style = "-" if name in CLASS_COLOURS else ":"
        _draw_boxes(ax, b[labels == name], colour, linestyle=style)
        handles.append(plt.Line2D([], [], color=colour, linestyle=style, label=f"ground truth {name}"))
    return handles


def view_counts(view: Sequence[float], gt_boxes: Optional[np.ndarray], gt_names: Optional[Sequence[str]],
                pred_boxes: Optional[np.ndarray], main_class: str = "Car") -> str:
    """``"2 Car GT, 1 other GT, 5 predictions in view"``: what the picture shows."""
    parts = []
    if gt_boxes is not None:
        b = as_boxes(gt_boxes)
        names = np.array(["Car"] * len(b) if gt_names is None else [str(n) for n in gt_names], dtype=object)
        seen = in_view(b, view)
        parts.append(f"{int(np.sum(seen & (names == main_class)))} {main_class} GT")
        others = int(np.sum(seen & (names != main_class)))
        if others:
            parts.append(f"{others} other GT")
    if pred_boxes is not None:
        parts.append(f"{int(np.sum(in_view(pred_boxes, view)))} predictions")
    return ", ".join(parts) + " in view" if parts else ""


def render_bev(path: PathLike, points: np.ndarray, gt_boxes: Optional[np.ndarray] = None,
               pred_boxes: Optional[np.ndarray] = None, pred_scores: Optional[np.ndarray] = None,
               view_range: Optional[Sequence[float]] = None, heatmap: Optional[HeatmapLayer] = None,
               title: str = "", dpi: int = 150, gt_names: Optional[Sequence[str]] = None,
               model_range: Optional[Sequence[float]] = None, fov: Optional[np.ndarray] = None) -> None:
    """Write a BEV PNG.

    Args:
        path: output ``.png``.
        points: ``(P, >=2)`` x, y (further columns ignored).
        gt_boxes: ``(M, 7)`` ground truth, coloured by class (``gt_names``; all Car if not given).
        pred_boxes: ``(K, 7)`` predictions (red, dashed), with ``pred_scores`` ``(K,)`` written beside them.
        view_range: ``(x_min, y_min, x_max, y_max)`` or a 6-value point range; default: :func:`bev_view`.
        heatmap: drawn under everything.
        title: picture title; the counts of what is in view are appended.
        model_range: the model's 6-value point range: drawn as a dashed rectangle (the model
            ignores the points beyond it) and bounding the default view.
        fov: the camera field of view the model was limited to (:func:`camera_fov_polygon`):
            drawn as two rays, and the default view fits the points inside it.

    Score labels are kept inside the picture; boxes whose centre lies outside the view are
    drawn (clipped) without a label.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if view_range is None:
        view = bev_view(points, model_range, fov)
    else:
        r = list(view_range)
        view = (r[0], r[1], r[3], r[4]) if len(r) == 6 else tuple(r)
    fig, ax = plt.subplots(figsize=(8, 8))
    try:
        handles = []
        if heatmap is not None:
            im = ax.imshow(heatmap.values, origin="lower", extent=heatmap.extent, cmap="viridis", vmin=0.0,
                           vmax=max(1e-6, float(np.max(heatmap.values))), interpolation="nearest", alpha=0.9)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=heatmap.label)
        pts = np.asarray(points)
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=0.2, c="#555555" if heatmap is None else "white",
                       alpha=0.5, linewidths=0, rasterized=True)
        if model_range is not None:
            r = model_range
            ax.add_patch(plt.Rectangle((r[0], r[1]), r[3] - r[0], r[4] - r[1], fill=False, color="#888888",
                                       linestyle="-.", linewidth=0.8))
            handles.append(plt.Line2D([], [], color="#888888", linestyle="-.",
                                      label="model range (points beyond are ignored)"))
        if fov is not None:
            apex = fov[0]
            for edge in fov[1:]:
                ax.plot([apex[0], edge[0]], [apex[1], edge[1]], color=FOV_COLOUR, linestyle=":", linewidth=1.0)
            handles.append(plt.Line2D([], [], color=FOV_COLOUR, linestyle=":",
                                      label="camera field of view (the model sees only this)"))
        if gt_boxes is not None:
            handles += _draw_ground_truth(ax, gt_boxes, gt_names, view)
        if pred_boxes is not None:
            _draw_boxes(ax, pred_boxes, PRED_COLOUR,
                        None if pred_scores is None else np.asarray(pred_scores).reshape(-1), "--", view)
            handles.append(plt.Line2D([], [], color=PRED_COLOUR, linestyle="--", label="prediction"))
        ax.set_xlim(view[0], view[2])
        ax.set_ylim(view[1], view[3])
        ax.plot([0], [0], marker="^", color="black", markersize=6)  # the sensor / frame origin
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if handles:
            ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)
        counts = view_counts(view, gt_boxes, gt_names, pred_boxes)
        full_title = ": ".join(t for t in (title, counts) if t)
        if full_title:
            ax.set_title(full_title, fontsize=9)
        fig.tight_layout()
        atomic_save_with(path, lambda f: fig.savefig(f, format="png", dpi=dpi))
    finally:
        plt.close(fig)
