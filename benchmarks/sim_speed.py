"""Simulator speed: frames/s per domain, one process, scene + ray cast + sensor effects + labels.

    .venv/bin/python benchmarks/sim_speed.py [--frames 30] [--domains kitti nuscenes waymo] [--write DIR]
                                             [--vehicles boxes meshes] [--cpu]

Prints, per domain, the median time per frame and its inverse (frames/s), the
points per frame, and the split between ray casting and the rest. With
``--write DIR`` the frames are also written in the KITTI layout (``sim.generate.write_frame``)
and the disk footprint per frame is printed. The first frame (numba load) is not timed.
``--vehicles`` names the vehicle models to time (``vehicles.model``; ``meshes`` needs
``embreex``); with several, the models take turns frame by frame, so a load on the machine
weighs on each alike. ``--cpu`` times the frames by the process's CPU time
(``time.process_time``) instead of the wall clock: on a machine shared with other work the
time the process waits for a core does not count, so the figures vary less from run to run
(the simulator runs on one thread).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import Callable, Dict, List, Tuple

import numpy as np

from cornerpoint3d.sim.calib import domain_calib, domain_calib_text
from cornerpoint3d.sim.config import PRESET_NAMES, DomainConfig, load_domain, replace
from cornerpoint3d.sim.frame import frame_rng, simulate_scene
from cornerpoint3d.sim.generate import frame_paths, write_frame
from cornerpoint3d.sim.labels import frame_labels
from cornerpoint3d.sim.layout import generate_scene


def _frame(cfg: DomainConfig, calib, text: str, i: int, write_dir: Path | None,
           clock: Callable[[], float] = time.perf_counter) -> Tuple[float, float, int]:
    """(total s, scene s, points) of frame ``i``, timed by ``clock``."""
    t0 = clock()
    if write_dir is not None:
        n = write_frame(cfg, write_dir, 0, i, calib, text)
        t1 = t0
    else:
        rng = frame_rng(0, i)
        scene = generate_scene(cfg, rng)
        t1 = clock()
        frame = simulate_scene(cfg, scene, rng)
        frame_labels(cfg, calib, frame)
        n = len(frame.points)
    t2 = clock()
    return t2 - t0, t1 - t0, n


def bench(domain: str, frames: int, write_dir: Path | None, models: Tuple[str, ...] = ("boxes",),
          clock: Callable[[], float] = time.perf_counter) -> List[dict]:
    base = load_domain(domain)
    cfgs = {m: replace(base, vehicles=dataclasses.replace(base.vehicles, model=m)) for m in models}
    calib = domain_calib(base.camera)
    text = domain_calib_text(base.camera)
    runs: Dict[str, List[Tuple[float, float, int]]] = {m: [] for m in models}
    for i in range(frames + 1):
        for m in models:
            wd = None if write_dir is None else (write_dir / m if len(models) > 1 else write_dir)
            r = _frame(cfgs[m], calib, text, i, wd, clock)
            if i:
                runs[m].append(r)
    out = []
    for m in models:
        total, scene_t, points = (np.array(v) for v in zip(*runs[m]))
        r = {"domain": domain, "vehicles": m, "median_s": float(np.median(total)),
             "fps": 1.0 / float(np.median(total)), "scene_s": float(np.median(scene_t)),
             "points": float(np.mean(points))}
        if write_dir is not None:
            wd = write_dir / m if len(models) > 1 else write_dir
            size = sum(p.stat().st_size for i in range(1, frames + 1) for p in frame_paths(wd, i))
            r["bytes_per_frame"] = size / frames
        out.append(r)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--domains", nargs="+", default=list(PRESET_NAMES))
    ap.add_argument("--write", metavar="DIR", help="also write the frames (KITTI layout) under DIR")
    ap.add_argument("--vehicles", nargs="+", choices=("boxes", "meshes"), default=["boxes"],
                    help="vehicle models to time (vehicles.model)")
    ap.add_argument("--cpu", action="store_true", help="time by the process's CPU time, not the wall clock")
    args = ap.parse_args()
    print("note: CPU time of this process" if args.cpu else "note: wall-clock on a shared machine; rerun for stable figures")
    print(f"{'domain':<10} {'vehicles':<8} {'frames/s':>9} {'ms/frame':>9} {'scene ms':>9} {'points':>8} "
          f"{'MB/frame':>9}")
    for d in args.domains:
        wd = Path(args.write) / d if args.write else None
        clock = time.process_time if args.cpu else time.perf_counter
        for r in bench(d, args.frames, wd, tuple(dict.fromkeys(args.vehicles)), clock):
            mb = f"{r['bytes_per_frame'] / 1e6:9.2f}" if "bytes_per_frame" in r else f"{'-':>9}"
            scene = f"{r['scene_s'] * 1e3:9.1f}" if not args.write else f"{'-':>9}"
            print(f"{d:<10} {r['vehicles']:<8} {r['fps']:>9.1f} {r['median_s'] * 1e3:>9.1f} {scene} "
                  f"{r['points']:>8.0f} {mb}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
