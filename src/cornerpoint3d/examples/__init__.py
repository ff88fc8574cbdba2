"""Small built-in data: ``kitti_small/`` (labels + two result sets) made by ``make_example.py``."""

from pathlib import Path

#: the built-in example: ``label_2/``, ``pred_a/``, ``pred_b/`` and ``val.txt``
KITTI_SMALL = Path(__file__).parent / "kitti_small"
