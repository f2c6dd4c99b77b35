"""Experiment files become validated params, and every mistake in them is named precisely."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from pipeline.engine.stage import Stage
from pipeline.errors import ParamError, UnknownNameError
from pipeline.experiment import list_experiments, load_experiment


@dataclass(frozen=True)
class SolverParams:
    max_iterations: int = 30
    tol: float = 1e-6
    method: str = "sqp"


@dataclass(frozen=True)
class OptimiseParams:
    solver: SolverParams = field(default_factory=SolverParams)
    gain: float = 2.0
    weights: tuple[float, ...] = (1.0, 0.1)
    warm_start: bool = True
    robot: str | None = None

    def __post_init__(self):
        if self.gain <= 0:
            raise ParamError(f"gain must be positive, got {self.gain}")


@dataclass(frozen=True)
class ImportParams:
    clip: str = "tapdance.txt"
    samples: int = 64


def _noop(params, inputs, ctx):
    raise AssertionError("not run here")


STAGES = (
    Stage("import", 1, ImportParams, (), object, _noop),
    Stage("optimise", 1, OptimiseParams, ("import",), object, _noop),
)


def _write(d: Path, name: str, text: str) -> Path:
    p = d / f"{name}.toml"
    p.write_text(text)
    return p


def test_missing_tables_give_the_defaults(tmp_path):
    _write(tmp_path, "bare", 'description = "only defaults"\n')
    exp = load_experiment("bare", STAGES, directory=tmp_path)
    assert exp.name == "bare" and exp.description == "only defaults"
    assert exp.params == {"import": ImportParams(), "optimise": OptimiseParams()}
    assert exp.path == (tmp_path / "bare.toml").resolve()


def test_values_are_converted_to_the_annotated_types(tmp_path):
    _write(tmp_path, "typed", """
description = "typed"
[optimise]
gain = 3                # an int where a float is declared is fine
weights = [1, 0.5, 2]   # a TOML array becomes a tuple
robot = "two-link"
[optimise.solver]
max_iterations = 40
""")
    p = load_experiment("typed", STAGES, directory=tmp_path).params["optimise"]
    assert p.gain == 3.0 and type(p.gain) is float
    assert p.weights == (1.0, 0.5, 2.0) and type(p.weights) is tuple
    assert p.solver == SolverParams(max_iterations=40, tol=1e-6, method="sqp")
    assert p.robot == "two-link"


@pytest.mark.parametrize("table, line, message", [
    ("optimise.solver", 'max_iterations = "40"', r"\[optimise\.solver\]: key 'max_iterations' must be an integer, got '40'"),
    ("optimise", "warm_start = 1", r"\[optimise\]: key 'warm_start' must be true or false, got 1"),
    ("import", "clip = 3", r"\[import\]: key 'clip' must be a string, got 3"),
    ("optimise", "gain = true", r"\[optimise\]: key 'gain' must be a number, got True"),
    ("optimise", 'weights = [1, "a"]', r"key 'weights\[1\]' must be a number"),
])
def test_type_mismatches_name_file_table_and_key(tmp_path, table, line, message):
    path = _write(tmp_path, "bad", f"[{table}]\n{line}\n")
    with pytest.raises(ParamError, match=message) as info:
        load_experiment("bad", STAGES, directory=tmp_path)
    assert str(path) in str(info.value)


def test_unknown_key_lists_the_valid_keys(tmp_path):
    path = _write(tmp_path, "typo", "[optimise.solver]\nmax_iter = 40\n")
    with pytest.raises(ParamError) as info:
        load_experiment("typo", STAGES, directory=tmp_path)
    assert str(info.value) == (f"{path}: table [optimise.solver]: unknown key 'max_iter'; "
                               f"valid keys: max_iterations, tol, method (did you mean 'max_iterations'?)")


def test_unknown_table_lists_the_stage_tables(tmp_path):
    _write(tmp_path, "typo", "[optimize]\ngain = 1.0\n")
    with pytest.raises(ParamError, match=r"typo\.toml: unknown table \[optimize\]; valid tables: import, optimise"):
        load_experiment("typo", STAGES, directory=tmp_path)


def test_post_init_errors_are_prefixed_with_file_and_table(tmp_path):
    path = _write(tmp_path, "neg", "[optimise]\ngain = -1\n")
    with pytest.raises(ParamError) as info:
        load_experiment("neg", STAGES, directory=tmp_path)
    assert str(info.value) == f"{path}: table [optimise]: gain must be positive, got -1.0"


def test_extends_deep_merges_with_the_child_winning(tmp_path):
    _write(tmp_path, "base", """
description = "base"
[import]
samples = 128
[optimise]
gain = 3.0
weights = [1.0, 2.0, 3.0]
[optimise.solver]
max_iterations = 50
tol = 1e-8
""")
    _write(tmp_path, "child", """
description = "child"
extends = "base"
[optimise]
gain = 4.0
weights = [9.0]
[optimise.solver]
tol = 1e-4
""")
    exp = load_experiment("child", STAGES, directory=tmp_path)
    assert exp.description == "child" and exp.extends == ("base",)
    assert exp.params["import"] == ImportParams(samples=128)
    assert exp.params["optimise"] == OptimiseParams(
        solver=SolverParams(max_iterations=50, tol=1e-4), gain=4.0, weights=(9.0,))


def test_errors_in_an_extended_file_name_that_file(tmp_path):
    base = _write(tmp_path, "base", "[optimise]\nbogus = 1\n")
    _write(tmp_path, "child", 'extends = "base"\n')
    with pytest.raises(ParamError, match=r"unknown key 'bogus'") as info:
        load_experiment("child", STAGES, directory=tmp_path)
    assert str(info.value).startswith(str(base))


def test_extends_cycle_is_an_error(tmp_path):
    _write(tmp_path, "a", 'extends = "b"\n')
    _write(tmp_path, "b", 'extends = "a"\n')
    with pytest.raises(ParamError, match="cycle: a → b → a"):
        load_experiment("a", STAGES, directory=tmp_path)


def test_unknown_experiment_lists_the_available_ones(tmp_path):
    _write(tmp_path, "small", "")
    _write(tmp_path, "full", "")
    assert list_experiments(tmp_path) == ("full", "small")
    with pytest.raises(UnknownNameError) as info:
        load_experiment("smal", STAGES, directory=tmp_path)
    assert str(info.value) == "unknown experiment 'smal'; valid choices: full, small"


def test_a_path_loads_directly(tmp_path):
    path = _write(tmp_path, "direct", "[import]\nsamples = 8\n")
    assert load_experiment(str(path), STAGES).params["import"].samples == 8


def test_the_pipeline_key_picks_the_stage_chain_and_is_inherited(tmp_path, monkeypatch):
    """``pipeline = "…"`` chooses which stages validate and run the file; a child inherits it."""
    from pipeline import experiment

    chains = {"tapdance": STAGES, "other": STAGES[:1]}
    monkeypatch.setattr(experiment, "pipelines", lambda: chains)
    _write(tmp_path, "base", 'pipeline = "other"\n[import]\nsamples = 4\n')
    _write(tmp_path, "child", 'extends = "base"\n[import]\nsamples = 5\n')
    child = load_experiment("child", directory=tmp_path)
    assert child.pipeline == "other" and set(child.params) == {"import"}
    assert child.params["import"].samples == 5
    assert load_experiment("base", directory=tmp_path).pipeline == "other"
    # a table of a stage the chain does not have is an unknown table
    _write(tmp_path, "wrong", 'pipeline = "other"\n[optimise]\ngain = 1.0\n')
    with pytest.raises(ParamError, match=r"wrong.toml: unknown table \[optimise\]; valid tables: import"):
        load_experiment("wrong", directory=tmp_path)


def test_an_unknown_pipeline_names_the_file_and_lists_the_chains(tmp_path):
    from pipeline.experiment import pipeline_names

    path = _write(tmp_path, "bad", 'pipeline = "tap-dance"\n')
    with pytest.raises(ParamError) as info:
        load_experiment(str(path))
    assert str(info.value) == (f"{path.resolve()}: top-level key 'pipeline': unknown pipeline "
                               f"'tap-dance'; valid choices: {', '.join(pipeline_names())}")


def test_a_misspelt_extends_target_suggests_the_nearest_experiment_instead_of_listing_all(tmp_path):
    _write(tmp_path, "base", "[optimise]\ngain = 1.0\n")
    _write(tmp_path, "child", 'extends = "bse"\n')
    with pytest.raises(ParamError, match=r"extends 'bse', which is not an experiment; did you mean 'base'\? "
                                         r"\(2 experiments in .*: `pipeline list`\)"):
        load_experiment("child", STAGES, directory=tmp_path)


def test_a_top_level_key_that_belongs_in_a_table_names_the_table(tmp_path):
    _write(tmp_path, "flat", "gain = 1.0\n")
    with pytest.raises(ParamError, match=r"unknown top-level key \[gain\].*'gain' is a key of table \[optimise\]"):
        load_experiment("flat", STAGES, directory=tmp_path)
