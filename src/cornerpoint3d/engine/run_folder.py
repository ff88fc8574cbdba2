"""What a training run's folder holds before :func:`cornerpoint3d.engine.api.train` starts.

Read once per ``train`` call (:meth:`RunFolder.read`): the latest checkpoint of
``OUT/checkpoints/`` and, from it, the stored config and data order that decide how the
run resumes (the config it keeps, the number of processes sharing its batch).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional

from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
from cornerpoint3d.engine.config import stored_experiment
from cornerpoint3d.engine.trainer import CHECKPOINT_DIR
from cornerpoint3d.errors import InputError


@dataclass(frozen=True)
class RunFolder:
    """A run folder as found: its latest checkpoint and what that checkpoint stored.

    Attributes:
        out: the run folder.
        latest: its latest checkpoint (``CheckpointDirectory.latest``), ``None`` for a new run.
        config: the latest checkpoint's ``config`` (a plain dict), ``None`` for a new run.
        data_order: the latest checkpoint's ``data_order`` (``{}`` when absent).
    """

    out: Path
    latest: Optional[Path] = None
    config: Optional[Dict[str, Any]] = None
    data_order: Dict[str, Any] = field(default_factory=dict)

    @staticmethod
    def latest_in(out: Path) -> Optional[Path]:
        """The latest checkpoint of the run in ``out`` (``None``: no checkpoint yet)."""
        return CheckpointDirectory(Path(out) / CHECKPOINT_DIR).latest()

    @classmethod
    def at(cls, out: Path, latest: Optional[Path]) -> "RunFolder":
        """The folder ``out`` whose latest checkpoint is ``latest`` (loaded once, when there is one)."""
        if latest is None:
            return cls(Path(out))
        ckpt = load_checkpoint(latest)
        return cls(Path(out), latest, ckpt["config"], ckpt.get("data_order", {}))

    @classmethod
    def read(cls, out: Path) -> "RunFolder":
        return cls.at(out, cls.latest_in(out))

    @property
    def is_new(self) -> bool:
        """No checkpoint yet: the run starts from its initial weights."""
        return self.latest is None

    def config_for(self, plain: dict) -> dict:
        """The config as the run stored it, when that is the same experiment as ``plain``.

        A run whose checkpoint was written before a config field was added (or renamed: the
        dict is migrated, ``engine.config_migration``) stores a dict in the older schema; read
        back through today's (defaults filled in) it may equal ``plain``, and then the stored
        dict is used so that the resume check passes.
        Any real difference is left for the trainer to refuse.
        """
        if self.config is None:
            return plain
        try:
            normalized = to_dict(stored_experiment(self.config))
        except InputError:
            return plain
        return self.config if normalized == plain else plain

    def process_count(self, batch_size: int) -> Optional[int]:
        """How many processes the run shares its batch of ``batch_size`` between (``None``: no run yet)."""
        if self.latest is None:
            return None
        order = self.data_order
        world, per_rank = int(order.get("world_size", 1)), int(order.get("batch_size", batch_size))
        return world if world > 1 and world * per_rank == batch_size else 1
