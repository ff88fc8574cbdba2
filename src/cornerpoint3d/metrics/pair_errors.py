"""Where a matched box goes wrong: centre, heading and size errors of detection-label pairs.

An AP difference says that one detector's boxes overlap their labels better, not why.
The nuScenes devkit answers with its true-positive errors (translation, scale,
orientation); this module gives the same breakdown for the pairs of
:func:`metrics.gcs_analysis.matched_gaps` (best BEV IoU > 0.5 per label), so a report
can show whether a second stage gains through the heading, the centre or the size.

Conventions (camera evaluation boxes ``(x, y, z, l, h, w, ry)``, ``metrics.frameset``):

- centre error: BEV distance of the two bottom centres, camera ``x`` and ``z`` (metres);
- heading error: ``|ry_det - ry_gt|`` folded to [0, pi/2]: the box's orientation as BEV IoU
  and G_cs see it, where a box turned by pi is the same box;
- flipped: the unfolded difference (wrapped to [-pi, pi]) exceeds pi/2, i.e. the detection
  faces backwards (nuScenes' orientation error counts it; BEV IoU does not);
- size errors: predicted minus labelled length, width and height (metres).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np

from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.gcs_analysis import MatchedGaps

#: camera-box columns
_X, _Z, _L, _H, _W, _RY = 0, 2, 3, 4, 5, 6


@dataclass
class PairErrors:
    """Errors of K matched pairs (module doc for the conventions).

    Attributes:
        centre: (K,) BEV centre distance (m).
        heading: (K,) folded heading error in [0, pi/2] (radians).
        flipped: (K,) bool, the detection faces backwards.
        length, width, height: (K,) predicted minus labelled size (m).
    """

    centre: np.ndarray
    heading: np.ndarray
    flipped: np.ndarray
    length: np.ndarray
    width: np.ndarray
    height: np.ndarray


def pair_errors(frames: FrameSet, matched: MatchedGaps) -> PairErrors:
    """The errors of ``matched``'s pairs, read from ``frames``' boxes."""
    g = frames.gt.boxes[matched.gt_index]
    d = frames.det.boxes[matched.det_index]
    turn = np.mod(d[:, _RY] - g[:, _RY] + np.pi, 2.0 * np.pi) - np.pi  # wrapped to [-pi, pi)
    heading = np.abs(np.mod(turn + np.pi / 2, np.pi) - np.pi / 2)  # folded to [0, pi/2]
    return PairErrors(centre=np.hypot(d[:, _X] - g[:, _X], d[:, _Z] - g[:, _Z]), heading=heading,
                      flipped=np.abs(turn) > np.pi / 2, length=d[:, _L] - g[:, _L], width=d[:, _W] - g[:, _W],
                      height=d[:, _H] - g[:, _H])


def error_summary(errors: PairErrors, num_gt: int) -> Dict[str, Optional[float]]:
    """The figures a report quotes (``None`` where there is no pair).

    Keys: ``pairs``; ``matched_share`` (pairs / labels of the class); ``centre_median`` (m);
    ``heading_median_deg``, ``heading_p90_deg``; ``flipped_share``; ``length_mean``,
    ``width_mean`` (signed, m).
    """
    k = len(errors.centre)
    out: Dict[str, Optional[float]] = {"pairs": k, "matched_share": round(k / num_gt, 4) if num_gt else None}
    if not k:
        return {**out, **dict.fromkeys(("centre_median", "heading_median_deg", "heading_p90_deg", "flipped_share",
                                        "length_mean", "width_mean"))}
    deg = np.degrees(errors.heading)
    return {**out, "centre_median": round(float(np.median(errors.centre)), 4),
            "heading_median_deg": round(float(np.median(deg)), 3),
            "heading_p90_deg": round(float(np.quantile(deg, 0.9)), 3),
            "flipped_share": round(float(np.mean(errors.flipped)), 4),
            "length_mean": round(float(np.mean(errors.length)), 4), "width_mean": round(float(np.mean(errors.width)), 4)}
