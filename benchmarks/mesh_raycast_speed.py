"""Ray tracers for triangle meshes on a simulated frame: build and cast time, determinism, agreement.

    PYTHON benchmarks/mesh_raycast_speed.py [--repeats 5] [--vehicles 45] [--domain kitti]

PYTHON needs the candidates installed (``pip install embreex trimesh open3d``); a missing
one is reported and skipped. The scene has the size of one frame of the domain: its beams x
azimuth steps rays from the sensor, ``--vehicles`` vehicle meshes
(:mod:`cornerpoint3d.sim.vehicle_mesh`, about 1.1-1.4k triangles each, the seven families in
turn) in parked rows and lanes up to 70 m away, and a 128 x 128-cell height-field ground
(32k triangles). Per library and thread count (each run in a child process pinned to that
many CPUs, so the scene build's thread pool has that many threads too) it prints the median
time to build the scene (of it, the time to hand the triangles over: embreex copies them
element by element at the Python level) and to cast every ray, whether two casts give the same hits bit for
bit, and the largest first-hit difference from ``embreex`` single-threaded. Then it compares
the first hits on an axis-aligned box mesh with the simulator's own box intersector
(``sim.raycast``), and prints the installed size and licence of each package.

``embreex`` is driven directly (``EmbreeScene.run`` releases the GIL, so two threads cast
two halves of the rays); ``sim.embree`` is the simulator's binding to the same library (the
arrays shared, not copied, the triangle pairs as quads, rays cast from a numba loop, one
thread); ``trimesh`` goes through ``trimesh.ray.ray_pyembree`` (embreex underneath); Open3D through ``open3d.t.geometry.RaycastingScene`` (Embree underneath).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path
from typing import Callable, Dict, List, Tuple

import numpy as np

from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.raycast import cast
from cornerpoint3d.sim.scene import Ground, PrimitiveBuilder
from cornerpoint3d.sim.vehicle_mesh import FAMILIES, box_mesh, vehicle_mesh

SIZES = {"sedan": (4.5, 1.8, 1.45), "hatchback": (4.0, 1.75, 1.5), "suv": (4.8, 2.0, 1.8), "van": (5.2, 2.1, 2.2),
         "pickup": (5.6, 2.2, 1.9), "truck": (9.0, 2.5, 3.2), "bus": (12.0, 2.9, 3.3)}
LIBRARIES = ("embreex", "sim.embree", "trimesh", "open3d")
#: seconds each scene build spent handing the triangles to the library (the rest: the BVH)
UPLOAD: List[float] = []


def frame_scene(n_vehicles: int, seed: int = 0) -> Tuple[np.ndarray, np.ndarray]:
    """World vertices ``(V, 3)`` float32 and faces ``(F, 3)`` of the vehicles and the ground."""
    rng = np.random.default_rng(seed)
    verts: List[np.ndarray] = []
    faces: List[np.ndarray] = []
    count = 0
    fams = list(FAMILIES)
    rows = {y: -70.0 for y in (-6.0, -2.0, 2.0, 6.0)}
    for i in range(n_vehicles):
        fam = fams[i % len(fams)]
        l, w, h = np.array(SIZES[fam]) * rng.uniform(0.92, 1.08, 3)
        y = list(rows)[i % len(rows)]
        x = rows[y] + l / 2 + rng.uniform(0.5, 8.0)
        rows[y] = x + l / 2
        if abs(x) < 4 and abs(y) < 3:
            x += 8.0
        yaw = (0.0 if y > 0 else np.pi) + rng.normal(0, 0.05)
        m = vehicle_mesh(fam, l, w, h, mirror_overhang=0.11)
        verts.append(m.placed(x, y, 0.0, yaw))
        faces.append(m.faces + count)
        count += len(m.vertices)
    n = 128
    g = np.linspace(-120.0, 120.0, n + 1)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    gz = 0.04 * np.sin(0.2 * gx) * np.cos(0.15 * gy) - 0.02
    verts.append(np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]))
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + 1, a + n + 2, a + n + 1
    faces.append(np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])]) + count)
    return np.concatenate(verts).astype(np.float32), np.concatenate(faces).astype(np.int32)


def frame_rays(domain: str) -> Tuple[np.ndarray, np.ndarray, float]:
    """Origins and unit directions ``(R, 3)`` float32 of one frame's rays, and the sensor height."""
    cfg = load_domain(domain)
    s = cfg.sensor
    az = -np.pi + (np.arange(s.azimuth_steps) + 0.5) * (2 * np.pi / s.azimuth_steps)
    el = np.radians(s.elevations_deg())
    a, e = np.meshgrid(az, el, indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    o = np.zeros_like(d)
    o[:, 2] = s.mount_height
    return o.astype(np.float32), d.astype(np.float32), float(s.mount_height)


# ------------------------------------------------------------------ one library per child process
def _embreex(verts: np.ndarray, faces: np.ndarray, threads: int) -> Tuple[Callable, Callable]:
    from embreex import rtcore, rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    device = rtcore.EmbreeDevice()  # one per process, as sim.mesh_raycast keeps it

    def build():
        scene = rtcore_scene.EmbreeScene(device)
        t0 = time.perf_counter()
        TriangleMesh(scene, verts, faces)  # copies the arrays element by element (Python level)
        UPLOAD.append(time.perf_counter() - t0)
        scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # commits the BVH
        return scene

    def run(scene, o, d):
        def chunk(k):
            sl = slice(k * len(o) // threads, (k + 1) * len(o) // threads)
            out = scene.run(o[sl], d[sl], output=1)
            return out["tfar"], out["primID"]
        with ThreadPoolExecutor(threads) as pool:
            parts = list(pool.map(chunk, range(threads)))
        t = np.concatenate([p[0] for p in parts])
        prim = np.concatenate([p[1] for p in parts])
        return np.where(prim >= 0, t, np.inf), prim

    return build, run


def _trimesh(verts: np.ndarray, faces: np.ndarray, threads: int) -> Tuple[Callable, Callable]:
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    def build():
        ray = RayMeshIntersector(trimesh.Trimesh(verts, faces, process=False))
        ray.intersects_first(np.zeros((1, 3)), np.ones((1, 3)))
        return ray

    def run(ray, o, d):
        prim = ray.intersects_first(o, d)
        t = np.full(len(o), np.inf)
        hit = prim >= 0
        tri = verts[faces[prim[hit]]].astype(np.float64)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        t[hit] = np.einsum("ij,ij->i", tri[:, 0] - o[hit], n) / np.einsum("ij,ij->i", d[hit], n)
        return t, prim

    return build, run


def _open3d(verts: np.ndarray, faces: np.ndarray, threads: int) -> Tuple[Callable, Callable]:
    import open3d as o3d

    def build():
        scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
        t0 = time.perf_counter()
        scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(faces.astype(np.uint32)))
        UPLOAD.append(time.perf_counter() - t0)
        scene.cast_rays(o3d.core.Tensor(np.zeros((1, 6), np.float32)), nthreads=threads)  # commits the BVH
        return scene

    def run(scene, o, d):
        out = scene.cast_rays(o3d.core.Tensor(np.concatenate([o, d], 1)), nthreads=threads)
        prim = out["primitive_ids"].numpy().astype(np.int64)
        t = out["t_hit"].numpy()
        prim[~np.isfinite(t)] = -1
        return t, prim

    return build, run


def _sim_embree(verts: np.ndarray, faces: np.ndarray, threads: int) -> Tuple[Callable, Callable]:
    """The simulator's binding (``sim.embree``: shared quad buffers, a numba ray loop; one thread)."""
    from cornerpoint3d.sim.embree import SharedScene

    surface = np.zeros(len(faces), np.int64)  # one surface: every (a, b, c), (a, c, d) pair is a quad

    def build():
        return SharedScene(verts, faces, surface)

    def run(scene, o, d):
        t, prim, _ = scene.run(o, d, np.full(len(o), 1e37, np.float32))
        return np.where(prim >= 0, t, np.inf), prim

    return build, run


DRIVERS = {"embreex": _embreex, "sim.embree": _sim_embree, "trimesh": _trimesh, "open3d": _open3d}


def child(lib: str, threads: int, args: argparse.Namespace) -> dict:
    """Time one library at one thread count (called in a process pinned to ``threads`` CPUs)."""
    verts, faces = frame_scene(args.vehicles)
    o, d, _ = frame_rays(args.domain)
    build, run = DRIVERS[lib](verts, faces, threads)
    build_s, cast_s = [], []
    scene = build()
    t_first, p_first = run(scene, o, d)
    UPLOAD.clear()
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        scene = build()
        t1 = time.perf_counter()
        t, p = run(scene, o, d)
        t2 = time.perf_counter()
        build_s.append(t1 - t0)
        cast_s.append(t2 - t1)
    same = bool(np.array_equal(t, t_first) and np.array_equal(p, p_first))
    return {"lib": lib, "threads": threads, "build_ms": 1e3 * float(np.median(build_s)),
            "upload_ms": 1e3 * float(np.median(UPLOAD)) if UPLOAD else None,
            "cast_ms": 1e3 * float(np.median(cast_s)), "rays": len(o), "triangles": len(faces),
            "hits": int((p >= 0).sum()), "deterministic": same, "t": t.tolist(), "prim": p.tolist()}


def box_agreement() -> dict:
    """First hits on an axis-aligned 4.0 x 1.8 x 1.5 m box mesh (embreex) against ``sim.raycast``."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    o, d, sensor_z = frame_rays("kitti")
    result = {}
    for name, (cx, cy) in {"near (8 m)": (8.0, 3.0), "far (40 m)": (-40.0, -6.0)}.items():
        mesh = box_mesh(2.0, 0.9, 0.75)
        verts = (mesh.vertices + np.array([cx, cy, 0.75])).astype(np.float32)
        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene, verts, mesh.faces.astype(np.int32))
        out = scene.run(o, d, output=1)
        b = PrimitiveBuilder()
        b.add_box(cx, cy, 0.75, 2.0, 0.9, 0.75, 0.0, 0.5)
        cfg = load_domain("kitti")
        az = -np.pi + (np.arange(cfg.sensor.azimuth_steps) + 0.5) * (2 * np.pi / cfg.sensor.azimuth_steps)
        ground = Ground(slope_x=0.0).packed()
        ground[2] = 100.0  # the ground far below: only the box is hit
        t_ref, hit_ref, _ = cast(b.build(), ground, az, np.radians(cfg.sensor.elevations_deg()), sensor_z, 200.0)
        ref = hit_ref.ravel() == 0
        mine = out["primID"] >= 0
        both = ref & mine
        dt = np.abs(out["tfar"][both].astype(np.float64) - t_ref.ravel()[both])
        result[name] = {"rays_on_box": int(ref.sum()), "disagree": int((ref != mine).sum()),
                        "max_dt_m": float(dt.max()), "median_dt_m": float(np.median(dt))}
    return result


def package_facts(name: str) -> dict:
    try:
        dist = metadata.distribution(name)
    except metadata.PackageNotFoundError:
        return {"installed": False}
    size = sum(Path(dist.locate_file(f)).stat().st_size for f in dist.files or ()
               if Path(dist.locate_file(f)).is_file())
    lic = dist.metadata.get("License-Expression") or dist.metadata.get("License") or ""
    classifiers = [c.split("::")[-1].strip() for c in dist.metadata.get_all("Classifier") or () if "License" in c]
    if classifiers:
        name = classifiers[0]
    elif "Redistribution and use in source and binary forms" in lic and "Neither the name" not in lic:
        name = "BSD-2-Clause (its licence text)"
    else:
        name = lic.splitlines()[0] if lic else "?"
    return {"installed": True, "version": dist.version, "mb": size / 1e6, "licence": name[:40]}


def _spawn(lib: str, threads: int, args: argparse.Namespace) -> dict | None:
    cmd = [sys.executable, __file__, "--child", lib, str(threads), "--repeats", str(args.repeats),
           "--vehicles", str(args.vehicles), "--domain", args.domain]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["failed"])[-1]
        print(f"{lib:<10} {threads:>2}  skipped: {last}")
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--vehicles", type=int, default=45)
    ap.add_argument("--domain", default="kitti")
    ap.add_argument("--child", nargs=2, metavar=("LIB", "THREADS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        lib, threads = args.child[0], int(args.child[1])
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < threads:
            raise SystemExit(f"needs {threads} CPUs, has {len(cpus)}")
        os.sched_setaffinity(0, cpus[:threads])
        print(json.dumps(child(lib, threads, args)))
        return 0
    print("note: wall-clock on a shared machine; rerun for stable figures")
    verts, faces = frame_scene(args.vehicles)
    o, _, _ = frame_rays(args.domain)
    print(f"scene: {args.vehicles} vehicles + ground = {len(faces)} triangles; {len(o)} rays ({args.domain})")
    print(f"{'library':<10} {'thr':>3} {'build ms':>9} {'(upload)':>9} {'cast ms':>8} {'hits':>7} {'same twice':>10} "
          f"{'max |dt| vs embreex':>20}")
    ref: Dict[str, np.ndarray] = {}
    for lib in LIBRARIES:
        for threads in ((1,) if lib in ("trimesh", "sim.embree") else (1, 2)):
            r = _spawn(lib, threads, args)
            if r is None:
                continue
            t, p = np.array(r["t"]), np.array(r["prim"])
            if not ref:
                ref = {"t": t, "prim": p}
            both = (p >= 0) & (ref["prim"] >= 0)
            diff = f"{np.abs(t[both] - ref['t'][both]).max():.1e} m, {int(((p >= 0) != (ref['prim'] >= 0)).sum())} rays"
            upload = f"{r['upload_ms']:>9.1f}" if r["upload_ms"] is not None else f"{'-':>9}"
            print(f"{lib:<10} {threads:>3} {r['build_ms']:>9.1f} {upload} {r['cast_ms']:>8.1f} {r['hits']:>7} "
                  f"{str(r['deterministic']):>10} {diff:>20}")
    try:
        agree = box_agreement()
    except ImportError:
        agree = {}
    for name, a in agree.items():
        print(f"box mesh vs sim.raycast, {name}: {a['rays_on_box']} rays on the box, {a['disagree']} hit/miss "
              f"disagreements, first-hit |dt| max {a['max_dt_m']:.1e} m, median {a['median_dt_m']:.1e} m")
    for name in ("embreex", "trimesh", "open3d"):
        f = package_facts(name)
        if f["installed"]:
            print(f"package {name} {f['version']}: {f['mb']:.0f} MB installed, licence {f['licence']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
