"""Predicted against labelled sizes of matched objects on a target (issue 10's size-gap figure).

    .venv/bin/python benchmarks/size_gap.py --gt DATA/training/label_2 --pred TEST_OUT/predictions \
        [--split DATA/ImageSets/val.txt] [--gt-classes Car] [--det-class Car] [--min-score 0.3] [--json OUT]

The ``--pred`` folder is what ``cornerpoint3d test`` writes. Prints the mean and
spread of l and w of the labels and of the detections matched to them (BEV IoU >=
0.25), the mean difference and the labelled-predicted correlation per dimension.
"""

from __future__ import annotations

import argparse
import sys

from cornerpoint3d.errors import InputError
from cornerpoint3d.metrics.loading import load_frames
from cornerpoint3d.metrics.size_gap import matched_sizes, size_gap_summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gt", required=True, help="label folder (KITTI label_2)")
    ap.add_argument("--pred", required=True, help="result folder (KITTI result files)")
    ap.add_argument("--split", default=None, help="frame-list file (default: every label file)")
    ap.add_argument("--gt-classes", default="Car", help="comma-separated label names of the class")
    ap.add_argument("--det-class", default="Car", help="the detections' class name")
    ap.add_argument("--min-score", type=float, default=0.3, help="ignore detections below this score")
    ap.add_argument("--min-iou", type=float, default=0.25, help="BEV IoU a pair needs")
    ap.add_argument("--json", default=None, help="also write the summary here")
    args = ap.parse_args()
    try:
        _, gts, dets = load_frames(args.gt, args.pred, args.split)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    gt_sizes, det_sizes = matched_sizes(gts, dets, args.gt_classes.split(","), args.det_class,
                                        args.min_iou, args.min_score)
    summary = size_gap_summary(gt_sizes, det_sizes)
    print(f"matched pairs: {summary['pairs']}")
    if summary["pairs"]:
        for d in "lwh":
            lab, pred = summary["label"][d], summary["predicted"][d]
            corr = summary["correlation"][d]
            print(f"  {d}: label {lab['mean']:.2f} +- {lab['std']:.2f}   predicted {pred['mean']:.2f} +- "
                  f"{pred['std']:.2f}   mean difference {summary['mean_difference'][d]:+.2f}   correlation "
                  + ("n/a" if corr is None else f"{corr:.2f}"))
    if args.json:
        from cornerpoint3d.io_utils import atomic_write_json

        atomic_write_json(args.json, summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
