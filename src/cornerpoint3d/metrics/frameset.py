"""A whole evaluation set as flat arrays: ground truth and detections of F frames.

Objects of all frames are concatenated (frame ``f`` owns rows
``start[f]:start[f+1]``), which lets the numba kernels walk the set without any
Python objects. Boxes are camera evaluation boxes ``(x, y, z, l, h, w, ry)``
(bottom centre, camera y down; ``geometry.frames``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects


def lower_names(names: np.ndarray) -> np.ndarray:
    """Lower-case copy (N,) of an object array of names (each distinct name is lowered once)."""
    lower = {n: str(n).lower() for n in set(names.tolist())}
    return np.array([lower[n] for n in names.tolist()], dtype=object).reshape(-1)


@dataclass
class FlatObjects:
    """Objects of F frames, concatenated (N rows in all).

    Attributes:
        start: (F+1,) int64 row offsets; frame ``f`` is ``start[f]:start[f+1]``.
        name: (N,) object, class names as written.
        name_lower: (N,) object, lower-case names (the devkit compares case-insensitively).
        truncated: (N,) float64.
        occluded: (N,) int64.
        bbox: (N, 4) float64 2D boxes ``x1, y1, x2, y2`` (pixels).
        boxes: (N, 7) float64 camera boxes ``(x, y, z, l, h, w, ry)``.
        score: (N,) float64 (zeros for ground truth).
    """

    start: np.ndarray
    name: np.ndarray
    name_lower: np.ndarray
    truncated: np.ndarray
    occluded: np.ndarray
    bbox: np.ndarray
    boxes: np.ndarray
    score: np.ndarray

    @property
    def num_frames(self) -> int:
        return len(self.start) - 1

    def __len__(self) -> int:
        return int(self.start[-1])

    @classmethod
    def from_columns(cls, counts: np.ndarray, name: np.ndarray, columns: np.ndarray,
                     score: np.ndarray) -> "FlatObjects":
        """From per-frame ``counts`` (F,), names (N,), the 14 numeric KITTI columns (N, 14) and scores (N,).

        Columns: truncated, occluded, alpha, x1, y1, x2, y2, h, w, l, x, y, z, rotation_y.
        """
        start = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=start[1:])
        c = columns.reshape(-1, 14)
        boxes = np.ascontiguousarray(np.column_stack([c[:, 10:13], c[:, 9], c[:, 7], c[:, 8], c[:, 13]]))
        return cls(start=start, name=name, name_lower=lower_names(name), truncated=c[:, 0].copy(),
                   occluded=c[:, 1].astype(np.int64), bbox=c[:, 3:7].copy(), boxes=boxes.reshape(-1, 7),
                   score=np.asarray(score, dtype=np.float64))

    @classmethod
    def concatenate(cls, frames: Sequence[KittiObjects]) -> "FlatObjects":
        counts = np.array([len(f) for f in frames], dtype=np.int64)
        start = np.zeros(len(frames) + 1, dtype=np.int64)
        np.cumsum(counts, out=start[1:])

        def cat(get, shape_tail, dtype):
            parts = [get(f) for f in frames if len(f)]
            if not parts:
                return np.zeros((0,) + shape_tail, dtype=dtype)
            return np.concatenate(parts).astype(dtype, copy=False).reshape((-1,) + shape_tail)

        name = cat(lambda f: f.name, (), object)
        return cls(
            start=start,
            name=name,
            name_lower=lower_names(name),
            truncated=cat(lambda f: f.truncated, (), np.float64),
            occluded=cat(lambda f: f.occluded, (), np.int64),
            bbox=cat(lambda f: f.bbox, (4,), np.float64),
            boxes=np.ascontiguousarray(cat(lambda f: f.camera_boxes(), (7,), np.float64)),
            score=cat(lambda f: f.score if f.score is not None else np.zeros(len(f)), (), np.float64),
        )


@dataclass
class FrameSet:
    """Ground truth and detections of the same F frames, in the same order."""

    frame_ids: List[str]
    gt: FlatObjects
    det: FlatObjects

    @classmethod
    def from_objects(cls, frame_ids: Sequence[str], gt: Sequence[KittiObjects],
                     det: Sequence[KittiObjects]) -> "FrameSet":
        if not (len(frame_ids) == len(gt) == len(det)):
            raise ValueError(f"frame_ids, gt and det differ in length: {len(frame_ids)}, {len(gt)}, {len(det)}")
        return cls(list(frame_ids), FlatObjects.concatenate(gt), FlatObjects.concatenate(det))
