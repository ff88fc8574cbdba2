"""File formats, datasets, cross-domain transforms, augmentations and voxelization.

Modules (import them directly; this package imports nothing heavy):

- ``sample``: :class:`FrameSample` and the ``META_*`` keys of its ``meta``.
- ``formats``: ``kitti`` (labels/results), ``velodyne`` (``.bin`` points), ``pcd``,
  ``nuscenes`` (devkit-based, optional), ``waymo`` (OpenPCDet processed layout),
  ``safe_pickle`` (restricted unpickler for info pickles), ``user_points`` (a point file of
  one's own: ``.bin``, ``.npy`` or ``.pcd``).
- ``domain``: ``domain.json`` (:class:`DomainInfo`); ``splits``: frame lists.
- ``dataset``: :class:`KittiLayoutDataset` (real KITTI and every sim domain), ``FrameSource``.
- ``integration``: :class:`DataIntegration` (range, z-shift, class map, FOV, features).
- ``transforms``: the deterministic steps; ``augment``: flip/rotate/scale;
  ``object_resize``: ROS and SN; ``bev_overlap``: exact BEV overlap test.
- ``pipeline``: ``build_pipeline``, ``AugmentationConfig``, ``DetectionDataset``.
- ``voxelize``: points -> spconv-ready voxels.
"""
