"""The core report's clip rows (``pipeline.report.clip_criteria``): the tap dance's motion on the
core tracks the clip's (θ1, θ2) on the robot's motion joints, the clip's stance rule held, and the
field's PyBullet period is judged against the clip's."""
from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.errors import ParamError
from pipeline.report.recorded_walk_criteria import evaluate_recorded_walk
from pipeline.report.recorded_walk_part import RecordedReportParams
from pipeline.robots.multibody import load_multibody
from isolated_run import run_until


@pytest.fixture(scope="module")
def clip_run(tmp_path_factory):
    r = run_until(tmp_path_factory.mktemp("clip"), "tapdance-small-quick", "optimise", "tapdance")
    out = r.output("optimise")
    return SimpleNamespace(clip=r.output("import"), optimise=out, schedule=out.schedule,
                           inputs={s: r.output(s) for s in ("import", "reduce", "contact_schedule", "optimise")})


def _rows(run, params=None, trajectory=None, validation=None, clip=None):
    params = params or RecordedReportParams()
    opt = run.optimise if trajectory is None else replace(run.optimise, optimised=trajectory)
    rows = evaluate_recorded_walk(params, None, run.schedule, opt, validation=validation,
                                  clip=run.clip if clip is None else clip)
    return {c.id: c for c in rows}


def _validation(speed_ratio):
    ref = SimpleNamespace(speed_ratio=speed_ratio, cycles=30, travel_m=0.0,
                          run=SimpleNamespace(fell=False, fall_time_s=float("nan"), fall_reason=""))
    return SimpleNamespace(runs={"field": [ref], "clocked": [ref]}, cycles_asked=34, perturbation_seed=0,
                           perturbation_fraction=0.1, perturbation_discarded=0, survivors=lambda c, n: 0)


def test_the_tracking_rows_are_recomputed_from_q_and_agree_with_the_optimisers_own_figure(clip_run):
    rows = _rows(clip_run)
    joints = load_multibody(clip_run.optimise.optimised.robot).description.motion_joints
    assert tuple(joints) == ("tilt", "head_joint")
    own = clip_run.optimise.optimised.checks["tracking_rms_rad"]
    for joint, rms, bound in zip(joints, own, (3.0, 8.0)):
        row = rows[f"tracking.rms.{joint}"]
        assert row.gating and row.threshold == bound and row.passed
        assert row.value == pytest.approx(math.degrees(rms), rel=1e-9)
    # the tap dance's tracking: θ1 within 3°, θ2 within 8° (a few degrees each)
    assert 0.5 < rows["tracking.rms.tilt"].value < 3.0 and 1.0 < rows["tracking.rms.head_joint"].value < 8.0


def test_a_tilt_off_the_clip_fails_its_tracking_row_by_the_offset(clip_run):
    tr = clip_run.optimise.optimised
    mb = load_multibody(tr.robot)
    q = np.array(tr.q, dtype=float)
    q[:, mb.index("tilt")] += math.radians(4.0)
    rows = _rows(clip_run, trajectory=replace(tr, q=q))
    before = _rows(clip_run)["tracking.rms.tilt"].value
    # the mean error is small against 4°: RMS² grows by about 4² (+ twice the mean error × 4)
    assert rows["tracking.rms.tilt"].value == pytest.approx(math.hypot(before, 4.0), abs=0.3)
    assert not rows["tracking.rms.tilt"].passed and rows["tracking.rms.head_joint"].passed


def test_the_stance_agreement_row_is_the_imports_figure(clip_run):
    row = _rows(clip_run)["human.stance_agreement"]
    assert row.value == clip_run.clip.stance_agreement == pytest.approx(36 / 38)
    assert row.gating and row.passed
    strict = _rows(clip_run, params=RecordedReportParams(min_stance_agreement=0.99))["human.stance_agreement"]
    assert not strict.passed


def test_the_fields_period_is_the_motions_over_its_pace_against_the_clips(clip_run):
    period = clip_run.clip.period_s
    slow = _rows(clip_run, validation=_validation(0.94))["pybullet.field.step_period"]
    assert slow.value == pytest.approx(clip_run.optimise.optimised.period_s / 0.94)
    assert slow.threshold == pytest.approx((0.95 * period, 1.05 * period))
    assert not slow.passed and not slow.gating                  # informational unless pace_gating
    gated = _rows(clip_run, params=RecordedReportParams(pace_gating=True), validation=_validation(0.97))
    assert gated["pybullet.field.step_period"].gating and gated["pybullet.field.step_period"].passed
    assert "pybullet.field.step_period" not in _rows(clip_run)  # no PyBullet run, no row


def test_a_bound_per_joint_that_does_not_match_the_motion_joints_is_refused(clip_run):
    with pytest.raises(ParamError, match=r"clip_tracking_rms_deg: 1 bounds for the 2 motion joints"):
        _rows(clip_run, params=RecordedReportParams(clip_tracking_rms_deg=(3.0,)))


def test_the_clips_core_report_carries_the_clip_rows_and_names_the_clip(clip_run, tmp_path):
    import json

    from stage_context import Context
    from stages.report import CLIP_CORE_STAGE
    CLIP_CORE_STAGE.run(RecordedReportParams(), clip_run.inputs, Context(tmp_path, "clip"))
    rows = {c["id"]: c for c in json.loads((tmp_path / "validation.json").read_text())["criteria"]}
    assert {"tracking.rms.tilt", "tracking.rms.head_joint", "human.stance_agreement"} <= set(rows)
    assert rows["tracking.rms.tilt"]["gating"] and rows["human.stance_agreement"]["passed"]
    text = (tmp_path / "report.md").read_text()
    assert text.startswith("# Core report")
    assert "clip `humanoid3d_walk.txt` (stance agreement 0.947" in text
    assert "## Thesis claims" in text and "| 5.1 | the robot switches stance at the human's instants |" in text
    assert "| 5.8 | tapdance_small needs head angular accelerations above 80 rad/s²" in text
    assert "Fig. 5.1 (after fig. 5.14 for every joint)" in text and (tmp_path / "figures" / "fig5_14_joint_angles.png").exists()


def test_fig_5_2_draws_the_motion_joints_accelerations_and_states_both_residuals(clip_run, tmp_path):
    """The clip's Fig. 5.2: one panel per motion joint and the residual panel; its caption's two
    maxima are the optimised motion's EoM residual (≈ 1e-11) and the baseline's (≈ 2 N·m)."""
    from pipeline.report.recorded_walk_figures import fig_clip_accelerations
    opt = clip_run.optimise
    robot = load_multibody(opt.optimised.robot)
    [(name, caption)] = fig_clip_accelerations(clip_run.clip, clip_run.schedule, opt, robot, tmp_path)
    assert name == "fig5_2_accelerations.png" and (tmp_path / name).stat().st_size > 10_000
    assert caption.startswith("Fig. 5.2 — accelerations of tapdance_small's motion joints (tilt, head_joint)")
    optimised = float(opt.optimised.checks["eom_residual_max"])
    baseline = float(opt.baseline.checks["eom_residual_max"])
    assert optimised < 1e-9 and baseline > 1.0
    assert f"max {optimised:.3g} optimised against {baseline:.3g} unoptimised" in caption
