"""Detector speed on the CPU (or a GPU): median ms per frame of predict, and of a training step.

Two modes:

- ``--ckpt CKPT [--ckpt CKPT2 ...] --data DIR``: trained checkpoints (e.g. the shipped ones) on
  the frames of a KITTI-layout dataset, timing the whole per-frame path of ``cornerpoint3d test``:
  reading the frame, the target's data integration, voxelization, the network, decoding and NMS.
  A two-stage checkpoint is also timed without its RoI stage (its first stage alone, on the
  same frames), with the ratio.
- otherwise: a model built from a CPU-scale config defined here (``cpu_scale_config``; SECOND,
  CenterPoint or CornerPoint3D, ``--edgehead`` adds the RoI stage) on a synthetic KITTI-like
  frame (~120k points from a 64-beam spinning LiDAR: ground, a few cars, clutter), or on a
  real ``.bin`` frame (``--frame``); ``--train`` also times a step.

Prints medians over ``--repeats`` runs after ``--warmup`` runs.

    .venv/bin/python benchmarks/infer_speed.py --ckpt checkpoints/cornerpoint3d_sim-waymo.pt --data data/sim/kitti --threads 2
    .venv/bin/python benchmarks/infer_speed.py --threads 1 --variant cornerpoint3d --train
    .venv/bin/python benchmarks/infer_speed.py --threads 1 --variant second --edgehead
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from typing import Callable, Tuple

import numpy as np
import torch

from cornerpoint3d.data.voxelize import batch_coords, voxelize
from cornerpoint3d.models.batch import VoxelBatch
from cornerpoint3d.models.config import (AnchorClassConfig, AnchorHeadConfig, BackboneConfig, BEVBackboneConfig,
                                         DetectorConfig, EdgeHeadConfig, GridConfig, HeatmapHeadConfig, MSGMConfig,
                                         PostProcessConfig)
from cornerpoint3d.models.build import build_detector

MOUNT_HEIGHT = 1.73  # KITTI's Velodyne above the ground


def cpu_scale_config(variant: str, voxel: float = 0.2, edgehead: bool = False) -> Tuple[DetectorConfig, GridConfig]:
    """Front 51.2 m x +-25.6 m, z [-3, 1], ``voxel`` cubes, half the paper's channels, stride 8;
    SECOND's anchor head or a heatmap head; with ``edgehead``, EdgeHead at half its width."""
    grid = GridConfig(point_range=(0.0, -25.6, -3.0, 51.2, 25.6, 1.0), voxel_size=(voxel, voxel, voxel))
    if variant == "second":
        head = AnchorHeadConfig(type="anchor", anchors=[AnchorClassConfig("Car", (3.9, 1.6, 1.56), -1.78)])
    else:
        head = HeatmapHeadConfig(type="corner_heatmap" if variant == "cornerpoint3d" else "centre_heatmap",
                                 head_channels=64, postprocess=PostProcessConfig(iou_threshold=0.1))
    cfg = DetectorConfig(
        name=variant,  # type: ignore[arg-type]
        backbone_3d=BackboneConfig(channels=(8, 16, 32, 64), blocks_per_stage=(1, 1, 1, 1), out_channels=64,
                                   stage4_padding_z=1 if grid.grid_size[2] < 32 else 0,
                                   residual=variant != "second"),
        bev_backbone=BEVBackboneConfig(layer_nums=[3, 3], layer_strides=[1, 2], num_filters=[64, 128],
                                       upsample_strides=[1, 2], num_upsample_filters=[64, 64]),
        msgm=MSGMConfig() if variant == "cornerpoint3d" else None,
        head=head,
        roi_head=EdgeHeadConfig(type="edgehead", pool_channels=16, fc_channels=128) if edgehead else None,
    )
    return cfg, grid


def synthetic_kitti_frame(rng: np.random.Generator, n_points: int = 120_000) -> Tuple[np.ndarray, np.ndarray]:
    """``(P, 4)`` float32 points (x, y, z, intensity) of a KITTI-like sweep and ``(M, 7)`` car boxes.

    64 beams between -24.9 and +2 degrees, uniform azimuth. Each ray stops at the first of: a
    car (its box, found by sampling along the ray), the ground at z = -1.73 m, a clutter wall
    at a random range of 10-80 m.
    """
    n_cars = 12
    boxes = np.column_stack([rng.uniform(5, 60, n_cars) * rng.choice([-1, 1], n_cars), rng.uniform(-25, 25, n_cars),
                             np.full(n_cars, -MOUNT_HEIGHT + 0.78), rng.uniform(3.6, 4.6, n_cars),
                             rng.uniform(1.6, 1.9, n_cars), np.full(n_cars, 1.56),
                             rng.uniform(-math.pi, math.pi, n_cars)])
    elev = np.deg2rad(rng.choice(np.linspace(-24.9, 2.0, 64), n_points))
    azim = rng.uniform(-math.pi, math.pi, n_points)
    d = np.column_stack([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    r = rng.uniform(10, 80, n_points)
    down = d[:, 2] < 0
    r[down] = np.minimum(r[down], MOUNT_HEIGHT / -d[down, 2])
    for b in boxes:  # first hit on each car, by stepping along the rays that pass near it
        near = np.abs(np.arctan2(b[1], b[0]) - azim) < 0.2
        steps = np.linspace(1.0, 80.0, 400)
        pts = d[near, None, :] * steps[None, :, None]
        loc = pts[..., :2] - b[:2]
        c, s = math.cos(b[6]), math.sin(b[6])
        inside = ((np.abs(loc[..., 0] * c + loc[..., 1] * s) <= b[3] / 2)
                  & (np.abs(-loc[..., 0] * s + loc[..., 1] * c) <= b[4] / 2)
                  & (np.abs(pts[..., 2] - b[2]) <= b[5] / 2))
        hit = inside.any(axis=1)
        first = steps[inside.argmax(axis=1)]
        idx = np.flatnonzero(near)[hit]
        r[idx] = np.minimum(r[idx], first[hit])
    pts = d * r[:, None] + rng.normal(0, 0.02, (n_points, 3))
    return np.column_stack([pts, rng.uniform(0, 1, n_points)]).astype(np.float32), boxes.astype(np.float32)


def make_batch(points: np.ndarray, boxes: np.ndarray, grid: GridConfig, batch_size: int) -> VoxelBatch:
    vox = voxelize(points, grid.voxel_size, grid.point_range, 5, 40_000)
    v, n, c = batch_coords([vox] * batch_size)
    in_range = ((boxes[:, 0] > grid.point_range[0]) & (boxes[:, 0] < grid.point_range[3])
                & (np.abs(boxes[:, 1]) < grid.point_range[4]))
    gt = torch.from_numpy(boxes[in_range])
    return VoxelBatch(torch.from_numpy(v), torch.from_numpy(n), torch.from_numpy(c), batch_size,
                      [gt] * batch_size, [torch.zeros(len(gt), dtype=torch.int64)] * batch_size)


def median_ms(fn: Callable[[], object], warmup: int, repeats: int, sync: Callable[[], None]
              ) -> Tuple[float, float]:
    """Median wall-clock and median process CPU time of ``fn``, in ms.

    On a shared machine the CPU time of a 1-thread run is the steadier figure (the wall clock
    also counts the time other processes held the core).
    """
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        sync()
        t, c = time.perf_counter(), time.process_time()
        fn()
        sync()
        wall.append((time.perf_counter() - t) * 1000)
        cpu.append((time.process_time() - c) * 1000)
    return statistics.median(wall), statistics.median(cpu)


def time_checkpoint(ckpt: str, data: str, split: str, device: torch.device, warmup: int, repeats: int) -> None:
    """Median ms/frame of the full test path of a trained checkpoint on ``data``'s frames (and of
    its first stage alone, for a two-stage checkpoint)."""
    from cornerpoint3d.engine.collate import collate_voxel_samples
    from cornerpoint3d.engine.data_setup import evaluation_samples
    from cornerpoint3d.engine.inference import load_trained_model

    model, cfg = load_trained_model(ckpt, device)
    first = getattr(model, "first_stage", None)
    samples, integration = evaluation_samples(cfg.data, cfg.grid, data, split, None, limit=warmup + repeats)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    wall, cpu, first_wall, voxels, points = [], [], [], [], []
    for i in range(len(samples)):
        sync()
        t, c = time.perf_counter(), time.process_time()
        item = samples[i]  # read + integration + voxelize
        batch = collate_voxel_samples([item]).batch.to(device)
        model.predict(batch)
        sync()
        elapsed, elapsed_cpu = (time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000
        if first is not None:  # the same frame through the first stage alone (reading it again)
            t = time.perf_counter()
            first.predict(collate_voxel_samples([samples[i]]).batch.to(device))
            sync()
            first_elapsed = (time.perf_counter() - t) * 1000
        if i >= warmup:
            wall.append(elapsed)
            cpu.append(elapsed_cpu)
            voxels.append(len(item.voxels))
            points.append(len(item.sample.points))
            if first is not None:
                first_wall.append(first_elapsed)
    print(f"{ckpt}: {cfg.model.name} on {data} ({split}), device={device} threads={torch.get_num_threads()} "
          f"z_shift={integration.z_shift} grid={cfg.grid.grid_size}")
    print(f"  points/frame (after integration) {statistics.median(points):.0f}, voxels {statistics.median(voxels):.0f}")
    print(f"  full path: {statistics.median(wall):.1f} ms/frame wall, {statistics.median(cpu):.1f} ms CPU "
          f"(medians of {len(wall)} frames)")
    if first is not None:
        ratio = statistics.median(w / f for w, f in zip(wall, first_wall))
        print(f"  first stage alone: {statistics.median(first_wall):.1f} ms/frame wall; two-stage / first stage "
              f"{ratio:.2f}x (median of per-frame ratios)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", action="append", help="time this trained checkpoint on --data's frames (full test "
                                                   "path); repeatable")
    p.add_argument("--data", help="KITTI-layout dataset for --ckpt (e.g. data/sim/kitti)")
    p.add_argument("--split", default="val", help="split of --data (default val)")
    p.add_argument("--variant", choices=["second", "centerpoint", "cornerpoint3d"], default="cornerpoint3d",
                   help="model of the synthetic timing (default cornerpoint3d)")
    p.add_argument("--edgehead", action="store_true", help="(synthetic timing) add the EdgeHead RoI stage")
    p.add_argument("--voxel", type=float, default=0.2,
                   help="BEV voxel edge in metres of the synthetic timing (default 0.2; the configs/cpu "
                        "recipes use 0.24 x 0.24 x 0.3 m, paper scale 0.1 x 0.1 x 0.15 m)")
    p.add_argument("--frame", help="a KITTI-layout .bin frame instead of the synthetic one")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu",
                   help="cpu or cuda (default cuda when available)")
    p.add_argument("--batch-size", type=int, default=1, help="frames per training step")
    p.add_argument("--train", action="store_true", help="also time a forward+backward+step")
    p.add_argument("--warmup", type=int, default=2, help="untimed runs first (default 2)")
    p.add_argument("--repeats", type=int, default=5, help="timed runs (frames with --ckpt; default 5)")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.ckpt:
        if not args.data:
            p.error("--ckpt needs --data")
        for ckpt in args.ckpt:
            time_checkpoint(ckpt, args.data, args.split, torch.device(args.device), args.warmup, args.repeats)
        return 0
    rng = np.random.default_rng(0)
    points, boxes = synthetic_kitti_frame(rng)
    if args.frame:
        points = np.fromfile(args.frame, dtype=np.float32).reshape(-1, 4)
    cfg, grid = cpu_scale_config(args.variant, args.voxel, args.edgehead)
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    model = build_detector(cfg, ["Car"], grid).to(device)
    n_params = sum(p.numel() for p in model.parameters())
    batch1 = make_batch(points, boxes, grid, 1).to(device)
    print(f"variant={args.variant} device={device} threads={args.threads} grid={grid.grid_size} "
          f"points={len(points)} voxels={len(batch1.coords)} params={n_params / 1e6:.2f}M")
    model.eval()
    ms, cpu = median_ms(lambda: model.predict(batch1), args.warmup, args.repeats, sync)
    print(f"predict: {ms:.1f} ms/frame wall, {cpu:.1f} ms CPU (medians of {args.repeats})")
    if args.edgehead:
        first_ms, _ = median_ms(lambda: model.first_stage.predict(batch1), args.warmup, args.repeats, sync)
        print(f"first stage alone: {first_ms:.1f} ms/frame wall; two-stage / first stage {ms / first_ms:.2f}x")
    if args.train:
        batch = make_batch(points, boxes, grid, args.batch_size).to(device)
        opt = torch.optim.AdamW([q for q in model.parameters() if q.requires_grad], lr=1e-3)
        model.train()

        def step():
            loss = model(batch)["loss"]
            opt.zero_grad()
            loss.backward()
            opt.step()

        ms, cpu = median_ms(step, args.warmup, args.repeats, sync)
        print(f"train step (batch {args.batch_size}): {ms:.1f} ms/iter wall, {cpu:.1f} ms CPU, "
              f"{ms / args.batch_size:.1f} ms/frame wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
