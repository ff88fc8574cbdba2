"""AP against a parameter of the target (a study's sweep, e.g. the sensor's beam count)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Sequence, Union

from cornerpoint3d.viz.gcs_plots import _pyplot, _save

PathLike = Union[str, Path]


def plot_ap_sweep(values: Sequence[float], series: Dict[str, Dict[str, Sequence[Dict[str, float]]]],
                  metric_names: Dict[str, str], parameter: str, title: str, path: PathLike) -> None:
    """One panel per metric, one line per model with its 95 % intervals as error bars (PNG).

    Args:
        values: the parameter's value at each point (x).
        series: model label -> metric -> one ``{"value", "low", "high"}`` (AP, %) per point.
        metric_names: metric key -> axis label.
    """
    plt = _pyplot()
    metrics = list(metric_names)
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.0 * len(metrics), 3.4), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        for label, by_metric in series.items():
            cells = by_metric[m]
            ys = [c["value"] for c in cells]
            err = [[c["value"] - c["low"] for c in cells], [c["high"] - c["value"] for c in cells]]
            ax.errorbar(list(values), ys, yerr=err, marker="o", capsize=3, label=label)
        ax.set_xlabel(parameter)
        ax.set_ylabel(f"{metric_names[m]} (%)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)
    plt.close(fig)
