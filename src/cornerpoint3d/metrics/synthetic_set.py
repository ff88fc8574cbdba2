"""A synthetic KITTI evaluation set on disk (ground truth, results, calib, split).

The frames come from :mod:`cornerpoint3d.metrics.synthetic`; this module writes
them in the layout the evaluator and the KITTI devkit read, under ``DIR``::

    DIR/label_2/NNNNNN.txt        ground truth (15 columns)
    DIR/results/data/NNNNNN.txt   detections (16 columns)
    DIR/calib/NNNNNN.txt          the calib used (the same real calib per frame)
    DIR/split.txt                 the frame ids, one per line

Frame ids are a sorted random subset of ``0 .. 2N-1`` (like KITTI val), or
``0 .. N-1`` with ``contiguous=True``; some result files are empty or missing.
``benchmarks/kitti_synth.py`` is the command line. Nothing here imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects, write_kitti_file
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.io_utils import atomic_write_text, read_text_file
from cornerpoint3d.metrics.synthetic import SynthConfig, kitti_calib, synth_detections, synth_ground_truth
# the text of the embedded real KITTI calib (training frame 000001)
from cornerpoint3d.geometry.kitti_reference_calib import KITTI_CALIB_TEXT


@dataclass
class SynthSummary:
    """What :func:`generate_kitti_set` wrote."""

    out: Path
    frame_ids: List[str]
    n_gt: int = 0
    n_dontcare: int = 0
    n_det: int = 0
    n_true_det: int = 0
    n_small_det: int = 0
    n_exact_height: int = 0
    empty_result_frames: List[str] = field(default_factory=list)
    missing_result_frames: List[str] = field(default_factory=list)
    gt_per_class: Dict[str, int] = field(default_factory=dict)

    def describe(self) -> str:
        classes = ", ".join(f"{k} {v}" for k, v in sorted(self.gt_per_class.items()))
        return (f"{len(self.frame_ids)} frames -> {self.out}: {self.n_gt} GT objects ({classes}), "
                f"{self.n_dontcare} DontCare, {self.n_det} detections ({self.n_true_det} from GT, "
                f"{self.n_small_det} shrunk 2D boxes), {self.n_exact_height} GT heights at exactly 25/40 px, "
                f"{len(self.empty_result_frames)} empty and {len(self.missing_result_frames)} missing result files")


def _load_calib(path: Optional[Path]) -> Tuple[KittiCalib, str]:
    """The calib and the text to write with every frame (the embedded one for ``None``)."""
    if path is None:
        return kitti_calib(), KITTI_CALIB_TEXT
    return KittiCalib.from_file(path), read_text_file(Path(path), "calib file")


def generate_kitti_set(out: Path, cfg: SynthConfig) -> SynthSummary:
    """Write a synthetic KITTI evaluation set under ``out`` (see the module docstring).

    Raises:
        ValueError: ``cfg.frames`` is not positive.
        InputError: ``cfg.calib_path`` is missing or not a valid calib file.
    """
    if cfg.frames <= 0:
        raise ValueError("frames must be positive")
    out = Path(out)
    rng = np.random.default_rng(cfg.seed)
    calib, calib_text = _load_calib(cfg.calib_path)
    ids = np.arange(cfg.frames) if cfg.contiguous else np.sort(rng.choice(2 * cfg.frames, size=cfg.frames,
                                                                            replace=False))
    frame_ids = [f"{i:06d}" for i in ids]
    summary = SynthSummary(out=out, frame_ids=frame_ids)
    for fid in frame_ids:
        frame = synth_ground_truth(rng, cfg, calib)
        found = synth_detections(frame, rng, cfg, calib)
        write_kitti_file(out / "label_2" / f"{fid}.txt", frame.gt)
        atomic_write_text(out / "calib" / f"{fid}.txt", calib_text)
        r = rng.random()
        if r < cfg.missing_result_frame:
            summary.missing_result_frames.append(fid)
        elif r < cfg.missing_result_frame + cfg.empty_result_frame:
            write_kitti_file(out / "results" / "data" / f"{fid}.txt", KittiObjects.empty(with_score=True))
            summary.empty_result_frames.append(fid)
        else:
            write_kitti_file(out / "results" / "data" / f"{fid}.txt", found.det)
            summary.n_det += len(found.det)
            summary.n_true_det += found.n_true
            summary.n_small_det += found.n_small
        dc = frame.gt.name == "DontCare"
        summary.n_dontcare += int(dc.sum())
        summary.n_gt += int((~dc).sum())
        summary.n_exact_height += frame.n_exact
        for name in frame.gt.name[~dc]:
            summary.gt_per_class[name] = summary.gt_per_class.get(name, 0) + 1
    (out / "results" / "data").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "split.txt", "\n".join(frame_ids) + "\n")
    return summary
