"""The default simulated data set the detector recipes train on (``cornerpoint3d sim default``).

Every preset domain (kitti, nuscenes, waymo) with 1,000 training + 200 validation
frames and seed 0, each in its own folder ``OUT/<domain>`` in the KITTI layout of
:mod:`cornerpoint3d.sim.generate`. The CPU recipes read ``data/sim/waymo``
(``configs/cpu/_base/sim-waymo.yaml``) and the study specs in ``configs/studies/``
name the same folders with the same frames and seed, so either makes the other's
data. Generation is resumable, like ``sim generate``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence, Union

from cornerpoint3d.sim.config import PRESET_NAMES
from cornerpoint3d.sim.generate import GenerateSummary, generate

#: frames per domain: 1,000 training + 200 validation
DEFAULT_FRAMES = 1200
#: share of the frames in ``ImageSets/val.txt``
DEFAULT_VAL_FRACTION = 200 / 1200
DEFAULT_SEED = 0


@dataclass
class DomainSetSummary:
    """One domain of the default set: what ``generate`` did, its wall-clock seconds and its size on disk."""

    domain: str
    generated: GenerateSummary
    seconds: float
    bytes: int


def folder_bytes(root: Path) -> int:
    """Bytes of the files under ``root``."""
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def generate_default_set(out: Union[str, Path], domains: Sequence[str] = PRESET_NAMES,
                         frames: int = DEFAULT_FRAMES, seed: int = DEFAULT_SEED,
                         val_fraction: float = DEFAULT_VAL_FRACTION, workers: int = 1,
                         progress: bool = False) -> Iterator[DomainSetSummary]:
    """Generate (or resume) each domain in ``out/<domain>``, yielding its summary when it is complete."""
    for domain in domains:
        target = Path(out) / domain
        t0 = time.perf_counter()
        summary = generate(domain, target, frames, seed, val_fraction, workers, progress=progress)
        yield DomainSetSummary(domain, summary, time.perf_counter() - t0, folder_bytes(target))
