"""Each package's ``__init__`` names its public API: a docstring line per module (``- ``module``
what it is for: ``Name``, …``) and an ``__all__`` of what it holds — read with ``ast``, nothing
is imported."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

LIBRARY = Path(__file__).resolve().parents[1] / "pipeline"
INITS = sorted(LIBRARY.glob("*/__init__.py")) + [LIBRARY / "__init__.py"]


def members(init: Path) -> dict[str, Path]:
    """A package's modules and subpackages: name → file."""
    found = {p.stem: p for p in init.parent.glob("*.py") if p.name != "__init__.py"}
    found.update({p.parent.name: p for p in init.parent.glob("*/__init__.py")})
    return found


def bound_names(path: Path) -> set[str]:
    """The names a module binds at its top level (definitions, assignments, imports)."""
    names = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                elts = target.elts if isinstance(target, ast.Tuple) else [target]
                names.update(e.id for e in elts if isinstance(e, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
    return names


def module_lines(doc: str) -> dict[str, str]:
    """The docstring's ``- ``module`` …`` items (wrapped lines joined): module → its text."""
    items = {}
    for item in re.split(r"\n- ", "\n" + doc)[1:]:
        text = " ".join(item.split("\n\n")[0].split())
        match = re.match(r"``(\w+)``", text)
        if match:
            items[match.group(1)] = text
    return items


def all_of(init: Path) -> list[str] | None:
    for node in ast.parse(init.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return ast.literal_eval(node.value)
    return None


@pytest.mark.parametrize("init", INITS, ids=lambda p: p.parent.name)
def test_the_docstring_has_a_line_for_every_module(init):
    doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
    assert sorted(set(members(init)) - set(module_lines(doc))) == []


@pytest.mark.parametrize("init", INITS, ids=lambda p: p.parent.name)
def test_the_names_a_module_line_gives_are_defined_in_that_module(init):
    doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
    missing = []
    for module, text in module_lines(doc).items():
        if ": " in text:
            names = re.findall(r"``([A-Za-z_]\w*)``", text.rsplit(": ", 1)[1])
            defined = bound_names(members(init)[module])
            missing += [f"{module}.{name}" for name in names if name not in defined]
    assert missing == []


@pytest.mark.parametrize("init", INITS, ids=lambda p: p.parent.name)
def test_all_names_only_the_package_s_modules_and_what_its_init_binds(init):
    exported = all_of(init)
    assert exported, "no __all__"
    assert sorted(set(exported) - set(members(init)) - bound_names(init)) == []
