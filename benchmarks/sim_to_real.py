"""Sim-to-real: the shipped models, trained on simulated data only, on the real KITTI frames of tests/data/real.

    PYTHONPATH=src .venv/bin/python benchmarks/sim_to_real.py --out runs/sim_to_real [--ckpt CKPT ...]

Every labelled real KITTI frame shipped in ``tests/data/real`` (``kitti_tiny_3d``'s 11, the 3 of
``kitti_object_vis`` and ``mmdetection3d``'s 000008; ``--source`` picks some) is copied into one
KITTI-layout folder and each checkpoint is run on it by ``cornerpoint3d test --domain kitti
--eval-range all`` (:func:`cornerpoint3d.engine.api.test`): the KITTI preset's integration (FOV
crop, ego filter, z-shift), predictions outside the image dropped, the KITTI protocol. Per model:

- AP_BEV, AP_3D, AP_CS-BEV, AP_CS-ABS of Car, Moderate, R40, with 95 % bootstrap intervals
  over frames (``metrics.bootstrap``, as ``test --bootstrap``);
- recall of the labelled cars inside the model's range at BEV IoU 0.5 and 0.7, by distance
  band, and false positives per frame by band (``metrics.distance_bands``, which says how
  DontCare areas are treated);
- where the AP is lost (``metrics.oracle``): AP_BEV and AP_3D again with the label's BEV
  centre, elevation, size, heading or all of them given to every detection matched to a label
  (BEV IoU > 0.3), beside the ceiling, the labels inside the model's range as detections (on 19
  Moderate cars the KITTI devkit's R40 gives a perfect detector 45.0, not 100);
- a BEV picture per frame (``viz.frame_pictures``) in ``OUT/pictures/MODEL/``;

into ``OUT/sim_to_real.json`` (written atomically) and a printed table (Markdown); each
model's ``test`` output (predictions, ground truth as evaluated, metrics.json) is kept in
``OUT/runs/MODEL/``. MODEL is the checkpoint's file name without ``.pt``, or its folder's name
for a ``model.pt`` (a training run's release). See docs/sim_to_real.md.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cornerpoint3d.commands.arg_types import int_at_least, non_negative_float, positive_int
from cornerpoint3d.commands.predict import DEFAULT_SCORE_THRESHOLD
from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.engine.api import TestRequest, test
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.io_utils import atomic_write_json
from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.loading import load_frameset
from cornerpoint3d.metrics.oracle import PARTS, ceiling_aps, oracle_aps
from cornerpoint3d.metrics.distance_bands import (BandCount, FrameBoxes, false_positives_by_band, frame_boxes,
                                                  recall_by_band)
from cornerpoint3d.viz.frame_pictures import draw_frames

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real"
CHECKPOINTS = ROOT / "checkpoints"
#: every shipped model trained on the simulated KITTI-like domain, and the sim-Waymo models of `make demo`
#: with a heatmap head (checkpoints/MANIFEST.json, docs/detectors.md)
DEFAULT_CHECKPOINTS = ("second_k.pt", "second_k-edge.pt", "centerpoint_k.pt", "centerpoint_k-edge.pt",
                       "centerpoint_sim-waymo.pt", "centerpoint-edgehead_sim-waymo.pt", "cornerpoint3d_sim-waymo.pt",
                       "cornerpoint3d-edge_sim-waymo.pt")
METRICS = (("bev", "AP_BEV"), ("3d", "AP_3D"), ("cs_bev", "AP_CS-BEV"), ("cs_abs", "AP_CS-ABS"))
ORACLE_METRICS = ("bev", "3d")
RECALL_IOUS = (0.5, 0.7)
FP_IOU = 0.5
DONTCARE_OVERLAP = 0.5
STAGED = "real_kitti"


@dataclass(frozen=True)
class RealFrame:
    """One labelled real KITTI frame of tests/data/real: its source folder and its three files."""

    source: str
    frame_id: str
    velodyne: Path
    label: Path
    calib: Path


def _kitti_layout(source: str, training: Path) -> List[RealFrame]:
    """The frames of a ``training/`` folder that have points, a label and a calib."""
    ids = sorted(p.stem for p in (training / "label_2").glob("*.txt"))
    return [RealFrame(source, i, training / "velodyne" / f"{i}.bin", training / "label_2" / f"{i}.txt",
                      training / "calib" / f"{i}.txt") for i in ids
            if (training / "velodyne" / f"{i}.bin").is_file() and (training / "calib" / f"{i}.txt").is_file()]


def real_frames(real: Path = REAL) -> Dict[str, List[RealFrame]]:
    """Every labelled real KITTI frame of ``real`` (tests/data/real/README.md), by source folder."""
    mmdet = real / "mmdetection3d"
    return {
        "kitti_tiny_3d": _kitti_layout("kitti_tiny_3d", real / "kitti_tiny_3d" / "training"),
        "kitti_object_vis": _kitti_layout("kitti_object_vis", real / "kitti_object_vis" / "data/object/training"),
        # the front-view (velodyne_reduced) scan of 000008, its label and calib rebuilt from the info pickle
        "mmdetection3d": [RealFrame("mmdetection3d", "000008", mmdet / "demo/data/kitti/000008.bin",
                                    mmdet / "derived/kitti/training/label_2/000008.txt",
                                    mmdet / "derived/kitti/training/calib/000008.txt")],
    }


def stage(frames: Sequence[RealFrame], root: Path) -> List[str]:
    """Copy ``frames`` into the KITTI layout under ``root`` (``ImageSets/val.txt`` lists them); their ids."""
    ids = [f.frame_id for f in frames]
    if len(set(ids)) != len(ids):
        raise InputError(f"two real frames share an id: {sorted(ids)}")
    for f in frames:
        for kind, path, suffix in (("velodyne", f.velodyne, ".bin"), ("label_2", f.label, ".txt"),
                                   ("calib", f.calib, ".txt")):
            (root / "training" / kind).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, root / "training" / kind / f"{f.frame_id}{suffix}")
    (root / "ImageSets").mkdir(parents=True, exist_ok=True)
    (root / "ImageSets" / "val.txt").write_text("".join(f"{i}\n" for i in ids))
    return ids


def counted_frames(run_dir: Path, data: Path, ids: Sequence[str], point_range: Sequence[float]) -> List[FrameBoxes]:
    """The frames of a ``test`` output as :class:`FrameBoxes`: its ground truth as evaluated and its
    predictions, through each frame's calib."""
    return [frame_boxes(read_kitti_file(run_dir / "ground_truth" / f"{i}.txt"),
                        read_kitti_file(run_dir / "predictions" / f"{i}.txt", require_score=True),
                        KittiCalib.from_file(data / "training" / "calib" / f"{i}.txt"), point_range)
            for i in ids]


def _bands_json(bands: List[BandCount], per_frame: bool) -> dict:
    """The bands and their sum (``all``); ``per_frame``: the totals are frame counts, not summed."""
    total = bands[0].total if per_frame else sum(b.total for b in bands)
    every = BandCount(bands[0].low, bands[-1].high, sum(b.count for b in bands), total)
    return {"bands": [b.to_json() for b in bands], "all": {**every.to_json(), "band": "all"}}


def _shown(path: Path) -> str:
    """``path`` relative to the checkout when it lies inside it (the JSON file names no home folder)."""
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def model_name(ckpt: Path) -> str:
    """The name a checkpoint goes by: its file name without ``.pt``, its folder's for ``model.pt``."""
    return ckpt.parent.name if ckpt.stem == "model" and ckpt.parent.name else ckpt.stem


def where_lost(run_dir: Path, ids: Sequence[str], frames: List[FrameBoxes]) -> dict:
    """The oracle APs (``metrics.oracle``) of a ``test`` output, and the ceiling: its labelled cars
    inside the model's range (``frames[i].counted``, frame ``ids[i]``) as detections."""
    fs = load_frameset(run_dir / "ground_truth", run_dir / "predictions")
    config = EvalConfig(classes=("Car",), metrics=ORACLE_METRICS)
    counted = dict(zip(ids, (f.counted for f in frames)))
    keep = np.zeros(len(fs.gt.name), dtype=bool)
    for k, frame_id in enumerate(fs.frame_ids):
        rows = np.arange(fs.gt.start[k], fs.gt.start[k + 1])
        care = rows[fs.gt.name[rows] != "DontCare"]  # FrameBoxes' label rows, in file order
        keep[care] = counted[frame_id]
    out = oracle_aps(fs, config)
    out["ceiling"] = ceiling_aps(fs, config, keep=keep)
    return out


def model_figures(ckpt: Path, data: Path, ids: Sequence[str], out: Path, args: argparse.Namespace) -> dict:
    """Test ``ckpt`` on the staged frames and count; the model's entry of the JSON file."""
    name = model_name(ckpt)
    run_dir = out / "runs" / name
    summary = test(TestRequest(ckpt=str(ckpt), data=str(data), out=str(run_dir), split="val", domain="kitti",
                               device=args.device, bootstrap=args.bootstrap, eval_range="all"), echo=False)
    report = json.loads((run_dir / "metrics.json").read_text())
    intervals = report["bootstrap"]["intervals"]["Car"]
    ap = {name: {k: round(v, 2) for k, v in intervals[m]["R40"]["moderate"].items() if k != "std"}
          for m, name in METRICS}
    frames = counted_frames(run_dir, data, ids, summary["model_point_range"])
    recall = {f"{iou:g}": _bands_json(recall_by_band(frames, iou, args.score_threshold), per_frame=False)
              for iou in RECALL_IOUS}
    fp = _bands_json(false_positives_by_band(frames, FP_IOU, args.fp_score_threshold, DONTCARE_OVERLAP), per_frame=True)
    pictures: List[Path] = []
    if not args.no_pictures:
        pictures = draw_frames(data, ids, out / "pictures" / name, pred_dir=run_dir / "predictions",
                               domain="kitti", score_threshold=args.score_threshold)
    return {"model": name, "checkpoint": _shown(ckpt), "frames": len(ids), "detections": summary["detections"],
            "moderate_cars": report["num_gt"]["Car"]["moderate"], "model_point_range": summary["model_point_range"],
            "ap_car_moderate_r40": ap, "recall": recall, "false_positives_per_frame": fp,
            "where_lost": where_lost(run_dir, ids, frames),
            "run": str(run_dir), "pictures": [str(p) for p in pictures]}


def _interval(v: dict) -> str:
    return f"{v['value']:.1f} [{v['low']:.1f}, {v['high']:.1f}]"


def format_tables(result: dict) -> str:
    """The printed tables (Markdown) of ``result`` (the JSON file's content)."""
    models = result["models"]
    s = result["settings"]
    bands = [b["band"] for b in models[0]["recall"]["0.5"]["bands"]] if models else []
    lines = [f"{result['frames']} real KITTI frames ({', '.join(result['sources'])}); Car, KITTI protocol, "
             f"Moderate, R40, 95 % bootstrap interval over frames ({s['bootstrap']} replicates)", "",
             "| model | moderate cars | " + " | ".join(n for _, n in METRICS) + " |",
             "|---|---:|" + "---:|" * len(METRICS)]
    for m in models:
        lines.append(f"| {m['model']} | {m['moderate_cars']} | "
                     + " | ".join(_interval(m["ap_car_moderate_r40"][n]) for _, n in METRICS) + " |")
    lines += ["", f"Cars found (labelled, inside the model's range): found at BEV IoU >= 0.5 / >= 0.7 of those "
                  f"labelled, detections scoring >= {s['score_threshold']:g}. False positives per frame: score >= "
                  f"{s['fp_score_threshold']:g}, no label at BEV IoU >= {FP_IOU:g}, not on DontCare. "
                  "Bands: BEV distance from the LiDAR (m)", "",
              "| model | " + " | ".join(f"found {b}" for b in bands) + " | found, all | "
              + " | ".join(f"FP/frame {b}" for b in bands) + " | FP/frame, all |",
              "|---|" + "---:|" * (2 * len(bands) + 2)]
    for m in models:
        r5, r7, fp = m["recall"]["0.5"], m["recall"]["0.7"], m["false_positives_per_frame"]
        found = [f"{a['count']} / {b['count']} of {a['total']}"
                 for a, b in zip(r5["bands"] + [r5["all"]], r7["bands"] + [r7["all"]])]
        rates = [f"{b['ratio']:.2f}" for b in fp["bands"] + [fp["all"]]]
        lines.append(f"| {m['model']} | " + " | ".join(found[:-1]) + f" | {found[-1]} | "
                     + " | ".join(rates[:-1]) + f" | {rates[-1]} |")
    variants = ("as_detected",) + tuple(PARTS)
    gate = models[0]["where_lost"]["gate"] if models else 0.3
    lines += ["", "Where the AP is lost: AP_BEV / AP_3D (Moderate, R40) with the label's part given to every "
                  f"detection matched to a label at BEV IoU > {gate:g}; ceiling: the labelled cars inside the "
                  "model's range as detections (R40 on few labels stays far below 100)", "",
              "| model | matched | " + " | ".join(v.replace("_", " ") for v in variants) + " | ceiling |",
              "|---|---:|" + "---:|" * (len(variants) + 1)]
    for m in models:
        w = m["where_lost"]
        cells = [f"{w['ap'][v]['bev']:.1f} / {w['ap'][v]['3d']:.1f}" for v in variants]
        lines.append(f"| {m['model']} | {w['matched']} of {w['labels']} | " + " | ".join(cells)
                     + f" | {w['ceiling']['bev']:.1f} / {w['ceiling']['3d']:.1f} |")
    return "\n".join(lines)


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    sources = tuple(real_frames())
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", action="append", default=None, metavar="CKPT",
                    help="a checkpoint to run (repeat for several; default: "
                         + ", ".join(f"checkpoints/{c}" for c in DEFAULT_CHECKPOINTS) + ")")
    ap.add_argument("--out", required=True, help="output folder: sim_to_real.json, runs/MODEL/, pictures/MODEL/")
    ap.add_argument("--source", action="append", choices=sources, default=None,
                    help="only the frames of this folder of tests/data/real (repeat; default: all of "
                         + ", ".join(sources) + ")")
    ap.add_argument("--limit", type=positive_int, default=None, metavar="N", help="only the first N frames")
    ap.add_argument("--bootstrap", type=int_at_least(2), default=1000, metavar="N",
                    help="bootstrap replicates of the AP intervals, >= 2 (default 1000)")
    ap.add_argument("--score-threshold", type=non_negative_float, default=DEFAULT_SCORE_THRESHOLD, metavar="S",
                    help="recall counts the detections scoring >= S, and the pictures draw them (default "
                         f"{DEFAULT_SCORE_THRESHOLD:g}, as `cornerpoint3d predict`; 0: every detection)")
    ap.add_argument("--fp-score-threshold", type=non_negative_float, default=0.3, metavar="S",
                    help="false positives are counted among the detections scoring >= S (default 0.3)")
    ap.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto",
                    help="where the models run (default auto: cuda when available)")
    ap.add_argument("--no-pictures", action="store_true", help="draw no BEV pictures")
    return ap.parse_args(argv)


def run(args: argparse.Namespace) -> dict:
    """Run every checkpoint of ``args`` over the chosen frames; write and return the JSON file's content."""
    out = Path(args.out)
    ckpts = [Path(c) for c in (args.ckpt or [str(CHECKPOINTS / c) for c in DEFAULT_CHECKPOINTS])]
    stems = [model_name(c) for c in ckpts]
    if len(set(stems)) != len(stems):
        raise InputError(f"two checkpoints share a name, and so an output folder: {stems}")
    by_source = real_frames()
    chosen = args.source or list(by_source)
    frames = sorted((f for s in chosen for f in by_source[s]), key=lambda f: f.frame_id)[:args.limit]
    with tempfile.TemporaryDirectory(prefix="sim_to_real_") as tmp:
        data = Path(tmp) / STAGED
        ids = stage(frames, data)
        models = [model_figures(c, data, ids, out, args) for c in ckpts]
    result = {
        "frames": len(ids), "frame_ids": ids, "sources": chosen,
        "frame_files": {f.frame_id: {"source": f.source, "velodyne": str(f.velodyne.relative_to(ROOT)),
                                     "label": str(f.label.relative_to(ROOT)), "calib": str(f.calib.relative_to(ROOT))}
                        for f in frames},
        "settings": {"protocol": "kitti", "class": "Car", "level": "moderate", "sampling": "R40",
                     "eval_range": "all", "bootstrap": args.bootstrap, "bootstrap_seed": 0, "confidence": 0.95,
                     "score_threshold": args.score_threshold, "recall_ious": list(RECALL_IOUS),
                     "fp_score_threshold": args.fp_score_threshold, "fp_iou": FP_IOU, "dontcare_overlap": DONTCARE_OVERLAP},
        "models": models,
    }
    atomic_write_json(out / "sim_to_real.json", result)
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    try:
        result = run(args)
    except InputError as e:
        print(f"sim_to_real: error: {e}", file=sys.stderr)
        return 1
    print(format_tables(result))
    print(f"\nsim_to_real: {len(result['models'])} models on {result['frames']} frames -> "
          f"{Path(args.out) / 'sim_to_real.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
