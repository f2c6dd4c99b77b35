"""Claims about the tapdance-map chain (thesis 3.3) run on the reduced experiment
``tapdance-small-to-large-quick``: the map reduces the mismatch of eqs. 3.30–3.31 and holds off
its fitting points, Large keeps stepping in PyBullet under the mapped controller, and the report
states the thesis' period claim with the numbers it measured."""
from __future__ import annotations

import json

import pytest

from pipeline.engine.runner import run
from pipeline.experiment import load_experiment

pytestmark = pytest.mark.slow
EXPERIMENT = "tapdance-small-to-large-quick"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    root = tmp_path_factory.mktemp("structure-map")
    mp = pytest.MonkeyPatch()
    mp.setenv("PIPELINE_CACHE_DIR", str(root / "cache"))
    mp.setenv("PIPELINE_REPORTS_DIR", str(root / "reports"))
    try:
        first = run(load_experiment(EXPERIMENT))
        again = run(load_experiment(EXPERIMENT))
        doc = json.loads((root / "reports" / EXPERIMENT / "validation.json").read_text())
        report = (root / "reports" / EXPERIMENT / "report.md").read_text()
        yield first, again, doc, report, root / "reports" / EXPERIMENT
    finally:
        mp.undo()


def test_the_experiment_chooses_the_tapdance_map_chain():
    exp = load_experiment(EXPERIMENT)
    assert exp.pipeline == "tapdance-map"
    assert list(exp.params) == ["import", "reduce", "contact_schedule", "optimise", "fit_field", "map_structure",
                                "simulate_structure_map", "report_structure_map"]


def test_it_runs_end_to_end_passes_its_gating_criteria_and_is_cached_after(result):
    first, again, doc, _, out = result
    assert len(first.recomputed) == 8 and again.recomputed == ()
    failed = [c["id"] for c in doc["criteria"] if c["gating"] and not c["passed"]]
    assert doc["passed"] and not failed, failed
    for name in ("run.rrd", "validation.xml", "figures/fig3_8_source_motion.png", "figures/fig3_9_target_motion.png"):
        assert (out / name).stat().st_size > 0, name


def test_the_map_reduces_the_mismatch_and_holds_off_its_points(result):
    _, _, doc, _, _ = result
    m = doc["figures"]["map"]
    assert m["identity_residual_rms"] > 20 * m["residual_rms"]
    assert m["held_out_drift_rms"] < 3 * max(m["residual_drift_rms"], 1e-6) + 5e-3
    assert m["round_trip_max"] < 0.02


def test_large_steps_under_the_mapped_controller_and_the_period_claim_is_stated_with_numbers(result):
    _, _, doc, report, _ = result
    runs = doc["figures"]["runs"]
    assert not runs["mapped/reference"]["fell"] and runs["mapped/reference"]["cycles"] >= 10
    own, mapped = runs["own/reference"]["period_s"], runs["mapped/reference"]["period_s"]
    by_id = {c["id"]: c for c in doc["criteria"]}
    assert by_id["claim.mapped_period_error"]["value"] == pytest.approx(abs(mapped / own - 1), rel=1e-9)
    line = next(ln for ln in report.splitlines() if ln.startswith("- Sec. 3.3.2: with the mapped controller"))
    assert f"{mapped:.4g} s" in line and f"{own:.4g} s" in line
    e_mapped, e_unchanged = by_id["claim.mapped_period_error"]["value"], by_id["claim.unchanged_period_error"]["value"]
    confirmed = by_id["claim.mapped_period_error"]["passed"] and (e_unchanged is None or e_unchanged > e_mapped)
    assert ("— confirmed" in line) == confirmed
