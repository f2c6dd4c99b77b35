"""Claims about what the reports share, on small synthetic artefacts built here: the files every
report stage writes (``publish``), the two-link bodies' drawing and the thesis' claims.

The synthetic motion: θ1 = A sin ωt, θ2 = B sin(ωt + φ) over one period T, right stance on the
first half (θ1 > 0), left on the second, 50 knots.
"""
from __future__ import annotations

import hashlib
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.report.criteria import criterion
from pipeline.report.publish import publish
from pipeline.report.recording import RobotGeometry, robot_points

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


# ----------------------------------------------------------------------------- files


def _publish(out: Path, criteria: list) -> object:
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "figures" / "stale.png").write_bytes(b"left by an earlier run")
    (out / "figures" / "kept.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    return publish(out, "synthetic", "2025-01-31T12:00:00Z", criteria, [("kept.png", "Fig. 0 — kept")],
                   {"number": float("nan")}, lambda path: Path(path).write_bytes(b"rrd"),
                   lambda path: Path(path).write_text("# report\n"))


CRITERIA = [
    criterion("motion.eom_residual_max", "residual", float("nan"), 1e-6, "<=", "N·m", "optimised motion"),
    criterion("motion.max_abs_torque", "torque", 1.5, 1.5, "<=", "N·m", "optimised motion"),
    criterion("pybullet.field.cycles", "cycles", 31, 30, ">=", "cycles", "pybullet"),
    criterion("pybullet.tracking.cycles", "cycles", 2, 30, ">=", "cycles", "pybullet", gating=False),
]


def test_a_nan_value_is_null_and_failed_in_validation_json(tmp_path):
    _publish(tmp_path, CRITERIA)
    doc = json.loads((tmp_path / "validation.json").read_text())
    entry = next(e for e in doc["criteria"] if e["id"] == "motion.eom_residual_max")
    assert entry["value"] is None and entry["passed"] is False and doc["passed"] is False
    assert doc["figures"] == {"number": None} and doc["experiment"] == "synthetic"
    assert set(doc["criteria"][0]) == {"id", "group", "description", "value", "threshold", "comparison",
                                       "unit", "passed", "gating"}


def test_junit_has_one_testcase_per_criterion_and_one_suite_per_group(tmp_path):
    _publish(tmp_path, CRITERIA)
    doc = json.loads((tmp_path / "validation.json").read_text())
    root = ET.parse(tmp_path / "validation.xml").getroot()
    cases = list(root.iter("testcase"))
    assert sorted(c.get("name") for c in cases) == sorted(e["id"] for e in doc["criteria"])
    suites = root.findall("testsuite")
    assert sorted(s.get("name") for s in suites) == sorted({e["group"] for e in doc["criteria"]})
    for s in suites:
        members = [e for e in doc["criteria"] if e["group"] == s.get("name")]
        assert int(s.get("tests")) == len(s.findall("testcase")) == len(members)
        assert int(s.get("failures")) == sum(e["gating"] and not e["passed"] for e in members)
    failed = next(c for c in cases if c.get("name") == "motion.eom_residual_max")
    assert failed.find("failure") is not None and failed.find("failure").get("type") == "gating"
    assert next(c for c in cases if c.get("name") == "motion.max_abs_torque").find("failure") is None


def test_all_gating_passing_gives_passed_true(tmp_path):
    passing = [criterion("motion.eom_residual_max", "residual", 1e-9, 1e-6, "<=", "N·m", "optimised motion"),
               *CRITERIA[1:]]
    _publish(tmp_path, passing)
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert doc["passed"] is True
    assert any(not e["passed"] for e in doc["criteria"] if not e["gating"])  # the informational row still fails


def test_manifest_lists_every_file_with_its_sha256_and_drops_stale_figures(tmp_path):
    manifest = _publish(tmp_path, CRITERIA)
    assert set(manifest.files) == {"report.md", "validation.json", "validation.xml", "run.rrd", "figures/kept.png"}
    for name, digest in manifest.files.items():
        assert hashlib.sha256((tmp_path / name).read_bytes()).hexdigest() == digest
    assert not (tmp_path / "figures" / "stale.png").exists()
    assert not list(tmp_path.glob(".*.tmp"))


# ----------------------------------------------------------------------------- recording


def test_robot_kinematics_puts_the_stance_foot_on_the_pivot():
    theta = np.array([[0.1, 0.3], [-0.2, -0.1]])
    p = robot_points(pinned_q(theta), GEOMETRY)
    assert np.allclose(p["right_foot"][0], 0.0) and np.allclose(p["left_foot"][1], 0.0)
    assert np.allclose(np.linalg.norm(p["head_joint"] - p["base"], axis=1), GEOMETRY.leg_length_m)
    assert np.allclose(np.linalg.norm(p["head_com"] - p["head_joint"], axis=1), GEOMETRY.head_com_m)
    assert p["left_foot"][0, 2] > 0 and p["right_foot"][1, 2] > 0  # swing foot lifted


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
