"""The engine recomputes exactly what is stale, says why, and never trusts a damaged cache.

A toy pipeline of four tiny numpy stages (import → optimise → clip → report) counts its calls.
"""
from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from pipeline.engine import hashing, runner, source
from pipeline.engine.stage import FileManifest, Stage
from pipeline.engine.store import ArtefactStore
from pipeline.errors import PipelineError, StageFailure, UnknownNameError
from pipeline.experiment import Experiment

CALLS: Counter = Counter()


@dataclass(frozen=True)
class Series:
    x: np.ndarray
    label: str


@dataclass(frozen=True)
class ImportParams:
    n: int = 8
    size: int = 1  # the artefact is n·size float64s


@dataclass(frozen=True)
class SolverParams:
    max_iterations: int = 30  # changes the work done, not the result
    tol: float = 1e-6


@dataclass(frozen=True)
class OptimiseParams:
    solver: SolverParams = field(default_factory=SolverParams)
    gain: float = 2.0
    fail: str = ""  # "" | "stage-failure" | "bug"


@dataclass(frozen=True)
class ClipParams:
    limit: float = 100.0


@dataclass(frozen=True)
class ReportParams:
    title: str = "toy"


def run_import(params, inputs, ctx):
    CALLS["import"] += 1
    return Series(np.arange(params.n * params.size, dtype=np.float64), "import")


def run_optimise(params, inputs, ctx):
    CALLS["optimise"] += 1
    x = inputs["import"].x
    with ctx.progress("iterating", params.solver.max_iterations) as bar:
        for i in range(params.solver.max_iterations):
            bar.advance(violation=1.0 / (i + 1))
            if params.fail == "stage-failure" and i == 3:
                raise StageFailure("did not converge", {"iteration": i, "violation": 0.25,
                                                        "status": "max step reached"})
    if params.fail == "bug":
        return 1 / 0
    ctx.log(f"converged in {params.solver.max_iterations} iterations")
    return Series(x * params.gain, "optimise")


def run_clip(params, inputs, ctx):
    CALLS["clip"] += 1
    return Series(np.minimum(inputs["optimise"].x, params.limit), "clip")


def run_report(params, inputs, ctx):
    CALLS["report"] += 1
    text = f"{params.title}: max {inputs['clip'].x.max():.1f}\n".encode()
    (ctx.report_dir / "summary.txt").write_bytes(text)
    return FileManifest({"summary.txt": hashlib.sha256(text).hexdigest()})


TOY = (
    Stage("import", 1, ImportParams, (), Series, run_import),
    Stage("optimise", 1, OptimiseParams, ("import",), Series, run_optimise),
    Stage("clip", 1, ClipParams, ("optimise",), Series, run_clip),
    Stage("report", 1, ReportParams, ("clip",), FileManifest, run_report, sink=True),
)


def experiment(name: str = "toy", **params) -> Experiment:
    """The toy experiment; ``params`` maps a stage name to its params instance."""
    return Experiment(name=name, description="toy", path=Path(f"{name}.toml"), params=dict(params))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PIPELINE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PIPELINE_REPORTS_DIR", str(tmp_path / "reports"))
    CALLS.clear()
    return ArtefactStore()


def go(exp: Experiment, stages=TOY, **kwargs):
    """Run with fresh call counts; returns (counts, console text, result)."""
    CALLS.clear()
    out = io.StringIO()
    result = runner.run(exp, stages=stages, console=Console(file=out, width=200), **kwargs)
    return {s.name: CALLS[s.name] for s in stages}, out.getvalue(), result


def reasons(exp: Experiment, stages=TOY) -> dict:
    return {s.stage: s.reasons for s in runner.status(exp, stages)}


ALL = {"import": 1, "optimise": 1, "clip": 1, "report": 1}
NONE = {"import": 0, "optimise": 0, "clip": 0, "report": 0}


def test_rerun_with_nothing_changed_recomputes_nothing(cache):
    counts, text, _ = go(experiment())
    assert counts == ALL
    assert "▶ import    running: never run" in text
    counts, text, result = go(experiment())
    assert counts == NONE
    assert "✓ optimise  cached (key " in text
    assert text.rstrip().endswith("nothing to recompute: all 4 stages cached")
    assert result.recomputed == ()
    assert np.array_equal(result.output("clip").x, np.arange(8) * 2.0)


def test_a_param_change_reruns_that_stage_and_downstream_only(cache):
    go(experiment())
    counts, text, _ = go(experiment(optimise=OptimiseParams(gain=3.0)))
    assert counts == {"import": 0, "optimise": 1, "clip": 1, "report": 1}
    assert "running: params changed (gain 2.0→3.0)" in text
    assert "running: input optimise changed" in text


def test_a_rerun_with_identical_output_keeps_downstream_cached(cache):
    go(experiment())
    exp = experiment(optimise=OptimiseParams(solver=SolverParams(max_iterations=40)))
    counts, text, _ = go(exp)
    assert counts == {"import": 0, "optimise": 1, "clip": 0, "report": 0}
    assert "running: params changed (solver.max_iterations 30→40)" in text


def test_status_names_the_changed_key_and_marks_downstream_pending(cache):
    assert reasons(experiment()) == {"import": ("never run",), "optimise": ("never run", "input import stale"),
                                     "clip": ("never run", "input optimise stale"),
                                     "report": ("never run", "input clip stale")}
    go(experiment())
    assert reasons(experiment()) == {"import": (), "optimise": (), "clip": (), "report": ()}
    exp = experiment(optimise=OptimiseParams(solver=SolverParams(max_iterations=40, tol=1e-7)))
    st = {s.stage: s for s in runner.status(exp, TOY)}
    assert st["import"].fresh and not st["optimise"].fresh
    assert st["optimise"].reasons == ("params changed (solver.max_iterations 30→40, solver.tol 1e-06→1e-07)",)
    assert st["clip"].reasons == ("input optimise stale",) and st["clip"].cache_key is None


def test_changing_a_stage_version_invalidates_it(cache):
    go(experiment())
    bumped = TOY[:2] + (dataclasses.replace(TOY[2], version=2),) + TOY[3:]
    assert reasons(experiment(), bumped)["clip"] == ("stage version changed (1→2)",)
    counts, _, _ = go(experiment(), bumped)
    assert counts == {"import": 0, "optimise": 0, "clip": 1, "report": 0}  # same output: report cached


def test_changed_package_versions_invalidate_every_stage(cache, monkeypatch):
    go(experiment())
    versions = {**hashing.package_versions(), "numpy": "9.9.9"}
    monkeypatch.setattr(hashing, "package_versions", lambda: dict(versions))
    expected = f'package versions changed (numpy "{np.__version__}"→"9.9.9")'
    assert reasons(experiment())["import"] == (expected,)
    counts, _, _ = go(experiment())
    assert counts == ALL


def test_a_corrupted_artefact_is_detected_reported_and_recomputed(cache):
    _, _, first = go(experiment(**{"import": ImportParams(n=1000)}))
    artefact = first.artefacts["optimise"]
    path = cache.object_path(artefact)
    data = bytearray(path.read_bytes())
    at = data.find((np.arange(1000) * 2.0).tobytes()) + 4000
    data[at] ^= 0x01  # one bit in the middle of the array
    path.write_bytes(bytes(data))

    exp = experiment(**{"import": ImportParams(n=1000)})
    why = f"artefact corrupt: artefact {artefact[:12]} is unreadable: BadZipFile: Bad CRC-32 for file 'x.npy'"
    assert reasons(exp)["optimise"] == (why,)
    counts, text, result = go(exp)
    assert f"warning: stage optimise: {why}: dropped, recomputing" in text
    assert counts == {"import": 0, "optimise": 1, "clip": 0, "report": 0}
    assert result.artefacts["optimise"] == artefact  # recomputed to the same content
    cache.verify(artefact)
    assert go(exp)[0] == NONE


def test_a_missing_artefact_is_recomputed(cache):
    _, _, first = go(experiment())
    cache.object_path(first.artefacts["import"]).unlink()
    assert reasons(experiment())["import"] == ("artefact missing",)
    assert go(experiment())[0] == {"import": 1, "optimise": 0, "clip": 0, "report": 0}


KILLED_WRITER = """
import sys, time
from pipeline.engine import codec, runner
import test_engine_cache as toy

def slow_write(encoded, f):
    real_write(encoded, f)  # the whole artefact lands in the temp file ...
    f.flush()
    print("MID-WRITE", flush=True)
    time.sleep(60)          # ... and the process dies before it is renamed

real_write, codec.write = codec.write, slow_write
runner.run(toy.experiment(**{"import": toy.ImportParams(n=1000, size=1000)}), stages=toy.TOY)
"""


def test_a_process_killed_mid_write_leaves_nothing_the_store_would_read(cache, tmp_path):
    here = Path(__file__).resolve().parent
    path = [str(here), str(here.parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in path if p)}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        for line in proc.stdout:
            if line.strip() == "MID-WRITE":
                break
        else:
            pytest.fail(f"writer ended early: {proc.stderr.read()}")
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL

    temps = cache.temp_files()
    assert len(temps) == 1 and temps[0].stat().st_size > 8_000_000  # the 8 MB artefact, unrenamed
    assert list(cache.objects.glob("*.npz")) == [] and cache.entries() == []

    exp = experiment(**{"import": ImportParams(n=1000, size=1000)})
    assert reasons(exp)["import"] == ("never run",)
    counts, _, _ = go(exp)
    assert counts == ALL
    report = cache.clean()
    assert (report.temp_files, report.objects, report.index_entries) == (1, 0, 0)
    assert cache.temp_files() == [] and len(cache.entries()) == 4


def test_a_stage_failure_caches_nothing_and_leaves_upstream_cached(cache, tmp_path):
    bad = experiment(optimise=OptimiseParams(fail="stage-failure"))
    with pytest.raises(StageFailure, match="did not converge"):
        go(bad)
    assert dict(CALLS) == {"import": 1, "optimise": 1}
    assert [e.stage for e in cache.entries()] == ["import"]
    failure = json.loads((tmp_path / "reports" / "toy" / "failure.json").read_text())
    assert failure["stage"] == "optimise" and failure["message"] == "did not converge"
    assert failure["details"] == {"iteration": 3, "violation": 0.25, "status": "max step reached"}
    assert reasons(experiment())["optimise"] == ("never run",)

    counts, text, _ = go(experiment())
    assert counts == {"import": 0, "optimise": 1, "clip": 1, "report": 1}
    assert not (tmp_path / "reports" / "toy" / "failure.json").exists()


def test_a_bug_in_a_stage_is_a_stage_failure_with_where_it_was_raised(cache, tmp_path):
    out = io.StringIO()
    with pytest.raises(StageFailure, match="ZeroDivisionError: division by zero") as info:
        runner.run(experiment(optimise=OptimiseParams(fail="bug")), stages=TOY,
                   console=Console(file=out, width=200))
    assert info.value.details["exception"] == "ZeroDivisionError"
    assert info.value.details["raised at"].startswith("test_engine_cache.py:")
    assert "failure details" in out.getvalue() and "raised at" in out.getvalue()
    assert "Traceback" in (tmp_path / "reports" / "toy" / "run.log").read_text()
    assert [e.stage for e in cache.entries()] == ["import"]


def test_until_stops_and_force_reruns_only_that_stage_when_its_output_is_unchanged(cache):
    counts, text, _ = go(experiment(), until="optimise")
    assert counts == {"import": 1, "optimise": 1, "clip": 0, "report": 0}
    go(experiment())
    counts, text, _ = go(experiment(), force=("optimise",))
    assert counts == {"import": 0, "optimise": 1, "clip": 0, "report": 0}
    assert "▶ optimise  running: forced" in text


def test_unknown_stage_names_list_the_valid_ones(cache):
    with pytest.raises(UnknownNameError) as info:
        go(experiment(), force=("optimize",))
    assert str(info.value) == "unknown stage 'optimize'; valid choices: clip, import, optimise, report"


def test_report_files_are_rechecked(cache, tmp_path):
    go(experiment())
    summary = tmp_path / "reports" / "toy" / "summary.txt"
    summary.write_text("edited by hand\n")
    assert reasons(experiment())["report"] == ("report file summary.txt modified",)
    summary.unlink()
    assert reasons(experiment())["report"] == ("report file summary.txt missing",)
    assert go(experiment())[0] == {"import": 0, "optimise": 0, "clip": 0, "report": 1}
    assert summary.read_text() == "toy: max 14.0\n"


def test_the_context_logs_to_the_run_log(cache, tmp_path):
    go(experiment())
    log = (tmp_path / "reports" / "toy" / "run.log").read_text()
    assert "[optimise] converged in 30 iterations" in log
    assert "▶ optimise  running: never run" in log


def test_clean_removes_unreferenced_objects_and_all_wipes(cache):
    go(experiment())
    orphan = cache.put(Series(np.ones(3), "orphan"))
    assert cache.has_object(orphan)
    report = cache.clean()
    assert (report.temp_files, report.objects, report.index_entries) == (0, 1, 0)
    assert not cache.has_object(orphan) and len(cache.entries()) == 4
    report = cache.clean(everything=True)
    assert report.objects == 4 and not cache.objects.exists() and not cache.index.exists()
    assert go(experiment())[0] == ALL


def test_cli_exit_codes_and_messages(cache, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from pipeline import cli, experiment as experiment_module

    (tmp_path / "exps").mkdir()
    (tmp_path / "exps" / "toy.toml").write_text('description = "a toy"\n[optimise]\nfail = "stage-failure"\n')
    monkeypatch.setattr(experiment_module, "experiments_dir", lambda: tmp_path / "exps")
    monkeypatch.setattr(experiment_module, "pipelines", lambda: {"tapdance": TOY})
    cli_runner = CliRunner()

    r = cli_runner.invoke(cli.app, ["run", "nope"])
    assert r.exit_code == 2 and "unknown experiment 'nope'; valid choices: toy" in r.output
    assert "Traceback" not in r.output
    r = cli_runner.invoke(cli.app, ["run", "toy"])
    assert r.exit_code == 1 and "did not converge" in r.output
    r = cli_runner.invoke(cli.app, ["status", "toy"])
    assert r.exit_code == 0 and "fresh" in r.output and "never run" in r.output
    r = cli_runner.invoke(cli.app, ["list"])
    assert r.exit_code == 0 and "a toy" in r.output and "report (sink)" in r.output
    r = cli_runner.invoke(cli.app, ["clean", "--all"])
    assert r.exit_code == 0 and "removed 0 temp files, 1 artefacts" in r.output


def test_editing_a_declared_data_file_reruns_that_stage_and_says_which_file(cache, tmp_path):
    """A stage's data files (a URDF, a motion clip) are part of its key: an edit reruns it."""
    data = tmp_path / "robot.urdf"
    data.write_text("<robot name='a'/>")
    stages = (Stage("import", 1, ImportParams, (), Series, run_import,
                    files=lambda params: {"robot": data}),) + TOY[1:]
    counts, _, _ = go(experiment(), stages)
    assert counts == ALL
    counts, _, _ = go(experiment(), stages)
    assert counts == NONE
    data.write_text("<robot name='b'/>")
    assert reasons(experiment(), stages)["import"] == ("file robot changed",)
    counts, text, _ = go(experiment(), stages)
    assert counts["import"] == 1 and "running: file robot changed" in text


def test_the_engine_imports_no_stages_and_runs_whatever_stages_it_is_handed():
    code = ("import sys; import pipeline.engine.runner, pipeline.engine.store, pipeline.experiment; "
            "print(sorted(m for m in sys.modules if m == 'stages' or m.startswith('stages.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stderr
    with pytest.raises(TypeError, match=r"load_experiment\('toy'\)"):
        runner.run("toy", stages=TOY)


@dataclass(frozen=True)
class Doubled:
    y: np.ndarray


def run_double(params: ClipParams, ctx, *, import_: Series, optimise: Series) -> Doubled:
    """A stage whose inputs come from its signature: ``import_`` takes stage ``import``."""
    CALLS["double"] += 1
    return Doubled(np.concatenate([import_.x, optimise.x]))


def test_a_stage_built_from_its_run_function_takes_its_inputs_from_the_signature(cache):
    double = Stage.from_function(run_double, name="double", version=1, params=ClipParams, output=Doubled)
    assert double.inputs == ("import", "optimise")
    assert dict(double.input_types) == {"import": Series, "optimise": Series}
    counts, _, result = go(experiment(), TOY[:2] + (double,))
    assert counts == {"import": 1, "optimise": 1, "double": 1}
    assert np.array_equal(result.output("double").y, np.concatenate([np.arange(8.0), np.arange(8.0) * 2]))
    mistyped = Stage.from_function(run_double, name="double", version=1, params=ClipParams, output=Doubled)
    report_first = (TOY[0], dataclasses.replace(TOY[1], output=FileManifest), mistyped)
    with pytest.raises(PipelineError, match="takes input 'optimise' as a Series, but stage 'optimise' "
                                            "outputs a FileManifest"):
        go(experiment(), report_first)


def test_editing_the_source_a_stage_runs_reruns_it_without_a_version_bump(cache, tmp_path, monkeypatch):
    module = tmp_path / "toy_code_stage.py"
    module.write_text("import numpy as np\n\ndef run(params, inputs, ctx):\n"
                      "    return inputs['import'].__class__(inputs['import'].x + 1.0, 'edited')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    mod = importlib.import_module("toy_code_stage")
    stages = (TOY[0], Stage("plus", 1, ClipParams, ("import",), Series, mod.run))
    go(experiment(), stages)
    assert reasons(experiment(), stages)["plus"] == ()
    module.write_text(module.read_text() + "# a comment is a change too\n")
    source._single.cache_clear()  # the engine hashes sources once per process
    assert reasons(experiment(), stages) == {"import": (), "plus": ("code changed (toy_code_stage.py)",)}
    _, text, result = go(experiment(), stages)
    assert result.recomputed == ("plus",) and "▶ plus    running: code changed (toy_code_stage.py)" in text


def test_a_sink_gets_the_earlier_stages_wall_times_which_are_not_cached_content(cache):
    seen = []

    def report(params, inputs, ctx):
        seen.append(dict(ctx.stage_seconds))
        return run_report(params, inputs, ctx)

    stages = TOY[:3] + (dataclasses.replace(TOY[3], run=report),)
    go(experiment(), stages)
    go(experiment(), stages, force=("report",))
    first, cached = seen
    assert set(first) == set(cached) == {"import", "optimise", "clip"}
    assert all(isinstance(t, float) and 0 <= t < 10 for t in first.values())
    indexed = {e.stage: e.duration_s for e in cache.entries()}
    assert cached == {n: indexed[n] for n in cached}  # a cached stage's time comes from the index


def test_downstream_stages_get_the_stored_artefact_whether_it_was_just_computed_or_cached(cache):
    """A stage's output reaches the next stage as it was stored: a Fortran-ordered array comes
    back C-ordered either way, so a computation sensitive to layout (a BLAS kernel's last bit, then
    a chaotic simulation) cannot differ between a fresh run and one from the cache."""
    seen = []

    def run_transposed(params, inputs, ctx):
        return Series(np.asfortranarray(np.arange(12.0).reshape(3, 4)), "transposed")

    def run_layout(params, inputs, ctx):
        seen.append(inputs["import"].x.flags.c_contiguous)
        return Series(inputs["import"].x.sum(axis=0), "layout")

    stages = (Stage("import", 1, ImportParams, (), Series, run_transposed),
              Stage("layout", 1, ClipParams, ("import",), Series, run_layout))
    go(experiment(), stages)
    go(experiment(), stages, force=("layout",))
    assert seen == [True, True]
