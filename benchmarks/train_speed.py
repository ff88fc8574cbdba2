"""Training speed of the CPU recipes: median seconds per iteration, and where one iteration goes.

Two measurements per recipe (``configs/cpu/*.yaml`` by default), both on the simulated
data given by ``--data`` (e.g. ``data/speed/waymo`` from
``cornerpoint3d sim generate --domain waymo --frames 120 --seed 0 --out data/speed/waymo``):

- **end to end**: the plain ``cornerpoint3d train CONFIG --out RUN --data DATA`` command,
  run for ``--warmup + --window`` iterations in a child process; the figure is the median
  of the per-iteration wall times the run logs after the warm-up (``train_log.csv``).
  With ``--baseline REV`` the same command of git revision REV (checked out in a temporary
  worktree, run with ``PYTHONPATH`` at its ``src``) is timed right after, on the same
  data, and the ratio printed, so a speed-up is measured in one run. ``--baseline-args``
  adds arguments to the baseline command (e.g. ``--threads 1``, as the shipped runs were
  trained).
- **breakdown** (``--breakdown``): one process, one thread, the recipe's batch: the median
  time of each stage of an iteration (reading + augmentation, voxelization, collate, VFE,
  sparse backbone, BEV backbone (height compression, 2D backbone, MSGM), head, targets and
  loss, backward (split at the sparse backbone's output), optimiser step).

    .venv/bin/python benchmarks/train_speed.py --data data/speed/waymo --breakdown
    .venv/bin/python benchmarks/train_speed.py --data data/speed/waymo --baseline ef7a3a9 --baseline-args=--threads=1
    .venv/bin/python benchmarks/train_speed.py --data data/speed/waymo --recipes configs/cpu/second_sim-waymo.yaml \
        --baseline HEAD --baseline-env CORNERPOINT3D_SPARSE_CONV=spconv
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence

import yaml

from baseline_tree import worktree

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ("configs/cpu/centerpoint_sim-waymo.yaml", "configs/cpu/cornerpoint3d_sim-waymo.yaml")


# ----------------------------------------------------------------------------- end to end


#: Resolves a recipe with the config loader of the package on PYTHONPATH (bases, defaults).
_RESOLVE = ("import sys, yaml; from cornerpoint3d.engine.config import load_experiment; "
            "from cornerpoint3d.config_schema import to_dict; "
            "print(yaml.safe_dump(to_dict(load_experiment(sys.argv[1]))))")


def timing_config(src: Path, recipe: Path, data: str, dst: Path) -> Path:
    """``recipe`` resolved by the package in ``src``, logging every iteration, no checkpoint before the end."""
    text = subprocess.run([sys.executable, "-c", _RESOLVE, str(recipe)], env=dict(os.environ, PYTHONPATH=str(src)),
                          check=True, stdout=subprocess.PIPE, text=True).stdout
    cfg = yaml.safe_load(text)
    cfg["data"]["root"] = str(Path(data).resolve())
    cfg["train"].update(log_every=1, checkpoint_every=10**6, tensorboard=False)
    init = cfg["train"].get("init_from")
    if init and not Path(init).is_absolute():  # a stage-two recipe's first stage, relative to its checkout
        cfg["train"]["init_from"] = str(recipe.parents[2] / init)
    dst.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")
    return dst


def logged_seconds(run_dir: Path) -> List[float]:
    """``seconds_per_iteration`` of every logged iteration of a run, in order."""
    with open(run_dir / "train_log.csv", encoding="utf-8", newline="") as f:
        return [float(row["seconds_per_iteration"]) for row in csv.DictReader(f)]


def time_train_command(src: Path, config: Path, iterations: int, warmup: int, extra: Sequence[str],
                       env_extra: Optional[Dict[str, str]] = None) -> List[float]:
    """Seconds of each iteration after ``warmup`` of ``cornerpoint3d train`` from the package in ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src), **(env_extra or {}))
    with tempfile.TemporaryDirectory(prefix="train_speed_") as tmp:
        run_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "cornerpoint3d", "train", str(config), "--out", str(run_dir),
               "--iterations", str(iterations), *extra]
        proc = subprocess.run(cmd, env=env, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
        return logged_seconds(run_dir)[warmup:]


# ----------------------------------------------------------------------------- breakdown


class StageTimer:
    """Accumulates wall time per named stage within one iteration."""

    def __init__(self) -> None:
        self.current: Dict[str, float] = defaultdict(float)
        self.history: Dict[str, List[float]] = defaultdict(list)
        self._open: Dict[str, float] = {}

    def start(self, name: str) -> None:
        self._open[name] = time.perf_counter()

    def stop(self, name: str) -> None:
        self.current[name] += time.perf_counter() - self._open.pop(name)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        self.start(name)
        try:
            yield
        finally:
            self.stop(name)

    def end_iteration(self) -> None:
        for k, v in self.current.items():
            self.history[k].append(v)
        self.current = defaultdict(float)


def _time_module(timer: StageTimer, module, name: str) -> None:
    """Time every forward call of ``module`` as stage ``name``."""
    module.register_forward_pre_hook(lambda *_: timer.start(name))
    module.register_forward_hook(lambda *_: timer.stop(name))


def breakdown(recipe: Path, data: str, iterations: int, warmup: int) -> Dict[str, float]:
    """Median ms per stage of a single-process, single-thread training iteration of ``recipe``."""
    import torch

    from cornerpoint3d.engine.collate import collate_voxel_samples
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.engine.data_order import DataOrder
    from cornerpoint3d.engine.data_setup import training_samples
    from cornerpoint3d.engine.optim import OneCycleSettings, build_adam_onecycle, clip_gradients
    from cornerpoint3d.engine.trainer import seed_everything
    from cornerpoint3d.models.build import build_detector

    torch.set_num_threads(1)
    cfg = load_experiment(str(recipe))
    cfg.data.root = data
    seed_everything(cfg.train.seed)
    model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
    samples = training_samples(cfg.data, cfg.grid, cfg.train.seed)
    order = DataOrder(len(samples), cfg.train.batch_size_per_gpu, cfg.train.seed)
    optimizer, schedule = build_adam_onecycle(model.parameters(), OneCycleSettings(total_steps=10**4, lr_max=3e-3),
                                              0.01)
    timer = StageTimer()
    _remember_sparse_output(model)
    _time_module(timer, model.vfe, "vfe")
    _time_module(timer, model.backbone_3d, "sparse backbone fwd")
    _time_module(timer, model.height_compression, "bev backbone fwd")
    _time_module(timer, model.bev_backbone, "bev backbone fwd")
    for name in model.neck_names:  # the MSGM, the sensor-direction channels
        _time_module(timer, getattr(model, name), "bev backbone fwd")
    _time_module(timer, model.dense_head, "head fwd")
    voxelizer = samples.voxelizer

    def timed_voxelizer(points):
        with timer.stage("voxelization"):
            return voxelizer(points)

    samples.voxelizer = timed_voxelizer
    keys = [k for epoch in range(10) for k in order.batch_keys(epoch)][:iterations + warmup]
    model.train()
    for keys_i in keys:
        with timer.stage("data (read + augment + voxelize)"):
            items = [samples[k] for k in keys_i]
        with timer.stage("collate"):
            batch = collate_voxel_samples(items).batch
        with timer.stage("forward total"):
            losses = model(batch)
        grads: Dict[str, float] = {}
        with timer.stage("backward total"):
            optimizer.zero_grad(set_to_none=True)
            # the sparse output's gradient arrives when the dense part's backward is done
            out_features = model.backbone_3d._last_out.features if hasattr(model.backbone_3d, "_last_out") else None
            if out_features is not None and out_features.requires_grad:
                out_features.register_hook(lambda g: grads.setdefault("t", time.perf_counter()) and None)
            t0 = time.perf_counter()
            losses["loss"].backward()
            t1 = time.perf_counter()
        if "t" in grads:
            timer.current["backward head + bev"] += grads["t"] - t0
            timer.current["backward sparse"] += t1 - grads["t"]
        with timer.stage("optimiser step"):
            clip_gradients([p for p in model.parameters() if p.requires_grad], 10.0)
            optimizer.step()
        timer.end_iteration()
    med = {k: statistics.median(v[warmup:]) * 1000 for k, v in timer.history.items()}
    fwd_parts = ("vfe", "sparse backbone fwd", "bev backbone fwd", "head fwd")
    med["targets + loss"] = med["forward total"] - sum(med.get(k, 0.0) for k in fwd_parts)
    med["read + augment"] = med["data (read + augment + voxelize)"] - med["voxelization"]
    return med


def _remember_sparse_output(model) -> None:
    """Keep the sparse backbone's output on the module so the backward can be split there."""
    def hook(module, _inputs, output):
        module._last_out = output.out

    model.backbone_3d.register_forward_hook(hook)


def print_breakdown(recipe: Path, med: Dict[str, float]) -> None:
    order = ["read + augment", "voxelization", "collate", "vfe", "sparse backbone fwd", "bev backbone fwd",
             "head fwd", "targets + loss", "backward head + bev", "backward sparse", "optimiser step"]
    total = sum(med.get(k, 0.0) for k in order)
    print(f"{recipe.name}: one iteration, 1 process x 1 thread, medians (ms)")
    for k in order:
        if k in med:
            print(f"  {k:24s} {med[k]:8.1f}  {100 * med[k] / total:5.1f} %")
    print(f"  {'sum':24s} {total:8.1f}")


def print_side_by_side(recipe: Path, a: argparse.Namespace) -> None:
    """Median s/iteration of this checkout's train command (and of ``--baseline``'s, alternating
    ``--rounds`` times, after ``--warmup-runs`` uncounted runs of each, so that both see the same
    machine load), and their ratio. Each side
    trains its own version of the recipe (``configs/...`` of its tree)."""
    total = a.warmup + a.window
    new: List[float] = []
    old: List[float] = []
    rel = recipe.relative_to(ROOT)
    with worktree(a.baseline, "train_speed_base_") as tree, \
            tempfile.TemporaryDirectory(prefix="train_speed_cfg_") as tmp:
        config = timing_config(Path(a.src), recipe, a.data, Path(tmp) / f"new_{recipe.name}")
        if tree is not None:
            old_config = timing_config(tree / "src", tree / rel, a.data, Path(tmp) / f"old_{recipe.name}")
        for round_index in range(a.warmup_runs + a.rounds):
            # the first runs of each side only warm the machine up (page cache, compiled kernels)
            keep = round_index >= a.warmup_runs
            times = time_train_command(Path(a.src), config, total, a.warmup, a.args.split())
            new += times if keep else []
            if tree is not None:
                times = time_train_command(tree / "src", old_config, total, a.warmup, a.baseline_args.split(),
                                           dict(v.split("=", 1) for v in a.baseline_env))
                old += times if keep else []
    line = f"{recipe.name}: {statistics.median(new):.3f} s/it ({a.args or 'defaults'})"
    if old:
        ratio = statistics.median(old) / statistics.median(new)
        how = " ".join([a.baseline_args] + a.baseline_env).strip() or "defaults"
        line += (f"; {a.baseline}: {statistics.median(old):.3f} s/it ({how}); "
                 f"speed-up {ratio:.2f}x (medians of {len(new)} and {len(old)} iterations, {a.rounds} rounds)")
    print(line, flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, help="simulated training set (KITTI layout with domain.json)")
    p.add_argument("--recipes", nargs="+", default=list(RECIPES))
    p.add_argument("--warmup", type=int, default=5, help="iterations not counted")
    p.add_argument("--window", type=int, default=20, help="iterations counted (median)")
    p.add_argument("--breakdown", action="store_true", help="print the per-stage breakdown instead")
    p.add_argument("--src", default=str(ROOT / "src"), help="package source to time (default: this checkout)")
    p.add_argument("--args", default="", help="extra arguments for the timed train command")
    p.add_argument("--baseline", default=None, metavar="REV", help="also time git revision REV, side by side")
    p.add_argument("--baseline-args", default="", help="extra arguments for the baseline train command")
    p.add_argument("--baseline-env", action="append", default=[], metavar="KEY=VALUE",
                   help="environment for the baseline train command (e.g. CORNERPOINT3D_SPARSE_CONV=spconv "
                        "with --baseline HEAD: this code with spconv's loop)")
    p.add_argument("--rounds", type=int, default=3, help="alternating runs of each side (default 3)")
    p.add_argument("--warmup-runs", type=int, default=1,
                   help="runs of each side before the rounds, not counted (default 1)")
    a = p.parse_args(argv)
    for recipe in map(Path, a.recipes):
        recipe = recipe if recipe.is_absolute() else ROOT / recipe
        if a.breakdown:
            sys.path.insert(0, a.src)
            print_breakdown(recipe, breakdown(recipe, a.data, a.window, a.warmup))
            continue
        print_side_by_side(recipe, a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
