"""What :func:`cornerpoint3d.engine.api.train` and :func:`~cornerpoint3d.engine.api.test` are asked to do.

A request is plain data (picklable: the training processes a CPU run starts each receive
it) and imports neither torch nor the models, so code that only builds requests (the
command lines, a study's plan) stays light; ``engine.api`` re-exports both types.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple

from cornerpoint3d.config_compose import Override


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
        domain: the source's kind (``kitti``, ``nuscenes``, ``waymo``) where it has no
            ``domain.json`` (overrides ``data.domain``).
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
    domain: Optional[str] = None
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
        point_features: float32 values per point of the target's ``.bin`` files (default: its
            ``domain.json``'s, else ``domain``'s: kitti 4, nuscenes 5, waymo 6).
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
    point_features: Optional[int] = None
