"""How far a study folder is (``cornerpoint3d study status``): its domains, trainings and tests.

It only reads: the run folders' checkpoints and ``train_log.csv``, the tests' ``metrics.json``
and who holds the folders' locks (:func:`cornerpoint3d.folder_lock.lock_holder`), so it may run
while ``study run`` works in the folder. The runs are planned as ``study run`` plans them
(:func:`cornerpoint3d.study.runner.plan`, with the same release folder), so that a run another
release checkpoint stands for counts as reused, not as waiting.

A training is *done* (its run folder holds the model), *reused* (a release checkpoint stands
for it), *running* (a process holds its folder's lock: the PID, the iteration it has logged,
and at its last logged seconds per iteration the time left), *stopped* (checkpoints but no
holder: ``study run`` resumes it from the last one) or *waiting*; a waiting training is
expected to take as long as the finished ones of its config, source and iterations took. A
test is *done* (its ``metrics.json``), *running* (its folder's lock is held) or *waiting*.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from cornerpoint3d.folder_lock import lock_holder
from cornerpoint3d.study.runner import (MODEL_FILE, domain_missing, needed_runs, needed_splits, plan, simulated,
                                        test_folder)
from cornerpoint3d.study.spec import StudySpec

#: a training's states, in the order the summary counts them
TRAINING_STATES = ("done", "reused", "running", "stopped", "waiting")
TEST_STATES = ("done", "running", "waiting")


@dataclass(frozen=True)
class TrainingState:
    """One run folder of the study (runs that share their weights share it: the first names it).

    Attributes:
        state: one of :data:`TRAINING_STATES` (module doc).
        holder: the PID writing the folder (running only).
        iteration: the last iteration a running training logged, the one a stopped training
            saved (and resumes from); total: its iterations (from the latest checkpoint:
            ``None`` before the first).
        seconds_per_iteration: of its last ``train_log.csv`` row; minutes_left: at that pace,
            or for a waiting training the time finished trainings of the same config, source
            and iterations took (their median; ``None``: none has finished).
    """

    name: str
    run_id: str
    state: str
    holder: Optional[int] = None
    iteration: Optional[int] = None
    total: Optional[int] = None
    seconds_per_iteration: Optional[float] = None
    minutes_left: Optional[float] = None


@dataclass(frozen=True)
class StudyStatus:
    """A study folder's progress (module doc); ``holder``: the PID of the ``study run`` holding
    the folder, ``domains``: each domain the study still reads, whether it is ready."""

    name: str
    spec: str
    folder: str
    holder: Optional[int]
    domains: Dict[str, bool]
    trainings: List[TrainingState]
    tests: Dict[str, List[str]]

    def counts(self) -> Dict[str, Dict[str, int]]:
        """How many trainings and tests are in each state."""
        return {"trainings": {s: sum(t.state == s for t in self.trainings) for s in TRAINING_STATES},
                "tests": {s: len(self.tests[s]) for s in TEST_STATES}}

    def to_json(self) -> Dict[str, Any]:
        return {"name": self.name, "spec": self.spec, "folder": self.folder, "holder": self.holder,
                "domains": self.domains, "counts": self.counts(), "trainings": [asdict(t) for t in self.trainings],
                "tests": self.tests}


def study_status(spec: StudySpec, out: Path, shipped: Optional[Path] = Path("checkpoints")) -> StudyStatus:
    """The progress of ``spec``'s study folder ``out`` (``shipped``: the release folder ``study
    run`` reuses checkpoints from, ``None`` for none)."""
    out = Path(out)
    planned = plan(spec, out, shipped)
    trainings: List[TrainingState] = []
    folders = set()
    for name in needed_runs(spec):
        run = planned[name]
        if run.folder in folders:
            continue
        folders.add(run.folder)
        if run.shipped is not None:
            trainings.append(TrainingState(name, run.run_id, "reused"))
        else:
            trainings.append(_training_state(name, run.run_id, run.folder))
    trainings = _estimated(spec, planned, trainings)
    tests: Dict[str, List[str]] = {s: [] for s in TEST_STATES}
    seen = set()
    for name, target in spec.evaluations():
        folder = test_folder(out, planned[name], target)
        if folder in seen:
            continue
        seen.add(folder)
        state = ("done" if (folder / "metrics.json").is_file()
                 else "running" if lock_holder(folder) is not None else "waiting")
        tests[state].append(folder.name)
    domains = {n: not domain_missing(spec.domains[n], splits) for n, splits in needed_splits(spec, planned).items()
               if simulated(spec.domains[n])}
    return StudyStatus(spec.name, str(spec.path), str(out), lock_holder(out), domains, trainings, tests)


def _training_state(name: str, run_id: str, folder: Path) -> TrainingState:
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    if (folder / MODEL_FILE).is_file():
        return TrainingState(name, run_id, "done")
    holder = lock_holder(folder)
    latest = CheckpointDirectory(folder / CHECKPOINT_DIR).latest()
    if holder is None and latest is None:
        return TrainingState(name, run_id, "waiting")
    saved, total = _saved_iteration(latest)
    if holder is None:  # it resumes from its last checkpoint: the log rows after it are dropped then
        return TrainingState(name, run_id, "stopped", None, saved, total)
    logged, per_iteration = _last_logged(folder)
    iteration = max((i for i in (saved, logged) if i is not None), default=None)
    left = None
    if None not in (iteration, total, per_iteration):
        left = round(max(0, total - iteration) * per_iteration / 60.0, 1)
    return TrainingState(name, run_id, "running", holder, iteration, total, per_iteration, left)


def _estimated(spec: StudySpec, planned: Dict[str, Any], trainings: List[TrainingState]) -> List[TrainingState]:
    """``trainings`` with each waiting one's ``minutes_left``: the median training time
    (``train_log.csv``) of the finished ones of the same config, source and iterations."""
    from cornerpoint3d.engine.run_log import training_seconds

    def recipe(name: str) -> Tuple[str, str, Optional[int]]:
        run = spec.runs[name]
        return run.config, run.source, run.iterations

    took: Dict[Tuple[str, str, Optional[int]], List[float]] = {}
    for t in trainings:
        seconds = training_seconds(planned[t.name].folder) if t.state == "done" else None
        if seconds:
            took.setdefault(recipe(t.name), []).append(seconds)
    out = []
    for t in trainings:
        times = sorted(took.get(recipe(t.name), []))
        if t.state == "waiting" and times:
            t = replace(t, minutes_left=round(times[len(times) // 2] / 60.0, 1))
        out.append(t)
    return out


def _saved_iteration(latest: Optional[Path]) -> Tuple[Optional[int], Optional[int]]:
    """``(iteration, total iterations)`` a checkpoint stored (``None`` each where unreadable)."""
    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.errors import InputError

    if latest is None:
        return None, None
    try:
        ckpt = load_checkpoint(latest, mmap=True)  # the counters only: the weights stay on disk
    except (InputError, OSError, RuntimeError):
        return None, None  # being written, or torn: the next look reads it
    total = ckpt.get("total_iterations")
    return int(ckpt["iteration"]), int(total) if total is not None else None


def _last_logged(folder: Path) -> Tuple[Optional[int], Optional[float]]:
    """``(iteration, seconds per iteration)`` of the last whole row of the run's ``train_log.csv``."""
    from cornerpoint3d.engine.run_log import CSV_NAME

    try:
        text = (folder / CSV_NAME).read_text(encoding="utf-8")
    except OSError:
        return None, None
    last: Tuple[Optional[int], Optional[float]] = (None, None)
    for row in csv.DictReader(io.StringIO(text)):
        try:
            last = (int(row["iteration"]), float(row["seconds_per_iteration"]))
        except (KeyError, TypeError, ValueError):
            break  # a torn last line of a row being written
    return last


def render_status(status: StudyStatus) -> str:
    """The status as the command prints it: a summary line per kind, then every training and
    test under way."""
    counts = status.counts()
    held = f"`study run` is working in it (process {status.holder})" if status.holder else "no `study run` in it"
    lines = [f"study {status.name} ({status.spec}) in {status.folder}: {held}"]
    if status.domains:
        ready = sum(status.domains.values())
        missing = [n for n, ok in status.domains.items() if not ok]
        lines.append(f"domains: {ready} of {len(status.domains)} ready" + (f" ({', '.join(missing)} to generate)"
                                                                            if missing else ""))
    lines.append(_summary("trainings", counts["trainings"], len(status.trainings)))
    for t in status.trainings:
        if t.state in ("running", "stopped"):
            lines.append("  " + _progress(t))
    left = _time_left(status.trainings)
    if left:
        lines.append("  " + left)
    lines.append(_summary("tests", counts["tests"], sum(counts["tests"].values())))
    lines += [f"  running  {name}" for name in status.tests["running"]]
    return "\n".join(lines)


def _time_left(trainings: List[TrainingState]) -> str:
    """The training time left in all: the running ones' at their pace, the waiting ones' as
    finished ones of their recipe and source took (those without one are counted, not guessed)."""
    todo = [t for t in trainings if t.state in ("running", "stopped", "waiting")]
    if not todo:
        return ""
    known = [t.minutes_left for t in todo if t.minutes_left is not None]
    unknown = len(todo) - len(known)
    text = f"time left: about {sum(known) / 60.0:.1f} h of training"
    side = sum(t.state == "running" for t in trainings)
    if side > 1:
        text += f" ({sum(known) / 60.0 / side:.1f} h with {side} side by side, as now)"
    if unknown:
        text += (f", and {unknown} training{'s' if unknown > 1 else ''} of a config and source that no finished "
                 "training shares (no estimate)")
    return text


def _summary(kind: str, counts: Dict[str, int], total: int) -> str:
    """``KIND: N of M done`` (a reused training counts as done, and is said so), then the rest by state."""
    done = counts["done"] + counts.get("reused", 0)
    reused = f" ({counts['reused']} reused)" if counts.get("reused") else ""
    rest = ", ".join(f"{n} {state}" for state, n in counts.items() if n and state not in ("done", "reused"))
    return f"{kind}: {done} of {total} done{reused}" + (f", {rest}" if rest else "")


def _progress(t: TrainingState) -> str:
    where = f"iteration {t.iteration}" if t.iteration is not None else "starting"
    if t.iteration is not None and t.total:
        where += f" of {t.total} ({100.0 * t.iteration / t.total:.0f} %)"
    if t.state == "stopped":
        return f"stopped  {t.run_id}: {where}; `study run` resumes it from its last checkpoint"
    pace = f", {t.seconds_per_iteration:.2f} s/it" if t.seconds_per_iteration is not None else ""
    left = f", about {t.minutes_left:.0f} min left" if t.minutes_left is not None else ""
    return f"running  {t.run_id} (process {t.holder}): {where}{pace}{left}"
