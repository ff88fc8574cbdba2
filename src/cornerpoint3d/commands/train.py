"""``cornerpoint3d train CONFIG --out RUN_DIR``: train a detector, resumable (a thin layer over
:func:`cornerpoint3d.engine.api.train`).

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
from typing import TYPE_CHECKING

from cornerpoint3d.commands.arg_types import add_set_argument, positive_int
from cornerpoint3d.engine.release_storage import STORAGES

if TYPE_CHECKING:
    from cornerpoint3d.engine.api import TrainRequest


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
    parser.add_argument("--domain", choices=["kitti", "nuscenes", "waymo"], default=None,
                        help="the source's kind when it has no domain.json (a real dataset in the KITTI "
                             "layout; overrides data.domain): its height, field of view and point features")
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
    parser.add_argument("--export-storage", choices=list(STORAGES), default="float32",
                        help="the release checkpoint's weights: float32 (default), float16 (half the file; "
                             "loaded back as float32) or float16-large (only the largest tensors in float16)")
    add_set_argument(parser, "the config (the overridden config is the run's: a resumed run needs the same --set)")


def request_from_args(args: argparse.Namespace) -> "TrainRequest":
    """The :class:`~cornerpoint3d.engine.api.TrainRequest` the command line asks for."""
    from cornerpoint3d.engine.api import TrainRequest

    return TrainRequest(config=args.config, out=args.out, overrides=tuple(args.set), resume=args.resume,
                        iterations=args.iterations, data=args.data, domain=args.domain, init=args.init,
                        device=args.device,
                        processes=args.processes, threads=args.threads, export=args.export,
                        export_storage=args.export_storage)


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.engine.api import train

    return train(request_from_args(args))
