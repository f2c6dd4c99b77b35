"""Claims about the report stage, on small synthetic artefacts built here.

The synthetic motion: θ1 = A sin ωt, θ2 = B sin(ωt + φ) over one period T, right stance on the
first half (θ1 > 0), left on the second, 50 knots; closed-loop runs with known periods.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pipeline.engine.stage import FileManifest
from pipeline.errors import ParamError
from pipeline.field.attractor import AttractorField, FieldOutput
from pipeline.mocap.motion import MARKERS, HumanMotion
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory
from pipeline.reduce.basis import MotionBasis
from pipeline.report.criteria import Criterion, evaluate
from pipeline.report.figures import CAPTIONS
from pipeline.report.recording import (ENTITY_PATHS, RobotGeometry, expected_entity_paths,
                                       robot_points, write_recording)
from pipeline.report.tapdance_part import ReportParams
from pipeline.sim.rollout import Rollout, SimulationOutput
from stages.report import STAGE
from stage_context import Context

run = STAGE.run  # the tap dance's report: run(params, inputs, ctx)
PERIOD = 0.6
A1, A2, PHI = 0.12, 0.5, 0.8
OMEGA = 2 * math.pi / PERIOD
GEOMETRY = RobotGeometry()


# ----------------------------------------------------------------------------- synthetic artefacts


def angles(t: np.ndarray, derivative: int = 0) -> np.ndarray:
    """θ^(derivative)(t), (len(t), 2)."""
    t = np.asarray(t, dtype=float)
    w = OMEGA ** derivative
    shift = derivative * math.pi / 2
    return np.column_stack([A1 * w * np.sin(OMEGA * t + shift), A2 * w * np.sin(OMEGA * t + PHI + shift)])


def pinned_q(theta: np.ndarray) -> np.ndarray:
    """(x, z, θ1, θ2) with the stance foot (right, at +w/2, when θ1 ≥ 0) on the world origin."""
    t1 = theta[:, 0]
    side = np.where(t1 >= 0, 1.0, -1.0)
    half = GEOMETRY.foot_spacing_m / 2
    return np.column_stack([-side * half * np.cos(t1), side * half * np.sin(t1), theta])


def human_motion() -> HumanMotion:
    n = 50
    t = np.arange(n) * PERIOD / n
    cos = np.array([[0.0, 0.0], [0.0, A2 * math.sin(PHI)]])
    sin = np.array([[0.0, 0.0], [A1, A2 * math.cos(PHI)]])
    frames = np.linspace(0.0, PERIOD, 31)
    th = angles(frames)
    toe_mid = np.zeros((frames.size, 3))
    lean = np.column_stack([np.sin(th[:, 0]), np.zeros(frames.size), np.cos(th[:, 0])])
    upper = np.column_stack([np.sin(th.sum(1)), np.zeros(frames.size), np.cos(th.sum(1))])
    belly = toe_mid + 0.83 * lean
    head = belly + 0.7 * upper
    right_toe = toe_mid + [0.1, 0, 0]
    left_toe = toe_mid - [0.1, 0, 0]
    markers = np.stack([head, belly, right_toe, left_toe], axis=1)  # MARKERS order
    assert MARKERS == ("head_top", "belly", "right_toe", "left_toe")
    return HumanMotion(
        source="data/motions/humanoid3d_walk.txt", period_s=PERIOD, t_s=t, theta_rad=angles(t),
        theta_dot_rad_s=angles(t, 1), theta_ddot_rad_s2=angles(t, 2),
        stance=np.where(angles(t)[:, 0] >= 0, 1, -1).astype(np.int8),
        switch_times_s=np.array([0.0, PERIOD / 2]), fourier_cos=cos, fourier_sin=sin,
        frame_t_s=frames, frame_theta_rad=th, frame_markers_m=markers,
        frame_toe_height_m=np.zeros((frames.size, 2)), stance_agreement=1.0,
        human_torque_nm=10 * np.sin(OMEGA * t))


GOOD_CHECKS = {
    "eom_residual_max": 3e-9, "eom_residual_rms": 1e-9, "periodicity_error": 2e-8,
    "stance_foot_drift_m": 1e-12, "swing_clearance_min_m": 0.0, "min_normal_force_n": 26.0,
    "max_friction_ratio": 0.12, "max_abs_torque_nm": 1.5, "switch_time_error_s": 0.0,
    "joint_limit_violation_rad": 0.0, "min_impact_normal_impulse_ns": 0.05,
    "tracking_rms_rad": [0.01, 0.05],
}


def trajectory(method: str, residual: float, torque_amp: float, checks: dict) -> RobotTrajectory:
    per_phase = 25
    t = np.concatenate([np.linspace(0, PERIOD / 2, per_phase), np.linspace(PERIOD / 2, PERIOD, per_phase)])
    phase = np.repeat([1, -1], per_phase).astype(np.int8)
    theta = angles(t)
    theta[per_phase - 1, 0] = theta[per_phase, 0] = 0.0  # exactly on the switch
    theta[-1, 0] = 0.0
    normal = 3.3 * 9.81 + 4 * np.cos(2 * OMEGA * t)
    tangential = 0.1 * normal * np.sin(OMEGA * t)
    iters = 40 if method == "sqp" else 0
    history = ({"cost": 10.0 * 0.7 ** np.arange(iters), "constraint_violation": 1e-1 * 0.5 ** np.arange(iters),
                "time_s": np.cumsum(np.full(iters, 0.05))} if iters else {})
    return RobotTrajectory(
        robot="tapdance_small", method=method, period_s=PERIOD, t_s=t, phase=phase,
        phase_start=np.array([0, per_phase]), phase_end=np.array([per_phase - 1, 2 * per_phase - 1]),
        switch_times_s=np.array([0.0, PERIOD / 2]), q=pinned_q(theta),
        v=np.column_stack([np.zeros((t.size, 2)), angles(t, 1)]),
        a=np.column_stack([np.zeros((t.size, 2)), angles(t, 2)]),
        theta_rad=theta, theta_dot_rad_s=angles(t, 1), theta_ddot_rad_s2=angles(t, 2),
        tau_nm=torque_amp * np.sin(OMEGA * t + PHI), contact_force_n=np.column_stack([tangential, normal]),
        impact_impulse_ns=np.array([[0.0, 0.05], [0.0, 0.05]]),
        eom_residual=residual * np.column_stack([np.sin(3 * OMEGA * t)] * 4),
        human_theta_rad=angles(t), torque_limit_nm=1.5, friction_mu=0.6, min_normal_force_n=0.5,
        converged=bool(iters), iterations=iters, history=history, checks=dict(checks))


def optimise_output(**check_overrides) -> OptimiseOutput:
    opt = trajectory("sqp", 3e-9, 1.5, {**GOOD_CHECKS, **check_overrides})
    bad = {**GOOD_CHECKS, "eom_residual_max": 0.42, "eom_residual_rms": 0.2, "max_abs_torque_nm": 2.3,
           "min_normal_force_n": -1.0, "periodicity_error": 0.0}
    return OptimiseOutput(optimised=opt, baseline=trajectory("human-unoptimised", 0.42, 2.3, bad))


def rollout(label: str, controller: str, cycles: int, period: float, rms: float, fell: bool = False,
            engine: str = "pybullet", rate_hz: float = 500.0) -> Rollout:
    duration = (cycles + 1) * period if not fell else (cycles + 0.4) * period
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    phase = 2 * math.pi * t / period
    x = np.column_stack([A1 * np.sin(phase), A2 * np.sin(phase + PHI),
                         A1 * 2 * math.pi / period * np.cos(phase),
                         A2 * 2 * math.pi / period * np.cos(phase + PHI)])
    u = 1.4 * np.sin(phase + PHI)
    return Rollout(label=label, controller=controller, engine=engine, x0=x[0].copy(), t_s=t, x=x, u_nm=u,
                   q=pinned_q(x[:, :2]), normal_force_n=np.column_stack([np.full(t.size, 30.0)] * 2),
                   fell=fell, fall_time_s=float(t[-1]) if fell else float("nan"),
                   fall_reason="head touched the floor" if fell else "", cycles=cycles,
                   period_s=period if cycles >= 2 else float("nan"), orbit_rms_fraction=rms,
                   switch_times_s=np.arange(1, cycles + 1) * period)


def simulation_output(reference_rms: float = 0.04) -> SimulationOutput:
    optimised = (rollout("reference", "optimised", 31, 0.61, reference_rms),) + tuple(
        rollout(f"perturbed-{i}", "optimised", 31, 0.6 + 0.005 * i, 0.05) for i in range(4)) + (
        rollout("perturbed-4", "optimised", 7, 0.63, 0.3, fell=True),)
    baseline = (rollout("reference", "human-unoptimised", 2, 0.7, float("nan"), fell=True),
                rollout("perturbed-0", "human-unoptimised", 1, 0.7, float("nan"), fell=True))
    return SimulationOutput(optimised=optimised, baseline=baseline, reference_period_s=PERIOD,
                            settings={"dt_s": 1e-3})


def field(method: str) -> AttractorField:
    exps = np.vstack([np.zeros(4, int), np.eye(4, dtype=int)])
    return AttractorField(degree=1, exponents=exps, x_mean=np.zeros(4), x_scale=np.ones(4),
                          coefficients=np.array([0.0, -3.0, -1.0, -0.3, -0.1]), ridge=1e-6, fit_rms_nm=0.02,
                          n_pairs=1200, reference_x=np.zeros((50, 4)), reference_u_nm=np.zeros(50),
                          source_method=method, settings={"m": 8, "j": 5})


def field_output() -> FieldOutput:
    return FieldOutput(optimised=field("sqp"), baseline=field("human-unoptimised"), hybrid_check=(
        rollout("reference", "optimised", 31, 0.6, 0.02, engine="pinocchio-hybrid", rate_hz=100),
        rollout("reference", "human-unoptimised", 3, 0.66, float("nan"), fell=True,
                engine="pinocchio-hybrid", rate_hz=100)))


def motion_basis() -> MotionBasis:
    sv = np.array([4.0, 1.5, 0.2, 0.05])
    energy = np.cumsum(sv ** 2) / np.sum(sv ** 2)
    return MotionBasis(mean=np.zeros(4), singular_values=sv, basis=np.eye(4)[:, :2], rank=2,
                       energy_threshold=0.99, energy=energy, coordinates=np.zeros((50, 2)),
                       variables=("θ1", "θ2", "θ̇1", "θ̇2"))


def inputs(**check_overrides) -> dict:
    return {"import": human_motion(), "reduce": motion_basis(), "optimise": optimise_output(**check_overrides),
            "fit_field": field_output(), "simulate": simulation_output()}


def by_id(criteria: list[Criterion]) -> dict[str, Criterion]:
    return {c.id: c for c in criteria}


@pytest.fixture(scope="module")
def passing_report(tmp_path_factory) -> tuple[Path, FileManifest]:
    out = tmp_path_factory.mktemp("passing")
    return out, run(ReportParams(), inputs(), Context(out))


@pytest.fixture(scope="module")
def failing_report(tmp_path_factory) -> tuple[Path, FileManifest]:
    out = tmp_path_factory.mktemp("failing")
    # The optimised motion's residual 1e-3 N·m is above the 1e-6 N·m threshold: fails on purpose.
    return out, run(ReportParams(), inputs(eom_residual_max=1e-3), Context(out))


# ----------------------------------------------------------------------------- criteria


def test_every_gating_criterion_passes_on_the_consistent_artefacts():
    criteria = evaluate(ReportParams(), human_motion(), optimise_output(), field_output(), simulation_output())
    failed = [c.id for c in criteria if c.gating and not c.passed]
    assert failed == []
    c = by_id(criteria)
    assert c["pybullet.perturbed_survivors"].value == 4  # perturbed-4 fell after 7 cycles
    assert c["pybullet.step_period"].threshold == pytest.approx((0.57, 0.63))
    assert c["motion.max_abs_torque"].threshold == pytest.approx(1.5 + 1e-9)


def test_baseline_and_hybrid_criteria_are_informational_and_show_the_difference():
    c = by_id(evaluate(ReportParams(), human_motion(), optimise_output(), field_output(), simulation_output()))
    base = [x for x in c.values() if x.group == "baseline"]
    hybrid = [x for x in c.values() if x.group == "pinocchio hybrid closed loop"]
    assert base and hybrid and not any(x.gating for x in base + hybrid)
    assert not c["baseline.motion.eom_residual_max"].passed and c["baseline.motion.eom_residual_max"].value == 0.42
    assert not c["baseline.pybullet.reference_cycles"].passed and c["baseline.pybullet.reference_cycles"].value == 2
    assert c["hybrid.optimised.reference.no_fall"].passed
    assert not c["hybrid.human-unoptimised.reference.no_fall"].passed


def test_a_nan_value_fails_and_a_missing_check_fails():
    out = optimise_output(eom_residual_max=float("nan"))
    checks = dict(out.optimised.checks)
    del checks["stance_foot_drift_m"]
    out = replace(out, optimised=replace(out.optimised, checks=checks))
    c = by_id(evaluate(ReportParams(), human_motion(), out, field_output(), simulation_output(float("nan"))))
    for key in ("motion.eom_residual_max", "motion.stance_foot_drift", "pybullet.orbit_rms_fraction"):
        assert math.isnan(c[key].value) and c[key].passed is False, key


def test_nan_value_is_null_and_failed_in_validation_json(tmp_path):
    ins = inputs(eom_residual_max=float("nan"))
    run(ReportParams(), ins, Context(tmp_path))
    doc = json.loads((tmp_path / "validation.json").read_text())
    entry = next(e for e in doc["criteria"] if e["id"] == "motion.eom_residual_max")
    assert entry["value"] is None and entry["passed"] is False and doc["passed"] is False


def test_params_reject_bad_values():
    with pytest.raises(ParamError, match="torque_slack_nm"):
        ReportParams(torque_slack_nm=1e-6)
    with pytest.raises(ParamError, match="min_cycles"):
        ReportParams(min_cycles=0)
    with pytest.raises(ParamError, match="eom_residual_max"):
        ReportParams(eom_residual_max=float("nan"))
    with pytest.raises(ParamError, match="claim_switch_tolerance_s"):
        ReportParams(claim_switch_tolerance_s=0.0)


def test_stage_declaration():
    assert STAGE.name == "report" and STAGE.sink and STAGE.output is FileManifest
    assert STAGE.inputs == ("import", "reduce", "optimise", "fit_field", "simulate", "track")


# ----------------------------------------------------------------------------- files


def test_all_gating_passing_gives_passed_true(passing_report):
    out, _ = passing_report
    doc = json.loads((out / "validation.json").read_text())
    assert doc["passed"] is True and doc["experiment"] == "synthetic"
    assert all(e["passed"] for e in doc["criteria"] if e["gating"])
    assert any(not e["passed"] for e in doc["criteria"] if not e["gating"])  # baseline still fails
    assert set(doc["criteria"][0]) == {"id", "group", "description", "value", "threshold", "comparison",
                                       "unit", "passed", "gating"}
    assert doc["figures"]["pybullet"]["optimised"]["reference"]["cycles"] == 31
    assert doc["figures"]["optimiser"]["wall_time_s"] == pytest.approx(2.0)
    assert "**PASS**" in (out / "report.md").read_text()


def test_a_failing_criterion_is_failed_in_json_and_xml(failing_report):
    out, _ = failing_report
    doc = json.loads((out / "validation.json").read_text())
    entry = next(e for e in doc["criteria"] if e["id"] == "motion.eom_residual_max")
    assert entry["passed"] is False and entry["gating"] is True and entry["value"] == pytest.approx(1e-3)
    assert doc["passed"] is False
    root = ET.parse(out / "validation.xml").getroot()
    case = next(c for c in root.iter("testcase") if c.get("name") == "motion.eom_residual_max")
    failure = case.find("failure")
    assert failure is not None and failure.get("type") == "gating" and "0.001" in failure.get("message")
    passing = next(c for c in root.iter("testcase") if c.get("name") == "motion.max_abs_torque")
    assert passing.find("failure") is None
    report = (out / "report.md").read_text()
    assert "**FAIL**" in report
    failed_part = report.split("## What did not reach its number", 1)[1]
    assert "`motion.eom_residual_max`" in failed_part and "fig5_2_accelerations.png" in failed_part


def test_junit_has_one_testcase_per_criterion_and_one_suite_per_group(failing_report):
    out, _ = failing_report
    doc = json.loads((out / "validation.json").read_text())
    root = ET.parse(out / "validation.xml").getroot()
    cases = list(root.iter("testcase"))
    assert sorted(c.get("name") for c in cases) == sorted(e["id"] for e in doc["criteria"])
    suites = root.findall("testsuite")
    assert sorted(s.get("name") for s in suites) == sorted({e["group"] for e in doc["criteria"]})
    for s in suites:
        members = [e for e in doc["criteria"] if e["group"] == s.get("name")]
        assert int(s.get("tests")) == len(s.findall("testcase")) == len(members)
        assert int(s.get("failures")) == sum(e["gating"] and not e["passed"] for e in members)


def test_every_figure_exists_with_its_thesis_numbered_caption_in_the_report(passing_report):
    out, manifest = passing_report
    report = (out / "report.md").read_text()
    for name, caption in CAPTIONS.items():
        png = out / "figures" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"(figures/{name})" in report and caption in report
        assert caption.startswith(("Fig. ", "Figs. ", "Sec. "))
        assert f"figures/{name}" in manifest.files


def test_manifest_lists_every_file_with_its_sha256(passing_report):
    import hashlib
    out, manifest = passing_report
    assert {"report.md", "validation.json", "validation.xml", "run.rrd"} <= set(manifest.files)
    for name, digest in manifest.files.items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest
    assert not list(out.glob(".*.tmp"))


def test_report_paragraph_is_built_from_the_numbers(passing_report):
    out, _ = passing_report
    report = (out / "report.md").read_text()
    paragraph = report.split("## Baseline vs optimised", 1)[1].split("##", 1)[0]
    assert "0.42 N·m" in paragraph and "3e-09 N·m" in paragraph
    assert "completed 31 cycles" in paragraph and "completed 2 cycles" in paragraph
    assert "4 of its 5 perturbed starts" in paragraph


# ----------------------------------------------------------------------------- recording


def test_robot_kinematics_puts_the_stance_foot_on_the_pivot():
    theta = np.array([[0.1, 0.3], [-0.2, -0.1]])
    p = robot_points(pinned_q(theta), GEOMETRY)
    assert np.allclose(p["right_foot"][0], 0.0) and np.allclose(p["left_foot"][1], 0.0)
    assert np.allclose(np.linalg.norm(p["head_joint"] - p["base"], axis=1), GEOMETRY.leg_length_m)
    assert np.allclose(np.linalg.norm(p["head_com"] - p["head_joint"], axis=1), GEOMETRY.head_com_m)
    assert p["left_foot"][0, 2] > 0 and p["right_foot"][1, 2] > 0  # swing foot lifted


def _rerun() -> str | None:
    local = Path(sys.executable).parent / "rerun"
    return str(local) if local.exists() else shutil.which("rerun")


@pytest.mark.skipif(_rerun() is None, reason="the rerun CLI is not installed")
def test_recording_verifies_and_holds_the_documented_entity_paths(tmp_path):
    ins = inputs()
    path = write_recording(tmp_path / "run.rrd", ins["import"], ins["optimise"], ins["simulate"], GEOMETRY)
    env = {**os.environ, "RERUN_ANALYTICS": "false"}
    verify = subprocess.run([_rerun(), "rrd", "verify", str(path)], capture_output=True, text=True,
                            env=env, timeout=60)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([_rerun(), "rrd", "print", str(path)], capture_output=True, text=True,
                             env=env, timeout=60)
    assert printed.returncode == 0, printed.stderr
    text = printed.stdout + printed.stderr
    expected = expected_entity_paths(ins["simulate"], ins["optimise"])
    assert "sim/pybullet/perturbed-3/theta1" in expected and "sim/baseline/perturbed-0/theta1" in expected
    # "/" and two <label> patterns expanded; the four per-joint/contact/motor patterns are a core
    # motion's, and this synthetic motion names no contact points
    assert len(expected) == len(ENTITY_PATHS) - 3 - 4 + 5 + 1
    missing = [p for p in expected if f"/{p}" not in text]
    assert missing == []
    assert path.stat().st_size < 3_000_000


def test_the_robot_is_drawn_with_the_lengths_of_the_robot_the_motion_was_made_for():
    from pipeline.report.tapdance_part import _geometry
    assert _geometry("tapdance_small") == RobotGeometry(0.05, 0.21, 0.11)
    assert _geometry("tapdance_large_heavy") == RobotGeometry(0.065, 0.26, 0.12)


def test_claims_are_judged_from_the_trajectory_numbers():
    from pipeline.report.claims import compare_small_and_large, motion_figures, single_robot_claims
    small = trajectory("sqp", 3e-9, 1.5, dict(GOOD_CHECKS))
    f = motion_figures(small)
    assert f.peak_head_acceleration_rad_s2 == pytest.approx(np.max(np.abs(small.theta_ddot_rad_s2[:, 1])))
    verdicts = {v.figure: v for v in single_robot_claims(small, 1e-3)}
    assert verdicts["5.8"].confirmed == (f.peak_head_acceleration_rad_s2 > 80.0)
    assert str(round(f.peak_head_acceleration_rad_s2, 1)) in verdicts["5.8"].measured
    louder = replace(small, robot="tapdance_large_heavy",
                     theta_ddot_rad_s2=small.theta_ddot_rad_s2 * np.array([1.0, 2.0]))
    pair = {v.figure: v for v in compare_small_and_large(small, louder)}
    assert not pair["5.8"].confirmed  # the "Large" here has twice Small's head acceleration


def test_a_core_motion_is_recorded_per_joint_per_contact_and_per_motor(tmp_path):
    import sys as _sys
    _sys.path.insert(0, str(Path(__file__).parent))
    from test_transcription import SETTINGS, _problem
    from pipeline.optimise.hybrid_orbit import solve
    from pipeline.optimise.trajectory import OptimiseOutput
    human, problem, rd, rdd = _problem(samples=20)
    out = solve(problem, rd, rdd, human.switch_times_s, SETTINGS)
    optimise = OptimiseOutput(optimised=out.optimised, baseline=out.baseline)
    path = write_recording(tmp_path / "run.rrd", None, optimise, None, GEOMETRY)
    expected = expected_entity_paths(None, optimise)
    for entity in ("robot/reference/joint/tilt", "robot/reference/joint/head_joint",
                   "robot/reference/contact/right_foot/normal", "robot/reference/contact/left_foot/tangential",
                   "robot/reference/motor/head_joint"):
        assert entity in expected
    env = {**os.environ, "RERUN_ANALYTICS": "false"}
    printed = subprocess.run([_rerun(), "rrd", "print", str(path)], capture_output=True, text=True,
                             env=env, timeout=60)
    assert printed.returncode == 0, printed.stderr
    core = [p for p in expected if p.split("/")[2:3] in (["joint"], ["contact"], ["motor"])]
    assert len(core) == 4 + 2 * 2 + 1     # four joints, two contacts × (normal, tangential), one motor
    missing = [p for p in core if f"/{p}" not in printed.stdout + printed.stderr]
    assert missing == []
