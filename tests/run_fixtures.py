"""Small simulated sets, a tiny config and a trained checkpoint, shared by the tests of
hostile conditions (locks, kills, full disks)."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Dict

from cornerpoint3d.sim.generate import generate

from test_engine_cli import _tiny_config


def tiny_sets(root: Path) -> Dict[str, Path]:
    """A 6-frame Waymo-like source and a 12-frame KITTI-like target (all val)."""
    sets = {"waymo": root / "sim-waymo", "kitti": root / "sim-kitti"}
    generate("waymo", sets["waymo"], frames=6, seed=4, val_fraction=0.5, progress=False)
    generate("kitti", sets["kitti"], frames=12, seed=3, val_fraction=1.0, progress=False)
    return sets


def tiny_config(folder: Path, data: Path, iterations: int = 2, workers: int = 0, checkpoint_every: int = 1) -> Path:
    """The engine tests' tiny config, with ``iterations``, data-loader ``workers`` (train and
    test) and ``checkpoint_every`` changed."""
    folder.mkdir(parents=True, exist_ok=True)
    path = _tiny_config(folder, data)
    text = path.read_text()
    text = re.sub(r"iterations: \d+", f"iterations: {iterations}", text)
    text = re.sub(r"checkpoint_every: \d+", f"checkpoint_every: {checkpoint_every}", text)
    text = text.replace("num_workers: 0", f"num_workers: {workers}").replace("tensorboard: true", "tensorboard: false")
    path.write_text(text)
    return path


def process_group(pgid: int) -> list:
    """``(pid, command line)`` of the live (not zombie) processes in process group ``pgid``."""
    found = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", encoding="ascii", errors="replace") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                with open(f"/proc/{name}/cmdline", "rb") as f:
                    found.append((int(name), f.read().replace(b"\0", b" ").decode(errors="replace")[:120]))
        except (OSError, IndexError, ValueError):
            continue
    return found
