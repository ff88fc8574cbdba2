"""On-disk formats: KITTI labels/results/calib/velodyne, nuScenes, Waymo (OpenPCDet layout)."""
