"""Regenerate the built-in evaluation example (run once; the output is committed).

``kitti_small/``: 30 KITTI-like frames of random labels (``label_2/``) and two
result sets: ``pred_a/`` (position noise 0.20 m) and ``pred_b/`` (the same
detector with half the position noise, i.e. better closer surfaces), so that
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
from cornerpoint3d.metrics.synthetic import SynthSettings, noisy_detections, random_gt_frame

EXAMPLE_DIR = Path(__file__).resolve().parent / "kitti_small"
N_FRAMES = 30
SEED = 2024


def make_example(out: Path = EXAMPLE_DIR, n_frames: int = N_FRAMES, seed: int = SEED) -> Path:
    """Write ``out/{label_2, pred_a, pred_b}/NNNNNN.txt`` and ``out/val.txt``; returns ``out``."""
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    rng = np.random.default_rng(seed)
    base = SynthSettings(gt_per_frame=8.0, fp_per_frame=2.0)
    gts = [random_gt_frame(rng, base) for _ in range(n_frames)]
    for name, sigma, sub_seed in (("pred_a", 0.20, seed + 1), ("pred_b", 0.10, seed + 1)):
        r = np.random.default_rng(sub_seed)
        s = SynthSettings(gt_per_frame=8.0, fp_per_frame=2.0, pos_sigma=sigma)
        for i, g in enumerate(gts):
            write_kitti_file(out / name / f"{i:06d}.txt", noisy_detections(g, r, s))
    for i, g in enumerate(gts):
        write_kitti_file(out / "label_2" / f"{i:06d}.txt", g)
    (out / "val.txt").write_text("".join(f"{i:06d}\n" for i in range(n_frames)), encoding="utf-8")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=EXAMPLE_DIR)
    args = ap.parse_args()
    print(make_example(args.out))


if __name__ == "__main__":
    main()
