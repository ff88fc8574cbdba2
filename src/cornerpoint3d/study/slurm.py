"""``study run --executor slurm``: a study's jobs submitted to a SLURM cluster through submitit.

The jobs are the ones ``study run --jobs N`` runs side by side here
(:func:`cornerpoint3d.study.runner.study_jobs`): each training and each test, a second stage after
its first stage, a test after its run's training. On a node each job makes the same call (its
target on its request) through submitit (https://github.com/facebookincubator/submitit), which
writes the job's sbatch file, pickled call and output under ``OUT/slurm/<job id>/``. They are
submitted in the graph's order, each with ``--dependency=afterok:<the ids of the jobs it needs>``
and ``--kill-on-invalid-dep=yes``, so that a job whose prerequisite failed leaves the queue
instead of waiting in it forever (sbatch(1), "--dependency", "--kill-on-invalid-dep"). The call
returns once every job is queued, their ids in ``OUT/slurm/submitted.json``.

A job that reaches its time limit is requeued (up to 3 times, submitit's ``checkpoint`` protocol)
and its training resumes from its last checkpoint. The same ``study run`` again skips every
finished step, leaves the jobs still queued or running alone (the new jobs that need one depend
on its id) and submits again the steps whose job ended unfinished
(:mod:`cornerpoint3d.study.slurm_reconcile`). Each job's resources are the spec's ``resources``
for its kind (``train``, ``test``) and run, with the ``--slurm-*`` flags over them
(:func:`step_options`). submitit is imported only when a study is submitted (``pip install
'cornerpoint3d[cluster]'``); the nodes need the same Python with cornerpoint3d and submitit, and
the study folder on a file system they share (sbatch exports the submitting environment).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.parallel import SKIPPED, Job, use_threads
from cornerpoint3d.study.slurm_reconcile import StateLookup, read_submitted, reconcile, sacct_states
from cornerpoint3d.study.spec import StudySpec

SLURM_DIR, SUBMITTED_FILE = "slurm", "submitted.json"
#: what ``--executor slurm`` says without submitit
MISSING_PACKAGE = ("--executor slurm needs the Python package submitit: pip install 'cornerpoint3d[cluster]' "
                   "(or pip install 'submitit>=1.5')")

#: ``parameters(job, ids)``: an executor's parameters for ``job``, given the ids of the submitted jobs it needs
Parameters = Callable[[Job, List[str]], Dict[str, Any]]


#: a job's time limit (minutes) and CPUs where neither a flag nor the spec sets them
DEFAULT_MINUTES, DEFAULT_CPUS = 1440, 4


@dataclass(frozen=True)
class SlurmOptions:
    """The resources of one job of a study.

    Attributes:
        partition: SLURM partition (``None``: the cluster's default).
        minutes: time limit of a job.
        cpus: CPUs of a job (``--cpus-per-task``).
        gpus: GPUs of a job (``--gpus-per-node``; 0: none asked for).
        mem_gb: memory of a job in GiB (``None``: the partition's default).
    """

    partition: Optional[str] = None
    minutes: int = DEFAULT_MINUTES
    cpus: int = DEFAULT_CPUS
    gpus: int = 0
    mem_gb: Optional[int] = None


@dataclass(frozen=True)
class SlurmFlags:
    """``study run``'s ``--slurm-*`` flags: each given one (not ``None``) sets that
    :class:`SlurmOptions` field of every job, over the spec's ``resources``."""

    partition: Optional[str] = None
    minutes: Optional[int] = None
    cpus: Optional[int] = None
    gpus: Optional[int] = None
    mem_gb: Optional[int] = None


#: a spec's ``resources`` key (:mod:`cornerpoint3d.study.spec_resources`) -> the :class:`SlurmOptions` field
SPEC_FIELDS = {"partition": "partition", "time_min": "minutes", "cpus": "cpus", "gpus": "gpus", "mem_gb": "mem_gb"}


def step_options(spec: StudySpec, kind: str, run: str, flags: SlurmFlags) -> SlurmOptions:
    """The resources of run ``run``'s ``kind`` job (``train`` or ``test``): the defaults, then the
    spec's top-level ``resources.KIND``, the run's ``resources.KIND``, and the flags given."""
    values = {SPEC_FIELDS[k]: v for k, v in spec.resources.get(kind, {}).items()}
    values.update({SPEC_FIELDS[k]: v for k, v in spec.runs[run].resources.get(kind, {}).items()})
    values.update({k: v for k, v in dataclasses.asdict(flags).items() if v is not None})
    return SlurmOptions(**values)


def job_options(spec: StudySpec, job: Job, flags: SlurmFlags) -> SlurmOptions:
    """:func:`step_options` of a study job, named ``train RUN`` or ``test RUN on TARGET``
    (:func:`cornerpoint3d.study.runner.study_jobs`; run names hold no space,
    :func:`cornerpoint3d.study.spec.check_plain_name`)."""
    kind, run = job.name.split(" ")[:2]
    return step_options(spec, kind, run, flags)


def check_gpus(spec: StudySpec, runs: Sequence[str], flags: SlurmFlags, device: Optional[str]) -> None:
    """With ``--device cuda``, every training of ``runs`` must ask for a GPU.

    Raises:
        InputError: naming the first run whose training job has none.
    """
    if device != "cuda":
        return
    for run in runs:
        if step_options(spec, "train", run, flags).gpus == 0:
            raise InputError(f"--device cuda with --executor slurm needs --slurm-gpus N or the spec's "
                             f"resources.train.gpus (the GPUs of each training job; run {run} has none)")


def job_parameters(options: SlurmOptions, name: str, after: Sequence[str]) -> Dict[str, Any]:
    """The sbatch parameters of one job, as submitit's ``SlurmExecutor.update_parameters`` takes
    them: ``options``' resources, the job name ``name`` and, when ``after`` holds the SLURM ids of
    the jobs it needs, the dependency on their success (each key set, ``None`` where unset, so
    that one job's dependency never carries over to the next)."""
    return {"job_name": name, "partition": options.partition, "time": options.minutes,
            "cpus_per_task": options.cpus, "gpus_per_node": options.gpus or None,
            "mem": f"{options.mem_gb}GB" if options.mem_gb else None,
            "dependency": f"afterok:{':'.join(after)}" if after else None,
            "additional_parameters": {"kill-on-invalid-dep": "yes"} if after else {}}


def job_name(spec: StudySpec, job: Job) -> str:
    """A job's SLURM name, ``STUDY:train_RUN`` or ``STUDY:test_RUN_on_TARGET`` (no spaces: what
    ``squeue`` shows and an ``#SBATCH`` line holds unquoted)."""
    return f"{spec.name}:{job.name}".replace(" ", "_")


class ClusterStep:
    """A job's body on a node: ``target(payload)`` with ``threads`` torch CPU threads; a status
    other than 0 fails the job (so that the jobs that need it never start)."""

    def __call__(self, target: Callable[[Any], int], payload: Any, threads: Optional[int]) -> int:
        use_threads(threads)
        status = int(target(payload) or 0)
        if status != 0:
            raise RuntimeError(f"the step ended with status {status}")
        return status

    def checkpoint(self, *args: Any, **kwargs: Any) -> Any:
        """submitit's hook at the time limit: the same call, requeued (a training then resumes
        from its last checkpoint, a test starts again)."""
        from submitit.helpers import DelayedSubmission

        return DelayedSubmission(self, *args, **kwargs)


def submit_jobs(jobs: Sequence[Job], executor: Any, parameters: Optional[Parameters],
                log: Callable[[str], None] = print, queued: Optional[Mapping[str, str]] = None) -> Dict[str, Any]:
    """Submit ``jobs`` (listed after the jobs they need) to a submitit ``executor``; returns
    each submitted job's submitit job by name. Needs that name no job here count as met.

    ``queued``: job name -> SLURM id of a job submitted earlier and still in the queue
    (:mod:`cornerpoint3d.study.slurm_reconcile`): not submitted again, and the jobs that need it
    depend on that id (with ``parameters`` only).

    ``parameters``: for a scheduler that starts a job once the jobs it needs succeeded (SLURM),
    each job is submitted at once with ``parameters(job, their ids)``. ``None``: for an executor
    that runs a job as soon as it gets it (submitit's local and debug executors), a job is
    submitted once the jobs it needs have ended, and not at all where one of them failed.

    Raises:
        InputError: a job listed before a job it needs, or a submission refused (naming the
            jobs already submitted).
    """
    names = {j.name for j in jobs}
    queued = dict(queued or {})
    submitted: Dict[str, Any] = {}
    ids: Dict[str, str] = dict(queued)  # the SLURM id of each job submitted or left queued
    status: Dict[str, int] = {}  # without parameters: the ended jobs' outcome (0 or SKIPPED)
    for job in jobs:
        needs = [n for n in job.needs if n in names]
        if job.name in queued:
            continue
        late = [n for n in needs if n not in ids and n not in status]
        if late:
            raise InputError(f"study job {job.name} is listed before the jobs it needs: {', '.join(late)}")
        if parameters is None and not all(_succeeded(n, submitted, status) for n in needs):
            status[job.name] = SKIPPED
            log(f"study: skip {job.name} (a step it needs failed)")
            continue
        try:
            if parameters is not None:
                executor.update_parameters(**parameters(job, [ids[n] for n in needs]))
            with contextlib.redirect_stderr(io.StringIO()):  # submitit prints sbatch's refusal: the error says it
                submitted[job.name] = executor.submit(ClusterStep(), job.target, job.payload, job.threads)
            ids[job.name] = str(submitted[job.name].job_id)
        except (RuntimeError, OSError) as e:  # sbatch refused it, or is not there
            reason = (str(e).strip().splitlines() or [type(e).__name__])[-1]
            queued = ", ".join(f"{n} ({j.job_id})" for n, j in submitted.items()) or "none"
            raise InputError(f"could not submit {job.name}: {reason} (submitted before it: {queued})") from None
        log(f"study: submitted {job.name} (job {submitted[job.name].job_id})")
    return submitted


def _succeeded(name: str, submitted: Dict[str, Any], status: Dict[str, int]) -> bool:
    """Whether the job ``name`` ended well (waits for it; a skipped one did not)."""
    if name not in status:
        try:
            submitted[name].result()
            status[name] = 0
        except Exception:  # noqa: B902 - submitit raises the job's own failure, whatever it was
            status[name] = 1
    return status[name] == 0


def load_submitit() -> Any:
    """The submitit module, imported now (only ``--executor slurm`` needs it).

    Raises:
        InputError: :data:`MISSING_PACKAGE` when it is not installed.
    """
    try:
        import submitit
    except ImportError:
        raise InputError(MISSING_PACKAGE) from None
    return submitit


def submit_study(spec: StudySpec, jobs: Sequence[Job], out: Path, flags: SlurmFlags,
                 log: Callable[[str], None] = print, lookup: Optional[StateLookup] = None) -> Dict[str, str]:
    """Submit a study's ``jobs`` to SLURM (module doc), each with its :func:`job_options`; returns
    and records the SLURM id of each step's job. The jobs of an earlier submission
    (``submitted.json``) are reconciled first (:mod:`cornerpoint3d.study.slurm_reconcile`,
    their states from ``lookup``, default ``sacct`` through submitit): a job still queued or
    running is left to run, a job that ended unfinished is submitted again."""
    record = Path(out) / SLURM_DIR / SUBMITTED_FILE
    previous = read_submitted(record)
    if not jobs:
        if previous:
            log(reconcile(jobs, previous, lookup or sacct_states, log).summary(0))  # all finished: none asked
        log("study: nothing to submit: every step is done")
        return {}
    submitit = load_submitit()
    state = reconcile(jobs, previous, lookup or sacct_states, log)
    todo = [j for j in jobs if j.name not in state.kept]
    submitted: Dict[str, Any] = {}
    if todo:
        try:
            executor = submitit.SlurmExecutor(folder=str(Path(out) / SLURM_DIR / "%j"))
        except RuntimeError as e:  # submitit looks for srun first
            raise InputError(f"--executor slurm: no SLURM here ({e})") from None
        submitted = submit_jobs(jobs, executor,
                                lambda job, after: job_parameters(job_options(spec, job, flags), job_name(spec, job),
                                                                  after), log, state.kept)
    from cornerpoint3d.io_utils import atomic_write_json

    ids = dict(state.kept)
    ids.update({name: str(job.job_id) for name, job in submitted.items()})
    atomic_write_json(record, {"jobs": {j.name: ids[j.name] for j in jobs}})
    if previous:
        log(state.summary(len(submitted) - len(state.resubmit)))
    if submitted:
        log(f"study: {len(submitted)} jobs submitted, their files and output in {Path(out) / SLURM_DIR}/<job id>/ "
            f"(ids in {SUBMITTED_FILE})")
    else:
        log(f"study: nothing new to submit: {len(state.kept)} jobs of the study still in the queue")
    return ids
