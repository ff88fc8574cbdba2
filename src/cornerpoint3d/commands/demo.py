"""``cornerpoint3d demo`` (what ``make demo`` runs): the main job on the embedded default.

1. **The evaluator** on the built-in example (``cornerpoint3d/examples/kitti_small``):
   AP_BEV, AP_3D, AP_CS-BEV and AP_CS-ABS of two result sets, and the G_cs
   proportion-difference plot between them. Needs no torch.
2. **Cross-domain W->K** (with the shipped checkpoints): generate (or reuse) a
   simulated KITTI-like target set, run the six shipped detectors (SECOND,
   SECOND + EdgeHead, CenterPoint, CenterPoint + EdgeHead, CornerPoint3D,
   CornerPoint3D-Edge; all trained on the simulated Waymo-like domain) on it,
   print the paper's Table-2 rows (Car, Moderate, R40), draw the paper's G_cs
   proportion-difference plot of SECOND against SECOND + EdgeHead, and write
   BEV pictures with the centre / nearest-corner heatmaps of a few frames.
   A checkpoint that is missing is reported and its row left out.

Everything goes under ``--out`` (default ``demo_out/``); a rerun reuses the
generated target set.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Dict, List

from cornerpoint3d.errors import InputError
from cornerpoint3d.examples import KITTI_SMALL

#: shipped checkpoints, file names inside ``--checkpoints`` (default ``checkpoints/``)
CHECKPOINTS = {
    "SECOND": "second_sim-waymo.pt",
    "SECOND+EdgeHead": "second-edgehead_sim-waymo.pt",
    "CenterPoint": "centerpoint_sim-waymo.pt",
    "CenterPoint+EdgeHead": "centerpoint-edgehead_sim-waymo.pt",
    "CornerPoint3D": "cornerpoint3d_sim-waymo.pt",
    "CornerPoint3D-Edge": "cornerpoint3d-edge_sim-waymo.pt",
}
#: the models whose heatmaps the pictures show (one-stage heatmap detectors)
PICTURED = ("CenterPoint", "CornerPoint3D")
#: the pair of the G_cs proportion-difference plot (the paper's figure: SECOND against SECOND + EdgeHead)
GCS_PAIR = ("SECOND", "SECOND+EdgeHead")
TABLE_METRICS = (("bev", "AP_BEV"), ("3d", "AP_3D"), ("cs_bev", "AP_CS-BEV"), ("cs_abs", "AP_CS-ABS"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="demo_out", help="output folder (default demo_out/)")
    parser.add_argument("--target-frames", type=int, default=200,
                        help="frames of the simulated KITTI-like target set (default 200)")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the target set (not a training seed)")
    parser.add_argument("--pictures", type=int, default=3, help="frames to draw (default 3)")
    parser.add_argument("--checkpoints", default="checkpoints", help="folder of the shipped checkpoints")
    parser.add_argument("--skip-models", action="store_true", help="only the evaluator part")


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _evaluator_part(out)
    ckpts = {name: Path(args.checkpoints) / p for name, p in CHECKPOINTS.items()}
    present = {name: p for name, p in ckpts.items() if p.is_file()}
    if args.skip_models:
        pass
    elif not present:
        print(f"\n[2/2] cross-domain part skipped: no shipped checkpoint in {args.checkpoints}/ "
              "(train them with the commands in the README)")
    else:
        for name in sorted(set(ckpts) - set(present), key=list(ckpts).index):
            print(f"\n[2/2] {name}: no checkpoint at {ckpts[name]}; its row is left out")
        _cross_domain_part(out, present, args.target_frames, args.seed, args.pictures)
    print(f"\ndemo done in {time.perf_counter() - t0:.0f} s; outputs in {out}/")
    return 0


def _evaluator_part(out: Path) -> None:
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.evaluate import evaluate_kitti
    from cornerpoint3d.metrics.report import format_table
    from cornerpoint3d.io_utils import atomic_write_json

    print("[1/2] the evaluator on the built-in example (KITTI protocol, Car, G_cs by the paper's equation)")
    cfg = EvalConfig(protocol="kitti", classes=("Car",))
    for name in ("pred_a", "pred_b"):
        result = evaluate_kitti(KITTI_SMALL / "label_2", KITTI_SMALL / name, cfg, KITTI_SMALL / "val.txt")
        print(f"\nresult set {name}:")
        print(format_table(result))
        atomic_write_json(out / f"example_{name}_metrics.json", result.to_json())
    _gcs_comparison(out)


def _gcs_comparison(out: Path) -> None:
    from cornerpoint3d.commands import eval as eval_cli

    png = out / "example_gcs_difference.png"
    parser = argparse.ArgumentParser()
    eval_cli.add_arguments(parser)
    args = parser.parse_args(["compare", str(KITTI_SMALL / "pred_a"), str(KITTI_SMALL / "pred_b"),
                              "--gt", str(KITTI_SMALL / "label_2"), "--split", str(KITTI_SMALL / "val.txt"),
                              "--out", str(png), "--json", str(out / "example_gcs_difference.json")])
    eval_cli.run(args)


def _target_set(out: Path, frames: int, seed: int) -> Path:
    """A simulated KITTI-like target set: all frames in the val split."""
    from cornerpoint3d.sim.generate import generate

    target = out / "sim-kitti"
    print(f"\n[2/2] cross-domain W->K: target = simulated KITTI-like set ({frames} frames, seed {seed}) in {target}")
    generate("kitti", target, frames, seed, 1.0, workers=2, progress=True)
    return target


def _cross_domain_part(out: Path, ckpts: Dict[str, Path], frames: int, seed: int, pictures: int) -> None:

    from cornerpoint3d.engine.distributed import resolve_device
    from cornerpoint3d.engine.inference import load_trained_model
    from cornerpoint3d.engine.target_eval import PREDICTIONS_DIR, TargetRun, evaluate_on_target
    from cornerpoint3d.io_utils import replaced_directory

    target = _target_set(out, frames, seed)
    device = resolve_device("auto")
    rows: List[tuple] = []
    predictions: Dict[str, Path] = {}
    for name, ckpt in ckpts.items():
        t = time.perf_counter()
        model, cfg = load_trained_model(ckpt, device)
        run_dir = out / f"w2k_{ckpt.stem}"
        with replaced_directory(run_dir) as staging:
            summary = evaluate_on_target(model, cfg, TargetRun(data_root=str(target), split="val",
                                                               batch_size=2, num_workers=1), staging, device)
        result = summary["metrics"]
        ap = [result.ap["Car"][m]["R40"]["moderate"] for m, _ in TABLE_METRICS]
        rows.append((name, *ap))
        predictions[name] = run_dir / PREDICTIONS_DIR
        print(f"  {name}: {summary['frames']} frames in {time.perf_counter() - t:.0f} s -> {run_dir}")
        if name in PICTURED:
            _pictures(ckpt, target, out / f"pictures_{ckpt.stem}", pictures)
        del model
    print("\nWaymo -> KITTI (simulated), Car, Moderate, R40, G_cs by the paper's equation, alpha 1")
    header = f"{'model':<22}" + "".join(f"{label:>11}" for _, label in TABLE_METRICS)
    print(header)
    print("-" * len(header))
    for name, *ap in rows:
        print(f"{name:<22}" + "".join(f"{v:>11.2f}" for v in ap))
    if all(name in predictions for name in GCS_PAIR):
        _gcs_pair_plot(out, [predictions[n] for n in GCS_PAIR])


def _gcs_pair_plot(out: Path, runs: List[Path]) -> None:
    """The paper's proportion-difference plot of G_cs, SECOND + EdgeHead against SECOND, on the
    ground truth ``test`` evaluated (its ``ground_truth/`` folder)."""
    from cornerpoint3d.engine.target_eval import GROUND_TRUTH_DIR
    from cornerpoint3d.commands import eval as eval_cli

    png = out / "w2k_gcs_second_vs_second-edgehead.png"
    parser = argparse.ArgumentParser()
    eval_cli.add_arguments(parser)
    print(f"\nG_cs proportion difference, {GCS_PAIR[1]} minus {GCS_PAIR[0]} (matched cars) -> {png}")
    eval_cli.run(parser.parse_args(["compare", str(runs[0]), str(runs[1]), "--gt",
                                    str(runs[0].parent / GROUND_TRUTH_DIR), "--classes", "Car",
                                    "--name-a", GCS_PAIR[0], "--name-b", GCS_PAIR[1], "--out", str(png),
                                    "--json", str(png.with_suffix(".json"))]))


def _pictures(ckpt: Path, target: Path, out: Path, count: int) -> None:
    from cornerpoint3d.commands import viz as viz_cli

    ids = sorted(p.stem for p in (target / "training" / "velodyne").glob("*.bin"))[:count]
    if not ids:
        raise InputError("target set has no frames", target)
    parser = argparse.ArgumentParser()
    viz_cli.add_arguments(parser)
    viz_cli.run(parser.parse_args(["--data", str(target), "--frames", ",".join(ids), "--ckpt", str(ckpt),
                                   "--heatmap", "--out", str(out)]))
