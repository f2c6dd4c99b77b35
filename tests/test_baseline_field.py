"""Stage ``baseline_field`` (thesis fig. 5.5 on the core): the field built on the unoptimised
baseline exactly as the optimised motion's was, run in PyBullet, and the claim and figure the
report draws from it; on the tap dancer's quick core motion (``tapdance-small-quick`` up to
optimise)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.report.baseline_figure import FIG_BASELINE, fig_baseline_field
from pipeline.report.claims import baseline_field_claim
from pipeline.robots.multibody import load_multibody
from stage_context import Context
from stages import PIPELINES, baseline_field
from isolated_run import run_until


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """The quick chain up to fit_core_field (its one candidate: j 100, σ 0.1, ε 1)."""
    return run_until(tmp_path_factory.mktemp("quick"), "tapdance-small-quick", "fit_core_field", "tapdance")


def _walk_run(cycles):
    """A stand-in for validate_field's reference run (what the claim and the figure read of it)."""
    return SimpleNamespace(label="reference", cycles=cycles, run=SimpleNamespace(
        fell=False, fall_time_s=math.nan, t_s=np.linspace(0.0, 12.0, 121), q=np.zeros((121, 4))))


VALIDATION = SimpleNamespace(chosen=0, runs={"field": (_walk_run(11),)}, cycles_asked=12)
"""The optimised field's run as validate_field measured it on the quick chain: 11 cycles of 12."""


@pytest.fixture(scope="module")
def ran(quick, tmp_path_factory):
    ctx = Context(tmp_path_factory.mktemp("ctx"))
    out = baseline_field.run(baseline_field.BaselineFieldParams(cycles=3), ctx, optimise=quick.output("optimise"),
                             fit_core_field=quick.output("fit_core_field"), validate_field=VALIDATION)
    return out, ctx


def test_the_tap_dance_chain_runs_it_after_the_fields_validation():
    names = [s.name for s in PIPELINES["tapdance"]]
    assert names.index("validate_field") < names.index("baseline_field") < names.index("report")


def test_the_baselines_field_is_built_as_the_chosen_one_and_falls_from_both_starts(quick, ran):
    out, ctx = ran
    chosen = quick.output("fit_core_field").candidates[VALIDATION.chosen]
    assert (out.horizon, out.blend_width, out.input_ridge) == (chosen.settings.j, chosen.blend_width,
                                                               chosen.settings.input_ridge) == (100, 0.1, 1.0)
    # the data violate the equations of motion (1.99 N·m), and its linear steps miss the next knot
    # by 0.39 where the optimised motion's miss by 1.2e-4
    assert out.eom_residual_max_nm == pytest.approx(1.99, abs=0.01)
    assert out.defect_max == pytest.approx(0.393, abs=0.002) and out.optimised_defect_max < 2e-4
    assert [r.label for r in out.runs] == list(baseline_field.STARTS)
    # measured: the leg on the floor at 0.38 s from the baseline's first knot, 0.26 s from the optimised one
    assert [r.cycles for r in out.runs] == [0, 0] and all(r.run.fell for r in out.runs)
    assert [round(r.run.fall_time_s, 2) for r in out.runs] == [0.38, 0.26]
    assert all(r.run.fall_reason == "link leg touched the floor" for r in out.runs)
    assert np.array_equal(out.runs[1].run.q[0], np.asarray(quick.output("optimise").optimised.q[0], float))
    assert any("baseline_field: EoM residual of the baseline 1.99 N·m" in line for line in ctx.lines)


def test_the_claim_is_confirmed_by_the_runs_and_the_figure_shows_them(ran, tmp_path):
    out, _ = ran
    validation = VALIDATION
    (claim,) = baseline_field_claim(out, validation, 10)
    assert claim.figure == "5.5" and claim.confirmed            # the optimised field walks 11 of 12
    assert "from the baseline's first knot 0 cycles (fell at 0.38 s)" in claim.measured
    assert not baseline_field_claim(out, validation, 12)[0].confirmed     # 11 cycles < 12: not stable
    assert baseline_field_claim(None, validation, 10) == [] and baseline_field_claim(out, None, 10) == []
    walking = SimpleNamespace(**{**out.__dict__, "runs": (SimpleNamespace(label="x", cycles=10, run=SimpleNamespace(
        fell=False, fall_time_s=math.nan)),)})
    assert not baseline_field_claim(walking, validation, 10)[0].confirmed  # a baseline field that walks
    ((name, caption),) = fig_baseline_field(out, validation, load_multibody("tapdance_small"), tmp_path)
    assert name == FIG_BASELINE and (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert caption.startswith("Fig. 5.5 — PyBullet, tapdance_small: the clock-free field built on the "
                              "unoptimised human data (j 100, σ 0.1, ε 1; the data's EoM residual 1.99 N·m")
    assert fig_baseline_field(None, validation, load_multibody("tapdance_small"), tmp_path) == []
