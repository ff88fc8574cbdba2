"""The training loop: deterministic, resumable, single process or DDP.

Determinism contract: with the same config, seed and world size, a run that is
killed (even with SIGKILL) and started again with the same command ends with
bit-identical weights to a run that was never interrupted, on CPU. What makes
it so:

- the data order of iteration ``k`` is a function of ``(seed, k)`` (``data_order``);
- each frame's augmentation generator is a function of ``(seed, epoch, index)``;
- one DataLoader serves every iteration from the start (or resume) point to the end, so its
  workers start once per run, not once per epoch; they are seeded from ``(seed, first
  iteration)``, never from the global RNG (and transforms draw from the sample's own generator);
- a checkpoint holds model, optimiser, schedule, AMP scaler, the iteration and
  every global RNG state, and is written atomically after a completed iteration.

When the ranks share one batch (several processes on one CPU, ``DistContext.shares_batch``)
each takes its part of ``train.batch_size_per_gpu``; BatchNorm and the loss normalisers
then use the whole batch (:mod:`cornerpoint3d.models.shared_batch`), so the gradient is
the single-process one up to float rounding order. The guarantee above holds for a given
number of processes.

On CUDA, kernels may be non-deterministic (atomics in sparse convolution), so
a resumed GPU run matches statistically, not bit for bit.
"""

from __future__ import annotations

import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader

from cornerpoint3d.errors import InputError
from cornerpoint3d.engine.checkpoint import (CheckpointDirectory, capture_rng_state, load_checkpoint,
                                             restore_rng_state)
from cornerpoint3d.engine.collate import collate_voxel_samples
from cornerpoint3d.engine.config_diff import first_difference
from cornerpoint3d.engine.data_order import DataOrder, RunBatches
from cornerpoint3d.process_lifetime import worker_dies_with
from cornerpoint3d.engine.initial_weights import load_initial_weights, require_first_stage
from cornerpoint3d.engine.provenance import training_data_provenance
from cornerpoint3d.engine.distributed import (DistContext, all_gather_objects, barrier, sum_reducer,
                                               unwrap_model, wrap_model)
from cornerpoint3d.engine.optim import OneCycleSettings, build_adam_onecycle, clip_gradients
from cornerpoint3d.engine.run_log import RunLogger
from cornerpoint3d.engine.samples import FrameSamples
from cornerpoint3d.engine.sections import TrainConfig
from cornerpoint3d.io_utils import disk_full_as_input_error, remove_temporaries
from cornerpoint3d.models.shared_batch import batch_total, convert_to_shared_batchnorm, shared_batch

CHECKPOINT_DIR = "checkpoints"


class TrainingDiverged(InputError):
    """The loss became NaN or infinite (usually a learning rate too high for the batch)."""


@dataclass
class TrainingJob:
    """Everything a run needs, already built.

    Attributes:
        model: the detector (CPU, freshly initialised after ``seed_everything``);
            ``model(batch)`` returns a dict of losses with the total under ``"loss"``.
        samples: the training frames with their transforms and voxelizer.
        train: the loop settings.
        config: the experiment config as a plain dict (stored in checkpoints and
            compared on resume).
    """

    model: nn.Module
    samples: FrameSamples
    train: TrainConfig
    config: Dict[str, Any]


@dataclass
class TrainResult:
    iterations: int
    final_checkpoint: Optional[Path]
    resumed_from: Optional[Path]


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch (CPU and CUDA) global generators."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def total_iterations(train: TrainConfig, order: DataOrder) -> int:
    return train.iterations if train.iterations is not None else train.epochs * order.batches_per_epoch


def rank_batch_size(train: TrainConfig, ctx: DistContext) -> int:
    """Frames per rank and iteration: the recipe's batch, or this rank's share of it when the
    ranks split one batch (``ctx.shares_batch``)."""
    if not ctx.shares_batch:
        return train.batch_size_per_gpu
    if train.batch_size_per_gpu % ctx.world_size:
        raise InputError(f"{ctx.world_size} processes cannot share a batch of {train.batch_size_per_gpu} "
                         f"frames evenly")
    return train.batch_size_per_gpu // ctx.world_size


def _worker_init(worker_id: int) -> None:
    # torch seeds each worker from the loader's generator; make numpy/random follow it
    # so that a transform using them by mistake is still reproducible.
    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)
    random.seed(seed)


def _run_loader(samples: FrameSamples, order: DataOrder, start: int, stop: int, num_workers: int,
                pin_memory: bool) -> DataLoader:
    """The loader of iterations ``start`` to ``stop - 1`` (see the module doc)."""
    generator = torch.Generator()
    generator.manual_seed(int(np.random.default_rng([order.seed, 2, start]).integers(2**62)))
    return DataLoader(samples, batch_sampler=RunBatches(order, start, stop),
                      collate_fn=collate_voxel_samples, num_workers=num_workers,
                      pin_memory=pin_memory, generator=generator,
                      worker_init_fn=worker_dies_with(os.getpid(), _worker_init))


def run_training(job: TrainingJob, run_dir: Path, ctx: DistContext, resume: bool = True) -> TrainResult:
    """Train to the configured number of iterations, resuming from ``run_dir`` when it holds a run."""
    run_dir = Path(run_dir)
    train = job.train
    if ctx.is_main:  # the run folder's lock is held (engine.api.train): a killed run's temporaries go
        for folder in (run_dir, run_dir / CHECKPOINT_DIR):
            remove_temporaries(folder)
    order = DataOrder(len(job.samples), rank_batch_size(train, ctx), train.seed, ctx.world_size, ctx.rank)
    total = total_iterations(train, order)
    checkpoints = CheckpointDirectory(run_dir / CHECKPOINT_DIR, train.keep_checkpoints)
    latest = checkpoints.latest() if resume else None
    ckpt = load_checkpoint(latest) if latest is not None else None
    if ckpt is not None:
        diff = first_difference(ckpt["config"], job.config)
        if diff is not None:
            raise InputError(f"this run folder holds a run with a different config (first difference at "
                             f"'{diff}'); use another --out, or the original config", latest)
        if ckpt["data_order"] != order.state_dict():
            raise InputError(f"the run was started with data order {ckpt['data_order']} but now it is "
                             f"{order.state_dict()} (dataset size or world size changed)", latest)
    else:
        require_first_stage(job.config)
        if train.init_from:
            load_initial_weights(job.model, job.config, train.init_from)

    use_amp = train.amp and ctx.device.type == "cuda"
    if ctx.shares_batch:  # BatchNorm over the whole shared batch (torch's SyncBatchNorm has no CPU path)
        job.model = convert_to_shared_batchnorm(job.model)
    model = wrap_model(job.model, ctx, train.find_unused_parameters,
                       train.sync_batchnorm and not ctx.shares_batch)
    opt_cfg = train.optimizer
    settings = OneCycleSettings(total_steps=total, lr_max=opt_cfg.lr, div_factor=opt_cfg.div_factor,
                                final_div_factor=opt_cfg.final_div_factor, pct_start=opt_cfg.pct_start,
                                moms=opt_cfg.moms)
    # only what trains (a two-stage model's frozen first stage has requires_grad off)
    trainable = [p for p in model.parameters() if p.requires_grad]
    optimizer, schedule = build_adam_onecycle(trainable, settings, opt_cfg.weight_decay, opt_cfg.beta2,
                                              fused=opt_cfg.fused)
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp)

    start = 0
    if ckpt is not None:
        unwrap_model(model).load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        schedule.load_state_dict(ckpt["schedule"])
        if use_amp and ckpt.get("scaler"):
            scaler.load_state_dict(ckpt["scaler"])
        rng_states = ckpt["rng"]
        # one state per rank; a resume with another world size is refused above
        restore_rng_state(rng_states[ctx.rank] if isinstance(rng_states, list) else rng_states)
        start = int(ckpt["iteration"])
    else:
        seed_everything(train.seed + 1 + ctx.rank)  # the training stream (dropout, sampling) per rank
    if start >= total:
        return TrainResult(start, latest, latest)

    logger = RunLogger(run_dir, ctx.is_main, start, total, train.tensorboard)
    params = trainable
    final_path: Optional[Path] = None
    iteration = start
    # each rank's loss is its share of the batch's; DDP averages, so scale by the world size
    loss_scale = float(ctx.world_size) if ctx.shares_batch else None
    try:
        with shared_batch(sum_reducer(ctx) if ctx.shares_batch else None), disk_full_as_input_error(run_dir):
            loader = _run_loader(job.samples, order, iteration, total, train.num_workers,
                                 pin_memory=ctx.device.type == "cuda")
            for collated in loader:
                epoch = order.position(iteration)[0]
                lr, beta1 = schedule.apply(iteration)
                batch = collated.batch.to(ctx.device)
                model.train()
                with torch.autocast(device_type=ctx.device.type, dtype=torch.float16, enabled=use_amp):
                    losses = model(batch)
                loss = losses["loss"]
                if not use_amp and not torch.isfinite(loss.detach()):
                    raise TrainingDiverged(f"the loss is {float(loss)} at iteration {iteration} "
                                           f"(lr {lr:.3g}); lower train.optimizer.lr")
                optimizer.zero_grad(set_to_none=True)
                scaler.scale(loss if loss_scale is None else loss * loss_scale).backward()
                scaler.unscale_(optimizer)
                grad_norm = clip_gradients(params, train.grad_clip_norm)
                scaler.step(optimizer)
                scaler.update()
                iteration += 1
                logger.advance()
                next_epoch = order.position(iteration)[0]
                if iteration % train.log_every == 0 or iteration == total:
                    logger.log(iteration, epoch, lr, beta1, grad_norm,
                               {k: float(batch_total(v.detach())) for k, v in losses.items()})
                if iteration % train.checkpoint_every == 0 or iteration == total:
                    rng_states = all_gather_objects(ctx, capture_rng_state())  # collective: every rank
                    if ctx.is_main:
                        logger.flush()
                        final_path = checkpoints.save({
                            "model": unwrap_model(model).state_dict(),
                            "optimizer": optimizer.state_dict(),
                            "schedule": schedule.state_dict(),
                            "scaler": scaler.state_dict() if use_amp else None,
                            "iteration": iteration,
                            "epoch": next_epoch,
                            "total_iterations": total,
                            "data_order": order.state_dict(),
                            "rng": rng_states,
                            "config": job.config,
                            "training_data": training_data_provenance(
                                getattr(job.samples.dataset, "domain", None),
                                getattr(job.samples.dataset, "root", ""),
                                (job.config.get("data") or {}).get("domain")),
                        }, iteration)
                if iteration >= total:
                    break
    finally:
        logger.close()
    barrier(ctx)
    return TrainResult(iteration, final_path or checkpoints.latest(), latest)
