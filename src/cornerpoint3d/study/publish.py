"""``study publish``: copy a study's finished runs into the release folder, small where it is safe.

For each run of the chosen tables (in training order, first stages first) that the release
folder does not hold yet:

1. its checkpoint is tested as float32 and as stored in float16 (half the file), on every
   target the spec evaluates it on and on its own source domain (the manifest's
   within-domain val APs); the float32 tests the study already ran are reused;
2. where float16 moves an AP by more than ``tolerance`` and the model has large tensors (a
   two-stage model's RoI head), the same again with only those in float16 (``float16-large``,
   ``engine.release_storage``);
3. it is written to ``CHECKPOINTS/<run name>.pt`` (or the file its ``release`` key names) in
   the first of float16, float16-large and float32 whose every AP of every one of those tests
   (the table's level, R40, all four metrics) stayed within ``tolerance`` points; a second
   stage's stored ``train.init_from`` is pointed at its published first stage, so that the
   folder alone identifies both (``shipped_run_ids``);
4. the folder's ``MANIFEST.json`` is rewritten (:mod:`cornerpoint3d.study.manifest`).

Every step that is done is skipped when the command runs again; each file is written whole.
With ``finished_only`` the runs still training are left for a later call (a study published
as it goes, so that what is finished ships even if the study folder is lost).
"""

from __future__ import annotations

import fnmatch
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.runner import (LOGS_DIR, PlannedRun, evaluation_request, plan, run_tests, shipped_run_ids,
                                        test_folder)
from cornerpoint3d.study.spec import METRICS, StudySpec

PUBLISH_DIR = "publish"  # inside the study folder: float16 candidates and their tests


@dataclass(frozen=True)
class Published:
    """What :func:`publish` decided for one run."""

    run: str
    file: Path
    storage: str
    changes: Dict[str, float]  # storage tried -> the largest |AP(stored) - AP(float32)| over the tests, points
    tests: Tuple[str, ...]  # the targets the changes were measured on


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
            for name in (m for row in t.rows for m in spec.members(row)):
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


def choose_storage(changes: Dict[str, float], tolerance: float) -> str:
    """The first of float16 and float16-large (those tried, in ``changes``) that kept every AP
    within ``tolerance`` points, else float32."""
    for storage in CANDIDATE_STORAGES:
        if storage in changes and changes[storage] <= tolerance:
            return storage
    return "float32"


#: what publish tries before float32, smallest file first
CANDIDATE_STORAGES = ("float16", "float16-large")


def _release_copy(src: Path, dst: Path, storage: str, init_from: Optional[str]) -> None:
    """``src`` (a release checkpoint) written to ``dst`` with ``storage`` weights and, for a second
    stage, ``train.init_from`` naming its published first stage; the release note is kept."""
    import torch

    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.engine.release_storage import stored_weights
    from cornerpoint3d.io_utils import atomic_save_with

    ckpt = load_checkpoint(src)
    ckpt["model"] = stored_weights(ckpt["model"], storage)
    config = json.loads(json.dumps(ckpt["config"]))
    if init_from is not None:
        config.setdefault("train", {})["init_from"] = init_from
    ckpt["config"] = config
    ckpt["release"] = dict(ckpt.get("release") or {}, storage=storage)
    atomic_save_with(dst, lambda f: torch.save(ckpt, f))


def _applies(checkpoint: Path, storage: str) -> bool:
    """Whether ``storage`` stores this checkpoint differently from float32 (and from float16)."""
    if storage == "float16":
        return True
    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.engine.release_storage import has_large_tensors

    return has_large_tensors(load_checkpoint(checkpoint)["model"])


def publish(spec: StudySpec, study_dir: Path, checkpoints: Path, tables: Sequence[str], tolerance: float = 0.1,
            jobs: int = 1, log: Callable[[str], None] = print, finished_only: bool = False) -> List[Published]:
    """Publish the runs of ``tables`` (names) from ``study_dir`` into ``checkpoints`` (module doc).

    A run without a checkpoint is an error, unless ``finished_only``: then it is named in the
    log and left for a later call.
    """
    from cornerpoint3d.study.manifest import write_manifest

    study_dir, checkpoints = Path(study_dir), Path(checkpoints)
    checkpoints.mkdir(parents=True, exist_ok=True)
    planned = plan(spec, study_dir, checkpoints)
    names = runs_of_tables(spec, tables)
    todo = [n for n in names if planned[n].shipped is None]
    missing = [n for n in todo if not planned[n].trained]
    if missing and finished_only:
        log(f"study publish: {len(missing)} runs not finished yet, left for a later call: {', '.join(missing)}")
        todo = [n for n in todo if planned[n].trained]
    elif missing:
        raise InputError(f"{len(missing)} runs have no checkpoint yet: {', '.join(missing)} "
                         f"(cornerpoint3d study run {spec.path} --out {study_dir})")
    work = study_dir / PUBLISH_DIR
    work.mkdir(parents=True, exist_ok=True)
    changes: Dict[str, Dict[str, float]] = {n: {} for n in todo}
    undecided = list(todo)
    for storage in CANDIDATE_STORAGES:  # each candidate only for the runs the smaller ones failed
        tests: List[Tuple[str, Any, Tuple[str, str]]] = []
        pairs: Dict[str, List[Tuple[Path, Path]]] = {}
        for name in undecided:
            run = planned[name]
            if not _applies(run.checkpoint, storage):
                continue
            candidate = work / f"{run.run_id}.{storage}.pt"
            if not candidate.is_file():
                _release_copy(run.checkpoint, candidate, storage, None)
            for target in _targets(spec, name):
                full = test_folder(study_dir, run, target)
                stored = work / "tests" / f"{full.name}.{storage}"
                pairs.setdefault(name, []).append((full, stored))
                for ckpt, folder, kind in ((run.checkpoint, full, "float32"), (candidate, stored, storage)):
                    if not (folder / "metrics.json").is_file():
                        # a family: a first stage and the runs built on it, stored alike (they may share its pass)
                        tests.append((f"test {name} ({kind}) on {target}",
                                      evaluation_request(spec, run, target, folder, ckpt),
                                      (spec.stages(name)[-1], kind)))
        run_tests(tests, jobs, study_dir / LOGS_DIR, log)
        for name, measured in pairs.items():
            changes[name][storage] = round(max(
                max(abs(a[m] - b[m]) for m in METRICS)
                for a, b in ((table_aps(full / "metrics.json"), table_aps(stored / "metrics.json"))
                             for full, stored in measured)), 3)
        undecided = [n for n in undecided if choose_storage(changes[n], tolerance) == "float32"]

    done: List[Published] = []
    published_file: Dict[str, Path] = {n: planned[n].shipped for n in names if planned[n].shipped is not None}
    for name in todo:
        run: PlannedRun = planned[name]
        storage = choose_storage(changes[name], tolerance)
        first = run.spec.first_stage
        init_from = str(published_file[first]) if first else None
        dst = checkpoints / (run.spec.release or f"{name}.pt")
        _release_copy(run.checkpoint, dst, storage, init_from)
        published_file[name] = dst
        targets = tuple(_targets(spec, name))
        done.append(Published(name, dst, storage, changes[name], targets))
        tried = ", ".join(f"{k} {v:.2f}" for k, v in changes[name].items())
        log(f"study publish: {dst} ({storage}; largest AP change {tried} on {', '.join(targets)})")
    ids = shipped_run_ids(checkpoints)
    lost = [p.run for p in done if planned[p.run].weights_hash not in ids]
    if lost:  # would be a bug: the folder must identify what it holds
        raise InputError(f"published checkpoints not recognised as their runs: {', '.join(lost)}", checkpoints)
    path = write_manifest(spec, study_dir, checkpoints)
    log(f"study publish: {len(done)} checkpoints written, manifest {path}")
    return done
