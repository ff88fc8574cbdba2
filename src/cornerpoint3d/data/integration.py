"""Cross-domain data integration: the settings that make two datasets comparable.

Source and target domains differ in sensor height, label names and labelled
area. ST3D-style integration (used by the paper) fixes them explicitly; every
setting lives in :class:`DataIntegration`, a plain dataclass that is logged and
stored with an experiment (``to_dict``/``from_dict``, YAML-compatible through
``config_schema``):

- ``point_range``: the common range, ``[-75.2, -75.2, -2, 75.2, 75.2, 4]`` in the
  paper; points outside are dropped, and boxes whose centre is outside.
- ``z_shift``: added to the z of points and boxes so the ground lies near z = 0
  (KITTI +1.6, nuScenes +1.8, Waymo 0; a sim domain declares its own in
  ``domain.json``). Predictions are shifted back with :meth:`unshift_boxes`
  before they are written in the dataset's own frame.
- ``class_map``: raw label name -> common name (Waymo ``Vehicle``, nuScenes
  ``car``/``vehicle.car`` -> ``Car``, ...); ``class_names`` are the classes kept.
- ``fov_only``: keep only the points and boxes inside the image_2 view (KITTI
  targets, whose labels exist only there).
- ``point_features``: point columns fed to the model (3 = xyz only, as the paper).
- ``ego_radius``: points closer than this (BEV metres from the points-frame
  origin) are the sensor vehicle's own returns and are dropped. Real datasets
  get their usual value (:data:`EGO_RADIUS`); simulated domains (a
  ``domain.json``) get 0, because the simulator has no ego vehicle and its
  sensors already drop returns closer than their ``min_range``, so their
  training data are unchanged by this filter.

The transforms run in this order: ego filter, FOV filter (in the original frame), class
map, z-shift | augmentations | range filter, class filter, min points, feature
selection (see ``data/pipeline.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Dict, List, Literal, Mapping, Optional, Tuple

import numpy as np

from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.data.transforms import (EgoFilter, FovFilter, KeepClasses, MapClasses, MinPointsInBox, RangeFilter,
                                           SelectFeatures, ShiftZ, Transform)
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import as_boxes
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE

#: The paper's common point range ``[xmin, ymin, zmin, xmax, ymax, zmax]`` (after the z-shift).
PAPER_POINT_RANGE: Tuple[float, float, float, float, float, float] = (-75.2, -75.2, -2.0, 75.2, 75.2, 4.0)

#: ST3D's ground shifts (SHIFT_COOR z) per real dataset.
GROUND_Z_SHIFT: Dict[str, float] = {"kitti": 1.6, "nuscenes": 1.8, "lyft": 1.8, "waymo": 0.0}

#: Ego / minimum-range removal per real dataset (BEV metres around the points-frame origin):
#: KITTI's roof-mounted HDL-64 sees its own car within about 2.5 m, nuScenes' LIDAR_TOP
#: sweeps hold the ego body (and zero points) within about 2 m; Waymo's points are in the
#: vehicle frame and are left as they are.
EGO_RADIUS: Dict[str, float] = {"kitti": 2.5, "nuscenes": 2.0, "lyft": 2.0, "waymo": 0.0}

#: Raw label names of KITTI, Waymo (OpenPCDet infos) and nuScenes (detection names and
#: devkit category names) -> the common KITTI-style names. Unlisted names are unchanged
#: (and then dropped unless they are in ``class_names``).
STANDARD_CLASS_MAP: Dict[str, str] = {
    # Waymo
    "Vehicle": "Car", "vehicle": "Car", "Pedestrian": "Pedestrian", "Cyclist": "Cyclist",
    # nuScenes detection names
    "car": "Car", "pedestrian": "Pedestrian", "bicycle": "Cyclist", "motorcycle": "Cyclist",
    # nuScenes category names
    "vehicle.car": "Car", "vehicle.bicycle": "Cyclist", "vehicle.motorcycle": "Cyclist",
    "human.pedestrian.adult": "Pedestrian", "human.pedestrian.child": "Pedestrian",
    "human.pedestrian.construction_worker": "Pedestrian", "human.pedestrian.police_officer": "Pedestrian",
    # KITTI (identity, listed so the map documents every known name)
    "Car": "Car",
}

#: Datasets whose labels exist only in the front camera view.
FOV_ONLY_DATASETS = ("kitti",)


@dataclass
class DataIntegration:
    """Every cross-domain data setting, explicit (see the module doc).

    Attributes:
        point_range: ``(xmin, ymin, zmin, xmax, ymax, zmax)`` metres, in the shifted frame.
        z_shift: metres added to z of points and boxes.
        fov_only: keep only points/boxes inside image_2 (needs a calib).
        class_map: raw name -> common name.
        class_names: common names kept as ground truth, in label-index order.
        point_features: point columns kept for the model (>= 3).
        image_size: ``(width, height)`` of image_2 for the FOV filter.
        box_range_rule: ``"center"`` or ``"any_corner"`` (see ``RangeFilter``).
        min_points_in_box: drop boxes with fewer points (0 = keep all).
        ego_radius: drop points closer than this to the origin in BEV (0 = keep all).
        dataset: the dataset kind these defaults came from (for the log only).
    """

    point_range: Tuple[float, float, float, float, float, float] = PAPER_POINT_RANGE
    z_shift: float = 0.0
    fov_only: bool = False
    class_map: Dict[str, str] = field(default_factory=lambda: dict(STANDARD_CLASS_MAP))
    class_names: List[str] = field(default_factory=lambda: ["Car"])
    point_features: int = 3
    image_size: Tuple[int, int] = KITTI_IMAGE_SIZE
    box_range_rule: Literal["center", "any_corner"] = "center"
    min_points_in_box: int = 0
    ego_radius: float = 0.0
    dataset: str = "custom"

    def __post_init__(self) -> None:
        r = self.point_range
        if len(r) != 6 or not all(r[i + 3] > r[i] for i in range(3)):
            raise ValueError(f"point_range must be (xmin, ymin, zmin, xmax, ymax, zmax) with max > min, got {r}")
        if self.point_features < 3:
            raise ValueError(f"point_features must be >= 3, got {self.point_features}")
        if not self.class_names:
            raise ValueError("class_names must not be empty")
        if self.min_points_in_box < 0:
            raise ValueError("min_points_in_box must be >= 0")
        if not self.ego_radius >= 0.0:
            raise ValueError(f"ego_radius must be >= 0, got {self.ego_radius}")
        self.point_range = tuple(float(v) for v in r)  # type: ignore[assignment]

    # ------------------------------------------------------------ construction
    @classmethod
    def for_dataset(cls, dataset: str, **overrides: Any) -> "DataIntegration":
        """The ST3D defaults of a real dataset (``kitti``, ``nuscenes``, ``lyft``, ``waymo``)."""
        if dataset not in GROUND_Z_SHIFT:
            raise InputError(f"unknown dataset/domain name {dataset!r}; known: {sorted(GROUND_Z_SHIFT)}")
        base = dict(z_shift=GROUND_Z_SHIFT[dataset], fov_only=dataset in FOV_ONLY_DATASETS,
                    ego_radius=EGO_RADIUS[dataset], dataset=dataset)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def for_domain(cls, domain: DomainInfo, **overrides: Any) -> "DataIntegration":
        """Defaults from a dataset's ``domain.json`` (its own z-shift and FOV flag; no ego filter)."""
        base = dict(z_shift=domain.z_shift, fov_only=domain.labels_fov_only, dataset=domain.name)
        base.update(overrides)
        return cls(**base)

    def to_dict(self) -> Dict[str, Any]:
        """A JSON/YAML-able mapping (tuples become lists)."""
        d = dataclasses.asdict(self)
        d["point_range"] = list(self.point_range)
        d["image_size"] = list(self.image_size)
        return d

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any], source: Optional[str] = None) -> "DataIntegration":
        """Inverse of :meth:`to_dict`; unknown keys or wrong types -> ``ConfigError``."""
        from cornerpoint3d.config_schema import from_dict

        return from_dict(cls, dict(mapping), source=source)

    # ------------------------------------------------------------ transforms
    def pre_augmentation(self) -> List[Transform]:
        """Steps before augmentation: ego filter, FOV filter (original frame), class map, z-shift."""
        steps: List[Transform] = [EgoFilter(self.ego_radius)] if self.ego_radius > 0 else []
        if self.fov_only:
            steps.append(FovFilter(tuple(self.image_size)))  # type: ignore[arg-type]
        steps.append(MapClasses(dict(self.class_map)))
        if self.z_shift != 0.0:
            steps.append(ShiftZ(self.z_shift))
        return steps

    def post_augmentation(self) -> List[Transform]:
        """Steps after augmentation: range filter, class filter, min points, feature selection."""
        steps: List[Transform] = [RangeFilter(self.point_range, self.box_range_rule),
                                  KeepClasses(tuple(self.class_names))]
        if self.min_points_in_box > 0:
            steps.append(MinPointsInBox(self.min_points_in_box))
        steps.append(SelectFeatures(self.point_features))
        return steps

    # ------------------------------------------------------------ inverse
    def unshift_boxes(self, boxes: np.ndarray) -> np.ndarray:
        """Predictions ``(K, 7)`` in the shifted frame -> the dataset's own LiDAR frame."""
        b = as_boxes(boxes).copy()
        b[:, 2] -= self.z_shift
        return b

    def class_index(self, names: np.ndarray) -> np.ndarray:
        """``(M,)`` int64 indices of ``names`` in ``class_names`` (names must be kept classes)."""
        lookup = {n: i for i, n in enumerate(self.class_names)}
        try:
            return np.array([lookup[str(n)] for n in names], dtype=np.int64)
        except KeyError as e:
            raise ValueError(f"class {e.args[0]!r} is not one of {self.class_names}") from None
