"""Typed configs: YAML -> frozen-by-convention dataclasses, validated on load.

A config section is a ``@dataclass`` whose fields carry defaults. ``from_dict``
builds it from a plain mapping (as ``yaml.safe_load`` returns), recursing into
nested dataclasses, and rejects unknown keys and wrong types with a
:class:`~cornerpoint3d.errors.ConfigError` that names the dotted key
(``model.head.num_filters``) and the file. ``to_dict`` is the inverse, so a
config can be stored inside a checkpoint and rebuilt exactly.

Supported field types: bool, int, float, str, ``Optional[X]``, ``List[X]``,
``Tuple[X, ...]``/fixed tuples, ``Dict[str, X]``, ``Literal[...]`` and nested
dataclasses. A dataclass (or a ``Union`` of them) whose ``type`` field is a required
``Literal`` is *tagged*: the mapping's ``type:`` value picks the class; without one, the
mapping's keys must fit exactly one type (a mapping that fits two is an error, never the first).
Validation of values (ranges, consistency) lives in a section's ``__post_init__``; raise ``ValueError`` there and it is reported with the key.
A float field refuses NaN and infinities (``.nan``, ``.inf``) here, for every section.

A field made with :func:`section` has a default of its own (not its type's): a mapping given
for it is laid over that default (``config_compose.deep_merge``, a ``null`` kept as a value), so a
section given in part keeps the field's defaults for the keys it leaves out (a head's ``postprocess``).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Type, TypeVar, Union

from cornerpoint3d.config_compose import Override, deep_merge, load_composed
from cornerpoint3d.errors import ConfigError

T = TypeVar("T")

#: field metadata key of :func:`section`
OVER_DEFAULT = "over_default"


def section(factory: Callable[[], Any]) -> Any:
    """A dataclass field whose default is ``factory()`` and over which a given mapping is laid
    (see the module doc): ``postprocess: PostProcessConfig = section(lambda: PostProcessConfig(iou_threshold=0.01))``."""
    return dataclasses.field(default_factory=factory, metadata={OVER_DEFAULT: True})


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _tagged_classes(tp: Any) -> Optional[Dict[str, type]]:
    """``{type value: dataclass}`` of a tagged section type (see the module doc), else None."""
    classes = [a for a in typing.get_args(tp) if a is not type(None)] if typing.get_origin(tp) is Union else [tp]
    tagged: Dict[str, type] = {}
    for cls in classes:
        if not dataclasses.is_dataclass(cls):
            return None
        fields = {f.name: f for f in dataclasses.fields(cls)}
        tag = fields.get("type")
        if tag is None or tag.default is not dataclasses.MISSING or tag.default_factory is not dataclasses.MISSING:
            return None
        hint = typing.get_type_hints(cls)["type"]
        if typing.get_origin(hint) is not typing.Literal:
            return None
        tagged.update({value: cls for value in typing.get_args(hint)})
    return tagged


def _convert_tagged(value: Mapping[str, Any], tagged: Dict[str, type], key: str, source: Optional[str]) -> Any:
    kind = value.get("type")
    if kind is None:
        known = {name: {f.name for f in dataclasses.fields(cls) if f.init} for name, cls in tagged.items()}
        fits = [name for name in tagged if all(k in known[name] for k in value)]
        if not fits:
            every = set().union(*known.values())
            stray = next((k for k in value if k not in every), None)
            if stray is not None:
                raise ConfigError(f"unknown key '{key}.{stray}' (known keys: {', '.join(sorted(every))})", source)
        if len(fits) != 1:
            found = f"its keys fit {', '.join(fits)}" if fits else "no one type has all its keys"
            raise ConfigError(f"'{key}' needs a 'type:' (one of {', '.join(tagged)}): {found}", source)
        value, kind = {**value, "type": fits[0]}, fits[0]
    if kind not in tagged:
        raise ConfigError(f"'{key}.type' must be one of {list(tagged)}, got {kind!r}", source)
    return _build(tagged[kind], value, key, source)


def _convert(value: Any, tp: Any, key: str, source: Optional[str]) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    tagged = _tagged_classes(tp) if isinstance(value, Mapping) else None
    if tagged:
        return _convert_tagged(value, tagged, key, source)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"'{key}' must be a mapping, got {type(value).__name__}", source)
        return _build(tp, value, key, source)
    if origin is Union:
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, key, source)
            except ConfigError as e:
                errors.append(e.message)
        raise ConfigError(f"'{key}': {value!r} matches none of {_type_name(tp)}", source)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"'{key}' must be one of {list(args)}, got {value!r}", source)
        return value
    if origin in (list, typing.List):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"'{key}' must be a list, got {type(value).__name__}", source)
        (inner,) = args or (Any,)
        return [_convert(v, inner, f"{key}[{i}]", source) for i, v in enumerate(value)]
    if origin in (tuple, typing.Tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"'{key}' must be a list, got {type(value).__name__}", source)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"'{key}' must have {len(args)} elements, got {len(value)}", source)
        return tuple(_convert(v, a, f"{key}[{i}]", source) for i, (v, a) in enumerate(zip(value, args)))
    if origin in (dict, typing.Dict):
        if not isinstance(value, Mapping):
            raise ConfigError(f"'{key}' must be a mapping, got {type(value).__name__}", source)
        kt, vt = args or (str, Any)
        return {_convert(k, kt, f"{key}.{k}", source): _convert(v, vt, f"{key}.{k}", source) for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"'{key}' must be true or false, got {value!r}", source)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"'{key}' must be an integer, got {value!r}", source)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"'{key}' must be a number, got {value!r}", source)
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):  # NaN compares false with every bound a section checks
            raise ConfigError(f"'{key}' must be a finite number, got {value!r}", source)
        return number
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"'{key}' must be a string, got {value!r}", source)
        return value
    raise TypeError(f"unsupported config field type {tp!r} at '{key}'")


def _build(cls: Type[T], data: Mapping[str, Any], prefix: str, source: Optional[str]) -> T:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(
            f"unknown key '{where}{unknown[0]}' (known keys: {', '.join(sorted(fields))})", source
        )
    missing = [n for n, f in fields.items() if n not in data
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(f"missing required key '{where}{missing[0]}'", source)
    kwargs = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else name
        field_ = fields[name]
        if field_.metadata.get(OVER_DEFAULT) and isinstance(value, Mapping):
            value = deep_merge(to_dict(field_.default_factory()), value, null_deletes=False)  # type: ignore[misc]
        kwargs[name] = _convert(value, hints[name], key, source)
    try:
        return cls(**kwargs)
    except ValueError as e:
        raise ConfigError(f"'{prefix or cls.__name__}': {e}", source) from None
    except TypeError as e:  # a required field is missing
        raise ConfigError(f"'{prefix or cls.__name__}': {e}", source) from None


def absent_optional_section(cls: type, data: Optional[Mapping[str, Any]], parts: Sequence[str]) -> Optional[str]:
    """The dotted name of the first section on the way to key ``parts`` that ``cls`` declares
    ``Optional[...] = None`` and ``data`` leaves out (or sets to null), when ``parts`` reaches
    below it; else None. Such a section's presence means something (``model.roi_head``: a
    two-stage detector), so one key set inside it would create it with every other key at its
    default: e.g. ``("model", "roi_head", "first_stage_precision")`` on a one-stage config
    gives ``"model.roi_head"``. The walk stops at a key it does not know (``from_dict`` names
    that) and at a union of several sections."""
    current: Any = cls
    value: Any = data
    for i, name in enumerate(parts[:-1]):
        if not dataclasses.is_dataclass(current):
            return None
        fields = {f.name: f for f in dataclasses.fields(current)}
        if name not in fields:
            return None
        tp = typing.get_type_hints(current)[name]
        sub = value.get(name) if isinstance(value, Mapping) else None
        args = [a for a in typing.get_args(tp) if a is not type(None)] if typing.get_origin(tp) is Union else [tp]
        if len(args) < len(typing.get_args(tp)) and fields[name].default is None and sub is None:
            return ".".join(parts[:i + 1])
        if len(args) != 1 or not dataclasses.is_dataclass(args[0]):
            return None
        current, value = args[0], sub
    return None


def from_dict(cls: Type[T], data: Optional[Mapping[str, Any]], source: Optional[str] = None) -> T:
    """Build the dataclass ``cls`` from ``data``, validating keys and types."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"a config must be a mapping at the top level, got {type(data).__name__}", source)
    return _build(cls, data, "", source)


def load_yaml(cls: Type[T], path: Union[str, Path], overrides: Sequence[Override] = ()) -> T:
    """Read a YAML file (``yaml.safe_load``; its ``_base_`` files merged in and ``overrides``
    applied, see :mod:`cornerpoint3d.config_compose`) and build ``cls`` from it."""
    return from_dict(cls, load_composed(path, overrides), str(path))


def to_dict(obj: Any) -> Any:
    """Plain-data (YAML/JSON-safe) form of a config dataclass."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj
