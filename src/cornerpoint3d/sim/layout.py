"""Scene generator: streets, road-side structures and objects for one frame (world frame, see ``scene.py``).

The ego vehicle drives in the right lane of a main street whose heading is
jittered by a couple of degrees; with ``cross_street_prob`` a perpendicular
street crosses it ahead or behind. Along every street side, slots of 8-30 m
hold a building (``building_prob``), else a wall or fence (``wall_prob``), else
a hedge; poles and trees stand on the sidewalks; the world ends with the
``extent`` of the scene. Vehicles are parked in rows along the curbs (a new one
joins an existing row with probability 0.6, gap 0.4-2.5 m) or drive in the
lanes, heading along the street (+-180 deg by lane side, a few degrees of
jitter); pedestrians walk on sidewalks or cross the road; cyclists ride near
the curb. Objects never overlap each other, the ego vehicle or poles/trees
(BEV bounding-rectangle rejection, 20 tries, else the object is dropped).
Sizes are drawn for the *label* box in the dataset's convention; vehicles carry
side mirrors, which the label includes or not (``labels.mirrors``): with
``include`` (Waymo) the body is narrower than the label by the two mirrors, with
``exclude`` (nuScenes, KITTI) the body is the label and the mirrors stand out.
Each object is labelled with its entry's ``label`` (several entries may share
one, e.g. every Waymo vehicle is ``Vehicle``).
With ``vehicles.model: meshes`` cars, vans and trucks become triangle meshes
(:mod:`cornerpoint3d.sim.vehicle_mesh`) of the same pose, body size and mirrors; their
family and corner radius come from a generator spawned from the one passed in, so the layout
is that of ``boxes`` for the same seed.
All randomness comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from cornerpoint3d.sim import scenery
from cornerpoint3d.sim.config import VEHICLE_SHAPES, DomainConfig, ObjectClassConfig
from cornerpoint3d.sim.scene import Ground, PrimitiveBuilder, Scene, VehicleMeshBuilder
from cornerpoint3d.sim.shapes import MIRROR_OVERHANG, shape_parts
from cornerpoint3d.sim.vehicle_mesh import default_corner_radius, vehicle_mesh

#: Ego vehicle footprint kept free of objects (world AABB, x_min, x_max, y_min, y_max).
EGO_AABB = (-3.0, 2.5, -1.2, 1.2)
LANE_WIDTH = 3.4


@dataclass
class Street:
    """A straight street: centre line ``origin + s * dir``, ``v`` to the left of it."""

    ox: float
    oy: float
    heading: float
    width: float
    sidewalk: float
    s_min: float
    s_max: float
    gaps: List[Tuple[float, float]] = field(default_factory=list)

    def to_world(self, s: float, v: float) -> Tuple[float, float]:
        c, sn = np.cos(self.heading), np.sin(self.heading)
        return self.ox + s * c - v * sn, self.oy + s * sn + v * c

    def in_gap(self, s0: float, s1: float) -> bool:
        return any(s1 > g0 and s0 < g1 for g0, g1 in self.gaps)

    @property
    def length(self) -> float:
        return self.s_max - self.s_min - sum(g1 - g0 for g0, g1 in self.gaps)


class _Occupancy:
    """World-frame BEV rectangles already taken (conservative AABBs of rotated rectangles)."""

    def __init__(self) -> None:
        self.rects = np.array([EGO_AABB], dtype=np.float64)

    @staticmethod
    def aabb(x: float, y: float, l: float, w: float, yaw: float, margin: float) -> np.ndarray:
        c, s = abs(np.cos(yaw)), abs(np.sin(yaw))
        hx = c * l / 2 + s * w / 2 + margin
        hy = s * l / 2 + c * w / 2 + margin
        return np.array([x - hx, x + hx, y - hy, y + hy])

    def try_take(self, rect: np.ndarray) -> bool:
        r = self.rects
        hit = (rect[0] < r[:, 1]) & (rect[1] > r[:, 0]) & (rect[2] < r[:, 3]) & (rect[3] > r[:, 2])
        if hit.any():
            return False
        self.rects = np.vstack([self.rects, rect[None]])
        return True

    def take_many(self, rects: np.ndarray) -> np.ndarray:
        """Take, in order, each of ``rects`` ``(K, 4)`` that overlaps nothing taken (nor one taken
        before it here), as :meth:`try_take` one by one would; returns the indices taken."""
        r = self.rects
        free = ~((rects[:, None, 0] < r[:, 1]) & (rects[:, None, 1] > r[:, 0]) & (rects[:, None, 2] < r[:, 3])
                 & (rects[:, None, 3] > r[:, 2])).any(axis=1)
        taken: List[int] = []
        for k in np.flatnonzero(free):
            t = rects[taken]
            if not ((rects[k, 0] < t[:, 1]) & (rects[k, 1] > t[:, 0]) & (rects[k, 2] < t[:, 3])
                    & (rects[k, 3] > t[:, 2])).any():
                taken.append(int(k))
        self.rects = np.vstack([self.rects, rects[taken]])
        return np.array(taken, dtype=np.int64)


def _uniform_s(street: Street, rng: np.random.Generator, half: float) -> float:
    """A position along ``street`` away from its gaps (by ``half`` metres)."""
    for _ in range(10):
        s = rng.uniform(street.s_min + half, street.s_max - half)
        if not street.in_gap(s - half, s + half):
            return s
    return s


def make_ground(cfg: DomainConfig, rng: np.random.Generator) -> Ground:
    sc = cfg.scene
    slope = np.tan(np.radians(rng.normal(0.0, sc.ground_slope_std_deg, 2))) if sc.ground_slope_std_deg else np.zeros(2)
    waves = []
    for _ in range(2):
        amp = sc.ground_undulation * rng.uniform(0.3, 1.0)
        k = 2 * np.pi / rng.uniform(15.0, 40.0)
        d = rng.uniform(0, 2 * np.pi)
        waves.append([amp, k * np.cos(d), k * np.sin(d), rng.uniform(0, 2 * np.pi)])
    return Ground(slope_x=float(slope[0]), slope_y=float(slope[1]), waves=np.array(waves),
                  roughness=sc.ground_roughness, reflectivity=float(rng.uniform(*cfg.reflectivity.ground)))


def make_streets(cfg: DomainConfig, rng: np.random.Generator) -> List[Street]:
    sc = cfg.scene
    e = sc.extent
    width = float(np.clip(rng.normal(*sc.road_width), 5.0, 30.0))
    sidewalk = float(rng.uniform(*sc.sidewalk_width))
    heading = float(np.radians(rng.normal(0.0, 2.0)))
    # The ego drives in the middle of the right-most lane: the centre line lies to its left.
    ego_v = -min(width / 2 - LANE_WIDTH / 2, width / 4)
    main = Street(*(-ego_v * np.array([-np.sin(heading), np.cos(heading)])), heading, width, sidewalk, -e, e)
    streets = [main]
    if rng.random() < sc.cross_street_prob:
        s_c = float(rng.choice([-1.0, 1.0]) * rng.uniform(12.0, 0.7 * e))
        w2 = float(np.clip(rng.normal(*sc.road_width), 5.0, 30.0))
        sw2 = float(rng.uniform(*sc.sidewalk_width))
        cx, cy = main.to_world(s_c, 0.0)
        cross = Street(cx, cy, heading + np.pi / 2, w2, sw2, -e, e,
                       gaps=[(-width / 2 - sidewalk, width / 2 + sidewalk)])
        main.gaps.append((s_c - w2 / 2 - sw2, s_c + w2 / 2 + sw2))
        streets.append(cross)
    return streets


def _near_extent(x: float, y: float, e: float) -> bool:
    return x * x + y * y <= e * e


def add_structures(cfg: DomainConfig, streets: List[Street], ground: Ground, builder: PrimitiveBuilder,
                   occupancy: _Occupancy, rng: np.random.Generator,
                   detail: Optional[np.random.Generator] = None) -> None:
    """Buildings, walls, hedges, poles and trees along every street side. With ``detail`` (the
    scenery generator of ``scenery.model: detailed``) facades, foliage and tree lines are those
    of :mod:`cornerpoint3d.sim.scenery`, from the same draws of ``rng``."""
    sc = cfg.scene
    dc = cfg.scenery
    for st in streets:
        for side in (1.0, -1.0):
            s = st.s_min + rng.uniform(0, 5)
            while s < st.s_max:
                seg = rng.uniform(8.0, 30.0)
                s0, s1 = s, min(s + seg, st.s_max)
                s = s1 + rng.uniform(0.0, 5.0)
                if st.in_gap(s0, s1):
                    continue
                mid = (s0 + s1) / 2
                u = rng.random()
                if u < sc.building_prob:
                    depth = rng.uniform(8.0, 20.0)
                    v = side * (st.width / 2 + st.sidewalk + rng.uniform(*sc.building_setback) + depth / 2)
                    hgt = rng.uniform(*sc.building_height)
                    x, y = st.to_world(mid, v)
                    z0 = float(ground.height(x, y)) - 0.5
                    refl = rng.uniform(0.15, 0.6)
                    if detail is not None:
                        scenery.facade(builder, dc, detail, x, y, z0, hgt + 0.5, (s1 - s0) / 2, depth / 2,
                                       st.heading, side, refl)
                    else:
                        builder.add_box(x, y, z0 + (hgt + 0.5) / 2, (s1 - s0) / 2, depth / 2, (hgt + 0.5) / 2,
                                        st.heading, refl)
                elif u < sc.building_prob + (1 - sc.building_prob) * sc.wall_prob:
                    hgt = rng.uniform(0.8, 2.5)
                    v = side * (st.width / 2 + st.sidewalk + 0.15)
                    x, y = st.to_world(mid, v)
                    z0 = float(ground.height(x, y)) - 0.2
                    refl = rng.uniform(0.15, 0.5)
                    if detail is not None:
                        scenery.wall(builder, dc, detail, x, y, z0 + 0.2, hgt, (s1 - s0) / 2, 0.12, st.heading, refl)
                    else:
                        builder.add_box(x, y, z0 + (hgt + 0.2) / 2, (s1 - s0) / 2, 0.12, (hgt + 0.2) / 2,
                                        st.heading, refl)
                else:
                    hgt = rng.uniform(0.6, 1.6)
                    depth = rng.uniform(0.6, 1.5)
                    v = side * (st.width / 2 + st.sidewalk + 0.2 + depth / 2)
                    x, y = st.to_world(mid, v)
                    z0 = float(ground.height(x, y)) - 0.2
                    refl = rng.uniform(0.4, 0.7)
                    if detail is not None:
                        scenery.hedge(builder, dc, detail, x, y, z0 + 0.2, hgt, (s1 - s0) / 2, depth / 2, st.heading,
                                      refl)
                    else:
                        builder.add_box(x, y, z0 + (hgt + 0.2) / 2, (s1 - s0) / 2, depth / 2, (hgt + 0.2) / 2,
                                        st.heading, refl)
                if u >= sc.building_prob and rng.random() < sc.background_prob:
                    # A tree line or a far building behind the open slot catches the upper beams.
                    depth = rng.uniform(4.0, 15.0)
                    v = side * (st.width / 2 + st.sidewalk + rng.uniform(6.0, 30.0) + depth / 2)
                    hgt = rng.uniform(4.0, 14.0)
                    x, y = st.to_world(mid, v)
                    z0 = float(ground.height(x, y)) - 0.5
                    refl = rng.uniform(0.25, 0.7)
                    if detail is not None and detail.random() < dc.tree_line_prob:
                        scenery.tree_line(builder, dc, detail, x, y, z0 + 0.5, hgt, (s1 - s0) / 2 + 2.0, depth / 2,
                                          st.heading, refl)
                    elif detail is not None:
                        scenery.facade(builder, dc, detail, x, y, z0, hgt + 0.5, (s1 - s0) / 2 + 2.0, depth / 2,
                                       st.heading, side, refl)
                    else:
                        builder.add_box(x, y, z0 + (hgt + 0.5) / 2, (s1 - s0) / 2 + 2.0, depth / 2, (hgt + 0.5) / 2,
                                        st.heading, refl)
        for end in (st.s_min, st.s_max):
            if rng.random() < sc.street_end_prob:
                span = st.width + 2 * st.sidewalk + 20.0
                depth = rng.uniform(8.0, 20.0)
                s_mid = end + np.sign(end) * depth / 2
                x, y = st.to_world(s_mid, rng.uniform(-5.0, 5.0))
                hgt = rng.uniform(*sc.building_height)
                z0 = float(ground.height(x, y)) - 0.5
                builder.add_box(x, y, z0 + (hgt + 0.5) / 2, depth / 2, span / 2, (hgt + 0.5) / 2, st.heading,
                                rng.uniform(0.15, 0.6))
        length = st.length
        for _ in range(rng.poisson(sc.poles_per_100m * length / 100.0)):
            side = rng.choice([-1.0, 1.0])
            s = _uniform_s(st, rng, 0.5)
            x, y = st.to_world(s, side * (st.width / 2 + 0.4))
            r = rng.uniform(0.08, 0.2)
            if not _near_extent(x, y, sc.extent) or not occupancy.try_take(_Occupancy.aabb(x, y, 2 * r, 2 * r, 0, 0.1)):
                continue
            z0 = float(ground.height(x, y))
            builder.add_cylinder(x, y, z0 - 0.1, z0 + rng.uniform(3.0, 9.0), r, rng.uniform(0.3, 0.6))
        for _ in range(rng.poisson(sc.trees_per_100m * length / 100.0)):
            side = rng.choice([-1.0, 1.0])
            s = _uniform_s(st, rng, 1.0)
            x, y = st.to_world(s, side * (st.width / 2 + st.sidewalk * rng.uniform(0.4, 0.8)))
            r = rng.uniform(0.12, 0.3)
            if not _near_extent(x, y, sc.extent) or not occupancy.try_take(_Occupancy.aabb(x, y, 2 * r, 2 * r, 0, 0.2)):
                continue
            z0 = float(ground.height(x, y))
            # The crown starts above the sensor and any vehicle, and never reaches over the sensor.
            top = z0 + max(rng.uniform(2.8, 3.8), cfg.sensor.mount_height + 0.8)
            crown = min(rng.uniform(1.2, 3.0), np.hypot(x, y) - 1.0)
            if detail is not None:  # a lower crown (scenery.crown_base), still above the sensor
                top = z0 + max(float(detail.uniform(*dc.crown_base)), cfg.sensor.mount_height + 0.3)
            builder.add_cylinder(x, y, z0 - 0.1, top, r, rng.uniform(0.2, 0.45))
            if crown > 0.5:
                crown_top, refl = top + rng.uniform(2.0, 5.0), rng.uniform(0.4, 0.75)
                if detail is not None:
                    scenery.crown(builder, dc, detail, x, y, top - 0.5, crown_top, crown, refl)
                else:
                    builder.add_cylinder(x, y, top - 0.3, crown_top, crown, refl)
        for _ in range(rng.poisson(sc.bushes_per_100m * length / 100.0)):
            side = rng.choice([-1.0, 1.0])
            s = _uniform_s(st, rng, 1.0)
            x, y = st.to_world(s, side * (st.width / 2 + st.sidewalk * rng.uniform(0.5, 1.0)))
            size = rng.uniform(0.6, 2.0, 2)
            hgt = rng.uniform(0.4, 1.4)
            if not _near_extent(x, y, sc.extent) or not occupancy.try_take(
                    _Occupancy.aabb(x, y, size[0], size[1], st.heading, 0.2)):
                continue
            z0 = float(ground.height(x, y)) - 0.1
            yaw, refl = st.heading + rng.uniform(-0.5, 0.5), rng.uniform(0.4, 0.75)
            if detail is not None:
                scenery.bush(builder, dc, detail, x, y, z0 + 0.1, (float(size[0]), float(size[1])), hgt, yaw, refl)
            else:
                builder.add_box(x, y, z0 + (hgt + 0.1) / 2, size[0] / 2, size[1] / 2, (hgt + 0.1) / 2, yaw, refl)


def add_furniture(cfg: DomainConfig, streets: List[Street], ground: Ground, builder: PrimitiveBuilder,
                  occupancy: _Occupancy, rng: np.random.Generator) -> None:
    """``scenery.furniture_per_100m`` pieces of street furniture per street (both sides), on the
    sidewalks (60 % at the kerb, else at the back), away from the street's gaps and where no
    object or structure stands (placed after the objects; the candidates drawn at once)."""
    for st in streets:
        n = int(rng.poisson(cfg.scenery.furniture_per_100m * st.length / 100.0))
        if n == 0:
            continue
        side = np.where(rng.random(n) < 0.5, -1.0, 1.0)
        s = rng.uniform(st.s_min + 0.5, st.s_max - 0.5, n)
        kerb = rng.random(n) < 0.6
        v = side * (st.width / 2 + np.where(kerb, rng.uniform(0.3, 0.8, n), st.sidewalk * rng.uniform(0.6, 1.0, n)))
        kinds = scenery.furniture_kinds(rng, n)
        c, sn = np.cos(st.heading), np.sin(st.heading)
        x, y = st.ox + s * c - v * sn, st.oy + s * sn + v * c
        ok = x * x + y * y <= cfg.scene.extent ** 2
        for g0, g1 in st.gaps:
            ok &= ~((s + 0.5 > g0) & (s - 0.5 < g1))
        idx = np.flatnonzero(ok)
        half = 0.6  # a 1 m square footprint and a 0.1 m margin (as _Occupancy.aabb)
        taken = idx[occupancy.take_many(np.column_stack([x[idx] - half, x[idx] + half, y[idx] - half,
                                                         y[idx] + half]))]
        z = ground.height(x[taken], y[taken])
        for k, zk in zip(taken, z):
            scenery.furniture(builder, cfg.scenery, rng, kinds[k], float(x[k]), float(y[k]), float(zk), st.heading)


def _paint(cfg: DomainConfig, cls_cfg: ObjectClassConfig, rng: np.random.Generator) -> float:
    """An object's paint reflectivity (``reflectivity.paint_power`` and ``vehicle_paint``)."""
    model = cfg.reflectivity
    lo, hi = cls_cfg.reflectivity
    if model.vehicle_paint is not None and cls_cfg.shape in VEHICLE_SHAPES:
        lo, hi = model.vehicle_paint
    if model.paint_power == 1.0:
        return float(rng.uniform(lo, hi))
    return model.paint(lo, hi, float(rng.random()))


def _sample_size(cls_cfg: ObjectClassConfig, rng: np.random.Generator) -> np.ndarray:
    mean = np.asarray(cls_cfg.size_mean)
    size = rng.normal(mean, np.asarray(cls_cfg.size_std))
    return np.clip(size, 0.6 * mean, 1.6 * mean)


class _ParkedRows:
    """Row tails per (street, side): a new parked vehicle often joins the end of a row."""

    def __init__(self) -> None:
        self.tails: dict = {}

    def place(self, key: Tuple[int, float], street: Street, length: float, rng: np.random.Generator) -> float:
        rows = self.tails.setdefault(key, [])
        if rows and rng.random() < 0.6:
            k = int(rng.integers(len(rows)))
            end, direction = rows[k]
            s = end + direction * (rng.uniform(0.4, 2.5) + length / 2)
            rows[k] = (s + direction * length / 2, direction)
            return s
        s = _uniform_s(street, rng, length / 2)
        direction = float(rng.choice([-1.0, 1.0]))
        rows.append((s + direction * length / 2, direction))
        return s


def _pose(shape: str, parked: bool, size: np.ndarray, streets: List[Street], rows: _ParkedRows,
          rng: np.random.Generator) -> Tuple[float, float, float]:
    """World (x, y, yaw) of one object."""
    weights = np.array([max(st.length, 1.0) for st in streets])
    k = int(rng.choice(len(streets), p=weights / weights.sum()))
    st = streets[k]
    l, w = float(size[0]), float(size[1])
    half_w = st.width / 2
    side = float(rng.choice([-1.0, 1.0]))
    along = st.heading + (0.0 if side < 0 else np.pi)  # right-hand traffic
    if shape in ("car", "van", "truck"):
        if parked:
            s = rows.place((k, side), st, l, rng)
            v = side * (half_w - w / 2 - rng.uniform(0.1, 0.4))
            yaw = along + (np.pi if rng.random() < 0.2 else 0.0) + rng.normal(0, np.radians(3))
        else:
            lanes = max(1, int(half_w // LANE_WIDTH))
            lane = int(rng.integers(lanes))
            s = _uniform_s(st, rng, l / 2)
            v = side * (lane + 0.5) * half_w / lanes + rng.normal(0, 0.3)
            yaw = along + rng.normal(0, np.radians(2))
    elif shape == "pedestrian":
        s = _uniform_s(st, rng, 0.5)
        if rng.random() < 0.8:
            v = side * (half_w + rng.uniform(0.3, max(0.4, st.sidewalk - 0.3)))
            yaw = along + rng.choice([0.0, np.pi]) + rng.normal(0, 0.3) if rng.random() < 0.7 else rng.uniform(-np.pi, np.pi)
        else:
            v = rng.uniform(-half_w, half_w)
            yaw = st.heading + rng.choice([-np.pi / 2, np.pi / 2]) + rng.normal(0, 0.2)
    else:  # cyclist
        s = _uniform_s(st, rng, l / 2)
        if rng.random() < 0.7:
            v = side * (half_w - rng.uniform(0.8, 1.5))
            yaw = along + rng.normal(0, np.radians(4))
        else:
            v = side * (half_w + rng.uniform(0.3, max(0.4, st.sidewalk - 0.3)))
            yaw = along + rng.choice([0.0, np.pi]) + rng.normal(0, 0.2)
    x, y = st.to_world(s, v)
    return x, y, float(np.arctan2(np.sin(yaw), np.cos(yaw)))


def _add_vehicle_mesh(cfg: DomainConfig, key: str, shape: str, size: Tuple[float, float, float], mirror: float,
                      pose: Tuple[float, float, float, float], reflectivity: float, owner: int,
                      meshes: VehicleMeshBuilder, rng: np.random.Generator) -> None:
    """One vehicle as a mesh: its family drawn from the entry's weights, its corner radius scaled."""
    weights = cfg.vehicles.families_of(key, shape)
    names = sorted(weights)
    p = np.array([weights[n] for n in names], dtype=np.float64)
    family = names[int(rng.choice(len(names), p=p / p.sum()))]
    l, w, h = size
    radius = default_corner_radius(family, l, w) * float(rng.uniform(*cfg.vehicles.corner_radius_scale))
    x, y, z0, yaw = pose
    meshes.add(vehicle_mesh(family, l, w, h, radius, mirror), x, y, z0, yaw, reflectivity, owner)


def generate_scene(cfg: DomainConfig, rng: np.random.Generator) -> Scene:
    """Sample one frame's world (see the module docstring)."""
    use_meshes = cfg.vehicles.model == "meshes"
    mesh_rng = rng.spawn(1)[0] if use_meshes else None
    detail = rng.spawn(1)[0] if cfg.scenery.detailed else None
    meshes = VehicleMeshBuilder()
    builder = PrimitiveBuilder()
    occupancy = _Occupancy()
    ground = make_ground(cfg, rng)
    streets = make_streets(cfg, rng)
    add_structures(cfg, streets, ground, builder, occupancy, rng, detail)
    rows = _ParkedRows()
    boxes: List[List[float]] = []
    names: List[str] = []
    # Sizes first, biggest first, so long trucks find room before the gaps fill up.
    wanted = []
    for name, cls_cfg in cfg.scene.objects.items():
        for _ in range(rng.poisson(cls_cfg.count_mean)):
            wanted.append((name, cls_cfg, _sample_size(cls_cfg, rng), bool(rng.random() < cls_cfg.parked_fraction)))
    wanted.sort(key=lambda t: -float(t[2][0] * t[2][1]))
    for name, cls_cfg, size, parked in wanted:
        l, w, h = (float(v) for v in size)
        mirror = MIRROR_OVERHANG.get(cls_cfg.shape, 0.0)
        body_w = w - 2 * mirror if cfg.labels.mirrors == "include" else w
        if body_w < 0.5 * w:  # a label too narrow for its mirrors: leave them off
            mirror, body_w = 0.0, w
        span_w = body_w + 2 * mirror
        for _ in range(20):
            x, y, yaw = _pose(cls_cfg.shape, parked, np.array([l, span_w, h]), streets, rows, rng)
            if not _near_extent(x, y, cfg.scene.extent):
                continue
            if occupancy.try_take(_Occupancy.aabb(x, y, l, span_w, yaw, 0.15)):
                break
        else:
            continue
        z0 = float(ground.height(x, y))
        owner = len(boxes)
        reflectivity = _paint(cfg, cls_cfg, rng)
        if use_meshes and cls_cfg.shape in VEHICLE_SHAPES:
            _add_vehicle_mesh(cfg, name, cls_cfg.shape, (l, body_w, h), mirror, (x, y, z0, yaw), reflectivity,
                              owner, meshes, mesh_rng)
        else:
            builder.add_parts(shape_parts(cls_cfg.shape, l, body_w, h, mirror), x, y, z0, yaw, reflectivity, owner)
        boxes.append([x, y, z0 + h / 2, l, w, h, yaw])
        names.append(cfg.label_of(name))
    if detail is not None:
        add_furniture(cfg, streets, ground, builder, occupancy, detail)
    return Scene(primitives=builder.build(), ground=ground,
                 boxes=np.array(boxes, dtype=np.float64).reshape(-1, 7), names=np.array(names, dtype=object),
                 meshes=meshes.build() if use_meshes else None)
