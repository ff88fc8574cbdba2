"""Class names in label and result files: KITTI's own names, unknown ones, the classes to evaluate.

Names are compared case-insensitively, as the KITTI devkit does. A name that is not KITTI's but
another dataset's class (nuScenes' ``bus``, Waymo's ``Sign``) is evaluated under no class, as the
KITTI protocol does for any other class, without a warning; any other name is likely a typo and
gets one.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path
from typing import Dict, Iterable, Tuple, Union

from cornerpoint3d.metrics.config import DEFAULT_CLASSES

#: The object types of KITTI's ``label_2`` files (the devkit's readme).
KITTI_NAMES = ("Car", "Van", "Truck", "Pedestrian", "Person_sitting", "Cyclist", "Tram", "Misc", "DontCare")
#: nuScenes' ten detection classes (nuscenes-devkit ``eval/detection/configs/detection_cvpr_2019.json``).
NUSCENES_NAMES = ("car", "truck", "bus", "trailer", "construction_vehicle", "pedestrian", "motorcycle",
                  "bicycle", "traffic_cone", "barrier")
#: Waymo Open Dataset's labelled object types (its ``label.proto``), as OpenPCDet's infos name them.
WAYMO_NAMES = ("Vehicle", "Pedestrian", "Cyclist", "Sign")
_KNOWN = {n.lower() for n in KITTI_NAMES + NUSCENES_NAMES + WAYMO_NAMES}
#: Unknown names listed in the warning line (the rest are counted).
_LISTED = 8


def unknown_names(names: Iterable[str]) -> Dict[str, int]:
    """``{name: count}`` of the ``names`` that are none of :data:`KITTI_NAMES`, :data:`NUSCENES_NAMES`
    or :data:`WAYMO_NAMES` (most frequent first)."""
    counts = Counter(str(n) for n in names if str(n).lower() not in _KNOWN)
    return dict(counts.most_common())


def warn_unknown_names(names: Iterable[str], where: Union[str, Path]) -> Dict[str, int]:
    """One ``warning:`` line on stderr naming ``where`` (a folder of label files) and the unknown
    names with their counts, if any (a typo such as ``Cra`` would otherwise drop those objects
    without a word); returns them."""
    unknown = unknown_names(names)
    if unknown:
        items = list(unknown.items())
        listed = ", ".join(f"{n!r} x{c}" for n, c in items[:_LISTED]) + (", ..." if len(items) > _LISTED else "")
        print(f"warning: {where}: {sum(unknown.values())} object(s) with a class name that is neither KITTI's "
              f"({', '.join(KITTI_NAMES)}) nor a nuScenes or Waymo class, evaluated under no class: {listed}",
              file=sys.stderr)
    return unknown


def default_classes(predicted: Iterable[str]) -> Tuple[str, ...]:
    """The classes ``eval`` reports without ``--classes``.

    Those of :data:`DEFAULT_CLASSES` (Car, Pedestrian, Cyclist) that the predictions hold; if
    they hold none of them, every class they hold (DontCare aside, sorted); with no prediction
    at all, :data:`DEFAULT_CLASSES`. A Car-only model thus gets a Car table, not two tables of
    zeros beside it.
    """
    held = {str(n).lower(): str(n) for n in predicted if str(n).lower() != "dontcare"}
    if not held:
        return DEFAULT_CLASSES
    chosen = tuple(c for c in DEFAULT_CLASSES if c.lower() in held)
    return chosen or tuple(sorted(held.values()))
