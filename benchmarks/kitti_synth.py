"""Write a random but realistic KITTI-format evaluation set (ground truth + detections).

The command line over :func:`cornerpoint3d.metrics.synthetic_set.generate_kitti_set`
(the layout: ``label_2/``, ``results/data/``, ``calib/``, ``split.txt``; what the
frames contain: ``cornerpoint3d.metrics.synthetic``). The benchmark scripts import
``SynthConfig`` and ``generate_kitti_set`` from here as well.

Usage::

    python benchmarks/kitti_synth.py --frames 200 --seed 1 --out /tmp/synth
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from cornerpoint3d.errors import InputError
from cornerpoint3d.metrics.synthetic import SynthConfig
from cornerpoint3d.metrics.synthetic_set import SynthSummary, generate_kitti_set

__all__ = ["SynthConfig", "SynthSummary", "generate_kitti_set", "main"]


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--gt-per-frame", type=float, default=9.0)
    p.add_argument("--det-per-frame", type=float, default=12.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--contiguous", action="store_true", help="frame ids 000000..N-1 instead of a random subset")
    p.add_argument("--missing-results", type=float, default=0.0,
                   help="fraction of frames whose result file is not written at all")
    p.add_argument("--calib", type=Path, default=None,
                   help="a KITTI calib file for every frame (default: the embedded calib of KITTI training 000001)")
    a = p.parse_args(argv)
    if a.frames <= 0:
        p.error("--frames must be positive")
    cfg = SynthConfig(frames=a.frames, gt_per_frame=a.gt_per_frame, det_per_frame=a.det_per_frame,
                      seed=a.seed, contiguous=a.contiguous, calib_path=a.calib,
                      missing_result_frame=a.missing_results)
    try:
        print(generate_kitti_set(a.out, cfg).describe())
    except InputError as e:
        print(f"kitti_synth: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
