"""The engine as a library: train a config into a run folder, test a checkpoint on a target.

``cornerpoint3d train`` and ``cornerpoint3d test`` are thin layers over :func:`train` and
:func:`test`; studies (``cornerpoint3d.study``) and scripts call these directly::

    from cornerpoint3d.engine.api import TrainRequest, TestRequest, train, test

    train(TrainRequest("configs/cpu/second_sim-waymo.yaml", "runs/second", export="ckpt.pt"))
    summary = test(TestRequest("ckpt.pt", "data/sim/kitti", "runs/second_w2k", bootstrap=500))

A request is plain data (:mod:`cornerpoint3d.engine.requests`; picklable: the training
processes a CPU run starts each receive it). Each call resolves its request once
(:class:`ResolvedTrain`, :class:`ResolvedTest`): the config read, the run folder looked
into and a checkpoint loaded a single time. Bad input raises
:class:`cornerpoint3d.errors.InputError` naming the file.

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
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import torch
import yaml
from torch import nn

from cornerpoint3d.config_compose import override_text
from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.data.domain import DOMAIN_FILE, DomainInfo
from cornerpoint3d.engine.checkpoint import export_model_checkpoint
from cornerpoint3d.engine.config import ExperimentConfig, load_experiment
from cornerpoint3d.engine.data_setup import check_source, training_samples
from cornerpoint3d.engine.distributed import init_distributed, resolve_device, shutdown
from cornerpoint3d.engine.inference import load_trained_checkpoint
from cornerpoint3d.engine.initial_weights import check_initial_config, require_first_stage
from cornerpoint3d.engine.local_launch import launch, processes_for_batch, usable_cpus
from cornerpoint3d.engine.provenance import initial_weights_mismatch, simulator_mismatch, training_data_provenance
from cornerpoint3d.engine.requests import TestRequest, TrainRequest
from cornerpoint3d.engine.run_folder import RunFolder
from cornerpoint3d.engine.run_log import training_seconds
from cornerpoint3d.engine.target_eval import TargetRun, evaluate_on_target, evaluate_sharing_first_stage
from cornerpoint3d.engine.target_inputs import TargetInputs
from cornerpoint3d.engine.trainer import TrainingJob, run_training, seed_everything
from cornerpoint3d.errors import InputError
from cornerpoint3d.folder_lock import hold_folder
from cornerpoint3d.io_utils import atomic_write_json, atomic_write_text, replaced_directory
from cornerpoint3d.metrics.report import format_table
from cornerpoint3d.models.build import build_detector

__all__ = ["SUMMARY_FILE", "TrainRequest", "TestRequest", "ResolvedTrain", "ResolvedTest", "train", "test",
           "resolve_train", "resolve_test", "local_process_count", "stored_config", "check_output_folder"]

SUMMARY_FILE = "summary.json"


# --------------------------------------------------------------------------- training


@dataclass(frozen=True)
class ResolvedTrain:
    """A :class:`TrainRequest` resolved once, in the process that :func:`train` was called in.

    Attributes:
        request: the request as given.
        cfg: its experiment config, with the request's ``iterations``, ``data`` and ``init`` applied.
        folder: the run folder as found (latest checkpoint, its stored config and data order).
    """

    request: TrainRequest
    cfg: ExperimentConfig
    folder: RunFolder

    @property
    def out(self) -> Path:
        return self.folder.out


def resolve_train(request: TrainRequest) -> ResolvedTrain:
    """Look into the run folder, read the config, load the latest checkpoint (each once).

    ``resume="never"`` refuses a folder that already holds checkpoints, before anything is read.
    """
    out = Path(request.out)
    latest = RunFolder.latest_in(out)
    if request.resume == "never" and latest is not None:
        raise InputError("the run folder already holds checkpoints (use --resume auto to continue it)", out)
    cfg = load_experiment(request.config, request.overrides)
    if request.iterations is not None:
        cfg.train.iterations = request.iterations
    if request.data is not None:
        cfg.data.root = request.data
    if request.domain is not None:
        cfg.data.domain = request.domain
    if request.init is not None:
        cfg.train.init_from = request.init
    return ResolvedTrain(request, cfg, RunFolder.at(out, latest))


def train(request: TrainRequest) -> int:
    """Train (or resume) ``request``; 0 on success. A new run that fails before its first
    checkpoint leaves no folder behind. The run folder's lock (:mod:`cornerpoint3d.folder_lock`)
    is held throughout: a second ``train`` on it fails at once."""
    with hold_folder(request.out, "run folder"):
        return _removing_unstarted_run(Path(request.out), lambda: _launch(resolve_train(request)))


def _removing_unstarted_run(out: Path, body: Callable[[], int]) -> int:
    """``body()``; when it fails (an exception or a non-zero status) before a new run in ``out``
    wrote its first checkpoint, ``out`` is removed: a bad frame or config leaves no folder behind."""
    fresh = not out.exists() or (out.is_dir() and not any(out.iterdir()))
    status = 1
    try:
        status = body()
        return status
    finally:
        if status != 0 and fresh and out.is_dir() and RunFolder.latest_in(out) is None:
            shutil.rmtree(out, ignore_errors=True)


def _launch(run: ResolvedTrain) -> int:
    """Check a new run's initial weights, then train here or in one process per core."""
    cfg = run.cfg
    if run.folder.is_new:  # a new run: its initial weights must fit
        plain = to_dict(cfg)
        require_first_stage(plain)
        if cfg.train.init_from:
            initial = check_initial_config(plain, cfg.train.init_from)
            mismatch = initial_weights_mismatch(initial.get("training_data"), _source_provenance(cfg),
                                                cfg.model.roi_head is not None)
            if mismatch:
                print(f"warning: {mismatch}", file=sys.stderr)
    processes = local_process_count(run.request, cfg.train.batch_size_per_gpu, folder=run.folder)
    if processes > 1:
        check_source(cfg.data, cfg.grid)  # a bad source is one message, not one per process
        return launch(processes, launched_process, run)
    return train_here(run)


def _source_provenance(cfg: ExperimentConfig) -> Dict[str, Any]:
    """The ``training_data`` a run of ``cfg`` will record (``engine.provenance``), from its root's
    ``domain.json`` where it has one."""
    domain_file = Path(cfg.data.root) / DOMAIN_FILE
    domain = DomainInfo.from_file(domain_file) if domain_file.is_file() else None
    return training_data_provenance(domain, str(cfg.data.root), cfg.data.domain)


def launched_process(run: ResolvedTrain) -> int:
    """One of the processes :func:`train` starts: train, reporting an input error as the CLI does."""
    try:
        return train_here(run)
    except InputError as e:
        print(f"cornerpoint3d train: error: {e}", file=sys.stderr)
        return 1


def stored_config(plain: dict, out: Path) -> dict:
    """The config as the run in ``out`` stored it, when that is the same experiment
    (:meth:`RunFolder.config_for`)."""
    return RunFolder.read(out).config_for(plain)


def local_process_count(request: TrainRequest, batch_size: int, cpus: Optional[int] = None,
                        folder: Optional[RunFolder] = None) -> int:
    """Processes :func:`train` starts itself: 1 under torchrun or on a GPU, else
    ``request.processes`` (auto: the resumed run's count, or :func:`processes_for_batch` of
    ``cpus``, default the cores this process may use). ``folder``: the run folder as already
    read (default: read ``request.out`` when the count depends on it)."""
    on_gpu = request.device == "cuda" or (request.device == "auto" and torch.cuda.is_available())
    if os.environ.get("WORLD_SIZE") or on_gpu:
        return 1
    if request.processes != "auto":
        n = int(request.processes)
        if batch_size % n:
            raise InputError(f"--processes {n} cannot share the batch of {batch_size} frames evenly")
        return n
    stored = None
    if request.resume == "auto":
        stored = (folder or RunFolder.read(Path(request.out))).process_count(batch_size)
    return stored if stored is not None else processes_for_batch(batch_size, cpus or usable_cpus())


def train_here(run: ResolvedTrain) -> int:
    """Train in this process (alone, or as one rank of a torchrun / launched job)."""
    request, cfg, out = run.request, run.cfg, run.out
    if request.threads is not None:
        torch.set_num_threads(request.threads)
    ctx = init_distributed(request.device)
    try:
        seed_everything(cfg.train.seed)  # the model's initial weights depend on the seed only
        model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
        samples = training_samples(cfg.data, cfg.grid, cfg.train.seed)
        plain = run.folder.config_for(to_dict(cfg))
        if ctx.is_main and run.folder.is_new:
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
            dst = export_model_checkpoint(result.final_checkpoint, request.export,
                                          note={"config_file": str(request.config),
                                                "training_seconds": training_seconds(out)},
                                          storage=request.export_storage)
            print(f"train: release checkpoint {dst} ({dst.stat().st_size / 1e6:.1f} MB)")
    return 0


# --------------------------------------------------------------------------- testing


@dataclass(frozen=True)
class ResolvedTest:
    """A :class:`TestRequest` resolved once: its checkpoint loaded a single time.

    Attributes:
        request: the request as given.
        out: the output folder (checked by :func:`check_output_folder`).
        device: where the model runs.
        model: the checkpoint's detector, weights loaded, in eval mode on ``device``.
        cfg: the checkpoint's stored config with the request's test-time overrides.
        training_data: the checkpoint's ``training_data`` (``engine.provenance``; ``None`` in
            checkpoints written before it existed).
        target_domain: the target's ``domain.json`` (``None`` without one: a real-data preset).
        target: where and how to test (the request's settings, else the config's ``eval``).
    """

    request: TestRequest
    out: Path
    device: torch.device
    model: nn.Module
    cfg: ExperimentConfig
    training_data: Optional[Dict[str, Any]]
    target_domain: Optional[DomainInfo]
    target: TargetRun

    @property
    def simulator_mismatch(self) -> Optional[str]:
        """The warning when the target was simulated by another simulator version than the training data."""
        return simulator_mismatch(self.training_data, self.target_domain)


def check_output_folder(out: Path) -> None:
    """Refuse an ``out`` that is a file, or a non-empty folder not written by :func:`test`."""
    if out.exists() and not out.is_dir():
        raise InputError("--out names a file, not a folder", out)
    if out.is_dir() and any(out.iterdir()) and not (out / SUMMARY_FILE).is_file():
        raise InputError(f"--out holds files that `test` did not write (no {SUMMARY_FILE}); "
                         "it would replace them: choose another folder", out)


def resolve_test(request: TestRequest) -> ResolvedTest:
    """Check ``out``, pick the device, load the checkpoint into its model, read the target's ``domain.json``."""
    out = Path(request.out)
    check_output_folder(out)
    device = resolve_device(request.device)
    model, cfg, ckpt = load_trained_checkpoint(request.ckpt, device, request.overrides)
    domain_file = Path(request.data) / DOMAIN_FILE
    domain = DomainInfo.from_file(domain_file) if domain_file.is_file() else None
    target = TargetRun(data_root=request.data, split=request.split or cfg.eval.split, preset=request.domain,
                       limit=request.limit, batch_size=request.batch_size or cfg.eval.batch_size,
                       num_workers=cfg.eval.num_workers,
                       cs_definition=request.cs_definition or cfg.eval.cs_definition,
                       evaluate=request.evaluate, eval_range=request.eval_range, ego_radius=request.ego_radius,
                       bootstrap=request.bootstrap, point_features=request.point_features)
    return ResolvedTest(request, out, device, model, cfg, ckpt.get("training_data"), domain, target)


def test(request: TestRequest, echo: bool = True, inputs: Optional[TargetInputs] = None) -> Dict[str, Any]:
    """Detect on the target, write ``request.out``, evaluate.

    Returns the summary written to ``summary.json`` plus ``metrics`` (the evaluator's
    result, :class:`cornerpoint3d.metrics.evaluate.EvalResult`, or ``None`` without evaluation).
    ``echo`` prints the metrics table and a one-line summary, as ``cornerpoint3d test`` does.
    ``inputs``: the target's prepared frames kept across the tests of one process
    (:class:`~cornerpoint3d.engine.target_inputs.TargetInputs`; the outputs are the same).
    """
    return test_resolved([resolve_test(request)], echo, inputs)[0]


def test_resolved(runs: Sequence[ResolvedTest], echo: bool = False,
                  inputs: Optional[TargetInputs] = None) -> List[Dict[str, Any]]:
    """:func:`test` of each resolved request: one, or several whose models share a first stage and
    read the same kept samples of ``inputs`` (:func:`cornerpoint3d.engine.first_stage_sharing.sharing_groups`),
    which then run through it once a batch. Each writes exactly what it writes alone; each output
    folder is replaced as a whole only once every test of the group is done."""
    for run in runs:
        if run.simulator_mismatch:
            print(f"warning: {run.simulator_mismatch}", file=sys.stderr)
    with ExitStack() as stack:
        stagings = [stack.enter_context(replaced_directory(run.out)) for run in runs]
        if len(runs) == 1:
            run = runs[0]
            summaries = [evaluate_on_target(run.model, run.cfg, run.target, stagings[0], run.device, inputs)]
        else:
            if inputs is None:
                raise ValueError("tests that share a first stage need the TargetInputs that prepared their frames")
            summaries = evaluate_sharing_first_stage(
                [(run.model, run.cfg, run.target, staging) for run, staging in zip(runs, stagings)],
                runs[0].device, inputs)
        results = []
        for run, staging, summary in zip(runs, stagings, summaries):
            results.append(summary.pop("metrics"))
            summary["checkpoint"] = str(run.request.ckpt)
            summary["config_overrides"] = [override_text(o) for o in run.request.overrides]
            summary["training_data"] = run.training_data
            summary["simulator_mismatch"] = run.simulator_mismatch
            atomic_write_json(staging / SUMMARY_FILE, summary)
    if echo:
        for run, result, summary in zip(runs, results, summaries):
            if result is not None:
                print(format_table(result))
            print(f"test: {summary['frames']} frames, {summary['detections']} detections -> {run.out / 'predictions'}")
    return [{**summary, "metrics": result} for summary, result in zip(summaries, results)]
