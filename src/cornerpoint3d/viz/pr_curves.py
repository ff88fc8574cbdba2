"""Precision-recall curves of several models on one target (a study table's figure)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Sequence, Union

import numpy as np

from cornerpoint3d.viz.gcs_plots import _pyplot, _save

PathLike = Union[str, Path]


def plot_precision_recall(curves: Dict[str, Dict[str, Sequence[float]]], metric_names: Dict[str, str], title: str,
                          path: PathLike) -> None:
    """One panel per metric, one line per model (PNG).

    Args:
        curves: model label -> metric -> the evaluator's 41-point interpolated precision
            (recall 0, 1/40, ..., 1; ``metrics.evaluate.EvalResult.precision``).
        metric_names: metric key -> panel title (in panel order).
    """
    plt = _pyplot()
    metrics = list(metric_names)
    recall = np.linspace(0.0, 1.0, 41)
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 3.4), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        for label, by_metric in curves.items():
            prec = np.asarray(by_metric[m], dtype=float)
            ap = prec[1:].mean() * 100.0  # R40: the 40 points past recall 0
            ax.plot(recall, prec, label=f"{label} ({ap:.1f})")
        ax.set_title(f"{metric_names[m]} (R40 AP in brackets)", fontsize=9)
        ax.set_xlabel("recall")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("precision (interpolated)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)
    plt.close(fig)
