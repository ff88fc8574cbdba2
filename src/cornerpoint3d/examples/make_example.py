"""Regenerate the built-in evaluation example (run once; the output is committed).

``kitti_small/``: 30 KITTI-like frames of random labels (``label_2/``, from
:mod:`cornerpoint3d.metrics.synthetic` through the real KITTI calib) and two
result sets: ``pred_a/`` (twice the generator's usual position noise) and
``pred_b/`` (the same detector, same misses, false positives and scores' noise,
with half of A's position errors, i.e. better closer surfaces), so that
``cornerpoint3d eval`` and ``cornerpoint3d eval compare`` have something to show::

    python -m cornerpoint3d.examples.make_example            # rewrites kitti_small/
    cornerpoint3d eval --gt .../kitti_small/label_2 --pred .../kitti_small/pred_a
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np

from cornerpoint3d.data.formats.kitti import write_kitti_file
from cornerpoint3d.io_utils import atomic_write_text
from cornerpoint3d.metrics.synthetic import SynthConfig, kitti_calib, synth_detections, synth_ground_truth

EXAMPLE_DIR = Path(__file__).resolve().parent / "kitti_small"
N_FRAMES = 30
SEED = 2024


def make_example(out: Path = EXAMPLE_DIR, n_frames: int = N_FRAMES, seed: int = SEED) -> Path:
    """Write ``out/{label_2, pred_a, pred_b}/NNNNNN.txt`` and ``out/val.txt``; returns ``out``."""
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    rng = np.random.default_rng(seed)
    calib = kitti_calib()
    base = SynthConfig(gt_per_frame=8.0, det_per_frame=10.0)
    frames = [synth_ground_truth(rng, base, calib) for _ in range(n_frames)]
    for name, noise in (("pred_a", 2.0), ("pred_b", 1.0)):
        r = np.random.default_rng(seed + 1)  # the same stream: only the box errors differ between A and B
        cfg = SynthConfig(gt_per_frame=8.0, det_per_frame=10.0, det_noise=noise)
        for i, frame in enumerate(frames):
            write_kitti_file(out / name / f"{i:06d}.txt", synth_detections(frame, r, cfg, calib).det)
    for i, frame in enumerate(frames):
        write_kitti_file(out / "label_2" / f"{i:06d}.txt", frame.gt)
    atomic_write_text(out / "val.txt", "".join(f"{i:06d}\n" for i in range(n_frames)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=EXAMPLE_DIR)
    args = ap.parse_args()
    print(make_example(args.out))


if __name__ == "__main__":
    main()
