"""Where a matched box goes wrong: centre, heading, size and near-surface errors of detection-label pairs.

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
- size errors: predicted minus labelled length, width and height (metres);
- along the line of sight (the BEV ray from the evaluation frame's origin, the camera or the
  sensor as for G_cs (``geometry.closer_surface``), through the label's centre), signed, positive
  where the detection lies farther: the centre error, and the near-surface error, how far the
  detection's nearest extent along that ray lies beyond the label's. A box too deep with its
  near side on the car has a near-surface error of 0 and a centre error of half the excess,
  which the centre distance alone does not tell apart from a box pushed away whole.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np

from cornerpoint3d.geometry.frames import camera_bev_corners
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
        sight_centre: (K,) centre error along the line of sight (m, positive: farther).
        near_surface: (K,) near-surface error along the line of sight (m, positive: farther).
    """

    centre: np.ndarray
    heading: np.ndarray
    flipped: np.ndarray
    length: np.ndarray
    width: np.ndarray
    height: np.ndarray
    sight_centre: np.ndarray
    near_surface: np.ndarray


def pair_errors(frames: FrameSet, matched: MatchedGaps) -> PairErrors:
    """The errors of ``matched``'s pairs, read from ``frames``' boxes."""
    g = frames.gt.boxes[matched.gt_index]
    d = frames.det.boxes[matched.det_index]
    turn = np.mod(d[:, _RY] - g[:, _RY] + np.pi, 2.0 * np.pi) - np.pi  # wrapped to [-pi, pi)
    heading = np.abs(np.mod(turn + np.pi / 2, np.pi) - np.pi / 2)  # folded to [0, pi/2]
    sight_centre, near_surface = _sight_errors(g, d)
    return PairErrors(centre=np.hypot(d[:, _X] - g[:, _X], d[:, _Z] - g[:, _Z]), heading=heading,
                      flipped=np.abs(turn) > np.pi / 2, length=d[:, _L] - g[:, _L], width=d[:, _W] - g[:, _W],
                      height=d[:, _H] - g[:, _H], sight_centre=sight_centre, near_surface=near_surface)


def _sight_errors(g: np.ndarray, d: np.ndarray):
    """``(centre error, near-surface error)`` ``(K,)`` each along the ray from the origin through
    each label's BEV centre (a label at the origin: the ray along +z), for camera boxes ``(K, 7)``."""
    centre = g[:, [_X, _Z]]
    dist = np.hypot(centre[:, 0], centre[:, 1])
    ray = np.where(dist[:, None] > 0, centre / np.maximum(dist, 1e-12)[:, None], [0.0, 1.0])
    # a box's nearest extent along the ray: the least projection of its four BEV corners
    near_d, near_g = (np.einsum("kcj,kj->kc", camera_bev_corners(b[:, [_X, _Z, _L, _W, _RY]]), ray).min(axis=1)
                      for b in (d, g))
    return np.einsum("kj,kj->k", d[:, [_X, _Z]] - centre, ray), near_d - near_g


def error_summary(errors: PairErrors, num_gt: int) -> Dict[str, Optional[float]]:
    """The figures a report quotes (``None`` where there is no pair).

    Keys: ``pairs``; ``matched_share`` (pairs / labels of the class); ``centre_median`` (m);
    ``heading_median_deg``, ``heading_p90_deg``; ``flipped_share``; ``length_mean``,
    ``width_mean`` (signed, m); ``sight_centre_median``, ``near_surface_median`` (signed, m).
    """
    k = len(errors.centre)
    out: Dict[str, Optional[float]] = {"pairs": k, "matched_share": round(k / num_gt, 4) if num_gt else None}
    if not k:
        return {**out, **dict.fromkeys(("centre_median", "heading_median_deg", "heading_p90_deg", "flipped_share",
                                        "length_mean", "width_mean", "sight_centre_median", "near_surface_median"))}
    deg = np.degrees(errors.heading)
    return {**out, "centre_median": round(float(np.median(errors.centre)), 4),
            "heading_median_deg": round(float(np.median(deg)), 3),
            "heading_p90_deg": round(float(np.quantile(deg, 0.9)), 3),
            "flipped_share": round(float(np.mean(errors.flipped)), 4),
            "length_mean": round(float(np.mean(errors.length)), 4),
            "width_mean": round(float(np.mean(errors.width)), 4),
            "sight_centre_median": round(float(np.median(errors.sight_centre)), 4),
            "near_surface_median": round(float(np.median(errors.near_surface)), 4)}
