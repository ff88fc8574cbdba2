"""Config composition: a YAML file names bases and overrides their keys; ``--set KEY=VALUE`` on top.

Rules (the README's "Configs" section says the same for users):

- ``_base_: path.yaml`` or ``_base_: [a.yaml, b.yaml]`` at the top level of a file names its
  bases, resolved relative to that file. Bases are merged in order (a later base overrides an
  earlier one), then the file's own keys override them; a base may name bases of its own.
- Merging is deep: two mappings merge key by key, recursively; a list or a scalar replaces
  what was there as a whole (lists are never concatenated).
- A ``null`` value (``~``) deletes the key from the merged result, so the schema's default
  applies. That is the same as an explicit ``null`` for every field whose default is ``null``,
  and it lets a diff restore a default that a base changed (``eval: {split: ~}``). It holds in a
  file with no base, too: ``null`` always means "the default".
- A cycle of bases, a missing base, a base that is not a mapping, or a malformed ``_base_`` is a
  :class:`~cornerpoint3d.errors.ConfigError` naming the file whose ``_base_`` is wrong.
- ``--set a.b.c=VALUE`` (:func:`parse_set`) is one more override, ``{a: {b: {c: VALUE}}}``,
  merged by the same rules after the file; VALUE is parsed as YAML (``0.2``, ``true``,
  ``[1, 2]``, ``{kernel_sizes: [1, 3]}``, ``~`` for the default). Unknown keys are left for the
  schema, which names them as it does a bad key in a file.
- A ``migrate`` function given to :func:`load_composed` (old key names -> today's) is applied to
  each file's own mapping before it is merged, and to each override, so that a key in an older
  spelling takes its place where it was written (``engine.config_migration.rename_old_keys``).

Only ``yaml.safe_load``'s loader is used (:func:`safe_load_bounded`: the same loader, which also
refuses a document whose aliases expand to more than :data:`MAX_YAML_NODES` nodes, so a small file
cannot make the toolkit build a huge config); ``_base_`` chains are at most
:data:`MAX_BASE_DEPTH` files deep.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import yaml

from cornerpoint3d.errors import ConfigError

BASE_KEY = "_base_"
#: The most nodes a YAML document may stand for once its aliases are expanded.
MAX_YAML_NODES = 200_000
#: The longest chain of ``_base_`` files (a file, its base, the base's base, ...).
MAX_BASE_DEPTH = 32

#: One ``--set`` override: the dotted key split into its parts, and the parsed value.
Override = Tuple[Tuple[str, ...], Any]
#: A function mapping a (part of a) config in an older schema to today's (a new dict).
Migrate = Callable[[Mapping[str, Any]], Dict[str, Any]]


#: PyYAML's safe loader, its scanner and parser in C (libyaml) where PyYAML was built with it:
#: the same documents, several times faster to read than the pure-Python one
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _BoundedSafeLoader(_SafeLoader):
    """PyYAML's safe loader that counts the nodes of a document with its aliases expanded before
    building it: an alias shares its anchor's node, so nine levels of ten aliases each are a few
    hundred bytes standing for 10^9 values, which every later step (merging, checking, storing)
    would visit one by one."""

    def construct_document(self, node: yaml.Node) -> Any:
        _check_expanded_size(node)
        return super().construct_document(node)


def _check_expanded_size(root: yaml.Node) -> None:
    """Raise :class:`yaml.YAMLError` when ``root`` expands to more than :data:`MAX_YAML_NODES`
    nodes or refers to itself (sizes memoised per node, so the count takes linear time)."""
    sizes: Dict[int, int] = {}
    open_nodes: set = set()
    stack: List[Tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if key in sizes:
            continue
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [part for pair in node.value for part in pair]
        else:
            children = []
        if children_done:
            open_nodes.discard(key)
            sizes[key] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[key] > MAX_YAML_NODES:
                raise yaml.YAMLError(f"its aliases expand to more than {MAX_YAML_NODES} values "
                                     f"(line {node.start_mark.line + 1}); write the values out")
            continue
        if key in open_nodes:
            raise yaml.YAMLError(f"an alias refers to a node that contains it (line {node.start_mark.line + 1})")
        open_nodes.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)


def safe_load_bounded(text: str) -> Any:
    """``yaml.safe_load(text)``, refusing a document whose aliases expand past
    :data:`MAX_YAML_NODES` nodes, refer to themselves, or nest too deeply (:class:`yaml.YAMLError`)."""
    try:
        return yaml.load(text, Loader=_BoundedSafeLoader)  # a SafeLoader: plain data only
    except RecursionError:
        raise yaml.YAMLError("the document nests too deeply") from None


def _yaml_problem(error: yaml.YAMLError) -> str:
    return str(getattr(error, "problem", None) or error)


def read_yaml_mapping(path: Path) -> Dict[str, Any]:
    """The top-level mapping of one YAML file (``yaml.safe_load``), bases not resolved.

    Raises:
        ConfigError: the file cannot be read, is not YAML (with its line), is empty, or its
            top level is not a mapping.
    """
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise ConfigError(f"cannot read config: {e.strerror}", path) from None
    except UnicodeDecodeError as e:
        line = e.object[:e.start].count(b"\n") + 1
        raise ConfigError(f"not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start}); "
                          "save the file as UTF-8", path, line) from None
    try:
        data = safe_load_bounded(text)
    except yaml.YAMLError as e:
        line = getattr(getattr(e, "problem_mark", None), "line", None)
        raise ConfigError(f"not valid YAML: {_yaml_problem(e)}", path,
                          None if line is None else line + 1) from None
    if data is None:
        raise ConfigError("the config file is empty", path)
    if not isinstance(data, dict):
        raise ConfigError(f"a config must be a mapping at the top level, got {type(data).__name__}", path)
    return data


def deep_merge(base: Mapping[str, Any], override: Mapping[str, Any], null_deletes: bool = True) -> Dict[str, Any]:
    """``base`` with ``override`` merged in (a new dict; neither argument is changed).

    Mappings merge recursively, anything else replaces, and a ``None`` in ``override``
    deletes the key (also inside a mapping that ``base`` does not have); with
    ``null_deletes=False`` it replaces, as any other value.
    """
    merged = copy.deepcopy(dict(base))
    for key, value in override.items():
        if value is None and null_deletes:
            merged.pop(key, None)
        elif isinstance(value, Mapping):
            below = merged.get(key)
            merged[key] = deep_merge(below if isinstance(below, Mapping) else {}, value, null_deletes)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _base_paths(data: Mapping[str, Any], path: Path) -> List[Path]:
    """The files named by ``data``'s ``_base_`` (none: ``[]``), relative to ``path``'s folder."""
    names = data.get(BASE_KEY)
    if names is None:
        return []
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise ConfigError(f"'{BASE_KEY}' must be a file name or a list of file names, got {names!r}", path)
    return [path.parent / name for name in names]


def _composed(path: Path, chain: Tuple[Path, ...], migrate: Optional[Migrate] = None) -> Dict[str, Any]:
    """The mapping of ``path`` with its bases merged in; ``chain``: the files naming it, outermost first."""
    if len(chain) >= MAX_BASE_DEPTH:
        raise ConfigError(f"'{BASE_KEY}' chains more than {MAX_BASE_DEPTH} files deep "
                          f"(from {chain[0]}); merge some of them", chain[-1])
    data = read_yaml_mapping(path)
    if migrate is not None:
        data = migrate(data)
    merged: Dict[str, Any] = {}
    for base in _base_paths(data, path):
        if base.resolve() in {p.resolve() for p in chain + (path,)}:
            cycle = " -> ".join(str(p) for p in chain + (path, base))
            raise ConfigError(f"'{BASE_KEY}' makes a cycle: {cycle}", path)
        if not base.is_file():
            raise ConfigError(f"'{BASE_KEY}' names {base}, which does not exist", path)
        merged = deep_merge(merged, _composed(base, chain + (path,), migrate))
    return deep_merge(merged, {k: v for k, v in data.items() if k != BASE_KEY})


def load_composed(path: Union[str, Path], overrides: Sequence[Override] = (),
                  migrate: Optional[Migrate] = None) -> Dict[str, Any]:
    """The plain mapping a config file stands for: its bases merged, then ``overrides`` applied
    (each file and override through ``migrate`` first, if given)."""
    return apply_overrides(_composed(Path(path), (), migrate), overrides, migrate)


def parse_set(text: str) -> Override:
    """``"a.b.c=VALUE"`` -> ``(("a", "b", "c"), yaml.safe_load(VALUE))`` (one ``--set``).

    Raises:
        ValueError: no ``=``, an empty key part, an empty value, or a VALUE that is not YAML.
    """
    key, sep, value = text.partition("=")
    parts = tuple(key.strip().split("."))
    if not sep or not all(parts):
        raise ValueError(f"expected KEY=VALUE with a dotted KEY (e.g. eval.split=val), got {text!r}")
    if not value.strip():
        raise ValueError(f"{key}= needs a value (~ for the default)")
    try:
        return parts, safe_load_bounded(value)
    except yaml.YAMLError as e:
        raise ValueError(f"{key}: the value is not YAML: {_yaml_problem(e)}") from None


def override_text(override: Override) -> str:
    """``--set`` form of one override, for messages: ``a.b.c=VALUE``."""
    parts, value = override
    return f"{'.'.join(parts)}={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"


def apply_overrides(data: Mapping[str, Any], overrides: Sequence[Override],
                    migrate: Optional[Migrate] = None) -> Dict[str, Any]:
    """``data`` with each ``--set`` override merged in, in order (the rules of :func:`deep_merge`;
    each through ``migrate`` first, if given)."""
    merged = dict(data)
    for parts, value in overrides:
        nested: Any = value
        for part in reversed(parts):
            nested = {part: nested}
        merged = deep_merge(merged, migrate(nested) if migrate is not None else nested)
    return merged
