"""Plan and carry out a study: generate missing domains, train missing runs, test every run.

Layout of a study folder ``OUT``::

    OUT/study.json                      the spec's path and each run's id (written by ``study run``)
    OUT/runs/<run id>/                  a training run (resumable), its release checkpoint model.pt
    OUT/tests/<run id>__<target>/       ``test`` output: predictions/, ground_truth/, metrics.json
    OUT/logs/                           each step's output when steps run side by side (``jobs``)
    OUT/slurm/<job id>/                 a SLURM job's sbatch file and output (``study.slurm``)

A run's id is its name plus the hash of what determines its weights: the resolved config
(base + augmentation + overrides + iterations, without the data root and the initial-weights
path), the identity of its source data (simulated domain and simulator version, or the real
data's root) and, for a second stage, its first stage's id. A finished run is reused, and so
is a checkpoint under ``checkpoints/`` whose stored config and training data give the same id
(:func:`shipped_run_ids`): ``study run`` trains only what is missing, resumes a killed run
with the same command and skips every finished step.
"""

from __future__ import annotations

import hashlib
import json
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, Hashable, List, Mapping, Optional, Sequence, Tuple, Union

from cornerpoint3d.config_compose import Override, override_text
from cornerpoint3d.errors import InputError
from cornerpoint3d.study.spec import DomainSpec, RunSpec, StudySpec

if TYPE_CHECKING:
    from cornerpoint3d.study.parallel import Job
    from cornerpoint3d.study.slurm import SlurmFlags

RUNS_DIR, TESTS_DIR, LOGS_DIR, STUDY_FILE, MODEL_FILE = "runs", "tests", "logs", "study.json", "model.pt"


@dataclass(frozen=True)
class PlannedRun:
    """A run of the study with its id and where its checkpoint is (or will be).

    Attributes:
        run_id: ``<name>-<weights hash>``; runs of a study with the same weights share the
            first one's id and folder (e.g. two decodings of one model).
        overrides: what ``train --set`` gets: the augmentation's, then the run's own.
        shipped: a matching checkpoint under ``checkpoints/`` (used instead of training).
        eval_split: the split its tests read (its config's ``eval.split``, or its test overrides').
    """

    spec: RunSpec
    run_id: str
    weights_hash: str
    overrides: Tuple[Override, ...]
    folder: Path
    shipped: Optional[Path]
    eval_split: str = "val"

    @property
    def checkpoint(self) -> Path:
        return self.shipped if self.shipped is not None else self.folder / MODEL_FILE

    @property
    def trained(self) -> bool:
        return self.checkpoint.is_file()


def source_identity(domain: DomainSpec) -> Dict[str, Any]:
    """What identifies a run's training data: a simulated domain's name and simulator version
    (the frames follow from the preset, count and seed), or a real dataset's root."""
    if domain.preset is None:
        return {"root": domain.root}
    from cornerpoint3d.sim.generate import SIMULATOR_VERSION

    identity = {"domain": domain_config(domain).name, "simulator_version": SIMULATOR_VERSION}
    if domain.overrides:
        identity["changes"] = [override_text(o) for o in domain.overrides]
    return identity


def _identity_of_checkpoint_data(training_data: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    td = dict(training_data or {})
    if td.get("simulator_version") is not None:
        return {"domain": td.get("domain"), "simulator_version": td["simulator_version"]}
    return {"root": td.get("root")}


#: config keys added after studies were first planned, with the value that trains as before they
#: existed: at that value a key is left out of the weights hash, so the run keeps its id (and its
#: folder, and a shipped checkpoint its match)
KEYS_ADDED_LATER = {("model", "roi_head", "first_stage_precision"): "float32",
                    ("train", "optimizer", "fused"): False}


def _weights_config(plain: Mapping[str, Any]) -> Dict[str, Any]:
    """The config without the keys that name files rather than shape the weights (and without
    :data:`KEYS_ADDED_LATER` at their earlier behaviour)."""
    out = json.loads(json.dumps(plain))
    out.get("data", {}).pop("root", None)
    out.get("train", {}).pop("init_from", None)
    out.pop("description", None)
    for path, before in KEYS_ADDED_LATER.items():
        parent = out
        for key in path[:-1]:
            parent = parent.get(key) if isinstance(parent, dict) else None
        if isinstance(parent, dict) and parent.get(path[-1]) == before:
            del parent[path[-1]]
    return out


def _hash(config: Mapping[str, Any], source: Mapping[str, Any], first_stage: Optional[str]) -> str:
    """The weights hash: of the config without file paths, the source data and the first stage's hash."""
    text = json.dumps({"config": _weights_config(config), "source": source, "first_stage": first_stage},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def _short_hash(data: Any) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:8]


def resolved_config(spec: StudySpec, run: RunSpec) -> Tuple[Dict[str, Any], Tuple[Override, ...]]:
    """The run's effective config (plain data, as a checkpoint stores it) and its overrides."""
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.config import load_experiment

    overrides = tuple(spec.augmentations.get(run.augmentation, ())) + tuple(run.overrides)
    try:
        cfg = load_experiment(run.config, overrides)
    except InputError as e:
        raise InputError(f"run {run.name}: {e}", spec.path) from None
    if run.iterations is not None:
        cfg.train.iterations = run.iterations
    cfg.data.root = spec.domains[run.source].root
    if spec.domains[run.source].domain is not None:  # a real source's kind, as ``train --domain`` sets it
        cfg.data.domain = spec.domains[run.source].domain
    return to_dict(cfg), overrides


def shipped_run_ids(folder: Path) -> Dict[str, Path]:
    """``weights hash -> checkpoint`` of the release checkpoints in ``folder`` (``*.pt``), each
    hash computed as :func:`plan` computes a run's (a two-stage checkpoint's first stage is the
    checkpoint its ``train.init_from`` names, when that is in ``folder`` too)."""
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.engine.config import stored_experiment

    found: Dict[Path, Tuple[dict, dict]] = {}
    for path in sorted(Path(folder).glob("*.pt")):
        try:
            ckpt = load_checkpoint(path, mmap=True)  # the configs only: the weights stay on disk
            found[path.resolve()] = (to_dict(stored_experiment(ckpt["config"])), ckpt.get("training_data") or {})
        except (InputError, KeyError):
            continue  # not a release checkpoint of this project: never reused
    ids: Dict[Path, Optional[str]] = {}

    def id_of(path: Path, depth: int = 0) -> Optional[str]:
        if path in ids or depth > 8:
            return ids.get(path)
        config, data = found[path]
        first = None
        init = config.get("train", {}).get("init_from")
        if config.get("model", {}).get("roi_head") is not None:
            init_path = Path(init).resolve() if init else None
            if init_path is None or init_path not in found:
                ids[path] = None
                return None
            first = id_of(init_path, depth + 1)
            if first is None:
                ids[path] = None
                return None
        ids[path] = _hash(config, _identity_of_checkpoint_data(data), first)
        return ids[path]

    out: Dict[str, Path] = {}
    for path in found:
        shown = _relative(path)
        rid = id_of(path)
        if rid is not None:
            out.setdefault(rid, shown)
    return out


def _relative(path: Path) -> Path:
    """``path`` relative to the working directory when it lies below it (shorter commands)."""
    try:
        return path.relative_to(Path.cwd())
    except ValueError:
        return path


def plan(spec: StudySpec, out: Path, shipped: Optional[Path] = Path("checkpoints")) -> Dict[str, PlannedRun]:
    """Every run of ``spec`` with its id, folder and checkpoint (``shipped``: the folder of
    reusable release checkpoints; ``None``: train everything)."""
    shipped_ids = shipped_run_ids(shipped) if shipped is not None and Path(shipped).is_dir() else {}
    planned: Dict[str, PlannedRun] = {}
    by_hash: Dict[str, PlannedRun] = {}
    sources: Dict[str, Dict[str, Any]] = {}  # a domain's identity, read once for all its runs
    for name in spec.training_order():
        run = spec.runs[name]
        config, overrides = resolved_config(spec, run)
        first = planned[run.first_stage].weights_hash if run.first_stage else None
        if run.first_stage is None and config["model"].get("roi_head") is not None:
            raise InputError(f"runs.{name}: a two-stage config needs first_stage (the run it starts from)", spec.path)
        if run.source not in sources:
            sources[run.source] = source_identity(spec.domains[run.source])
        weights = _hash(config, sources[run.source], first)
        same = by_hash.get(weights)  # another run of the study with the same weights: trained once
        run_id = same.run_id if same is not None else f"{name}-{weights}"
        split = dict(run.test_overrides).get(("eval", "split"), config["eval"]["split"])
        planned[name] = PlannedRun(run, run_id, weights, overrides, Path(out) / RUNS_DIR / run_id,
                                   shipped_ids.get(weights), str(split))
        by_hash.setdefault(weights, planned[name])
    return planned


def test_folder(out: Path, run: PlannedRun, target: str) -> Path:
    """``OUT/tests/<run id>[+<test overrides hash>]__<target>``."""
    suffix = f"+{_short_hash([list(o) for o in run.spec.test_overrides])}" if run.spec.test_overrides else ""
    return Path(out) / TESTS_DIR / f"{run.run_id}{suffix}__{target}"


def first_stage_checkpoint(run: PlannedRun, planned: Mapping[str, PlannedRun]) -> Optional[str]:
    """The checkpoint a second stage starts from (``None`` for a first stage).

    A run that has started keeps the file its checkpoints recorded, while that file is there:
    the run id already fixes the first stage's weights, so a copy of the first stage published
    meanwhile under ``checkpoints/`` is the same model, and naming it would stop the resume
    (the trainer refuses a config that differs from the one it resumes)."""
    if not run.spec.first_stage:
        return None
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    latest = CheckpointDirectory(run.folder / CHECKPOINT_DIR).latest()
    if latest is not None:
        recorded = load_checkpoint(latest)["config"].get("train", {}).get("init_from")
        if recorded and Path(recorded).is_file():
            return str(recorded)
    return str(planned[run.spec.first_stage].checkpoint)


def train_request(spec: StudySpec, run: PlannedRun, planned: Mapping[str, PlannedRun], **options: Any):
    """The :class:`~cornerpoint3d.engine.api.TrainRequest` of one run (``options``: more of its fields)."""
    from cornerpoint3d.engine.requests import TrainRequest

    init = first_stage_checkpoint(run, planned)
    return TrainRequest(config=run.spec.config, out=str(run.folder), overrides=run.overrides,
                        iterations=run.spec.iterations, data=spec.domains[run.spec.source].root,
                        domain=spec.domains[run.spec.source].domain, init=init,
                        export=str(run.folder / MODEL_FILE), **options)


def train_command(spec: StudySpec, run: PlannedRun, planned: Mapping[str, PlannedRun]) -> str:
    """The self-contained ``cornerpoint3d train`` command of one run (for a scheduler)."""
    req = train_request(spec, run, planned)
    args = ["cornerpoint3d", "train", req.config, "--out", req.out, "--export", str(req.export), "--data", req.data]
    if req.domain is not None:
        args += ["--domain", req.domain]
    for o in req.overrides:
        args += ["--set", override_text(o)]
    if req.iterations is not None:
        args += ["--iterations", str(req.iterations)]
    if req.init:
        args += ["--init", req.init]
    return shlex.join(args)


def evaluation_request(spec: StudySpec, run: PlannedRun, target: str, folder: Path, ckpt: Optional[Path] = None):
    """The :class:`~cornerpoint3d.engine.api.TestRequest` of ``run`` (or of ``ckpt``, another
    storage of its weights) on ``target``, written into ``folder``; a real target's kind as ``domain``."""
    from cornerpoint3d.engine.requests import TestRequest

    return TestRequest(ckpt=str(run.checkpoint if ckpt is None else ckpt), data=spec.domains[target].root,
                       out=str(folder), domain=spec.domains[target].domain, overrides=run.spec.test_overrides)


def test_command(spec: StudySpec, out: Path, run: PlannedRun, target: str) -> str:
    """The self-contained ``cornerpoint3d test`` command of ``run`` on ``target``."""
    req = evaluation_request(spec, run, target, test_folder(out, run, target))
    args = ["cornerpoint3d", "test", "--ckpt", req.ckpt, "--data", req.data, "--out", req.out]
    if req.domain is not None:
        args += ["--domain", req.domain]
    for o in run.spec.test_overrides:
        args += ["--set", override_text(o)]
    return shlex.join(args)


def commands(spec: StudySpec, out: Path, shipped: Optional[Path] = Path("checkpoints"),
             roots: Optional[Mapping[str, str]] = None) -> List[str]:
    """One command per missing step, in an order that works: the missing simulated domains
    first (:func:`domain_command`, given the ``--root`` options ``roots``), then first stages
    before second stages, training before testing; each can run on its own machine once the
    ones it needs are done."""
    from cornerpoint3d.sim.generate import SPLITS

    planned = plan(spec, out, shipped)
    trains, tests, listed = [], [], set()
    domains = dict(needed_splits(spec, planned))
    for name in spec.training_order():
        run = planned[name]
        if run.shipped is None and not run.trained and run.folder not in listed:
            listed.add(run.folder)
            trains.append(train_command(spec, run, planned))
            domains[run.spec.source] = SPLITS
    for name, target in spec.evaluations():
        run = planned[name]
        if not (test_folder(out, run, target) / "metrics.json").is_file():
            tests.append(test_command(spec, out, run, target))
    generate = [domain_command(spec, spec.domains[name], roots, domains[name]) for name in sorted(domains)
                if domain_missing(spec.domains[name], domains[name])]
    return generate + trains + tests


def report_command(spec: StudySpec, out: Path, roots: Optional[Mapping[str, str]] = None,
                   shipped: Optional[Path] = Path("checkpoints")) -> str:
    """The ``study report`` command that ends a listed study: it reads ``OUT`` with this spec,
    the same release checkpoints (``shipped``) and ``--root`` options (``roots``), into ``OUT/report``."""
    args = ["cornerpoint3d", "study", "report", str(out), "--out", str(Path(out) / "report"), "--spec", spec.path]
    return shlex.join(args + release_options(shipped) + root_options(roots))


def status_command(out: Path, shipped: Optional[Path] = Path("checkpoints"),
                   roots: Optional[Mapping[str, str]] = None) -> str:
    """The ``study status`` command of the study folder ``out`` that plans its runs as a ``study
    run`` with these release folder and roots does."""
    return shlex.join(["cornerpoint3d", "study", "status", str(out)] + release_options(shipped) + root_options(roots))


def release_options(shipped: Optional[Path]) -> List[str]:
    """The flags that name the release folder ``shipped`` (``None``: ``--no-shipped``; the default: none)."""
    if shipped is None:
        return ["--no-shipped"]
    return [] if Path(shipped) == Path("checkpoints") else ["--checkpoints", str(shipped)]


def root_options(roots: Optional[Mapping[str, str]]) -> List[str]:
    """``--root NAME=PATH`` arguments of a listed command, one pair per domain of ``roots``."""
    return [arg for name, root in (roots or {}).items() for arg in ("--root", f"{name}={root}")]


def needed_runs(spec: StudySpec) -> List[str]:
    """The runs the tables and sweeps test and the first stages they start from, in training order."""
    needed = {name for name, _ in spec.evaluations()}
    for name in list(needed):
        first = spec.runs[name].first_stage
        while first:
            needed.add(first)
            first = spec.runs[first].first_stage
    return [n for n in spec.training_order() if n in needed]


def used_domains(spec: StudySpec, planned: Mapping[str, PlannedRun]) -> List[str]:
    """The domains a study needs now, sorted: the sources of the runs still to train and every target."""
    return sorted(needed_splits(spec, planned))


def needed_splits(spec: StudySpec, planned: Mapping[str, PlannedRun]) -> Dict[str, Tuple[str, ...]]:
    """The domains a study needs now, each with the splits of it that it reads: all of a source
    of a run still to train, only those the tests read of a domain only tested on (all where a
    test reads a frame list of its own)."""
    from cornerpoint3d.sim.generate import SPLITS

    needed: Dict[str, set] = {spec.runs[n].source: set(SPLITS) for n in needed_runs(spec) if not planned[n].trained}
    for name, target in spec.evaluations():
        split = planned[name].eval_split
        needed.setdefault(target, set()).update({split} if split in SPLITS else SPLITS)
    return {name: tuple(s for s in SPLITS if s in splits) for name, splits in needed.items()}


def simulated(domain: DomainSpec) -> bool:
    """Whether a domain is the simulator's: it names a ``preset``, or its ``domain.json`` says the
    simulator generated it (``generator``, docs/simulator.md); else it is a real dataset."""
    if domain.preset is not None:
        return True
    try:
        return json.loads((Path(domain.root) / "domain.json").read_text()).get("generator") == "cornerpoint3d.sim"
    except (OSError, ValueError, AttributeError):
        return False


def domain_missing(domain: DomainSpec, splits: Optional[Sequence[str]] = None) -> bool:
    """Whether a simulated domain is not there as the spec describes it (no finished
    ``domain.json``, one of another frame count or seed, or a frame of ``splits`` missing:
    default all); a real one is never generated."""
    from cornerpoint3d.sim.generate import SPLITS, splits_complete

    if domain.preset is None:
        return False
    record = Path(domain.root) / "domain.json"
    if not record.is_file():
        return True
    try:
        info = json.loads(record.read_text())
        if sum(info["splits"].values()) != domain.frames or info["seed"] != domain.seed:
            return True
    except (ValueError, KeyError, TypeError, AttributeError):
        return True
    return not splits_complete(domain.root, domain.frames, domain.val_fraction, splits or SPLITS)


def domain_command(spec: StudySpec, domain: DomainSpec, roots: Optional[Mapping[str, str]] = None,
                   splits: Optional[Sequence[str]] = None) -> str:
    """The command that generates a simulated domain (``splits``: only their frames, default
    all): ``sim generate`` of its preset, or, when the spec changes the preset (``set``),
    ``study generate SPEC --domain NAME`` with the ``--root`` options ``roots`` (the spec is
    read again, its roots as the study's)."""
    from cornerpoint3d.sim.generate import SPLITS

    only = [a for s in splits for a in ("--split", s)] if splits and tuple(splits) != SPLITS else []
    if domain.overrides:
        return shlex.join(["cornerpoint3d", "study", "generate", spec.path, "--domain", domain.name, *only]
                          + root_options(roots))
    return shlex.join(["cornerpoint3d", "sim", "generate", "--domain", domain.preset, "--frames", str(domain.frames),
                       "--seed", str(domain.seed), "--val-fraction", repr(domain.val_fraction), "--out", domain.root,
                       *only, "--no-progress"])


def generate_domains(spec: StudySpec, names: Union[Sequence[str], Mapping[str, Sequence[str]]], log=print) -> None:
    """Generate (or resume) the simulated domains ``names`` of ``spec`` (a mapping: each only
    the splits it names, :func:`needed_splits`); a real one must exist."""
    for name in names:
        if name not in spec.domains:
            raise InputError(f"no domain {name} in the study (domains: {', '.join(spec.domains)})", spec.path)
        splits = names[name] if isinstance(names, Mapping) else None
        only = f"; its {' and '.join(splits)} frames" if splits else ""
        log(f"study: domain {name} ({spec.domains[name].root}{only})")
        ensure_domain(spec.domains[name], splits=splits)


def ensure_domain(domain: DomainSpec, workers: int = 2, splits: Optional[Sequence[str]] = None) -> None:
    """Generate a simulated domain that is missing or incomplete (resumes; ``splits``: only their
    frames, default all); check a real one exists."""
    root = Path(domain.root)
    if domain.preset is None:
        if not root.is_dir():
            raise InputError(f"domain {domain.name}: no dataset at {root}")
        return
    from cornerpoint3d.sim.generate import SPLITS, generate

    generate(domain_config(domain), root, domain.frames, domain.seed, domain.val_fraction, workers, progress=False,
             splits=splits or SPLITS)


def domain_config(domain: DomainSpec):
    """The simulator's :class:`~cornerpoint3d.sim.config.DomainConfig` of a simulated domain:
    its preset (a name or a domain YAML) with the spec's changes."""
    from cornerpoint3d.config_schema import load_yaml
    from cornerpoint3d.sim.config import PRESET_NAMES, DomainConfig, load_domain, preset_path

    if not domain.overrides:
        return load_domain(domain.preset)
    base = preset_path(domain.preset) if domain.preset in PRESET_NAMES else Path(domain.preset)
    if not base.is_file():
        raise InputError(f"domain {domain.name}: no preset or domain file {domain.preset!r}")
    return load_yaml(DomainConfig, base, domain.overrides)


def run_study(spec: StudySpec, out: Path, shipped: Optional[Path] = Path("checkpoints"), train: bool = True,
              log=print, jobs: int = 1, slurm: Optional["SlurmFlags"] = None,
              **train_options: Any) -> Dict[str, PlannedRun]:
    """Carry out ``spec`` into ``out``: domains, then training (unless ``train`` is false, when a
    missing checkpoint is an error), then every test the tables need. Every step that finished
    before is skipped, so a killed study resumes with the same call.

    ``jobs``: steps run side by side (:mod:`cornerpoint3d.study.parallel`; each in its own
    process, output in ``OUT/logs/``); the machine's cores are shared among them, so a new CPU
    run gets ``cores // jobs`` processes unless ``processes`` says otherwise (a resumed run
    keeps its count); with one job the trainings and then the tests run here, the tests as one
    worker runs its share (:mod:`cornerpoint3d.study.eval_workers`: each test's output in
    ``OUT/logs/``). ``train_options``: fields of :class:`~cornerpoint3d.engine.api.TrainRequest`
    for every training run (``device``, ``processes``, ``threads``). The study folder's lock is held
    throughout (:mod:`cornerpoint3d.folder_lock`): a second ``study run`` on it fails at once;
    each run's and test's folder has a lock of its own.

    ``slurm``: instead of running the steps here, submit each as a SLURM job with the spec's
    ``resources`` and these flags over them (:mod:`cornerpoint3d.study.slurm`: the domains are
    made here first, the call returns once every job is queued; the same call later leaves the
    jobs still queued or running alone and submits what ended unfinished,
    :mod:`cornerpoint3d.study.slurm_reconcile`)."""
    from cornerpoint3d.folder_lock import hold_folder
    from cornerpoint3d.io_utils import remove_temporaries

    out = Path(out)
    with hold_folder(out, "study folder"):
        remove_temporaries(out)
        return _run_study(spec, out, shipped, train, log, jobs, slurm, **train_options)


def _run_study(spec: StudySpec, out: Path, shipped: Optional[Path], train: bool, log, jobs: int,
               slurm: Optional["SlurmFlags"], **train_options: Any) -> Dict[str, PlannedRun]:
    """:func:`run_study`'s body, run while holding the study folder's lock."""
    from cornerpoint3d.io_utils import atomic_write_json

    if slurm is not None:
        from cornerpoint3d.study.slurm import check_gpus, load_submitit

        check_gpus(spec, needed_runs(spec), slurm, train_options.get("device"))
        load_submitit()  # before any work: without submitit nothing can be submitted
    planned = plan(spec, out, shipped)
    generate_domains(spec, needed_splits(spec, planned), log)
    atomic_write_json(out / STUDY_FILE, {"spec": spec.path, "name": spec.name,
                                         "runs": {n: {"id": r.run_id, "weights": r.weights_hash,
                                                      "checkpoint": str(r.checkpoint),
                                                      "shipped": r.shipped is not None} for n, r in planned.items()}})
    to_train, to_test = missing_steps(spec, planned, out, train)
    if to_train or to_test:
        log(f"study: {len(to_train)} to train, {len(to_test)} to test (how far: {status_command(out, shipped)})")
    if slurm is not None:  # every step a job of the cluster, each after the jobs it needs
        from cornerpoint3d.study.slurm import submit_study

        submit_study(spec, study_jobs(spec, planned, to_train, to_test, out / LOGS_DIR, None, **train_options),
                     out, slurm, log)
        return planned
    if jobs <= 1:
        from cornerpoint3d.engine.api import train as train_run

        for name in to_train:
            log(f"study: train {name} -> {planned[name].folder}")
            if train_run(train_request(spec, planned[name], planned, **train_options)) != 0:
                raise InputError(f"training run {name} failed ({planned[name].folder})")
        if to_test:  # here, as one worker would: a first stage and its stage twos share a pass
            from cornerpoint3d.study.eval_workers import run_share

            (tests,) = test_share_jobs(spec, to_test, planned, out / LOGS_DIR, 1)
            if run_share(tests.payload) != 0:
                raise InputError(f"tests did not complete: see the FAILED lines above (logs in {out / LOGS_DIR})")
        return planned

    from cornerpoint3d.engine.local_launch import usable_cpus
    from cornerpoint3d.study import parallel

    share = max(1, usable_cpus() // jobs)  # the cores each side-by-side step may use
    logs = out / LOGS_DIR
    try:
        status = parallel.run_jobs(study_jobs(spec, planned, to_train, to_test, logs, share, jobs, **train_options),
                                   jobs, log)
    finally:
        from cornerpoint3d.study.eval_workers import remove_claims

        remove_claims(logs)
    failed = [name for name, code in status.items() if code != 0]
    if failed:
        raise InputError(f"{len(failed)} study steps did not complete: {', '.join(failed)} (logs in {logs})")
    return planned


#: a test still to run: the run's name, the target domain, the test's folder
TestStep = Tuple[str, str, Path]


def missing_steps(spec: StudySpec, planned: Mapping[str, PlannedRun], out: Path,
                  train: bool = True) -> Tuple[List[str], List[TestStep]]:
    """What a study still has to do: the runs to train (the runs the tables need and the first
    stages they start from, without a checkpoint, in training order, one per run folder) and
    the tests to run (each evaluation without its ``metrics.json``).

    Raises:
        InputError: a run to train while ``train`` is false.
    """
    needed = set(needed_runs(spec))  # a second stage needs its first stage's checkpoint
    to_train: List[str] = []
    for name in spec.training_order():
        run = planned[name]
        if name not in needed or run.trained or any(planned[n].folder == run.folder for n in to_train):
            continue
        if not train:
            raise InputError(f"run {name} has no checkpoint ({run.checkpoint}) and training is off")
        to_train.append(name)
    to_test: List[TestStep] = []
    for name, target in spec.evaluations():
        folder = test_folder(out, planned[name], target)
        if not (folder / "metrics.json").is_file() and all(folder != f for _, _, f in to_test):
            to_test.append((name, target, folder))
    return to_train, to_test


def study_jobs(spec: StudySpec, planned: Mapping[str, PlannedRun], to_train: Sequence[str],
               to_test: Sequence[TestStep], logs: Path, share: Optional[int] = None,
               test_slots: Optional[int] = None, **train_options: Any) -> List["Job"]:
    """The jobs (:class:`~cornerpoint3d.study.parallel.Job`) of :func:`missing_steps`' steps:
    a second stage needs its first stage's training, a test needs the training of its run and
    of the run's first stages, where those are still to train. Each test comes right after its
    run's training and every job after the jobs it needs; a job's target is a module-level
    function of its request, the same call whether it runs in a process here
    (:func:`cornerpoint3d.study.parallel.run_jobs`) or on a cluster node
    (:func:`cornerpoint3d.study.slurm.submit_jobs`).

    ``share``: the cores each job may use where the jobs share one machine (a new CPU run's
    processes, one thread each, and the tests' threads); ``None``: each job has a machine's
    allocation of its own and the trainings' options as given. ``train_options``: fields of
    :class:`~cornerpoint3d.engine.api.TrainRequest` for every training (``device``, ...).

    ``test_slots``: the tests that wait for no training become that many jobs at most, each a
    worker that runs its share of them in one process (:mod:`cornerpoint3d.study.eval_workers`);
    ``None``: a job per test."""
    from cornerpoint3d.study.parallel import Job

    folder_job = {planned[n].folder: f"train {n}" for n in to_train}
    tests: Dict[str, List[Job]] = {}  # by the last training each needs ("" for none)
    for name, target, folder in to_test:
        needs = tuple(folder_job[planned[n].folder] for n in spec.stages(name) if planned[n].folder in folder_job)
        tests.setdefault(needs[0] if needs else "", []).append(
            Job(f"test {name} on {target}", _test_step, evaluation_request(spec, planned[name], target, folder),
                Path(logs) / f"{folder.name}.log", needs, threads=share))
    # each test right after its run's training in the queue: results come in while the study trains
    jobs: List[Job] = list(tests.get("", []))
    if test_slots is not None and jobs:
        jobs = test_share_jobs(spec, [step for step in to_test if not any(
            planned[n].folder in folder_job for n in spec.stages(step[0]))], planned, logs, test_slots, share)
    for name in to_train:
        request = train_request(spec, planned[name], planned, **train_options)
        if share is not None:
            request = _sharing_cores(request, share)
        first = spec.runs[name].first_stage
        needs = (folder_job[planned[first].folder],) if first and planned[first].folder in folder_job else ()
        jobs.append(Job(f"train {name}", _train_step, request, Path(logs) / f"{planned[name].run_id}.log", needs,
                        threads=request.threads))
        jobs += tests.get(f"train {name}", [])
    return jobs


#: a stage-two test's cost, as a share of a test of its own, when it shares its first stage's pass
#: (about 0.54 measured: docs/performance.md, "Studies")
SHARED_TEST_COST = 0.5


def test_share_jobs(spec: StudySpec, steps: Sequence[TestStep], planned: Mapping[str, PlannedRun], logs: Path,
                    slots: int, threads: Optional[int] = None) -> List["Job"]:
    """``steps`` as at most ``slots`` jobs, each a worker process that starts at its share of the
    tests (:func:`cornerpoint3d.study.eval_workers.shares`: by target, then by family (a first
    stage and the runs built on it, tested one after the other so that they share its pass over
    the frames: :mod:`cornerpoint3d.engine.first_stage_sharing`), config file and test settings)
    and then takes the blocks the others have not claimed (``eval_workers.claiming_workers``); each
    test's log is the one a job of its own writes."""
    from cornerpoint3d.study.parallel import Job
    from cornerpoint3d.study.eval_workers import claiming_workers, run_share, shares

    tested = {(n, t) for n, t, _ in steps}

    def family(step: TestStep) -> Tuple[str, str]:
        root = spec.stages(step[0])[-1]
        return step[1], f"{spec.runs[root].config}/{root}"

    def key(step: TestStep) -> Tuple[Tuple[str, str], int, str, str]:
        run = spec.runs[step[0]]
        return (family(step), len(spec.stages(step[0])), run.config,
                json.dumps([list(o) for o in run.test_overrides], default=str))

    def weight(step: TestStep) -> float:
        # a stage two whose first stage is tested beside it: its RoI head, its files and its evaluation
        first = spec.runs[step[0]].first_stage
        return SHARED_TEST_COST if first and (first, step[1]) in tested else 1.0

    groups = shares(steps, key, slots, family=family, weight=weight)
    workers = claiming_workers(
        [[(f"test {n} on {t}", evaluation_request(spec, planned[n], t, f), Path(logs) / f"{f.name}.log")
          for n, t, f in group] for group in groups], [[family(step) for step in group] for group in groups], logs)
    jobs = []
    for k, (group, payload) in enumerate(zip(groups, workers), 1):
        targets = ", ".join(sorted({t for _, t, _ in group}))
        jobs.append(Job(f"tests {k}/{len(groups)} (from {len(group)} on {targets})", run_share, payload,
                        Path(logs) / f"tests-{k}-of-{len(groups)}.log", threads=threads))
    return jobs


def _sharing_cores(request, cores: int):
    """``request`` for a run that shares the machine: ``processes`` resolved against ``cores``
    (a resumed run keeps its count) and one thread per process unless set."""
    from cornerpoint3d.engine.api import local_process_count
    from cornerpoint3d.engine.config import load_experiment

    batch = load_experiment(request.config, request.overrides).train.batch_size_per_gpu
    processes = local_process_count(request, batch, cpus=cores)
    threads = request.threads if request.threads is not None else max(1, cores // processes)
    import dataclasses

    return dataclasses.replace(request, processes=str(processes), threads=threads)


def _train_step(request) -> int:
    """A training step of a parallel study (module level: it runs in a spawned process)."""
    from cornerpoint3d.engine.api import train

    return train(request)


def _test_step(request) -> int:
    """A test step of a parallel study."""
    from cornerpoint3d.engine.api import test

    test(request, echo=False)
    return 0


def run_tests(tests: Sequence[Tuple[str, Any, Hashable]], jobs: int, logs: Path, log=print) -> None:
    """Run ``(label, TestRequest, family)`` triples in ``jobs`` worker processes (``jobs`` 1: here),
    each its share of them by target and family (:mod:`cornerpoint3d.study.eval_workers`): the
    tests of one family on one target (a first stage and the runs built on it, stored alike) run
    one after the other, so that those holding the same first stage share its pass over the frames.
    An :class:`InputError` names the shares where a test failed (each test's output in ``logs``,
    the failed ones named in ``logs/tests-K-of-N.log`` or above).
    """
    from cornerpoint3d.study.eval_workers import claiming_workers, remove_claims, run_share, shares

    def key(test: Tuple[str, Any, Hashable]) -> Tuple[str, str, str, str]:
        request = test[1]
        return str(request.data), str(request.domain), str(test[2]), str(request.overrides)

    groups = shares(list(tests), key, max(1, jobs), family=lambda t: (key(t)[:3]))
    payloads = claiming_workers([[(label, r, Path(logs) / f"{Path(r.out).name}.log") for label, r, _ in group]
                                 for group in groups], [[key(t)[:3] for t in group] for group in groups], logs)
    if jobs <= 1:
        for payload in payloads:
            if run_share(payload) != 0:
                raise InputError(f"tests did not complete: see the FAILED lines above (logs in {logs})")
        return
    from cornerpoint3d.engine.local_launch import usable_cpus
    from cornerpoint3d.study import parallel

    share = max(1, usable_cpus() // jobs)
    steps = [parallel.Job(f"tests {k}/{len(groups)}", run_share, payload,
                          Path(logs) / f"tests-{k}-of-{len(groups)}.log", threads=share)
             for k, payload in enumerate(payloads, 1)]
    try:
        status = parallel.run_jobs(steps, jobs, log)
    finally:
        remove_claims(logs)
    failed = [name for name, code in status.items() if code != 0]
    if failed:
        raise InputError(f"{len(failed)} tests did not complete: {', '.join(failed)} (logs in {logs})")
