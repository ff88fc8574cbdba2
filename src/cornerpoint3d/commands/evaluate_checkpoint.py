"""``cornerpoint3d test --ckpt CKPT --data DATA_DIR --out OUT_DIR``: detect on a target, write results, evaluate
(a thin layer over :func:`cornerpoint3d.engine.api.test`).

The checkpoint carries its config, so the model is rebuilt exactly. The *target*
dataset's own data integration applies (its ``domain.json``, or ``--domain`` for
real data without one): its z-shift is added to the points and taken off the
predictions again, so ``OUT_DIR/predictions/NNNNNN.txt`` (KITTI result format, 16
columns) are in the target's camera frame (or pseudo-camera frame) through each
frame's calib. ``OUT_DIR/ground_truth/`` holds the labels as evaluated, and
``OUT_DIR/metrics.json`` is the evaluator's result
(``cornerpoint3d.metrics``): the KITTI protocol for KITTI-like targets (predictions
outside the image view are dropped first, as the released EdgeHead code does:
``engine.target_eval``), the overall
protocol otherwise.

``OUT_DIR`` is written as a whole: the run writes into a new sibling folder that
replaces ``OUT_DIR`` only when it is complete, so a rerun into the same
``--out`` leaves no file of an earlier run behind, and a run that stops (a bad
frame, Ctrl-C) leaves ``OUT_DIR`` as it was. A folder that was not written by
``test`` (no ``summary.json``) is refused rather than replaced.
"""

from __future__ import annotations

import argparse

from cornerpoint3d.commands.arg_types import add_set_argument, int_at_least, non_negative_float, positive_int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ckpt", required=True, help="a checkpoint written by `cornerpoint3d train`")
    parser.add_argument("--data", required=True, help="target dataset root (KITTI layout)")
    parser.add_argument("--split", default=None,
                        help="split name (ImageSets/SPLIT.txt), a frame-list file, or all (every velodyne/*.bin) "
                             "(default: the config's eval.split)")
    parser.add_argument("--out", required=True,
                        help="output folder (predictions/, metrics.json, summary.json); an earlier "
                             "test output there is replaced as a whole")
    parser.add_argument("--domain", choices=["kitti", "nuscenes", "waymo"], default=None,
                        help="real-data preset when DATA_DIR has no domain.json")
    parser.add_argument("--features", type=int_at_least(3), default=None, metavar="K",
                        help="float32 values per point in the velodyne/*.bin files, >= 3 (default: domain.json's, "
                             "else the --domain's: kitti 4, nuscenes 5, waymo 6)")
    parser.add_argument("--limit", type=positive_int, default=None, help="only the first N frames")
    parser.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto",
                        help="where the model runs (default auto: cuda when available)")
    parser.add_argument("--batch-size", type=positive_int, default=None,
                        help="frames per inference batch (default: the config's eval.batch_size)")
    parser.add_argument("--ego-radius", type=non_negative_float, default=None, metavar="M",
                        help="drop points closer than M metres (BEV) to the sensor, the sensor vehicle's own "
                             "returns (default: the target's: kitti 2.5, nuscenes 2.0, waymo and simulated "
                             "domains 0)")
    parser.add_argument("--cs-definition", choices=["paper", "released"], default=None,
                        help="closer-surface gap definition (default: the config's eval.cs_definition)")
    parser.add_argument("--no-eval", action="store_true", help="write predictions only")
    parser.add_argument("--bootstrap", type=positive_int, default=None, metavar="N",
                        help="add 95%% bootstrap intervals over frames (N replicates) to metrics.json")
    parser.add_argument("--eval-range", choices=["model", "all"], default="model",
                        help="model: evaluate the ground truth inside the model's BEV point range (default); "
                             "all: every ground-truth object")
    add_set_argument(parser, "the checkpoint's stored config, at test time: eval.* (the flags above still win), "
                             "data.max_voxels_test and the head's decoding (model.head.top_k, peak_kernel, "
                             "vote_radius, vote_gate, yaw_from_vector, candidates, post_centre_margin, iou_score_beta, "
                             "postprocess.*; model.roi_head.postprocess.*, proposals.*); keys that shape the "
                             "weights are refused")


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.engine.api import TestRequest, test

    test(TestRequest(ckpt=args.ckpt, data=args.data, out=args.out, split=args.split, domain=args.domain,
                     limit=args.limit, device=args.device, batch_size=args.batch_size, ego_radius=args.ego_radius,
                     cs_definition=args.cs_definition, evaluate=not args.no_eval, bootstrap=args.bootstrap or 0,
                     eval_range=args.eval_range, overrides=tuple(args.set), point_features=args.features))
    return 0
