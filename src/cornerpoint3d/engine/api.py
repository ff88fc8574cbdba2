"""The engine as a library: train a config into a run folder, test a checkpoint on a target.

``cornerpoint3d train`` and ``cornerpoint3d test`` are thin layers over :func:`train` and
:func:`test`; studies (``cornerpoint3d.study``) and scripts call these directly::

    from cornerpoint3d.engine.api import TrainRequest, TestRequest, train, test

    train(TrainRequest("configs/cpu/second_sim-waymo.yaml", "runs/second", export="ckpt.pt"))
    summary = test(TestRequest("ckpt.pt", "data/sim/kitti", "runs/second_w2k", bootstrap=500))

A request is plain data (picklable: the training processes a CPU run starts each receive
it). Bad input raises :class:`cornerpoint3d.errors.InputError` naming the file.

Training resumes: a second :func:`train` with the same request continues the run in
``out`` from its last checkpoint and ends with the weights of an uninterrupted run
(CPU, same number of processes). On a CPU with several cores it starts one
single-thread process per core, up to the batch size (``processes``), which split the
recipe's batch (:mod:`cornerpoint3d.engine.local_launch`); a resumed run keeps the count
it was started with.
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Tuple

import yaml

from cornerpoint3d.config_compose import Override
from cornerpoint3d.errors import InputError

SUMMARY_FILE = "summary.json"


@dataclass(frozen=True)
class TrainRequest:
    """Train ``config`` into the run folder ``out``.

    Attributes:
        config: experiment YAML (``configs/``).
        out: run folder (``config.yaml``, ``checkpoints/``, ``train_log.csv``, ``tensorboard/``).
        overrides: ``--set`` overrides of the config (parsed, ``config_compose.parse_set``);
            the overridden config is the run's, so a resumed run needs the same ones.
        resume: ``auto`` continues the run in ``out``; ``never`` refuses a folder with checkpoints.
        iterations: train this many iterations instead of the config's.
        data: source dataset root (overrides ``data.root``).
        init: initial weights (overrides ``train.init_from``; a two-stage config's first stage).
        device: ``auto`` (CUDA when available), ``cpu`` or ``cuda``.
        processes: CPU training processes sharing the batch, ``auto`` or a count as text.
        threads: torch CPU threads per process (default: 1 with several processes).
        export: when training is complete, also write a release checkpoint here.
        export_storage: its weights' storage, ``float32``, ``float16`` (half the size) or ``float16-large``
            (``engine.checkpoint.stored_weights``).
    """

    config: str
    out: str
    overrides: Tuple[Override, ...] = ()
    resume: str = "auto"
    iterations: Optional[int] = None
    data: Optional[str] = None
    init: Optional[str] = None
    device: str = "auto"
    processes: str = "auto"
    threads: Optional[int] = None
    export: Optional[str] = None
    export_storage: str = "float32"


@dataclass(frozen=True)
class TestRequest:
    """Run checkpoint ``ckpt`` on the target dataset ``data`` and write ``out``.

    ``out`` holds ``predictions/`` (KITTI result files in the target's camera frame),
    ``ground_truth/`` (the labels as evaluated), ``metrics.json`` and ``summary.json``; it is
    written as a whole (into a sibling folder that replaces it when complete), and a
    non-empty folder not written by ``test`` is refused.

    Attributes:
        split: split name or frame-list file (default: the config's ``eval.split``).
        domain: real-data preset when ``data`` has no ``domain.json``.
        limit: only the first N frames.
        batch_size: frames per inference batch (default: the config's).
        ego_radius: drop points closer than this (BEV, m) to the sensor (default: the target's).
        cs_definition: G_cs definition, ``paper`` or ``released`` (default: the config's).
        evaluate: compute metrics (else predictions only).
        bootstrap: replicates of the 95 % bootstrap intervals over frames (0: none).
        eval_range: ``model`` (ground truth inside the model's BEV range) or ``all``.
        overrides: test-time ``--set`` overrides of the stored config (decoding, eval).
    """

    __test__ = False  # not a pytest test class despite the name

    ckpt: str
    data: str
    out: str
    split: Optional[str] = None
    domain: Optional[str] = None
    limit: Optional[int] = None
    device: str = "auto"
    batch_size: Optional[int] = None
    ego_radius: Optional[float] = None
    cs_definition: Optional[str] = None
    evaluate: bool = True
    bootstrap: int = 0
    eval_range: str = "model"
    overrides: Tuple[Override, ...] = field(default_factory=tuple)


# --------------------------------------------------------------------------- training


def train(request: TrainRequest) -> int:
    """Train (or resume) ``request``; 0 on success. A new run that fails before its first
    checkpoint leaves no folder behind. The run folder's lock (:mod:`cornerpoint3d.folder_lock`)
    is held throughout: a second ``train`` on it fails at once."""
    from cornerpoint3d.folder_lock import hold_folder

    with hold_folder(request.out, "run folder"):
        return _removing_unstarted_run(Path(request.out), lambda: _launch(request))


def _removing_unstarted_run(out: Path, body: Callable[[], int]) -> int:
    """``body()``; when it fails (an exception or a non-zero status) before a new run in ``out``
    wrote its first checkpoint, ``out`` is removed: a bad frame or config leaves no folder behind."""
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    fresh = not out.exists() or (out.is_dir() and not any(out.iterdir()))
    status = 1
    try:
        status = body()
        return status
    finally:
        if status != 0 and fresh and out.is_dir() and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is None:
            shutil.rmtree(out, ignore_errors=True)


def _launch(request: TrainRequest) -> int:
    """Check a new run's initial weights, then train here or in one process per core."""
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.engine.initial_weights import check_initial_config, require_first_stage
    from cornerpoint3d.engine.local_launch import launch
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    out = Path(request.out)
    if request.resume == "never" and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is not None:
        raise InputError("the run folder already holds checkpoints (use --resume auto to continue it)", out)
    cfg = load_experiment(request.config, request.overrides)
    if request.init is not None:
        cfg.train.init_from = request.init
    if CheckpointDirectory(out / CHECKPOINT_DIR).latest() is None:  # a new run: its initial weights must fit
        plain = to_dict(cfg)
        require_first_stage(plain)
        if cfg.train.init_from:
            check_initial_config(plain, cfg.train.init_from)
    processes = local_process_count(request, cfg.train.batch_size_per_gpu)
    if processes > 1:
        return launch(processes, launched_process, request)
    return train_here(request)


def launched_process(request: TrainRequest) -> int:
    """One of the processes :func:`train` starts: train, reporting an input error as the CLI does."""
    try:
        return train_here(request)
    except InputError as e:
        print(f"cornerpoint3d train: error: {e}", file=sys.stderr)
        return 1


def stored_config(plain: dict, out: Path) -> dict:
    """The config as the run in ``out`` stored it, when that is the same experiment.

    A run whose checkpoint was written before a config field was added (or renamed: the
    dict is migrated, ``engine.config_migration``) stores a dict in the older schema; read
    back through today's (defaults filled in) it may equal ``plain``, and then the stored
    dict is used so that the resume check passes.
    Any real difference is left for the trainer to refuse.
    """
    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
    from cornerpoint3d.engine.config import stored_experiment
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    latest = CheckpointDirectory(out / CHECKPOINT_DIR).latest()
    if latest is None:
        return plain
    stored = load_checkpoint(latest)["config"]
    try:
        normalized = to_dict(stored_experiment(stored))
    except InputError:
        return plain
    return stored if normalized == plain else plain


def _stored_process_count(out: Path, batch_size: int) -> Optional[int]:
    """How many processes the run in ``out`` shares its batch between (``None``: no run yet)."""
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    latest = CheckpointDirectory(out / CHECKPOINT_DIR).latest()
    if latest is None:
        return None
    order = load_checkpoint(latest).get("data_order", {})
    world, per_rank = int(order.get("world_size", 1)), int(order.get("batch_size", batch_size))
    return world if world > 1 and world * per_rank == batch_size else 1


def local_process_count(request: TrainRequest, batch_size: int, cpus: Optional[int] = None) -> int:
    """Processes :func:`train` starts itself: 1 under torchrun or on a GPU, else
    ``request.processes`` (auto: the resumed run's count, or :func:`processes_for_batch` of
    ``cpus``, default the cores this process may use)."""
    import torch

    from cornerpoint3d.engine.local_launch import processes_for_batch, usable_cpus

    on_gpu = request.device == "cuda" or (request.device == "auto" and torch.cuda.is_available())
    if os.environ.get("WORLD_SIZE") or on_gpu:
        return 1
    if request.processes != "auto":
        n = int(request.processes)
        if batch_size % n:
            raise InputError(f"--processes {n} cannot share the batch of {batch_size} frames evenly")
        return n
    stored = _stored_process_count(Path(request.out), batch_size) if request.resume == "auto" else None
    return stored if stored is not None else processes_for_batch(batch_size, cpus or usable_cpus())


def train_here(request: TrainRequest) -> int:
    """Train in this process (alone, or as one rank of a torchrun / launched job)."""
    import torch

    from cornerpoint3d.config_schema import to_dict
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.engine.data_setup import training_samples
    from cornerpoint3d.engine.distributed import init_distributed, shutdown
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR, TrainingJob, run_training, seed_everything
    from cornerpoint3d.io_utils import atomic_write_text
    from cornerpoint3d.models.build import build_detector

    cfg = load_experiment(request.config, request.overrides)
    if request.iterations is not None:
        cfg.train.iterations = request.iterations
    if request.data is not None:
        cfg.data.root = request.data
    if request.init is not None:
        cfg.train.init_from = request.init
    out = Path(request.out)
    if request.threads is not None:
        torch.set_num_threads(request.threads)
    ctx = init_distributed(request.device)
    try:
        seed_everything(cfg.train.seed)  # the model's initial weights depend on the seed only
        model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
        samples = training_samples(cfg.data, cfg.grid, cfg.train.seed)
        plain = stored_config(to_dict(cfg), out)
        if ctx.is_main and CheckpointDirectory(out / CHECKPOINT_DIR).latest() is None:
            # a run with checkpoints keeps its own config.yaml (a different config is refused below)
            atomic_write_text(out / "config.yaml", yaml.safe_dump(plain, sort_keys=False))
        result = run_training(TrainingJob(model, samples, cfg.train, plain), out, ctx,
                              resume=request.resume == "auto")
    finally:
        shutdown(ctx)
    if ctx.is_main:
        how = f"resumed from {result.resumed_from.name}, " if result.resumed_from else ""
        print(f"train: {how}{result.iterations} iterations done; checkpoint {result.final_checkpoint}")
        if request.export:
            from cornerpoint3d.engine.checkpoint import export_model_checkpoint
            from cornerpoint3d.engine.run_log import training_seconds

            dst = export_model_checkpoint(result.final_checkpoint, request.export,
                                          note={"config_file": str(request.config),
                                                "training_seconds": training_seconds(out)},
                                          storage=request.export_storage)
            print(f"train: release checkpoint {dst} ({dst.stat().st_size / 1e6:.1f} MB)")
    return 0


# --------------------------------------------------------------------------- testing


def check_output_folder(out: Path) -> None:
    """Refuse an ``out`` that is a file, or a non-empty folder not written by :func:`test`."""
    if out.exists() and not out.is_dir():
        raise InputError("--out names a file, not a folder", out)
    if out.is_dir() and any(out.iterdir()) and not (out / SUMMARY_FILE).is_file():
        raise InputError(f"--out holds files that `test` did not write (no {SUMMARY_FILE}); "
                         "it would replace them: choose another folder", out)


def provenance_check(ckpt: Path, data_root: Path) -> Tuple[Optional[dict], Optional[str]]:
    """The checkpoint's ``training_data`` and the simulator-version warning for this target (or ``None``)."""
    from cornerpoint3d.data.domain import DOMAIN_FILE, DomainInfo
    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.engine.provenance import simulator_mismatch

    training_data = load_checkpoint(ckpt).get("training_data")
    domain_file = data_root / DOMAIN_FILE
    target = DomainInfo.from_file(domain_file) if domain_file.is_file() else None
    return training_data, simulator_mismatch(training_data, target)


def test(request: TestRequest, echo: bool = True) -> Dict[str, Any]:
    """Detect on the target, write ``request.out``, evaluate.

    Returns the summary written to ``summary.json`` plus ``metrics`` (the evaluator's
    result, :class:`cornerpoint3d.metrics.ap.EvalResult`, or ``None`` without evaluation).
    ``echo`` prints the metrics table and a one-line summary, as ``cornerpoint3d test`` does.
    """
    from cornerpoint3d.config_compose import override_text
    from cornerpoint3d.engine.distributed import resolve_device
    from cornerpoint3d.engine.inference import load_trained_model
    from cornerpoint3d.engine.target_eval import TargetRun, evaluate_on_target
    from cornerpoint3d.io_utils import atomic_write_json, replaced_directory

    out = Path(request.out)
    check_output_folder(out)
    device = resolve_device(request.device)
    model, cfg = load_trained_model(request.ckpt, device, request.overrides)
    training_data, mismatch = provenance_check(Path(request.ckpt), Path(request.data))
    if mismatch:
        print(f"warning: {mismatch}", file=sys.stderr)
    target = TargetRun(data_root=request.data, split=request.split or cfg.eval.split, preset=request.domain,
                       limit=request.limit, batch_size=request.batch_size or cfg.eval.batch_size,
                       num_workers=cfg.eval.num_workers,
                       cs_definition=request.cs_definition or cfg.eval.cs_definition,
                       evaluate=request.evaluate, eval_range=request.eval_range, ego_radius=request.ego_radius,
                       bootstrap=request.bootstrap)
    with replaced_directory(out) as staging:
        summary = evaluate_on_target(model, cfg, target, staging, device)
        result = summary.pop("metrics")
        summary["checkpoint"] = str(request.ckpt)
        summary["config_overrides"] = [override_text(o) for o in request.overrides]
        summary["training_data"] = training_data
        summary["simulator_mismatch"] = mismatch
        atomic_write_json(staging / SUMMARY_FILE, summary)
    if echo:
        if result is not None:
            from cornerpoint3d.metrics.report import format_table

            print(format_table(result))
        print(f"test: {summary['frames']} frames, {summary['detections']} detections -> {out / 'predictions'}")
    return {**summary, "metrics": result}

