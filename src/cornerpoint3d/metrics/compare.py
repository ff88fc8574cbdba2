"""Two result folders on the same ground truth, compared by G_cs (``cornerpoint3d eval compare``).

For each class: the matched pairs' G_cs of run A and of run B
(:func:`~cornerpoint3d.metrics.gcs_analysis.matched_gaps`) and the paper's proportion
difference ``P_B - P_A`` (:func:`~cornerpoint3d.metrics.gcs_analysis.proportion_difference`).
The frames of both runs share one ground truth, so a paired bootstrap
(:func:`~cornerpoint3d.metrics.bootstrap.bootstrap_difference`) can follow on
:attr:`Comparison.frames_a` and :attr:`Comparison.frames_b`. No torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.gcs_analysis import ProportionDifference, matched_gaps, proportion_difference
from cornerpoint3d.metrics.loading import load_frames

PathLike = Union[str, Path]


@dataclass
class ClassComparison:
    """One class of a comparison.

    Attributes:
        num_gt: GT objects of the class.
        gaps_a, gaps_b: (K_a,), (K_b,) G_cs of the matched pairs of A and of B, metres.
        difference: the proportion difference of the two.
    """

    num_gt: int
    gaps_a: np.ndarray
    gaps_b: np.ndarray
    difference: ProportionDifference

    def to_json(self) -> dict:
        return {"num_gt": self.num_gt, "a": gap_summary(self.gaps_a), "b": gap_summary(self.gaps_b),
                "proportion_difference": self.difference.to_json()}


@dataclass
class Comparison:
    """A comparison of two result sets: the frames of each (one ground truth) and each class's figures."""

    frame_ids: Sequence[str]
    frames_a: FrameSet
    frames_b: FrameSet
    classes: Dict[str, ClassComparison]


def compare_results(gt_dir: PathLike, run_a: PathLike, run_b: PathLike, split: Optional[PathLike],
                    classes: Sequence[str], cs_definition: str = "paper", iou_gate: float = 0.5,
                    min_score: float = 0.0, bins: int = 20, interval: Tuple[float, float] = (0.0, 2.0),
                    normalize: str = "interval") -> Comparison:
    """Load both KITTI result folders against ``gt_dir`` and compare their matched pairs' G_cs per class."""
    ids, gts, dets_a = load_frames(gt_dir, run_a, split)
    _, _, dets_b = load_frames(gt_dir, run_b, split, warn_names=False)
    frames_a = FrameSet.from_objects(ids, gts, dets_a)
    frames_b = FrameSet(ids, frames_a.gt, FrameSet.from_objects(ids, gts, dets_b).det)
    per_class: Dict[str, ClassComparison] = {}
    for cls in classes:
        ga = matched_gaps(frames_a, cls, cs_definition, iou_gate, min_score)
        gb = matched_gaps(frames_b, cls, cs_definition, iou_gate, min_score)
        per_class[cls] = ClassComparison(ga.num_gt, ga.gap, gb.gap,
                                         proportion_difference(ga.gap, gb.gap, bins, interval, normalize))
    return Comparison(ids, frames_a, frames_b, per_class)


def run_names(run_a: str, run_b: str, name_a: Optional[str], name_b: Optional[str]) -> Tuple[str, str]:
    """Short names of two result folders: the given ones, else the shortest path tails that differ.

    ``runs/centerpoint/predictions`` and ``runs/cornerpoint/predictions`` become
    ``centerpoint/predictions`` and ``cornerpoint/predictions``, not "predictions" twice.
    """
    parts_a, parts_b = Path(run_a).resolve().parts, Path(run_b).resolve().parts
    depth = 1
    while depth < max(len(parts_a), len(parts_b)) and parts_a[-depth:] == parts_b[-depth:]:
        depth += 1
    auto_a, auto_b = "/".join(parts_a[-depth:]), "/".join(parts_b[-depth:])
    return name_a or auto_a, name_b or auto_b


def gap_summary(gaps: np.ndarray) -> dict:
    """Count, mean and quantiles (10/25/50/75/90 %) of matched-pair gaps ``(K,)``, metres."""
    if len(gaps) == 0:
        return {"n": 0, "mean": None, "median": None, "quantiles": None}
    q = np.quantile(gaps, [0.1, 0.25, 0.5, 0.75, 0.9])
    return {"n": int(len(gaps)), "mean": round(float(np.mean(gaps)), 4), "median": round(float(q[2]), 4),
            "quantiles": {k: round(float(v), 4) for k, v in zip(("p10", "p25", "p50", "p75", "p90"), q)}}
