"""Claims about the core's transcription of the recorded walk on biped7 (N = 12, the baseline
point the SQP starts from):

- of the five switches only the first (the left toe leaves; the other toe-offs fall on a
  touchdown) adds no hold: it is a lift-off, with no impact rows, the velocity carrying on
  (v⁺ = v⁻) and no impulse (Λ = 0);
- a hold that stays across a switch (the right heel through the first three modes) has no
  position row at the new phase's first knot, and after a lift-off no velocity row there either;
- with those rows gone, the first QP's linearised constraints are consistent: the smallest ℓ1
  violation HiGHS can leave them is 0 (with the repeated rows it was 9.8e-4);
- the equality rows have full row rank at the baseline;
- the core's SQP with the experiment's settings (Clarabel's QPs, weight_acceleration 1e-3)
  converges from the baseline: violation ≤ 1e-8 in at most 40 iterations (32, 1.6 s measured),
  normal forces ≥ f_min, torques within the motors' limits;
- ``unload_at_lift_off`` adds one equality row at the lift-off (the left toe's normal force at
  the last knot of the first phase, ``unload[switch=0,left_toe]``) and relaxes that one bound
  from f_min to 0; nothing else changes, and off it adds nothing. On, the equality rows keep full
  row rank, and the SQP converges to a motion that releases the toe with ≤ 1e-8 N on it (27
  iterations, 1.2 s measured), every other normal force ≥ f_min.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

import recorded_walk
from pipeline.optimise.transcription import build_transcription, normal_force_row, unload_rows

pytestmark = recorded_walk.needs_data


@pytest.fixture(scope="module")
def walk():
    experiment = recorded_walk.experiment()
    problem, x0 = recorded_walk.problem(experiment, recorded_walk.stride(experiment), samples=12)
    nlp, layout = build_transcription(problem, x0)
    return problem, nlp, layout, x0, experiment.params["optimise"]


def test_switches_that_only_release_a_foot_are_lift_offs_without_impact(walk):
    problem, nlp, layout, x0, _ = walk
    # modes: right heel + left toe | right heel | right flat | right toe + left heel | left flat
    assert layout.touchdown.tolist() == [False, True, True, True, True]
    assert not [label for label in nlp.nl_labels if label.startswith("impact[switch=0,")]
    assert len([label for label in nlp.nl_labels if label.startswith("impact[switch=1,")]) == layout.nv
    v_rows = [label for label in nlp.eq_labels if label.startswith("velocity_continuity[switch=0,")]
    assert len(v_rows) == layout.nv
    assert len([label for label in nlp.eq_labels if label.startswith("no_impulse[switch=0]")]) == 2
    assert not [label for label in nlp.ineq_labels if label.endswith("[switch=0]")]


def test_a_foot_that_stays_down_is_not_held_twice_at_a_switch(walk):
    problem, nlp, layout, x0, _ = walk
    g = problem.grid
    first_of_right_heel_phase = int(g.start[1])   # after the lift-off of the left toe
    labels = set(nlp.nl_labels)
    assert f"hold[k={first_of_right_heel_phase},right_heel.z,floor]" not in labels
    assert f"hold_velocity[k={first_of_right_heel_phase},right_heel.z]" not in labels
    assert f"hold_velocity[k={first_of_right_heel_phase},right_heel.x]" not in labels
    # the right toe's touchdown: the heel's velocity is held again after the impact
    first_of_flat = int(g.start[2])
    assert f"hold[k={first_of_flat},right_heel.z,floor]" not in labels
    assert f"hold_velocity[k={first_of_flat},right_heel.z]" in labels
    assert f"hold[k={first_of_flat},right_toe.z,floor]" in labels
    # the acceleration-level rows stay at every phase's first knot
    assert f"hold_acceleration[k={first_of_right_heel_phase},right_heel.z]" in labels


def _min_l1_slack(nlp, x) -> float:
    """The smallest ℓ1 violation of the linearised nonlinear rows at x with every linear row
    held exactly (an LP, HiGHS)."""
    n = nlp.n
    c, jc = nlp.constraints(x)
    d, jd = nlp.inequalities(x)
    me, mi = c.size, d.size
    Z = sp.csc_matrix
    cost = np.r_[np.zeros(n), np.ones(2 * me + 2 * mi)]
    A_eq = sp.vstack([sp.hstack([nlp.A, Z((nlp.A.shape[0], 2 * me + 2 * mi))]),
                      sp.hstack([jc, sp.identity(me), -sp.identity(me), Z((me, 2 * mi))])]).tocsc()
    b_eq = np.r_[nlp.b - nlp.A @ x, -c]
    nC = nlp.C.shape[0]
    A_ub = sp.vstack([sp.hstack([nlp.C, Z((nC, 2 * me + 2 * mi))]),
                      sp.hstack([-nlp.C, Z((nC, 2 * me + 2 * mi))]),
                      sp.hstack([jd, Z((mi, 2 * me)), -sp.identity(mi), Z((mi, mi))]),
                      sp.hstack([-jd, Z((mi, 2 * me)), Z((mi, mi)), -sp.identity(mi)])]).tocsc()
    cx = nlp.C @ x
    b_ub = np.r_[nlp.u - cx, -(nlp.l - cx), nlp.d_upper - d, -(nlp.d_lower - d)]
    finite = np.flatnonzero(np.isfinite(b_ub))
    result = linprog(cost, A_ub=A_ub[finite], b_ub=b_ub[finite], A_eq=A_eq, b_eq=b_eq,
                     bounds=[(None, None)] * n + [(0, None)] * (2 * me + 2 * mi), method="highs")
    assert result.status == 0, result.message
    return float(result.fun)


def test_the_first_qp_of_the_walk_is_consistent(walk):
    problem, nlp, layout, x0, _ = walk
    assert nlp.max_violation(x0) > 100.0            # the baseline is far from feasible (forces)
    assert _min_l1_slack(nlp, x0) < 1e-9


def _equality_rows(nlp, x0) -> tuple[np.ndarray, np.ndarray]:
    """The linear and linearised nonlinear equality rows at x0, each scaled to unit norm, and
    their singular values."""
    _, jc = nlp.constraints(x0)
    E = sp.vstack([nlp.A, jc]).toarray()
    E /= np.linalg.norm(E, axis=1, keepdims=True)
    return E, np.linalg.svd(E, compute_uv=False)


def test_the_equality_rows_have_full_row_rank_at_the_baseline(walk):
    problem, nlp, layout, x0, _ = walk
    E, s = _equality_rows(nlp, x0)
    assert E.shape[0] < E.shape[1]
    assert s[-1] > 1e-7 * s[0]


def test_the_sqp_converges_on_the_walk_with_the_experiments_settings(walk):
    from dataclasses import replace

    from pipeline.optimise.sqp import solve_sqp
    problem, nlp, layout, x0, p = walk
    settings = p.sqp_settings()
    assert settings.qp.solver == "piqp"
    result = solve_sqp(nlp, replace(settings, max_iterations=40))
    assert result.converged, result.message
    assert nlp.max_violation(result.x) <= settings.constraint_tolerance
    robot = problem.robot
    for k in range(layout.K):
        u = result.x[layout.u[k]:layout.u[k] + robot.nu]
        assert np.all(np.abs(u) <= robot.torque_limit + 1e-9)
        terms = problem.terms[problem.grid.phase[k]]
        lam = result.x[layout.lam[k]:layout.lam[k] + terms.n_lambda]
        normal = [f for label, f in zip(terms.lambda_labels, lam) if label.endswith(".z")]
        assert min(normal) >= p.min_normal_force_n - 1e-8


@pytest.fixture(scope="module")
def unloaded_walk(walk):
    from dataclasses import replace
    problem, _, _, x0, p = walk
    problem = replace(problem, unload_at_lift_off=True)
    nlp, layout = build_transcription(problem, x0)
    return problem, nlp, layout, x0, p


def test_unloading_at_the_lift_off_adds_one_row_and_relaxes_one_bound(walk, unloaded_walk):
    problem, nlp, layout, _, _ = walk
    _, on, _, _, _ = unloaded_walk
    assert not problem.unload_at_lift_off and not unload_rows(problem, layout)
    assert not [label for label in nlp.eq_labels if label.startswith("unload[")]
    k = int(problem.grid.end[0])                     # the last knot before the lift-off
    extra = [i for i, label in enumerate(on.eq_labels) if label.startswith("unload[")]
    assert [on.eq_labels[i] for i in extra] == ["unload[switch=0,left_toe]"]
    keep = [i for i in range(len(on.eq_labels)) if i not in extra]
    assert [on.eq_labels[i] for i in keep] == list(nlp.eq_labels)
    assert (on.A[keep] != nlp.A).nnz == 0 and np.array_equal(on.b[keep], nlp.b)
    T = problem.terms[0]
    row = on.A[extra[0]].toarray().ravel()
    lam = layout.lam[k] + T.lambda_labels.index("left_toe.z")
    assert np.flatnonzero(row).tolist() == [lam] and row[lam] == 1.0 and on.b[extra[0]] == 0.0
    # the same inequality rows; only the toe's f_min at that knot is 0
    assert on.ineq_labels == nlp.ineq_labels and (on.C != nlp.C).nnz == 0
    assert np.array_equal(on.u, nlp.u) and on.nl_labels == nlp.nl_labels
    changed = np.flatnonzero(on.l != nlp.l)
    label = f"{T.lambda_row_labels[normal_force_row(T, 'left_toe')]}[k={k}]"
    assert [on.ineq_labels[i] for i in changed] == [label] == [f"left_toe.normal_force[k={k}]"]
    assert on.l[changed[0]] == 0.0 and nlp.l[changed[0]] == problem.limits.min_normal_force_n


def test_the_unloaded_rows_keep_full_row_rank(unloaded_walk):
    _, nlp, _, x0, _ = unloaded_walk
    _, s = _equality_rows(nlp, x0)
    assert s[-1] > 1e-7 * s[0]


def test_the_sqp_releases_the_toe_unloaded(unloaded_walk):
    from dataclasses import replace

    from pipeline.optimise.sqp import solve_sqp
    problem, nlp, layout, _, p = unloaded_walk
    settings = p.sqp_settings()
    result = solve_sqp(nlp, replace(settings, max_iterations=40))
    assert result.converged, result.message
    assert nlp.max_violation(result.x) <= settings.constraint_tolerance
    last = int(problem.grid.end[0])
    for k in range(layout.K):
        terms = problem.terms[problem.grid.phase[k]]
        lam = dict(zip(terms.lambda_labels, result.x[layout.lam[k]:layout.lam[k] + terms.n_lambda]))
        for label, f in lam.items():
            if not label.endswith(".z"):
                continue
            if k == last and label == "left_toe.z":
                assert abs(f) <= 1e-8                          # released with no load on it
                assert abs(lam["left_toe.x"]) <= 1e-8         # and so, in its cone, no friction
            else:
                assert f >= p.min_normal_force_n - 1e-8
    # the motion's checks leave the released toe out of the f_min figure and report it apart
    from pipeline.optimise.hybrid_orbit import decode, unpack
    m, extra = unpack(problem, layout, result.x)
    checks = decode(problem, m, extra, human_switch_times_s=np.zeros(problem.grid.phases), method="sqp",
                    converged=True, iterations=result.iterations, history={}).checks
    assert checks["unloaded_at_lift_off"] == [[last, "left_toe"]]
    assert checks["released_force_max_n"] <= 1e-8
    assert checks["min_normal_force_n"] >= p.min_normal_force_n - 1e-8


def test_continuous_torque_at_the_lift_off_ties_the_two_knots_and_the_sqp_meets_it(walk):
    from dataclasses import replace

    from pipeline.optimise.sqp import solve_sqp
    problem, nlp, layout, x0, p = walk
    on_problem = replace(problem, unload_at_lift_off=True, continuous_torque_at_lift_off=True)
    on, _ = build_transcription(on_problem, x0)
    pre, post = int(problem.grid.end[0]), int(problem.grid.start[1])   # the one lift-off: switch 0
    extra = [label for label in on.eq_labels if label.startswith("torque_continuity[")]
    assert extra == [f"torque_continuity[switch=0,{m.joint}]" for m in problem.robot.description.motors]
    result = solve_sqp(on, replace(p.sqp_settings(), max_iterations=40))
    assert result.converged, result.message
    u = result.x[layout.u[:, None] + np.arange(layout.nu)]
    assert np.abs(u[pre] - u[post]).max() <= 1e-8
    free = solve_sqp(build_transcription(replace(problem, unload_at_lift_off=True), x0)[0],
                     replace(p.sqp_settings(), max_iterations=40))
    u_free = free.x[layout.u[:, None] + np.arange(layout.nu)]
    assert np.abs(u_free[pre] - u_free[post]).max() > 0.1    # without the rows it jumps there
