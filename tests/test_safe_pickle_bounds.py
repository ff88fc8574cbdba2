"""Info pickles: the restricted unpickler loads what info files hold and no call that allocates."""

from __future__ import annotations

import pickle
import resource
import time

import numpy as np
import pytest

from cornerpoint3d.data.formats.safe_pickle import load_restricted, loads_restricted
from cornerpoint3d.errors import InputError

#: Each pickle calls an allowed global with a number (10**9) it would allocate from.
ALLOCATING = {
    "bytearray": b"\x80\x02cbuiltins\nbytearray\nJ\x00\xca\x9a;\x85R.",
    "bytes": b"\x80\x02cbuiltins\nbytes\nJ\x00\xca\x9a;\x85R.",
    "ndarray": b"\x80\x02cnumpy\nndarray\nJ\x00\xca\x9a;\x85R.",
    "_reconstruct": b"\x80\x02cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\nJ\x00\xca\x9a;\x85C\x01b\x87R.",
    "scalar": b"\x80\x02cnumpy.core.multiarray\nscalar\ncnumpy\ndtype\nX\x0b\x00\x00\x00V1000000000\x85R\x85R.",
}


@pytest.mark.parametrize("name", list(ALLOCATING))
def test_a_call_that_would_allocate_from_a_number_is_refused(tmp_path, name):
    path = tmp_path / "infos.pkl"
    path.write_bytes(ALLOCATING[name])
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    with pytest.raises(InputError, match="refused: the pickle calls") as err:
        load_restricted(path)
    assert str(err.value).startswith(f"{path}: ")
    assert time.perf_counter() - start < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100_000  # KiB: no gigabyte


@pytest.mark.parametrize("protocol", [3, 4])
def test_what_info_pickles_hold_still_loads(protocol):
    info = [{"point_cloud": {"lidar_idx": "000001", "num_features": 4},
             "annos": {"name": np.array(["Car", "Pedestrian"]), "gt_boxes_lidar": np.arange(14.0).reshape(2, 7),
                       "difficulty": np.array([0, 1], dtype=np.int32), "score": np.float32(0.5),
                       "num_points_in_gt": np.int64(3), "obj": np.array([None, "x"], dtype=object)},
             "token": b"\x00\x01", "buffer": bytearray(b"xy"), "ids": {1, 2}, "pair": (1.5, 2 + 1j)}]
    got = loads_restricted(pickle.dumps(info, protocol=protocol))
    annos = got[0]["annos"]
    assert np.array_equal(annos["gt_boxes_lidar"], info[0]["annos"]["gt_boxes_lidar"])
    assert list(annos["name"]) == ["Car", "Pedestrian"] and annos["score"] == np.float32(0.5)
    assert annos["num_points_in_gt"] == 3 and list(annos["obj"]) == [None, "x"]
    assert got[0]["token"] == b"\x00\x01" and got[0]["buffer"] == bytearray(b"xy") and got[0]["pair"] == (1.5, 2 + 1j)
