"""G_cs pictures: the proportion-difference bar chart of the paper and a gap histogram (matplotlib Agg)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.io_utils import atomic_write_bytes
from cornerpoint3d.metrics.gcs_analysis import ProportionDifference

PathLike = Union[str, Path]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: PathLike, dpi: int = 120) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def _draw_proportion_difference(ax, pd: ProportionDifference, title: str) -> None:
    centres = 0.5 * (pd.edges[:-1] + pd.edges[1:])
    width = np.diff(pd.edges)
    colours = np.where(pd.diff >= 0, "#2a7ab9", "#d9534f")
    ax.bar(centres, pd.diff * 100.0, width=width * 0.9, color=colours)
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xlim(pd.edges[0], pd.edges[-1])
    ax.set_xlabel("closer-surface gap $G_{cs}$ (m)")
    ax.set_ylabel("$P_B - P_A$ (%)")
    ax.set_title(title, fontsize=9)


def plot_proportion_difference(pd: ProportionDifference, path: PathLike, label_a: str = "A",
                               label_b: str = "B", title: str = "") -> None:
    """Bar chart of ``Diff_AB(i) = P_B^i - P_A^i`` over the G_cs sub-intervals, written to ``path`` (PNG)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    _draw_proportion_difference(ax, pd, title or f"B = {label_b} vs A = {label_a}  (pairs: {pd.n_b} / {pd.n_a})")
    try:
        _save(fig, path)
    finally:
        plt.close(fig)


def plot_proportion_difference_panels(panels: Sequence[Tuple[ProportionDifference, str]], path: PathLike,
                                      columns: int = 3, title: str = "") -> None:
    """Several proportion differences as one figure (the paper's grid of panels), written to ``path``.

    ``panels``: (difference, panel title) in reading order, ``columns`` per row; the panels
    share their y axis, so bar heights compare across panels.
    """
    if not panels:
        raise ValueError("no panels to draw")
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    plt = _pyplot()
    rows = -(-len(panels) // columns)
    cols = min(columns, len(panels))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), sharey=True, squeeze=False)
    for k, (pd, panel_title) in enumerate(panels):
        ax = axes[k // cols][k % cols]
        _draw_proportion_difference(ax, pd, f"({chr(ord('a') + k)}) {panel_title}" if len(panels) <= 26
                                    else panel_title)
        if k % cols:
            ax.set_ylabel("")
    for k in range(len(panels), rows * cols):
        axes[k // cols][k % cols].axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    try:
        _save(fig, path)
    finally:
        plt.close(fig)


def plot_gap_histograms(gaps: Sequence[np.ndarray], labels: Sequence[str], path: PathLike, bins: int = 20,
                        interval=(0.0, 2.0), title: str = "") -> None:
    """Overlaid G_cs histograms (share of pairs per bin, every bin drawn) of several runs, written to ``path``.

    The legend (the run names with their pair counts) sits below the axes, off the curves.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    edges = np.linspace(interval[0], interval[1], bins + 1)
    for g, lab in zip(gaps, labels):
        counts, _ = np.histogram(np.asarray(g), bins=edges)
        share = counts / max(len(g), 1) * 100.0
        ax.stairs(share, edges, label=f"{lab} (n={len(g)})", linewidth=1.4)
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("closer-surface gap $G_{cs}$ (m)")
    ax.set_ylabel("pairs (%)")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=max(1, len(labels)), frameon=False)
    try:
        _save(fig, path)
    finally:
        plt.close(fig)
