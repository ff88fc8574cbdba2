"""Rotated BEV NMS speed: the dense N x N matrix NMS against the fast one (prints medians; not a test).

    .venv/bin/python benchmarks/nms_speed.py [--repeats 5] [--sizes 1024 4096 16384]

Boxes as a first stage gives them: car-sized, in clusters of near-duplicates around
``N / 16`` objects over the paper-scale range (+-75.2 m), any heading, random scores;
every box enters (pre_max = N) and up to 500 leave, at the paper recipes' IoU threshold
0.7 and the CPU recipes' 0.1. Both NMS keep the same indices (checked here too, and in
tests/test_models_ops.py). The dense NMS is skipped above ``--dense-max`` boxes (its
matrix grows as N^2: 16k boxes is ~30 s and 2 GB).
"""

from __future__ import annotations

import argparse

import torch

from cornerpoint3d.models.ops.nms import rotated_nms, rotated_nms_dense
from voxelize_speed import median_ms


def first_stage_boxes(n: int, seed: int = 0):
    """``(n, 7)`` float32 boxes and ``(n,)`` scores, clustered like a first stage's top-k."""
    g = torch.Generator().manual_seed(seed)
    objects = max(n // 16, 1)
    centres = torch.zeros(objects, 7)
    centres[:, :2] = (torch.rand(objects, 2, generator=g) - 0.5) * 150.4
    centres[:, 3:6] = torch.tensor([4.2, 1.9, 1.6]) * (0.8 + 0.4 * torch.rand(objects, 1, generator=g))
    centres[:, 6] = (torch.rand(objects, generator=g) - 0.5) * 6.2832
    boxes = centres[torch.randint(0, objects, (n,), generator=g)]
    boxes = boxes + torch.randn(n, 7, generator=g) * torch.tensor([0.5, 0.5, 0.1, 0.2, 0.1, 0.1, 0.2])
    boxes[:, 3:6] = boxes[:, 3:6].abs() + 0.1
    return boxes, torch.rand(n, generator=g)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096, 16384])
    ap.add_argument("--dense-max", type=int, default=4096, help="largest N the dense NMS is timed at")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{'boxes':>6} {'IoU thr':>7} {'dense ms':>9} {'fast ms':>8} {'speed-up':>8} {'kept':>5}  same")
    for n in args.sizes:
        boxes, scores = first_stage_boxes(n)
        for threshold in (0.7, 0.1):
            fast = lambda: rotated_nms(boxes, scores, threshold, n, 500)  # noqa: E731
            fast_ms = median_ms(fast, args.repeats)
            kept = fast()
            if n > args.dense_max:
                print(f"{n:>6} {threshold:>7} {'-':>9} {fast_ms:>8.1f} {'-':>8} {kept.numel():>5}")
                continue
            dense = lambda: rotated_nms_dense(boxes, scores, threshold, n, 500)  # noqa: E731
            dense_ms = median_ms(dense, args.repeats)
            same = torch.equal(kept, dense())
            print(f"{n:>6} {threshold:>7} {dense_ms:>9.1f} {fast_ms:>8.1f} {dense_ms / fast_ms:>7.0f}x "
                  f"{kept.numel():>5}  {same}")


if __name__ == "__main__":
    main()
