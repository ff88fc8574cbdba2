"""Detectors assembled from named parts: VFE, sparse 3D backbone, BEV backbone, MSGM, dense heads.

Import parts from their modules, e.g. ``from cornerpoint3d.models.build import build_detector``
and ``from cornerpoint3d.models.config import DetectorConfig, GridConfig`` (importing this
package itself does not import torch or spconv).
"""
