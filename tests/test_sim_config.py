"""Domain YAML files: presets load, bad fields are ConfigErrors naming file and key, custom domains run."""

import textwrap

import numpy as np
import pytest
import yaml

from cornerpoint3d.errors import ConfigError, InputError
from cornerpoint3d.sim.config import PRESET_NAMES, load_domain, preset_path
from cornerpoint3d.sim.frame import frame_rng, simulate_frame

CUSTOM = textwrap.dedent("""\
    name: tiny16
    sensor:
      elevation_deg: [5.0, 2.0, 0.0, -2.0, -4.0, -6.0, -8.0, -10.0, -12.0, -14.0, -16.0, -18.0, -20.0, -22.0, -24.0, -26.0]
      azimuth_steps: 512
      mount_height: 1.5
      max_range: 60.0
    scene:
      objects:
        Car: {shape: car, size_mean: [4.0, 1.8, 1.5], size_std: [0.2, 0.1, 0.1], count_mean: 6.0}
        Truck: {shape: truck, size_mean: [8.0, 2.5, 3.0], size_std: [1.0, 0.1, 0.2], count_mean: 1.0}
""")


@pytest.mark.parametrize("name, classes", [
    ("kitti", ["Car", "Van", "Truck", "Pedestrian", "Cyclist"]),        # KITTI's own taxonomy
    ("nuscenes", ["car", "truck", "bus", "pedestrian", "bicycle"]),     # nuScenes detection names
    ("waymo", ["Vehicle", "Pedestrian", "Cyclist"]),                    # Waymo's three classes
])
def test_presets_load(name, classes):
    cfg = load_domain(name)
    assert cfg.name == name and cfg.class_names == classes


def test_preset_facts():
    k, n, w = (load_domain(x) for x in PRESET_NAMES)
    assert k.sensor.beams == 64 and n.sensor.beams == 32 and w.sensor.beams == 64
    assert k.sensor.mount_height == 1.73 and n.sensor.mount_height == 1.84
    assert w.sensor.elevations_deg()[0] == 2.4 and w.sensor.elevations_deg()[-1] == -17.6 and w.sensor.max_range == 75
    assert n.sensor.elevations_deg()[0] == pytest.approx(10.67) and n.sensor.elevations_deg()[-1] == pytest.approx(-30.67)
    assert k.labels.fov_only and not n.labels.fov_only and not w.labels.fov_only
    assert k.ground_z == pytest.approx(-1.73) and w.ground_z == pytest.approx(0.0)
    assert w.labels.mirrors == "include" and n.labels.mirrors == "exclude" and k.labels.mirrors == "exclude"
    np.testing.assert_allclose(w.size_stats()["Vehicle"]["mean"], [4.80, 2.10, 1.78], atol=0.03)
    np.testing.assert_allclose(n.size_stats()["car"]["mean"], [4.63, 1.96, 1.74], atol=0.03)
    np.testing.assert_allclose(k.size_stats()["Car"]["mean"], [3.88, 1.63, 1.53], atol=0.01)


def test_custom_yaml_domain(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(CUSTOM)
    cfg = load_domain(str(path))
    assert cfg.sensor.beams == 16 and cfg.class_names == ["Car", "Truck"]
    frame = simulate_frame(cfg, frame_rng(0, 0))
    assert 1000 < len(frame.points) <= 16 * 512
    assert set(frame.names) <= {"Car", "Truck"}


@pytest.mark.parametrize("edit,key", [
    (lambda d: d["sensor"].update(bogus=1), "sensor.bogus"),
    (lambda d: d["sensor"].update(azimuth_steps="many"), "sensor.azimuth_steps"),
    (lambda d: d["scene"]["objects"]["Car"].update(shape="boat"), "scene.objects.Car.shape"),
    (lambda d: d["scene"]["objects"]["Car"].update(size_mean=[4.0, 1.8]), "scene.objects.Car.size_mean"),
    (lambda d: d["sensor"].update(dropout=1.5), "sensor"),
    (lambda d: d.update(points_frame="moon"), "points_frame"),
])
def test_bad_fields_name_file_and_key(tmp_path, edit, key):
    data = yaml.safe_load(CUSTOM)
    edit(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_domain(str(path))
    assert str(path) in str(e.value) and f"'{key}" in str(e.value)


def test_not_yaml_and_unknown_names(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("sensor: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_domain(str(bad))
    with pytest.raises(InputError, match="unknown domain 'argoverse'"):
        load_domain("argoverse")
    with pytest.raises(InputError, match="not found"):
        load_domain(str(tmp_path / "missing.yaml"))
    assert preset_path("kitti").is_file()
