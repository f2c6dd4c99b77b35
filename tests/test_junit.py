"""``validation.xml`` read the way a CI test reporter reads it: a run whose gating criteria all pass
is green even though its informational baseline rows are not met (the expected control result),
and a failed gating criterion is exactly one ``<failure>``."""
from __future__ import annotations

import xml.etree.ElementTree as ET

from pipeline.report.criteria import Criterion
from pipeline.report.validation_files import write_validation_xml


def _criteria(eom_residual: float) -> list[Criterion]:
    gating = [
        Criterion("motion.eom_residual_max", "max equation-of-motion residual", eom_residual, 1e-6, "<=",
                  "N·m", eom_residual <= 1e-6, "optimised motion"),
        Criterion("motion.max_abs_torque", "max |τ|", 0.205, 1.5, "<=", "N·m", True, "optimised motion"),
        Criterion("pybullet.reference_cycles", "cycles from the reference start", 33, 30, ">=", "cycles",
                  True, "pybullet"),
    ]
    informational = [
        Criterion("baseline.motion.eom_residual_max", "baseline EoM residual", 1.99, 1e-6, "<=", "N·m",
                  False, "baseline", gating=False),
        Criterion("baseline.pybullet.reference_cycles", "baseline cycles", 1, 30, ">=", "cycles", False,
                  "baseline", gating=False),
        Criterion("hybrid.optimised.reference.cycles", "hybrid-model cycles", 34, 30, ">=", "cycles", True,
                  "pinocchio hybrid closed loop", gating=False),
    ]
    return gating + informational


def _ci_reading(path) -> dict:
    """What a JUnit reporter counts: <failure>/<error>/<skipped> elements under test cases."""
    root = ET.parse(path).getroot()
    cases = list(root.iter("testcase"))
    return {"tests": len(cases),
            "failures": sum(len(c.findall("failure")) for c in cases),
            "errors": sum(len(c.findall("error")) for c in cases),
            "skipped": sum(len(c.findall("skipped")) for c in cases),
            "root": {k: int(root.get(k)) for k in ("tests", "failures", "errors", "skipped")},
            "suites": {s.get("name"): {k: int(s.get(k)) for k in ("tests", "failures", "errors", "skipped")}
                       for s in root.findall("testsuite")},
            "cases": {c.get("name"): c for c in cases}}


def test_a_passing_run_is_green_and_its_informational_rows_are_skipped_with_their_figures(tmp_path):
    path = write_validation_xml(tmp_path / "validation.xml", "toy", _criteria(6.6e-12))
    ci = _ci_reading(path)
    assert (ci["tests"], ci["failures"], ci["errors"], ci["skipped"]) == (6, 0, 0, 2)
    assert ci["root"] == {"tests": 6, "failures": 0, "errors": 0, "skipped": 2}
    assert ci["suites"]["baseline"] == {"tests": 2, "failures": 0, "errors": 0, "skipped": 2}
    assert ci["suites"]["pinocchio hybrid closed loop"] == {"tests": 1, "failures": 0, "errors": 0, "skipped": 0}
    skipped = ci["cases"]["baseline.motion.eom_residual_max"].find("skipped")
    assert skipped.get("message") == ("informational, not gating: baseline.motion.eom_residual_max: "
                                      "1.99 N·m, required ≤ 1e-06 N·m")
    for case in ci["cases"].values():  # every row carries its figure, passed or not
        assert ":" in case.find("system-out").text
    assert ci["cases"]["baseline.pybullet.reference_cycles"].find("system-out").text == \
        "baseline cycles: 1 cycles ≥ 30 cycles"


def test_a_failed_gating_criterion_is_the_one_failure(tmp_path):
    path = write_validation_xml(tmp_path / "validation.xml", "toy", _criteria(1e-3))
    ci = _ci_reading(path)
    assert (ci["failures"], ci["errors"], ci["skipped"]) == (1, 0, 2)
    assert ci["root"]["failures"] == 1 and ci["suites"]["optimised motion"]["failures"] == 1
    failure = ci["cases"]["motion.eom_residual_max"].find("failure")
    assert failure.get("type") == "gating"
    assert failure.get("message") == "motion.eom_residual_max: 0.001 N·m, required ≤ 1e-06 N·m"
    assert sum(s["failures"] for s in ci["suites"].values()) == ci["root"]["failures"]
