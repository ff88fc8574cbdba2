"""``cornerpoint3d sim``: generate simulated LiDAR domains in the KITTI layout, or describe a dataset.

    cornerpoint3d sim generate --domain kitti|nuscenes|waymo|FILE.yaml --frames N --seed S --out OUT
                               [--val-fraction F] [--workers K] [--split train|val] [--no-progress]
    cornerpoint3d sim stats OUT [--json] [--max-frames N]
    cornerpoint3d sim default OUT [--frames N] [--seed S] [--workers K] [--domains D ...]
"""

from __future__ import annotations

import argparse
import json
import sys

from cornerpoint3d.commands.arg_types import positive_int
from cornerpoint3d.errors import InputError
from cornerpoint3d.sim.config import PRESET_NAMES
from cornerpoint3d.sim.default_set import DEFAULT_FRAMES, DEFAULT_SEED, DEFAULT_VAL_FRACTION
from cornerpoint3d.sim.generate import SPLITS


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
    g.add_argument("--split", action="append", choices=SPLITS, default=None,
                   help="write only the frames of this split (repeatable; default both): e.g. val for a domain "
                        "that is only tested on; the same command without it later writes the rest")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = sub.add_parser("stats", help="points per frame, labels, the vehicle class's sizes against the published figures, points per vehicle by distance, occlusion")
    s.add_argument("root", help="dataset folder in the KITTI layout")
    s.add_argument("--json", action="store_true", help="print JSON instead of a table")
    s.add_argument("--max-frames", type=int, default=None, help="only the first N frames")
    d = sub.add_parser("default", help="generate the default data set the recipes train on: OUT/{kitti,nuscenes,waymo}",
                       description="Generate (or resume) the default simulated data set the detector recipes "
                                   "train on (configs/cpu/ read data/sim/waymo): kitti, nuscenes and waymo, "
                                   "1,000 training + 200 validation frames each, seed 0, in OUT/<domain>. "
                                   "Prints each domain's time and size on disk.")
    d.add_argument("out", metavar="OUT", help="output folder, e.g. data/sim")
    d.add_argument("--frames", type=positive_int, default=DEFAULT_FRAMES,
                   help=f"frames per domain (default {DEFAULT_FRAMES})")
    d.add_argument("--val-fraction", type=float, default=DEFAULT_VAL_FRACTION, metavar="F",
                   help="share of the frames in ImageSets/val.txt (default 200/1200)")
    d.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"base seed (default {DEFAULT_SEED})")
    d.add_argument("--workers", type=positive_int, default=2,
                   help="processes generating frames in parallel (default 2)")
    d.add_argument("--domains", nargs="+", choices=PRESET_NAMES, default=list(PRESET_NAMES), metavar="DOMAIN",
                   help=f"the domains to generate, from {', '.join(PRESET_NAMES)} (default all)")
    parser.set_defaults(_sim_parser=parser)


def run(args: argparse.Namespace) -> int:
    if args.sim_command == "generate":
        from cornerpoint3d.sim.generate import generate

        summary = generate(args.domain, args.out, frames=args.frames, seed=args.seed,
                           val_fraction=args.val_fraction, workers=args.workers, progress=not args.no_progress,
                           splits=tuple(args.split or SPLITS))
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
    if args.sim_command == "default":
        return _run_default(args)
    args._sim_parser.print_help(sys.stderr)
    return 2


def _run_default(args: argparse.Namespace) -> int:
    from cornerpoint3d.sim.default_set import generate_default_set

    total_seconds, total_bytes = 0.0, 0
    for d in generate_default_set(args.out, args.domains, args.frames, args.seed, args.val_fraction, args.workers):
        s = d.generated
        total_seconds += d.seconds
        total_bytes += d.bytes
        print(f"{d.domain:<10} {s.frames} frames (train {s.n_train}, val {s.n_val}, {s.generated} generated) "
              f"in {d.seconds:7.1f} s = {s.generated / max(d.seconds, 1e-9):5.1f} frames/s; {d.bytes / 1e9:5.2f} GB "
              f"({d.bytes / s.frames / 1e6:.2f} MB/frame) -> {s.out}", flush=True)
    print(f"total {total_seconds:.1f} s ({total_seconds / 60:.1f} min), {total_bytes / 1e9:.2f} GB")
    return 0
