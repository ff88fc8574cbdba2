"""A study's report: its tables in the paper's layout, with bootstrap intervals and the paper beside.

From a study folder (``study run``) and its spec, :func:`build_report` computes, for every
table, each row's AP at the table's level (KITTI Moderate or overall, R40) with a 95 %
bootstrap interval over the target frames, each row's paired difference to its baseline
(same frames in every replicate; "within noise" when the interval contains 0), the paper's
real-data value and relative improvement beside, and whether the direction of each of the
paper's differences holds on the simulator; beside them, the errors of each row's matched
cars (centre, heading, size: ``metrics.pair_errors``), which say where an AP difference
comes from. A row of several training seeds shows the seed mean, the frame interval of the
seed-averaged AP and the seeds' min-max, and its comparisons hold only where every seed pair
agrees (:func:`seed_direction`; docs/studies.md, "Training seeds"). The G_cs
proportion-difference picture of every compared pair, each table's precision-recall curves
(the evaluator's 41-point interpolated precision at the table's level; their R40 mean is the
table's AP) and the heatmap pictures are drawn into ``figures``. ``study.render`` turns the
report into ``report.json``, ``report.md``, one CSV per table and ``index.html`` (a static
page with every table and picture).

Metrics come from the predictions and the labels as evaluated (``test``'s ``predictions/``
and ``ground_truth/``), so a table with another ``alpha`` needs no new inference.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.runner import STUDY_FILE, TESTS_DIR, PlannedRun, plan, simulated, test_folder
from cornerpoint3d.study.spec import METRIC_NAMES, GcsPanelsSpec, HeatmapSpec, StudySpec, SweepSpec, TableSpec

#: outcome of one of the paper's comparisons on the simulator
HOLDS, NOISE, OPPOSITE = "holds", "within noise", "opposite"


@dataclass
class _Loaded:
    frames: Any  # metrics.frameset.FrameSet
    protocol: str
    cs_definition: str


def _load(folder: Path, gt_folder: Optional[Path] = None) -> _Loaded:
    from cornerpoint3d.metrics.loading import load_frameset

    protocol = _protocol(folder)
    metrics = json.loads((folder / "metrics.json").read_text())
    # names: checked once per target (warn_label_names), not in each of its outputs' copies
    frames = load_frameset(gt_folder or folder / "ground_truth", folder / "predictions", warn_names=False)
    return _Loaded(frames, protocol, metrics.get("cs_definition", "paper"))


def _protocol(folder: Path) -> str:
    """The evaluation protocol of the test output in ``folder`` (its ``summary.json``)."""
    summary_file = folder / "summary.json"
    if not summary_file.is_file():
        raise InputError("no test output here (summary.json missing): run `cornerpoint3d study run` first", folder)
    return json.loads(summary_file.read_text())["protocol"]


class _Intervals:
    """The bootstrap intervals of a report, each computed once at the one level it shows.

    The same test output is a row of several tables (a run's main-comparison row is also its
    ablation and alpha rows), and a paired difference of two outputs recurs the same way.
    :meth:`prefetch` computes those a report will ask for in several processes first."""

    def __init__(self, replicates: int):
        self.replicates = replicates
        self._loaded: Dict[Tuple[Path, Optional[Path]], _Loaded] = {}
        self._done: Dict[tuple, Dict[str, Any]] = {}

    def load(self, folder: Path, gt_folder: Optional[Path] = None) -> _Loaded:
        key = (folder, gt_folder)
        if key not in self._loaded:
            self._loaded[key] = _load(folder, gt_folder)
        return self._loaded[key]

    def ap(self, folder: Path, table: TableSpec, level: str) -> Dict[str, Any]:
        """``{metric: Interval}`` of the output in ``folder`` at ``level``, R40."""
        from cornerpoint3d.metrics.bootstrap import bootstrap_ap

        key = _interval_key("ap", (folder, table, level))
        if key not in self._done:
            ld = self.load(folder)
            got = bootstrap_ap(ld.frames, _eval_config(ld, table), self.replicates, levels=[level])["Car"]
            self._done[key] = {m: got[m]["R40"][level] for m in table.metrics}
        return self._done[key]

    def difference(self, base: Path, other: Path, table: TableSpec, level: str) -> Dict[str, Any]:
        """``{metric: Interval}`` of AP(other) - AP(base) at ``level``, R40, paired over frames."""
        from cornerpoint3d.metrics.bootstrap import bootstrap_difference

        key = _interval_key("difference", (base, other, table, level))
        if key not in self._done:
            bl = self.load(base)
            # the baseline's labels for both: the paired bootstrap needs the same frames and ground truth
            mine = self.load(other, base / "ground_truth")
            got = bootstrap_difference(bl.frames, mine.frames, _eval_config(bl, table), self.replicates,
                                       levels=[level])["Car"]
            self._done[key] = {m: got[m]["R40"][level] for m in table.metrics}
        return self._done[key]

    def seed_mean(self, base: Tuple[Path, ...], other: Tuple[Path, ...], table: TableSpec,
                  level: str) -> Dict[str, Any]:
        """``{metric: Interval}`` of the mean AP over the test outputs ``other`` (one per training
        seed) minus that over ``base`` (empty: the mean itself), the same frames drawn for all
        in each replicate, every output on the ground truth of the first of ``base + other``."""
        from cornerpoint3d.metrics.bootstrap import bootstrap_mean_difference

        key = _interval_key("seed_mean", (base, other, table, level))
        if key not in self._done:
            gt = (base + other)[0] / "ground_truth"
            first = self.load((base + other)[0])
            got = bootstrap_mean_difference([self.load(f, gt).frames for f in other],
                                            [self.load(f, gt).frames for f in base], _eval_config(first, table),
                                            self.replicates, levels=[level])["Car"]
            self._done[key] = {m: got[m]["R40"][level] for m in table.metrics}
        return self._done[key]

    def prefetch(self, calls: Sequence[Tuple[str, tuple]], jobs: int) -> None:
        """Compute the intervals of ``calls`` (``(method, args)`` each: :func:`interval_calls`) not
        done yet in ``jobs`` forked processes (1, or a platform without ``fork``: none, they are
        computed when asked for). Each is the same numbers as computed here: every bootstrap draws
        its frames from its own seed."""
        import multiprocessing

        todo = list({_interval_key(kind, args): (kind, args) for kind, args in calls
                     if _interval_key(kind, args) not in self._done}.values())
        if jobs <= 1 or len(todo) < 2 or "fork" not in multiprocessing.get_all_start_methods():
            return
        global _FORKED
        _FORKED = self
        try:
            with multiprocessing.get_context("fork").Pool(min(jobs, len(todo))) as pool:
                # chunks of consecutive calls: a process loads the outputs of a table once
                for key, value in pool.imap_unordered(_interval_in_child, todo, chunksize=_chunk(len(todo), jobs)):
                    self._done[key] = value
        finally:
            _FORKED = None


#: the report's intervals while its processes are forked (they start with its state)
_FORKED: Optional[_Intervals] = None


def _interval_key(kind: str, args: tuple) -> tuple:
    """What identifies an interval of :class:`_Intervals` (``kind``: its method; ``args``: the method's)."""
    *outputs, table, level = args
    return (kind, *outputs, table.alpha, tuple(table.metrics), level)


def _interval_in_child(call: Tuple[str, tuple]) -> Tuple[tuple, Dict[str, Any]]:
    kind, args = call
    assert _FORKED is not None
    return _interval_key(kind, args), getattr(_FORKED, kind)(*args)


#: the function :func:`forked_map`'s processes call (they start with it set)
_FORKED_CALL: Optional[Callable[[int], Any]] = None


def forked_map(function: Callable[[Any], Any], items: Sequence[Any], jobs: int) -> List[Any]:
    """``[function(item) for item in items]``, computed in ``jobs`` forked processes, an item at a
    time, where there are several items and the platform forks; in-process otherwise. The same
    results either way: each item is computed alone, from the state the processes start with
    (a report's tables from its prefetched intervals, each drawing its own pictures)."""
    import multiprocessing

    if jobs <= 1 or len(items) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [function(item) for item in items]
    global _FORKED_CALL
    _FORKED_CALL = lambda i: function(items[i])  # noqa: E731
    try:
        with multiprocessing.get_context("fork").Pool(min(jobs, len(items))) as pool:
            return pool.map(_call_in_child, range(len(items)), chunksize=1)
    finally:
        _FORKED_CALL = None


def _call_in_child(index: int) -> Any:
    assert _FORKED_CALL is not None
    return _FORKED_CALL(index)


def _chunk(count: int, jobs: int) -> int:
    return max(1, count // (4 * jobs))


class _Calls:
    """Stands in for :class:`_Intervals` to record what a report asks for (``calls``), computing nothing."""

    def __init__(self) -> None:
        self.calls: List[Tuple[str, tuple]] = []

    def ap(self, *args: Any) -> None:
        self.calls.append(("ap", args))

    def difference(self, *args: Any) -> None:
        self.calls.append(("difference", args))

    def seed_mean(self, *args: Any) -> None:
        self.calls.append(("seed_mean", args))


def _row_interval(intervals: Any, table: TableSpec, folders: Tuple[Path, ...], level: str) -> Dict[str, Any]:
    """A row's AP interval: the mean over its training seeds' outputs, or its one output's."""
    if len(folders) > 1:
        return intervals.seed_mean((), folders, table, level)
    return intervals.ap(folders[0], table, level)


def _comparison_interval(intervals: Any, table: TableSpec, base: Tuple[Path, ...], other: Tuple[Path, ...],
                         level: str) -> Dict[str, Any]:
    """A row's paired difference to its baseline: of the seed means where either has several seeds."""
    if len(base) > 1 or len(other) > 1:
        return intervals.seed_mean(base, other, table, level)
    return intervals.difference(base[0], other[0], table, level)


def _seeded(spec: StudySpec, table: TableSpec, out: Path,
            planned: Dict[str, PlannedRun]) -> Dict[str, Tuple[Path, ...]]:
    """Each row's test outputs, one per training seed."""
    return {r: tuple(test_folder(out, planned[m], table.target) for m in spec.members(r)) for r in table.rows}


def _sweep_table(sweep: SweepSpec, target: str, run: str) -> TableSpec:
    return TableSpec(sweep.name, sweep.title, target, (run,), sweep.metrics, sweep.alpha)


def interval_calls(spec: StudySpec, out: Path, planned: Dict[str, PlannedRun]) -> List[Tuple[str, tuple]]:
    """The intervals :func:`table_result` and :func:`sweep_result` ask for, in their order (for
    :meth:`_Intervals.prefetch`; one they ask for that is not here is computed then, in-process)."""
    calls = _Calls()
    for table in spec.tables:
        seeded = _seeded(spec, table, out, planned)
        level = _level(table, _protocol(seeded[table.rows[0]][0]))
        for r in table.rows:
            _row_interval(calls, table, seeded[r], level)
            base = table.baselines.get(r)
            if base is not None:
                _comparison_interval(calls, table, seeded[base], seeded[r], level)
    for sweep in spec.sweeps:
        for target in sweep.targets:
            for r in sweep.runs:
                folder, table = test_folder(out, planned[r], target), _sweep_table(sweep, target, r)
                calls.ap(folder, table, _level(table, _protocol(folder)))
    return calls.calls


def _eval_config(loaded: _Loaded, table: TableSpec):
    from cornerpoint3d.metrics.config import EvalConfig

    return EvalConfig(protocol=loaded.protocol, classes=("Car",), metrics=tuple(table.metrics),
                      cs_definition=loaded.cs_definition, alpha=table.alpha)


def _level(table: TableSpec, protocol: str) -> str:
    return table.level or ("moderate" if protocol == "kitti" else "overall")


def _cell(iv) -> Dict[str, float]:
    return {"value": round(iv.value, 2), "low": round(iv.low, 2), "high": round(iv.high, 2)}


def _direction(paper_delta: float, diff: Dict[str, float]) -> str:
    """Whether the simulator's paired difference has the paper's sign beyond the noise."""
    if diff["low"] <= 0.0 <= diff["high"]:
        return NOISE
    return HOLDS if (diff["value"] > 0) == (paper_delta > 0) else OPPOSITE


def seed_direction(paper_delta: float, diff: Dict[str, float], pairs: List[float]) -> str:
    """:func:`_direction` of two rows of which one or both have several training seeds
    (docs/studies.md, "Training seeds"): ``diff`` is the paired frame interval of the
    difference of the seed means, ``pairs`` the difference of every (baseline seed, row seed)
    pair on all frames. It holds (or goes the other way) only when the interval excludes 0
    and every pair has the sign of the mean; otherwise the seeds disagree: within noise."""
    outcome = _direction(paper_delta, diff)
    if outcome == NOISE:
        return NOISE
    positive = diff["value"] > 0
    return outcome if all(p != 0 and (p > 0) == positive for p in pairs) else NOISE


def _point_aps(ld: _Loaded, table: TableSpec, level: str) -> Dict[str, float]:
    """``{metric: AP}`` of one test output on all its frames (R40, ``level``)."""
    from cornerpoint3d.metrics.evaluate import evaluate_frameset

    ap = evaluate_frameset(ld.frames, _eval_config(ld, table)).ap["Car"]
    return {m: float(ap[m]["R40"][level]) for m in table.metrics}


def table_result(spec: StudySpec, table: TableSpec, out: Path, planned: Dict[str, PlannedRun],
                 figures: Optional[Path] = None, intervals: Optional[_Intervals] = None) -> Dict[str, Any]:
    """One table as plain data (module doc); ``figures``: where to draw the G_cs pictures;
    ``intervals``: the bootstrap intervals shared by the tables of a report."""
    from cornerpoint3d.metrics.evaluate import evaluate_frameset

    intervals = intervals or _Intervals(spec.bootstrap)
    members = {r: spec.members(r) for r in table.rows}  # a row's runs, one per training seed
    seeded = _seeded(spec, table, out, planned)
    folders = {r: seeded[r][0] for r in table.rows}  # the first seed's: errors and G_cs of a row
    loaded = {r: intervals.load(folders[r]) for r in table.rows}
    first = loaded[table.rows[0]]
    level = _level(table, first.protocol)
    rows = []
    for r in table.rows:
        ld = loaded[r]
        gcs_median, errors = _matched(ld)
        row: Dict[str, Any] = {"run": r, "label": table.labels.get(r, r), "run_id": planned[members[r][0]].run_id,
                               "frames": len(ld.frames.frame_ids), "sim": {},
                               "paper": table.paper.get(r, {}), "gcs_median": gcs_median, "errors": errors}
        if len(members[r]) > 1:
            _seed_cells(row, spec, members[r], seeded[r], table, level, intervals)
        else:
            row["sim"] = {m: _cell(iv) for m, iv in _row_interval(intervals, table, seeded[r], level).items()}
            curves = evaluate_frameset(ld.frames, _eval_config(ld, table)).precision["Car"]
            row["precision"] = {m: [round(float(p), 5) for p in curves[m][level]] for m in table.metrics}
        base = table.baselines.get(r)
        if base is not None:
            diff = _comparison_interval(intervals, table, seeded[base], seeded[r], level)
        if base is not None and (len(members[r]) > 1 or len(members[base]) > 1):
            aps_a = rows_by(rows, base).get("seed_aps") or [_point_aps(loaded[base], table, level)]
            aps_b = row.get("seed_aps") or [_point_aps(ld, table, level)]
            row["seed_pairs"] = {m: [round(b[m] - a[m], 2) for a in aps_a for b in aps_b] for m in table.metrics}
        if base is not None:
            row["baseline"] = base
            row["baseline_label"] = table.labels.get(base, base)
            row["difference"] = {m: {**_cell(iv), "within_noise": iv.contains_zero} for m, iv in diff.items()}
            paper_base, paper_row = table.paper.get(base, {}), table.paper.get(r, {})
            row["paper_improvement_percent"] = {
                m: round(100.0 * (paper_row[m] - paper_base[m]) / paper_base[m], 1)
                for m in table.metrics if m in paper_row and paper_base.get(m)}
            base_sim = rows_by(rows, base)["sim"]
            row["sim_improvement_percent"] = {
                m: round(100.0 * row["difference"][m]["value"] / base_sim[m]["value"], 1)
                for m in table.metrics if base_sim[m]["value"] > 0}
            pairs = row.get("seed_pairs")
            row["claims"] = {m: _direction(paper_row[m] - paper_base[m], row["difference"][m]) if pairs is None
                             else seed_direction(paper_row[m] - paper_base[m], row["difference"][m], pairs[m])
                             for m in table.metrics if m in paper_row and m in paper_base
                             and paper_row[m] != paper_base[m]}
            row["gcs"] = _gcs(loaded[base].frames, intervals.load(folders[r], folders[base] / "ground_truth").frames,
                              first.cs_definition, figures, table, base, r)
        rows.append(row)
    for row in rows:
        row.pop("seed_aps", None)
    result = {"name": table.name, "title": table.title, "target": table.target, "protocol": first.protocol,
              "level": level, "alpha": table.alpha, "metrics": list(table.metrics), "rows": rows,
              "replicates": spec.bootstrap,
              "target_data": "simulated" if simulated(spec.domains[table.target]) else "real"}
    if figures is not None:
        from cornerpoint3d.viz.pr_curves import plot_precision_recall

        png = figures / f"{table.name}__precision_recall.png"
        plot_precision_recall({row["label"]: row["precision"] for row in rows},
                              {m: METRIC_NAMES[m] for m in table.metrics},
                              f"{table.target}, {level}: precision-recall", png)
        result["pr_figure"] = f"figures/{png.name}"
    return result


def _seed_cells(row: Dict[str, Any], spec: StudySpec, members: Tuple[str, ...], folders: Tuple[Path, ...],
                table: TableSpec, level: str, intervals: _Intervals) -> None:
    """A row of several training seeds: ``sim`` becomes the seed mean with the frame interval
    of the seed-averaged AP; ``seeds`` gives each seed's AP (all frames) and their min and max;
    ``precision`` the seeds' mean curve (whose R40 mean is the mean AP)."""
    from cornerpoint3d.metrics.evaluate import evaluate_frameset

    gt = folders[0] / "ground_truth"
    loaded = [intervals.load(f, gt) for f in folders]
    aps = [_point_aps(ld, table, level) for ld in loaded]
    row["sim"] = {m: _cell(iv) for m, iv in _row_interval(intervals, table, folders, level).items()}
    row["seeds"] = {"runs": list(members), "seeds": [spec.runs[m].seed for m in members],
                    "ap": {m: [round(a[m], 2) for a in aps] for m in table.metrics},
                    "min": {m: round(min(a[m] for a in aps), 2) for m in table.metrics},
                    "max": {m: round(max(a[m] for a in aps), 2) for m in table.metrics}}
    row["seed_aps"] = aps
    curves = [evaluate_frameset(ld.frames, _eval_config(ld, table)).precision["Car"] for ld in loaded]
    row["precision"] = {m: [round(float(sum(c[m][level][i] for c in curves) / len(curves)), 5)
                            for i in range(len(curves[0][m][level]))] for m in table.metrics}


def _matched(loaded: _Loaded) -> Tuple[Optional[float], Dict[str, Optional[float]]]:
    """Median G_cs (m) of the matched cars (best BEV IoU > 0.5, ``metrics.gcs_analysis``) and
    their centre, heading and size errors (``metrics.pair_errors.error_summary``)."""
    import numpy as np

    from cornerpoint3d.metrics.gcs_analysis import matched_gaps
    from cornerpoint3d.metrics.pair_errors import error_summary, pair_errors

    matched = matched_gaps(loaded.frames, "Car", loaded.cs_definition)
    median = round(float(np.median(matched.gap)), 4) if len(matched.gap) else None
    return median, error_summary(pair_errors(loaded.frames, matched), matched.num_gt)


def rows_by(rows: List[Dict[str, Any]], run: str) -> Dict[str, Any]:
    for row in rows:
        if row["run"] == run:
            return row
    raise KeyError(run)


def _gcs(frames_a, frames_b, cs_definition: str, figures: Optional[Path], table: TableSpec, a: str, b: str) -> dict:
    """Median G_cs of matched cars of both and the proportion-difference picture of B against A."""
    import numpy as np

    from cornerpoint3d.metrics.gcs_analysis import matched_gaps, proportion_difference

    ga, gb = matched_gaps(frames_a, "Car", cs_definition), matched_gaps(frames_b, "Car", cs_definition)
    out = {"median_a": round(float(np.median(ga.gap)), 4) if len(ga.gap) else None,
           "median_b": round(float(np.median(gb.gap)), 4) if len(gb.gap) else None,
           "pairs_a": int(len(ga.gap)), "pairs_b": int(len(gb.gap))}
    if not (len(ga.gap) and len(gb.gap)):
        return out
    pd = proportion_difference(ga.gap, gb.gap)
    out["proportion_difference"] = pd.to_json()
    if figures is not None:
        from cornerpoint3d.viz.gcs_plots import plot_proportion_difference

        png = figures / f"{table.name}__{b}_vs_{a}.png"
        la, lb = table.labels.get(a, a), table.labels.get(b, b)
        plot_proportion_difference(pd, png, label_a=la, label_b=lb,
                                   title=f"{table.target}: P_B - P_A of G_cs; A = {la}, B = {lb}")
        out["figure"] = f"figures/{png.name}"
    return out


def sweep_result(spec: StudySpec, sweep: SweepSpec, out: Path, planned: Dict[str, PlannedRun],
                 figures: Optional[Path] = None, intervals: Optional[_Intervals] = None) -> Dict[str, Any]:
    """One sweep as plain data: for each target (by parameter value) each run's APs with
    intervals; ``figures``: where to draw AP against the parameter."""
    intervals = intervals or _Intervals(spec.bootstrap)
    points = []
    for target, value in sorted(sweep.targets.items(), key=lambda kv: kv[1]):
        cells: Dict[str, Any] = {}
        protocol = None
        for r in sweep.runs:
            folder = test_folder(out, planned[r], target)
            protocol = intervals.load(folder).protocol
            table = _sweep_table(sweep, target, r)
            level = _level(table, protocol)
            cells[r] = {m: _cell(iv) for m, iv in intervals.ap(folder, table, level).items()}
        points.append({"target": target, "value": value, "protocol": protocol, "runs": cells})
    result = {"name": sweep.name, "title": sweep.title, "parameter": sweep.parameter, "metrics": list(sweep.metrics),
              "runs": [{"run": r, "label": sweep.labels.get(r, r)} for r in sweep.runs], "points": points,
              "alpha": sweep.alpha, "replicates": spec.bootstrap}
    if figures is not None:
        result["figure"] = f"figures/{_plot_sweep(result, figures)}"
    return result


def _plot_sweep(sweep: Dict[str, Any], figures: Path) -> str:
    from cornerpoint3d.viz.sweep_plots import plot_ap_sweep

    series = {r["label"]: {m: [p["runs"][r["run"]][m] for p in sweep["points"]] for m in sweep["metrics"]}
              for r in sweep["runs"]}
    name = f"{sweep['name']}.png"
    plot_ap_sweep([p["value"] for p in sweep["points"]], series, {m: METRIC_NAMES[m] for m in sweep["metrics"]},
                  sweep["parameter"], sweep["title"], figures / name)
    return name


def _tested(out: Path, run: PlannedRun, target: str) -> bool:
    folder = test_folder(out, run, target)
    return (folder / "summary.json").is_file() and (folder / "metrics.json").is_file()


def _what_is_done(spec: StudySpec, out: Path, planned: Dict[str, PlannedRun]):
    """The spec cut down to the rows, sweep runs and heatmap runs that have their outputs
    (a study still training), and ``(where, run)`` for each left out."""
    left_out: List[tuple] = []
    tables = []
    for t in spec.tables:
        rows = tuple(r for r in t.rows if all(_tested(out, planned[m], t.target) for m in spec.members(r)))
        left_out += [(t.name, r) for r in t.rows if r not in rows]
        if rows:
            tables.append(dataclasses.replace(t, rows=rows, baselines={
                k: v for k, v in t.baselines.items() if k in rows and v in rows}))
    sweeps = []
    for sw in spec.sweeps:
        runs = tuple(r for r in sw.runs if all(_tested(out, planned[r], target) for target in sw.targets))
        left_out += [(sw.name, r) for r in sw.runs if r not in runs]
        if runs:
            sweeps.append(dataclasses.replace(sw, runs=runs))
    heatmaps = []
    for h in spec.heatmaps:
        runs = tuple(r for r in h.runs if planned[spec.members(r)[0]].trained)
        left_out += [(h.name, r) for r in h.runs if r not in runs]
        if runs:
            heatmaps.append(dataclasses.replace(h, runs=runs))
    return dataclasses.replace(spec, tables=tuple(tables), sweeps=tuple(sweeps), heatmaps=tuple(heatmaps)), left_out


def build_report(spec: StudySpec, out: Path, figures: Optional[Path] = None,
                 shipped: Optional[Path] = Path("checkpoints"), partial: bool = False, jobs: int = 1) -> Dict[str, Any]:
    """Every table of ``spec`` from the study folder ``out`` and the claim summary.

    ``partial``: report what is done of a study still under way (the rows whose runs are
    tested; a comparison only where both rows are), listing the rest under ``left_out``;
    otherwise a missing test output is an error. ``jobs``: processes computing the bootstrap
    intervals, then the tables and sweeps with their pictures (the same numbers with any count)."""
    out = Path(out)
    if not (out / STUDY_FILE).is_file() and not (out / TESTS_DIR).is_dir():  # TESTS_DIR: `study list`'s tests
        raise InputError(f"not a study folder (no {STUDY_FILE} or {TESTS_DIR}/): run `cornerpoint3d study run` "
                         "(or the commands of `study list`) first", out)
    planned = plan(spec, out, shipped)
    left_out: List[tuple] = []
    if partial:
        spec, left_out = _what_is_done(spec, out, planned)
    warn_label_names(spec, out, planned)
    intervals = _Intervals(spec.bootstrap)
    intervals.prefetch(interval_calls(spec, out, planned), jobs)
    tables = forked_map(lambda t: table_result(spec, t, out, planned, figures, intervals), spec.tables, jobs)
    counts = {HOLDS: 0, NOISE: 0, OPPOSITE: 0}
    for t in tables:
        for row in t["rows"]:
            for outcome in row.get("claims", {}).values():
                counts[outcome] += 1
    sweeps = forked_map(lambda sw: sweep_result(spec, sw, out, planned, figures, intervals), spec.sweeps, jobs)
    heatmaps = [heatmap_result(spec, h, planned, figures) for h in spec.heatmaps] if figures is not None else []
    panels = [gcs_panels_result(g, tables, figures) for g in spec.gcs_panels]
    report = {"study": spec.name, "spec": spec.path, "description": spec.description, "tables": tables,
              "sweeps": sweeps, "heatmaps": heatmaps, "gcs_panels": panels, "claims": counts,
              "training": training_result(planned)}
    if partial:
        report["left_out"] = [{"where": where, "run": run} for where, run in left_out]
    return report


def warn_label_names(spec: StudySpec, out: Path, planned: Dict[str, PlannedRun]) -> None:
    """One warning line for each target whose labels hold a class name that is neither KITTI's
    nor a nuScenes or Waymo class (:func:`~cornerpoint3d.metrics.label_names.warn_unknown_names`),
    a likely typo. Every test output on a target holds a copy of its labels and the report reads
    each, so the names are checked once per target, in its first test output."""
    from cornerpoint3d.metrics.label_names import warn_unknown_names
    from cornerpoint3d.metrics.loading import label_names

    targets: Dict[str, List[str]] = {}
    for table in spec.tables:
        targets.setdefault(table.target, []).extend(table.rows)
    for sweep in spec.sweeps:
        for target in sweep.targets:
            targets.setdefault(target, []).extend(sweep.runs)
    for target, rows in targets.items():
        folders = (test_folder(out, planned[m], target) / "ground_truth" for r in rows for m in spec.members(r))
        first = next((f for f in folders if f.is_dir()), None)
        if first is not None:
            warn_unknown_names(label_names(first), f"{first} (the labels of every test on {target})")


def training_result(planned: Dict[str, PlannedRun]) -> Dict[str, Any]:
    """What training the study's trained models took: each one's wall time as its checkpoint's
    release note records it (``train --export``: the logged seconds per iteration summed, resumed
    parts included), once per trained weights, and the total; ``unrecorded``: the runs whose
    checkpoint has no such note (released before it was kept)."""
    from cornerpoint3d.engine.checkpoint import load_checkpoint

    runs: Dict[str, Dict[str, Any]] = {}
    for name, run in planned.items():
        if run.run_id in runs or not run.trained:
            continue
        release = load_checkpoint(run.checkpoint).get("release") or {}
        runs[run.run_id] = {"run": name, "seconds": release.get("training_seconds"), "shipped": run.shipped is not None}
    known = [r["seconds"] for r in runs.values() if r["seconds"] is not None]
    return {"runs": list(runs.values()), "total_seconds": round(sum(known), 1),
            "unrecorded": [r["run"] for r in runs.values() if r["seconds"] is None]}


def gcs_panels_result(panels: GcsPanelsSpec, tables: List[Dict[str, Any]], figures: Optional[Path]) -> Dict[str, Any]:
    """One figure of the tables' proportion differences (``panels``), drawn into ``figures``.

    A panel whose row is not in the report (a partial one) or has no matched pairs is listed
    under ``missing`` instead of drawn."""
    from cornerpoint3d.metrics.gcs_analysis import ProportionDifference

    by_name = {t["name"]: t for t in tables}
    drawn: List[Dict[str, Any]] = []
    missing: List[str] = []
    for table, run in panels.panels:
        rows = [r for r in by_name[table]["rows"] if r["run"] == run] if table in by_name else []
        pd = rows[0].get("gcs", {}).get("proportion_difference") if rows else None
        if pd is None:
            missing.append(f"{table}/{run}")
            continue
        row = rows[0]
        title = panels.labels.get(f"{table}/{run}") or \
            f"{by_name[table]['target']}: {row['label']} vs {row['baseline_label']}"
        drawn.append({"table": table, "run": run, "title": title, "difference": pd})
    result = {"name": panels.name, "title": panels.title, "columns": panels.columns,
              "panels": [{k: v for k, v in d.items() if k != "difference"} for d in drawn], "missing": missing}
    if figures is not None and drawn:
        from cornerpoint3d.viz.gcs_plots import plot_proportion_difference_panels

        png = figures / f"{panels.name}.png"
        plot_proportion_difference_panels([(ProportionDifference.from_json(d["difference"]), d["title"]) for d in drawn],
                                          png, panels.columns, panels.title)
        result["figure"] = f"figures/{png.name}"
    return result


def heatmap_result(spec: StudySpec, heat: HeatmapSpec, planned: Dict[str, PlannedRun], figures: Path) -> Dict[str, Any]:
    """Each run's heatmap on the first ``heat.frames`` frames of the target's val split (pictures in
    ``figures``); a real target without ``ImageSets/val.txt``: its first frames on disk (as ``--split all``)."""
    from cornerpoint3d.data.splits import frames_on_disk, read_frame_list
    from cornerpoint3d.viz.heatmaps import heatmap_pictures

    target = spec.domains[heat.target]
    root = Path(target.root)
    split = root / "ImageSets" / "val.txt"
    if split.is_file():
        frames = read_frame_list(split)[:heat.frames]
    elif not simulated(target) and (root / "training" / "velodyne").is_dir():
        frames = frames_on_disk(root / "training" / "velodyne", ".bin")[:heat.frames]
    else:
        raise InputError(f"heatmaps {heat.name}: the target has no val split (run `cornerpoint3d study run` first)",
                         split)
    runs = []
    for r in heat.runs:
        run = planned[spec.members(r)[0]]  # a run of several training seeds: its first seed's
        if not run.trained:
            raise InputError(f"heatmaps {heat.name}: run {r} is not trained yet (`cornerpoint3d study run`)",
                             run.checkpoint)
        label = heat.labels.get(r, r)
        pictures = heatmap_pictures(run.checkpoint, root, frames, figures, f"{heat.name}__{r}",
                                    f"{label} on {heat.target}", domain=target.domain)
        runs.append({"run": r, "label": label, "pictures": [f"figures/{p.name}" for p in pictures]})
    return {"name": heat.name, "title": heat.title, "target": heat.target, "frames": frames, "runs": runs,
            "target_data": "simulated" if simulated(target) else "real"}
