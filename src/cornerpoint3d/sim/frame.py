"""One simulated LiDAR frame: scene -> ray cast -> sensor effects -> points and object statistics.

Sensor effects, applied to the first hit of every ray:

- returns beyond ``max_range`` or closer than ``min_range`` are absent;
- a return is lost with probability
  ``dropout + dropout_dark * (1 - reflectivity) * min(1, (range / dark_range)^2)``: the return
  power falls as reflectivity / range^2, so dark paint, tyres and glass fade out with range;
- range noise: Gaussian, ``range_noise_std``; ground returns also get a Gaussian
  height noise ``ground_roughness`` (asphalt texture, small debris);
- intensity in [0, 1]: ``reflectivity * (f + (1 - f) |cos incidence|)`` (``f`` =
  ``reflectivity.angle_floor``, 0.35), times ``exp(-range / intensity_range_decay)`` when that
  is set, plus Gaussian noise, clipped. Grazing ground returns are therefore darker than a car
  side facing the sensor; with ``reflectivity.object_angle`` = ``(g, p)`` the labelled objects'
  factor is ``g + (1 - g) |cos|^p`` instead (glossy paint). The structures' reflectivity is scaled by ``reflectivity.structures``
  and, with ``reflectivity.ground_texture`` > 0, each ground return's by a log-normal factor of
  that sigma (worn asphalt, markings, gravel), and with ``reflectivity.object_dark`` > 0 that
share of the objects' returns is on dark trim (x 0.1), both drawn after the sensor noise;
  with ``reflectivity.ghosts`` > 0, that many (Poisson mean) ground returns of the lowest beams
  become multipath ghosts below the road (:mod:`cornerpoint3d.sim.multipath`), drawn last.

The azimuth of the first firing is a random phase of one step, so the rings
do not hit the same places in every frame.

With vehicle meshes (``scene.meshes``, ``vehicles.model: meshes``) the vehicles' hits come
from :func:`cornerpoint3d.sim.mesh_raycast.cast_meshes` (a ray keeps the nearer of its two
first hits; a vehicle surface's reflectivity is the paint's times its material's factor, and
a return a surface drops is lost), with the draws of the materials from a generator spawned
from the frame's; the sensor effects and their draws are the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cornerpoint3d.sim.config import DomainConfig
from cornerpoint3d.sim.layout import generate_scene
from cornerpoint3d.sim.mesh_raycast import cast_meshes
from cornerpoint3d.sim.multipath import add_ghosts, lowest_beams
from cornerpoint3d.sim.points import kept_points, pack_points, ray_returns
from cornerpoint3d.sim.raycast import GROUND_HIT, cast, unoccluded_counts
from cornerpoint3d.sim.scene import Scene
from cornerpoint3d.sim.vehicle_mesh import MATERIALS


@dataclass
class SimFrame:
    """A frame in the domain's points frame.

    Attributes:
        points: ``(N, 4)`` float32 ``(x, y, z, intensity)``.
        boxes: ``(M, 7)`` tight object boxes ``(x, y, z, l, w, h, yaw)``.
        names: ``(M,)`` class names.
        num_points: ``(M,)`` returns on each object (after dropout).
        visible_fraction: ``(M,)`` first-hit rays on the object / rays it would receive alone
            (0 when it would receive none), before dropout.
        unoccluded_rays: ``(M,)`` rays that would hit the object if it stood alone.
        point_owner: ``(N,)`` index of the object each point lies on, -1 for the ground and structures.
        sensor_position: ``(3,)`` the sensor origin in the points frame.
    """

    points: np.ndarray
    boxes: np.ndarray
    names: np.ndarray
    num_points: np.ndarray
    visible_fraction: np.ndarray
    unoccluded_rays: np.ndarray
    point_owner: np.ndarray
    sensor_position: np.ndarray


def simulate_scene(cfg: DomainConfig, scene: Scene, rng: np.random.Generator) -> SimFrame:
    """Ray cast ``scene`` with the domain's sensor."""
    sensor = cfg.sensor
    h = sensor.mount_height
    n_az = sensor.azimuth_steps
    az = -np.pi + (np.arange(n_az) + rng.random()) * (2 * np.pi / n_az)
    el = np.radians(sensor.elevations_deg())
    prims = scene.primitives
    mesh_rng = rng.spawn(1)[0] if scene.meshes is not None else None
    t, hit, cosi = cast(prims, scene.ground.packed(), az, el, h, sensor.max_range)

    t, hit, cosi = t.ravel(), hit.ravel(), cosi.ravel()
    model = cfg.reflectivity
    refl_prims = prims.reflectivity
    if model.structures != 1.0:
        refl_prims = np.where(prims.owner < 0, np.clip(refl_prims * model.structures, 0.0, 1.0), refl_prims)
    refl_all = np.concatenate([refl_prims, [scene.ground.reflectivity]])
    owner_all = np.concatenate([prims.owner, [-1]])
    n_obj = len(scene.boxes)
    lost, alone_meshes = None, np.zeros(n_obj, dtype=np.int64)
    if scene.meshes is not None:
        t, hit, cosi, lost, refl_all, owner_all, alone_meshes = _with_meshes(
            cfg, scene, az, el, (t, hit, cosi), refl_all, owner_all, mesh_rng)
    # Dark surfaces fade out with range (the return power falls as reflectivity / range^2).
    refl, ray_owner, keep = ray_returns(t, hit, rng.random(len(t)), refl_all, owner_all, len(prims),
                                        sensor.min_range, sensor.dropout, sensor.dropout_dark, sensor.dark_range,
                                        np.zeros(0, bool) if lost is None else lost)
    first_hits = np.bincount(ray_owner[ray_owner >= 0], minlength=n_obj)[:n_obj]
    idx = np.flatnonzero(keep)
    range_noise = rng.normal(0.0, sensor.range_noise_std, len(idx))
    on_ground = hit[idx] == GROUND_HIT
    rough = np.zeros(0)
    if scene.ground.roughness > 0:
        rough = rng.normal(0.0, scene.ground.roughness, int(on_ground.sum()))
    r, xyz = kept_points(t, idx, range_noise, az, el, h, on_ground, rough)
    kept_owner = ray_owner[idx]
    on_object = kept_owner >= 0
    inten = refl[idx] * model.angle_factor(cosi[idx], on_object)
    if sensor.intensity_range_decay > 0:
        inten = inten * np.exp(-r / sensor.intensity_range_decay)
    noise = rng.normal(0.0, sensor.intensity_noise_std, len(idx))
    if model.ground_texture > 0:
        texture = rng.standard_normal(int(on_ground.sum()), dtype=np.float32) * np.float32(model.ground_texture)
        inten[on_ground] *= np.exp(np.minimum(texture, np.float32(6.9)))  # log-normal, at most x 1e3
    if model.object_dark > 0:
        dark = np.flatnonzero(on_object)[rng.random(int(on_object.sum())) < model.object_dark]
        inten[dark] *= model.DARK_TRIM
    if model.ghosts > 0:
        a, e = az[idx // len(el)], el[idx % len(el)]
        add_ghosts(xyz, inten, r, a, e, on_ground & lowest_beams(e, el), h, model.ghosts, rng)

    num_points = np.bincount(kept_owner[kept_owner >= 0], minlength=n_obj)[:n_obj]
    alone = unoccluded_counts(prims, n_obj, az, el, h, sensor.min_range, sensor.max_range)
    alone = alone + alone_meshes
    visible = np.where(alone > 0, first_hits / np.maximum(alone, 1), 0.0)

    offset = np.asarray(sensor.position_in_points_frame, dtype=np.float64) - np.array([0.0, 0.0, h])
    points = pack_points(xyz, inten, noise, offset)
    boxes = scene.boxes.copy()
    boxes[:, :3] += offset
    return SimFrame(points=points, boxes=boxes, names=scene.names.copy(), num_points=num_points,
                    visible_fraction=np.clip(visible, 0.0, 1.0), unoccluded_rays=alone,
                    point_owner=kept_owner.astype(np.int32),
                    sensor_position=np.asarray(sensor.position_in_points_frame, dtype=np.float64))


def _with_meshes(cfg: DomainConfig, scene: Scene, az: np.ndarray, el: np.ndarray, hits: tuple,
                 refl_all: np.ndarray, owner_all: np.ndarray, rng: np.random.Generator) -> tuple:
    """The box caster's ``hits`` (flattened; range -1 where none) merged with the vehicle meshes'
    in place (see the module docstring): hit indices past the ground's are surfaces, ``len(prims) + 1 + surface``."""
    t, hit, cosi = hits
    meshes = scene.meshes
    sensor = cfg.sensor
    m = cast_meshes(meshes, cfg.vehicles, az, el, sensor.mount_height, t, sensor.min_range, sensor.max_range, rng)
    m.merge_into(t, hit, cosi, len(refl_all))
    factor = np.array([cfg.vehicles.material(name).reflectivity for name in MATERIALS])
    surface_refl = np.clip(meshes.surface_reflectivity * np.tile(factor, len(meshes)), 0.0, 1.0)
    alone = np.zeros(len(scene.boxes), dtype=np.int64)
    np.add.at(alone, meshes.surface_owner[::len(MATERIALS)], m.alone)
    return (t, hit, cosi, m.lost, np.concatenate([refl_all, surface_refl]),
            np.concatenate([owner_all, meshes.surface_owner]), alone)


def simulate_frame(cfg: DomainConfig, rng: np.random.Generator) -> SimFrame:
    """Sample a scene and ray cast it (all randomness from ``rng``)."""
    scene = generate_scene(cfg, rng)
    return simulate_scene(cfg, scene, rng)


def frame_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of frame ``index``: independent of the other frames and of the worker count."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(index)])))
