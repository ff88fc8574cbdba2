"""Point Cloud Library ``.pcd`` files (ASCII and binary), for users' own point clouds.

Header lines (``# comments`` allowed) before the data::

    VERSION .7 | FIELDS x y z intensity | SIZE 4 4 4 4 | TYPE F F F F | COUNT 1 1 1 1
    WIDTH n | HEIGHT 1 | VIEWPOINT ... | POINTS n | DATA ascii|binary

``read_pcd`` returns ``(N, F)`` float32 with x, y, z first and then the other
scalar fields in file order, plus their names. ``binary_compressed`` (LZF) is
not supported and fields with ``COUNT > 1`` (e.g. descriptors) are skipped.
Values are not rescaled (an 8-bit intensity stays 0..255; divide it yourself
if the model expects [0, 1]). NaN points, which organised clouds use for
missing returns, are an error unless ``drop_non_finite=True``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Tuple, Union

import numpy as np

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import read_bytes_file

PathLike = Union[str, Path]

_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("I", 1): "<i1", ("I", 2): "<i2", ("I", 4): "<i4", ("I", 8): "<i8",
          ("U", 1): "<u1", ("U", 2): "<u2", ("U", 4): "<u4", ("U", 8): "<u8"}
_REQUIRED = ("FIELDS", "SIZE", "TYPE", "POINTS", "DATA")


def _parse_header(raw: bytes, path: Path) -> Tuple[Dict[str, List[str]], int, int]:
    """Header entries, the byte offset of the data and the line number of the DATA line."""
    header: Dict[str, List[str]] = {}
    pos, line_no = 0, 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise InputError("header has no DATA line", path)
        line_no += 1
        try:
            line = raw[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise InputError("header is not ASCII text", path, line_no) from None
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key.upper()] = values
        if key.upper() == "DATA":
            return header, pos, line_no


def read_pcd(path: PathLike, drop_non_finite: bool = False) -> Tuple[np.ndarray, List[str]]:
    """Read a ``.pcd`` file; returns ``(N, F)`` float32 points (x, y, z first) and the column names."""
    path = Path(path)
    raw = read_bytes_file(path, "point file")
    header, offset, data_line = _parse_header(raw, path)
    for key in _REQUIRED:
        if key not in header:
            raise InputError(f"header has no {key} line", path)
    fields, sizes, types = header["FIELDS"], header["SIZE"], header["TYPE"]
    counts = header.get("COUNT", ["1"] * len(fields))
    if not (len(fields) == len(sizes) == len(types) == len(counts)):
        raise InputError("FIELDS, SIZE, TYPE and COUNT must have the same number of entries", path)
    try:
        n_points = int(header["POINTS"][0])
        dtype_fields = []
        for name, size, typ, count in zip(fields, sizes, types, counts):
            code = _TYPES[(typ.upper(), int(size))]
            dtype_fields.append((name, code, (int(count),)) if int(count) > 1 else (name, code))
    except (KeyError, ValueError, IndexError):
        raise InputError(f"unsupported or malformed SIZE/TYPE/COUNT/POINTS: {sizes} {types} {counts}", path) from None
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(f"FIELDS must include x, y, z, got {fields}", path)
    dtype = np.dtype(dtype_fields)
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    if mode == "ascii":
        rows = raw[offset:].decode("ascii", errors="replace").split("\n")
        values = []
        width = sum(int(c) for c in counts)
        for i, row in enumerate(rows):
            if not row.strip():
                continue
            parts = row.split()
            if len(parts) != width:
                raise InputError(f"expected {width} values, got {len(parts)}", path, data_line + 1 + i)
            try:
                values.append([float(v) for v in parts])
            except ValueError:
                raise InputError("non-numeric value", path, data_line + 1 + i) from None
        flat = np.array(values, dtype=np.float64).reshape(-1, width)
        cols, start = {}, 0
        for name, count in zip(fields, counts):
            cols[name] = flat[:, start] if int(count) == 1 else None
            start += int(count)
    elif mode == "binary":
        need = n_points * dtype.itemsize
        if len(raw) - offset < need:
            raise InputError(f"binary data holds {len(raw) - offset} bytes, POINTS {n_points} needs {need}", path)
        rec = np.frombuffer(raw, dtype=dtype, count=n_points, offset=offset)
        cols = {name: (rec[name].astype(np.float64) if int(c) == 1 else None) for name, c in zip(fields, counts)}
    else:
        raise InputError(f"DATA {mode!r} is not supported (use ascii or binary)", path, data_line)
    n = len(cols["x"])
    if n != n_points:
        raise InputError(f"POINTS says {n_points} but the data holds {n}", path)
    names = ["x", "y", "z"] + [f for f in fields if f not in ("x", "y", "z") and cols[f] is not None]
    points = np.column_stack([cols[f] for f in names]).astype(np.float32).reshape(-1, len(names))
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        if not drop_non_finite:
            raise InputError(f"{int((~finite).sum())} point(s) have NaN or infinite values (first at point "
                             f"index {int(np.flatnonzero(~finite)[0])}); use --drop-non-finite to skip them", path)
        points = points[finite]
    return points, names
