"""Small built-in data: ``kitti_small/`` (labels + two result sets) made by ``make_example.py``."""
