"""Agreement with the official KITTI C++ devkit, built locally (never shipped).

Skipped unless ``CORNERPOINT3D_DEVKIT`` names the binary built by the devkit
build script (``evaluate_object_3d GT_DIR RESULT_DIR N_FRAMES``; see
``benchmarks/devkit_runner.py``). Run with::

    CORNERPOINT3D_DEVKIT=/tmp/kitti_devkit/evaluate_object_3d pytest -q -m devkit tests/test_devkit_agreement.py
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from compare_devkit import compare, format_table, run_ours  # noqa: E402
from devkit_runner import APKey, run_devkit  # noqa: E402
from kitti_synth import SynthConfig, generate_kitti_set  # noqa: E402

from cornerpoint3d.data.formats.kitti import read_kitti_file, write_kitti_file  # noqa: E402

DEVKIT = os.environ.get("CORNERPOINT3D_DEVKIT")

pytestmark = [
    pytest.mark.devkit,
    pytest.mark.skipif(not DEVKIT or not os.access(DEVKIT, os.X_OK),
                       reason="set CORNERPOINT3D_DEVKIT to a built KITTI devkit binary"),
]


def _write_perfect_results(data: Path) -> None:
    """Results = the ground truth itself (no DontCare), every score 1.0."""
    for gt_file in sorted((data / "label_2").glob("*.txt")):
        gt = read_kitti_file(gt_file)
        keep = gt.select(gt.name != "DontCare")
        keep.score = np.ones(len(keep))
        write_kitti_file(data / "results" / "data" / gt_file.name, keep)


def test_devkit_perfect_detections_give_100(tmp_path):
    """Harness check: perfect results -> every AP is 100.

    This needs >= 40 valid GT per class and difficulty: with fewer, the devkit's
    threshold rule keeps one threshold per TP while the 41 recall slots advance
    by 1/40 each, so the curve is cut after n_gt slots (AP_R40 = (n_gt-1)/40 for
    perfect results). ``test_agrees_with_devkit_on_perfect_small_set`` checks
    that we reproduce that too.
    """
    data = tmp_path / "perfect"
    generate_kitti_set(data, SynthConfig(frames=250, seed=5))
    _write_perfect_results(data)
    run = run_devkit(Path(DEVKIT), data)
    assert run.n_frames == 250
    for cls in ("Car", "Pedestrian", "Cyclist"):
        for metric in ("2d", "bev", "3d"):
            for recall in ("R11", "R40"):
                for diff in ("easy", "moderate", "hard"):
                    assert run.ap[APKey(cls, metric, recall, diff)] == pytest.approx(100.0, abs=1e-4)


def test_devkit_staging_handles_ids_and_missing_results(tmp_path):
    """Non-contiguous frame ids and absent result files are staged as 000000..N-1 / empty files."""
    data = tmp_path / "gappy"
    summary = generate_kitti_set(data, SynthConfig(frames=30, seed=8, missing_result_frame=0.2))
    assert summary.missing_result_frames and summary.frame_ids[-1] != "000029"
    with_gaps = run_devkit(Path(DEVKIT), data)
    for fid in summary.missing_result_frames:
        (data / "results" / "data" / f"{fid}.txt").write_text("")
    with_empty = run_devkit(Path(DEVKIT), data)
    assert with_gaps.ap == with_empty.ap and len(with_gaps.ap) > 0


@pytest.mark.parametrize("seed", [21, 22])
def test_agrees_with_devkit_on_synthetic_set(tmp_path, seed):
    data = tmp_path / f"s{seed}"
    generate_kitti_set(data, SynthConfig(frames=60, seed=seed))
    devkit = run_devkit(Path(DEVKIT), data)
    ours = run_ours(data, ("bev", "3d"))
    cmp = compare(ours.ap, devkit.ap, ("bev", "3d"))
    assert not cmp.one_sided, format_table(cmp)
    assert len(cmp.rows) >= 3 * 2 * 2 * 3 - 12  # most class x metric x recall x difficulty cells present
    assert cmp.max_abs_diff <= 0.01, format_table(cmp)


def test_agrees_with_devkit_on_perfect_small_set(tmp_path):
    """Perfect results with fewer than 40 GT per class: the devkit's truncated curves must be matched."""
    data = tmp_path / "perfect_small"
    generate_kitti_set(data, SynthConfig(frames=30, seed=5))
    _write_perfect_results(data)
    devkit = run_devkit(Path(DEVKIT), data)
    assert devkit.ap[APKey("Cyclist", "bev", "R40", "easy")] < 100  # the quirk is exercised
    cmp = compare(run_ours(data, ("bev", "3d")).ap, devkit.ap, ("bev", "3d"))
    assert not cmp.one_sided and cmp.max_abs_diff <= 0.01, format_table(cmp)
