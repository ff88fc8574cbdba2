"""What a training run reports: a progress bar, ``train_log.csv`` and TensorBoard scalars.

Only rank 0 logs. On resume the CSV keeps the rows up to the resumed iteration
(rows written after the last checkpoint by a killed run are dropped, so the file
never holds the same iteration twice), and TensorBoard is opened with
``purge_step`` for the same reason.
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path
from typing import Dict, List, Optional

from tqdm import tqdm

from cornerpoint3d.io_utils import atomic_write_text

CSV_NAME = "train_log.csv"
TENSORBOARD_DIR = "tensorboard"
_BASE_COLUMNS = ["iteration", "epoch", "lr", "beta1", "grad_norm", "seconds_per_iteration"]


def _keep_rows_up_to(path: Path, iteration: int) -> Optional[List[str]]:
    """Rewrite ``path`` keeping the rows with ``iteration <= iteration``; returns its header."""
    if not path.is_file():
        return None
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    if not rows:
        return None
    header, kept = rows[0], []
    for row in rows[1:]:
        if len(row) != len(header):
            break  # a torn last line of a killed run
        try:
            if int(row[0]) <= iteration:
                kept.append(row)
        except ValueError:
            break
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header] + kept)
    atomic_write_text(path, buf.getvalue())
    return header


def training_seconds(run_dir: Path) -> Optional[float]:
    """Wall time of the training iterations a run logged (``train_log.csv``: each row's seconds per
    iteration times the iterations since the row before), ``None`` without a log."""
    path = Path(run_dir) / CSV_NAME
    if not path.is_file():
        return None
    rows = list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))
    total, last = 0.0, 0
    for row in rows:
        try:
            it, per_it = int(row["iteration"]), float(row["seconds_per_iteration"])
        except (KeyError, TypeError, ValueError):
            break  # a torn last line
        total += per_it * (it - last)
        last = it
    return round(total, 1) if rows else None


class RunLogger:
    """Logs scalars of iterations; a no-op on ranks other than 0."""

    def __init__(self, run_dir: Path, enabled: bool, start_iteration: int, total_iterations: int,
                 tensorboard: bool = True):
        self.enabled = enabled
        self.csv_path = Path(run_dir) / CSV_NAME
        self.header: Optional[List[str]] = None
        self.writer = None
        self.bar = None
        self._last_time = time.perf_counter()
        self._last_iteration = start_iteration
        if not enabled:
            return
        self.header = _keep_rows_up_to(self.csv_path, start_iteration)
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(Path(run_dir) / TENSORBOARD_DIR),
                                        purge_step=start_iteration if start_iteration > 0 else None)
        self.bar = tqdm(total=total_iterations, initial=start_iteration, desc="train", unit="it",
                        dynamic_ncols=True, mininterval=1.0)

    def advance(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def log(self, iteration: int, epoch: int, lr: float, beta1: float, grad_norm: float,
            losses: Dict[str, float]) -> None:
        """Record the state after ``iteration`` completed iterations."""
        if not self.enabled:
            return
        now = time.perf_counter()
        per_it = (now - self._last_time) / max(1, iteration - self._last_iteration)
        self._last_time, self._last_iteration = now, iteration
        values = {"iteration": iteration, "epoch": epoch, "lr": lr, "beta1": beta1,
                  "grad_norm": grad_norm, "seconds_per_iteration": per_it,
                  **{f"loss/{k}": v for k, v in sorted(losses.items())}}
        if self.header is None:
            self.header = list(values)
            self.csv_path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.csv_path, "w", encoding="utf-8", newline="") as f:
                csv.writer(f, lineterminator="\n").writerow(self.header)
        with open(self.csv_path, "a", encoding="utf-8", newline="") as f:
            csv.writer(f, lineterminator="\n").writerow([_fmt(values.get(k, "")) for k in self.header])
        if self.writer is not None:
            for key, value in values.items():
                if key != "iteration":
                    self.writer.add_scalar(key if "/" in key else f"train/{key}", value, iteration)
        if self.bar is not None:
            self.bar.set_postfix(loss=f"{losses.get('loss', float('nan')):.4f}", lr=f"{lr:.2e}", refresh=False)

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.bar is not None:
            self.bar.close()


def _fmt(value: object) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)
