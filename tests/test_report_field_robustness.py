"""The clock-free field's push and model-error rows and figure (``pipeline.report.recorded_walk_robustness``)
on synthetic ``validate_field`` results."""
from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.report.recorded_walk_criteria import criteria_by_id
from pipeline.report.recorded_walk_part import RecordedReportParams
from pipeline.report.recorded_walk_robustness import FIG_PUSHES, fig_pushes, robustness_criteria
from pipeline.sim.core_pushes import CorePushSearch
from stages.validate_field import FieldValidation


def _run(cycles: int, label: str, fell: bool = False):
    return SimpleNamespace(label=label, cycles=cycles, speed_ratio=1.0,
                           run=SimpleNamespace(fell=fell, fall_time_s=1.3 * cycles if fell else math.nan,
                                               fall_reason="base pitch" if fell else ""))


def _validation(recovered: dict, error_cycles=None) -> FieldValidation:
    """``recovered``: {(direction, phase): largest recovered N·s}; the failed bound 1/64 N·s above."""
    pushes = tuple(CorePushSearch(d, ph, ns, ns + 0.5 / 64, np.array([[0.5, 0.0], [ns, 1.0]]), "fell", 14)
                   for (d, ph), ns in recovered.items())
    errors = tuple(_run(n, f"case {i}", fell=n < 30) for i, n in enumerate(error_cycles or ()))
    base = FieldValidation(robot="tapdance_small", runs={"field": (_run(32, "reference"),), "clocked": (_run(3, "reference", True),)},
                           cycles_asked=34, perturbation_seed=3, perturbation_fraction=0.1,
                           perturbation_discarded=0, period_s=1.3, travel_m=0.0)
    out = replace(base, pushes=pushes, push_max_ns=0.5, push_iterations=6, push_after_cycles=3,
                  recovery_cycles=10) if pushes else base
    if errors:
        out = replace(out, model_errors=errors, mass_fraction=0.1, friction_fraction=0.3)
    return out


PARAMS = RecordedReportParams(field_min_cycles=30, min_push_ns=0.2)
BOTH = {(1, 0.1): 0.3, (-1, 0.1): 0.25, (1, 0.75): 0.21875, (-1, 0.75): 0.4}


def test_the_push_rows_take_the_smallest_phase_per_direction_against_the_target():
    c = criteria_by_id(robustness_criteria(PARAMS, _validation(BOTH)))
    plus, minus = c["pybullet.field.push_recovery.plus_x"], c["pybullet.field.push_recovery.minus_x"]
    assert plus.value == 0.21875 and plus.passed and plus.gating and plus.threshold == 0.2
    assert minus.value == 0.25 and minus.passed
    assert "φ 0.1: 0.3, φ 0.75: 0.219" in plus.description and "to 0.00781 N·s" in plus.description
    c = criteria_by_id(robustness_criteria(PARAMS, _validation({**BOTH, (-1, 0.75): 0.1875})))
    assert c["pybullet.field.push_recovery.minus_x"].value == 0.1875
    assert not c["pybullet.field.push_recovery.minus_x"].passed and c["pybullet.field.push_recovery.plus_x"].passed
    assert "pybullet.field.model_errors" not in c


def test_the_push_rows_say_how_the_pushes_were_timed_and_what_the_weakest_gave_the_body():
    from pipeline.sim.push_energy import PushEnergy
    v = _validation(BOTH)
    c = criteria_by_id(robustness_criteria(PARAMS, v))
    assert "at run time (k + φ) T, k = 3" in c["pybullet.field.push_recovery.plus_x"].description
    energy = PushEnergy(-1, "right_foot", 0.5, 3.26, 1.0, np.array([0.21875, 0.2265625]), np.array([7.0, 7.5]),
                        np.array([4.0, 4.2]))
    pushes = tuple(replace(s, energy=energy) if (s.direction, s.phase) == (1, 0.75) else s for s in v.pushes)
    c = criteria_by_id(robustness_criteria(PARAMS, replace(v, pushes=pushes, push_timing="body")))
    text = c["pybullet.field.push_recovery.plus_x"].description
    assert "at the body's own phase φ" in text and "k = 3" in text
    assert ("at φ 0.75 the body stood on right_foot with 0.5 mJ of kinetic energy and a barrier of 3.26 mJ to "
            "tipping over it, pushed outward, towards tipping: 0.219 N·s (recovered) added 7 mJ, 0.227 N·s "
            "(failed) added 7.5 mJ") in text
    # the weakest −x phase (0.1) has no energy: nothing said
    assert "stood on" not in c["pybullet.field.push_recovery.minus_x"].description


def test_with_mid_stance_pushes_those_gate_and_the_listed_phases_are_informational():
    v = _validation({**BOTH, (1, 0.25): 0.21, (-1, 0.25): 0.41})
    pushes = tuple(replace(s, mid_stance=s.phase == 0.25) for s in v.pushes)
    c = criteria_by_id(robustness_criteria(PARAMS, replace(v, pushes=pushes)))
    plus, minus = c["pybullet.field.push_recovery.plus_x"], c["pybullet.field.push_recovery.minus_x"]
    assert (plus.value, minus.value) == (0.21, 0.41) and plus.gating and minus.gating and plus.passed
    assert "the mid-stance phases" in plus.description and "φ 0.1" not in plus.description
    other = c["pybullet.field.push_recovery.other_phases.plus_x"]
    assert other.value == 0.21875 and not other.gating and "φ 0.1: 0.3, φ 0.75: 0.219" in other.description
    assert c["pybullet.field.push_recovery.other_phases.minus_x"].value == 0.25


def test_a_phase_whose_run_fell_before_the_push_fails_its_direction():
    c = criteria_by_id(robustness_criteria(PARAMS, _validation({**BOTH, (1, 0.1): math.nan})))
    assert math.isnan(c["pybullet.field.push_recovery.plus_x"].value)
    assert not c["pybullet.field.push_recovery.plus_x"].passed and c["pybullet.field.push_recovery.minus_x"].passed


def test_the_model_error_row_needs_every_case_to_walk_the_field_cycles():
    c = criteria_by_id(robustness_criteria(PARAMS, _validation({}, (31, 32, 30, 33, 31, 32))))
    row = c["pybullet.field.model_errors"]
    assert row.value == 6 and row.threshold == 6 and row.passed and row.gating
    row = criteria_by_id(robustness_criteria(PARAMS, _validation({}, (31, 32, 2, 33, 29, 32))))["pybullet.field.model_errors"]
    assert row.value == 4 and not row.passed and "case 2: 2 (fell)" in row.description
    assert not any(k.startswith("pybullet.field.push") for k in c)


def test_no_trials_no_rows():
    assert robustness_criteria(PARAMS, _validation({})) == []
    assert robustness_criteria(PARAMS, None) == []


def test_the_push_figure_is_drawn_only_when_pushes_ran(tmp_path):
    out = fig_pushes(_validation(BOTH), "tapdance_small", tmp_path, 0.2)
    assert [name for name, _ in out] == [FIG_PUSHES] and (tmp_path / FIG_PUSHES).stat().st_size > 1000
    assert fig_pushes(_validation({}), "tapdance_small", tmp_path / "none", 0.2) == []
    assert not (tmp_path / "none").exists()


def test_the_trials_are_off_by_default():
    from stages.validate_field import ValidateFieldParams
    p = ValidateFieldParams()
    assert p.push_phases == () and p.model_errors is False


@pytest.mark.parametrize("key, value", [("push_phases", (1.0,)), ("mass_fraction", 1.0), ("friction_fraction", 0.0)])
def test_out_of_range_trial_params_are_refused(key, value):
    from pipeline.errors import InvalidParams
    from stages.validate_field import ValidateFieldParams
    with pytest.raises(InvalidParams, match=key):
        ValidateFieldParams(**{key: value})
