"""Reading an evaluation set from disk: a label directory, a result directory, an optional split."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import List, Optional, Tuple, Union

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects, parse_kitti_lines, read_kitti_file
from cornerpoint3d.data.splits import read_frame_list_with_lines
from cornerpoint3d.errors import InputError
from cornerpoint3d.metrics.frameset import FlatObjects, FrameSet
from cornerpoint3d.metrics.label_names import warn_unknown_names

PathLike = Union[str, Path]

#: The ``split`` that means every ground-truth file (as no split).
ALL_FRAMES = "all"


def read_split(path: PathLike) -> List[Tuple[str, int]]:
    """Frame ids of a split file with their 1-based line numbers (blank lines skipped)."""
    out = read_frame_list_with_lines(path)
    if not out:
        raise InputError("split file lists no frame", path)
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_objects(path: PathLike, require_score: bool) -> KittiObjects:
    """Read a label/result file like ``read_kitti_file``, with a vectorised fast path.

    Well-formed files are converted in one numpy call; anything unusual (a column
    count that differs between lines or is wrong, a non-number, NaN/inf, a
    non-positive size, an inverted 2D box, a numeric class name) falls back to the
    strict line-by-line parser, which raises the :class:`InputError` naming file
    and line. The result is identical either way.
    """
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError):
        return read_kitti_file(path, require_score)  # the strict reader words the error
    lines = text.splitlines()
    rows = [ln.split() for ln in lines]
    rows = [r for r in rows if r]
    if not rows:
        return KittiObjects.empty(with_score=require_score)
    n_cols = len(rows[0])
    if any(len(r) != n_cols for r in rows) or n_cols not in ((16,) if require_score else (15, 16)):
        return parse_kitti_lines(lines, path, require_score)
    names = [r[0] for r in rows]
    try:
        arr = np.array([r[1:] for r in rows], dtype=np.float64)
    except ValueError:
        return parse_kitti_lines(lines, path, require_score)
    real = np.array([nm != "DontCare" for nm in names])
    sizes_ok = np.all(arr[real, 7:10] > 0.0)
    boxes_ok = np.all(arr[real, 5] >= arr[real, 3]) and np.all(arr[real, 6] >= arr[real, 4])
    if not (np.isfinite(arr).all() and sizes_ok and boxes_ok) or any(_is_number(nm) for nm in names):
        return parse_kitti_lines(lines, path, require_score)
    with_score = n_cols == 16
    return KittiObjects(
        name=np.array(names, dtype=object),
        truncated=arr[:, 0].copy(), occluded=arr[:, 1].astype(np.int64), alpha=arr[:, 2].copy(),
        bbox=arr[:, 3:7].copy(), dimensions=arr[:, 7:10].copy(), location=arr[:, 10:13].copy(),
        rotation_y=arr[:, 13].copy(), score=arr[:, 14].copy() if with_score else None,
    )


def result_directory(pred_dir: PathLike) -> Path:
    """The directory holding the result files: ``pred_dir`` or, in the KITTI submission layout, ``pred_dir/data``."""
    pred = Path(pred_dir)
    if not pred.is_dir():
        raise InputError("result directory not found", pred)
    if not any(pred.glob("*.txt")) and (pred / "data").is_dir():
        return pred / "data"
    return pred


#: Without a split, a frame is a regular file named by a KITTI frame number: ``NNNNNN.txt``.
_FRAME_FILE = re.compile(r"^[0-9]+\.txt$")
#: Stray entry names listed in the warning line (the rest are counted).
_LISTED_STRAYS = 5


def frame_files(directory: Path) -> set:
    """Names of the frame files of ``directory``: regular files named ``NNNNNN.txt`` (one scan).

    An entry with such a name that is not a regular file (a folder, a broken
    link) is an :class:`InputError` naming it, never "a frame without
    detections"; any other entry (``notes.txt``, ``000001 (copy).txt``, a folder)
    is ignored and listed in one warning line on stderr. Hidden entries are skipped.
    """
    names, strays = set(), []
    with os.scandir(directory) as it:
        for entry in it:
            if _FRAME_FILE.match(entry.name):
                _check_regular(Path(directory) / entry.name, entry.is_file())
                names.add(entry.name)
            elif not entry.name.startswith("."):
                strays.append(entry.name)
    if strays:
        strays.sort()
        listed = ", ".join(strays[:_LISTED_STRAYS]) + (", ..." if len(strays) > _LISTED_STRAYS else "")
        print(f"warning: {directory}: ignored {len(strays)} entr{'y' if len(strays) == 1 else 'ies'} that "
              f"{'is' if len(strays) == 1 else 'are'} not a frame file NNNNNN.txt: {listed}", file=sys.stderr)
    return names


def _check_regular(path: Path, is_file: bool) -> None:
    if not is_file:
        raise InputError("named like a frame file but not a regular file (a folder or a broken link)", path)


def _frame_file(root: Path, frame_id: str, names: set) -> Optional[str]:
    """The path of frame ``frame_id``'s file in ``root`` (``None`` if there is none).

    ``names`` are the :func:`frame_files` of ``root``; split ids that are not
    numbers are looked up on disk, with the same regular-file rule.
    """
    name = f"{frame_id}.txt"
    path = root / name
    if name in names:
        return str(path)
    if _FRAME_FILE.match(name) or not os.path.lexists(path):
        return None
    _check_regular(path, path.is_file())
    return str(path)


def _frame_paths(gt_dir: PathLike, pred_dir: PathLike, split: Optional[PathLike]):
    """``(ids, gt paths, result paths or None)`` of the frames to evaluate (checks the split; ``None`` or
    ``"all"``: every GT file)."""
    gt_root = Path(gt_dir)
    if not gt_root.is_dir():
        raise InputError("label directory not found", gt_root)
    pred_root = result_directory(pred_dir)
    gt_files = frame_files(gt_root)
    if split is not None and str(split) != ALL_FRAMES:
        entries = read_split(split)
        gt_paths = []
        for frame_id, line in entries:
            path = _frame_file(gt_root, frame_id, gt_files)
            if path is None:
                raise InputError(f"frame {frame_id} has no ground-truth file {gt_root / (frame_id + '.txt')}",
                                 split, line)
            gt_paths.append(path)
        ids = [f for f, _ in entries]
    else:
        ids = sorted(name[:-4] for name in gt_files)
        if not ids:
            raise InputError("label directory has no frame file NNNNNN.txt", gt_root)
        gt_paths = [str(gt_root / f"{i}.txt") for i in ids]
    present = frame_files(pred_root)
    pred_paths = [_frame_file(pred_root, i, present) for i in ids]
    _check_unmatched(pred_root, gt_root, present, set(ids) | {name[:-4] for name in gt_files}, pred_paths)
    return ids, gt_paths, pred_paths


def _check_unmatched(pred_root: Path, gt_root: Path, present: set, gt_ids: set,
                     pred_paths: List[Optional[str]]) -> None:
    """Say which result files have no ground truth: one warning line with their count and the
    first ids; none of them matching an evaluated frame is an :class:`InputError` (results of
    another dataset or split would otherwise score AP 0 without a word). A folder without
    result files stands for frames without detections, as before.

    ``present``: the frame files of ``pred_root``; ``gt_ids``: every frame with ground truth
    (the split's and ``gt_root``'s); ``pred_paths``: the result file of each evaluated frame."""
    unmatched = sorted(name[:-4] for name in present if name[:-4] not in gt_ids)
    if any(p is not None for p in pred_paths):
        if unmatched:
            listed = ", ".join(unmatched[:_LISTED_STRAYS]) + (", ..." if len(unmatched) > _LISTED_STRAYS else "")
            print(f"warning: {pred_root}: {len(unmatched)} result file{'s' if len(unmatched) != 1 else ''} "
                  f"{'have' if len(unmatched) != 1 else 'has'} no ground-truth frame in {gt_root} "
                  f"(not evaluated): {listed}", file=sys.stderr)
        return
    if not present:  # no result file at all: a detector that found nothing (every frame empty), said once
        print(f"warning: {pred_root}: no result file NNNNNN.txt; every frame is evaluated as having no "
              f"detections (AP 0)", file=sys.stderr)
        return
    listed = ", ".join(sorted(name[:-4] for name in present)[:_LISTED_STRAYS])
    raise InputError(f"none of the {len(present)} result files matches a frame evaluated from {gt_root} "
                     f"(results of another dataset or split?); first ids: {listed}", pred_root)


class _Anomaly(Exception):
    """Something the batched reader does not handle; the strict per-file reader takes over."""


def _read_flat_fast(paths: List[Optional[str]], require_score: bool) -> FlatObjects:
    names: List[str] = []
    tokens: List[str] = []
    scores: List[str] = []
    counts = np.zeros(len(paths), dtype=np.int64)
    want = (16,) if require_score else (15, 16)
    for k, p in enumerate(paths):
        if p is None:
            continue
        try:
            with open(p, encoding="utf-8") as f:
                text = f.read()
        except (OSError, UnicodeDecodeError):
            raise _Anomaly() from None
        n = 0
        n_cols = 0
        for line in text.splitlines():
            parts = line.split()
            if not parts:
                continue
            if n == 0:
                n_cols = len(parts)
                if n_cols not in want:
                    raise _Anomaly()
            elif len(parts) != n_cols:
                raise _Anomaly()
            names.append(parts[0])
            tokens.extend(parts[1:15])
            scores.append(parts[15] if n_cols == 16 else "0")
            n += 1
        counts[k] = n
    try:
        columns = np.array(tokens, dtype=np.float64).reshape(-1, 14)
        score = np.array(scores, dtype=np.float64)
    except ValueError:
        raise _Anomaly() from None
    name = np.array(names, dtype=object)
    if not (np.isfinite(columns).all() and np.isfinite(score).all()):
        raise _Anomaly()
    real = name != "DontCare"
    c = columns[real]
    if not (np.all(c[:, 7:10] > 0.0) and np.all(c[:, 5] >= c[:, 3]) and np.all(c[:, 6] >= c[:, 4])):
        raise _Anomaly()
    if any(_is_number(u) for u in set(names)):
        raise _Anomaly()
    return FlatObjects.from_columns(counts, name, columns, score)


def _read_flat(paths: List[Optional[str]], require_score: bool) -> FlatObjects:
    """All files in one batch (fast); on any anomaly, file by file with the strict parser."""
    try:
        return _read_flat_fast(paths, require_score)
    except _Anomaly:
        pass
    frames = [read_objects(p, require_score) if p is not None else KittiObjects.empty(with_score=require_score)
              for p in paths]
    return FlatObjects.concatenate(frames)


def load_frameset(gt_dir: PathLike, pred_dir: PathLike, split: Optional[PathLike] = None,
                  warn_names: bool = True) -> FrameSet:
    """The evaluation set as flat arrays (the fast route used by ``evaluate_kitti``).

    Label names that are not KITTI's get one warning line (:func:`warn_unknown_names`) unless not
    ``warn_names`` (a caller that warns once for several copies of the same labels)."""
    ids, gt_paths, pred_paths = _frame_paths(gt_dir, pred_dir, split)
    gt = _read_flat(gt_paths, False)
    if warn_names:
        warn_unknown_names(gt.name, gt_dir)
    return FrameSet(ids, gt, _read_flat(pred_paths, True))


def label_names(gt_dir: PathLike) -> np.ndarray:
    """The class name of every object in the label files ``NNNNNN.txt`` of ``gt_dir``."""
    gt_root = Path(gt_dir)
    if not gt_root.is_dir():
        raise InputError("label directory not found", gt_root)
    return _read_flat([str(gt_root / name) for name in sorted(frame_files(gt_root))], False).name


def load_frames(gt_dir: PathLike, pred_dir: PathLike, split: Optional[PathLike] = None,
                warn_names: bool = True) -> Tuple[List[str], List[KittiObjects], List[KittiObjects]]:
    """``(frame_ids, gt, detections)`` for every frame of ``split`` (or of ``gt_dir``); label names
    that are not KITTI's get one warning line unless not ``warn_names`` (the same labels read again)."""
    ids, gt_paths, pred_paths = _frame_paths(gt_dir, pred_dir, split)
    gts = [read_objects(p, require_score=False) for p in gt_paths]
    if warn_names:
        warn_unknown_names((n for g in gts for n in g.name), gt_dir)
    dets = [read_objects(p, require_score=True) if p is not None else KittiObjects.empty(with_score=True)
            for p in pred_paths]
    return ids, gts, dets
