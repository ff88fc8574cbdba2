"""The sparse backbone on CPU: spconv's offset loop against the fused kernels, side by side.

For a recipe's sparse backbone (``configs/cpu/*.yaml``) on real training batches of the
simulated data given by ``--data``, prints the median milliseconds of the backbone's
forward and of forward + backward, with ``CORNERPOINT3D_SPARSE_CONV`` set to spconv's
loop and to this project's fused kernels (``models/ops/fused_sparse_conv.py``), the
ratio, and the largest difference of the outputs and of the weight gradients between
the two. One process, ``--threads`` threads (1 by default, as each training rank runs).

    .venv/bin/python benchmarks/sparse_conv_speed.py --data data/speed/waymo
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Dict, List, Optional, Sequence

import torch

from cornerpoint3d.engine.collate import collate_voxel_samples
from cornerpoint3d.engine.config import load_experiment
from cornerpoint3d.engine.data_setup import training_samples
from cornerpoint3d.engine.trainer import seed_everything
from cornerpoint3d.models.build import build_detector
from cornerpoint3d.models.spconv_compat import SPARSE_CONV_BACKENDS, sparse_conv_backend

RECIPES = ("configs/cpu/centerpoint_sim-waymo.yaml",)


def _backbone_pass(model, batch, backward: bool):
    features = model.vfe(batch.voxels, batch.num_points)
    features = features.detach()  # the timing covers the sparse backbone only
    out = model.backbone_3d(features, batch.coords, batch.batch_size)
    if backward:
        model.zero_grad(set_to_none=True)
        # a fixed projection of every stage, so each stage's backward runs
        loss = sum((s.features * torch.linspace(-1, 1, s.features.shape[1])).sum() for s in out.stages)
        loss = loss + out.out.features.square().sum()
        loss.backward()
    return out


def _rows_by_coordinate(x) -> torch.Tensor:
    """The sparse tensor's feature rows sorted by voxel coordinate (the backends may number rows differently)."""
    c = x.indices.long()
    key = ((c[:, 0] * 4096 + c[:, 1]) * 4096 + c[:, 2]) * 4096 + c[:, 3]
    return x.features.detach()[torch.argsort(key)]


def measure(recipe: str, data: str, batches: int, repeats: int) -> Dict[str, Dict[str, float]]:
    cfg = load_experiment(recipe)
    cfg.data.root = data
    seed_everything(cfg.train.seed)
    model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
    model.train()
    samples = training_samples(cfg.data, cfg.grid, cfg.train.seed)
    size = cfg.train.batch_size_per_gpu
    batch_list = [collate_voxel_samples([samples[(0, i * size + j)] for j in range(size)]).batch
                  for i in range(batches)]
    times: Dict[str, Dict[str, List[float]]] = {b: {"forward": [], "forward + backward": []}
                                                for b in SPARSE_CONV_BACKENDS}
    results: Dict[str, list] = {}
    for _ in range(repeats):
        for backend in SPARSE_CONV_BACKENDS:
            with sparse_conv_backend(backend):
                for batch in batch_list:
                    t0 = time.perf_counter()
                    with torch.no_grad():
                        _backbone_pass(model, batch, backward=False)
                    times[backend]["forward"].append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    out = _backbone_pass(model, batch, backward=True)
                    times[backend]["forward + backward"].append(time.perf_counter() - t0)
                results[backend] = [_rows_by_coordinate(out.out), [p.grad.clone() for p in model.backbone_3d.parameters()
                                                                    if p.grad is not None]]
    a, b = results["fused"], results["spconv"]
    med = {k: {m: statistics.median(v) * 1000 for m, v in d.items()} for k, d in times.items()}
    med["difference"] = {
        "output max abs": float((a[0] - b[0]).abs().max()),
        "output scale": float(b[0].abs().max()),
        "weight grad max rel": max(float((ga - gb).abs().max() / gb.abs().max().clamp_min(1e-12))
                                   for ga, gb in zip(a[1], b[1])),
    }
    return med


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, help="simulated KITTI-format data (e.g. data/speed/waymo)")
    p.add_argument("--recipes", nargs="+", default=list(RECIPES))
    p.add_argument("--batches", type=int, default=4, help="distinct training batches")
    p.add_argument("--repeats", type=int, default=3, help="passes over the batches per backend")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    for recipe in a.recipes:
        med = measure(recipe, a.data, a.batches, a.repeats)
        print(f"{recipe}: sparse backbone, {a.threads} thread(s), median ms over {a.batches} batches x {a.repeats}")
        for m in ("forward", "forward + backward"):
            s, g = med["spconv"][m], med["fused"][m]
            print(f"  {m:<20} spconv {s:8.1f}   fused {g:8.1f}   speed-up {s / g:5.2f}x")
        d = med["difference"]
        print(f"  output max |diff| {d['output max abs']:.2e} (values up to {d['output scale']:.2e}); "
              f"weight gradients max relative diff {d['weight grad max rel']:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
