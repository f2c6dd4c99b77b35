"""Claims about the linear-map chain (thesis 3.2): the source's regulated motion is an exact
periodic solution of its discrete model, the mapped controller makes the target's linear model
the exact image of the source's, and the whole chain, run on the reduced experiment
``pendulum-small-to-large-quick``, passes its own validation in PyBullet."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pipeline.engine.runner import run
from pipeline.errors import ParamError, StageFailure
from pipeline.experiment import load_experiment
from pipeline.field.attractor import AttractorField
from pipeline.polynomials import monomial_exponents
from pipeline.linear.cycle import linear_cycle
from pipeline.linear.discretise import zero_order_hold
from pipeline.linear.lqr import discrete_lqr
from pipeline.linear.map_runs import model_check
from pipeline.linear.models import is_controllable, linear_body
from pipeline.linear.regulated_motion import TargetPattern, regulated_motion
from pipeline.mapping.linear_map import linear_map
from pipeline.sim.oscillation import oscillation_figures
from stages.linear_models import LinearModelsParams

DT = 0.01


@pytest.fixture(scope="module")
def small():
    return linear_body("cartpole_small")


@pytest.fixture(scope="module")
def motion(small):
    A_d, B_d = zero_order_hold(small.A, small.B, DT)
    gain = discrete_lqr(A_d, B_d, np.array([10.0, 10.0, 1.0, 1.0]), 0.1)
    return regulated_motion(A_d, B_d, gain, TargetPattern(2.0, (0.1, 0.02), (0.0, 0.5)), 200, small.name)


def test_zero_order_hold_equals_integrating_the_model_with_the_input_held(small):
    A_d, B_d = zero_order_hold(small.A, small.B, DT)
    x0, u = np.array([0.1, -0.05, 0.2, 0.3]), 1.7
    sol = solve_ivp(lambda t, x: small.A @ x + small.B * u, (0.0, DT), x0, rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(A_d @ x0 + B_d * u - sol.y[:, -1])) < 1e-11


def test_the_regulator_stabilises_and_refuses_an_unstabilisable_body(small):
    A_d, B_d = zero_order_hold(small.A, small.B, DT)
    k = discrete_lqr(A_d, B_d, np.ones(4), 1.0)
    assert np.max(np.abs(np.linalg.eigvals(A_d - np.outer(B_d, k)))) < 0.999
    with pytest.raises(StageFailure, match="LQR"):
        discrete_lqr(A_d, np.zeros(4), np.ones(4), 1.0)   # no input reaches the unstable pole


def test_the_regulated_motion_is_an_exact_periodic_solution_of_the_discrete_model(motion):
    assert motion.defect < 1e-13
    assert motion.samples == 200 and motion.dt_s == pytest.approx(0.01)
    np.testing.assert_allclose(motion.u, -(motion.x - motion.target) @ motion.gain, atol=1e-14)
    # the cart follows the pattern's two harmonics; the pole leans to drive it
    assert 0.09 < 0.5 * np.ptp(motion.x[:, 0]) < 0.2 and 0.01 < 0.5 * np.ptp(motion.x[:, 1]) < 0.3
    lin = linear_cycle(motion)
    assert np.max(np.abs(lin.C)) < 1e-13 and not lin.switch_after.any()
    np.testing.assert_array_equal(lin.A[17], motion.A_d)


def _linear_field(gain: np.ndarray, offset: float = 0.3) -> AttractorField:
    """h(x) = offset − gain·x as a degree-2 AttractorField with a small quadratic term."""
    exps = monomial_exponents(4, 2)
    coef = np.zeros(exps.shape[0])
    for p, e in enumerate(exps):
        if e.sum() == 0:
            coef[p] = offset
        elif e.sum() == 1:
            coef[p] = -gain[int(np.argmax(e))]
        elif e[1] == 2:
            coef[p] = 0.5     # θ² term: the check must hold for a nonlinear h too
    return AttractorField(degree=2, exponents=exps, x_mean=np.zeros(4), x_scale=np.ones(4),
                          coefficients=coef, ridge=0.0, fit_rms_nm=0.0, n_pairs=0,
                          reference_x=np.zeros((2, 4)), reference_u_nm=np.zeros(2),
                          source_method="test", settings={})


@pytest.mark.parametrize("target", ["cartpole_large", "two_mass_spring"])
def test_under_the_mapped_controller_the_target_model_is_the_image_of_the_source(small, motion, target):
    """Eq. 3.13 with its linear part continuous: ξ_k = T x_k to round-off, for a nonlinear h."""
    t = linear_body(target)
    m = linear_map(small.A, small.B, t.A, t.B)
    check = model_check(motion, small, t, _linear_field(motion.gain), m, cycles=3)
    assert check["max_relative_error"] < 1e-10, check


def test_every_smooth_body_is_controllable_and_tap_dance_bodies_are_refused():
    for name in ("cartpole_small", "cartpole_large", "two_mass_spring"):
        assert is_controllable(linear_body(name))
    with pytest.raises(ParamError, match=r"\[linear_models\] target = 'tapdance_large': must be a smooth body; "
                                         r"valid choices: cartpole_large, cartpole_small, two_mass_spring"):
        LinearModelsParams(target="tapdance_large")


def test_oscillation_figures_count_cycles_and_measure_the_distance_to_the_orbit_clock_free():
    t_ref = np.arange(100) * 0.02
    ref = np.column_stack([np.sin(np.pi * t_ref), np.cos(np.pi * t_ref), np.zeros(100), np.zeros(100)])
    t = np.arange(1000) * 0.021                          # a slower run on a 10 % larger orbit
    run_x = 1.1 * np.column_stack([np.sin(np.pi * t / 1.05), np.cos(np.pi * t / 1.05),
                                   np.zeros(1000), np.zeros(1000)])
    f = oscillation_figures(t, run_x, ref, 2.0)
    # 21 s at a 2.1 s period: 9 rising crossings (the first at 2.08 s), so 8 complete cycles
    assert f.period_s == pytest.approx(2.1, rel=1e-3) and f.cycles == 8
    assert f.final_distance == pytest.approx(0.1, abs=2e-3)
    np.testing.assert_allclose(f.amplitude_ratio[:2], 1.1, rtol=1e-3)


@pytest.mark.slow
def test_the_quick_experiment_runs_end_to_end_and_passes_its_validation(tmp_path, monkeypatch):
    monkeypatch.setenv("PIPELINE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PIPELINE_REPORTS_DIR", str(tmp_path / "reports"))
    result = run(load_experiment("pendulum-small-to-large-quick"))
    assert len(result.recomputed) == 6
    out = tmp_path / "reports" / "pendulum-small-to-large-quick"
    doc = json.loads((out / "validation.json").read_text())
    failed = [c["id"] for c in doc["criteria"] if c["gating"] and not c["passed"]]
    assert doc["passed"] and not failed, failed
    by_id = {c["id"]: c for c in doc["criteria"]}
    assert by_id["map.similarity_residual"]["value"] <= 1e-9
    assert by_id["target.reference.cycles"]["value"] >= 10
    # the control case is reported, not hidden: Small's controller on Large is another motion
    assert by_id["control.orbit_rms"]["value"] > 10 * by_id["target.reference.orbit_rms"]["value"]
    for name in ("report.md", "validation.xml", "run.rrd", "figures/fig3_3_source_motion.png",
                 "figures/fig3_4_target_motion.png"):
        assert (out / name).stat().st_size > 0, name
    assert run(load_experiment("pendulum-small-to-large-quick")).recomputed == ()
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if rerun:  # the recording is valid and holds the documented entities
        rrd = str(out / "run.rrd")
        assert subprocess.run([rerun, "rrd", "verify", rrd], capture_output=True, timeout=60).returncode == 0
        printed = subprocess.run([rerun, "rrd", "print", rrd], capture_output=True, text=True, timeout=60).stdout
        for entity in ("reference/target/theta", "sim/mapped/reference_start/body", "sim/own/reference_start/input",
                       "sim/unchanged/reference_start/y"):
            assert entity in printed, entity


def _run(controller: str, label: str, x: np.ndarray, ref: np.ndarray, diverged: bool = False):
    from pipeline.linear.map_runs import MappedRun
    from pipeline.sim.smooth_bullet import SmoothRollout

    t = np.arange(x.shape[0]) * 0.01
    rollout = SmoothRollout(t_s=t, x=x, u=np.zeros(len(t)), diverged=diverged,
                            reason="theta past 1.0 rad" if diverged else "")
    return MappedRun(label=label, body="b", controller=controller, engine="pybullet", x0=x[0],
                     rollout=rollout, reference=ref, figures=oscillation_figures(t, x, ref, 2.0))


def test_the_linear_map_validation_fails_when_the_target_diverges_or_t_misses_its_equations(motion, small):
    """The criteria can fail: a diverged mapped run and a T that does not satisfy eq. 3.9 are caught."""
    from dataclasses import replace

    from pipeline.linear.map_runs import LinearMapSimulation
    from pipeline.report.linear_map_criteria import evaluate_linear_map
    from pipeline.report.linear_map_part import ReportLinearMapParams

    m = linear_map(small.A, small.B, linear_body("cartpole_large").A, linear_body("cartpole_large").B)
    cycle = np.tile(motion.x, (40, 1))                       # 40 periods exactly on the orbit
    good = [_run("own", "reference", cycle, motion.x), _run("mapped", "reference", m.map_state(cycle),
                                                              m.map_state(motion.x))]
    sim = LinearMapSimulation(runs=tuple(good), model_check={"max_abs_error": 0.0, "max_relative_error": 0.0,
                                                             "cycles": 1}, reference_period_s=2.0, settings={})
    params = ReportLinearMapParams()
    ok = {c.id: c for c in evaluate_linear_map(params, m, sim)}
    assert all(c.passed for c in ok.values() if c.gating), [c.id for c in ok.values() if not c.passed]
    assert ok["target.reference.cycles"].value == 39 and ok["target.reference.orbit_rms"].value < 1e-3
    broken = replace(sim, runs=(good[0], _run("mapped", "reference", m.map_state(cycle[:300]),
                                              m.map_state(motion.x), diverged=True)))
    bad = {c.id: c for c in evaluate_linear_map(params, replace(m, similarity_residual=1e-6), broken)}
    assert not bad["target.reference.bounded"].passed and not bad["target.reference.cycles"].passed
    assert not bad["map.similarity_residual"].passed and bad["source.reference.cycles"].passed
