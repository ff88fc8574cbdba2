"""Multi-GPU / multi-node training through ``torchrun`` (PyTorch DDP, nothing home-made).

``torchrun --nproc_per_node G [--nnodes N --node_rank i --rdzv_endpoint HOST:PORT]
-m cornerpoint3d train CONFIG --out RUN`` sets ``RANK``, ``WORLD_SIZE``,
``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT``; :func:`init_distributed`
reads them and joins the process group (NCCL on CUDA, Gloo on CPU). Without
them (or with ``WORLD_SIZE=1``) it is a single process. Only rank 0 writes
checkpoints and logs; on several nodes the run folder must be on a shared file
system so every rank can resume from the same checkpoint.

With ``CORNERPOINT3D_SHARED_BATCH=1`` (set by the CPU launcher of
:mod:`cornerpoint3d.engine.local_launch`) the ranks split the recipe's batch
between them instead of each taking a full one (:attr:`DistContext.shares_batch`).
"""

from __future__ import annotations

import os
from pathlib import Path
from dataclasses import dataclass
from typing import Any, Callable, List, Literal

import torch
import torch.distributed as dist
from torch import nn

from cornerpoint3d.engine.shm_sum import SHM_FILE_ENV, SharedMemorySum
from cornerpoint3d.errors import InputError

DeviceChoice = Literal["auto", "cpu", "cuda"]

#: Environment variable telling the ranks to split one recipe batch between them.
SHARED_BATCH_ENV = "CORNERPOINT3D_SHARED_BATCH"


@dataclass(frozen=True)
class DistContext:
    """Where this process sits in the job.

    Attributes:
        shares_batch: the ranks split ``train.batch_size_per_gpu`` between them (one CPU's
            cores); otherwise every rank takes a full batch (GPUs, torchrun).
    """

    rank: int
    world_size: int
    local_rank: int
    device: torch.device
    shares_batch: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    try:
        return int(value)
    except ValueError:
        raise InputError(f"environment variable {name} must be an integer, got {value!r}") from None


def resolve_device(choice: str, local_rank: int = 0) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; ``cuda`` without a GPU is an error."""
    if choice not in ("auto", "cpu", "cuda"):
        raise InputError(f"unknown device {choice!r} (use cpu, cuda or auto)")
    if choice == "cpu" or (choice == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise InputError("--device cuda was asked for but torch sees no CUDA device")
    return torch.device("cuda", local_rank % max(1, torch.cuda.device_count()))


def init_distributed(device: str = "auto") -> DistContext:
    """Join the process group described by the torchrun environment (or run alone)."""
    world_size = _env_int("WORLD_SIZE", 1)
    rank = _env_int("RANK", 0)
    local_rank = _env_int("LOCAL_RANK", rank)
    dev = resolve_device(device, local_rank)
    if world_size <= 1:
        return DistContext(0, 1, 0, dev)
    for name in ("MASTER_ADDR", "MASTER_PORT"):
        if not os.environ.get(name):
            raise InputError(f"WORLD_SIZE={world_size} but {name} is not set (start the job with torchrun)")
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if dev.type == "cuda" else "gloo", init_method="env://",
                                rank=rank, world_size=world_size)
    return DistContext(rank, world_size, local_rank, dev, shares_batch=os.environ.get(SHARED_BATCH_ENV) == "1")


def wrap_model(model: nn.Module, ctx: DistContext, find_unused_parameters: bool = False,
               sync_batchnorm: bool = False) -> nn.Module:
    """The model on its device, wrapped in DDP when the job has several ranks."""
    model = model.to(ctx.device)
    if not ctx.distributed:
        return model
    if sync_batchnorm:
        model = nn.SyncBatchNorm.convert_sync_batchnorm(model)
    device_ids = [ctx.device.index] if ctx.device.type == "cuda" else None
    # No buffer broadcast before each forward (DDP's default): the models' buffers are BatchNorm
    # statistics and constants. In training a BatchNorm normalises with its batch's statistics, so
    # no rank's forward reads another's running statistics; a frozen first stage's are its
    # checkpoint's on every rank; only rank 0's are saved, and a resumed run loads them on every
    # rank. The broadcast only cost time (4 % of a 2-process CPU EdgeHead iteration, in a py-spy
    # profile), and rank 0 computes the same floats without it.
    return nn.parallel.DistributedDataParallel(model, device_ids=device_ids, broadcast_buffers=False,
                                               find_unused_parameters=find_unused_parameters)


def sum_reducer(ctx: DistContext) -> Callable[[torch.Tensor], torch.Tensor]:
    """A function summing a CPU tensor over all ranks (a new tensor): through shared memory when
    the CPU launcher provides it (:mod:`cornerpoint3d.engine.shm_sum`), else with Gloo on a process
    group of its own, so that it never interleaves with DDP's gradient all-reduce."""
    shared_file = os.environ.get(SHM_FILE_ENV)
    if shared_file:
        reducer = SharedMemorySum(Path(shared_file), ctx.world_size, ctx.rank)
        dist.barrier()  # every rank has mapped the file: its name is no longer needed
        if ctx.is_main:  # nothing is left in /dev/shm even if the job is SIGKILLed later
            Path(shared_file).unlink(missing_ok=True)
        return reducer
    group = dist.new_group(backend="gloo")

    def reduce(value: torch.Tensor) -> torch.Tensor:
        out = value.detach().clone()
        dist.all_reduce(out, op=dist.ReduceOp.SUM, group=group)
        return out

    return reduce


def unwrap_model(model: nn.Module) -> nn.Module:
    """The plain model inside a DDP wrapper (or the model itself)."""
    return model.module if isinstance(model, nn.parallel.DistributedDataParallel) else model


def all_gather_objects(ctx: DistContext, obj: Any) -> List[Any]:
    """``obj`` of every rank, in rank order (just ``[obj]`` without DDP)."""
    if not ctx.distributed:
        return [obj]
    out: List[Any] = [None] * ctx.world_size
    dist.all_gather_object(out, obj)
    return out


def barrier(ctx: DistContext) -> None:
    if ctx.distributed and dist.is_initialized():
        dist.barrier()


def shutdown(ctx: DistContext) -> None:
    if ctx.distributed and dist.is_initialized():
        dist.destroy_process_group()
