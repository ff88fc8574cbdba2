"""Write a simulated domain in the KITTI on-disk layout, resumably and in parallel.

Layout::

    OUT/training/velodyne/NNNNNN.bin   float32 (N, 4) x, y, z, intensity in [0, 1]
    OUT/training/calib/NNNNNN.txt      KITTI calib text (see sim/calib.py)
    OUT/training/label_2/NNNNNN.txt    KITTI labels (see sim/labels.py)
    OUT/ImageSets/train.txt, val.txt   frame ids; the first round(N * (1 - F)) frames train
    OUT/domain.json                    the domain description (written last)
    OUT/sim_generate.json              the generation arguments (written first, see below)

Frame ``i`` is simulated from ``SeedSequence([seed, i])``, so its bytes depend
only on the domain, the seed and ``i`` (not on ``--workers`` or on resuming).
Each file is written atomically and the label last, so a frame whose label
exists is complete; a rerun with the same arguments skips complete frames.
A rerun with other arguments into the same folder is refused.

``sim_generate.json`` never claims a frame that is not on disk: while a generation is under
way (or after it failed, e.g. on a full disk) its ``frames`` is the number of complete frames
and ``frames_requested`` the count asked for; when every frame is written, ``frames`` is that
count and ``frames_requested`` is gone. A generation of some splits only (``splits``: a domain
that is only tested on needs its val frames) writes the split lists and ``domain.json`` and
leaves the record under way; generating with every split writes the rest. The folder's lock
(:mod:`cornerpoint3d.folder_lock`) is held throughout, so two generations never write one folder.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple, Union

from cornerpoint3d.data.formats.kitti import write_kitti_file
from cornerpoint3d.errors import InputError
from cornerpoint3d.folder_lock import hold_folder
from cornerpoint3d.process_lifetime import die_with_parent
from cornerpoint3d.io_utils import (atomic_write_bytes, atomic_write_json, atomic_write_text, disk_full_as_input_error,
                                    remove_temporaries)
from cornerpoint3d.sim.calib import domain_calib, domain_calib_text
from cornerpoint3d.sim.config import PRESET_NAMES, DomainConfig, load_domain
from cornerpoint3d.sim.frame import frame_rng, simulate_frame
from cornerpoint3d.sim.labels import OCCLUSION_THRESHOLDS, frame_labels
from cornerpoint3d.sim.mesh_raycast import require_embree

FORMAT_VERSION = 1
RECORD_NAME = "sim_generate.json"
#: the splits of a generated domain
SPLITS = ("train", "val")


@dataclass
class GenerateSummary:
    out: Path
    frames: int
    generated: int
    skipped: int
    n_train: int
    n_val: int


def frame_id(index: int) -> str:
    return f"{index:06d}"


def frame_paths(out: Path, index: int) -> Tuple[Path, Path, Path]:
    """(velodyne, calib, label) paths of frame ``index``."""
    fid = frame_id(index)
    t = out / "training"
    return t / "velodyne" / f"{fid}.bin", t / "calib" / f"{fid}.txt", t / "label_2" / f"{fid}.txt"


#: Bumped whenever a change of the simulator changes what it writes for the same domain and
#: seed (geometry, sensor model, label rules, presets). Recorded in ``domain.json`` and, through
#: the training data, in every checkpoint; ``test`` warns when the two differ.
#: 1: the first release. 2: dataset taxonomies and size mixtures, side mirrors (issue 10).
#: ``vehicles.model: meshes`` (opt-in, recorded as ``vehicle_model`` in ``domain.json``) is the
#: groundwork of version 3, and so are ``scenery.model: detailed`` (recorded as ``scenery_model``)
#: and the ``reflectivity`` section; the defaults write version 2 unchanged.
SIMULATOR_VERSION = 2


def split_counts(frames: int, val_fraction: float) -> Tuple[int, int]:
    n_val = int(round(frames * val_fraction))
    return frames - n_val, n_val


def domain_json(cfg: DomainConfig, seed: int, frames: int, val_fraction: float) -> dict:
    """The ``domain.json`` object (the keys ``data.domain.DomainInfo`` reads, plus a few descriptive extras)."""
    s = cfg.sensor
    n_train, n_val = split_counts(frames, val_fraction)
    return {
        "name": cfg.name,
        "format_version": FORMAT_VERSION,
        "point_features": 4,
        "sensor": {
            "beams": s.beams,
            "elevation_deg": [round(float(v), 6) for v in s.elevations_deg()],
            "azimuth_steps": s.azimuth_steps,
            "mount_height": s.mount_height,
            "max_range": s.max_range,
            "min_range": s.min_range,
            "range_noise_std": s.range_noise_std,
            "dropout": s.dropout,
            "position_in_points_frame": list(s.position_in_points_frame),
        },
        "points_frame": cfg.points_frame,
        "ground_z": cfg.ground_z,
        "z_shift": cfg.z_shift,
        "labels_fov_only": cfg.labels.fov_only,
        "eval_protocol": cfg.eval_protocol,
        "classes": cfg.class_names,
        "size_stats": cfg.size_stats(),
        "splits": {"train": n_train, "val": n_val},
        "seed": seed,
        "camera": cfg.camera,
        "occlusion_thresholds": list(OCCLUSION_THRESHOLDS),
        "generator": "cornerpoint3d.sim",
        "simulator_version": SIMULATOR_VERSION,
        **({"vehicle_model": cfg.vehicles.model} if cfg.vehicles.model != "boxes" else {}),
        **({"scenery_model": cfg.scenery.model} if cfg.scenery.detailed else {}),
    }


def _record(cfg: DomainConfig, frames: int, seed: int, val_fraction: float) -> dict:
    return {"format_version": FORMAT_VERSION, "simulator_version": SIMULATOR_VERSION, "frames": frames,
            "seed": seed, "val_fraction": val_fraction, "domain": cfg.to_dict()}


def _record_under_way(record: dict, complete: int) -> dict:
    """The record of a generation that has ``complete`` of ``record["frames"]`` frames on disk."""
    return {**record, "frames": complete, "frames_requested": record["frames"]}


def _requested(old: dict) -> dict:
    """A record as its arguments (an unfinished one's ``frames`` is the count it was asked for)."""
    if not isinstance(old, dict):
        return {}
    args = {k: v for k, v in old.items() if k != "frames_requested"}
    if "frames_requested" in old:
        args["frames"] = old["frames_requested"]
    return args


def _count_complete(out: Path, frames: int) -> int:
    return sum(1 for i in range(frames) if _complete(out, i))


def _check_or_write_record(out: Path, record: dict) -> None:
    """Refuse a folder another generation (or anything else) wrote; else write the record as
    under way (``frames``: the complete frames)."""
    path = out / RECORD_NAME
    if path.exists():
        try:
            old = _requested(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError) as e:
            raise InputError(f"cannot read the generation record: {e}", path) from None
        new = json.loads(json.dumps(record))
        diff = [k for k in new if old.get(k) != new[k]]
        # frames are independent, so more frames extend the set (the splits are rewritten)
        extends = diff == ["frames"] and isinstance(old.get("frames"), int) and new["frames"] > old["frames"]
        if diff and not extends:
            raise InputError(f"{out} holds a generation with other arguments ({', '.join(diff)}); "
                             "rerun with the same arguments to resume (or more --frames to extend it), "
                             "or use another --out", path)
        atomic_write_json(path, _record_under_way(record, _count_complete(out, record["frames"])))
        return
    if out.exists() and any(out.iterdir()):
        raise InputError("output folder is not empty and was not written by `sim generate`", out)
    atomic_write_json(path, _record_under_way(record, 0))


# ---------------------------------------------------------------- per frame
_WORKER: dict = {}


def _init_worker(cfg: DomainConfig, out: str, seed: int) -> None:
    _WORKER.update(cfg=cfg, out=Path(out), seed=seed, calib=domain_calib(cfg.camera),
                   calib_text=domain_calib_text(cfg.camera))


def _init_pool_worker(parent: int, cfg: DomainConfig, out: str, seed: int) -> None:
    """A generation worker: ends with the generating process (no orphan after a kill), then
    :func:`_init_worker`."""
    die_with_parent(parent)
    _init_worker(cfg, out, seed)


def _write_frame(index: int) -> int:
    w = _WORKER
    return write_frame(w["cfg"], w["out"], w["seed"], index, w["calib"], w["calib_text"])


def write_frame(cfg: DomainConfig, out: Path, seed: int, index: int, calib=None, calib_text: Optional[str] = None) -> int:
    """Simulate and write frame ``index``; returns its number of points."""
    calib = calib if calib is not None else domain_calib(cfg.camera)
    calib_text = calib_text if calib_text is not None else domain_calib_text(cfg.camera)
    frame = simulate_frame(cfg, frame_rng(seed, index))
    labels = frame_labels(cfg, calib, frame)
    velo, calib_path, label = frame_paths(out, index)
    atomic_write_bytes(velo, frame.points.astype("<f4").tobytes())
    atomic_write_text(calib_path, calib_text)
    write_kitti_file(label, labels)  # last: its presence marks the frame complete
    return len(frame.points)


def _remove_stale_temporaries(out: Path) -> None:
    """Delete the temporary files a killed run left behind (``atomic_open`` names them
    ``.NAME.XXXXXXXX.tmp``), in every folder a generation writes."""
    for folder in (out, out / "ImageSets", *(out / "training" / sub for sub in ("velodyne", "calib", "label_2"))):
        remove_temporaries(folder)


def _complete(out: Path, index: int) -> bool:
    return all(p.exists() for p in frame_paths(out, index))


def split_indices(frames: int, val_fraction: float, split: str) -> range:
    """The frame indices of ``split`` (``train`` or ``val``) of a generation of ``frames`` frames."""
    n_train, _ = split_counts(frames, val_fraction)
    if split == "train":
        return range(n_train)
    if split == "val":
        return range(n_train, frames)
    raise InputError(f"a simulated domain has the splits train and val, not {split!r}")


def splits_complete(out: Union[str, Path], frames: int, val_fraction: float,
                    splits: Sequence[str] = SPLITS) -> bool:
    """Whether every frame of ``splits`` of a generation of ``frames`` frames is on disk in ``out``."""
    return all(_complete(Path(out), i) for split in splits for i in split_indices(frames, val_fraction, split))


def generate(domain: Union[str, Path, DomainConfig], out: Union[str, Path], frames: int, seed: int,
             val_fraction: float = 0.2, workers: int = 1, progress: bool = True,
             splits: Sequence[str] = SPLITS) -> GenerateSummary:
    """Generate (or resume) ``frames`` frames of ``domain`` into ``out``.

    ``splits``: write only the frames of these splits (e.g. ``("val",)`` for a domain that is only
    tested on). The split lists and ``domain.json`` are written all the same, and the record stays
    under way until every frame is there: generating again with all splits writes the rest, the
    frames the same bytes as in one go."""
    cfg = domain if isinstance(domain, DomainConfig) else load_domain(domain)
    if frames < 1:
        raise InputError(f"--frames must be >= 1, got {frames}")
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    if not 0.0 <= val_fraction <= 1.0:  # 1.0: a target-only set, every frame in val
        raise InputError(f"--val-fraction must lie in [0, 1], got {val_fraction}")
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    for split in splits:
        split_indices(frames, val_fraction, split)  # an unknown split fails here, before any file
    if cfg.vehicles.model == "meshes":
        require_embree(None if isinstance(domain, DomainConfig) or str(domain) in PRESET_NAMES else domain)
    out = Path(out)
    with hold_folder(out, "dataset folder"), disk_full_as_input_error(out):
        return _generate(cfg, out, frames, seed, val_fraction, workers, progress, splits)


def _generate(cfg: DomainConfig, out: Path, frames: int, seed: int, val_fraction: float, workers: int,
              progress: bool, splits: Sequence[str]) -> GenerateSummary:
    """:func:`generate`'s body, run while holding the folder's lock."""
    record = _record(cfg, frames, seed, val_fraction)
    wanted = sorted({i for split in splits for i in split_indices(frames, val_fraction, split)})
    _check_or_write_record(out, record)
    _remove_stale_temporaries(out)
    todo = [i for i in wanted if not _complete(out, i)]
    try:
        _write_frames(cfg, out, seed, len(wanted), todo, workers, progress)
    except BaseException:
        with contextlib.suppress(Exception):  # say how many frames are there (the disk may be full)
            atomic_write_json(out / RECORD_NAME, _record_under_way(record, _count_complete(out, frames)))
        raise
    n_train, n_val = split_counts(frames, val_fraction)
    ids = [frame_id(i) for i in range(frames)]
    atomic_write_text(out / "ImageSets" / "train.txt", "".join(f"{i}\n" for i in ids[:n_train]))
    atomic_write_text(out / "ImageSets" / "val.txt", "".join(f"{i}\n" for i in ids[n_train:]))
    atomic_write_json(out / "domain.json", domain_json(cfg, seed, frames, val_fraction))
    complete = _count_complete(out, frames)
    # last: every frame it names is on disk (some splits only: still under way)
    atomic_write_json(out / RECORD_NAME, record if complete == frames else _record_under_way(record, complete))
    return GenerateSummary(out, frames, len(todo), len(wanted) - len(todo), n_train, n_val)


def _write_frames(cfg: DomainConfig, out: Path, seed: int, total: int, todo: List[int], workers: int,
                  progress: bool) -> None:
    """Write the frames ``todo`` of the ``total`` wanted (here, or in ``workers`` processes)."""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=total - len(todo), unit="frame", desc=f"sim {cfg.name}")
    try:
        if workers == 1 or len(todo) <= 1:
            _init_worker(cfg, str(out), seed)
            for i in todo:
                _write_frame(i)
                if bar is not None:
                    bar.update(1)
        else:
            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_pool_worker,
                          initargs=(os.getpid(), cfg, str(out), seed)) as pool:
                for _ in pool.imap_unordered(_write_frame, todo, chunksize=4):
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()
