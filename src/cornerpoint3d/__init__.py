"""cornerpoint3d: cross-domain LiDAR 3D object detection that looks at the
nearest corner and the closer surfaces of objects instead of their centres.

Sub-packages, lowest layer first; a package imports only the ones before it
(``metrics``, ``data`` and ``sim`` form one layer; docs/architecture.md has the
rule, ``tests/test_layers.py`` checks it):

- ``geometry``: the one box convention, frames, KITTI calib, corners, rotated IoU, G_cs.
- ``metrics``: closer-surface similarities, KITTI and overall AP protocols, reports.
- ``data``: file formats, datasets, cross-domain transforms, augmentation, voxelization.
- ``sim``: the simulated KITTI-, nuScenes- and Waymo-like LiDAR domains.
- ``models``: sparse backbones, BEV backbone, MSGM, dense heads, EdgeHead, detectors.
- ``engine``: configs, training/evaluation loops, checkpoints, DDP.
- ``viz``: BEV pictures, heatmaps, G_cs plots.
- ``study``: experiment specs, their runs and the paper's tables.
- ``commands``: the ``cornerpoint3d`` command line.
"""

__version__ = "0.1.0"
