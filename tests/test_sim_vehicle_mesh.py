"""Vehicle meshes (no ray tracer needed): tight bounds, rounded corners, glass up top, closed,
deterministic; the ``vehicles`` config section; a meshes scene keeps the boxes layout."""

import dataclasses
import sys

import numpy as np
import pytest

from cornerpoint3d.errors import ConfigError, InputError
from cornerpoint3d.config_schema import from_dict
from cornerpoint3d.sim.config import DomainConfig, VehicleConfig, load_domain, replace
from cornerpoint3d.sim.frame import frame_rng, simulate_scene
from cornerpoint3d.sim.generate import generate
from cornerpoint3d.sim.layout import generate_scene
from cornerpoint3d.sim.vehicle_mesh import (BODY, FAMILIES, GLASS, INTERIOR, LIGHT, MATERIALS, WHEEL,
                                            default_corner_radius, vehicle_mesh)

SIZES = [(4.5, 1.8, 1.5), (3.6, 1.6, 1.4), (5.3, 2.1, 2.2), (10.0, 2.6, 3.3), (12.0, 2.9, 3.4)]
TYPICAL = {"sedan": (4.6, 1.85, 1.5), "hatchback": (4.0, 1.75, 1.5), "suv": (4.8, 2.0, 1.8), "van": (5.2, 2.1, 2.2),
           "pickup": (5.6, 2.2, 1.9), "truck": (9.0, 2.5, 3.2), "bus": (12.0, 2.9, 3.3)}


def _edge_points(mesh, per_edge: int = 12) -> np.ndarray:
    """Points along every triangle edge (the BEV outline lies on edges)."""
    v = mesh.vertices[mesh.faces]  # (F, 3, 3)
    a, b = v, np.roll(v, -1, axis=1)
    s = np.linspace(0.0, 1.0, per_edge)[None, None, :, None]
    return (a[:, :, None, :] * (1 - s) + b[:, :, None, :] * s).reshape(-1, 3)


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("size", SIZES)
def test_mesh_bounds_are_the_requested_box(family, size):
    l, w, h = size
    m = vehicle_mesh(family, l, w, h)
    np.testing.assert_allclose(m.vertices.min(0), [-l / 2, -w / 2, 0.0], atol=0.01)
    np.testing.assert_allclose(m.vertices.max(0), [l / 2, w / 2, h], atol=0.01)
    o = 0.11
    mm = vehicle_mesh(family, l, w, h, mirror_overhang=o)
    np.testing.assert_allclose(mm.vertices.min(0), [-l / 2, -w / 2 - o, 0.0], atol=0.01)
    np.testing.assert_allclose(mm.vertices.max(0), [l / 2, w / 2 + o, h], atol=0.01)


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("radius", [None, 0.2, 0.6])
def test_plan_view_corners_are_rounded(family, radius):
    l, w, h = 4.6, 1.9, 1.6
    r = default_corner_radius(family, l, w) if radius is None else radius
    inset = r * (1 - 1 / np.sqrt(2))
    p = _edge_points(vehicle_mesh(family, l, w, h, corner_radius=radius))
    # no part of the outline in the square of side r (1 - 1/sqrt 2) at any box corner
    in_corner = (np.abs(p[:, 0]) > l / 2 - inset + 1e-6) & (np.abs(p[:, 1]) > w / 2 - inset + 1e-6)
    assert not in_corner.any()
    # ... and the outline does reach the box's faces (the front and the sides)
    assert np.isclose(np.abs(p[:, 0]).max(), l / 2) and np.isclose(np.abs(p[:, 1]).max(), w / 2)
    ends = np.abs(np.abs(p[:, 0]) - l / 2) < 1e-9  # the bumper line: up to half the sill's tuck inside
    assert w / 2 - r - FAMILIES[family].sill_tuck / 2 - 1e-6 <= np.abs(p[ends, 1]).max() <= w / 2 - r + 1e-6


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_materials_glass_up_top_wheels_low(family):
    l, w, h = TYPICAL[family]
    m = vehicle_mesh(family, l, w, h)
    centre = m.vertices[m.faces].mean(axis=1)
    assert set(np.unique(m.material)) == {BODY, GLASS, WHEEL, LIGHT, INTERIOR}
    glass = centre[m.material == GLASS]
    assert (glass[:, 2] > 0.35 * h).all()  # the windows: above the belt line
    assert glass[:, 2].max() > 0.8 * h  # ... up to the roof or windscreen top
    assert (centre[m.material == WHEEL][:, 2] < 0.45 * h).all()
    lights = centre[m.material == LIGHT]
    assert (np.abs(lights[:, 0]) > 0.35 * l).all()  # around the four corners
    inner = m.vertices[np.unique(m.faces[m.material == INTERIOR])]
    assert (np.abs(inner[:, 1]) < w / 2 - 0.09).all() and (inner[:, 2] < 0.9 * h).all()  # inside the body


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_meshes_are_closed_and_deterministic(family):
    m = vehicle_mesh(family, 4.6, 1.9, 1.6, mirror_overhang=0.12)
    edges = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    assert (count == 2).all()  # every edge between exactly two triangles: no hole for a ray to slip through
    directed = np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)  # consistently wound ...
    tri = m.vertices[m.faces]
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6
    outer = signed[m.material != INTERIOR].sum()
    assert 0.3 * 4.6 * 1.9 * 1.6 < outer < 4.6 * 1.9 * 1.6  # ... with the normals outward
    assert 0 < signed[m.material == INTERIOR].sum() < outer
    assert 600 < len(m.faces) < 3000
    again = vehicle_mesh(family, 4.6, 1.9, 1.6, mirror_overhang=0.12)
    for a, b in ((m.vertices, again.vertices), (m.faces, again.faces), (m.material, again.material)):
        np.testing.assert_array_equal(a, b)


def _vehicles(section: dict) -> VehicleConfig:
    return from_dict(DomainConfig, {"scene": {"objects": {"Car": {}}}, "vehicles": section}, "my.yaml").vehicles


def test_vehicle_config_defaults_and_errors():
    assert "vehicles" not in load_domain("kitti").to_dict()  # the records of box generations are unchanged
    cfg = _vehicles({"model": "meshes", "materials": {"glass": {"drop": 1.0, "transmit": 0.0}}})
    assert cfg.material("glass").drop == 1.0 and cfg.material("glass").reflectivity == 0.45
    assert cfg.material("wheel").reflectivity == 0.15
    assert cfg.families_of("suv", "car") == {"suv": 1.0}
    assert cfg.families_of("Car", "car") == {"sedan": 0.5, "hatchback": 0.3, "suv": 0.2}
    assert cfg.families_of("Truck", "truck") == {"truck": 1.0}
    for bad, key in (({"model": "spheres"}, "vehicles.model"),
                     ({"families": {"car": {"limousine": 1.0}}}, "limousine"),
                     ({"materials": {"glass": {"drop": 0.6, "transmit": 0.6}}}, "vehicles.materials.glass"),
                     ({"materials": {"chrome": {}}}, "chrome")):
        with pytest.raises(ConfigError, match=key):
            _vehicles(bad)


@pytest.mark.parametrize("domain", ["kitti", "waymo"])
def test_a_meshes_scene_has_the_boxes_layout_and_tight_meshes(domain):
    boxes_cfg = load_domain(domain)
    cfg = replace(boxes_cfg, vehicles=VehicleConfig(model="meshes"))
    for seed in range(2):
        ref = generate_scene(boxes_cfg, frame_rng(seed, 0))
        scene = generate_scene(cfg, frame_rng(seed, 0))
        np.testing.assert_array_equal(scene.boxes, ref.boxes)
        np.testing.assert_array_equal(scene.names, ref.names)
        owners = scene.meshes.surface_owner[::len(MATERIALS)]
        assert len(owners) > 5 and len(np.unique(owners)) == len(owners)
        vehicles = np.isin(ref.primitives.owner, owners)
        np.testing.assert_array_equal(scene.primitives.params, ref.primitives.params[~vehicles])
        # every vehicle's triangles in its label box: exactly (to float32) when the label includes the
        # mirrors, else beyond its sides by no more than the mirrors
        v = scene.meshes.vertices.astype(np.float64)
        owner_of_vertex = np.zeros(len(v), dtype=np.int64)
        owner_of_vertex[scene.meshes.faces.ravel()] = scene.meshes.surface_owner[scene.meshes.surface.repeat(3)]
        b = scene.boxes[owner_of_vertex]
        c, s = np.cos(b[:, 6]), np.sin(b[:, 6])
        dx, dy = v[:, 0] - b[:, 0], v[:, 1] - b[:, 1]
        local = np.column_stack([dx * c + dy * s, -dx * s + dy * c, v[:, 2] - b[:, 2]])
        side = 1e-4 if cfg.labels.mirrors == "include" else 0.2
        assert (np.abs(local[:, 0]) <= b[:, 3] / 2 + 1e-4).all()
        assert (np.abs(local[:, 1]) <= b[:, 4] / 2 + side).all()
        assert (np.abs(local[:, 2]) <= b[:, 5] / 2 + 1e-4).all()
        for k in np.unique(owner_of_vertex):  # and tight: the mesh spans its box's length and height
            mine = local[owner_of_vertex == k]
            np.testing.assert_allclose(np.ptp(mine[:, [0, 2]], axis=0), scene.boxes[k, [3, 5]], atol=0.01)


def test_meshes_without_the_ray_tracer_is_one_clear_error(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "embreex", None)  # as if it were not installed
    cfg = replace(load_domain("nuscenes"), vehicles=VehicleConfig(model="meshes"))
    scene = generate_scene(cfg, frame_rng(0, 0))
    with pytest.raises(InputError, match=r"pip install 'cornerpoint3d\[sim3\]'") as err:
        simulate_scene(cfg, scene, frame_rng(0, 1))
    assert "\n" not in str(err.value)
    spec = tmp_path / "mine.yaml"
    spec.write_text("scene:\n  objects:\n    Car: {shape: car}\nvehicles:\n  model: meshes\n")
    with pytest.raises(InputError, match="vehicles.model: meshes needs the Embree ray tracer") as err:
        generate(str(spec), tmp_path / "out", frames=1, seed=0, progress=False)
    assert str(spec) in str(err.value) and not (tmp_path / "out").exists()  # refused before any file


def test_config_replace_keeps_the_dataclass():
    cfg = load_domain("kitti")
    meshes = replace(cfg, vehicles=dataclasses.replace(cfg.vehicles, model="meshes"))
    assert isinstance(meshes, DomainConfig) and meshes.to_dict()["vehicles"]["model"] == "meshes"


@pytest.mark.parametrize("case, n_vertices, n_faces, materials, face_sum, weighted", [
    (("sedan", 4.6, 1.85, 1.5, None, 0.11), 518, 1004, [698, 58, 192, 44, 12], 762358, 307544.108937),
    (("truck", 9.5, 2.5, 3.4, None, 0.2), 610, 1180, [794, 46, 288, 40, 12], 1054846, 739930.679905),
    (("bus", 12.0, 2.9, 3.3, 0.4, 0.0), 552, 1080, [728, 100, 192, 48, 12], 880324, 748236.183995),
    (("van", 5.1, 2.0, 2.1, 0.2, 0.0), 452, 880, [600, 36, 192, 40, 12], 586024, 275771.531149),
    (("hatchback", 1.0, 0.6, 0.5, None, 0.0), 494, 968, [622, 66, 192, 88, 0], 707764, 85099.131708)])
def test_meshes_keep_the_arrays_of_the_numpy_construction(case, n_vertices, n_faces, materials, face_sum, weighted):
    """The construction's arrays stay what they are (figures pinned when the drawn-in ends and
    sills were added; counts, materials and topology are those of the first numpy construction):
    counts, materials, topology and an index-weighted vertex sum."""
    m = vehicle_mesh(*case)
    assert (len(m.vertices), len(m.faces)) == (n_vertices, n_faces)
    assert np.bincount(m.material, minlength=len(MATERIALS)).tolist() == materials
    assert int(m.faces.sum()) == face_sum
    w = np.arange(1, len(m.vertices) + 1)[:, None] * np.array([1.0, 2.0, 3.0])
    assert float((m.vertices * w).sum()) == pytest.approx(weighted, abs=1e-5)


@pytest.mark.parametrize("family", ["sedan", "suv", "van"])
def test_ends_meet_the_box_only_at_the_bumper_line_and_sides_at_the_shoulder(family):
    """A real body is not its box: the end faces slope back above and below the bumper line,
    the sill lies inside the shoulder (``Family.nose``, ``undercut``, ``sill_tuck``)."""
    fam = FAMILIES[family]
    l, w, h = TYPICAL[family]
    v = vehicle_mesh(family, l, w, h).vertices
    body = v[np.abs(v[:, 1]) > 0.05]  # ignore nothing on the centre line: every body vertex has |y| > 0
    front = body[body[:, 0] > l / 2 - 1e-9]
    bumper = fam.lights[0] * fam.belt * h  # the light band's bottom
    np.testing.assert_allclose(front[:, 2], bumper, atol=1e-9)  # only the bumper line reaches +l/2
    rear = body[body[:, 0] < -l / 2 + 1e-9]
    np.testing.assert_allclose(rear[:, 2], bumper, atol=1e-9)
    above = v[v[:, 2] > bumper + 0.05]
    assert np.abs(above[:, 0]).max() < l / 2 - 0.01  # above the bumper line every end lies back
    if family == "sedan":  # the bonnet's front edge (the end face's top, 0.5 h): nose behind
        edge = v[np.isclose(v[:, 2], fam.top[0][1] * h) & (v[:, 0] > 0)]
        assert edge[:, 0].max() == pytest.approx(l / 2 - fam.nose[0])
    # the sides: full width at the shoulder only, the sill tucked in
    mid = v[np.abs(v[:, 0]) < 0.2 * l]
    sill = mid[mid[:, 2] < bumper - 0.05]
    sill = sill[np.abs(sill[:, 1]) > w / 2 - 0.3]  # the body's sill, not the wheels or interior
    assert np.abs(sill[:, 1]).max() <= w / 2 - fam.sill_tuck + 1e-9
    assert np.abs(mid[:, 1]).max() == pytest.approx(w / 2)
