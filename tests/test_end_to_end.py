"""Claims about a whole run of the reduced experiment ``tapdance-small-quick`` through the CLI:
it passes its validation, writes every report file, is fully cached the second time, and a change
reruns exactly the stages downstream of it.

The runs share one temporary cache and reports root (module fixture); they take about 80 s.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest

from pipeline.experiment import experiments_dir, load_experiment

pytestmark = pytest.mark.slow

EXPERIMENT = "tapdance-small-quick"
STAGES = ("import", "reduce", "contact_schedule", "optimise", "fit_core_field", "validate_field", "baseline_field",
          "hybrid_basin", "track", "report")
UPSTREAM_OF_VALIDATE = ("import", "reduce", "contact_schedule", "optimise", "fit_core_field")
PARAMS = load_experiment(EXPERIMENT).params
CYCLES = PARAMS["validate_field"].cycles


def pipeline_command() -> list[str]:
    script = Path(sys.executable).with_name("pipeline")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "pipeline.cli"]


@dataclass(frozen=True)
class Invocation:
    returncode: int
    stdout: str
    stderr: str
    seconds: float

    def cached(self) -> set[str]:
        return set(re.findall(r"^✓ (\w+)\s+cached", self.stdout, flags=re.M))

    def running(self) -> dict[str, str]:
        return dict(re.findall(r"^▶ (\w+)\s+running: (.*)$", self.stdout, flags=re.M))


class Cli:
    def __init__(self, root: Path):
        self.root = root
        self.cache = root / "cache"
        self.reports = root / "reports"
        self.env = {**os.environ, "PIPELINE_CACHE_DIR": str(self.cache),
                    "PIPELINE_REPORTS_DIR": str(self.reports), "RERUN_ANALYTICS": "false",
                    "MPLBACKEND": "Agg", "COLUMNS": "250"}

    def __call__(self, *args: str, timeout: float = 300) -> Invocation:
        """The CLI with ``args``; ``timeout`` [s] only guards against a hang (the quick chain from
        an empty cache takes about 80 s on two quiet cores, several times that on loaded ones);
        speed is measured by the benchmarks, not here."""
        t0 = time.perf_counter()
        proc = subprocess.run(pipeline_command() + list(args), cwd=self.root, env=self.env,
                              capture_output=True, text=True, timeout=timeout)
        return Invocation(proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - t0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every CLI call of this module, in order (each one depends on the cache the previous left)."""
    cli = Cli(tmp_path_factory.mktemp("e2e"))
    out = {"cli": cli}
    out["first"] = cli("run", EXPERIMENT)
    assert out["first"].returncode == 0, f"first run failed:\n{out['first'].stdout[-3000:]}\n{out['first'].stderr[-3000:]}"
    out["validation_first"] = (cli.reports / EXPERIMENT / "validation.json").read_bytes()
    out["second"] = cli("run", EXPERIMENT)
    out["status"] = cli("status", EXPERIMENT)
    out["index_before_force"] = sorted(p.name for p in (cli.cache / "index").iterdir())
    out["forced"] = cli("run", EXPERIMENT, "--force", "validate_field")
    out["index_after_force"] = sorted(p.name for p in (cli.cache / "index").iterdir())

    # a copy of the experiment with one [validate_field] parameter changed, under the same name (so it
    # shares the last-run records and the report directory): parent chain copied alongside
    exp_dir = cli.root / "experiments"
    exp_dir.mkdir()
    shutil.copy(experiments_dir() / "tapdance-small.toml", exp_dir / "tapdance-small.toml")
    shutil.copy(experiments_dir() / f"{EXPERIMENT}.toml", exp_dir / "quick-parent.toml")
    child = exp_dir / f"{EXPERIMENT}.toml"
    child.write_text('description = "the quick experiment, one more simulated cycle"\n'
                     f'extends = "quick-parent"\n\n[validate_field]\ncycles = {CYCLES + 1}\n')
    out["changed"] = cli("run", str(child))
    out["status_changed"] = cli("status", str(child))
    return out


@pytest.fixture(scope="module")
def report_dir(runs) -> Path:
    return runs["cli"].reports / EXPERIMENT


@pytest.fixture(scope="module")
def validation(runs) -> dict:
    return json.loads(runs["validation_first"])


def test_the_first_run_succeeds_and_computes_every_stage(runs):
    first = runs["first"]
    assert first.returncode == 0
    assert set(first.running()) == set(STAGES)
    assert all(reason == "never run" for reason in first.running().values())
    assert "Traceback" not in first.stdout + first.stderr
    assert f"recomputed {len(STAGES)} of {len(STAGES)} stages" in first.stdout


def test_the_report_directory_holds_every_report_file(report_dir):
    for name in ("report.md", "validation.json", "validation.xml", "run.rrd"):
        assert (report_dir / name).is_file(), f"{name} missing from {report_dir}"
        assert (report_dir / name).stat().st_size > 0
    assert (report_dir / "run.rrd").read_bytes()[:4] == b"RRF2"  # a rerun recording
    pngs = sorted((report_dir / "figures").glob("*.png"))
    assert len(pngs) >= 6, [p.name for p in pngs]
    report = (report_dir / "report.md").read_text(encoding="utf-8")
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/{png.name}" in report, f"report.md does not show {png.name}"
    assert f"# Core report — {EXPERIMENT}" in report
    assert "**PASS**" in report


def test_validation_passes_with_every_gating_criterion_met(validation):
    assert validation["experiment"] == EXPERIMENT
    gating = [c for c in validation["criteria"] if c["gating"]]
    failed = [f"{c['id']} = {c['value']!r} (required {c['comparison']} {c['threshold']!r})"
              for c in gating if not c["passed"]]
    assert not failed, "gating criteria failed: " + "; ".join(failed)
    assert validation["passed"] is True
    # the motion's 15 rows and its motor's, the field's cycles from the first knot, the clip's
    # tracking (θ1, θ2) and stance agreement; the 3 random starts' row does not gate
    # (robustness_gating = false: 3 starts cannot judge 19 of 20) nor does the field's period
    assert len(gating) == 19
    by_id = {c["id"]: c for c in validation["criteria"]}
    assert not by_id["pybullet.field.perturbed_survivors"]["gating"]
    assert not by_id["pybullet.field.step_period"]["gating"]
    assert by_id["tracking.rms.tilt"]["gating"] and by_id["human.stance_agreement"]["gating"]
    counts = validation["figures"]["criteria"]
    assert counts["gating"] == counts["gating_passed"] == len(gating)
    groups = {c["group"] for c in gating}
    assert groups == {"optimised motion", "pybullet", "tracking"}


def test_the_optimised_motion_solves_the_equations_of_motion_and_is_periodic(validation):
    motion = validation["figures"]["optimised"]
    assert motion["eom_residual_max"] <= 1e-6        # measured 5.0e-12 N·m
    assert motion["periodicity_error"] <= 1e-6       # measured 9.3e-12
    assert motion["max_abs_torque_nm"]["head_joint"] <= 1.5
    assert motion["min_normal_force_n"] >= 1.0
    by_id = {c["id"]: c for c in validation["criteria"]}
    assert by_id["motion.eom_residual_max"]["value"] == motion["eom_residual_max"]
    assert by_id["motion.periodicity"]["value"] == motion["periodicity_error"]
    # N intervals and the two duplicated pre-impact knots
    assert validation["figures"]["knots"] == PARAMS["import"].samples_per_cycle + 2
    assert validation["figures"]["optimiser"]["converged"] is True


def test_the_tracking_yardstick_holds_the_motion_in_pybullet_and_does_not_gate(validation):
    by_id = {c["id"]: c for c in validation["criteria"]}
    yardstick = by_id["pybullet.yardstick.cycles"]
    assert yardstick["gating"] is False and yardstick["group"] == "pybullet"
    # feed-forward + PD on the phase clock: 12 phase-clock cycles in 12 periods, no fall (measured)
    assert yardstick["value"] >= PARAMS["track"].cycles and yardstick["passed"]
    assert "no fall" in yardstick["description"]


def test_the_clock_free_field_keeps_rocking_in_pybullet_and_its_pieces_on_a_clock_do_not(validation):
    field = validation["figures"]["field"]
    assert field["cycles_asked"] == CYCLES and field["seed"] == PARAMS["validate_field"].perturbation_seed
    ref = field["field"]
    assert not ref["reference_fell"] and ref["reference_cycles"] >= PARAMS["report"].field_min_cycles, ref
    assert len(ref["perturbed_cycles"]) == PARAMS["validate_field"].perturbed_starts
    # the same pieces on a clock: the documented counter-example (measured: 1 cycle, then a fall)
    clocked = field["clocked"]
    assert clocked["reference_fell"] and clocked["reference_cycles"] < ref["reference_cycles"], clocked


def test_the_junit_file_has_one_testcase_per_criterion(report_dir, validation):
    root = ET.parse(report_dir / "validation.xml").getroot()
    criteria = validation["criteria"]
    assert root.tag == "testsuites" and root.get("name") == EXPERIMENT
    cases = root.findall("./testsuite/testcase")
    assert [c.get("name") for c in cases] == [c["id"] for c in criteria]
    assert int(root.get("tests")) == len(criteria)
    assert int(root.get("failures")) == sum(c["gating"] and not c["passed"] for c in criteria)
    for case, c in zip(cases, criteria):
        failure = case.find("failure")
        assert (failure is None) == (c["passed"] or not c["gating"]), c["id"]
        if failure is not None:
            assert failure.get("type") == "gating"
        assert (case.find("skipped") is not None) == (not c["passed"] and not c["gating"]), c["id"]
        assert case.get("classname") == f"{EXPERIMENT}.{c['group']}"
    suites = {s.get("name"): s for s in root.findall("testsuite")}
    assert set(suites) == {c["group"] for c in criteria}
    for name, suite in suites.items():
        gating = suite.find("./properties/property[@name='gating']").get("value")
        members = [c for c in criteria if c["group"] == name]
        assert gating == ("true" if all(c["gating"] for c in members) else "false")
        assert int(suite.get("tests")) == len(members)


def test_a_second_run_recomputes_nothing(runs):
    # (how long runs take is measured, not tested: README "Results", benchmarks/)
    second = runs["second"]
    assert second.returncode == 0
    assert "nothing to recompute" in second.stdout
    assert second.cached() == set(STAGES) and not second.running()


def test_status_then_reports_every_stage_fresh(runs):
    status = runs["status"]
    assert status.returncode == 0
    states = dict(re.findall(r"│\s*(\w+)\s*│\s*(fresh|stale)\s*│", status.stdout))
    assert states == {s: "fresh" for s in STAGES}, status.stdout


def test_forcing_validate_field_reruns_only_it_and_an_identical_result_keeps_the_rest_cached(runs):
    forced = runs["forced"]
    assert forced.returncode == 0
    assert forced.running() == {"validate_field": "forced"}
    assert forced.cached() == set(UPSTREAM_OF_VALIDATE) | {"baseline_field", "hybrid_basin", "track", "report"}
    assert f"recomputed 1 of {len(STAGES)} stages" in forced.stdout
    # PyBullet runs are deterministic: the same artefact, no new index entry
    assert runs["index_after_force"] == runs["index_before_force"]


def test_changing_a_validate_field_parameter_reruns_it_and_what_reads_it(runs, report_dir):
    changed = runs["changed"]
    assert changed.returncode == 0, changed.stderr[-2000:]
    assert changed.cached() == set(UPSTREAM_OF_VALIDATE) | {"track"}
    assert changed.running() == {"validate_field": f"params changed (cycles {CYCLES}→{CYCLES + 1})",
                                 "baseline_field": "input validate_field changed",
                                 "hybrid_basin": "input validate_field changed",
                                 "report": "input validate_field changed"}
    states = dict(re.findall(r"│\s*(\w+)\s*│\s*(fresh|stale)\s*│", runs["status_changed"].stdout))
    assert states == {s: "fresh" for s in STAGES}
    doc = json.loads((report_dir / "validation.json").read_text())
    assert doc["figures"]["field"]["cycles_asked"] == CYCLES + 1
