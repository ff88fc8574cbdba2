"""Training checkpoints: atomic, self-describing, loadable with ``weights_only=True``.

A checkpoint is one ``torch.save`` file holding only tensors and plain Python
values (dicts, lists, numbers, strings), so ``torch.load(..., weights_only=True)``
can read it without executing any pickled code:

- ``model``: the model's ``state_dict`` (unwrapped from DDP);
- ``optimizer``, ``schedule``, ``scaler`` (AMP; ``None`` without AMP);
- ``iteration``: completed training iterations; ``epoch``: the epoch the next
  iteration belongs to;
- ``data_order``: what the deterministic data order depends on (seed, dataset
  length, batch size, world size), checked on resume;
- ``rng``: Python, NumPy, torch (and CUDA) generator states, converted to tensors;
- ``config``: the experiment config as a plain dict (``config_schema.to_dict``);
- ``training_data``: the training set's domain and simulator version
  (``engine/provenance.py``; absent in checkpoints written before it existed).

Files are ``RUN/checkpoints/iter_00001234.pt``, written atomically (temp file +
rename); ``RUN/checkpoints/latest`` names the newest one and is replaced
atomically after it, so a kill at any instant leaves a loadable pointer. Only
the last ``keep_last`` files are kept.
"""

from __future__ import annotations

import pickle
import random
import re
import warnings
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np
import torch

from cornerpoint3d.engine.release_storage import STORAGES, stored_weights

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import atomic_save_with, atomic_write_text

PathLike = Union[str, Path]

CHECKPOINT_FORMAT = "cornerpoint3d-checkpoint"
CHECKPOINT_VERSION = 1
LATEST_POINTER = "latest"
_FILE_PATTERN = re.compile(r"^iter_(\d{8,})\.pt$")


# ---------------------------------------------------------------- RNG states
def capture_rng_state() -> Dict[str, Any]:
    """All global generator states as tensors and plain numbers."""
    py_version, py_state, py_gauss = random.getstate()
    np_name, np_keys, np_pos, np_has_gauss, np_gauss = np.random.get_state()
    state: Dict[str, Any] = {
        "python": {"version": py_version, "state": torch.tensor(py_state, dtype=torch.int64),
                   "gauss_next": py_gauss},
        "numpy": {"name": np_name, "keys": torch.from_numpy(np.asarray(np_keys, dtype=np.int64)),
                  "pos": int(np_pos), "has_gauss": int(np_has_gauss), "cached_gaussian": float(np_gauss)},
        "torch": torch.get_rng_state(),
        "cuda": [],
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = list(torch.cuda.get_rng_state_all())
    return state


def restore_rng_state(state: Dict[str, Any]) -> None:
    """Inverse of :func:`capture_rng_state`."""
    py = state["python"]
    random.setstate((int(py["version"]), tuple(int(v) for v in py["state"].tolist()), py["gauss_next"]))
    nps = state["numpy"]
    np.random.set_state((nps["name"], nps["keys"].numpy().astype(np.uint32), int(nps["pos"]),
                         int(nps["has_gauss"]), float(nps["cached_gaussian"])))
    torch.set_rng_state(state["torch"])
    if state.get("cuda") and torch.cuda.is_available():
        cuda_states = state["cuda"]
        if len(cuda_states) == torch.cuda.device_count():
            torch.cuda.set_rng_state_all(cuda_states)
        else:  # a different machine: seed what we can from the first state
            for i in range(torch.cuda.device_count()):
                torch.cuda.set_rng_state(cuda_states[i % len(cuda_states)], i)


# ---------------------------------------------------------------- files
def load_checkpoint(path: PathLike, mmap: bool = False) -> Dict[str, Any]:
    """Read a checkpoint with ``weights_only=True``; a bad file is an :class:`InputError`.

    ``mmap``: map the tensors' storage from the file instead of reading it (a zip archive as
    ``torch.save`` writes it), for a caller that reads the config and metadata only."""
    path = Path(path)
    if not path.is_file():
        raise InputError("checkpoint not found", path)
    obj = _torch_load_plain(path, mmap)
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        raise InputError("not a cornerpoint3d checkpoint (no 'format' marker)", path)
    if obj.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"checkpoint version {obj.get('version')!r} is not supported "
                         f"(expected {CHECKPOINT_VERSION})", path)
    for key in ("model", "config", "iteration"):
        if key not in obj:
            raise InputError(f"checkpoint has no '{key}' entry", path)
    return obj


#: First bytes of the two files ``torch.save`` writes: a zip archive, or (legacy) a pickle.
_TORCH_MAGIC = (b"PK\x03\x04", b"\x80")
#: The name torch's weights-only unpickler gives a refused global (a callable the file would run).
_REFUSED_GLOBAL = re.compile(r"GLOBAL ([\w.]+)")


def _torch_load_plain(path: Path, mmap: bool = False) -> Any:
    """``torch.load(weights_only=True)`` with every failure said in one line (never "retry unsafely");
    ``mmap`` as :func:`load_checkpoint` says (a legacy pickle is read whole)."""
    with open(path, "rb") as f:
        head = f.read(4)
    if not head:
        raise InputError("not a checkpoint: the file is empty", path)
    if not head.startswith(_TORCH_MAGIC):
        raise InputError("not a checkpoint: neither a zip archive nor a pickle as torch.save writes them", path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch's pickle-protocol notes
            return torch.load(path, map_location="cpu", weights_only=True, mmap=mmap and head == _TORCH_MAGIC[0])
    except pickle.UnpicklingError as e:
        refused = _REFUSED_GLOBAL.search(str(e))
        if refused:
            raise InputError(f"refused: loading this file would run code ({refused.group(1)}); a checkpoint "
                             "holds only tensors and plain values", path) from None
        raise InputError("not a cornerpoint3d checkpoint: a damaged file, or a pickle of objects other than "
                         "tensors and plain values", path) from None
    except Exception as e:  # torch raises KeyError, RuntimeError, EOFError ... on damaged archives
        raise InputError(f"not a readable checkpoint: a damaged or truncated file ({type(e).__name__})",
                         path) from None


class CheckpointDirectory:
    """The ``checkpoints/`` folder of a run: atomic saves, a ``latest`` pointer, keep-last-K."""

    def __init__(self, directory: PathLike, keep_last: int = 3):
        if keep_last < 1:
            raise ValueError(f"keep_last must be >= 1, got {keep_last}")
        self.directory = Path(directory)
        self.keep_last = keep_last

    def path_for(self, iteration: int) -> Path:
        return self.directory / f"iter_{iteration:08d}.pt"

    def existing(self) -> List[Path]:
        """Checkpoint files present, oldest first."""
        if not self.directory.is_dir():
            return []
        found = [(int(m.group(1)), p) for p in self.directory.iterdir()
                 if (m := _FILE_PATTERN.match(p.name)) and p.is_file()]
        return [p for _, p in sorted(found)]

    def save(self, state: Dict[str, Any], iteration: int) -> Path:
        """Write ``state`` (the body; format markers are added) and move ``latest`` to it."""
        body = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **state}
        path = self.path_for(iteration)
        atomic_save_with(path, lambda f: torch.save(body, f))
        atomic_write_text(self.directory / LATEST_POINTER, path.name + "\n")
        for old in self.existing()[:-self.keep_last]:
            if old != path:
                old.unlink(missing_ok=True)
        return path

    def latest(self) -> Optional[Path]:
        """The checkpoint ``latest`` names, else the newest file present, else ``None``."""
        pointer = self.directory / LATEST_POINTER
        if pointer.is_file():
            name = pointer.read_text(encoding="utf-8").strip()
            candidate = self.directory / name
            if _FILE_PATTERN.match(name) and candidate.is_file():
                return candidate
        files = self.existing()
        return files[-1] if files else None


def export_model_checkpoint(src: PathLike, dst: PathLike, note: Optional[Dict[str, Any]] = None,
                            storage: str = "float32") -> Path:
    """Write a release checkpoint: the model weights, the config and provenance only.

    Drops the optimiser, schedule, AMP scaler, RNG and data-order state, which only
    a resumed training run needs, so a shipped model stays small. The result is
    still a checkpoint that :func:`load_checkpoint` (and so ``test``/``predict``/
    ``viz``) reads. ``note`` (plain data) is stored under ``release``.

    ``storage="float16"`` halves the file: every floating-point tensor is stored in half
    precision; ``float16-large`` only the largest tensors (:func:`stored_weights`). Check that
    the APs stay put before shipping one (``cornerpoint3d eval compare`` of both checkpoints'
    predictions; ``study publish`` does it for a study's runs).
    """
    if storage not in STORAGES:
        raise ValueError(f"storage {storage!r}: expected one of {', '.join(STORAGES)}")
    ckpt = load_checkpoint(src)
    release = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "model": stored_weights(ckpt["model"], storage),
        "config": ckpt["config"],
        "iteration": ckpt["iteration"],
        "epoch": ckpt.get("epoch", 0),
        "training_data": ckpt.get("training_data"),
        "release": dict(note or {}, source=str(Path(src).name), storage=storage),
    }
    dst = Path(dst)
    atomic_save_with(dst, lambda f: torch.save(release, f))
    return dst
