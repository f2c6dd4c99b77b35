"""The package-level import graph of a source tree, read with ``ast`` (nothing is imported).

Every module under the top-level packages (``pipeline``, ``stages``) is parsed and every import
in it is an edge, wherever it sits (module level, inside a function, under ``TYPE_CHECKING``):

- ``import a.b.c`` and ``from a.b import c`` (relative forms resolved against the module), each
  resolved to the deepest module of the tree it names (``from a.b import c`` is ``a.b.c`` when
  that is a module, else ``a.b``);
- ``importlib.import_module(name)`` when ``name`` is a string literal or a module-level string
  constant (a lookup by name is a dependency all the same).

A module's package is ``stages`` for anything under ``stages/``, the first component below
``pipeline`` otherwise (``pipeline.sim.flow`` → ``sim``, ``pipeline.errors`` → ``errors``), and
``pipeline`` for the namespace's own ``__init__``. Imports within a package are not edges.
"""
from __future__ import annotations

import ast
import itertools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

TOP_PACKAGES = ("pipeline", "stages")
"""The top-level packages whose modules make the graph; ``stages`` is one package as a whole."""


@dataclass(frozen=True, order=True)
class Import:
    """One import statement: module ``importer`` (at ``line``) imports module ``imported``."""

    importer: str
    imported: str
    line: int

    def __str__(self) -> str:
        return f"{self.importer}:{self.line} imports {self.imported}"


def module_name(root: Path, path: Path) -> str:
    """``pipeline/sim/flow.py`` → ``pipeline.sim.flow``; a package's ``__init__.py`` → the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_modules(root: Path, tops: tuple[str, ...] = TOP_PACKAGES) -> dict[str, Path]:
    """Every module of the top-level packages under ``root``: dotted name → file."""
    found = {}
    for top in tops:
        for path in sorted((root / top).rglob("*.py")):
            found[module_name(root, path)] = path
    return found


def package_of(module: str) -> str:
    """The package a module belongs to (see the module docstring)."""
    parts = module.split(".")
    if parts[0] != "pipeline":
        return parts[0]
    return parts[1] if len(parts) > 1 else "pipeline"


def deepest_known(name: str, known: set[str]) -> str | None:
    """The longest dotted prefix of ``name`` that is a module of the tree, or None (not ours)."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        prefix = ".".join(parts[:end])
        if prefix in known:
            return prefix
    return None


def relative_base(module: str, is_package: bool, level: int) -> str:
    """The package a ``from .{level}`` import in ``module`` starts from."""
    parts = module.split(".") if is_package else module.split(".")[:-1]
    return ".".join(parts[:len(parts) - (level - 1)])


def string_constants(tree: ast.Module) -> dict[str, str]:
    """Module-level ``NAME = "text"`` assignments."""
    constants = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    constants[target.id] = node.value.value
    return constants


def is_import_module(call: ast.Call) -> bool:
    """``importlib.import_module(...)`` or a bare ``import_module(...)``."""
    func = call.func
    if isinstance(func, ast.Attribute):
        return func.attr == "import_module" and isinstance(func.value, ast.Name) and func.value.id == "importlib"
    return isinstance(func, ast.Name) and func.id == "import_module"


def named_targets(node: ast.AST, module: str, is_package: bool, constants: dict[str, str]) -> list[str]:
    """The dotted names one AST node imports (empty for a node that imports nothing)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            base = ".".join(p for p in (relative_base(module, is_package, node.level), node.module) if p)
        return [f"{base}.{alias.name}" for alias in node.names] + [base]
    if isinstance(node, ast.Call) and is_import_module(node) and node.args:
        arg = node.args[0]
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            return [arg.value]
        if isinstance(arg, ast.Name) and arg.id in constants:
            return [constants[arg.id]]
    return []


def imports_of(module: str, path: Path, known: set[str]) -> list[Import]:
    """Every import of one module that resolves to a module of the tree."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    constants = string_constants(tree)
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(tree):
        targets = named_targets(node, module, is_package, constants)
        if isinstance(node, ast.ImportFrom):
            # ``from a import b``: ``a.b`` when it is a module, else ``a`` (the last target).
            *names, base = targets
            submodules = [n for n in names if n in known]
            targets = submodules + ([base] if len(submodules) < len(names) else [])
        for target in targets:
            resolved = deepest_known(target, known)
            if resolved is not None and resolved != module:
                found.add(Import(module, resolved, getattr(node, "lineno", 0)))
    return sorted(found)


def package_edges(root: Path, tops: tuple[str, ...] = TOP_PACKAGES) -> dict[tuple[str, str], list[Import]]:
    """(importing package, imported package) → the imports that make the edge."""
    modules = source_modules(root, tops)
    known = set(modules)
    edges: dict[tuple[str, str], list[Import]] = defaultdict(list)
    for module, path in modules.items():
        for imp in imports_of(module, path, known):
            src, dst = package_of(imp.importer), package_of(imp.imported)
            if src != dst:
                edges[(src, dst)].append(imp)
    return dict(edges)


def adjacency(edges) -> dict[str, set[str]]:
    """Package → the packages it imports."""
    graph: dict[str, set[str]] = defaultdict(set)
    for src, dst in edges:
        graph[src].add(dst)
        graph.setdefault(dst, set())
    return dict(graph)


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one package: each is a cycle."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph.get(node, ())):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def cycle_in(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One closed path through a component's first package: [a, b, …, a] (shortest, by BFS)."""
    start = component[0]
    members = set(component)
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for succ in sorted(graph[node] & members):
                if succ == start:
                    back = [node]
                    while back[-1] != start:
                        back.append(previous[back[-1]])
                    return back[::-1] + [start]
                if succ not in previous:
                    previous[succ] = node
                    following.append(succ)
        frontier = following
    raise ValueError(f"{component} is not a cycle")


def describe_cycle(path: list[str], edges: dict[tuple[str, str], list[Import]]) -> str:
    """A cycle in words: each step and the modules responsible for it."""
    lines = [" → ".join(path)]
    for src, dst in itertools.pairwise(path):
        lines.append(f"  {src} → {dst}: " + "; ".join(str(imp) for imp in edges[(src, dst)]))
    return "\n".join(lines)


def layer_violations(edges: dict[tuple[str, str], list[Import]], layers: tuple[tuple[str, ...], ...],
                     exceptions: dict[tuple[str, str], str]) -> list[str]:
    """Every import that does not go to a strictly lower layer (same layer or upward), in words,
    except the listed package pairs."""
    layer = {package: i for i, members in enumerate(layers) for package in members}
    problems = []
    for (src, dst), imports in sorted(edges.items()):
        if (src, dst) in exceptions or layer[src] > layer[dst]:
            continue
        how = "within layer" if layer[src] == layer[dst] else "upward, to layer"
        for imp in imports:
            problems.append(f"{imp} ({src}, layer {layer[src]} → {dst}: {how} {layer[dst]})")
    return problems
