"""Voxelization speed on a real 120k-point KITTI frame (prints medians; not a test).

    .venv/bin/python benchmarks/voxelize_speed.py [--repeats 15]

Compares ``cornerpoint3d.data.voxelize`` with spconv's CPU ``PointToVoxel`` when
spconv is installed (both give identical output; see tests/test_data_voxelize.py).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cornerpoint3d.data.formats.velodyne import read_points_bin
from cornerpoint3d.data.voxelize import voxelize

FRAME = Path(__file__).resolve().parents[1] / "tests/data/real/kitti_object_vis/data/object/training/velodyne/000001.bin"
CONFIGS = {  # name: (voxel_size, point_range, max_points, max_voxels)
    "paper (0.1/0.1/0.15, +-75.2 m, 5 pts, 90k voxels)": ((0.1, 0.1, 0.15), (-75.2, -75.2, -2, 75.2, 75.2, 4), 5, 90_000),
    "cpu-scale (0.2/0.2/0.3, +-51.2 m, 5 pts, 40k voxels)": ((0.2, 0.2, 0.3), (-51.2, -51.2, -2, 51.2, 51.2, 4), 5, 40_000),
}


def median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    pts = read_points_bin(FRAME, 4)
    pts[:, 2] += 1.6  # the KITTI ground shift, so the [-2, 4] z range holds the scene
    print(f"frame {FRAME.name}: {len(pts)} points")
    try:
        import torch
        from spconv.pytorch.utils import PointToVoxel
        torch.set_num_threads(1)
    except ImportError:
        PointToVoxel = None
    for name, (vs, pr, t, mv) in CONFIGS.items():
        v = voxelize(pts, vs, pr, t, mv)
        ours = median_ms(lambda: voxelize(pts, vs, pr, t, mv), args.repeats)
        line = f"{name}: {len(v)} voxels, cornerpoint3d {ours:.1f} ms"
        if PointToVoxel is not None:
            gen = PointToVoxel(vsize_xyz=list(vs), coors_range_xyz=list(pr), num_point_features=4,
                               max_num_voxels=mv, max_num_points_per_voxel=t)
            tp = torch.from_numpy(pts)
            theirs = median_ms(lambda: gen(tp), args.repeats)
            line += f", spconv PointToVoxel (CPU, 1 thread) {theirs:.1f} ms, ratio {ours / theirs:.2f}"
        print(line)


if __name__ == "__main__":
    main()
