"""Recall of labelled objects and false positives per frame, by distance band from the sensor.

What a detector finds and what it invents, counted frame by frame where the AP of a
small target set says little (``benchmarks/sim_to_real.py``, ``docs/sim_to_real.md``).
Boxes are LiDAR boxes ``(x, y, z, l, w, h, yaw)``; the distance of a box is the BEV
distance of its centre from the sensor, ``hypot(x, y)``. A band ``(low, high)`` holds the
distances ``low <= d < high``.

- :func:`recall_by_band`: a counted label is *found* when a detection scoring at least
  the threshold matches it at BEV IoU >= ``iou_threshold``; detections and labels are
  matched one to one, the highest score first (``metrics.greedy_match``). A label is
  banded by its own distance.
- :func:`false_positives_by_band`: a detection scoring at least the threshold is *false*
  when it matches no labelled object (any class: a car detection on a van is a class
  confusion, not an invented object) at BEV IoU >= ``iou_threshold``, one to one as above
  (a second detection of one object is false), and its image box does not lie on a
  DontCare area. KITTI marks DontCare areas in the image only (their 3D fields are
  placeholders), so the test is 2D: the detection's image box is on a DontCare area when
  the intersection with that area's box exceeds ``dontcare_overlap`` of the detection
  box's own area (the KITTI devkit's DontCare rule, ``evaluate_object.cpp``, criterion 0).
  Such detections are left out, neither true nor false. A detection is banded by its own
  distance.

:func:`frame_boxes` builds a frame's :class:`FrameBoxes` from its KITTI label and result
rows (camera frame) through its calib.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.geometry.iou import bev_iou
from cornerpoint3d.metrics.greedy_match import greedy_matches

#: The bands of ``docs/sim_to_real.md``, metres: 0-20, 20-30, 30-40, 40+.
DISTANCE_BANDS: Tuple[Tuple[float, float], ...] = ((0.0, 20.0), (20.0, 30.0), (30.0, 40.0), (40.0, float("inf")))
#: LiDAR-box columns of the BEV rows ``(x, y, l, w, yaw)``.
_BEV = [0, 1, 3, 4, 6]


def _rows(a: np.ndarray, width: int, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.size == 0:
        return arr.reshape(0, width)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{what} must have shape (N, {width}), got {arr.shape}")
    return arr


@dataclass(frozen=True)
class FrameBoxes:
    """One frame's labels and detections (L labels, D DontCare areas, K detections).

    Attributes:
        labels: ``(L, 7)`` LiDAR boxes of every labelled object, DontCare rows left out.
        counted: ``(L,)`` bool, the labels whose recall is measured (e.g. the cars inside the
            model's range).
        dontcare: ``(D, 4)`` image boxes ``x1, y1, x2, y2`` of the DontCare areas.
        detections: ``(K, 7)`` LiDAR boxes.
        scores: ``(K,)``.
        detection_image_boxes: ``(K, 4)`` the detections' image boxes (as the KITTI result rows
            hold them).
    """

    labels: np.ndarray
    counted: np.ndarray
    dontcare: np.ndarray
    detections: np.ndarray
    scores: np.ndarray
    detection_image_boxes: np.ndarray

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        set_("labels", _rows(self.labels, 7, "labels"))
        set_("dontcare", _rows(self.dontcare, 4, "dontcare"))
        set_("detections", _rows(self.detections, 7, "detections"))
        set_("detection_image_boxes", _rows(self.detection_image_boxes, 4, "detection_image_boxes"))
        set_("counted", np.asarray(self.counted, dtype=bool).reshape(-1))
        set_("scores", np.asarray(self.scores, dtype=np.float64).reshape(-1))
        if len(self.counted) != len(self.labels):
            raise ValueError(f"counted has {len(self.counted)} entries for {len(self.labels)} labels")
        if not (len(self.scores) == len(self.detection_image_boxes) == len(self.detections)):
            raise ValueError(f"{len(self.detections)} detections with {len(self.scores)} scores and "
                             f"{len(self.detection_image_boxes)} image boxes")


@dataclass(frozen=True)
class BandCount:
    """A count in one distance band.

    Attributes:
        low, high: the band, metres (``high`` may be ``inf``).
        count: labels found (recall) or false detections (false positives).
        total: labels counted in the band (recall) or frames (false positives).
    """

    low: float
    high: float
    count: int
    total: int

    @property
    def name(self) -> str:
        """``"20-30"``, or ``"40+"`` for an open band."""
        return band_name(self.low, self.high)

    @property
    def ratio(self) -> Optional[float]:
        """``count / total`` (recall, or false positives per frame); ``None`` when ``total`` is 0."""
        return self.count / self.total if self.total else None

    def to_json(self) -> Dict[str, object]:
        return {"band": self.name, "count": self.count, "total": self.total, "ratio": self.ratio}


def band_name(low: float, high: float) -> str:
    """``"20-30"`` for ``(20, 30)``, ``"40+"`` for ``(40, inf)``."""
    return f"{low:g}+" if np.isinf(high) else f"{low:g}-{high:g}"


def bev_distance(boxes: np.ndarray) -> np.ndarray:
    """``(N,)`` BEV distance of the box centres ``(N, 7)`` from the sensor, ``hypot(x, y)``."""
    b = _rows(boxes, 7, "boxes")
    return np.hypot(b[:, 0], b[:, 1])


def band_index(distance: np.ndarray, bands: Sequence[Tuple[float, float]] = DISTANCE_BANDS) -> np.ndarray:
    """``(N,)`` int64: the band of each distance (``low <= d < high``), -1 where none holds it."""
    d = np.asarray(distance, dtype=np.float64).reshape(-1)
    out = np.full(len(d), -1, dtype=np.int64)
    for k, (low, high) in enumerate(bands):
        out[(out < 0) & (d >= low) & (d < high)] = k
    return out


def _matches(detections: np.ndarray, labels: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Per detection, the label it matches one to one at BEV IoU >= ``iou_threshold`` (-1: none)."""
    if len(detections) == 0 or len(labels) == 0:
        return np.full(len(detections), -1, dtype=np.int64)
    iou = bev_iou(detections[:, _BEV], labels[:, _BEV], frame="lidar")
    return greedy_matches(iou, scores, iou_threshold)


def recall_by_band(frames: Sequence[FrameBoxes], iou_threshold: float, score_threshold: float = 0.0,
                   bands: Sequence[Tuple[float, float]] = DISTANCE_BANDS) -> List[BandCount]:
    """Per band, the counted labels found and counted over all ``frames`` (module doc).

    Args:
        frames: the frames.
        iou_threshold: the BEV IoU a match needs (``>=``).
        score_threshold: detections scoring below it are ignored (0: every detection).
        bands: ``(low, high)`` distance bands, metres.
    """
    found = np.zeros(len(bands), dtype=np.int64)
    total = np.zeros(len(bands), dtype=np.int64)
    for f in frames:
        labels = f.labels[f.counted]
        band = band_index(bev_distance(labels), bands)
        keep = f.scores >= score_threshold
        matched = _matches(f.detections[keep], labels, f.scores[keep], iou_threshold)
        hit = np.zeros(len(labels), dtype=bool)
        hit[matched[matched >= 0]] = True
        inside = band >= 0
        np.add.at(total, band[inside], 1)
        np.add.at(found, band[inside & hit], 1)
    return [BandCount(low, high, int(found[k]), int(total[k])) for k, (low, high) in enumerate(bands)]


def on_dontcare(image_boxes: np.ndarray, dontcare: np.ndarray, min_overlap: float) -> np.ndarray:
    """``(K,)`` bool: the image boxes ``(K, 4)`` whose intersection with some DontCare box ``(D, 4)``
    exceeds ``min_overlap`` of their own area (a box of no area is on none)."""
    a = _rows(image_boxes, 4, "image_boxes")
    dc = _rows(dontcare, 4, "dontcare")
    if len(a) == 0 or len(dc) == 0:
        return np.zeros(len(a), dtype=bool)
    w = np.minimum(a[:, None, 2], dc[None, :, 2]) - np.maximum(a[:, None, 0], dc[None, :, 0])
    h = np.minimum(a[:, None, 3], dc[None, :, 3]) - np.maximum(a[:, None, 1], dc[None, :, 1])
    inter = np.clip(w, 0.0, None) * np.clip(h, 0.0, None)
    area = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    return (area > 0) & np.any(inter > min_overlap * np.where(area > 0, area, 1.0)[:, None], axis=1)


def false_detections(frame: FrameBoxes, iou_threshold: float = 0.5, score_threshold: float = 0.3,
                     dontcare_overlap: float = 0.5) -> np.ndarray:
    """``(K,)`` bool: the detections of ``frame`` that are false (module doc)."""
    keep = frame.scores >= score_threshold
    false = np.zeros(len(frame.scores), dtype=bool)
    matched = _matches(frame.detections[keep], frame.labels, frame.scores[keep], iou_threshold)
    dc = on_dontcare(frame.detection_image_boxes[keep], frame.dontcare, dontcare_overlap)
    false[np.flatnonzero(keep)] = (matched < 0) & ~dc
    return false


def false_positives_by_band(frames: Sequence[FrameBoxes], iou_threshold: float = 0.5, score_threshold: float = 0.3,
                            dontcare_overlap: float = 0.5,
                            bands: Sequence[Tuple[float, float]] = DISTANCE_BANDS) -> List[BandCount]:
    """Per band, the false detections over all ``frames`` (``total``: the number of frames, so
    ``ratio`` is false positives per frame; module doc)."""
    count = np.zeros(len(bands), dtype=np.int64)
    for f in frames:
        band = band_index(bev_distance(f.detections), bands)
        false = false_detections(f, iou_threshold, score_threshold, dontcare_overlap)
        np.add.at(count, band[false & (band >= 0)], 1)
    return [BandCount(low, high, int(count[k]), len(frames)) for k, (low, high) in enumerate(bands)]


def frame_boxes(labels: KittiObjects, detections: KittiObjects, calib: KittiCalib,
                point_range: Sequence[float], cls: str = "Car") -> FrameBoxes:
    """A frame's :class:`FrameBoxes` from its KITTI rows (camera frame) and calib.

    Every non-DontCare label is kept; the counted ones are those named ``cls`` whose BEV
    centre lies inside ``point_range`` (``x_min, y_min, z_min, x_max, y_max, z_max``, the
    model's range: the cars it can see). The detections are those named ``cls``.
    """
    care = labels.select(labels.name != "DontCare")
    boxes = calib.camera_boxes_to_lidar(care.camera_boxes()) if len(care) else np.zeros((0, 7))
    r = point_range
    inside = (boxes[:, 0] >= r[0]) & (boxes[:, 0] <= r[3]) & (boxes[:, 1] >= r[1]) & (boxes[:, 1] <= r[4])
    dets = detections.select(detections.name == cls)
    det_boxes = calib.camera_boxes_to_lidar(dets.camera_boxes()) if len(dets) else np.zeros((0, 7))
    scores = dets.score if dets.score is not None else np.zeros(len(dets))
    return FrameBoxes(labels=boxes, counted=(care.name == cls) & inside,
                      dontcare=labels.bbox[labels.name == "DontCare"], detections=det_boxes, scores=scores,
                      detection_image_boxes=dets.bbox)


__all__ = ["DISTANCE_BANDS", "BandCount", "FrameBoxes", "band_index", "band_name", "bev_distance",
           "false_detections", "false_positives_by_band", "frame_boxes", "on_dontcare", "recall_by_band"]
