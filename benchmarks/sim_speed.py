"""Simulator speed: frames/s per domain, one process, scene + ray cast + sensor effects + labels.

    .venv/bin/python benchmarks/sim_speed.py [--frames 30] [--domains kitti nuscenes waymo] [--write DIR]

Prints, per domain, the median time per frame and its inverse (frames/s), the
points per frame, and the split between ray casting and the rest. With
``--write DIR`` the frames are also written in the KITTI layout (``sim.generate.write_frame``)
and the disk footprint per frame is printed. The first frame (numba load) is not timed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cornerpoint3d.sim.calib import domain_calib, domain_calib_text
from cornerpoint3d.sim.config import PRESET_NAMES, load_domain
from cornerpoint3d.sim.frame import frame_rng, simulate_scene
from cornerpoint3d.sim.generate import frame_paths, write_frame
from cornerpoint3d.sim.labels import frame_labels
from cornerpoint3d.sim.layout import generate_scene


def bench(domain: str, frames: int, write_dir: Path | None) -> dict:
    cfg = load_domain(domain)
    calib = domain_calib(cfg.camera)
    text = domain_calib_text(cfg.camera)
    total, scene_t, points = [], [], []
    for i in range(frames + 1):
        t0 = time.perf_counter()
        if write_dir is not None:
            n = write_frame(cfg, write_dir, 0, i, calib, text)
            t1 = t0
        else:
            rng = frame_rng(0, i)
            scene = generate_scene(cfg, rng)
            t1 = time.perf_counter()
            frame = simulate_scene(cfg, scene, rng)
            frame_labels(cfg, calib, frame)
            n = len(frame.points)
        t2 = time.perf_counter()
        if i:
            total.append(t2 - t0)
            scene_t.append(t1 - t0)
            points.append(n)
    out = {"domain": domain, "median_s": float(np.median(total)), "fps": 1.0 / float(np.median(total)),
           "scene_s": float(np.median(scene_t)), "points": float(np.mean(points))}
    if write_dir is not None:
        size = sum(p.stat().st_size for i in range(1, frames + 1) for p in frame_paths(write_dir, i))
        out["bytes_per_frame"] = size / frames
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--domains", nargs="+", default=list(PRESET_NAMES))
    ap.add_argument("--write", metavar="DIR", help="also write the frames (KITTI layout) under DIR")
    args = ap.parse_args()
    print("note: wall-clock on a shared machine; rerun for stable figures")
    print(f"{'domain':<10} {'frames/s':>9} {'ms/frame':>9} {'scene ms':>9} {'points':>8} {'MB/frame':>9}")
    for d in args.domains:
        wd = Path(args.write) / d if args.write else None
        r = bench(d, args.frames, wd)
        mb = f"{r['bytes_per_frame'] / 1e6:9.2f}" if "bytes_per_frame" in r else f"{'-':>9}"
        scene = f"{r['scene_s'] * 1e3:9.1f}" if not args.write else f"{'-':>9}"
        print(f"{d:<10} {r['fps']:>9.1f} {r['median_s'] * 1e3:>9.1f} {scene} {r['points']:>8.0f} {mb}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
