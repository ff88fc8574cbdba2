"""A second ``study run --executor slurm`` on the same folder: what became of the jobs submitted before.

``OUT/slurm/submitted.json`` maps each step to the SLURM id of the job submitted for it. Before
submitting, the scheduler is asked for the state of the jobs whose step is still unfinished (one
``sacct`` call, through submitit's own ``SlurmInfoWatcher``, the watcher behind
``submitit.SlurmJob.state``), and each such step is

- left alone while its job is waiting or running (:data:`WAITING`, :data:`RUNNING`: the states
  submitit's ``InfoWatcher.is_done`` counts as not ended): the jobs submitted now that need it
  depend on that job's id;
- submitted again once its job has ended without finishing the step (``FAILED``, ``CANCELLED``,
  ``TIMEOUT``, ``NODE_FAIL``, ``OUT_OF_MEMORY``, ...): a training resumes from its last
  checkpoint. A waiting job that needs such a step is submitted again too: its dependency can
  no longer be met, so SLURM removes it (``--kill-on-invalid-dep=yes``, sbatch(1));
- left alone, and said, where the scheduler has no state for its job (``UNKNOWN``: ``sacct``
  failed or no longer knows the id), so that a step is never submitted twice.

A step that is finished (its checkpoint or ``metrics.json`` is there) is no job any more, and
counted as finished whatever its job's state.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Sequence

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.parallel import Job

#: states of a job still waiting for its turn (sacct(1) "JOB STATE CODES")
WAITING = ("PENDING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "CONFIGURING", "RESIZING", "SUSPENDED",
           "PREEMPTED", "READY")
#: states of a job at work on its node
RUNNING = ("RUNNING", "COMPLETING", "STAGE_OUT", "SIGNALING")
#: the state submitit gives a job sacct said nothing about
UNKNOWN = "UNKNOWN"

#: ``lookup(ids)``: each SLURM job id's state, as sacct names it
StateLookup = Callable[[Sequence[str]], Dict[str, str]]


def sacct_states(ids: Sequence[str]) -> Dict[str, str]:
    """Each job's state from one ``sacct`` call, through submitit's ``SlurmInfoWatcher``
    (:data:`UNKNOWN` for a job sacct does not list, or for all where sacct failed)."""
    from submitit.slurm.slurm import SlurmInfoWatcher

    watcher = SlurmInfoWatcher(delay_s=0)
    for job_id in ids:
        watcher.register_job(str(job_id))
    watcher.update()
    return {str(job_id): watcher.get_state(str(job_id), mode="cache") for job_id in ids}


def read_submitted(path: Path) -> Dict[str, str]:
    """The step -> job id map of an earlier submission (``{}`` where there was none).

    Raises:
        InputError: the file is there but is not such a map.
    """
    if not path.is_file():
        return {}
    try:
        jobs = json.loads(path.read_text()).get("jobs")
    except (ValueError, AttributeError):
        jobs = None
    if not isinstance(jobs, dict) or not all(isinstance(v, (str, int)) for v in jobs.values()):
        raise InputError("jobs: not a map of study steps to SLURM job ids", path)
    return {str(k): str(v) for k, v in jobs.items()}


@dataclass
class Reconciled:
    """What to do with a study's jobs after an earlier submission.

    Attributes:
        kept: step -> id of its earlier job, left in the queue (waiting, running or unknown).
        resubmit: the steps whose earlier job ended without finishing them.
        counts: ``queued``, ``running``, ``finished``, ``resubmitted``, ``unknown``: the earlier jobs.
    """

    kept: Dict[str, str] = field(default_factory=dict)
    resubmit: List[str] = field(default_factory=list)
    counts: Dict[str, int] = field(default_factory=lambda: dict.fromkeys(
        ("queued", "running", "finished", "resubmitted", "unknown"), 0))

    def summary(self, new: int) -> str:
        """One line: the earlier jobs by what became of them, and the steps submitted for the first time."""
        c = self.counts
        unknown = f", {c['unknown']} without a state from sacct (left alone)" if c["unknown"] else ""
        return (f"study: jobs submitted before: {c['queued']} queued, {c['running']} running, {c['finished']} "
                f"finished, {c['resubmitted']} resubmitted{unknown}; {new} submitted for the first time")


def reconcile(jobs: Sequence[Job], previous: Mapping[str, str], lookup: StateLookup,
              log: Callable[[str], None] = print) -> Reconciled:
    """Sort the earlier jobs ``previous`` (step -> id) against ``jobs``, the steps still
    unfinished (listed after the steps they need), by the state ``lookup`` gives (module doc)."""
    result = Reconciled()
    todo = {job.name for job in jobs}
    result.counts["finished"] = sum(1 for name in previous if name not in todo)
    asked = [previous[job.name] for job in jobs if job.name in previous]
    states = lookup(asked) if asked else {}
    for job in jobs:
        if job.name not in previous:
            continue
        job_id = previous[job.name]
        state = (states.get(job_id) or UNKNOWN).split()[0].upper()  # "CANCELLED by 1234" -> CANCELLED
        if state in WAITING and any(n in result.resubmit for n in job.needs):
            log(f"study: {job.name}: job {job_id} {state}, after a job that ended: submitted again")
            result.resubmit.append(job.name)
        elif state in WAITING or state in RUNNING:
            kind = "queued" if state in WAITING else "running"
            log(f"study: {job.name}: job {job_id} {state}, left {kind}")
            result.kept[job.name] = job_id
            result.counts[kind] += 1
        elif state == UNKNOWN:
            log(f"study: {job.name}: no state of job {job_id} from sacct, left alone (once it has ended, "
                f"drop its line from submitted.json to submit the step again)")
            result.kept[job.name] = job_id
            result.counts["unknown"] += 1
        else:
            log(f"study: {job.name}: job {job_id} {state} before the step finished: submitted again")
            result.resubmit.append(job.name)
    result.counts["resubmitted"] = len(result.resubmit)
    return result
