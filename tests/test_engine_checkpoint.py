"""Checkpoints: round trip through weights_only loading, RNG states, latest pointer, keep-last-K."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from cornerpoint3d.engine.checkpoint import (LATEST_POINTER, CheckpointDirectory, capture_rng_state,
                                             load_checkpoint, restore_rng_state)
from cornerpoint3d.engine.optim import OneCycleSettings, build_adam_onecycle
from cornerpoint3d.errors import InputError


def test_round_trip_with_weights_only(tmp_path):
    model = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.BatchNorm1d(4))
    opt, sched = build_adam_onecycle(model.parameters(), OneCycleSettings(100, 0.01))
    model(torch.randn(5, 3)).sum().backward()
    sched.apply(0)
    opt.step()
    directory = CheckpointDirectory(tmp_path / "ck", keep_last=2)
    path = directory.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                           "schedule": sched.state_dict(), "iteration": 1, "rng": capture_rng_state(),
                           "config": {"a": [1, 2.5, "x", None], "b": {"c": True}}}, 1)
    loaded = load_checkpoint(path)  # torch.load(weights_only=True) inside
    assert loaded["config"] == {"a": [1, 2.5, "x", None], "b": {"c": True}}
    for k, v in model.state_dict().items():
        assert torch.equal(loaded["model"][k], v)
    opt2, sched2 = build_adam_onecycle(model.parameters(), OneCycleSettings(100, 0.01))
    opt2.load_state_dict(loaded["optimizer"])
    sched2.load_state_dict(loaded["schedule"])
    assert torch.equal(opt2.state_dict()["state"][0]["exp_avg"], opt.state_dict()["state"][0]["exp_avg"])
    assert torch.load(path, weights_only=True)["format"] == "cornerpoint3d-checkpoint"
    mapped = load_checkpoint(path, mmap=True)  # the same entries, the weights mapped from the file
    assert mapped["config"] == loaded["config"] and all(torch.equal(mapped["model"][k], v)
                                                        for k, v in loaded["model"].items())


def test_rng_states_restore_every_generator():
    random.seed(1), np.random.seed(2), torch.manual_seed(3)
    state = capture_rng_state()
    first = (random.random(), np.random.rand(), torch.rand(1).item(), np.random.randn())
    restore_rng_state(state)
    assert (random.random(), np.random.rand(), torch.rand(1).item(), np.random.randn()) == first


def test_latest_pointer_and_keep_last(tmp_path):
    directory = CheckpointDirectory(tmp_path, keep_last=2)
    assert directory.latest() is None
    for it in (3, 6, 9):
        directory.save({"model": {}, "config": {}, "iteration": it}, it)
    assert [p.name for p in directory.existing()] == ["iter_00000006.pt", "iter_00000009.pt"]
    assert directory.latest().name == "iter_00000009.pt"
    assert (tmp_path / LATEST_POINTER).read_text().strip() == "iter_00000009.pt"
    # a pointer to a vanished file falls back to the newest file present
    (tmp_path / "iter_00000009.pt").unlink()
    assert directory.latest().name == "iter_00000006.pt"
    # no temporary files left behind
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_bad_checkpoints_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a zip file at all")
    with pytest.raises(InputError, match="not a checkpoint"):
        load_checkpoint(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(1)}, other)
    with pytest.raises(InputError, match="not a cornerpoint3d checkpoint"):
        load_checkpoint(other)
