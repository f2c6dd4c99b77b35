"""Packages import downwards only: the package-level import graph of ``pipeline/`` and ``stages/``
(read with ``ast``, imports inside functions and lookups by name included; ``import_graph``) has
no cycle and follows ``LAYERS``."""
from __future__ import annotations

import textwrap
from pathlib import Path

from import_graph import (adjacency, cycle_in, describe_cycle, layer_violations, package_edges, package_of,
                          source_modules, strongly_connected)

ROOT = Path(__file__).resolve().parents[1]

LAYERS: tuple[tuple[str, ...], ...] = (
    ("pipeline", "errors", "polynomials", "native_output"),  # ``pipeline``: the namespace's own __init__
    ("params", "engine"),
    ("robots", "reduce"),
    ("contact", "dynamics"),
    ("mocap",),                 # a synthesised reference (the moonwalk) is posed on the robot's kinematics
    ("optimise",),
    ("sim",),
    ("field",),
    ("mapping",),
    ("linear",),
    ("report",),
    ("experiment",),
    ("stages",),
    ("cli",),
)
"""Lowest first. A package imports only packages of lower layers, never one of its own layer."""

EXCEPTIONS: dict[tuple[str, str], str] = {
    ("experiment", "stages"): "experiment.pipelines() reads the stage chains by name (importlib, REGISTRY_MODULE) so "
                              "that stages can import DEFAULT_PIPELINE; turning it round moves the default into stages "
                              "and makes loading an experiment import every stage",
}
"""(importing package, imported package) → why that import stands against the layer order."""


def test_every_package_has_exactly_one_layer():
    declared = [package for layer in LAYERS for package in layer]
    found = {package_of(module) for module in source_modules(ROOT)}
    twice = sorted({package for package in declared if declared.count(package) > 1})
    assert twice == [], "packages declared in two layers"
    assert found - set(declared) == set(), "packages without a layer"
    assert set(declared) - found == set(), "layers name packages that do not exist"


def test_package_graph_has_no_cycle():
    edges = {pair: imports for pair, imports in package_edges(ROOT).items() if pair not in EXCEPTIONS}
    graph = adjacency(edges)
    cycles = [describe_cycle(cycle_in(graph, component), edges) for component in strongly_connected(graph)]
    assert cycles == [], "import cycles between packages:\n" + "\n".join(cycles)


def test_packages_import_only_lower_layers():
    problems = layer_violations(package_edges(ROOT), LAYERS, EXCEPTIONS)
    assert problems == [], "imports against the layer order:\n" + "\n".join(problems)


def test_every_listed_exception_is_an_import_today_with_a_reason():
    edges = package_edges(ROOT)
    stale = [pair for pair in EXCEPTIONS if pair not in edges]
    assert stale == [], "exceptions no import needs any more (remove them)"
    assert all(reason.strip() for reason in EXCEPTIONS.values())


def write_tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


def test_graph_builder_finds_a_cycle_made_by_an_import_inside_a_function(tmp_path):
    root = write_tree(tmp_path, {
        "pipeline/__init__.py": "",
        "pipeline/alpha/__init__.py": "",
        "pipeline/alpha/one.py": "from pipeline.beta.two import helper\n",
        "pipeline/beta/__init__.py": "",
        "pipeline/beta/two.py": """\
            def helper():
                from pipeline.alpha import one
                return one
            """,
        "stages/__init__.py": "",
    })
    edges = package_edges(root)
    graph = adjacency(edges)
    components = strongly_connected(graph)
    assert components == [["alpha", "beta"]]
    words = describe_cycle(cycle_in(graph, components[0]), edges)
    assert words.splitlines()[0] == "alpha → beta → alpha"
    assert "pipeline.alpha.one:1 imports pipeline.beta.two" in words
    assert "pipeline.beta.two:2 imports pipeline.alpha.one" in words


def test_graph_builder_resolves_relative_imports_lookups_by_name_and_package_names(tmp_path):
    root = write_tree(tmp_path, {
        "pipeline/__init__.py": "",
        "pipeline/alpha/__init__.py": "",
        "pipeline/alpha/one.py": """\
            import importlib
            import numpy
            from ..beta import two
            from pipeline.gamma import THING
            REGISTRY = "stages"
            def registry():
                return importlib.import_module(REGISTRY)
            """,
        "pipeline/beta/__init__.py": "",
        "pipeline/beta/two.py": "from . import three\n",
        "pipeline/beta/three.py": "",
        "pipeline/gamma/__init__.py": "THING = 1\n",
        "stages/__init__.py": "",
    })
    edges = package_edges(root)
    assert sorted(edges) == [("alpha", "beta"), ("alpha", "gamma"), ("alpha", "stages")]
    assert [imp.imported for imp in edges[("alpha", "beta")]] == ["pipeline.beta.two"]
    assert [imp.imported for imp in edges[("alpha", "gamma")]] == ["pipeline.gamma"]


def test_layer_check_refuses_upward_and_same_layer_imports_unless_listed(tmp_path):
    root = write_tree(tmp_path, {
        "pipeline/__init__.py": "",
        "pipeline/low.py": "import pipeline.high\n",
        "pipeline/high.py": "import pipeline.peer\n",
        "pipeline/peer.py": "",
        "stages/__init__.py": "",
    })
    edges = package_edges(root)
    layers = (("pipeline", "low"), ("high", "peer"), ("stages",))
    problems = layer_violations(edges, layers, {})
    assert len(problems) == 2
    assert "pipeline.high:1 imports pipeline.peer" in problems[0] and "within layer" in problems[0]
    assert "pipeline.low:1 imports pipeline.high" in problems[1] and "upward" in problems[1]
    assert layer_violations(edges, layers, {("low", "high"): "r", ("high", "peer"): "r"}) == []
