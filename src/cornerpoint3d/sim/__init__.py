"""Simulated KITTI-, nuScenes- and Waymo-like LiDAR domains, written in the real KITTI layout.

Pipeline of one frame (all seeded by ``frame.frame_rng(seed, index)``):

- ``config``: the domain (sensor, label rules, scene statistics) from a preset or a YAML file;
- ``layout``: streets, buildings, walls, vegetation, poles, parked and moving vehicles,
  pedestrians and cyclists (``shapes``: objects as unions of boxes; ``scene``: the arrays);
- ``raycast``: numba first-hit ray casting with an azimuth-sector prefilter;
- with ``vehicles.model: meshes``: ``vehicle_mesh`` (vehicles as triangle meshes with
  materials) and ``mesh_raycast`` (their first hits with Embree, merged with ``raycast``'s);
- ``frame``: sensor effects (dropout, range noise, intensity) and the points frame;
- ``labels`` + ``calib``: KITTI label rows through the domain's calib;
- ``generate``: the KITTI layout on disk (resumable, parallel); ``stats``: dataset statistics;
- ``default_set``: the three domains the recipes train on (``cornerpoint3d sim default``);
- ``realism``: metrics that compare a domain with real frames (``realism_frames``: the labelled
  frames, real or simulated); ``realism_gap``: where a domain differs from real KITTI, from the
  car shapes (``realism_cars``), the above-ground clusters (``realism_clusters``) and the
  intensities (``realism_intensity``).
"""
