"""eval: result files whose frames have no ground truth are said, never silently dropped."""

from __future__ import annotations

import shutil
from pathlib import Path

from cornerpoint3d.commands.main import main

EXAMPLE = Path(__file__).resolve().parents[1] / "src" / "cornerpoint3d" / "examples" / "kitti_small"


def _renamed_results(tmp_path: Path, shift: int, keep: int = 0) -> Path:
    """The example's results ``pred_a``, all but the first ``keep`` files renamed to frame id + ``shift``."""
    pred = tmp_path / "pred"
    pred.mkdir()
    for k, src in enumerate(sorted((EXAMPLE / "pred_a").glob("*.txt"))):
        name = src.name if k < keep else f"{int(src.stem) + shift:06d}.txt"
        shutil.copy(src, pred / name)
    return pred


def test_results_of_no_ground_truth_frame_are_an_error(tmp_path, capsys):
    pred = _renamed_results(tmp_path, 900000)
    assert main(["eval", "--gt", str(EXAMPLE / "label_2"), "--pred", str(pred)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(pred) in err[0]
    assert "none of the" in err[0] and "result files matches a frame" in err[0] and "first ids: 9" in err[0]


def test_some_unmatched_results_give_one_warning_with_count_and_ids(tmp_path, capsys):
    n_files = len(list((EXAMPLE / "pred_a").glob("*.txt")))
    pred = _renamed_results(tmp_path, 900000, keep=2)
    assert main(["eval", "--gt", str(EXAMPLE / "label_2"), "--pred", str(pred)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(err) == 1 and f"{n_files - 2} result files have no ground-truth frame" in err[0]
    assert "(not evaluated): 9" in err[0]


def test_results_outside_the_split_are_not_warned_about(tmp_path, capsys):
    assert main(["eval", "--gt", str(EXAMPLE / "label_2"), "--pred", str(EXAMPLE / "pred_a"),
                 "--split", str(EXAMPLE / "val.txt")]) == 0
    assert "no ground-truth frame" not in capsys.readouterr().err
