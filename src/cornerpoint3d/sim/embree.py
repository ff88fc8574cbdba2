"""A thin binding to the Embree 4 library that ``embreex`` ships (``ctypes`` + numba).

``embreex`` hands triangles to Embree one element at a time from Python (about 0.5 us a
triangle) and casts through a Python-level wrapper. This module loads the same shared library
(the ``embreex.libs`` folder of its wheel, or beside its modules), gives Embree the vertex and
index arrays as *shared* buffers (no copy: ``rtcSetSharedGeometryBuffer``) and casts the rays
one by one with ``rtcIntersect1`` from a numba loop. The triangles go in as quads
(:func:`quads`: each pair that halves a loft or end-face quad, which Embree splits into the
same two triangles), 0.6 as many primitives for the BVH; the scene is robust
(``RTC_SCENE_FLAG_ROBUST``) as ``embreex``'s, built on one thread (:data:`DEVICE_CONFIG`). The hits are those of ``embreex``'s triangle
scene on the same library: the same rays hit the same triangles, the distances agree to
float32 rounding (``tests/test_sim_embree.py``).

The C declarations follow the Embree 4 API reference (https://github.com/RenderKit/embree,
``include/embree4/rtcore_*.h``): the enum values below, and ``RTCRayHit`` (16-byte aligned):
the ray (``org_x .. org_z, tnear, dir_x .. dir_z, time, tfar, mask, id, flags``: 12 words),
then the hit (``Ng_x .. Ng_z, u, v, primID, geomID, instID[1]`` and, where the library is
built with instance arrays, ``instPrimID[1]``). :func:`load` returns None where the library
is not found; :mod:`cornerpoint3d.sim.mesh_raycast` then goes through ``embreex``.
"""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Callable, Optional, Tuple

import numba
import numpy as np

_GEOMETRY_TYPE_QUAD = 1
_BUFFER_TYPE_INDEX, _BUFFER_TYPE_VERTEX = 0, 1
_FORMAT_UINT4, _FORMAT_FLOAT3 = 0x5004, 0x9003
_SCENE_FLAG_ROBUST = 1 << 2
_INVALID = 0xFFFFFFFF
_PATTERNS = ("embreex.libs/libembree4*.so*", "embreex/.dylibs/libembree4*.dylib", "embreex/libembree4*",
             "embreex.libs/embree4*.dll", "embreex/embree4*.dll")

_STATE: dict = {}
#: The device's configuration (``rtcNewDevice``): one thread. A frame's vehicle scene is small (some
#: 20,000 triangles): on a loaded 2-core machine its BVH builds in 2 ms on the calling thread
#: against 3 ms spread over Embree's worker threads (docs/simulator.md, "Generation time per
#: frame"), and ``sim generate --workers`` runs the frames in parallel processes already. The
#: hits do not depend on it: they are those of ``embreex``'s scene on its default device
#: (``tests/test_sim_embree.py``).
DEVICE_CONFIG = b"threads=1"


def _library_path() -> Optional[str]:
    """The Embree 4 shared library beside the installed ``embreex`` (None if none)."""
    import embreex  # noqa: F401  (its modules load the library first)

    site = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
    for pattern in _PATTERNS:
        found = sorted(glob.glob(os.path.join(site, pattern)))
        if found:
            return found[0]
    return None


def _declare(lib: ctypes.CDLL) -> None:
    vp, u32, sz, i32 = ctypes.c_void_p, ctypes.c_uint32, ctypes.c_size_t, ctypes.c_int
    for name, res, args in (("rtcNewDevice", vp, [ctypes.c_char_p]), ("rtcNewScene", vp, [vp]),
                            ("rtcSetSceneFlags", None, [vp, i32]), ("rtcNewGeometry", vp, [vp, i32]),
                            ("rtcSetSharedGeometryBuffer", None, [vp, i32, u32, i32, vp, sz, sz, sz]),
                            ("rtcCommitGeometry", None, [vp]), ("rtcAttachGeometry", u32, [vp, vp]),
                            ("rtcReleaseGeometry", None, [vp]), ("rtcCommitScene", None, [vp]),
                            ("rtcReleaseScene", None, [vp]), ("rtcGetDeviceError", i32, [vp])):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args


@numba.njit(nogil=True, cache=True)
def _cast(intersect1, scene, org, dirs, tfar, first, paired, t_out, prim_out, ng_out):  # pragma: no cover
    """Cast every ray with ``intersect1`` (``rtcIntersect1``, a first-class function: the
    compiled loop is cached on disk, the library's address is an argument)."""
    raw = np.zeros(40, np.uint32)  # one RTCRayHit (at most 96 bytes) at a 16-byte boundary
    start = (-(raw.ctypes.data % 16) % 16) // 4
    word = raw[start:start + 32]
    f = word.view(np.float32)
    address = word.ctypes.data
    for i in range(len(org)):
        f[0], f[1], f[2], f[3] = org[i, 0], org[i, 1], org[i, 2], 0.0
        f[4], f[5], f[6], f[7] = dirs[i, 0], dirs[i, 1], dirs[i, 2], 0.0
        f[8] = tfar[i]
        word[9], word[10], word[11] = _INVALID, 0, 0  # mask, id, flags
        word[17], word[18], word[19] = _INVALID, _INVALID, _INVALID  # primID, geomID, instID[0]
        intersect1(scene, address, 0)
        if word[17] == _INVALID:
            prim_out[i] = -1
        else:  # the quad's triangle: (v0, v1, v3) where u + v <= 1, else (v2, v3, v1)
            q = np.int64(word[17])
            prim_out[i] = first[q] + (1 if paired[q] and f[15] + f[16] > 1.0 else 0)
        t_out[i] = f[8]
        ng_out[i, 0], ng_out[i, 1], ng_out[i, 2] = f[12], f[13], f[14]


@numba.njit(cache=True)
def quads(faces: np.ndarray, surface: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Consecutive triangles ``(a, b, c), (a, c, d)`` of one surface (the halves of a loft or
    end-face quad) as one quad ``(b, c, d, a)``, whose halves for Embree are those two
    triangles; any other triangle ``(a, b, c)`` as the quad ``(a, b, c, c)``. Returns the quads
    ``(Q, 4)`` uint32, the first triangle of each ``(Q,)`` and whether it holds two."""
    n = len(faces)
    out = np.empty((n, 4), np.uint32)
    first = np.empty(n, np.int64)
    paired = np.zeros(n, np.bool_)
    q = 0
    i = 0
    while i < n:
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        if i + 1 < n and faces[i + 1, 0] == a and faces[i + 1, 1] == c and surface[i + 1] == surface[i]:
            out[q, 0], out[q, 1], out[q, 2], out[q, 3] = b, c, faces[i + 1, 2], a
            paired[q] = True
            first[q] = i
            i += 2
        else:
            out[q, 0], out[q, 1], out[q, 2], out[q, 3] = a, b, c, c
            first[q] = i
            i += 1
        q += 1
    return out[:q].copy(), first[:q].copy(), paired[:q].copy()


def load() -> Optional[Tuple[ctypes.CDLL, int, Callable]]:
    """(library, device, ``rtcIntersect1``), loaded once; None where the library is not found."""
    if "lib" not in _STATE:
        path = _library_path()
        if path is None:
            _STATE["lib"] = None
        else:
            lib = ctypes.CDLL(path)
            _declare(lib)
            address = ctypes.cast(lib.rtcIntersect1, ctypes.c_void_p).value
            intersect1 = ctypes.CFUNCTYPE(None, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_uint64)(address)
            _STATE["lib"] = (lib, lib.rtcNewDevice(DEVICE_CONFIG), intersect1)
    return _STATE["lib"]


class SharedScene:
    """One quad geometry (:func:`quads`) over ``vertices`` ``(V, 3)`` and the triangles ``faces``
    ``(F, 3)`` of ``surface`` ``(F,)``; the vertices are shared with Embree, not copied."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, surface: np.ndarray) -> None:
        loaded = load()
        if loaded is None:
            raise RuntimeError("the Embree 4 library was not found beside embreex")
        self._lib, device, self._intersect1 = loaded
        # Embree reads vertices with 16-byte loads: one padding row past the last one.
        self._vertices = np.zeros((len(vertices) + 1, 3), np.float32)
        self._vertices[:-1] = vertices
        self._quads, self._first, self._paired = quads(np.ascontiguousarray(faces, np.int64),
                                                        np.ascontiguousarray(surface, np.int64))
        lib = self._lib
        self._scene = lib.rtcNewScene(device)
        lib.rtcSetSceneFlags(self._scene, _SCENE_FLAG_ROBUST)
        geom = lib.rtcNewGeometry(device, _GEOMETRY_TYPE_QUAD)
        lib.rtcSetSharedGeometryBuffer(geom, _BUFFER_TYPE_VERTEX, 0, _FORMAT_FLOAT3, self._vertices.ctypes.data,
                                       0, 12, len(vertices))
        lib.rtcSetSharedGeometryBuffer(geom, _BUFFER_TYPE_INDEX, 0, _FORMAT_UINT4, self._quads.ctypes.data,
                                       0, 16, len(self._quads))
        lib.rtcCommitGeometry(geom)
        lib.rtcAttachGeometry(self._scene, geom)
        lib.rtcReleaseGeometry(geom)
        lib.rtcCommitScene(self._scene)
        error = lib.rtcGetDeviceError(device)
        if error:
            raise RuntimeError(f"Embree could not build the vehicle scene (error {error})")

    def run(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray
            ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per ray (float32 inputs): hit distance (float32, ``tfar`` where none), triangle
        (int64, -1 = none) and geometric normal ``(n, 3)`` (float32, unnormalised)."""
        n = len(origins)
        t, prim, ng = np.empty(n, np.float32), np.empty(n, np.int64), np.empty((n, 3), np.float32)
        _cast(self._intersect1, self._scene, origins, directions, tfar, self._first, self._paired, t, prim, ng)
        return t, prim, ng

    def __del__(self) -> None:
        if getattr(self, "_scene", None):
            self._lib.rtcReleaseScene(self._scene)
            self._scene = None
