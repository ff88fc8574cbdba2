"""The import layers of ``cornerpoint3d`` (docs/architecture.md), read from the source with ``ast``.

Every ``import`` of every module counts, the ones inside functions and under
``if TYPE_CHECKING:`` too (a lazy import hides a dependency, it does not remove it);
relative imports are resolved. The rules:

1. each module belongs to a *unit* (a sub-package, or a top-level module) that has a layer
   in :data:`LAYERS`;
2. a module imports only its own unit and units of lower layers; a unit of the same
   layer only through an edge of :data:`SIBLING_IMPORTS`, each with its reason;
3. the module graph has no import cycle;
4. no module outside ``tests/`` has "test" in its name (pytest would collect it, and
   ``test`` is a command, not a module);
5. every sub-command of ``cornerpoint3d`` lives in ``cornerpoint3d.commands``;
6. the units below ``models`` (and ``examples``) never import torch or spconv, so the
   evaluator, the simulator and the file formats run without them.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, Iterator, List, Set, Tuple

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "cornerpoint3d"

#: lowest layer first; a set holds the units of one layer
LAYERS: List[Set[str]] = [
    {"cornerpoint3d", "errors"},  # the package itself (its version) and the user-error type
    {"folder_lock", "process_lifetime"},  # one writer per folder; child processes that die with their parent
    {"io_utils", "config_compose"},  # atomic files and strict reads; YAML composition (_base_, --set)
    {"config_schema"},  # typed config sections from plain data
    {"geometry"},
    {"data", "metrics", "sim"},
    {"models", "examples"},  # examples: the built-in evaluation example and its generator
    {"engine"},
    {"viz"},  # above engine: viz.heatmaps runs a checkpoint to draw its heatmap
    {"study"},
    {"commands"},
    {"__main__"},  # python -m cornerpoint3d
]

#: the imports allowed between two units of one layer: (importing unit, imported module) -> why
SIBLING_IMPORTS: Dict[Tuple[str, str], str] = {
    ("metrics", "cornerpoint3d.data.formats.kitti"):
        "the evaluator reads KITTI label and result files (the one parser of the format)",
    ("metrics", "cornerpoint3d.data.splits"): "the evaluator reads split files (frame-id lists)",
    ("sim", "cornerpoint3d.data.formats.kitti"): "the simulator writes its labels as KITTI label files",
}


def _module_name(path: Path) -> Tuple[str, bool]:
    """(dotted name, is a package ``__init__``) of a file under ``PACKAGE``."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_package else parts), is_package


def _modules() -> Dict[str, Tuple[Path, bool]]:
    return {name: (path, is_pkg) for path in sorted(PACKAGE.rglob("*.py"))
            for name, is_pkg in [_module_name(path)]}


#: third-party packages only ``models`` and the layers above it may import
TORCH_PACKAGES = ("torch", "spconv")


def _imported(node: ast.AST, module: str, is_package: bool) -> Iterator[str]:
    """Dotted names an import statement names: the module, and ``module.name`` for ``from`` imports."""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names)
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = module.split(".") if is_package else module.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        yield target
        yield from (f"{target}.{alias.name}" for alias in node.names)


def import_graph() -> Dict[str, Set[str]]:
    """Module -> the modules of ``cornerpoint3d`` it imports (anywhere in its body)."""
    modules = _modules()
    graph: Dict[str, Set[str]] = {name: set() for name in modules}
    for name, (path, is_package) in modules.items():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            for target in _imported(node, name, is_package):
                parts = target.split(".")
                while parts and ".".join(parts) not in modules:
                    parts.pop()  # a name imported from a module, not a module
                if parts and ".".join(parts) != name:
                    graph[name].add(".".join(parts))
    return graph


def third_party_imports() -> Dict[str, Set[str]]:
    """Module -> the top-level names of the packages outside ``cornerpoint3d`` it imports."""
    found: Dict[str, Set[str]] = {}
    for name, (path, is_package) in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.level:
                continue
            for target in _imported(node, name, is_package):
                top = target.split(".")[0]
                if top and top != "cornerpoint3d":
                    found.setdefault(name, set()).add(top)
    return found


def unit(module: str) -> str:
    """``cornerpoint3d.engine.trainer`` -> ``engine``; ``cornerpoint3d.errors`` -> ``errors``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def layer_of() -> Dict[str, int]:
    return {u: i for i, units in enumerate(LAYERS) for u in units}


def test_every_unit_has_a_layer():
    layers = layer_of()
    missing = sorted({unit(m) for m in _modules()} - set(layers))
    assert not missing, f"place these in LAYERS (tests/test_layers.py, docs/architecture.md): {missing}"


def test_no_module_imports_a_higher_layer_or_a_sibling():
    layers = layer_of()
    bad = []
    used_exceptions = set()
    for module, targets in sorted(import_graph().items()):
        a = unit(module)
        for target in sorted(targets):
            b = unit(target)
            if a == b or layers.get(b, -1) < layers.get(a, -1):
                continue
            if layers.get(b) == layers.get(a) and (a, target) in SIBLING_IMPORTS:
                used_exceptions.add((a, target))
                continue
            kind = "same layer" if layers.get(b) == layers.get(a) else "higher layer"
            bad.append(f"{module} -> {target} ({kind}: {a} -> {b})")
    assert not bad, "imports against the layers of docs/architecture.md:\n" + "\n".join(bad)
    stale = sorted(set(SIBLING_IMPORTS) - used_exceptions)
    assert not stale, f"SIBLING_IMPORTS lists edges no module has any more: {stale}"


def strongly_connected_components(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Tarjan's algorithm, iterative; the components with more than one module (or a self-loop)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    on_stack: Set[str] = set()
    stack: List[str] = []
    found: List[List[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in graph.get(node, ()):
                    found.append(sorted(component))
    return found


def test_scc_finds_a_hidden_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert strongly_connected_components(graph) == [["a", "b", "c"]]
    assert strongly_connected_components({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    cycles = strongly_connected_components(import_graph())
    assert not cycles, "modules that import each other (directly or around a loop):\n" + \
        "\n".join(" <-> ".join(c) for c in cycles)


def test_no_module_named_test_outside_tests():
    named = sorted(str(p.relative_to(ROOT)) for folder in ("src", "benchmarks") if (ROOT / folder).is_dir()
                   for p in (ROOT / folder).rglob("*.py") if "test" in p.stem.lower())
    assert not named, f"modules named like tests outside tests/: {named}"


def test_every_command_lives_in_commands():
    from cornerpoint3d.commands.main import COMMANDS

    outside = {name: module for name, (module, _) in COMMANDS.items()
               if not module.startswith("cornerpoint3d.commands.")}
    assert not outside, f"sub-commands outside cornerpoint3d.commands: {outside}"
    missing = [module for module, _ in COMMANDS.values() if module not in _modules()]
    assert not missing, f"COMMANDS names modules that do not exist: {missing}"


def test_lower_layers_never_import_torch():
    layers = layer_of()
    torch_free = {u for u, i in layers.items() if i < layers["models"]} | {"examples"}
    bad = sorted(f"{module} imports {', '.join(sorted(tops & set(TORCH_PACKAGES)))}"
                 for module, tops in third_party_imports().items()
                 if unit(module) in torch_free and tops & set(TORCH_PACKAGES))
    assert not bad, "torch below the models layer:\n" + "\n".join(bad)
