"""``domain.json``: what a KITTI-layout dataset declares about itself.

Every simulated domain (and any user dataset that wants to) writes a
``domain.json`` beside ``training/``. The reader trusts nothing in it: each
required key is checked for presence and type, and a problem is an
:class:`~cornerpoint3d.errors.InputError` naming the file and the key. Other
keys are kept in :attr:`DomainInfo.extra` (forward compatibility), never
interpreted.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Literal, Mapping, Tuple, Union

from cornerpoint3d.errors import InputError

PathLike = Union[str, Path]

DOMAIN_FILE = "domain.json"
FORMAT_VERSION = 1
POINTS_FRAMES = ("sensor", "vehicle_ground")
EVAL_PROTOCOLS = ("kitti", "overall")


@dataclass(frozen=True)
class SizeStats:
    """Per-class box size statistics ``(l, w, h)`` in metres."""

    mean: Tuple[float, float, float]
    std: Tuple[float, float, float]


@dataclass(frozen=True)
class DomainInfo:
    """The parsed ``domain.json``: one attribute per key of the file, :attr:`extra` aside.

    Attributes:
        name: domain name (``"kitti"``, ``"nuscenes"``, ``"waymo"`` for the presets).
        format_version: always 1.
        point_features: float32 values per point in ``velodyne/*.bin``.
        sensor: the sensor description, as written (free-form mapping).
        points_frame: ``"sensor"`` (origin at the sensor) or ``"vehicle_ground"``.
        ground_z: nominal ground height in the points frame (metres).
        z_shift: the data-integration shift that brings the ground to about z = 0.
        labels_fov_only: labels exist only inside the image_2 field of view.
        eval_protocol: ``"kitti"`` or ``"overall"``.
        classes: label names used.
        size_stats: per-class size mean/std.
        splits: frames per split name.
        seed: the generator seed.
        extra: the file's other keys, kept verbatim.
    """

    name: str
    format_version: int
    point_features: int
    sensor: Mapping[str, Any]
    points_frame: Literal["sensor", "vehicle_ground"]
    ground_z: float
    z_shift: float
    labels_fov_only: bool
    eval_protocol: Literal["kitti", "overall"]
    classes: Tuple[str, ...]
    size_stats: Mapping[str, SizeStats]
    splits: Mapping[str, int]
    seed: int
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_file(cls, path: PathLike) -> "DomainInfo":
        path = Path(path)
        try:
            obj = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("domain file not found", path) from None
        except json.JSONDecodeError as e:
            raise InputError(f"not valid JSON: {e.msg}", path, e.lineno) from None
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"cannot read domain file: {e}", path) from None
        return cls.from_dict(obj, path)

    @classmethod
    def from_dict(cls, obj: Any, path: PathLike = DOMAIN_FILE) -> "DomainInfo":
        """Validate a decoded ``domain.json`` mapping; ``path`` only names the source in errors."""
        if not isinstance(obj, dict):
            raise InputError(f"top level must be a JSON object, got {type(obj).__name__}", path)
        v = _Validator(obj, path)
        info = cls(
            name=v.string("name"),
            format_version=v.integer("format_version"),
            point_features=v.integer("point_features"),
            sensor=v.mapping("sensor"),
            points_frame=v.choice("points_frame", POINTS_FRAMES),  # type: ignore[arg-type]
            ground_z=v.number("ground_z"),
            z_shift=v.number("z_shift"),
            labels_fov_only=v.boolean("labels_fov_only"),
            eval_protocol=v.choice("eval_protocol", EVAL_PROTOCOLS),  # type: ignore[arg-type]
            classes=tuple(v.string_list("classes")),
            size_stats=v.size_stats("size_stats"),
            splits=v.split_counts("splits"),
            seed=v.integer("seed"),
            extra={k: obj[k] for k in obj if k not in _CONTRACT_KEYS},
        )
        if info.format_version != FORMAT_VERSION:
            raise InputError(f"'format_version' {info.format_version} is not supported (expected "
                             f"{FORMAT_VERSION})", path)
        if info.point_features < 3:
            raise InputError(f"'point_features' must be >= 3 (x, y, z first), got {info.point_features}", path)
        if not info.name:
            raise InputError("'name' must not be empty", path)
        return info


_CONTRACT_KEYS = ("name", "format_version", "point_features", "sensor", "points_frame", "ground_z",
                  "z_shift", "labels_fov_only", "eval_protocol", "classes", "size_stats", "splits", "seed")


class _Validator:
    """Typed access to the keys of one JSON object, raising InputError naming the key."""

    def __init__(self, obj: Dict[str, Any], path: PathLike):
        self.obj, self.path = obj, path

    def _get(self, key: str) -> Any:
        if key not in self.obj:
            raise InputError(f"missing required key '{key}'", self.path)
        return self.obj[key]

    def _bad(self, key: str, want: str, value: Any) -> InputError:
        return InputError(f"'{key}' must be {want}, got {value!r}", self.path)

    def string(self, key: str) -> str:
        value = self._get(key)
        if not isinstance(value, str):
            raise self._bad(key, "a string", value)
        return value

    def integer(self, key: str) -> int:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self._bad(key, "an integer", value)
        return value

    def number(self, key: str) -> float:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self._bad(key, "a finite number", value)
        return float(value)

    def boolean(self, key: str) -> bool:
        value = self._get(key)
        if not isinstance(value, bool):
            raise self._bad(key, "true or false", value)
        return value

    def choice(self, key: str, allowed: Tuple[str, ...]) -> str:
        value = self._get(key)
        if value not in allowed:
            raise self._bad(key, f"one of {list(allowed)}", value)
        return value

    def mapping(self, key: str) -> Dict[str, Any]:
        value = self._get(key)
        if not isinstance(value, dict):
            raise self._bad(key, "an object", value)
        return value

    def string_list(self, key: str) -> List[str]:
        value = self._get(key)
        if not isinstance(value, list) or not all(isinstance(s, str) and s for s in value):
            raise self._bad(key, "a list of non-empty strings", value)
        return value

    def size_stats(self, key: str) -> Dict[str, SizeStats]:
        value = self.mapping(key)
        out: Dict[str, SizeStats] = {}
        for cls_name, stats in value.items():
            parts = {}
            for part in ("mean", "std"):
                triple = stats.get(part) if isinstance(stats, dict) else None
                if (not isinstance(triple, list) or len(triple) != 3
                        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                                   for x in triple)):
                    raise InputError(f"'{key}.{cls_name}.{part}' must be a list of 3 finite numbers "
                                     f"(l, w, h), got {triple!r}", self.path)
                parts[part] = tuple(float(x) for x in triple)
            if min(parts["mean"]) <= 0 or min(parts["std"]) < 0:
                raise InputError(f"'{key}.{cls_name}': mean sizes must be > 0 and std >= 0", self.path)
            out[cls_name] = SizeStats(mean=parts["mean"], std=parts["std"])  # type: ignore[arg-type]
        return out

    def split_counts(self, key: str) -> Dict[str, int]:
        value = self.mapping(key)
        for name, n in value.items():
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise InputError(f"'{key}.{name}' must be a non-negative integer, got {n!r}", self.path)
        return dict(value)
