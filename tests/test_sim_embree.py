"""The shared-buffer Embree binding (``sim.embree``, needs ``embreex``): the vehicle triangles
paired into quads give the hits of ``embreex``'s triangle scene on the same library (same rays
hit, same triangles, distances to float32 rounding), and mesh frames deterministic per seed."""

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
    (t, tri, cosi), (t_ref, tri_ref, cosi_ref) = shared.first_hits(origin, d, far), wrapped.first_hits(origin, d, far)
    assert (tri >= 0).sum() > 5000 and (tri < 0).sum() > 1000
    assert (tri != tri_ref).sum() <= 2  # a ray on a quad's diagonal may name either half
    hit = tri_ref >= 0
    np.testing.assert_array_equal(tri >= 0, hit)
    np.testing.assert_allclose(t[hit], t_ref[hit], rtol=0, atol=1e-4)
    np.testing.assert_allclose(cosi[hit], cosi_ref[hit], rtol=0, atol=1e-5)


def test_quads_pair_the_halves_of_each_loft_quad():
    meshes = generate_scene(_config("kitti"), frame_rng(3, 0)).meshes
    quads, first, paired = embree.quads(meshes.faces.astype(np.int64), meshes.surface)
    assert 2 * paired.sum() > 0.7 * len(meshes.faces)  # the loft and the end faces
    f = meshes.faces[first[paired]]
    g = meshes.faces[first[paired] + 1]
    np.testing.assert_array_equal(quads[paired], np.column_stack([f[:, 1], f[:, 2], g[:, 2], f[:, 0]]))
    covered = np.zeros(len(meshes.faces), int)
    np.add.at(covered, first, 1)
    np.add.at(covered, first[paired] + 1, 1)
    assert (covered == 1).all()  # every triangle in exactly one quad


@pytest.mark.parametrize("domain", ["kitti", "nuscenes", "waymo"])
def test_mesh_frames_per_seed_and_as_through_embreex(domain, monkeypatch):
    cfg = _config(domain)
    a, b, other = _frame(cfg, 5), _frame(cfg, 5), _frame(cfg, 6)
    for name in ("points", "point_owner", "visible_fraction", "boxes"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.boxes, other.boxes)
    monkeypatch.setattr(embree, "load", lambda: None)
    ref = _frame(cfg, 5)  # the triangles through embreex
    np.testing.assert_array_equal(a.boxes, ref.boxes)
    np.testing.assert_array_equal(a.point_owner, ref.point_owner)
    np.testing.assert_allclose(a.points, ref.points, rtol=0, atol=1e-4)
    np.testing.assert_allclose(a.visible_fraction, ref.visible_fraction, rtol=0, atol=0.01)
