"""``study publish``: copy a study's finished runs into the release folder, small where it is safe.

For each run of the chosen tables (in training order, first stages first) that the release
folder does not hold yet:

1. its checkpoint is tested, as float32 and stored in float16 (half the file), on every
   target the spec evaluates it on and on its own source domain (the manifest's
   within-domain val APs); the float32 tests the study already ran are reused;
2. it is written to ``CHECKPOINTS/<run name>.pt`` in float16 when every AP of every one of
   those tests (the table's level, R40, all four metrics) moved by at most ``tolerance``
   points, else in float32; a second stage's stored ``train.init_from`` is pointed at its
   published first stage, so that the folder alone identifies both (``shipped_run_ids``);
3. the folder's ``MANIFEST.json`` is rewritten (:mod:`cornerpoint3d.study.manifest`).

Every step that is done is skipped when the command runs again; each file is written whole.
"""

from __future__ import annotations

import fnmatch
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.runner import LOGS_DIR, PlannedRun, plan, run_tests, shipped_run_ids, test_folder
from cornerpoint3d.study.spec import METRICS, StudySpec

PUBLISH_DIR = "publish"  # inside the study folder: float16 candidates and their tests


@dataclass(frozen=True)
class Published:
    """What :func:`publish` decided for one run."""

    run: str
    file: Path
    storage: str
    largest_change: float  # the largest |AP(float16) - AP(float32)| over the tests, points
    tests: Tuple[str, ...]  # the targets the change was measured on


def tables_matching(spec: StudySpec, patterns: Sequence[str]) -> List[str]:
    """The spec's table names matching any of the shell-style ``patterns`` (``main_*``)."""
    names = [t.name for t in spec.tables]
    chosen = [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(n, p) for n in names)]
    if unmatched:
        raise InputError(f"no table of the study matches {', '.join(unmatched)} (tables: {', '.join(names)})",
                         spec.path)
    return chosen


def runs_of_tables(spec: StudySpec, tables: Sequence[str]) -> List[str]:
    """The runs the tables show and the first stages they start from, in training order."""
    wanted = set()
    for t in spec.tables:
        if t.name in tables:
            for name in t.rows:
                while name:
                    wanted.add(name)
                    name = spec.runs[name].first_stage
    return [n for n in spec.training_order() if n in wanted]


def table_aps(metrics_file: Path) -> Dict[str, float]:
    """Car APs (R40) of a test's ``metrics.json`` at Moderate (KITTI protocol) or overall."""
    metrics = json.loads(metrics_file.read_text())
    level = "moderate" if metrics["protocol"] == "kitti" else "overall"
    return {m: float(metrics["results"]["Car"][m]["R40"][level]) for m in METRICS}


def _targets(spec: StudySpec, name: str) -> List[str]:
    """Where the spec tests run ``name``, and its own source domain (first)."""
    run = spec.runs[name]
    found = [run.source]
    for n, target in spec.evaluations():
        if n == name and target not in found:
            found.append(target)
    return found


def _release_copy(src: Path, dst: Path, storage: str, init_from: Optional[str]) -> None:
    """``src`` (a release checkpoint) written to ``dst`` with ``storage`` weights and, for a second
    stage, ``train.init_from`` naming its published first stage; the release note is kept."""
    import torch

    from cornerpoint3d.engine.checkpoint import STORAGE_DTYPES, load_checkpoint
    from cornerpoint3d.io_utils import atomic_save_with

    ckpt = load_checkpoint(src)
    dtype = STORAGE_DTYPES[storage]
    ckpt["model"] = {k: (v.to(dtype) if v.is_floating_point() else v) for k, v in ckpt["model"].items()}
    config = json.loads(json.dumps(ckpt["config"]))
    if init_from is not None:
        config.setdefault("train", {})["init_from"] = init_from
    ckpt["config"] = config
    ckpt["release"] = dict(ckpt.get("release") or {}, storage=storage)
    atomic_save_with(dst, lambda f: torch.save(ckpt, f))


def publish(spec: StudySpec, study_dir: Path, checkpoints: Path, tables: Sequence[str], tolerance: float = 0.1,
            jobs: int = 1, log: Callable[[str], None] = print) -> List[Published]:
    """Publish the runs of ``tables`` (names) from ``study_dir`` into ``checkpoints`` (module doc)."""
    from cornerpoint3d.engine.api import TestRequest
    from cornerpoint3d.study.manifest import write_manifest

    study_dir, checkpoints = Path(study_dir), Path(checkpoints)
    checkpoints.mkdir(parents=True, exist_ok=True)
    planned = plan(spec, study_dir, checkpoints)
    names = runs_of_tables(spec, tables)
    todo = [n for n in names if planned[n].shipped is None]
    missing = [n for n in todo if not planned[n].trained]
    if missing:
        raise InputError(f"{len(missing)} runs have no checkpoint yet: {', '.join(missing)} "
                         f"(cornerpoint3d study run {spec.path} --out {study_dir})")
    work = study_dir / PUBLISH_DIR
    work.mkdir(parents=True, exist_ok=True)
    tests: List[Tuple[str, Any]] = []
    pairs: Dict[str, List[Tuple[str, Path, Path]]] = {}
    for name in todo:
        run = planned[name]
        candidate = work / f"{run.run_id}.float16.pt"
        if not candidate.is_file():
            _release_copy(run.checkpoint, candidate, "float16", None)
        for target in _targets(spec, name):
            full = test_folder(study_dir, run, target)
            half = work / "tests" / f"{full.name}.float16"
            pairs.setdefault(name, []).append((target, full, half))
            for ckpt, folder, kind in ((run.checkpoint, full, "float32"), (candidate, half, "float16")):
                if not (folder / "metrics.json").is_file():
                    tests.append((f"test {name} ({kind}) on {target}",
                                  TestRequest(ckpt=str(ckpt), data=spec.domains[target].root, out=str(folder),
                                              overrides=run.spec.test_overrides)))
    run_tests(tests, jobs, study_dir / LOGS_DIR, log)

    done: List[Published] = []
    published_file: Dict[str, Path] = {n: planned[n].shipped for n in names if planned[n].shipped is not None}
    for name in todo:
        run: PlannedRun = planned[name]
        change = 0.0
        for target, full, half in pairs[name]:
            a, b = table_aps(full / "metrics.json"), table_aps(half / "metrics.json")
            change = max(change, max(abs(a[m] - b[m]) for m in METRICS))
        storage = "float16" if change <= tolerance else "float32"
        first = run.spec.first_stage
        init_from = str(published_file[first]) if first else None
        dst = checkpoints / f"{name}.pt"
        _release_copy(run.checkpoint, dst, storage, init_from)
        published_file[name] = dst
        done.append(Published(name, dst, storage, round(change, 3), tuple(t for t, _, _ in pairs[name])))
        log(f"study publish: {dst} ({storage}; largest AP change in float16 {change:.2f} "
            f"on {', '.join(t for t, _, _ in pairs[name])})")
    ids = shipped_run_ids(checkpoints)
    lost = [p.run for p in done if planned[p.run].weights_hash not in ids]
    if lost:  # would be a bug: the folder must identify what it holds
        raise InputError(f"published checkpoints not recognised as their runs: {', '.join(lost)}", checkpoints)
    path = write_manifest(spec, study_dir, checkpoints)
    log(f"study publish: {len(done)} checkpoints written, manifest {path}")
    return done
