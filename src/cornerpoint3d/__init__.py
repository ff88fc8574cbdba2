"""cornerpoint3d: cross-domain LiDAR 3D object detection that looks at the
nearest corner and the closer surfaces of objects instead of their centres.

Sub-packages (data flows one way, files -> data -> models -> metrics/viz):

- ``geometry``: the one box convention, frames, KITTI calib, corners, rotated IoU, G_cs.
- ``metrics``: closer-surface similarities, KITTI and overall AP protocols, reports.
- ``data``: file formats, datasets, cross-domain transforms, augmentation, voxelization.
- ``sim``: the simulated KITTI-, nuScenes- and Waymo-like LiDAR domains.
- ``models``: sparse backbones, BEV backbone, MSGM, dense heads, EdgeHead, detectors.
- ``engine``: configs, training/evaluation loops, checkpoints, DDP.
- ``viz``: BEV pictures, heatmaps, G_cs plots.
"""

__version__ = "0.1.0"
