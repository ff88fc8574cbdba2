"""``cornerpoint3d test --ckpt CKPT --data DATA_DIR --out OUT_DIR``: detect on a target, write results, evaluate.

The checkpoint carries its config, so the model is rebuilt exactly. The *target*
dataset's own data integration applies (its ``domain.json``, or ``--domain`` for
real data without one): its z-shift is added to the points and taken off the
predictions again, so ``OUT_DIR/predictions/NNNNNN.txt`` (KITTI result format, 16
columns) are in the target's camera frame (or pseudo-camera frame) through each
frame's calib. ``OUT_DIR/metrics.json`` is the evaluator's result
(``cornerpoint3d.metrics``): the KITTI protocol for KITTI-like targets (predictions
outside the image view are dropped first, as the reference does), the overall
protocol otherwise.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cornerpoint3d.cli_types import positive_int




def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ckpt", required=True, help="a checkpoint written by `cornerpoint3d train`")
    parser.add_argument("--data", required=True, help="target dataset root (KITTI layout)")
    parser.add_argument("--split", default=None, help="split name or frame-list file (default: the config's eval.split)")
    parser.add_argument("--out", required=True, help="output folder (predictions/, metrics.json)")
    parser.add_argument("--domain", choices=["kitti", "nuscenes", "waymo"], default=None,
                        help="real-data preset when DATA_DIR has no domain.json")
    parser.add_argument("--limit", type=positive_int, default=None, help="only the first N frames")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto")
    parser.add_argument("--batch-size", type=positive_int, default=None)
    parser.add_argument("--cs-definition", choices=["paper", "released"], default=None,
                        help="closer-surface gap definition (default: the config's eval.cs_definition)")
    parser.add_argument("--no-eval", action="store_true", help="write predictions only")
    parser.add_argument("--eval-range", choices=["model", "all"], default="model",
                        help="model: evaluate the ground truth inside the model's BEV point range (default); "
                             "all: every ground-truth object")


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.engine.distributed import resolve_device
    from cornerpoint3d.engine.inference import load_trained_model
    from cornerpoint3d.engine.target_eval import TargetRun, evaluate_on_target
    from cornerpoint3d.io_utils import atomic_write_json

    device = resolve_device(args.device)
    model, cfg = load_trained_model(args.ckpt, device)
    target = TargetRun(data_root=args.data, split=args.split or cfg.eval.split, preset=args.domain,
                       limit=args.limit, batch_size=args.batch_size or cfg.eval.batch_size,
                       num_workers=cfg.eval.num_workers, cs_definition=args.cs_definition or cfg.eval.cs_definition,
                       evaluate=not args.no_eval, eval_range=args.eval_range)
    out = Path(args.out)
    summary = evaluate_on_target(model, cfg, target, out, device)
    result = summary.pop("metrics")
    summary["checkpoint"] = str(args.ckpt)
    atomic_write_json(out / "summary.json", summary)
    if result is not None:
        from cornerpoint3d.metrics.report import format_table

        print(format_table(result))
    print(f"test: {summary['frames']} frames, {summary['detections']} detections -> {out / 'predictions'}")
    return 0
