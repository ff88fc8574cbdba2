"""Study specs: the runs an experiment needs and the tables it reports, as one YAML file.

A study (``configs/studies/*.yaml``) names

- ``domains``: datasets by name, each a ``root`` folder (KITTI layout; ``${NAME}`` in it is the
  environment variable ``NAME``, :mod:`cornerpoint3d.study.domain_roots`); a simulated one also
  names its ``preset`` (``kitti``, ``nuscenes``, ``waymo`` or a domain YAML), ``frames`` and
  ``seed``, so ``study run`` can generate it when it is missing; a real one may name its kind
  (``domain``: ``kitti``, ``nuscenes`` or ``waymo``), which its trainings and tests are given;
- ``augmentations``: named config diffs (``--set`` keys), e.g. ROS or SN with a task's settings;
- ``runs``: each a base ``config`` plus a diff: the ``source`` domain it trains on, an optional
  ``augmentation``, ``set`` overrides, ``first_stage`` (the run whose checkpoint a two-stage
  config starts from) and ``test_set`` (test-time overrides, e.g. another decoding: runs that
  differ only there share one training run), ``seeds`` (training seeds: one run per seed,
  ``NAME@seed<S>`` for each but the config's own seed, which keeps the name ``NAME``; the
  tables show the seed mean and spread, docs/studies.md "Training seeds") and ``resources``
  (its SLURM jobs' resources, as the top-level ``resources`` for every run's,
  :mod:`cornerpoint3d.study.spec_resources`);
- ``sweeps``: AP against a parameter of the target (e.g. the sensor's beam count): runs
  tested on several targets, each with the parameter's value;
- ``tables``: what the report shows: rows of runs on one ``target`` domain, the metrics, the
  CS penalty ratio ``alpha``, optional ``baseline`` rows (the paper's improvement columns and
  the paired comparisons) and the paper's real-data numbers beside each row;
- ``heatmaps``: heatmap detectors drawn side by side on the same frames of a target;
- ``gcs_panels``: compared rows of tables (each against its baseline) whose G_cs proportion
  differences form one figure, as the paper's grid of panels.

Everything is checked when the file is read; an error names the file and the key.
Paths in a spec are relative to the directory ``study`` runs from (the repository root).
The names of domains, runs, tables, sweeps, heatmaps and G_cs panels become file and folder
names under the study's and the report's ``--out``, so each must be a plain name
(:func:`check_plain_name`): no path separator, no ``..``, no leading dot, not empty.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

from cornerpoint3d.config_compose import Override, read_yaml_mapping
from cornerpoint3d.errors import InputError
from cornerpoint3d.study.domain_roots import check_root_names, expand_root
from cornerpoint3d.study.seeds import expand_seeds
from cornerpoint3d.study.spec_resources import read_resources

METRICS = ("bev", "3d", "cs_bev", "cs_abs")
#: A name that is one file or folder name on every system: no separator, no leading dot.
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_+\-][A-Za-z0-9_.+\-]*$")
_MAX_NAME = 128
METRIC_NAMES = {"bev": "AP_BEV", "3d": "AP_3D", "cs_bev": "AP_CS-BEV", "cs_abs": "AP_CS-ABS"}
#: the kinds of real dataset a domain may name (``domain``), as ``train --domain`` and ``test --domain``
REAL_KINDS = ("kitti", "nuscenes", "waymo")


@dataclass(frozen=True)
class DomainSpec:
    """A dataset of the study. ``preset`` set: simulated, generated on demand; else a real
    dataset, ``domain`` its kind (``kitti``, ``nuscenes``, ``waymo``) when it has no ``domain.json``."""

    name: str
    root: str
    preset: Optional[str] = None
    frames: int = 1200
    seed: int = 0
    val_fraction: float = 200 / 1200
    overrides: Tuple[Override, ...] = ()  # changes to the preset (``set``), e.g. its sensor
    domain: Optional[str] = None


@dataclass(frozen=True)
class RunSpec:
    """A trained model: ``config`` + source domain + augmentation + overrides (+ first stage)."""

    name: str
    config: str
    source: str
    augmentation: Optional[str] = None
    overrides: Tuple[Override, ...] = ()
    first_stage: Optional[str] = None
    iterations: Optional[int] = None
    test_overrides: Tuple[Override, ...] = ()
    seed: Optional[int] = None  # the training seed a ``seeds`` run sets (None: the config's own)
    #: the file name ``study publish`` writes it to in the release folder (None: ``<name>.pt``)
    release: Optional[str] = None
    #: its jobs' SLURM resources, kind -> key -> value (:mod:`cornerpoint3d.study.spec_resources`)
    resources: Dict[str, Dict[str, Any]] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class TableSpec:
    """One table of the report: ``rows`` (run names) evaluated on ``target``.

    Attributes:
        level: the AP level shown: ``moderate`` (KITTI protocol) or ``overall``.
        baselines: row -> the row it is compared with (improvement column, paired interval).
        paper: row -> metric -> the paper's real-data AP (percent).
        labels: row -> the label the table shows (default: the run name).
    """

    name: str
    title: str
    target: str
    rows: Tuple[str, ...]
    metrics: Tuple[str, ...] = METRICS
    alpha: float = 1.0
    level: Optional[str] = None
    baselines: Dict[str, str] = field(default_factory=dict)
    paper: Dict[str, Dict[str, float]] = field(default_factory=dict)
    labels: Dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class SweepSpec:
    """AP against a parameter of the target: ``runs`` tested on ``targets`` (domain -> value).

    E.g. one source model on sensors that differ only in the beam count (a what-if for a
    change of LiDAR); the report plots each metric against ``parameter``.
    """

    name: str
    title: str
    parameter: str
    runs: Tuple[str, ...]
    targets: Dict[str, float]
    metrics: Tuple[str, ...] = METRICS
    alpha: float = 1.0
    labels: Dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class HeatmapSpec:
    """The heatmaps of ``runs`` (heatmap detectors, e.g. a centre and a nearest-corner one) on
    the same ``frames`` first frames of ``target``'s val split, side by side."""

    name: str
    title: str
    target: str
    runs: Tuple[str, ...]
    frames: int = 2
    labels: Dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class GcsPanelsSpec:
    """One figure of G_cs proportion differences: each panel a compared row of a table (B)
    against its baseline (A), ``columns`` panels per row of the figure."""

    name: str
    title: str
    panels: Tuple[Tuple[str, str], ...]  # (table name, row)
    columns: int = 3
    labels: Dict[str, str] = field(default_factory=dict)  # "table/row" -> panel title


@dataclass(frozen=True)
class StudySpec:
    name: str
    path: str
    description: str
    domains: Dict[str, DomainSpec]
    augmentations: Dict[str, Tuple[Override, ...]]
    runs: Dict[str, RunSpec]
    tables: Tuple[TableSpec, ...]
    bootstrap: int = 500
    sweeps: Tuple[SweepSpec, ...] = ()
    heatmaps: Tuple[HeatmapSpec, ...] = ()
    gcs_panels: Tuple[GcsPanelsSpec, ...] = ()
    seed_groups: Dict[str, Tuple[str, ...]] = field(default_factory=dict)
    #: every job's SLURM resources, kind -> key -> value (:mod:`cornerpoint3d.study.spec_resources`)
    resources: Dict[str, Dict[str, Any]] = field(default_factory=dict)

    def members(self, name: str) -> Tuple[str, ...]:
        """The runs (one per training seed) of the name a table row, sweep or heatmap gives:
        ``(name,)`` for a run without ``seeds``."""
        return self.seed_groups.get(name, (name,))

    def evaluations(self) -> List[Tuple[str, str]]:
        """The (run, target) pairs the tables and sweeps need, each once, in spec order (a
        row with several seeds: each seed's run)."""
        seen: Dict[Tuple[str, str], None] = {}
        for t in self.tables:
            for r in t.rows:
                for m in self.members(r):
                    seen.setdefault((m, t.target), None)
        for sw in self.sweeps:
            for r in sw.runs:
                for target in sw.targets:
                    seen.setdefault((r, target), None)
        return list(seen)

    def stages(self, name: str) -> List[str]:
        """Run ``name`` and the first stages it starts from, down to the first (``[name]`` for a
        first stage)."""
        chain = [name]
        while self.runs[chain[-1]].first_stage:
            chain.append(self.runs[chain[-1]].first_stage)
        return chain

    def training_order(self) -> List[str]:
        """Run names with every first stage before the runs that start from it."""
        order: List[str] = []

        def visit(name: str) -> None:
            if name in order:
                return
            first = self.runs[name].first_stage
            if first:
                visit(first)
            order.append(name)

        for name in self.runs:
            visit(name)
        return order


class _Reader:
    """Typed access to one mapping of the spec, errors naming the file and the key."""

    def __init__(self, path: Path, data: Mapping[str, Any], where: str):
        self.path, self.data, self.where = path, data, where

    def fail(self, key: str, message: str) -> InputError:
        return InputError(f"{self.where}{key}: {message}", self.path)

    def get(self, key: str, kind, default: Any = ..., required: bool = False) -> Any:
        if key not in self.data:
            if required or default is ...:
                raise self.fail(key, "missing")
            return default
        value = self.data[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            raise self.fail(key, f"must be {names}, got {type(value).__name__}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(key, f"must be a finite number, got {value}")
        return value

    def mapping(self, key: str, default: Any = ...) -> Dict[str, Any]:
        return dict(self.get(key, dict, {} if default is ... else default))

    def check_keys(self, allowed: Tuple[str, ...]) -> None:
        for k in self.data:
            if k not in allowed:
                raise self.fail(str(k), f"unknown key (known: {', '.join(allowed)})")


def check_plain_name(reader: _Reader, key: str, name: Any) -> str:
    """``name`` when it is a plain name (letters, digits, ``_ . + -``, not starting with a dot,
    no ``..``, at most 128 characters), else an :class:`InputError` naming the file and ``key``.

    Run, domain, table and figure names become file and folder names under ``--out``
    (``OUT/runs/<name>-<hash>/``, ``REPORT/<table>.csv``); a separator, ``..`` or an absolute
    path would write outside it."""
    text = name if isinstance(name, str) else None
    if text is None or not _PLAIN_NAME.match(text) or ".." in text or len(text) > _MAX_NAME:
        shown = repr(name) if name is not None and name != "" else "an empty name"
        raise reader.fail(key, f"{shown} is not a plain name (letters, digits, '_', '.', '+', '-'; "
                               "no path separator, no leading dot, no '..', at most 128 characters)")
    return text


def read_seeds(reader: _Reader) -> Tuple[int, ...]:
    """A run's ``seeds``: a non-empty list of distinct non-negative ints (``reader``: the run's mapping)."""
    values = reader.get("seeds", list)
    if not values or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in values):
        raise reader.fail("seeds", "must be a non-empty list of non-negative ints, e.g. [0, 1, 2]")
    if len(set(values)) != len(values):
        raise reader.fail("seeds", f"lists a seed twice: {values}")
    return tuple(values)


def _overrides(reader: _Reader, key: str) -> Tuple[Override, ...]:
    """``{dotted.key: value}`` -> overrides (as ``--set dotted.key=value``), in file order."""
    out = []
    for k, v in reader.mapping(key).items():
        parts = tuple(str(k).split("."))
        if not all(parts):
            raise reader.fail(f"{key}.{k}", "needs a dotted key such as data.augmentation.ros_range")
        out.append((parts, v))
    return tuple(out)


def load_study(path: str | Path, roots: Optional[Mapping[str, str]] = None) -> StudySpec:
    """Read and check a study YAML (module doc). Raises :class:`InputError` naming file and key.

    ``roots``: domain name -> the root to use instead of the spec's (``study --root NAME=PATH``)."""
    path = Path(path)
    top = _Reader(path, read_yaml_mapping(path), "")
    top.check_keys(("name", "description", "bootstrap", "domains", "augmentations", "runs", "tables", "sweeps",
                    "heatmaps", "gcs_panels", "resources"))
    domains: Dict[str, DomainSpec] = {}
    roots = dict(roots or {})
    check_root_names(roots, list(top.mapping("domains")), path)
    for name, body in top.mapping("domains").items():
        check_plain_name(top, f"domains.{name}", name)
        domains[name] = _domain(_Reader(path, body if isinstance(body, dict) else {}, f"domains.{name}."), name,
                                isinstance(body, dict), roots.get(name))
    augmentations = {}
    aug_reader = _Reader(path, top.mapping("augmentations", {}), "augmentations.")
    for name in aug_reader.data:
        augmentations[name] = _overrides(aug_reader, name)
    runs: Dict[str, RunSpec] = {}
    seeds: Dict[str, Tuple[int, ...]] = {}
    for name, body in top.mapping("runs").items():
        check_plain_name(top, f"runs.{name}", name)
        r = _Reader(path, body if isinstance(body, dict) else {}, f"runs.{name}.")
        if not isinstance(body, dict):
            raise r.fail("", "must be a mapping")
        r.check_keys(("config", "source", "augmentation", "set", "first_stage", "iterations", "test_set", "seeds",
                      "resources", "release"))
        if "seeds" in r.data:
            seeds[name] = read_seeds(r)
        run = RunSpec(name, r.get("config", str, required=True), r.get("source", str, required=True),
                      r.get("augmentation", str, None), _overrides(r, "set"), r.get("first_stage", str, None),
                      r.get("iterations", int, None), _overrides(r, "test_set"), resources=read_resources(r),
                      release=_release_name(r))
        if run.source not in domains:
            raise r.fail("source", f"names no domain of the study ({', '.join(domains)})")
        if run.augmentation is not None and run.augmentation not in augmentations:
            raise r.fail("augmentation", f"names no augmentation of the study ({', '.join(augmentations)})")
        if not Path(run.config).is_file():
            raise r.fail("config", f"no such file: {run.config}")
        runs[name] = run
    for run in runs.values():
        if run.first_stage is not None and run.first_stage not in runs:
            raise InputError(f"runs.{run.name}.first_stage: names no run of the study", path)
    _check_acyclic(runs, path)
    runs, seed_groups = expand_seeds(runs, seeds, augmentations, path)
    _check_release_names(runs, path)
    known = set(runs) | set(seed_groups)
    tables = []
    for i, body in enumerate(top.get("tables", list, [])):
        r = _Reader(path, body if isinstance(body, dict) else {}, f"tables[{i}].")
        if not isinstance(body, dict):
            raise r.fail("", "must be a mapping")
        r.check_keys(("name", "title", "target", "rows", "metrics", "alpha", "level", "baselines", "paper", "labels"))
        rows = tuple(r.get("rows", list, required=True))
        metrics = tuple(r.get("metrics", list, list(METRICS)))
        table = TableSpec(check_plain_name(r, "name", r.get("name", str, required=True)),
                          r.get("title", str, required=True),
                          r.get("target", str, required=True), rows, metrics, r.get("alpha", float, 1.0),
                          r.get("level", str, None), r.mapping("baselines", {}), _paper(r, rows, metrics),
                          r.mapping("labels", {}))
        if table.target not in domains:
            raise r.fail("target", f"names no domain of the study ({', '.join(domains)})")
        for row in rows + tuple(table.baselines) + tuple(table.baselines.values()):
            if row not in known:
                raise r.fail("rows", f"{row!r} names no run of the study")
        for row, base in table.baselines.items():
            if row not in rows or base not in rows or rows.index(base) >= rows.index(row):
                raise r.fail("baselines", f"{row} -> {base}: both must be rows of the table, the baseline first")
        for m in metrics:
            if m not in METRICS:
                raise r.fail("metrics", f"unknown metric {m!r} (known: {', '.join(METRICS)})")
        if not table.alpha > 0:
            raise r.fail("alpha", "must be > 0")
        tables.append(table)
    one_seed = {n: run for n, run in runs.items() if n not in seed_groups}
    sweeps = [_sweep(_Reader(path, body if isinstance(body, dict) else {}, f"sweeps[{i}]."), domains, one_seed)
              for i, body in enumerate(top.get("sweeps", list, []))]
    heatmaps = [_heatmaps(_Reader(path, body if isinstance(body, dict) else {}, f"heatmaps[{i}]."), domains, known)
                for i, body in enumerate(top.get("heatmaps", list, []))]
    gcs_panels = [_gcs_panels(_Reader(path, body if isinstance(body, dict) else {}, f"gcs_panels[{i}]."), tables)
                  for i, body in enumerate(top.get("gcs_panels", list, []))]
    names = [t.name for t in tables] + [sw.name for sw in sweeps] + [h.name for h in heatmaps] + [
        g.name for g in gcs_panels]
    if len(set(names)) != len(names):
        raise InputError("tables, sweeps, heatmaps, gcs_panels: two share a name", path)
    if not tables and not sweeps:
        raise InputError("a study needs at least one table or sweep", path)
    bootstrap = top.get("bootstrap", int, 500)
    if bootstrap < 2:
        raise top.fail("bootstrap", "needs at least 2 replicates")
    return StudySpec(top.get("name", str, required=True), str(path), top.get("description", str, ""), domains,
                     augmentations, runs, tuple(tables), bootstrap, tuple(sweeps), tuple(heatmaps),
                     tuple(gcs_panels), seed_groups, read_resources(top))


def _domain(r: _Reader, name: str, is_mapping: bool, root: Optional[str]) -> DomainSpec:
    """One domain of ``domains`` (``root``: the ``--root`` given for it, else the spec's, expanded)."""
    if not is_mapping:
        raise r.fail("", "must be a mapping")
    r.check_keys(("root", "preset", "domain", "frames", "seed", "val_fraction", "set"))
    written = r.get("root", str, required=True)
    domain = DomainSpec(name, root if root is not None else expand_root(written, f"{r.where}root", r.path),
                        r.get("preset", str, None), r.get("frames", int, 1200), r.get("seed", int, 0),
                        r.get("val_fraction", float, 200 / 1200), _overrides(r, "set"), r.get("domain", str, None))
    if domain.overrides and domain.preset is None:
        raise r.fail("set", "changes a simulated domain's preset: name the preset")
    if domain.domain is not None and domain.preset is not None:
        raise r.fail("domain", "is the kind of a real dataset: a simulated domain (preset) has its kind in "
                               "its domain.json; give one of preset and domain")
    if domain.domain is not None and domain.domain not in REAL_KINDS:
        raise r.fail("domain", f"unknown kind {domain.domain!r} (known: {', '.join(REAL_KINDS)})")
    return domain


def _heatmaps(r: _Reader, domains: Dict[str, DomainSpec], runs) -> HeatmapSpec:
    if not r.data:
        raise r.fail("", "must be a non-empty mapping")
    r.check_keys(("name", "title", "target", "runs", "frames", "labels"))
    spec = HeatmapSpec(check_plain_name(r, "name", r.get("name", str, required=True)),
                       r.get("title", str, required=True),
                       r.get("target", str, required=True), tuple(r.get("runs", list, required=True)),
                       r.get("frames", int, 2), r.mapping("labels", {}))
    if spec.target not in domains:
        raise r.fail("target", f"names no domain of the study ({', '.join(domains)})")
    for run in spec.runs:
        if run not in runs:
            raise r.fail("runs", f"{run!r} names no run of the study")
    if not 1 <= spec.frames <= 20:
        raise r.fail("frames", "must be 1 to 20")
    return spec


def _gcs_panels(r: _Reader, tables: List[TableSpec]) -> GcsPanelsSpec:
    """``{name, title, panels: [[table, row], ...], columns, labels: {"table/row": title}}``."""
    if not r.data:
        raise r.fail("", "must be a non-empty mapping")
    r.check_keys(("name", "title", "panels", "columns", "labels"))
    by_name = {t.name: t for t in tables}
    panels = []
    for k, entry in enumerate(r.get("panels", list, required=True)):
        if not (isinstance(entry, list) and len(entry) == 2 and all(isinstance(e, str) for e in entry)):
            raise r.fail(f"panels[{k}]", "must be [table, row]")
        table, row = entry
        if table not in by_name:
            raise r.fail(f"panels[{k}]", f"{table!r} names no table of the study")
        if row not in by_name[table].baselines:
            raise r.fail(f"panels[{k}]", f"{row!r} is not a compared row of table {table} (one with a baseline)")
        panels.append((table, row))
    if not 1 <= len(panels) <= 26:
        raise r.fail("panels", "needs 1 to 26 panels (lettered a to z)")
    spec = GcsPanelsSpec(check_plain_name(r, "name", r.get("name", str, required=True)),
                         r.get("title", str, required=True), tuple(panels),
                         r.get("columns", int, 3), {str(k): str(v) for k, v in r.mapping("labels", {}).items()})
    if spec.columns < 1:
        raise r.fail("columns", "must be >= 1")
    for key in spec.labels:
        if tuple(key.split("/", 1)) not in spec.panels:
            raise r.fail(f"labels.{key}", "names no panel (use table/row)")
    return spec


def _sweep(r: _Reader, domains: Dict[str, DomainSpec], runs: Dict[str, RunSpec]) -> SweepSpec:
    if not r.data:
        raise r.fail("", "must be a non-empty mapping")
    r.check_keys(("name", "title", "parameter", "runs", "targets", "metrics", "alpha", "labels"))
    targets = {}
    for dom, value in r.mapping("targets").items():
        if dom not in domains:
            raise r.fail("targets", f"{dom!r} names no domain of the study")
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise r.fail(f"targets.{dom}", "must be the parameter's value (a finite number)")
        targets[dom] = float(value)
    if len(targets) < 2:
        raise r.fail("targets", "a sweep needs at least two targets")
    sweep = SweepSpec(check_plain_name(r, "name", r.get("name", str, required=True)),
                      r.get("title", str, required=True),
                      r.get("parameter", str, required=True), tuple(r.get("runs", list, required=True)), targets,
                      tuple(r.get("metrics", list, list(METRICS))), r.get("alpha", float, 1.0), r.mapping("labels", {}))
    for run in sweep.runs:
        if run not in runs:
            raise r.fail("runs", f"{run!r} names no run of the study (a sweep takes runs of one training seed)")
    for m in sweep.metrics:
        if m not in METRICS:
            raise r.fail("metrics", f"unknown metric {m!r} (known: {', '.join(METRICS)})")
    return sweep


def _paper(reader: _Reader, rows: Tuple[str, ...], metrics: Tuple[str, ...]) -> Dict[str, Dict[str, float]]:
    """``paper: {row: {metric: AP}}`` or ``{row: [AP per metric, in the table's metric order]}``."""
    out: Dict[str, Dict[str, float]] = {}
    for row, values in reader.mapping("paper", {}).items():
        if row not in rows:
            raise reader.fail(f"paper.{row}", "is not a row of the table")
        if isinstance(values, list):
            if len(values) != len(metrics):
                raise reader.fail(f"paper.{row}", f"needs {len(metrics)} values, one per metric")
            values = dict(zip(metrics, values))
        if not isinstance(values, dict) or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                                   for v in values.values()):
            raise reader.fail(f"paper.{row}", "must map metrics to finite numbers")
        out[row] = {m: float(v) for m, v in values.items()}
    return out


def _release_name(r: _Reader) -> Optional[str]:
    """``release``: a plain ``.pt`` file name (it lands inside the release folder)."""
    name = r.get("release", str, None)
    if name is not None and (not name.endswith(".pt") or Path(name).name != name or name.startswith(".")):
        raise r.fail("release", f"must be a file name ending in .pt, without a folder (not {name!r})")
    return name


def _check_release_names(runs: Mapping[str, RunSpec], path: Path) -> None:
    """No two runs publish to the same file (a ``release`` name or another run's ``<name>.pt``)."""
    owner: Dict[str, str] = {}
    for name, run in runs.items():
        file = run.release or f"{name}.pt"
        if file in owner:
            raise InputError(f"runs.{name}: publishes to {file}, as runs.{owner[file]} does; "
                             f"give one of them another release name", path)
        owner[file] = name


def _check_acyclic(runs: Dict[str, RunSpec], path: Path) -> None:
    for name in runs:
        seen, cur = set(), name
        while cur is not None:
            if cur in seen:
                raise InputError(f"runs.{name}.first_stage: the first stages form a cycle", path)
            seen.add(cur)
            cur = runs[cur].first_stage
