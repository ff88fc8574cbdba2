"""Domain configuration: the sensor, the scene statistics and the label rules of one simulated domain.

A domain is a YAML file read with ``yaml.safe_load`` into :class:`DomainConfig`
through :mod:`cornerpoint3d.config_schema` (an unknown key, a wrong type or a bad
value is a :class:`~cornerpoint3d.errors.ConfigError` naming the file and the
dotted key). The three built-in domains live in ``sim/presets/{kitti,nuscenes,waymo}.yaml``;
``--domain`` takes one of those names or the path of a YAML file of your own.
Omitted keys take the defaults below. All lengths are metres, angles degrees.

YAML fields::

    name: str                       # written to domain.json
    eval_protocol: kitti | overall  # which evaluation the domain is meant for
    z_shift: float                  # ST3D data-integration shift (ground -> about z = 0)
    sensor:
      elevation_deg: [float, ...]   # explicit beam elevations (top first), or
      elevation_blocks:             # blocks of evenly spaced beams: [count, top_deg, bottom_deg]
        - [32, 2.0, -8.33]
      azimuth_steps: int            # firings per revolution (full 360 deg ring)
      mount_height: float           # sensor height above the ground below it
      max_range: float              # no return beyond this
      min_range: float              # returns closer than this are dropped (ego body / blind zone)
      range_noise_std: float        # Gaussian range noise, 1 sigma
      dropout: float                # probability that a return is lost (0..1)
      dropout_dark: float           # extra loss on dark, far surfaces:
      dark_range: float             #   p += dropout_dark * (1 - reflectivity) * min(1, (range / dark_range)^2)
      intensity_noise_std: float    # additive noise of the intensity in [0, 1]
      intensity_range_decay: float  # intensity *= exp(-range / decay); 0 disables
      position_in_points_frame: [x, y, z]  # the sensor origin in the written points frame
    points_frame: sensor | vehicle_ground   # written into domain.json (data/domain.py)
    camera: kitti | pseudo          # realistic KITTI calib (labels in its FOV) or the pseudo camera
    labels:
      fov_only: bool                # label only objects in the camera image
      max_range: float              # no label beyond this horizontal distance from the sensor
      min_points: int               # drop objects with fewer LiDAR points ...
      keep_unseen_within: float     # ... unless closer than this (camera annotators; 0 = never)
      dontcare: bool                # add DontCare rows for dropped, far objects inside the image
      mirrors: exclude | include    # vehicle label width without (nuScenes, KITTI) or with (Waymo)
                                    # the side mirrors; the ray-cast geometry always has them
    scene:
      extent: float                 # objects and structures are placed up to this distance
      road_width: [mean, std]       # carriageway width
      sidewalk_width: [min, max]
      cross_street_prob: float      # chance of a perpendicular street ahead or behind
      building_prob: float          # chance that a road-side slot holds a building (else open/vegetation)
      building_setback: [min, max]  # building face distance behind the sidewalk
      building_height: [min, max]
      wall_prob: float              # chance that an empty road-side slot holds a wall/fence
      background_prob: float        # chance that an empty slot has a tree line or far building behind it
      street_end_prob: float        # chance that a street is closed by a building at the scene's edge
      poles_per_100m: float
      trees_per_100m: float
      bushes_per_100m: float
      ground_slope_std_deg: float   # per-frame ground tilt, 1 sigma (two axes)
      ground_undulation: float      # amplitude of slow ground waves (m)
      ground_roughness: float       # per-point ground height noise, 1 sigma (m)
      objects:                      # one entry per object type (several may share a label)
        sedan:
          label: str                # class name written in the labels (default: the entry's key)
          shape: car | van | truck | pedestrian | cyclist
          size_mean: [l, w, h]      # of the *label* box, in the dataset's convention
          size_std: [l, w, h]
          count_mean: float         # Poisson mean of instances per frame (whole ring)
          parked_fraction: float    # share placed in parked rows (vehicles) ...
          reflectivity: [min, max]  # paint / clothing reflectivity range
    vehicles:                       # how cars, vans and trucks are ray cast (opt-in meshes)
      model: boxes | meshes         # unions of boxes (default) or triangle meshes (sim.vehicle_mesh)
      corner_radius_scale: [min, max]   # meshes: plan-view corner radius x the family's, per vehicle
      families:                     # meshes: family weights per object entry key or shape
        car: {sedan: 0.5, hatchback: 0.3, suv: 0.2}
      materials:                    # meshes: per surface (body, glass, wheel, light, interior), over the defaults
        glass: {drop: 0.45, transmit: 0.45, reflectivity: 0.45}

    scenery: ...                    # opt-in detailed scenery, see sim/config_scenery.py
    reflectivity: ...               # the reflectivity model, see sim/config_scenery.py

With ``vehicles.model: meshes`` (it needs the ray tracer: ``pip install 'cornerpoint3d[sim3]'``)
every car, van and truck is a triangle mesh of a family (:data:`vehicle_mesh.FAMILIES`): the
entry's key in ``vehicles.families`` picks the weights, else an entry whose key names a family
(``suv``, ``pickup``, ``bus`` ...) is that family, else its shape's weights
(:data:`DEFAULT_FAMILIES`, or ``vehicles.families[shape]``). A return on a surface is lost with
probability ``drop``; with probability ``transmit`` the ray goes through it (glass) and on to
what lies behind; the surface's reflectivity is the paint's times ``reflectivity``. The
layout, the sizes and the labels are those of ``boxes`` for the same seed.

The one required key is ``scene.objects`` (at least one entry); a ``sensor``
section, when given, must have exactly one of ``elevation_deg`` and
``elevation_blocks`` (without it the sensor is 32 beams +10..-30 deg); every other
key has the default of the dataclasses below. A labelled class may be a mixture of object
types: Waymo's ``Vehicle`` is cars, SUVs, vans, pick-ups, trucks, buses and
motorcycles, each an entry with ``label: Vehicle``; its size distribution is the
count-weighted mixture (:meth:`DomainConfig.size_stats`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Dict, List, Literal, Optional, Tuple, Union

import numpy as np

from cornerpoint3d.config_schema import load_yaml, section, to_dict
from cornerpoint3d.errors import InputError
from cornerpoint3d.sim.config_scenery import ReflectivityConfig, SceneryConfig
from cornerpoint3d.sim.vehicle_mesh import FAMILIES, MATERIALS

PRESET_NAMES = ("kitti", "nuscenes", "waymo")
SHAPES = ("car", "van", "truck", "pedestrian", "cyclist")


def _check_range(name: str, pair: Tuple[float, float], lo: float = 0.0) -> None:
    if pair[0] < lo or pair[1] < pair[0]:
        raise ValueError(f"{name} must be [min, max] with {lo} <= min <= max, got {list(pair)}")


@dataclass
class SensorConfig:
    """A spinning LiDAR (see the module docstring for the YAML fields)."""

    elevation_deg: Optional[List[float]] = None
    elevation_blocks: List[Tuple[int, float, float]] = field(default_factory=list)
    azimuth_steps: int = 2048
    mount_height: float = 1.73
    max_range: float = 120.0
    min_range: float = 2.5
    range_noise_std: float = 0.02
    dropout: float = 0.02
    dropout_dark: float = 0.1
    dark_range: float = 100.0
    intensity_noise_std: float = 0.03
    intensity_range_decay: float = 0.0
    position_in_points_frame: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.elevation_deg is None and not self.elevation_blocks:
            raise ValueError("give 'elevation_deg' or 'elevation_blocks'")
        if self.elevation_deg is not None and self.elevation_blocks:
            raise ValueError("give either 'elevation_deg' or 'elevation_blocks', not both")
        for i, (n, top, bottom) in enumerate(self.elevation_blocks):
            if n < 1 or top < bottom:
                raise ValueError(f"elevation_blocks[{i}] must be [count >= 1, top, bottom <= top]")
        elev = self.elevations_deg()
        if np.any(np.abs(elev) >= 89.0):
            raise ValueError("beam elevations must lie within (-89, 89) degrees")
        if self.azimuth_steps < 8:
            raise ValueError("azimuth_steps must be >= 8")
        if self.mount_height <= 0 or self.max_range <= 0 or not 0 <= self.min_range < self.max_range:
            raise ValueError("need mount_height > 0, max_range > 0 and 0 <= min_range < max_range")
        if not 0 <= self.dropout < 1 or not 0 <= self.dropout_dark < 1:
            raise ValueError("dropout and dropout_dark must lie in [0, 1)")
        if self.dark_range <= 0:
            raise ValueError("dark_range must be > 0")
        if self.range_noise_std < 0 or self.intensity_noise_std < 0 or self.intensity_range_decay < 0:
            raise ValueError("noise levels and intensity_range_decay must be >= 0")

    def elevations_deg(self) -> np.ndarray:
        """Beam elevations ``(B,)`` in degrees, top beam first."""
        if self.elevation_deg is not None:
            return np.sort(np.asarray(self.elevation_deg, dtype=np.float64))[::-1].copy()
        parts = [np.linspace(top, bottom, n) for n, top, bottom in self.elevation_blocks]
        return np.sort(np.concatenate(parts))[::-1].copy()

    @property
    def beams(self) -> int:
        return int(len(self.elevations_deg()))


@dataclass
class LabelConfig:
    fov_only: bool = False
    max_range: float = 80.0
    min_points: int = 1
    keep_unseen_within: float = 0.0
    dontcare: bool = False
    mirrors: Literal["exclude", "include"] = "exclude"

    def __post_init__(self) -> None:
        if self.max_range <= 0 or self.min_points < 0 or self.keep_unseen_within < 0:
            raise ValueError("need max_range > 0, min_points >= 0, keep_unseen_within >= 0")


@dataclass
class ObjectClassConfig:
    label: Optional[str] = None
    shape: Literal["car", "van", "truck", "pedestrian", "cyclist"] = "car"
    size_mean: Tuple[float, float, float] = (3.9, 1.6, 1.5)
    size_std: Tuple[float, float, float] = (0.4, 0.1, 0.1)
    count_mean: float = 5.0
    parked_fraction: float = 0.5
    reflectivity: Tuple[float, float] = (0.05, 0.6)

    def __post_init__(self) -> None:
        if self.label is not None and (not self.label or any(c.isspace() for c in self.label)):
            raise ValueError(f"label must be a non-empty name without white space, got {self.label!r}")
        if min(self.size_mean) <= 0 or min(self.size_std) < 0:
            raise ValueError("size_mean must be > 0 and size_std >= 0")
        if self.count_mean < 0 or not 0 <= self.parked_fraction <= 1:
            raise ValueError("need count_mean >= 0 and 0 <= parked_fraction <= 1")
        _check_range("reflectivity", self.reflectivity)


@dataclass
class SceneConfig:
    extent: float = 80.0
    road_width: Tuple[float, float] = (8.0, 1.5)
    sidewalk_width: Tuple[float, float] = (1.5, 4.0)
    cross_street_prob: float = 0.3
    building_prob: float = 0.6
    building_setback: Tuple[float, float] = (0.5, 8.0)
    building_height: Tuple[float, float] = (4.0, 15.0)
    wall_prob: float = 0.4
    background_prob: float = 0.7
    street_end_prob: float = 0.7
    poles_per_100m: float = 6.0
    trees_per_100m: float = 6.0
    bushes_per_100m: float = 4.0
    ground_slope_std_deg: float = 0.8
    ground_undulation: float = 0.05
    ground_roughness: float = 0.015
    objects: Dict[str, ObjectClassConfig] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.extent <= 5:
            raise ValueError("extent must be > 5 m")
        if self.road_width[0] <= 2 or self.road_width[1] < 0:
            raise ValueError("road_width must be [mean > 2, std >= 0]")
        _check_range("sidewalk_width", self.sidewalk_width)
        _check_range("building_setback", self.building_setback)
        _check_range("building_height", self.building_height, lo=0.5)
        for name in ("cross_street_prob", "building_prob", "wall_prob", "background_prob", "street_end_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must lie in [0, 1]")
        for name in ("poles_per_100m", "trees_per_100m", "bushes_per_100m", "ground_slope_std_deg",
                     "ground_undulation", "ground_roughness"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")


@dataclass
class MaterialConfig:
    """What a vehicle surface does to a return (``vehicles.materials``; meshes only)."""

    drop: float = 0.0
    transmit: float = 0.0
    reflectivity: float = 1.0

    def __post_init__(self) -> None:
        if self.drop < 0 or self.transmit < 0 or self.drop + self.transmit > 1:
            raise ValueError("need drop >= 0, transmit >= 0 and drop + transmit <= 1")
        if self.reflectivity < 0:
            raise ValueError("reflectivity must be >= 0")


#: The surfaces of a vehicle mesh. Glass: a 905 nm beam mostly passes through a car window
#: (returns from the interior or what lies behind) or is lost, the rest is a weak return; tyres
#: are dark and often return nothing; light covers hold retro-reflectors behind clear plastic
#: that loses a third of the returns; seats and trim are dark and behind tinted glass. The
#: factors of the box model's cabin (0.45) and tyres (0.15) are kept (``sim/shapes.py``). The
#: drop and transmit shares are those that match real KITTI cars' upper share (0.27 of their
#: points above 0.6 h), upper face coverage and corner fill (``benchmarks/sim_realism.py``,
#: docs/simulator.md).
DEFAULT_MATERIALS: Dict[str, MaterialConfig] = {
    "body": MaterialConfig(),
    "glass": MaterialConfig(drop=0.45, transmit=0.45, reflectivity=0.45),
    "wheel": MaterialConfig(drop=0.4, reflectivity=0.15),
    "light": MaterialConfig(drop=0.35, reflectivity=1.5),
    "interior": MaterialConfig(drop=0.6, reflectivity=0.3),
}

#: Family weights of the vehicle shapes (an entry whose key names a family is that family).
DEFAULT_FAMILIES: Dict[str, Dict[str, float]] = {
    "car": {"sedan": 0.5, "hatchback": 0.3, "suv": 0.2}, "van": {"van": 1.0}, "truck": {"truck": 1.0},
}
VEHICLE_SHAPES = tuple(DEFAULT_FAMILIES)


@dataclass
class VehicleConfig:
    """How vehicles are ray cast: ``boxes`` (``sim.shapes``) or ``meshes`` (``sim.vehicle_mesh``)."""

    model: Literal["boxes", "meshes"] = "boxes"
    corner_radius_scale: Tuple[float, float] = (0.8, 1.2)
    families: Dict[str, Dict[str, float]] = field(default_factory=dict)
    materials: Dict[str, MaterialConfig] = section(lambda: dict(DEFAULT_MATERIALS))

    def __post_init__(self) -> None:
        _check_range("corner_radius_scale", self.corner_radius_scale)
        for key, weights in self.families.items():
            unknown = sorted(set(weights) - set(FAMILIES))
            if unknown:
                raise ValueError(f"families.{key}: unknown family {unknown[0]!r} (known: {', '.join(FAMILIES)})")
            if min(weights.values(), default=0.0) < 0 or sum(weights.values()) <= 0:
                raise ValueError(f"families.{key}: weights must be >= 0 with a positive sum")
        unknown = sorted(set(self.materials) - set(MATERIALS))
        if unknown:
            raise ValueError(f"materials: unknown material {unknown[0]!r} (known: {', '.join(MATERIALS)})")

    def families_of(self, key: str, shape: str) -> Dict[str, float]:
        """Family weights of object entry ``key`` of ``shape`` (see the module docstring)."""
        if key in self.families:
            return self.families[key]
        if key.lower() in FAMILIES:
            return {key.lower(): 1.0}
        return self.families.get(shape, DEFAULT_FAMILIES[shape])

    def material(self, name: str) -> MaterialConfig:
        return self.materials.get(name, DEFAULT_MATERIALS[name])


@dataclass
class DomainConfig:
    name: str = "custom"
    eval_protocol: Literal["kitti", "overall"] = "overall"
    z_shift: float = 0.0
    points_frame: Literal["sensor", "vehicle_ground"] = "sensor"
    camera: Literal["kitti", "pseudo"] = "pseudo"
    sensor: SensorConfig = field(default_factory=lambda: SensorConfig(elevation_blocks=[(32, 10.0, -30.0)]))
    labels: LabelConfig = field(default_factory=LabelConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    vehicles: VehicleConfig = field(default_factory=VehicleConfig)
    scenery: SceneryConfig = field(default_factory=SceneryConfig)
    reflectivity: ReflectivityConfig = field(default_factory=ReflectivityConfig)

    def __post_init__(self) -> None:
        if not self.name or any(c in self.name for c in "/\\\n"):
            raise ValueError("name must be a non-empty single-line string without slashes")
        if self.labels.fov_only and self.camera != "kitti":
            raise ValueError("labels.fov_only needs camera: kitti (the pseudo camera has no image)")
        if not self.scene.objects:
            raise ValueError("scene.objects must name at least one class")

    # ------------------------------------------------------------ derived
    @property
    def class_names(self) -> List[str]:
        """The label names, in order of first appearance among the object entries."""
        return list(dict.fromkeys(self.label_of(key) for key in self.scene.objects))

    def label_of(self, key: str) -> str:
        """The label name of object entry ``key``."""
        return self.scene.objects[key].label or key

    @property
    def ground_z(self) -> float:
        """Nominal ground height in the points frame."""
        return float(self.sensor.position_in_points_frame[2] - self.sensor.mount_height)

    def size_stats(self) -> Dict[str, Dict[str, List[float]]]:
        """Per label: mean and std ``(l, w, h)`` of the count-weighted mixture of its object entries.

        Exact moments of the mixture of Gaussians (the sampler's clipping at 0.6 and 1.6
        times the mean is ignored); the label rules (points, range, FOV) shift them a little.
        """
        out: Dict[str, Dict[str, List[float]]] = {}
        for label in self.class_names:
            entries = [v for k, v in self.scene.objects.items() if self.label_of(k) == label]
            weights = np.array([max(v.count_mean, 0.0) for v in entries], dtype=np.float64)
            weights = weights / weights.sum() if weights.sum() > 0 else np.full(len(entries), 1 / len(entries))
            mu = np.array([v.size_mean for v in entries], dtype=np.float64)
            sd = np.array([v.size_std for v in entries], dtype=np.float64)
            mean = weights @ mu
            var = weights @ (sd ** 2 + mu ** 2) - mean ** 2
            out[label] = {"mean": [round(float(x), 4) for x in mean],
                          "std": [round(float(x), 4) for x in np.sqrt(np.maximum(var, 0.0))]}
        return out

    def to_dict(self) -> dict:
        """Plain data; without ``vehicles``, ``scenery`` or ``reflectivity`` when it is the
        default (the records of version-2 generations stay those of the versions before)."""
        out = to_dict(self)
        for name, default in (("vehicles", VehicleConfig()), ("scenery", SceneryConfig()),
                              ("reflectivity", ReflectivityConfig())):
            if getattr(self, name) == default:
                del out[name]
        return out


def preset_path(name: str) -> Path:
    """Path of a built-in preset YAML file."""
    return Path(str(resources.files("cornerpoint3d.sim") / "presets" / f"{name}.yaml"))


def load_domain(domain: Union[str, Path]) -> DomainConfig:
    """A preset name (``kitti``, ``nuscenes``, ``waymo``) or a YAML file -> :class:`DomainConfig`.

    Raises:
        InputError: unknown name / missing file; ConfigError for a bad YAML field.
    """
    text = str(domain)
    if text in PRESET_NAMES:
        return load_yaml(DomainConfig, preset_path(text))
    path = Path(text)
    if path.suffix.lower() in (".yaml", ".yml"):
        if not path.is_file():
            raise InputError("domain file not found", path)
        return load_yaml(DomainConfig, path)
    raise InputError(f"unknown domain {text!r}: use one of {', '.join(PRESET_NAMES)} or a .yaml file")


def replace(cfg: DomainConfig, **changes) -> DomainConfig:
    """A copy of ``cfg`` with top-level fields replaced (used by tests and benchmarks)."""
    return dataclasses.replace(cfg, **changes)
