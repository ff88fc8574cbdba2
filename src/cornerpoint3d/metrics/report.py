"""Readable renderings of an :class:`~cornerpoint3d.metrics.evaluate.EvalResult`: a text table and Markdown."""

from __future__ import annotations

from typing import List

from cornerpoint3d.metrics.evaluate import EvalResult

METRIC_LABELS = {"bev": "AP_BEV", "3d": "AP_3D", "cs_bev": "AP_CS-BEV", "cs_abs": "AP_CS-ABS"}


def _header(result: EvalResult) -> str:
    gate = "" if result.cs_gate_3d_iou is None else f", CS match gate 3D IoU > {result.cs_gate_3d_iou:g}"
    return (f"protocol {result.protocol}, G_cs definition {result.cs_definition}, alpha {result.alpha:g}"
            f"{gate}, {result.num_frames} frames")


def format_table(result: EvalResult) -> str:
    """A fixed-width text table: one block per class, R40 then R11 per level."""
    lv = result.levels
    w = max(9, max(len(x) for x in lv) + 1)
    lines: List[str] = [_header(result)]
    for cls, by_metric in result.ap.items():
        counts = ", ".join(f"{k} {v}" for k, v in result.num_gt[cls].items())
        lines.append("")
        lines.append(f"{cls}  (valid GT: {counts})")
        head = f"{'metric':<10} {'thr':>5} | " + "".join(f"{x:>{w}}" for x in lv) + " | " + \
            "".join(f"{x:>{w}}" for x in lv)
        lines.append(f"{'':<10} {'':>5} | {'R40':<{w * len(lv)}} | R11")
        lines.append(head)
        lines.append("-" * len(head))
        for m, by_s in by_metric.items():
            r40 = "".join(f"{by_s['R40'][x]:>{w}.2f}" for x in lv)
            r11 = "".join(f"{by_s['R11'][x]:>{w}.2f}" for x in lv)
            lines.append(f"{METRIC_LABELS.get(m, m):<10} {result.thresholds[cls][m]:>5.2f} | {r40} | {r11}")
    return "\n".join(lines) + "\n"


def format_markdown(result: EvalResult) -> str:
    """Markdown: one table per class with a row per metric and recall sampling."""
    lv = result.levels
    out: List[str] = [f"Evaluation: {_header(result)}.", ""]
    for cls, by_metric in result.ap.items():
        out.append(f"### {cls}")
        out.append("")
        out.append("| metric | threshold | sampling | " + " | ".join(lv) + " |")
        out.append("|---|---|---|" + "---|" * len(lv))
        for m, by_s in by_metric.items():
            for s in ("R40", "R11"):
                vals = " | ".join(f"{by_s[s][x]:.2f}" for x in lv)
                out.append(f"| {METRIC_LABELS.get(m, m)} | {result.thresholds[cls][m]:.2f} | {s} | {vals} |")
        out.append("")
        out.append("Valid GT: " + ", ".join(f"{k} {v}" for k, v in result.num_gt[cls].items()) + ".")
        out.append("")
    return "\n".join(out)
