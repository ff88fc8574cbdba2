"""Frame sources: readers that turn files into :class:`FrameSample` objects.

:class:`KittiLayoutDataset` reads the KITTI object layout, which is also the
layout every simulated domain is written in (``sim/generate.py``)::

    ROOT/
      domain.json                     (optional; required keys, see data/domain.py)
      ImageSets/{train,val,...}.txt   (optional; one frame id per line)
      training/velodyne/NNNNNN.bin    float32, point_features values per point
      training/calib/NNNNNN.txt       KITTI calib
      training/label_2/NNNNNN.txt     KITTI labels (camera frame)

Boxes come out in the LiDAR (points) frame, ``(x, y, z, l, w, h, yaw)``,
through :meth:`KittiCalib.camera_boxes_to_lidar`; ``DontCare`` rows are kept out
of ``gt_boxes`` but the full label (camera frame, DontCare included) is in
``meta[META_LABELS]`` for evaluation. Class names are returned as written; the
class map of the data integration (``data/integration.py``) renames them.

Every file of every listed frame is checked to exist when the dataset is built,
so a broken dataset fails at once with the file named, not in the middle of an
epoch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, List, Optional, Protocol, Sequence, Union, runtime_checkable

import numpy as np

from cornerpoint3d.data.domain import DOMAIN_FILE, DomainInfo
from cornerpoint3d.data.formats.feature_counts import preset_point_features
from cornerpoint3d.data.formats.kitti import KittiObjects, read_kitti_file
from cornerpoint3d.data.formats.point_checks import warn_if_misread
from cornerpoint3d.data.formats.velodyne import read_points_bin
from cornerpoint3d.data.sample import (META_DOMAIN, META_LABELS, META_POINTS_FILE, META_SOURCE, FrameSample)
from cornerpoint3d.data.splits import check_frame_id, frames_on_disk, read_frame_list
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.calib import KittiCalib

PathLike = Union[str, Path]

#: Label rows with this name are regions to ignore, not objects.
DONT_CARE = "DontCare"
#: ``split`` values that mean "every frame found in velodyne/".
ALL_FRAMES = ("all", None)


@runtime_checkable
class FrameSource(Protocol):
    """Anything the engine can draw frames from: a sized, indexable set of frames."""

    @property
    def frame_ids(self) -> List[str]: ...

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> FrameSample: ...


def kitti_objects_to_lidar(objects: KittiObjects, calib: KittiCalib) -> tuple[np.ndarray, np.ndarray]:
    """LiDAR-frame boxes ``(M, 7)`` and names ``(M,)`` of the non-DontCare objects."""
    keep = objects.name != DONT_CARE
    kept = objects.select(keep)
    if len(kept) == 0:
        return np.zeros((0, 7)), np.zeros(0, dtype=object)
    return calib.camera_boxes_to_lidar(kept.camera_boxes()), kept.name.astype(object)


class KittiLayoutDataset:
    """KITTI-layout reader for real KITTI and for the simulated domains.

    Args:
        root: the dataset root (the folder holding ``training/``).
        split: ``"train"``/``"val"``/any name -> ``ROOT/ImageSets/<split>.txt``; a path to
            a frame-list file; ``"all"`` or ``None`` -> every ``velodyne/*.bin`` on disk.
        point_features: float32 values per point in the ``.bin`` files. ``None`` takes
            ``domain.json``'s ``point_features``, else ``preset``'s (kitti 4, nuscenes 5,
            waymo 6: :mod:`cornerpoint3d.data.formats.feature_counts`). A value that
            contradicts ``domain.json`` is an error.
        frames: an explicit list of frame ids (overrides ``split``).
        with_labels: read ``label_2`` (False for a test split without labels).
        subdir: ``"training"`` or ``"testing"``.
        preset: the dataset kind (``kitti``, ``nuscenes``, ``waymo``) of a root without
            ``domain.json``: the default of ``point_features``.

    The first frame loaded is checked for values read with the wrong width (one
    warning line: :mod:`cornerpoint3d.data.formats.point_checks`).

    Raises:
        InputError: a missing folder, split file or per-frame file, a label without a
            points file, a bad ``domain.json``, a contradictory ``point_features``.
    """

    def __init__(self, root: PathLike, split: Union[str, Path, None] = "train",
                 point_features: Optional[int] = None, frames: Optional[Sequence[str]] = None,
                 with_labels: bool = True, subdir: str = "training", preset: Optional[str] = None):
        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError("dataset root not found", self.root)
        domain_path = self.root / DOMAIN_FILE
        self.domain: Optional[DomainInfo] = DomainInfo.from_file(domain_path) if domain_path.exists() else None
        self.point_features = self._declared_features(point_features, domain_path, preset)
        self._width_checked = False
        self.with_labels = with_labels
        base = self.root / subdir
        self.velodyne_dir, self.calib_dir, self.label_dir = base / "velodyne", base / "calib", base / "label_2"
        if not self.velodyne_dir.is_dir():
            raise InputError("no velodyne/ folder (expected ROOT/%s/velodyne)" % subdir, self.velodyne_dir)
        self._frame_ids = self._resolve_frames(split, frames)
        self._check_files()

    # ------------------------------------------------------------ setup
    def _declared_features(self, point_features: Optional[int], domain_path: Path, preset: Optional[str]) -> int:
        if self.domain is None:
            return preset_point_features(preset) if point_features is None else int(point_features)
        if point_features is not None and point_features != self.domain.point_features:
            raise InputError(f"point_features={point_features} was requested but the domain declares "
                             f"point_features={self.domain.point_features}", domain_path)
        return self.domain.point_features

    def _resolve_frames(self, split: Union[str, Path, None], frames: Optional[Sequence[str]]) -> List[str]:
        if frames is not None:
            return [check_frame_id(str(f), "frames argument") for f in frames]
        if split in ALL_FRAMES:
            ids = frames_on_disk(self.velodyne_dir, ".bin")
            if self.with_labels and self.label_dir.is_dir():
                # A label with no points file means the dataset is incomplete: say so.
                orphans = sorted(set(frames_on_disk(self.label_dir, ".txt")) - set(ids))
                if orphans:
                    raise InputError(f"label for frame {orphans[0]} has no points file "
                                     f"{self.velodyne_dir / (orphans[0] + '.bin')}"
                                     + (f" ({len(orphans)} such labels)" if len(orphans) > 1 else ""),
                                     self.label_dir / (orphans[0] + ".txt"))
            return ids
        split_str = str(split)
        is_path = isinstance(split, Path) or "/" in split_str or split_str.endswith(".txt")
        list_path = Path(split_str) if is_path else self.root / "ImageSets" / f"{split_str}.txt"
        if not is_path and not list_path.is_file():
            raise InputError(f"no ImageSets/{split_str}.txt in {self.root}; use --split all for every frame",
                             list_path)
        return read_frame_list(list_path)

    def _check_files(self) -> None:
        for fid in self._frame_ids:
            points = self.points_path(fid)
            if not points.is_file():
                if self.with_labels and self.label_path(fid).is_file():
                    raise InputError(f"label for frame {fid} has no points file {points}", self.label_path(fid))
                simulated = self.domain is not None and self.domain.extra.get("generator") == "cornerpoint3d.sim"
                hint = (" (a simulated domain generated only in part, e.g. only its val frames for testing: "
                        "`cornerpoint3d sim generate` with its arguments again writes the rest)") if simulated else ""
                raise InputError(f"points file of frame {fid} not found{hint}", points)
            if not self.calib_path(fid).is_file():
                raise InputError(f"calib file of frame {fid} not found", self.calib_path(fid))
            if self.with_labels and not self.label_path(fid).is_file():
                raise InputError(f"label file of frame {fid} not found", self.label_path(fid))

    # ------------------------------------------------------------ access
    @property
    def frame_ids(self) -> List[str]:
        return list(self._frame_ids)

    def points_path(self, frame_id: str) -> Path:
        return self.velodyne_dir / f"{frame_id}.bin"

    def calib_path(self, frame_id: str) -> Path:
        return self.calib_dir / f"{frame_id}.txt"

    def label_path(self, frame_id: str) -> Path:
        return self.label_dir / f"{frame_id}.txt"

    def __len__(self) -> int:
        return len(self._frame_ids)

    def __iter__(self) -> Iterator[FrameSample]:
        for i in range(len(self)):
            yield self[i]

    def __getitem__(self, index: int) -> FrameSample:
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame index {index} out of range for {len(self)} frames")
        return self.load(self._frame_ids[index])

    def load(self, frame_id: str) -> FrameSample:
        """Read one frame: points ``(P, point_features)`` float32, LiDAR-frame boxes, calib, labels."""
        points = read_points_bin(self.points_path(frame_id), self.point_features)
        if not self._width_checked:  # once per dataset: every frame has the same layout
            self._width_checked = True
            warn_if_misread(points, self.points_path(frame_id))
        calib = KittiCalib.from_file(self.calib_path(frame_id))
        labels = read_kitti_file(self.label_path(frame_id)) if self.with_labels else KittiObjects.empty()
        boxes, names = kitti_objects_to_lidar(labels, calib)
        meta = {
            META_SOURCE: str(self.root),
            META_DOMAIN: self.domain.name if self.domain is not None else None,
            META_LABELS: labels,
            META_POINTS_FILE: str(self.points_path(frame_id)),
        }
        return FrameSample(frame_id=frame_id, points=points, gt_boxes=boxes, gt_names=names,
                           calib=calib, meta=meta)
