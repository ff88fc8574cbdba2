"""``cornerpoint3d eval``: AP_BEV, AP_3D, AP_CS-BEV, AP_CS-ABS of KITTI-format results; G_cs comparison.

Three forms::

    cornerpoint3d eval --gt LABEL_DIR --pred RESULT_DIR [--split FILE|all] [--protocol kitti|overall]
                       [--classes Car,...] [--metrics bev,3d,cs_bev,cs_abs]
                       [--cs-definition paper|released] [--alpha A] [--threshold [CLASS:]METRIC=V ...]
                       [--bootstrap N [--seed S]] [--json OUT] [--markdown OUT]
    cornerpoint3d eval compare A B --gt LABEL_DIR [--split FILE|all] [--out PNG] [--hist PNG] [--json OUT]
                               [--name-a NAME] [--name-b NAME] [--bins N] [--interval LO,HI]
                               [--iou-gate V] [--min-score S] [--normalize interval|all]
                               [--bootstrap N [--seed S]]
    cornerpoint3d eval oracle --gt LABEL_DIR --pred RESULT_DIR [--split FILE|all] [--protocol kitti|overall]
                              [--classes Car,...] [--metrics ...] [--iou-gate V] [--bootstrap N [--seed S]]
                              [--json OUT]

``oracle`` says where the AP is lost: each detection matched to a label (BEV IoU above
``--iou-gate``, default 0.3) takes its label's BEV centre, elevation, size or heading, one part
at a time, and the set is evaluated again (``metrics.oracle``); the ceiling is the labels as
detections. With ``--bootstrap N`` each gain carries its paired interval over the frames.
``compare`` draws the paper's G_cs proportion difference ``P_B - P_A`` of two
result directories. ``--bootstrap N`` adds 95 % bootstrap intervals over the frames
(``metrics.bootstrap``): of every AP, or (compare) of ``AP_B - AP_A`` on the same frames,
marking a difference whose interval contains 0 as within the noise. Nothing here imports torch.
"""

from __future__ import annotations

import argparse
from typing import Dict, List, Optional, Tuple

from cornerpoint3d.commands.arg_types import non_negative_float, positive_int


_METRICS = ("bev", "3d", "cs_bev", "cs_abs")


def _csv(text: str) -> List[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return items


def _metrics(text: str) -> List[str]:
    items = _csv(text)
    bad = [m for m in items if m not in _METRICS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown metric(s) {', '.join(bad)}; choose from {', '.join(_METRICS)}")
    return items


def _threshold(text: str) -> Tuple[str, Optional[str], float]:
    """``METRIC=V``, ``CLASS:METRIC=V`` or ``METRIC:CLASS=V``."""
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected [CLASS:]METRIC=VALUE, got {text!r}")
    first, _, second = key.partition(":")
    if first in _METRICS:
        metric, cls = first, second
    elif second in _METRICS:
        metric, cls = second, first
    else:
        raise argparse.ArgumentTypeError(f"no metric in {key!r}; choose from {', '.join(_METRICS)}")
    if ":" in key and not cls:
        raise argparse.ArgumentTypeError(f"empty class name in {key!r}")
    return metric, (cls or None), non_negative_float(value)


def _gate(text: str):
    if text in ("auto", "none"):
        return None if text == "none" else "auto"
    return non_negative_float(text)


def _interval(text: str) -> Tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected LO,HI, got {text!r}")
    lo, hi = non_negative_float(parts[0]), non_negative_float(parts[1])
    if hi <= lo:
        raise argparse.ArgumentTypeError(f"need HI > LO, got {text!r}")
    return lo, hi




def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = __doc__
    parser.add_argument("action", nargs="?", choices=["compare", "oracle"],
                        help="'compare A B': G_cs proportion difference of two result dirs; 'oracle': the AP "
                             "each part of the boxes costs (omit to evaluate)")
    parser.add_argument("runs", nargs="*", metavar="RESULT_DIR", help="(compare) result directories A and B")
    parser.add_argument("--gt", required=True, metavar="LABEL_DIR", help="KITTI label directory (label_2)")
    parser.add_argument("--pred", metavar="RESULT_DIR", help="KITTI result directory (16 columns, score last)")
    parser.add_argument("--split", metavar="FILE", help="frame ids, one per line, or all: every GT file (the "
                                                         "default)")
    parser.add_argument("--protocol", choices=["kitti", "overall"], default="kitti",
                        help="kitti: easy/moderate/hard; overall: no difficulty, range bands (default kitti)")
    parser.add_argument("--classes", type=_csv, default=None,
                        help="comma-separated classes (default: those of Car,Pedestrian,Cyclist the predictions "
                             "hold, else every predicted class; compare: Car)")
    parser.add_argument("--metrics", type=_metrics, default=list(_METRICS),
                        help="comma-separated metrics from bev,3d,cs_bev,cs_abs (default all)")
    parser.add_argument("--cs-definition", choices=["paper", "released"], default="paper",
                        help="G_cs: the paper's equation (default) or the authors' released code")
    parser.add_argument("--alpha", type=non_negative_float, default=1.0, help="CS penalty ratio alpha (default 1)")
    parser.add_argument("--threshold", type=_threshold, action="append", default=[], metavar="[CLASS:]METRIC=V",
                        help="override a match threshold, e.g. cs_abs=0.6 or Car:bev=0.5 (repeatable)")
    parser.add_argument("--cs-gate-3d-iou", type=_gate, default="auto", metavar="auto|none|V",
                        help="extra CS match gate on 3D IoU (auto: 0.5 for released, none for paper)")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON")
    parser.add_argument("--markdown", metavar="OUT", help="(evaluate) write the results as Markdown")
    parser.add_argument("--out", metavar="PNG", help="(compare) write the proportion-difference plot")
    parser.add_argument("--hist", metavar="PNG", help="(compare) write the G_cs histograms of A and B")
    parser.add_argument("--bins", type=positive_int, default=20, help="(compare) sub-intervals (default 20)")
    parser.add_argument("--interval", type=_interval, default=(0.0, 2.0), metavar="LO,HI",
                        help="(compare) G_cs interval in metres (default 0,2)")
    parser.add_argument("--iou-gate", type=non_negative_float, default=None,
                        help="(compare, oracle) BEV IoU a GT's best detection must exceed (default 0.5; "
                             "oracle: 0.3)")
    parser.add_argument("--min-score", type=float, default=0.0,
                        help="(compare) ignore detections scoring below it (default 0)")
    parser.add_argument("--name-a", metavar="NAME", default=None,
                        help="(compare) name of A in the pictures and the printout (default: its folder name)")
    parser.add_argument("--name-b", metavar="NAME", default=None, help="(compare) name of B (as --name-a)")
    parser.add_argument("--normalize", choices=["interval", "all"], default="interval",
                        help="(compare) proportions of the pairs inside the interval (default) or of all")
    parser.add_argument("--bootstrap", type=int, default=0, metavar="N",
                        help="95 %% bootstrap intervals over frames from N replicates (default 0: none); "
                             "compare: of AP_B - AP_A, oracle: of each gain, paired")
    parser.add_argument("--seed", type=int, default=0, help="(--bootstrap) seed of the frame draws (default 0)")
    parser.set_defaults(_eval_parser=parser)


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.io_utils import check_output_file

    parser: argparse.ArgumentParser = args._eval_parser
    for flag in ("json", "markdown", "out", "hist"):
        check_output_file(getattr(args, flag), f"--{flag}")
    if args.action == "compare":
        if len(args.runs) != 2:
            parser.error("compare needs exactly two result directories: compare A B")
        if args.pred:
            parser.error("compare takes the result directories as A B, not --pred")
        return _run_compare(args)
    if args.bootstrap and args.bootstrap < 2:
        parser.error("--bootstrap needs at least 2 replicates")
    if args.runs:
        parser.error(f"unexpected argument(s): {' '.join(args.runs)}")
    if not args.pred:
        parser.error("--pred RESULT_DIR is required")
    if args.action == "oracle":
        if args.markdown:
            parser.error("--markdown is for the evaluation; oracle writes --json")
        return _run_oracle(args)
    return _run_eval(args)


def _require_ground_truth(counts: Dict[str, int], gt: str) -> None:
    """Refuse an evaluation in which no evaluated class has a ground-truth object: its APs would
    all be 0 (labels with another naming, e.g. Waymo's ``Vehicle``, are counted under no class)."""
    from cornerpoint3d.errors import InputError

    if counts and not any(counts.values()):
        raise InputError(f"no ground-truth object of {', '.join(counts)} in the evaluated frames, so every AP "
                         f"would be 0; the labels must use KITTI's class names (--classes picks the classes)", gt)


def _eval_config(args: argparse.Namespace, frames=None):
    """The evaluation settings of ``args``; without ``--classes``, the classes the predictions of
    ``frames`` hold (``metrics.label_names.default_classes``)."""
    from cornerpoint3d.metrics.config import DEFAULT_CLASSES, EvalConfig, MatchThresholds
    from cornerpoint3d.metrics.label_names import default_classes

    thresholds = MatchThresholds()
    for metric, cls, value in args.threshold:
        thresholds.set(metric, value, cls)
    classes = args.classes or (default_classes(frames.det.name) if frames is not None else DEFAULT_CLASSES)
    return EvalConfig(protocol=args.protocol, classes=tuple(classes),
                      metrics=tuple(dict.fromkeys(args.metrics)), cs_definition=args.cs_definition,
                      alpha=args.alpha, thresholds=thresholds, cs_gate_3d_iou=args.cs_gate_3d_iou)


def _print_intervals(table, title: str, differences: bool) -> None:
    from cornerpoint3d.metrics.report import METRIC_LABELS

    print(title)
    for cls, by_metric in table.items():
        for m, by_s in by_metric.items():
            cells = []
            for level, iv in by_s["R40"].items():
                noise = " (within noise)" if differences and iv.contains_zero else ""
                cells.append(f"{level} {iv.value:+.2f} [{iv.low:+.2f}, {iv.high:+.2f}]{noise}" if differences
                             else f"{level} {iv.value:.2f} [{iv.low:.2f}, {iv.high:.2f}]")
            print(f"  {cls} {METRIC_LABELS.get(m, m)}: " + "; ".join(cells))


def _bootstrap_json(table, args: argparse.Namespace) -> dict:
    from cornerpoint3d.metrics.bootstrap import interval_table_json

    return {"replicates": args.bootstrap, "seed": args.seed, "confidence": 0.95, "unit": "frames",
            "intervals": interval_table_json(table)}


def _run_eval(args: argparse.Namespace) -> int:
    from cornerpoint3d.io_utils import atomic_write_json, atomic_write_text
    from cornerpoint3d.metrics.evaluate import evaluate_frameset
    from cornerpoint3d.metrics.loading import load_frameset
    from cornerpoint3d.metrics.report import format_markdown, format_table

    frames = load_frameset(args.gt, args.pred, args.split)
    config = _eval_config(args, frames)
    result = evaluate_frameset(frames, config)
    _require_ground_truth({cls: max(levels.values(), default=0) for cls, levels in result.num_gt.items()}, args.gt)
    print(format_table(result), end="")
    report = result.to_json()
    if args.bootstrap:
        from cornerpoint3d.metrics.bootstrap import bootstrap_ap

        table = bootstrap_ap(frames, config, args.bootstrap, args.seed)
        _print_intervals(table, f"\n95 % bootstrap intervals (R40) over {result.num_frames} frames, "
                                f"{args.bootstrap} replicates:", differences=False)
        report["bootstrap"] = _bootstrap_json(table, args)
    if args.json:
        atomic_write_json(args.json, report)
    if args.markdown:
        atomic_write_text(args.markdown, format_markdown(result))
    return 0


def _run_compare(args: argparse.Namespace) -> int:
    from cornerpoint3d.io_utils import atomic_write_json
    from cornerpoint3d.metrics.compare import compare_results, run_names

    classes = args.classes or ["Car"]
    run_a, run_b = args.runs
    name_a, name_b = run_names(run_a, run_b, args.name_a, args.name_b)
    gate = 0.5 if args.iou_gate is None else args.iou_gate
    comparison = compare_results(args.gt, run_a, run_b, args.split, classes, args.cs_definition, gate,
                                 args.min_score, args.bins, args.interval, args.normalize)
    _require_ground_truth({cls: c.num_gt for cls, c in comparison.classes.items()}, args.gt)
    report = {"cs_definition": args.cs_definition, "iou_gate": gate, "min_score": args.min_score,
              "interval": list(args.interval), "bins": args.bins, "a": str(run_a), "b": str(run_b),
              "name_a": name_a, "name_b": name_b,
              "classes": {cls: c.to_json() for cls, c in comparison.classes.items()}}
    for cls, c in comparison.classes.items():
        pd = c.difference
        print(f"{cls}: {c.num_gt} GT; matched pairs (BEV IoU > {gate:g}): A = {name_a} {len(c.gaps_a)}, "
              f"B = {name_b} {len(c.gaps_b)}")
        print(f"  G_cs ({args.cs_definition}) median: A {report['classes'][cls]['a']['median']}, "
              f"B {report['classes'][cls]['b']['median']}")
        print(f"  {'bin (m)':<14}{'P_A %':>8}{'P_B %':>8}{'B-A %':>8}")
        for i in range(len(pd.diff)):
            print(f"  {pd.edges[i]:5.2f}-{pd.edges[i + 1]:<8.2f}{pd.p_a[i] * 100:8.2f}{pd.p_b[i] * 100:8.2f}"
                  f"{pd.diff[i] * 100:8.2f}")
    first_cls = next(iter(comparison.classes), None)
    if args.out and first_cls is not None:
        from cornerpoint3d.viz.gcs_plots import plot_proportion_difference

        plot_proportion_difference(comparison.classes[first_cls].difference, args.out, label_a=name_a,
                                   label_b=name_b, title=f"{first_cls}: P_B - P_A of G_cs ({args.cs_definition}); "
                                                         f"A = {name_a}, B = {name_b}")
    if args.hist and first_cls is not None:
        from cornerpoint3d.viz.gcs_plots import plot_gap_histograms

        first = comparison.classes[first_cls]
        plot_gap_histograms([first.gaps_a, first.gaps_b], [f"A = {name_a}", f"B = {name_b}"], args.hist, args.bins,
                            args.interval, title=f"{first_cls}: G_cs ({args.cs_definition}) of matched pairs")
    if args.bootstrap:
        from cornerpoint3d.metrics.bootstrap import bootstrap_difference

        config = _eval_config(argparse.Namespace(**{**vars(args), "classes": classes}))
        table = bootstrap_difference(comparison.frames_a, comparison.frames_b, config, args.bootstrap, args.seed)
        _print_intervals(table, f"\nAP_B - AP_A (R40, B = {name_b}, A = {name_a}) with 95 % paired bootstrap "
                                f"intervals over {len(comparison.frame_ids)} frames, {args.bootstrap} replicates:",
                         differences=True)
        report["ap_difference"] = _bootstrap_json(table, args)
    if args.json:
        atomic_write_json(args.json, report)
    return 0


#: how the oracle's variants read in the printout (``metrics.oracle.PARTS``, then all of them)
_ORACLE_ROWS = {"as_detected": "nothing (as detected)", "bev_centre": "BEV centre", "elevation": "elevation",
                "size": "size", "heading": "heading", "all": "every part"}


def _run_oracle(args: argparse.Namespace) -> int:
    import dataclasses

    from cornerpoint3d.io_utils import atomic_write_json
    from cornerpoint3d.metrics.loading import load_frameset
    from cornerpoint3d.metrics.oracle import DEFAULT_GATE, ceiling_aps, oracle_aps, oracle_framesets
    from cornerpoint3d.metrics.report import METRIC_LABELS

    frames = load_frameset(args.gt, args.pred, args.split)
    config = _eval_config(args, frames)
    level = "moderate" if args.protocol == "kitti" else "overall"
    gate = DEFAULT_GATE if args.iou_gate is None else args.iou_gate
    report = {"protocol": args.protocol, "level": level, "sampling": "R40", "iou_gate": gate,
              "cs_definition": args.cs_definition, "frames": len(frames.frame_ids), "classes": {}}
    found = {}
    for cls in config.classes:
        out = oracle_aps(frames, config, cls, level, "R40", gate)
        found[cls] = out["labels"]
        if not out["labels"]:
            continue
        entry = {"labels": out["labels"], "matched": out["matched"], "ap": out["ap"],
                 "ceiling": ceiling_aps(frames, config, cls, level, "R40")}
        gains = {}
        if args.bootstrap:
            from cornerpoint3d.metrics.bootstrap import bootstrap_difference

            one = dataclasses.replace(config, classes=(cls,))
            variants, _ = oracle_framesets(frames, cls, config.cs_definition, gate)
            for part, fs in variants.items():
                if part != "as_detected":
                    table = bootstrap_difference(variants["as_detected"], fs, one, args.bootstrap, args.seed,
                                                 levels=[level])
                    gains[part] = {m: table[cls][m]["R40"][level] for m in config.metrics}
            entry["gain_intervals"] = {"replicates": args.bootstrap, "seed": args.seed, "confidence": 0.95,
                                       "unit": "frames", "parts": {p: {m: {"value": round(iv.value, 4),
                                                                           "low": round(iv.low, 4),
                                                                           "high": round(iv.high, 4)}
                                                                       for m, iv in by_m.items()}
                                                                   for p, by_m in gains.items()}}
        report["classes"][cls] = entry
        _print_oracle(cls, args.protocol, level, gate, entry, gains, [METRIC_LABELS.get(m, m) for m in config.metrics],
                      config.metrics)
    _require_ground_truth(found, args.gt)
    if args.json:
        atomic_write_json(args.json, report)
    return 0


def _print_oracle(cls: str, protocol: str, level: str, gate: float, entry: dict, gains: dict,
                  labels: List[str], metrics) -> None:
    print(f"{cls} ({protocol} protocol, {level}, R40): {entry['labels']} labels, {entry['matched']} of them matched "
          f"by a detection (BEV IoU > {gate:g}). AP, and its gain, with each matched detection given its label's:")
    base = entry["ap"]["as_detected"]
    rows = []
    for part, name in _ORACLE_ROWS.items():
        cells = []
        for m in metrics:
            ap = entry["ap"][part][m]
            if part == "as_detected":
                cells.append(f"{ap:.2f}")
            elif part in gains:
                iv = gains[part][m]
                cells.append(f"{ap:.2f} {iv.value:+.2f} [{iv.low:+.2f}, {iv.high:+.2f}]")
            else:
                cells.append(f"{ap:.2f} {ap - base[m]:+.2f}")
        rows.append((name, cells))
    rows.append(("ceiling (the labels)", [f"{entry['ceiling'][m]:.2f}" for m in metrics]))
    width = max(len(c) for _, cells in rows for c in cells + labels) + 3
    print(f"  {'':<22}" + "".join(f"{name:>{width}}" for name in labels))
    for name, cells in rows:
        print(f"  {name:<22}" + "".join(f"{c:>{width}}" for c in cells))
    if gains:
        print(f"  (gain [95 % paired bootstrap interval over the frames])")
