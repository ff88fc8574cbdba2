"""``cornerpoint3d sim``: generate simulated LiDAR domains in the KITTI layout, or describe a dataset.

    cornerpoint3d sim generate --domain kitti|nuscenes|waymo|FILE.yaml --frames N --seed S --out OUT
                               [--val-fraction F] [--workers K] [--no-progress]
    cornerpoint3d sim stats OUT [--json] [--max-frames N]
"""

from __future__ import annotations

import argparse
import json
import sys

from cornerpoint3d.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="sim_command", metavar="SUBCOMMAND")
    g = sub.add_parser("generate", help="simulate frames and write them in the KITTI layout (resumable)",
                       description="Simulate N frames of a LiDAR domain and write them in the KITTI layout "
                                   "(training/{velodyne,calib,label_2}, ImageSets/{train,val}.txt, domain.json). "
                                   "Frame i depends only on (domain, seed, i): rerunning the same command "
                                   "resumes, and more --frames extends the set.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    g.add_argument("--domain", required=True, help="kitti, nuscenes, waymo, or a domain YAML file")
    g.add_argument("--frames", type=int, required=True, help="number of frames (more than before extends a set)")
    g.add_argument("--seed", type=int, default=0, help="base seed (frame i uses SeedSequence([seed, i]))")
    g.add_argument("--out", required=True, help="output folder (created; resumed when it holds the same run)")
    g.add_argument("--val-fraction", type=float, default=0.2, help="share of frames in ImageSets/val.txt")
    g.add_argument("--workers", type=int, default=1, help="processes generating frames in parallel")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = sub.add_parser("stats", help="points per frame, labels, the vehicle class's sizes against the published figures, points per vehicle by distance, occlusion")
    s.add_argument("root", help="dataset folder in the KITTI layout")
    s.add_argument("--json", action="store_true", help="print JSON instead of a table")
    s.add_argument("--max-frames", type=int, default=None, help="only the first N frames")
    parser.set_defaults(_sim_parser=parser)


def run(args: argparse.Namespace) -> int:
    if args.sim_command == "generate":
        from cornerpoint3d.sim.generate import generate

        summary = generate(args.domain, args.out, frames=args.frames, seed=args.seed,
                           val_fraction=args.val_fraction, workers=args.workers, progress=not args.no_progress)
        print(f"{summary.out}: {summary.frames} frames ({summary.generated} generated, {summary.skipped} already "
              f"complete); train {summary.n_train}, val {summary.n_val}")
        return 0
    if args.sim_command == "stats":
        from cornerpoint3d.sim.stats import dataset_stats, format_stats

        if args.max_frames is not None and args.max_frames < 1:
            raise InputError(f"--max-frames must be >= 1, got {args.max_frames}")
        stats = dataset_stats(args.root, args.max_frames)
        print(json.dumps(stats.to_dict(), indent=2) if args.json else format_stats(stats))
        return 0
    args._sim_parser.print_help(sys.stderr)
    return 2
