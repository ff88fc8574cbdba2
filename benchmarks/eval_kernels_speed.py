"""In-process speed of the evaluator's parts (complements ``eval_speed.py``, which times whole CLI runs).

Prints medians over ``--runs`` warm repetitions (the first call of each kernel,
which loads or compiles it, is excluded and printed separately):

* exact rotated BEV IoU: pairs per second, and shapely's rate on the same pairs;
* G_cs (paper, released): pairs per second;
* the whole protocol on a KITTI-val-sized in-memory set (``--frames`` 3769,
  ~9 GT and ~10 detections per frame): pair tables, and all of
  {bev, 3d, cs_bev, cs_abs} x {R11, R40} x {easy, moderate, hard} x 3 classes;
* peak resident memory of this process.

Usage::

    python benchmarks/eval_kernels_speed.py [--frames 3769] [--runs 5]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np


def _median_time(fn, runs: int) -> tuple:
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3769)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--pairs", type=int, default=1000, help="boxes per side for the pairwise kernels")
    args = ap.parse_args()

    from cornerpoint3d.geometry.closer_surface import closer_surface_gap
    from cornerpoint3d.geometry.frames import camera_bev_corners
    from cornerpoint3d.geometry.iou import bev_iou
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.evaluate import evaluate_frameset
    from cornerpoint3d.metrics.frameset import FrameSet
    from cornerpoint3d.metrics.similarity import compute_pair_tables
    from cornerpoint3d.metrics.synthetic import random_set

    rng = np.random.default_rng(0)
    n = args.pairs

    def boxes():
        return np.column_stack([rng.uniform(-4, 4, n), rng.uniform(6, 14, n), rng.uniform(3, 5, n),
                                rng.uniform(1.5, 2, n), rng.uniform(-3, 3, n)])

    a, b = boxes(), boxes()
    first, med = _median_time(lambda: bev_iou(a, b), args.runs)
    overlap = float((bev_iou(a, b) > 0).mean())
    print(f"bev_iou {n}x{n}: {n * n / med / 1e6:.2f} M pairs/s (median {med * 1e3:.1f} ms; first call "
          f"{first:.2f} s; {overlap:.0%} of pairs overlap)")
    try:
        from shapely.geometry import Polygon

        ca, cb = camera_bev_corners(a[:200]), camera_bev_corners(b[:200])
        t0 = time.perf_counter()
        for i in range(200):
            pa = Polygon(ca[i])
            for j in range(50):
                pa.intersection(Polygon(cb[j])).area
        rate = 200 * 50 / (time.perf_counter() - t0)
        print(f"shapely intersection: {rate / 1e6:.3f} M pairs/s  (ours / shapely: {n * n / med / rate:.0f}x)")
    except ImportError:
        print("shapely not installed: no comparison")
    for definition in ("paper", "released"):
        first, med = _median_time(lambda: closer_surface_gap(a, b, definition), args.runs)
        print(f"closer_surface_gap[{definition}] {n}x{n}: {n * n / med / 1e6:.2f} M pairs/s "
              f"(first call {first:.2f} s)")

    gts, dets = random_set(args.frames, seed=1)
    frames = FrameSet.from_objects([str(i) for i in range(args.frames)], gts, dets)
    n_gt, n_det = len(frames.gt), len(frames.det)
    first, med = _median_time(lambda: compute_pair_tables(frames.det.start, frames.det.boxes, frames.gt.start,
                                                          frames.gt.boxes), args.runs)
    n_pairs = int(compute_pair_tables(frames.det.start, frames.det.boxes, frames.gt.start,
                                      frames.gt.boxes).pair_start[-1])
    print(f"\n{args.frames} frames, {n_gt / args.frames:.1f} GT rows and {n_det / args.frames:.1f} detections "
          f"per frame, {n_pairs} pairs")
    print(f"pair tables (all metrics, no G cap): median {med:.3f} s (first {first:.2f} s)")
    for definition in ("paper", "released"):
        cfg = EvalConfig(cs_definition=definition)
        first, med = _median_time(lambda: evaluate_frameset(frames, cfg), args.runs)
        print(f"full protocol [{definition}] (4 metrics x R11/R40 x 3 difficulties x 3 classes): "
              f"median {med:.3f} s (first {first:.2f} s)")
    cfg = EvalConfig(protocol="overall")
    first, med = _median_time(lambda: evaluate_frameset(frames, cfg), args.runs)
    print(f"overall protocol (4 bands): median {med:.3f} s")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS of this process: {peak:.0f} MiB")


if __name__ == "__main__":
    main()
