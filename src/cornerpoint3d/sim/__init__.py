"""Simulated KITTI-, nuScenes- and Waymo-like LiDAR domains, written in the real KITTI layout."""
