"""Ray casting against vehicle meshes (needs ``embreex``, the ``sim3`` extra): agreement with the
box caster, first hits only, glass that drops or transmits, counts of rays alone, frames."""

import json

import numpy as np
import pytest

pytest.importorskip("embreex")

from cornerpoint3d.geometry.boxes import points_in_boxes  # noqa: E402
from cornerpoint3d.sim.config import MaterialConfig, VehicleConfig, load_domain, replace  # noqa: E402
from cornerpoint3d.sim.frame import frame_rng, simulate_scene  # noqa: E402
from cornerpoint3d.sim.generate import generate  # noqa: E402
from cornerpoint3d.sim.layout import generate_scene  # noqa: E402
from cornerpoint3d.sim.mesh_raycast import MeshScene, cast_meshes  # noqa: E402
from cornerpoint3d.sim.raycast import cast  # noqa: E402
from cornerpoint3d.sim.scene import Ground, PrimitiveBuilder, VehicleMeshBuilder  # noqa: E402
from cornerpoint3d.sim.vehicle_mesh import GLASS, MATERIALS, box_mesh, vehicle_mesh  # noqa: E402

SENSOR_Z = 1.73
AZ = np.linspace(-np.pi, np.pi, 1800, endpoint=False) + 1e-4
EL = np.radians(np.linspace(2.0, -24.0, 64))
TYPICAL = {"sedan": (4.6, 1.85, 1.5), "bus": (12.0, 2.9, 3.3), "pickup": (5.6, 2.2, 1.9)}
OPAQUE = VehicleConfig(model="meshes", materials={m: MaterialConfig() for m in MATERIALS})


def _only(**glass) -> VehicleConfig:
    """Every surface opaque but the glass, which takes ``glass``'s MaterialConfig fields."""
    return VehicleConfig(model="meshes", materials={**OPAQUE.materials, "glass": MaterialConfig(**glass)})


def _meshes(*placed):
    b = VehicleMeshBuilder()
    for owner, (mesh, x, y, yaw) in enumerate(placed):
        b.add(mesh, x, y, 0.0, yaw, 0.5, owner)
    return b.build()


def _cast(meshes, vehicles=OPAQUE, seed=0):
    none = np.full(len(AZ) * len(EL), -1.0)
    return cast_meshes(meshes, vehicles, AZ, EL, SENSOR_Z, none, 0.0, 120.0, np.random.default_rng(seed))


@pytest.mark.parametrize("x, y", [(8.0, 3.0), (-30.0, -5.0)])
def test_box_mesh_hits_agree_with_the_box_caster(x, y):
    box = box_mesh(2.0, 0.9, 0.75)
    box.vertices[:, 2] += 0.75  # the box mesh is centred; stand it on the ground
    meshes = _meshes((box, x, y, 0.0))
    b = PrimitiveBuilder()
    b.add_box(x, y, 0.75, 2.0, 0.9, 0.75, 0.0, 0.5, owner=0)
    deep = Ground().packed()
    deep[2] = 100.0  # the ground far below: only the box is hit
    t_ref, hit_ref, cos_ref = cast(b.build(), deep, AZ, EL, SENSOR_Z, 120.0)
    m = _cast(meshes)
    ref = hit_ref.ravel() == 0
    mine = m.surface >= 0
    assert ref.sum() > 50
    assert (ref != mine).sum() <= 0.01 * ref.sum()  # float32 rays may differ on the edges
    both = ref & mine
    np.testing.assert_allclose(m.t[both], t_ref.ravel()[both], atol=1e-4)
    np.testing.assert_allclose(m.cosi[both], cos_ref.ravel()[both], atol=1e-4)


@pytest.mark.parametrize("family, x, y, yaw", [("sedan", 3.0, 9.0, 0.0), ("bus", 20.0, -6.0, 0.4),
                                               ("pickup", -9.0, 4.0, 2.0), ("sedan", -12.0, 0.0, 0.1)])
def test_every_hit_triangle_faces_the_sensor(family, x, y, yaw):
    """... and the windows miss none of its rays, behind the sensor (azimuth +-pi) too."""
    meshes = _meshes((vehicle_mesh(family, *TYPICAL[family], mirror_overhang=0.11), x, y, yaw))
    m = _cast(meshes)
    rays = np.flatnonzero(m.surface >= 0)
    assert len(rays) > 200
    assert m.alone[0] == len(rays)
    scene = MeshScene(meshes)  # every ray, no window: the same hits
    a, e = np.meshgrid(AZ, EL, indexing="ij")
    d = np.column_stack([(np.cos(e) * np.cos(a)).ravel(), (np.cos(e) * np.sin(a)).ravel(), np.sin(e).ravel()])
    _, tri, _ = scene.first_hits(np.broadcast_to([0.0, 0.0, SENSOR_Z], d.shape), d, np.full(len(d), 120.0))
    np.testing.assert_array_equal(np.flatnonzero(tri >= 0), rays)
    j, i = np.divmod(rays, len(EL))
    d = np.column_stack([np.cos(EL[i]) * np.cos(AZ[j]), np.cos(EL[i]) * np.sin(AZ[j]), np.sin(EL[i])])
    tri = meshes.vertices[meshes.faces[m.triangle[rays]]].astype(np.float64)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # outward (the meshes' winding)
    assert (np.einsum("ij,ij->i", normal, d) < 0).all()  # a face turned away from the sensor never gets a point


def test_glass_drops_or_transmits_deterministically():
    car = vehicle_mesh("sedan", 4.5, 1.8, 1.5)
    meshes = _meshes((car, 10.0, 0.0, np.pi / 2))  # side-on, straight ahead
    opaque = _cast(meshes)
    glass = (opaque.surface >= 0) & (opaque.surface % len(MATERIALS) == GLASS)
    assert glass.sum() > 20 and not opaque.lost.any()
    dropped = _cast(meshes, _only(drop=1.0))
    np.testing.assert_array_equal(dropped.lost, glass)
    through = _cast(meshes, _only(transmit=1.0))
    assert not (through.surface[glass] % len(MATERIALS) == GLASS).any()  # every window lets the ray through
    assert (through.t[glass & (through.surface >= 0)] > opaque.t[glass & (through.surface >= 0)]).all()
    half = _only(drop=0.3, transmit=0.4)
    a, b, c = _cast(meshes, half, seed=1), _cast(meshes, half, seed=1), _cast(meshes, half, seed=2)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.lost, b.lost)
    assert not np.array_equal(a.lost, c.lost)
    assert 0.1 < a.lost[glass].mean() < 0.5


def test_a_car_behind_another_keeps_its_rays_alone():
    near, far = vehicle_mesh("suv", 4.8, 2.0, 1.8), vehicle_mesh("sedan", 4.5, 1.8, 1.5)
    alone = _cast(_meshes((far, 25.0, 0.5, 0.0)))
    both = _cast(_meshes((far, 25.0, 0.5, 0.0), (near, 12.0, 0.0, 0.0)))
    first_far = lambda m: int(((m.surface >= 0) & (m.surface // len(MATERIALS) == 0)).sum())  # noqa: E731
    assert both.alone[0] == alone.alone[0] == first_far(alone)
    assert first_far(both) < 0.5 * alone.alone[0]  # most of it hidden by the SUV in front


@pytest.mark.parametrize("domain", ["kitti", "waymo"])
def test_mesh_frames_points_in_their_labels_and_deterministic(domain):
    base = load_domain(domain)
    cfg = replace(base, vehicles=VehicleConfig(model="meshes"),
                  sensor=replace(base.sensor, range_noise_std=0.0))
    frames = [simulate_scene(cfg, generate_scene(cfg, frame_rng(4, 0)), frame_rng(4, 1)) for _ in range(2)]
    a, b = frames
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.visible_fraction, b.visible_fraction)
    on = a.point_owner >= 0
    assert on.sum() > 500
    rows, owners = np.flatnonzero(on), a.point_owner[on]
    margin = 1e-3 if cfg.labels.mirrors == "include" else 0.2  # float32 vertices; the mirrors
    assert points_in_boxes(a.points, a.boxes, margin=margin)[rows, owners].all()
    assert ((a.visible_fraction >= 0) & (a.visible_fraction <= 1)).all()
    ref = generate_scene(base, frame_rng(4, 0))
    np.testing.assert_array_equal(a.boxes[:, 3:], ref.boxes[:, 3:])  # the labels: the boxes model's tight boxes


def test_sim_generate_with_meshes(tmp_path):
    spec = tmp_path / "mesh.yaml"
    spec.write_text("name: meshes16\nsensor:\n  elevation_blocks: [[16, 2.0, -20.0]]\n  azimuth_steps: 512\n"
                    "scene:\n  objects:\n    Car: {shape: car, count_mean: 8.0}\n"
                    "vehicles:\n  model: meshes\n  materials:\n    glass: {transmit: 0.9, drop: 0.0}\n")
    summary = generate(str(spec), tmp_path / "out", frames=2, seed=0, progress=False)
    assert summary.generated == 2
    info = json.loads((tmp_path / "out" / "domain.json").read_text())
    assert info["vehicle_model"] == "meshes" and info["simulator_version"] == 2
    record = json.loads((tmp_path / "out" / "sim_generate.json").read_text())
    assert record["domain"]["vehicles"]["materials"]["glass"]["transmit"] == 0.9
    assert (tmp_path / "out" / "training" / "label_2" / "000001.txt").read_text().count("Car") >= 1
