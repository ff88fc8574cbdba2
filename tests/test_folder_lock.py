"""One writer per output folder: a second command on a folder in use fails at once naming the
holder's PID; a killed holder leaves no stale lock; a killed writer's temporaries are removed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cornerpoint3d.errors import InputError
from cornerpoint3d.folder_lock import lock_path
from cornerpoint3d.io_utils import replaced_directory

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cornerpoint3d"]


def _holder_script(folder: Path) -> str:
    return ("import sys, time\nfrom cornerpoint3d.folder_lock import hold_folder\n"
            f"with hold_folder({str(folder)!r}):\n    print('held', flush=True)\n    time.sleep(60)\n")


def _hold_in_child(folder: Path) -> subprocess.Popen:
    child = subprocess.Popen([sys.executable, "-c", _holder_script(folder)], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "held"
    return child


def test_a_second_holder_is_refused_naming_the_pid_and_a_killed_one_leaves_no_lock(tmp_path):
    from cornerpoint3d.folder_lock import FolderBusy, hold_folder

    folder = tmp_path / "run"
    child = _hold_in_child(folder)
    try:
        with pytest.raises(FolderBusy, match=rf"process {child.pid} is writing this run folder") as err:
            with hold_folder(folder, "run folder"):
                pass
        assert isinstance(err.value, InputError) and str(err.value).startswith(f"{folder}: ")
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    with hold_folder(folder):  # the kernel released the killed holder's lock
        pass


def test_a_second_train_on_one_folder_fails_at_once_and_the_first_goes_on(tmp_path):
    from run_fixtures import tiny_config, tiny_sets

    data = tiny_sets(tmp_path / "data")
    cfg = tiny_config(tmp_path / "cfg", data["waymo"], iterations=2000, checkpoint_every=1000)
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    args = ["train", str(cfg), "--out", str(out), "--device", "cpu", "--processes", "1"]
    first = subprocess.Popen(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        # the first holds the lock once its PID is in the lock file (seconds after its start on a
        # loaded machine: it imports torch first); only then is the second the second
        lock, deadline = lock_path(out), time.monotonic() + 120
        while time.monotonic() < deadline and first.poll() is None:
            if lock.is_file() and lock.read_text().strip() == str(first.pid):
                break
            time.sleep(0.1)
        start = time.monotonic()
        second = subprocess.run(CLI + args, capture_output=True, text=True, env=env, timeout=120)
        took = time.monotonic() - start
        assert second.returncode == 1
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and f"process {first.pid} is writing this run folder" in lines[0], second.stderr
        assert took < 60
        deadline = time.monotonic() + 120
        while not (out / "config.yaml").is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert first.poll() is None and (out / "config.yaml").is_file()  # the first still trains, its folder kept
    finally:
        first.kill()
        first.wait()


def test_test_output_is_locked_while_written_and_a_killed_writers_folders_go(tmp_path):
    from cornerpoint3d.folder_lock import FolderBusy

    out = tmp_path / "out"
    stale = [tmp_path / ".out.k1ll3d00.tmp", tmp_path / ".out.k1ll3d01.tmp.old"]
    for folder in stale:
        (folder / "predictions").mkdir(parents=True)
        (folder / "predictions" / "000000.txt").write_text("torn\n")
    other = tmp_path / ".other.k1ll3d02.tmp"
    other.mkdir()
    with replaced_directory(out) as staging:
        assert not any(p.exists() for p in stale)  # removed once the lock is held
        (staging / "summary.json").write_text("{}\n")
        child = subprocess.run([sys.executable, "-c", (
            "from cornerpoint3d.io_utils import replaced_directory\n"
            f"with replaced_directory({str(out)!r}) as s:\n    pass\n")], capture_output=True, text=True, timeout=60)
        assert child.returncode != 0 and f"process {os.getpid()} is writing this output folder" in child.stderr
        with pytest.raises(FolderBusy):
            with replaced_directory(out):
                pass
    assert (out / "summary.json").is_file() and other.is_dir()  # another folder's temporaries are kept


def test_sim_generate_and_study_run_hold_their_folder(tmp_path):
    from cornerpoint3d.folder_lock import FolderBusy
    from cornerpoint3d.sim.generate import generate
    from cornerpoint3d.study.runner import run_study
    from cornerpoint3d.study.spec import load_study

    sim = tmp_path / "sim"
    child = _hold_in_child(sim)
    try:
        with pytest.raises(FolderBusy, match=rf"process {child.pid} is writing this dataset folder"):
            generate("kitti", sim, frames=1, seed=0, progress=False)
        assert not sim.exists()  # refused before any work
    finally:
        child.kill()
        child.wait()
    study = tmp_path / "study"
    spec = load_study(ROOT / "configs" / "studies" / "shipped.yaml")
    child = _hold_in_child(study)
    try:
        with pytest.raises(FolderBusy, match=rf"process {child.pid} is writing this study folder"):
            run_study(spec, study, shipped=None, train=False, log=lambda *_: None)
        assert not study.exists()
    finally:
        child.kill()
        child.wait()


def test_a_killed_trainings_temporaries_are_removed_by_the_next_run(tmp_path):
    from cornerpoint3d.commands.main import main
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from run_fixtures import tiny_config, tiny_sets

    data = tiny_sets(tmp_path / "data")
    cfg = tiny_config(tmp_path / "cfg", data["waymo"], iterations=2)
    out = tmp_path / "run"
    args = ["train", str(cfg), "--out", str(out), "--device", "cpu", "--processes", "1"]
    assert main(args) == 0
    (out / "checkpoints" / "iter_00000002.pt").unlink()  # killed before its second checkpoint
    (out / "checkpoints" / "latest").write_text("iter_00000001.pt\n")
    torn = [out / "checkpoints" / ".iter_00000009.pt.ab12cd34.tmp", out / "checkpoints" / ".latest.ab12cd35.tmp",
            out / ".config.yaml.ab12cd36.tmp", out / ".model.pt.ab12cd37.tmp"]
    for path in torn:
        path.write_bytes(b"torn")
    assert CheckpointDirectory(out / "checkpoints").latest().name == "iter_00000001.pt"  # never a result
    assert main(args) == 0  # resumes
    assert not any(p.exists() for p in torn)
    assert CheckpointDirectory(out / "checkpoints").latest().name == "iter_00000002.pt"


def test_sim_generate_removes_a_killed_runs_temporaries_everywhere(tmp_path):
    from cornerpoint3d.sim.generate import generate

    out = tmp_path / "sim"
    generate("kitti", out, frames=2, seed=0, progress=False)
    torn = [out / ".domain.json.ab12cd34.tmp", out / "ImageSets" / ".val.txt.ab12cd35.tmp",
            out / "training" / "label_2" / ".000001.txt.ab12cd36.tmp"]
    for path in torn:
        path.write_bytes(b"torn")
    generate("kitti", out, frames=2, seed=0, progress=False)
    assert not any(p.exists() for p in torn)
