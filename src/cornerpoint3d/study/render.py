"""A study report as text: Markdown, CSV, HTML and the blocks of a Markdown page, from :func:`report.build_report`'s data.

The report is plain data (``report.json``); everything here only formats it. Tables share
their text cells (:func:`table_rows`, :func:`error_rows`, :func:`sweep_rows`) across
Markdown, CSV and HTML, so the formats cannot disagree. :func:`write_report` builds the
report and writes the whole folder.
"""

from __future__ import annotations

import csv
import html
import io
import re
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.report import HOLDS, NOISE, OPPOSITE, build_report, rows_by
from cornerpoint3d.study.spec import METRIC_NAMES, StudySpec


def partial_line(report: Dict[str, Any]) -> Optional[str]:
    """The sentence a partial report opens with (``None`` for a complete one)."""
    left = report.get("left_out")
    if not left:
        return None
    runs = sorted({e["run"] for e in left})
    return (f"Partial report: {len(left)} table rows are not here yet ({len(runs)} runs not trained or tested: "
            f"{', '.join(runs)}); the comparison counts cover the rows that are.")



def training_line(report: Dict[str, Any]) -> Optional[str]:
    """The sentence on what training the report's models took (``None`` without the record)."""
    training = report.get("training")
    if not training or not training["runs"]:
        return None
    runs, unrecorded = len(training["runs"]), training["unrecorded"]
    which = f"{runs} trained models, " if not unrecorded else \
        f"{runs} trained models; the {runs - len(unrecorded)} with a recorded time took "
    line = (f"Training: {which}{training['total_seconds'] / 3600:.1f} h of run time in all (each run's own wall "
            f"time, recorded at export; runs trained side by side overlap)")
    if unrecorded:
        line += f"; no time recorded for {', '.join(unrecorded)} (released before the note kept it)"
    return line + "."


def _fmt(cell: Optional[Dict[str, float]], signed: bool = False) -> str:
    if cell is None:
        return ""
    v = f"{cell['value']:+.1f}" if signed else f"{cell['value']:.1f}"
    lo, hi = (f"{cell['low']:+.1f}", f"{cell['high']:+.1f}") if signed else (f"{cell['low']:.1f}", f"{cell['high']:.1f}")
    return f"{v} [{lo}, {hi}]"


def _seed_spread(row: Dict[str, Any], metric: str) -> str:
    """`` seeds 3: 40.1-44.0`` for a row of several training seeds (their min and max), else ``""``."""
    seeds = row.get("seeds")
    if not seeds:
        return ""
    return f" seeds {len(seeds['runs'])}: {seeds['min'][metric]:.1f}-{seeds['max'][metric]:.1f}"


def table_rows(table: Dict[str, Any]) -> List[List[str]]:
    """Header + rows of one table as text cells (Markdown, CSV and HTML share them).

    A row shows each AP with its interval and the paper's value (a row of several training
    seeds: their mean, its frame interval, then the seeds' min-max); a compared row is followed
    by its paired difference to the baseline (the paper's difference and relative
    improvement beside) and the change of the median G_cs of matched cars.
    """
    lines = [["model"] + [METRIC_NAMES[m] for m in table["metrics"]] + ["median G_cs (m)"]]
    for row in table["rows"]:
        cells = [row["label"]]
        for m in table["metrics"]:
            p = row["paper"].get(m)
            cells.append(_fmt(row["sim"][m]) + _seed_spread(row, m) + ("" if p is None else f" (paper {p:.1f})"))
        g = row.get("gcs", {})
        cells.append("" if row["gcs_median"] is None else f"{row['gcs_median']:.3f}")
        lines.append(cells)
        if "difference" in row:
            diff = [f"  diff vs {row['baseline_label']} (paired)"]
            for m in table["metrics"]:
                d = row["difference"][m]
                cell = _fmt(d, signed=True) + (" noise" if d["within_noise"] else "")
                paper_base = rows_by(table["rows"], row["baseline"])["paper"].get(m)
                if m in row["paper"] and paper_base is not None:
                    imp = row["paper_improvement_percent"].get(m)
                    cell += f" (paper {row['paper'][m] - paper_base:+.1f}" + (
                        f", {imp:+.0f} %)" if imp is not None else ")")
                diff.append(cell)
            if g.get("median_a") is not None and g.get("median_b") is not None:
                diff.append(f"{g['median_a']:.3f} -> {g['median_b']:.3f}")
            else:
                diff.append("")
            lines.append(diff)
    return lines


#: the matched cars' error columns: key of ``row["errors"]`` (``metrics.pair_errors.error_summary``), header, format
_ERROR_COLUMNS = (("matched_share", "share of labels", lambda v: f"{100 * v:.0f} %"),
                  ("centre_median", "centre error median (m)", "{:.3f}".format),
                  ("heading_median_deg", "heading error median (deg)", "{:.1f}".format),
                  ("heading_p90_deg", "heading error p90 (deg)", "{:.1f}".format),
                  ("flipped_share", "facing backwards", lambda v: f"{100 * v:.1f} %"),
                  ("length_mean", "length error mean (m)", "{:+.3f}".format),
                  ("width_mean", "width error mean (m)", "{:+.3f}".format),
                  ("sight_centre_median", "centre error along sight median (m)", "{:+.3f}".format),
                  ("near_surface_median", "near-surface error along sight median (m)", "{:+.3f}".format))


#: the sentence above each table's error breakdown
ERRORS_CAPTION = ("Where the boxes differ: the cars each model matches (best BEV IoU > 0.5 with a label) and their "
                  "errors (heading folded to [0, 90] deg, as BEV IoU sees it; along the line of sight, + where the "
                  "detection lies farther)")


def error_rows(table: Dict[str, Any]) -> Optional[List[List[str]]]:
    """Header + one row per model: the errors of its matched cars (best BEV IoU > 0.5), or
    ``None`` when the table's rows carry none."""
    rows = [row for row in table["rows"] if row.get("errors")]
    if not rows:
        return None
    lines = [["model", "matched cars"] + [head for _, head, _ in _ERROR_COLUMNS]]
    for row in rows:
        e = row["errors"]
        lines.append([row["label"], str(e["pairs"])]
                     + ["" if e.get(key) is None else fmt(e[key]) for key, _, fmt in _ERROR_COLUMNS])
    return lines


def has_opposite_claim(table: Dict[str, Any]) -> bool:
    return any(outcome == OPPOSITE for row in table["rows"] for outcome in row.get("claims", {}).values())


def resolution(table: Dict[str, Any]) -> Optional[tuple]:
    """(smallest, largest, median) half-width of the table's paired difference intervals, or ``None``."""
    import statistics

    half = [(d["high"] - d["low"]) / 2 for row in table["rows"] for d in row.get("difference", {}).values()]
    return (min(half), max(half), statistics.median(half)) if half else None


def is_real(table: Dict[str, Any]) -> bool:
    """Whether a table's (or heatmap's) target is a real dataset (``target_data``; a report without it: simulated)."""
    return table.get("target_data") == "real"


def measured_word(table: Dict[str, Any]) -> str:
    """What a table's measured APs are called: ``real`` on a real target, ``sim`` on a simulated one."""
    return "real" if is_real(table) else "sim"


def compared_on(report: Dict[str, Any]) -> str:
    """Where the report's comparisons are measured: on the simulator, the real data or both."""
    real = [is_real(t) for t in report["tables"]]
    if real and all(real):
        return "on the real data"
    return "on the simulator and the real data" if any(real) else "on the simulator"


def claim_lines(report: Dict[str, Any]) -> List[str]:
    """One line per paper comparison: table, rows, metric, paper's sign, outcome."""
    lines = []
    for t in report["tables"]:
        for row in t["rows"]:
            for m, outcome in row.get("claims", {}).items():
                paper = row["paper"][m] - rows_by(t["rows"], row["baseline"])["paper"][m]
                d = row["difference"][m]
                lines.append(f"{t['name']}: {row['label']} vs {row['baseline_label']}, {METRIC_NAMES[m]}: paper "
                             f"{paper:+.1f}, {measured_word(t)} {d['value']:+.1f} [{d['low']:+.1f}, "
                             f"{d['high']:+.1f}] -> {outcome}")
    return lines


def summary_line(report: Dict[str, Any]) -> str:
    c = report["claims"]
    total = sum(c.values())
    return (f"The paper's comparisons {compared_on(report)}: {c[HOLDS]} of {total} hold (same sign, beyond the "
            f"noise), "
            f"{c[NOISE]} within the noise, {c[OPPOSITE]} the other way.")


def _markdown_table(rows: List[List[str]]) -> List[str]:
    return ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])] + ["| " + " | ".join(r) + " |"
                                                                           for r in rows[1:]]


def _table_markdown(t: Dict[str, Any], heading: str, figures: bool, errors: bool = True) -> List[str]:
    level = "Moderate" if t["level"] == "moderate" else t["level"]
    out = [f"{heading} {t['title']}", "",
           f"Target {t['target']} ({'real data, ' if is_real(t) else ''}{t['protocol']} protocol, {level}, R40, Car, "
           f"alpha {t['alpha']:g}); {measured_word(t)}: AP [95 % bootstrap interval over {t['rows'][0]['frames']} "
           f"frames, {t['replicates']} replicates]; paper: the paper's real-data AP.", ""]
    out += _markdown_table(table_rows(t))
    res = resolution(t)
    if res is not None:
        out += ["", f"Resolution: the paired 95 % intervals of this table are +-{res[0]:.1f} to +-{res[1]:.1f} AP "
                    f"wide (median +-{res[2]:.1f}); a smaller difference cannot be told from the noise of "
                    f"{t['rows'][0]['frames']} target frames."]
    err = error_rows(t) if errors else None
    if err is not None:
        out += ["", f"{ERRORS_CAPTION}:", ""] + _markdown_table(err)
    out.append("")
    if figures:
        figs = [row["gcs"]["figure"] for row in t["rows"] if row.get("gcs", {}).get("figure")]
        out += [f"![G_cs proportion difference]({f})" for f in figs] + [""]
        if t.get("pr_figure"):
            out += [f"![precision-recall]({t['pr_figure']})", ""]
    return out


def _sweep_markdown(sw: Dict[str, Any], heading: str, figures: bool) -> List[str]:
    rows = sweep_rows(sw)
    out = [f"{heading} {sw['title']}", "", f"AP (R40, Car, alpha {sw['alpha']:g}) [95 % bootstrap interval] against "
                                           f"{sw['parameter']}.", ""] + _markdown_table(rows)
    if figures and sw.get("figure"):
        out += ["", f"![{sw['title']}]({sw['figure']})"]
    return out + [""]


def to_markdown(report: Dict[str, Any]) -> str:
    out = [f"# Study {report['study']}", "", report["description"], ""]
    if partial_line(report):
        out += [partial_line(report), ""]
    if sum(report["claims"].values()):
        out += [summary_line(report), ""]
    if training_line(report):
        out += [training_line(report), ""]
    for t in report["tables"]:
        out += _table_markdown(t, "##", figures=True)
    for sw in report.get("sweeps", []):
        out += _sweep_markdown(sw, "##", figures=True)
    for h in report.get("heatmaps", []):
        out += [f"## {h['title']}", "", f"Target {h['target']}{' (real data)' if is_real(h) else ''}, frames "
                f"{', '.join(h['frames'])}: one column per model.",
                "", "| frame | " + " | ".join(r["label"] for r in h["runs"]) + " |",
                "|" + "---|" * (1 + len(h["runs"]))]
        out += [f"| {fid} | " + " | ".join(f"![{r['label']}]({r['pictures'][i]})" for r in h["runs"]) + " |"
                for i, fid in enumerate(h["frames"])]
        out.append("")
    for g in report.get("gcs_panels", []):
        out += [f"## {g['title']}", "", panels_caption(g), ""]
        if g.get("figure"):
            out += [f"![{g['title']}]({g['figure']})", ""]
    if any(t["rows"] for t in report["tables"]):
        out += [f"## The paper's comparisons {compared_on(report)}", ""] + [f"- {line}"
                                                                             for line in claim_lines(report)]
    return "\n".join(out) + "\n"


def panels_caption(panels: Dict[str, Any]) -> str:
    """What each panel of a G_cs figure compares, and the panels left out."""
    text = "P_B - P_A of the matched cars' G_cs over [0, 2] m (positive on the left: B's closer surfaces are " \
           "nearer their labels): " + "; ".join(f"({chr(ord('a') + k)}) {p['title']}"
                                                for k, p in enumerate(panels["panels"])) + "."
    if panels["missing"]:
        text += f" Not drawn (row not tested, or no matched pairs): {', '.join(panels['missing'])}."
    return text


def _readme_table(t: Dict[str, Any]) -> List[str]:
    """One table as the generated blocks show it (``####`` heading, no pictures); the matched
    cars' errors only where they explain something: under a table whose comparison goes the
    other way."""
    return _table_markdown(t, "####", figures=False, errors=has_opposite_claim(t))


def _opening(report: Dict[str, Any]) -> List[str]:
    """The lines both kinds of block open with: the partial-report note and the claim count."""
    out = [partial_line(report), ""] if partial_line(report) else []
    if sum(report["claims"].values()):
        out += [summary_line(report), ""]
    return out


def readme_section(report: Dict[str, Any]) -> str:
    """The report's tables, sweeps and claim list for a Markdown page (``####`` headings, no
    pictures: those stay in the report folder's ``index.html``)."""
    out = _opening(report)
    if training_line(report):
        out += [training_line(report), ""]
    for t in report["tables"]:
        out += _readme_table(t)
    for sw in report.get("sweeps", []):
        out += _sweep_markdown(sw, "####", figures=False)
    if any(t["rows"] for t in report["tables"]):
        out += [f"The paper's comparisons {compared_on(report)}:", ""] + [f"- {line}" for line in claim_lines(report)]
    return "\n".join(out).rstrip() + "\n"


def headline_section(report: Dict[str, Any], tables: Sequence[str]) -> str:
    """The claim count and the named tables, in the given order, for a front page.

    Each part is the same text :func:`readme_section` writes for it (the same lines, whole
    tables), so a headline block is a verbatim subset of the full block of the same report.

    Raises:
        InputError: a name is not one of the report's tables.
    """
    by_name = {t["name"]: t for t in report["tables"]}
    unknown = [name for name in tables if name not in by_name]
    if unknown:
        raise InputError(f"study {report['study']} has no table {', '.join(unknown)} "
                         f"(its tables: {', '.join(by_name)})")
    out = _opening(report)
    for name in tables:
        out += _readme_table(by_name[name])
    return "\n".join(out).rstrip() + "\n"


#: what every begin marker line says after its study (and the headline's tables)
_GENERATED = "generated by `cornerpoint3d study report --readme`, do not edit"


def _markers(study: str) -> tuple:
    """The begin and end lines of a study's full block."""
    return f"<!-- study report {study}: {_GENERATED} -->", f"<!-- end of study report {study} -->"


def headline_markers(study: str, tables: Sequence[str]) -> tuple:
    """The begin and end lines of a headline block showing ``tables`` (table names of the spec)."""
    return (f"<!-- study headline {study}: tables {' '.join(tables)}; {_GENERATED} -->",
            f"<!-- end of study headline {study} -->")


def _blocks_pattern(study: str) -> re.Pattern:
    """A study's blocks: begin line, body, end line of the same kind (``report`` or ``headline``)."""
    s = re.escape(study)
    return re.compile(rf"<!-- study (?P<kind>report|headline) {s}: (?:tables (?P<tables>[^;\n]*); )?"
                      rf"{re.escape(_GENERATED)} -->\n?(?P<body>.*?)<!-- end of study (?P=kind) {s} -->", re.S)


def render_blocks(text: str, report: Dict[str, Any], path: Path) -> str:
    """``text`` with every block of the report's study rewritten: a full block
    (:func:`_markers`, at most one) by :func:`readme_section`, each headline block
    (:func:`headline_markers`) by :func:`headline_section` of the tables its begin line names.

    Raises:
        InputError: no block of the study, a begin line without its end line (or one inside
            another block), two full blocks, a headline naming no table or an unknown one.
    """
    study = report["study"]
    begin, end = _markers(study)
    blocks = list(_blocks_pattern(study).finditer(text))
    begins = len(re.findall(rf"<!-- study (?:report|headline) {re.escape(study)}:", text))
    full = [b for b in blocks if b["kind"] == "report"]
    if not blocks or begins != len(blocks) or len(full) > 1 or any(b["tables"] is not None for b in full):
        h_begin, h_end = headline_markers(study, ["TABLE", "..."])
        raise InputError(f"needs marker lines for this study's tables, at most one pair for the full report\n"
                         f"{begin}\n{end}\nand any number for headline tables\n{h_begin}\n{h_end}", path)
    out, last = [], 0
    for b in blocks:
        if b["kind"] == "report":
            body = readme_section(report)
        else:
            names = (b["tables"] or "").split()
            if b["tables"] is None or not names:
                raise InputError(f"a headline marker line names no table: {b.group(0).splitlines()[0]}", path)
            body = headline_section(report, names)
        head = text[b.start():b.start("body")].rstrip("\n")
        out += [text[last:b.start()], head, "\n", body, text[b.end("body"):b.end()]]
        last = b.end()
    return "".join(out) + text[last:]


def update_readme(paths: Sequence[Path], report: Dict[str, Any]) -> None:
    """Rewrite the report's blocks (:func:`render_blocks`) in every file of ``paths``: all files
    are checked first, so a bad one leaves every file as it was.

    Raises:
        InputError: a file without a block of the study (add the marker lines where the tables belong).
    """
    from cornerpoint3d.io_utils import atomic_write_text

    texts = {Path(p): render_blocks(Path(p).read_text(encoding="utf-8"), report, Path(p)) for p in paths}
    for path, text in texts.items():
        atomic_write_text(path, text)


def sweep_rows(sweep: Dict[str, Any]) -> List[List[str]]:
    """Header + one row per parameter value: each run's APs."""
    head = [sweep["parameter"], "target"] + [f"{r['label']} {METRIC_NAMES[m]}" for r in sweep["runs"]
                                            for m in sweep["metrics"]]
    lines = [head]
    for p in sweep["points"]:
        lines.append([f"{p['value']:g}", p["target"]] + [_fmt(p["runs"][r["run"]][m]) for r in sweep["runs"]
                                                         for m in sweep["metrics"]])
    return lines


def to_csv(table: Dict[str, Any]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf)
    head = ["model", "run_id", "frames"]
    seeded = any("seeds" in row for row in table["rows"])  # then each metric's seed min and max too
    for m in table["metrics"]:
        head += [f"{m}_sim", f"{m}_low", f"{m}_high", f"{m}_paper", f"{m}_diff", f"{m}_diff_low", f"{m}_diff_high"]
        head += [f"{m}_seeds_min", f"{m}_seeds_max"] if seeded else []
    error_keys = ["pairs"] + [key for key, _, _ in _ERROR_COLUMNS]
    writer.writerow(head + ["gcs_median"] + [f"matched_{key}" for key in error_keys])
    for row in table["rows"]:
        cells: List[Any] = [row["label"], row["run_id"], row["frames"]]
        for m in table["metrics"]:
            s, d = row["sim"][m], row.get("difference", {}).get(m)
            cells += [s["value"], s["low"], s["high"], row["paper"].get(m, ""),
                      *(("", "", "") if d is None else (d["value"], d["low"], d["high"]))]
            if seeded:
                cells += [row["seeds"]["min"][m], row["seeds"]["max"][m]] if "seeds" in row else ["", ""]
        errors = row.get("errors") or {}
        cells += [row.get("gcs_median", "")] + ["" if errors.get(key) is None else errors[key] for key in error_keys]
        writer.writerow(cells)
    return buf.getvalue()


def _html_table(table_id: str, rows: List[List[str]]) -> str:
    esc = html.escape
    return "\n".join([f"<table id='{esc(table_id)}'><tr>" + "".join(f"<th>{esc(c)}</th>" for c in rows[0]) + "</tr>"]
                     + ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows[1:]] + ["</table>"])


def to_html(report: Dict[str, Any]) -> str:
    esc = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'>",
             f"<title>cornerpoint3d study {esc(report['study'])}</title>",
             "<style>body{font-family:sans-serif;margin:2em;max-width:90em}table{border-collapse:collapse;"
             "margin:1em 0}td,th{border:1px solid #bbb;padding:.3em .6em;font-size:.9em}th{background:#eee}"
             "img{max-width:40em;margin:.5em}img.wide{max-width:85em}</style></head><body>",
             f"<h1>Study {esc(report['study'])}</h1><p>{esc(report['description'])}</p>",
             f"<p id='partial'>{esc(partial_line(report))}</p>" if partial_line(report) else "",
             f"<p id='summary'>{esc(summary_line(report))}</p>" if sum(report["claims"].values()) else "",
             f"<p id='training'>{esc(training_line(report))}</p>" if training_line(report) else ""]
    for t in report["tables"]:
        rows = table_rows(t)
        parts.append(f"<h2>{esc(t['title'])}</h2><p>Target {esc(t['target'])}, {'real data, ' if is_real(t) else ''}"
                     f"{esc(t['protocol'])} protocol, "
                     f"{esc(t['level'])}, R40, alpha {t['alpha']:g}.</p>")
        parts.append(_html_table(t["name"], rows))
        err = error_rows(t)
        if err is not None:
            parts.append(f"<p>{esc(ERRORS_CAPTION)}.</p>")
            parts.append(_html_table(f"{t['name']}__errors", err))
        for row in t["rows"]:
            fig = row.get("gcs", {}).get("figure")
            if fig:
                parts.append(f"<img src='{esc(fig)}' alt='G_cs proportion difference {esc(row['label'])}'>")
        if t.get("pr_figure"):
            parts.append(f"<img class='wide' src='{esc(t['pr_figure'])}' alt='precision-recall {esc(t['title'])}'>")
    for sw in report.get("sweeps", []):
        rows = sweep_rows(sw)
        parts.append(f"<h2>{esc(sw['title'])}</h2>")
        parts.append(_html_table(sw["name"], rows))
        if sw.get("figure"):
            parts.append(f"<img src='{esc(sw['figure'])}' alt='{esc(sw['title'])}'>")
    for h in report.get("heatmaps", []):
        parts.append(f"<h2>{esc(h['title'])}</h2><p>Target {esc(h['target'])}{' (real data)' if is_real(h) else ''}: "
                     "one column per model.</p>")
        parts.append(f"<table id='{esc(h['name'])}'><tr><th>frame</th>"
                     + "".join(f"<th>{esc(r['label'])}</th>" for r in h["runs"]) + "</tr>")
        for i, fid in enumerate(h["frames"]):
            parts.append(f"<tr><td>{esc(fid)}</td>" + "".join(
                f"<td><img src='{esc(r['pictures'][i])}' alt='{esc(r['label'])} heatmap {esc(fid)}'></td>"
                for r in h["runs"]) + "</tr>")
        parts.append("</table>")
    for g in report.get("gcs_panels", []):
        parts.append(f"<h2>{esc(g['title'])}</h2><p>{esc(panels_caption(g))}</p>")
        if g.get("figure"):
            parts.append(f"<img class='wide' src='{esc(g['figure'])}' alt='{esc(g['title'])}'>")
    parts.append(f"<h2>The paper's comparisons {compared_on(report)}</h2><ul>")
    parts += [f"<li>{esc(line)}</li>" for line in claim_lines(report)]
    # marks every picture that loaded (data-loaded), so a headless browser can check the page
    parts.append("</ul><script>window.addEventListener('load', () => document.querySelectorAll('img').forEach("
                 "i => { i.dataset.loaded = String(i.complete && i.naturalWidth > 0); }));</script></body></html>")
    return "\n".join(parts) + "\n"


def write_report(spec: StudySpec, out: Path, report_dir: Path,
                 shipped: Optional[Path] = Path("checkpoints"), partial: bool = False, jobs: int = 1) -> Dict[str, Any]:
    """Build the report (``jobs``: :func:`~cornerpoint3d.study.report.build_report`'s) and write it
    under ``report_dir`` (module doc); returns the report."""
    from cornerpoint3d.io_utils import atomic_write_json, atomic_write_text
    from cornerpoint3d.study.report_folder import check_report_folder, record_report_files

    report_dir = Path(report_dir)
    check_report_folder(report_dir)
    (report_dir / "figures").mkdir(parents=True, exist_ok=True)
    report = build_report(spec, out, report_dir / "figures", shipped, partial, jobs)
    atomic_write_json(report_dir / "report.json", report)
    atomic_write_text(report_dir / "report.md", to_markdown(report))
    for t in report["tables"]:
        atomic_write_text(report_dir / f"{t['name']}.csv", to_csv(t))
    for sw in report["sweeps"]:
        buf = io.StringIO()
        csv.writer(buf).writerows(sweep_rows(sw))
        atomic_write_text(report_dir / f"{sw['name']}.csv", buf.getvalue())
    atomic_write_text(report_dir / "index.html", to_html(report))
    record_report_files(report_dir)
    return report
