"""The shared-buffer Embree binding (``sim.embree``, needs ``embreex``): the same hits as ``embreex``
on the same library, bit for bit, and mesh frames deterministic per seed through it."""

import dataclasses

import numpy as np
import pytest

pytest.importorskip("embreex")

from cornerpoint3d.sim import embree  # noqa: E402
from cornerpoint3d.sim.config import load_domain, replace  # noqa: E402
from cornerpoint3d.sim.frame import frame_rng, simulate_scene  # noqa: E402
from cornerpoint3d.sim.layout import generate_scene  # noqa: E402
from cornerpoint3d.sim.mesh_raycast import MeshScene  # noqa: E402


def _config(domain):
    base = load_domain(domain)
    return replace(base, vehicles=dataclasses.replace(base.vehicles, model="meshes"))


def _frame(cfg, seed):
    return simulate_scene(cfg, generate_scene(cfg, frame_rng(seed, 0)), frame_rng(seed, 1))


def test_the_library_is_found_beside_embreex():
    assert embree.load() is not None


def test_shared_scene_hits_equal_embreex():
    meshes = generate_scene(_config("waymo"), frame_rng(3, 0)).meshes
    rng = np.random.default_rng(0)
    n = 20000
    c = meshes.circles[np.arange(n) % len(meshes)]
    target = np.column_stack([c[:, 0] + rng.uniform(-1, 1, n) * c[:, 2], c[:, 1] + rng.uniform(-1, 1, n) * c[:, 2],
                              rng.uniform(-0.5, 2.5, n)])
    origin = np.broadcast_to([0.0, 0.0, 1.8], (n, 3))
    d = (target - origin) / np.linalg.norm(target - origin, axis=1)[:, None]
    far = rng.uniform(5.0, 80.0, n)
    shared = MeshScene(meshes)
    assert shared._shared is not None
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(embree, "load", lambda: None)
        wrapped = MeshScene(meshes)
    assert wrapped._shared is None
    a, b = shared.first_hits(origin, d, far), wrapped.first_hits(origin, d, far)
    assert (a[1] >= 0).sum() > 5000 and (a[1] < 0).sum() > 1000
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("domain", ["kitti", "nuscenes", "waymo"])
def test_mesh_frames_equal_through_either_binding_and_per_seed(domain, monkeypatch):
    cfg = _config(domain)
    a, b, other = _frame(cfg, 5), _frame(cfg, 5), _frame(cfg, 6)
    monkeypatch.setattr(embree, "load", lambda: None)
    ref = _frame(cfg, 5)
    for name in ("points", "point_owner", "visible_fraction", "boxes"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(getattr(a, name), getattr(ref, name))
    assert not np.array_equal(a.boxes, other.boxes)
