"""``cornerpoint3d train CONFIG --out RUN_DIR``: train a detector, resumable.

Running the same command again continues from the run's last checkpoint
(``--resume auto``, the default) and ends with the same weights as a run that
was never stopped (CPU, same number of processes).

On a CPU with several cores the command starts one single-thread training process
per core (up to the batch size; ``--processes``), which split the recipe's batch
between them (:mod:`cornerpoint3d.engine.local_launch`); a resumed run keeps the
process count it was started with. Multi-GPU / multi-node: start it with ``torchrun``::

    torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/cornerpoint3d_waymo.yaml --out runs/w

Writes ``RUN_DIR/config.yaml`` (the effective config), ``RUN_DIR/checkpoints/``,
``RUN_DIR/train_log.csv`` and ``RUN_DIR/tensorboard/``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Optional

import yaml

from cornerpoint3d.cli_types import add_set_argument, positive_int
from cornerpoint3d.errors import InputError


def processes_arg(text: str) -> str:
    """``auto`` or a positive integer (argparse type of ``--processes``)."""
    if text != "auto":
        positive_int(text)
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="experiment YAML (see configs/)")
    parser.add_argument("--out", required=True, help="run folder (checkpoints, logs); re-use it to resume")
    parser.add_argument("--resume", choices=["auto", "never"], default="auto",
                        help="auto: continue the run in --out if there is one (default); "
                             "never: refuse a folder that already holds checkpoints")
    parser.add_argument("--iterations", type=positive_int, default=None,
                        help="train this many iterations instead of the config's epochs")
    parser.add_argument("--data", default=None, help="source dataset root (overrides data.root)")
    parser.add_argument("--init", default=None, metavar="CKPT",
                        help="start from this checkpoint's weights (overrides train.init_from); a two-stage "
                             "config (model.roi_head) needs its trained first stage here")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto",
                        help="where training runs (default auto: cuda when available)")
    parser.add_argument("--processes", type=processes_arg, default="auto",
                        help="training processes on a CPU, sharing the recipe's batch (default auto: one "
                             "per usable core, as many as divide the batch evenly; a resumed run keeps "
                             "its count); ignored on GPUs and under torchrun")
    parser.add_argument("--threads", type=positive_int, default=None,
                        help="torch CPU threads per process (default: 1 with several processes, "
                             "else torch's choice)")
    parser.add_argument("--export", default=None, metavar="PATH",
                        help="when training is complete, also write a release checkpoint (weights + "
                             "config, no optimiser state) to PATH, e.g. checkpoints/NAME.pt")
    add_set_argument(parser, "the config (the overridden config is the run's: a resumed run needs the same --set)")


def _as_stored(plain: dict, out: Path) -> dict:
    """The config as the run in ``out`` stored it, when that is the same experiment.

    A run whose checkpoint was written before a config field was added (or renamed: the
    dict is migrated, ``engine.config_migration``) stores a dict in the older schema; read
    back through today's (defaults filled in) it may equal ``plain``, and then the stored
    dict is used so that the resume check passes.
    Any real difference is left for the trainer to refuse.
    """
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
    from cornerpoint3d.engine.config import stored_experiment
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    latest = CheckpointDirectory(out / CHECKPOINT_DIR).latest()
    if latest is None:
        return plain
    stored = load_checkpoint(latest)["config"]
    try:
        normalized = to_dict(stored_experiment(stored))
    except InputError:
        return plain
    return stored if normalized == plain else plain


def _stored_process_count(out: Path, batch_size: int) -> Optional[int]:
    """How many processes the run in ``out`` shares its batch between (``None``: no run yet)."""
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    latest = CheckpointDirectory(out / CHECKPOINT_DIR).latest()
    if latest is None:
        return None
    order = load_checkpoint(latest).get("data_order", {})
    world, per_rank = int(order.get("world_size", 1)), int(order.get("batch_size", batch_size))
    return world if world > 1 and world * per_rank == batch_size else 1


def local_process_count(args: argparse.Namespace, batch_size: int) -> int:
    """Processes ``cornerpoint3d train`` starts itself: 1 under torchrun or on a GPU, else
    ``--processes`` (auto: the resumed run's count, or :func:`processes_for_batch` of the cores)."""
    import torch

    from cornerpoint3d.engine.local_launch import processes_for_batch, usable_cpus

    if os.environ.get("WORLD_SIZE") or args.device == "cuda" or (args.device == "auto" and torch.cuda.is_available()):
        return 1
    if args.processes != "auto":
        n = int(args.processes)
        if batch_size % n:
            raise InputError(f"--processes {n} cannot share the batch of {batch_size} frames evenly")
        return n
    stored = _stored_process_count(Path(args.out), batch_size) if args.resume == "auto" else None
    return stored if stored is not None else processes_for_batch(batch_size, usable_cpus())


def launched_process(args: argparse.Namespace) -> int:
    """One of the processes :func:`run` starts: train, with the CLI's handling of input errors."""
    try:
        return train_here(args)
    except InputError as e:
        print(f"cornerpoint3d train: error: {e}", file=sys.stderr)
        return 1


def run(args: argparse.Namespace) -> int:
    return _removing_unstarted_run(Path(args.out), lambda: _run(args))


def _removing_unstarted_run(out: Path, body) -> int:
    """``body()``; when it fails (an exception or a non-zero status) before a new run in ``out``
    wrote its first checkpoint, ``out`` is removed: a bad frame or config leaves no folder behind."""
    import shutil

    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    fresh = not out.exists() or (out.is_dir() and not any(out.iterdir()))
    status = 1
    try:
        status = body()
        return status
    finally:
        if status != 0 and fresh and out.is_dir() and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is None:
            shutil.rmtree(out, ignore_errors=True)


def _run(args: argparse.Namespace) -> int:
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.initial_weights import check_initial_config, require_first_stage
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.engine.local_launch import launch
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    out = Path(args.out)
    if args.resume == "never" and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is not None:
        raise InputError("the run folder already holds checkpoints (use --resume auto to continue it)", out)
    cfg = load_experiment(args.config, args.set)
    if args.init is not None:
        cfg.train.init_from = args.init
    if CheckpointDirectory(out / CHECKPOINT_DIR).latest() is None:  # a new run: its initial weights must fit
        plain = to_dict(cfg)
        require_first_stage(plain)
        if cfg.train.init_from:
            check_initial_config(plain, cfg.train.init_from)
    processes = local_process_count(args, cfg.train.batch_size_per_gpu)
    if processes > 1:
        return launch(processes, launched_process, args)
    return train_here(args)


def train_here(args: argparse.Namespace) -> int:
    """Train in this process (alone, or as one rank of a torchrun / launched job)."""
    import torch

    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.engine.data_setup import training_samples
    from cornerpoint3d.engine.distributed import init_distributed, shutdown
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR, TrainingJob, run_training, seed_everything
    from cornerpoint3d.io_utils import atomic_write_text
    from cornerpoint3d.models.build import build_detector

    cfg = load_experiment(args.config, args.set)
    if args.iterations is not None:
        cfg.train.iterations = args.iterations
    if args.data is not None:
        cfg.data.root = args.data
    if args.init is not None:
        cfg.train.init_from = args.init
    out = Path(args.out)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    ctx = init_distributed(args.device)
    try:
        seed_everything(cfg.train.seed)  # the model's initial weights depend on the seed only
        model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
        samples = training_samples(cfg.data, cfg.grid, cfg.train.seed)
        plain = _as_stored(to_dict(cfg), out)
        if ctx.is_main and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is None:
            # a run with checkpoints keeps its own config.yaml (a different config is refused below)
            atomic_write_text(out / "config.yaml", yaml.safe_dump(plain, sort_keys=False))
        result = run_training(TrainingJob(model, samples, cfg.train, plain), out, ctx,
                              resume=args.resume == "auto")
    finally:
        shutdown(ctx)
    if ctx.is_main:
        how = f"resumed from {result.resumed_from.name}, " if result.resumed_from else ""
        print(f"train: {how}{result.iterations} iterations done; checkpoint {result.final_checkpoint}")
        if args.export:
            from cornerpoint3d.engine.checkpoint import export_model_checkpoint

            dst = export_model_checkpoint(result.final_checkpoint, args.export,
                                          note={"config_file": str(args.config)})
            print(f"train: release checkpoint {dst} ({dst.stat().st_size / 1e6:.1f} MB)")
    return 0
