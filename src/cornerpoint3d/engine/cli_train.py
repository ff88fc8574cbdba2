"""``cornerpoint3d train CONFIG --out RUN_DIR``: train a detector, resumable.

Running the same command again continues from the run's last checkpoint
(``--resume auto``, the default) and ends with the same weights as a run that
was never stopped (CPU). Multi-GPU / multi-node: start it with ``torchrun``::

    torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/cornerpoint3d_waymo.yaml --out runs/w

Writes ``RUN_DIR/config.yaml`` (the effective config), ``RUN_DIR/checkpoints/``,
``RUN_DIR/train_log.csv`` and ``RUN_DIR/tensorboard/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from cornerpoint3d.cli_types import positive_int
from cornerpoint3d.errors import InputError




def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="experiment YAML (see configs/)")
    parser.add_argument("--out", required=True, help="run folder (checkpoints, logs); re-use it to resume")
    parser.add_argument("--resume", choices=["auto", "never"], default="auto",
                        help="auto: continue the run in --out if there is one (default); "
                             "never: refuse a folder that already holds checkpoints")
    parser.add_argument("--iterations", type=positive_int, default=None,
                        help="train this many iterations instead of the config's epochs")
    parser.add_argument("--data", default=None, help="source dataset root (overrides data.root)")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto")
    parser.add_argument("--threads", type=positive_int, default=None,
                        help="torch CPU threads per process (default: torch's choice)")
    parser.add_argument("--export", default=None, metavar="PATH",
                        help="when training is complete, also write a release checkpoint (weights + "
                             "config, no optimiser state) to PATH, e.g. checkpoints/NAME.pt")


def _as_stored(plain: dict, out: Path) -> dict:
    """The config as the run in ``out`` stored it, when that is the same experiment.

    A run whose checkpoint was written before a config field was added stores a dict
    without that field; read back through today's schema (defaults filled in) it may
    equal ``plain``, and then the stored dict is used so that the resume check passes.
    Any real difference is left for the trainer to refuse.
    """
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
    from cornerpoint3d.engine.config import experiment_from_dict
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    latest = CheckpointDirectory(out / CHECKPOINT_DIR).latest()
    if latest is None:
        return plain
    stored = load_checkpoint(latest)["config"]
    try:
        normalized = to_dict(experiment_from_dict(stored))
    except InputError:
        return plain
    return stored if normalized == plain else plain


def run(args: argparse.Namespace) -> int:
    import torch

    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.engine.data_setup import training_samples
    from cornerpoint3d.engine.distributed import init_distributed, shutdown
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR, TrainingJob, run_training, seed_everything
    from cornerpoint3d.io_utils import atomic_write_text
    from cornerpoint3d.models.detectors import build_detector

    cfg = load_experiment(args.config)
    if args.iterations is not None:
        cfg.train.iterations = args.iterations
    if args.data is not None:
        cfg.data.root = args.data
    out = Path(args.out)
    if args.resume == "never" and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is not None:
        raise InputError("the run folder already holds checkpoints (use --resume auto to continue it)", out)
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
