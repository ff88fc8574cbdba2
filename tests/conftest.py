"""Shared test fixtures: paths to the small real data shipped in tests/data, small simulated sets."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Dict, Tuple

import pytest

DATA = Path(__file__).parent / "data"
REAL = DATA / "real"
KITTI_REAL = REAL / "kitti_object_vis" / "data" / "object" / "training"


@pytest.fixture(scope="session")
def kitti_real_dir() -> Path:
    """Three real KITTI training frames (velodyne, label_2, calib; image_2 for 000000)."""
    return KITTI_REAL


@pytest.fixture(scope="session")
def small_sim_set(tmp_path_factory) -> Callable[..., Path]:
    """``small_sim_set(domain, frames, seed)``: a simulated set written by ``sim generate``
    (half of it the val split), made once per pytest run for each (domain, frames, seed)."""
    from cornerpoint3d.commands.main import main

    made: Dict[Tuple[str, int, int], Path] = {}

    def make(domain: str, frames: int, seed: int) -> Path:
        key = (domain, frames, seed)
        if key not in made:
            path = tmp_path_factory.mktemp("sim") / f"sim-{domain}"
            assert main(["sim", "generate", "--domain", domain, "--frames", str(frames), "--seed", str(seed),
                         "--out", str(path), "--no-progress", "--val-fraction", "0.5"]) == 0
            made[key] = path
        return made[key]

    return make
