"""Shared test fixtures: paths to the small real data shipped in tests/data."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"
REAL = DATA / "real"
KITTI_REAL = REAL / "kitti_object_vis" / "data" / "object" / "training"


@pytest.fixture(scope="session")
def kitti_real_dir() -> Path:
    """Three real KITTI training frames (velodyne, label_2, calib; image_2 for 000000)."""
    return KITTI_REAL
