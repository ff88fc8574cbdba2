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
4. the first stages are decided before the second stages, and a second stage's candidates keep
   its first stage's tensors as that one is published (float16 or float32; recorded as the
   release note's ``first_stage_storage``), with float32 for the rest as a last candidate where
   they are float16. So a published second stage holds its published first stage's weights, and
   a test of the two from the release folder shares the first stage's pass over the frames
   (:mod:`cornerpoint3d.engine.first_stage_sharing`). Only when every candidate fails is the
   whole second stage float32;
5. the folder's ``MANIFEST.json`` is rewritten (:mod:`cornerpoint3d.study.manifest`).

Every step that is done is skipped when the command runs again; each file is written whole.
With ``finished_only`` the runs still training are left for a later call (a study published
as it goes, so that what is finished ships even if the study folder is lost).
"""

from __future__ import annotations

import fnmatch
import json
import shutil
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
    first_stage_storage: Optional[str] = None  # a second stage's: how its first stage's tensors are kept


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


def _release_copy(src: Path, dst: Path, storage: str, init_from: Optional[str],
                  first_stage_storage: Optional[str] = None) -> None:
    """``src`` (a release checkpoint) written to ``dst`` with ``storage`` weights (a second stage's
    first-stage tensors with ``first_stage_storage``'s) and, for a second stage, ``train.init_from``
    naming its published first stage; the release note is kept."""
    import torch

    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.engine.release_storage import stored_weights
    from cornerpoint3d.io_utils import atomic_save_with

    ckpt = load_checkpoint(src)
    ckpt["model"] = stored_weights(ckpt["model"], storage, first_stage_storage)
    config = json.loads(json.dumps(ckpt["config"]))
    if init_from is not None:
        config.setdefault("train", {})["init_from"] = init_from
    ckpt["config"] = config
    ckpt["release"] = dict(ckpt.get("release") or {}, storage=storage,
                           **({"first_stage_storage": first_stage_storage} if first_stage_storage else {}))
    atomic_save_with(dst, lambda f: torch.save(ckpt, f))


def _first_stage_storage(spec: StudySpec, planned: Dict[str, PlannedRun], name: str,
                         changes: Dict[str, Dict[str, float]], tolerance: float) -> str:
    """How the first stage of second stage ``name`` is published: as decided by this call, or as
    the release folder's file stores it."""
    first = spec.runs[name].first_stage
    if first in changes:
        return choose_storage(changes[first], tolerance)
    from cornerpoint3d.engine.checkpoint import load_checkpoint

    return (load_checkpoint(planned[first].shipped).get("release") or {}).get("storage", "float32")


def _try_storages(spec: StudySpec, planned: Dict[str, PlannedRun], study_dir: Path, work: Path, names: Sequence[str],
                  firsts_as: Dict[str, str], changes: Dict[str, Dict[str, float]], tolerance: float, jobs: int,
                  log: Callable[[str], None]) -> None:
    """Test ``names``' candidates, smallest first, each only for the runs the smaller ones failed;
    ``changes[name][storage]``: the largest AP change of each candidate tried. A second stage's
    candidates keep its first stage's tensors as ``firsts_as`` says, and its last candidate is
    float32 with them (where they are float16)."""
    undecided = list(names)
    for storage in CANDIDATE_STORAGES + (("float32",) if firsts_as else ()):
        tests: List[Tuple[str, Any, Tuple[str, str]]] = []
        pairs: Dict[str, List[Tuple[Path, Path]]] = {}
        for name in undecided:
            run = planned[name]
            first_as = firsts_as.get(name)
            if not _applies(run.checkpoint, storage, first_as):
                continue
            tag = storage + (".first-float16" if first_as == "float16" else "")
            candidate = work / f"{run.run_id}.{tag}.pt"
            fresh = not _candidate_as(candidate, first_as)  # none yet, or one an older publish wrote otherwise
            if fresh:
                _release_copy(run.checkpoint, candidate, storage, None, first_as)
            for target in _targets(spec, name):
                full = test_folder(study_dir, run, target)
                stored = work / "tests" / f"{full.name}.{tag}"
                if fresh:  # its tests were of another candidate
                    shutil.rmtree(stored, ignore_errors=True)
                pairs.setdefault(name, []).append((full, stored))
                for ckpt, folder, kind, weights in ((run.checkpoint, full, "float32", "float32"),
                                                    (candidate, stored, tag, first_as or storage)):
                    if not (folder / "metrics.json").is_file():
                        # a family: a first stage and the runs built on it, its weights alike (they may share its pass)
                        tests.append((f"test {name} ({kind}) on {target}",
                                      evaluation_request(spec, run, target, folder, ckpt),
                                      (spec.stages(name)[-1], weights)))
        run_tests(tests, jobs, study_dir / LOGS_DIR, log)
        for name, measured in pairs.items():
            changes[name][storage] = round(max(
                max(abs(a[m] - b[m]) for m in METRICS)
                for a, b in ((table_aps(full / "metrics.json"), table_aps(stored / "metrics.json"))
                             for full, stored in measured)), 3)
        undecided = [n for n in undecided if not any(v <= tolerance for v in changes[n].values())]


def _candidate_as(candidate: Path, first_stage_storage: Optional[str]) -> bool:
    """Whether ``candidate`` exists and keeps a second stage's first-stage tensors as
    ``first_stage_storage`` says (its release note; a first stage's has none)."""
    if not candidate.is_file():
        return False
    from cornerpoint3d.engine.checkpoint import load_checkpoint

    return (load_checkpoint(candidate).get("release") or {}).get("first_stage_storage") == first_stage_storage


def _applies(checkpoint: Path, storage: str, first_stage_storage: Optional[str] = None) -> bool:
    """Whether ``storage`` (with the first stage as ``first_stage_storage``) stores this checkpoint
    differently from the study's float32 one and from the candidates before it."""
    if storage == "float16":
        return True
    if storage == "float32":
        return first_stage_storage == "float16"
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
    firsts = [n for n in todo if not spec.runs[n].first_stage]
    _try_storages(spec, planned, study_dir, work, firsts, {}, changes, tolerance, jobs, log)
    # a second stage keeps its first stage's tensors as that one is published: the same weights,
    # so that a test of the two shares the first stage's pass over the frames
    firsts_as = {n: _first_stage_storage(spec, planned, n, changes, tolerance) for n in todo
                 if spec.runs[n].first_stage}
    _try_storages(spec, planned, study_dir, work, list(firsts_as), firsts_as, changes, tolerance, jobs, log)

    done: List[Published] = []
    published_file: Dict[str, Path] = {n: planned[n].shipped for n in names if planned[n].shipped is not None}
    for name in todo:
        run: PlannedRun = planned[name]
        storage = choose_storage(changes[name], tolerance)
        first = run.spec.first_stage
        first_as = None
        if first:  # as published where the chosen candidate kept it so, else float32 like the rest
            first_as = firsts_as[name] if changes[name].get(storage, float("inf")) <= tolerance else "float32"
        init_from = str(published_file[first]) if first else None
        dst = checkpoints / (run.spec.release or f"{name}.pt")
        _release_copy(run.checkpoint, dst, storage, init_from, first_as)
        published_file[name] = dst
        targets = tuple(_targets(spec, name))
        done.append(Published(name, dst, storage, changes[name], targets, first_as))
        tried = ", ".join(f"{k} {v:.2f}" for k, v in changes[name].items())
        log(f"study publish: {dst} ({storage}" + (f", its first stage {first_as}" if first_as else "")
            + f"; largest AP change {tried} on {', '.join(targets)})")
    ids = shipped_run_ids(checkpoints)
    lost = [p.run for p in done if planned[p.run].weights_hash not in ids]
    if lost:  # would be a bug: the folder must identify what it holds
        raise InputError(f"published checkpoints not recognised as their runs: {', '.join(lost)}", checkpoints)
    path = write_manifest(spec, study_dir, checkpoints)
    log(f"study publish: {len(done)} checkpoints written, manifest {path}")
    return done
