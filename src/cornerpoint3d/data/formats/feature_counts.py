"""How many float32 values per point a ``.bin`` file holds, when the file does not say.

In this order: the ``domain.json`` of the KITTI layout the file sits in
(``ROOT/training/velodyne/NNNNNN.bin`` -> ``ROOT/domain.json``, its
``point_features``); else the dataset kind's own layout (:data:`PRESET_POINT_FEATURES`:
KITTI ``velodyne/*.bin`` x, y, z, reflectance; nuScenes ``*.pcd.bin`` x, y, z,
intensity, ring; Waymo as OpenPCDet's converter stores it, x, y, z, intensity,
elongation, NLZ flag); else KITTI's 4.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from cornerpoint3d.data.domain import DOMAIN_FILE, DomainInfo
from cornerpoint3d.data.formats.nuscenes import NUSCENES_POINT_FEATURES
from cornerpoint3d.data.formats.waymo import STORED_COLUMNS

#: KITTI ``velodyne/*.bin``: x, y, z, reflectance.
KITTI_POINT_FEATURES = 4
#: Values per point of each dataset kind's point files.
PRESET_POINT_FEATURES = {"kitti": KITTI_POINT_FEATURES, "nuscenes": NUSCENES_POINT_FEATURES,
                         "waymo": len(STORED_COLUMNS)}


def preset_point_features(preset: Optional[str]) -> int:
    """The point width of the dataset kind ``preset`` (``kitti``, ``nuscenes``, ``waymo``), else 4."""
    return PRESET_POINT_FEATURES.get(preset or "kitti", KITTI_POINT_FEATURES)


def layout_domain_file(points_path: Path) -> Optional[Path]:
    """``ROOT/domain.json`` when ``points_path`` is ``ROOT/<subdir>/velodyne/<frame>.bin`` and it exists."""
    if points_path.parent.name != "velodyne":
        return None
    candidate = points_path.parent.parent.parent / DOMAIN_FILE
    return candidate if candidate.is_file() else None


def point_features_for(points_path: Path, preset: Optional[str]) -> int:
    """Values per point of the ``.bin`` file ``points_path`` (see the module doc for the order)."""
    domain_file = layout_domain_file(points_path)
    if domain_file is not None:
        return DomainInfo.from_file(domain_file).point_features
    return preset_point_features(preset)
