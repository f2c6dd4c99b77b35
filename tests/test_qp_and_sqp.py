"""The ProxSuite QP wrapper and the generic SQP on small problems solved by hand."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from pipeline.errors import StageFailure
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.optimise.qp import QpFailure, QpProblem, QpSettings, residuals, solve_qp
from pipeline.optimise.sqp import SqpSettings, solve_sqp


def csc(rows):
    return sp.csc_matrix(np.atleast_2d(np.asarray(rows, dtype=float)))


def projection_qp():
    """min ½|x − c|², c = (3, 0.5, −2), s.t. x0 + x1 + x2 = 0.6 and −1 ≤ x ≤ 1.5.

    KKT by hand (H x + g + Aᵀy + Cᵀz = 0, z > 0 at an upper bound, < 0 at a lower one): x_i =
    clip(c_i − y); with x0 at 1.5, x2 at −1 and x1 free, 1.5 + (0.5 − y) − 1 = 0.6 gives y = 0.4,
    x1 = 0.1; then z0 = c0 − y − 1.5 = 1.1 > 0, z2 = c2 − y + 1 = −1.4 < 0, z1 = 0.
    """
    c = np.array([3.0, 0.5, -2.0])
    problem = QpProblem(H=sp.identity(3, format="csc"), g=-c, A=csc([[1, 1, 1]]), b=np.array([0.6]),
                        C=sp.identity(3, format="csc"), l=-np.ones(3), u=1.5 * np.ones(3))
    return problem, np.array([1.5, 0.1, -1.0]), np.array([0.4]), np.array([1.1, 0.0, -1.4])


def test_solve_qp_finds_the_hand_computed_projection_with_its_multipliers():
    problem, x_star, y_star, z_star = projection_qp()
    sol = solve_qp(problem)
    assert sol.status == "PROXQP_SOLVED"
    np.testing.assert_allclose(sol.x, x_star, atol=1e-9)
    np.testing.assert_allclose(sol.y, y_star, atol=1e-8)
    np.testing.assert_allclose(sol.z, z_star, atol=1e-8)
    # the residuals are recomputed from (x, y, z), and they agree with a computation here
    primal, dual = residuals(problem, sol.x, sol.y, sol.z)
    assert (sol.primal_residual, sol.dual_residual) == (primal, dual)
    assert sol.primal_residual <= 1e-9 and sol.dual_residual <= 1e-9
    here_primal = max(abs(float(sol.x.sum() - 0.6)), float(np.max(np.maximum(sol.x - 1.5, -1.0 - sol.x))))
    here_dual = float(np.max(np.abs(sol.x - np.array([3.0, 0.5, -2.0]) + sol.y[0] + sol.z)))
    assert here_primal <= 1e-9 and here_dual <= 1e-9
    assert sol.iterations >= 1


def test_solve_qp_residuals_are_measured_not_reported():
    problem, x_star, y_star, z_star = projection_qp()
    primal, dual = residuals(problem, x_star, y_star, z_star)
    assert primal == pytest.approx(0.0, abs=1e-15) and dual == pytest.approx(0.0, abs=1e-15)
    primal, dual = residuals(problem, x_star + np.array([0.0, 0.1, 0.0]), y_star, z_star)
    assert primal == pytest.approx(0.1, abs=1e-15) and dual == pytest.approx(0.1, abs=1e-15)


def test_solve_qp_accepts_a_qp_without_inequality_rows():
    """min ½|x − (3, 0)|² s.t. x0 + x1 = 1: x = (3 − y, −y) with 3 − 2y = 1, so y = 1, x = (2, −1)."""
    problem = QpProblem(H=sp.identity(2, format="csc"), g=np.array([-3.0, 0.0]), A=csc([[1, 1]]),
                        b=np.array([1.0]), C=sp.csc_matrix((0, 2)), l=np.zeros(0), u=np.zeros(0))
    sol = solve_qp(problem)
    np.testing.assert_allclose(sol.x, [2.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(sol.y, [1.0], atol=1e-9)


def test_solve_qp_accepts_a_qp_without_equality_rows():
    """min ½|x − (3, 0)|² s.t. −1 ≤ x ≤ 1: x = (1, 0), z = (2, 0)."""
    problem = QpProblem(H=sp.identity(2, format="csc"), g=np.array([-3.0, 0.0]), A=sp.csc_matrix((0, 2)),
                        b=np.zeros(0), C=sp.identity(2, format="csc"), l=-np.ones(2), u=np.ones(2))
    sol = solve_qp(problem)
    np.testing.assert_allclose(sol.x, [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(sol.z, [2.0, 0.0], atol=1e-9)


def test_solve_qp_warm_started_from_the_answer_returns_it():
    problem, x_star, y_star, z_star = projection_qp()
    sol = solve_qp(problem, warm_start=(x_star, y_star, z_star))
    np.testing.assert_allclose(sol.x, x_star, atol=1e-9)


def test_clarabel_finds_the_hand_computed_projection_with_its_multipliers():
    problem, x_star, y_star, z_star = projection_qp()
    sol = solve_qp(problem, QpSettings(solver="clarabel"))
    assert sol.status == "Solved"
    np.testing.assert_allclose(sol.x, x_star, atol=1e-8)
    np.testing.assert_allclose(sol.y, y_star, atol=1e-7)
    np.testing.assert_allclose(sol.z, z_star, atol=1e-7)
    assert sol.primal_residual <= 1e-8 and sol.dual_residual <= 1e-8


def test_clarabel_reports_an_infeasible_qp_as_a_qp_failure_the_sqp_takes_elastic():
    from pipeline.optimise.sqp import ELASTIC_STATUSES
    problem = QpProblem(H=sp.identity(2, format="csc"), g=np.zeros(2), A=csc([[1, 0]]), b=np.array([2.0]),
                        C=sp.identity(2, format="csc"), l=np.zeros(2), u=np.ones(2))
    with pytest.raises(QpFailure) as info:
        solve_qp(problem, QpSettings(solver="clarabel"))
    assert info.value.problem is problem
    assert info.value.solution.status in ELASTIC_STATUSES


def test_piqp_finds_the_hand_computed_projection_with_its_multipliers():
    problem, x_star, y_star, z_star = projection_qp()
    sol = solve_qp(problem, QpSettings(solver="piqp"))
    assert sol.status == "PIQP_SOLVED"
    np.testing.assert_allclose(sol.x, x_star, atol=1e-9)
    np.testing.assert_allclose(sol.y, y_star, atol=1e-9)
    np.testing.assert_allclose(sol.z, z_star, atol=1e-9)
    assert sol.primal_residual <= 1e-10 and sol.dual_residual <= 1e-10
    assert sol.iterations >= 1


def coupled_qp():
    """A strictly convex QP with a coupled H, two equality rows and four two-sided inequality
    rows (one side infinite on two of them), at least one active at the solution."""
    rng = np.random.default_rng(7)
    M = rng.standard_normal((5, 5))
    H = M @ M.T + 0.5 * np.eye(5)
    g = rng.standard_normal(5) * 3.0
    A = rng.standard_normal((2, 5))
    b = rng.standard_normal(2)
    C = rng.standard_normal((4, 5))
    l = np.array([-0.2, -np.inf, -0.5, -1.0])
    u = np.array([0.2, 0.3, np.inf, 1.0])
    return QpProblem(H=sp.csc_matrix(H), g=g, A=sp.csc_matrix(A), b=b, C=sp.csc_matrix(C), l=l, u=u)


def test_piqp_agrees_with_proxqp_and_clarabel_on_a_qp_with_equality_and_inequality_rows():
    problem = coupled_qp()
    sols = {name: solve_qp(problem, QpSettings(solver=name)) for name in ("proxqp", "clarabel", "piqp")}
    piqp_sol = sols["piqp"]
    assert piqp_sol.status == "PIQP_SOLVED"
    assert piqp_sol.primal_residual <= 1e-10 and piqp_sol.dual_residual <= 1e-10
    active = np.abs(problem.C @ piqp_sol.x - np.where(piqp_sol.z > 0, problem.u, problem.l)) <= 1e-9
    assert active.any() and np.all(piqp_sol.z[~active] == pytest.approx(0.0, abs=1e-9))
    for name in ("proxqp", "clarabel"):
        np.testing.assert_allclose(piqp_sol.x, sols[name].x, atol=1e-6)
        np.testing.assert_allclose(piqp_sol.y, sols[name].y, atol=1e-6)
        np.testing.assert_allclose(piqp_sol.z, sols[name].z, atol=1e-6)


def test_piqp_reports_an_infeasible_qp_as_a_qp_failure_the_sqp_takes_elastic():
    from pipeline.optimise.sqp import ELASTIC_STATUSES
    # x0 = 2 contradicts 0 ≤ x0 ≤ 1
    problem = QpProblem(H=sp.identity(2, format="csc"), g=np.zeros(2), A=csc([[1, 0]]), b=np.array([2.0]),
                        C=sp.identity(2, format="csc"), l=np.zeros(2), u=np.ones(2))
    with pytest.raises(QpFailure) as info:
        solve_qp(problem, QpSettings(solver="piqp"))
    err = info.value
    assert err.problem is problem
    assert err.solution.status in ELASTIC_STATUSES
    assert err.details["qp_status"] == err.solution.status and err.solution.status in str(err)
    assert err.details["primal_residual"] > 0.1     # at least part of the contradiction remains
    assert err.details["max_multiplier"] > 1e10 and "inconsistent" in str(err)


def test_the_optimise_stage_accepts_piqp_and_names_the_choices_otherwise():
    from pipeline.errors import ParamError
    from stages.optimise import OptimiseParams
    assert OptimiseParams(qp_solver="piqp").sqp_settings().qp.solver == "piqp"
    with pytest.raises(ParamError) as info:
        OptimiseParams(qp_solver="osqp")
    assert str(info.value) == "[optimise] qp_solver = 'osqp': must be one of 'proxqp', 'clarabel', 'piqp'"


def test_infeasible_qp_raises_qp_failure_carrying_the_problem_and_a_status():
    # x0 = 2 contradicts 0 ≤ x0 ≤ 1
    problem = QpProblem(H=sp.identity(2, format="csc"), g=np.zeros(2), A=csc([[1, 0]]), b=np.array([2.0]),
                        C=sp.identity(2, format="csc"), l=np.zeros(2), u=np.ones(2))
    with pytest.raises(QpFailure) as info:
        solve_qp(problem, QpSettings(max_iter=2000))
    err = info.value
    assert isinstance(err, StageFailure)
    assert err.problem is problem
    assert err.solution.status == "PROXQP_PRIMAL_INFEASIBLE"
    assert err.details["qp_status"] == err.solution.status
    assert err.solution.status in str(err)
    assert err.details["primal_residual"] > 0.1     # at least part of the contradiction remains


def nlp(x0, H, g, constraints, n_nl, A=None, b=None, C=None, l=None, u=None):
    n = len(x0)
    A = A if A is not None else sp.csc_matrix((0, n))
    C = C if C is not None else sp.csc_matrix((0, n))
    return NonlinearProgram(
        x0=np.asarray(x0, dtype=float), H=sp.csc_matrix(H), g=np.asarray(g, dtype=float),
        A=A, b=np.zeros(0) if b is None else np.asarray(b, dtype=float),
        eq_labels=tuple(f"lin{i}" for i in range(A.shape[0])), C=C,
        l=np.zeros(0) if l is None else np.asarray(l, dtype=float),
        u=np.zeros(0) if u is None else np.asarray(u, dtype=float),
        ineq_labels=tuple(f"ineq{i}" for i in range(C.shape[0])), constraints=constraints,
        nl_labels=tuple(f"nl{i}" for i in range(n_nl)), variable_scale=np.ones(n))


# An inactive box −10 ≤ x ≤ 10: solve_qp cannot yet take a QP without inequality rows (see
# test_solve_qp_accepts_a_qp_without_inequality_rows), so the parabola problems carry one.
LOOSE_BOX = dict(C=sp.identity(2, format="csc"), l=-10 * np.ones(2), u=10 * np.ones(2))
# QP tolerance well below the constraint tolerance: a QP solved only to 1e-10 can leave the
# linearised constraint 1e-10 off while c(x) is already 1e-13, and the step then fails the line
# search (see test_sqp_does_not_declare_convergence_after_a_failed_line_search).
TIGHT = SqpSettings(max_iterations=200, constraint_tolerance=1e-10, step_tolerance=1e-8,
                    qp=QpSettings(eps_abs=1e-12))


def parabola_program():
    """min ½|x|² s.t. x0² + x1 − 1 = 0 from x = (1, 1)."""
    def constraints(x):
        return np.array([x[0] ** 2 + x[1] - 1.0]), sp.csc_matrix(np.array([[2 * x[0], 1.0]]))

    return nlp([1.0, 1.0], np.eye(2), np.zeros(2), constraints, 1, **LOOSE_BOX)


def test_sqp_minimises_the_norm_on_a_parabola_to_the_hand_kkt_point():
    """min ½|x|² s.t. x0² + x1 − 1 = 0. Stationarity x0 (1 + 2ν) = 0, x1 + ν = 0: besides (0, 1)
    (cost ½) there is ν = −½, x = (1/√2, ½) with cost 3/8, the minimiser reached from x0 > 0."""
    program = parabola_program()
    result = solve_sqp(program, TIGHT)
    assert result.converged, result.message
    assert result.iterations >= 2
    assert result.iterations == len(result.history["cost"]) - 1
    np.testing.assert_array_equal(result.history["iteration"], np.arange(result.iterations + 1))
    assert program.max_violation(result.x) <= 1e-8
    np.testing.assert_allclose(result.x, [1 / np.sqrt(2), 0.5], atol=1e-7)
    assert program.cost(result.x) == pytest.approx(3 / 8, abs=1e-12)
    # the QP's equality multiplier at the last step is the KKT multiplier ν = −½
    assert result.equality_duals[0] == pytest.approx(-0.5, abs=1e-6)


def test_sqp_takes_full_steps_to_convergence_on_the_parabola():
    result = solve_sqp(parabola_program(), TIGHT)
    np.testing.assert_array_equal(result.history["step_length"][1:], 1.0)


def test_sqp_does_not_declare_convergence_after_a_failed_line_search():
    """With ProxQP at its default 1e-10 the last warm-started QP leaves its linearised constraint
    7e-11 off, the step raises the merit and the line search ends at min_step; the convergence
    test must judge the full QP step Δ (``step_norm``), not the shortened α·Δ."""
    settings = SqpSettings(max_iterations=200, constraint_tolerance=1e-10, step_tolerance=1e-10)
    result = solve_sqp(parabola_program(), settings)
    h = result.history
    assert not result.converged or h["step_norm"][-1] <= settings.step_tolerance


def test_sqp_converges_with_the_default_settings_on_the_parabola():
    program = parabola_program()
    settings = SqpSettings(max_iterations=100)
    result = solve_sqp(program, settings)
    assert result.converged
    assert program.max_violation(result.x) <= settings.constraint_tolerance
    np.testing.assert_allclose(result.x, [1 / np.sqrt(2), 0.5], atol=1e-4)


def test_sqp_finds_the_hand_kkt_point_with_an_active_inequality_and_a_linear_equality():
    """min ½|x − (2, 0, 1)|² s.t. x0² − x1 = 0, x0 + x2 = 1, x0 ≤ 0.5.

    Without the bound the minimiser on the parabola has 2x0³ + x0 − 2 = 0, x0 ≈ 0.835 (and the
    equality just fixes x2), so the bound is active: x = (0.5, 0.25, 0.5). KKT
    (∇f + ν ∇c + y ∇(x0 + x2) + z e0 = 0): x1: 0.25 − ν = 0 → ν = 0.25; x2: −0.5 + y = 0 → y = 0.5;
    x0: −1.5 + 0.25 + 0.5 + z = 0 → z = 0.75 > 0 (upper bound active, strictly).
    """
    target = np.array([2.0, 0.0, 1.0])

    def constraints(x):
        return np.array([x[0] ** 2 - x[1]]), sp.csc_matrix(np.array([[2 * x[0], -1.0, 0.0]]))

    program = nlp([0.0, 0.0, 0.0], np.eye(3), -target, constraints, 1,
                  A=csc([[1, 0, 1]]), b=[1.0], C=csc([[1, 0, 0]]), l=[-1e20], u=[0.5])
    calls = []
    result = solve_sqp(program, TIGHT, callback=calls.append)
    assert result.converged, result.message
    assert len(calls) == result.iterations + 1 and calls[-1].iteration == result.iterations
    assert program.max_violation(result.x) <= 1e-8
    np.testing.assert_allclose(result.x, [0.5, 0.25, 0.5], atol=1e-7)
    # multipliers: linear equality first, then the nonlinear one (the QP's stacking)
    np.testing.assert_allclose(result.equality_duals, [0.5, 0.25], atol=1e-6)


def box_contradiction_program():
    """x0 − 2 = 0 against 0 ≤ x ≤ 1 (cost ½|x|²): no solution; the ℓ1 violation |x0 − 2| is
    smallest, 1, at x0 = 1, and the cost then wants x1 = 0."""
    def constraints(x):
        return np.array([x[0] - 2.0]), sp.csc_matrix(np.array([[1.0, 0.0]]))

    return nlp([0.0, 0.0], np.eye(2), np.zeros(2), constraints, 1,
               C=sp.identity(2, format="csc"), l=np.zeros(2), u=np.ones(2))


def test_sqp_without_elastic_mode_reports_a_qp_failure_with_the_iteration_and_the_worst_constraints():
    from pipeline.optimise.sqp import SqpFailure

    with pytest.raises(SqpFailure) as info:
        solve_sqp(box_contradiction_program(), SqpSettings(elastic=False, qp=QpSettings(max_iter=2000)))
    assert info.value.details["iteration"] == 1
    assert info.value.details["qp_status"] == "PROXQP_PRIMAL_INFEASIBLE"
    assert info.value.details["worst_constraints"][0][0] == "nl0"
    assert info.value.details["constraint_violation"] == pytest.approx(2.0)


def test_sqp_elastic_mode_ends_an_infeasible_nlp_at_the_least_violation_and_says_so():
    program = box_contradiction_program()
    settings = SqpSettings(qp=QpSettings(max_iter=2000))
    result = solve_sqp(program, settings)
    assert not result.converged
    assert result.message.startswith("locally infeasible")
    np.testing.assert_allclose(result.x, [1.0, 0.0], atol=1e-8)
    assert program.max_violation(result.x) == pytest.approx(1.0, abs=1e-8)
    # every QP was infeasible, so every step elastic, the penalty raised ×10 up to its cap
    h = result.history
    assert np.all(h["elastic_penalty"][1:] > 0.0)
    np.testing.assert_allclose(h["elastic_penalty"][1:],
                               np.minimum(settings.elastic_penalty * 10.0 ** np.arange(result.iterations),
                                          settings.elastic_penalty_max))
    assert h["elastic_penalty"][-1] == settings.elastic_penalty_max
    assert h["elastic_slack"][-1] == pytest.approx(1.0, abs=1e-8)


def circle_in_box_program():
    """min ½|x − (1, 0.2)|² s.t. x0² + x1² = 1, 0 ≤ x ≤ 0.9, from x = (0.1, 0.1).

    The first linearisation 0.2 Δ0 + 0.2 Δ1 = 0.98 needs Δ0 + Δ1 = 4.9, but the box allows at
    most 0.8 + 0.8: that QP is primal infeasible. The NLP has a solution: the projection of
    (1, 0.2) on the circle has x0 = 0.981 > 0.9, so the bound is active, x = (0.9, √0.19). KKT
    (x − t + 2ν x + z e0 = 0): x1: √0.19 − 0.2 + 2ν √0.19 = 0 → ν = (0.2 − √0.19) / (2 √0.19)
    = −0.27059; x0: −0.1 + 1.8 ν + z = 0 → z = 0.5871 > 0 (upper bound, strictly active).
    """
    def constraints(x):
        return np.array([x[0] ** 2 + x[1] ** 2 - 1.0]), sp.csc_matrix(np.array([[2 * x[0], 2 * x[1]]]))

    return nlp([0.1, 0.1], np.eye(2), -np.array([1.0, 0.2]), constraints, 1,
               C=sp.identity(2, format="csc"), l=np.zeros(2), u=0.9 * np.ones(2))


def _assert_circle_kkt_point(program, result) -> None:
    """circle_in_box_program's solution: the KKT point (0.9, √0.19), feasible, and its multiplier."""
    assert result.converged, result.message
    np.testing.assert_allclose(result.x, [0.9, np.sqrt(0.19)], atol=1e-8)
    assert program.max_violation(result.x) <= 1e-10
    nu = (0.2 - np.sqrt(0.19)) / (2 * np.sqrt(0.19))
    assert result.equality_duals[0] == pytest.approx(nu, abs=1e-6)


def test_sqp_elastic_mode_solves_an_nlp_whose_first_linearisation_is_infeasible():
    from pipeline.optimise.qp import QpFailure as _QpFailure

    program = circle_in_box_program()
    # the first QP really is infeasible
    with pytest.raises(Exception) as info:
        solve_sqp(program, SqpSettings(elastic=False))
    assert isinstance(info.value.__cause__, _QpFailure)
    assert info.value.details["qp_status"] == "PROXQP_PRIMAL_INFEASIBLE"
    result = solve_sqp(program, TIGHT)
    _assert_circle_kkt_point(program, result)
    h = result.history
    # iteration 1 was elastic and left part of the linearised violation in its slack (0.98 −
    # the 0.32 the box allows: both steps are at their bound 0.8); once the QPs are feasible again
    # the steps are plain ones
    assert h["elastic_penalty"][1] == SqpSettings().elastic_penalty
    assert h["elastic_slack"][1] == pytest.approx(0.66, abs=1e-9)
    assert np.all(h["elastic_penalty"][-3:] == 0.0) and np.all(h["elastic_slack"][-3:] == 0.0)


def test_sqp_with_piqp_takes_an_elastic_step_at_the_infeasible_linearisation_and_converges():
    """circle_in_box_program with PIQP's QPs: the same KKT point and the same elastic first step."""
    program = circle_in_box_program()
    settings = replace(TIGHT, qp=QpSettings(eps_abs=1e-12, solver="piqp"))
    result = solve_sqp(program, settings)
    _assert_circle_kkt_point(program, result)
    h = result.history
    assert h["elastic_penalty"][1] == SqpSettings().elastic_penalty
    # the elastic QP is solved to SqpSettings.elastic_qp_eps_abs = 1e-8
    assert h["elastic_slack"][1] == pytest.approx(0.66, abs=1e-8)
    assert np.all(h["elastic_penalty"][-3:] == 0.0)


def test_sqp_never_enters_elastic_mode_when_every_qp_is_feasible():
    result = solve_sqp(parabola_program(), TIGHT)
    assert result.converged
    assert np.all(result.history["elastic_penalty"] == 0.0)
    assert np.all(result.history["elastic_slack"] == 0.0)


def test_band_order_sorts_rows_by_first_column_and_keeps_empty_rows_last():
    from pipeline.optimise.sqp import band_order
    m = sp.csr_matrix(np.array([[0, 0, 1], [1, 0, 0], [0, 0, 0], [0, 1, 1], [1, 1, 0]]))
    np.testing.assert_array_equal(band_order(m), [1, 4, 3, 0, 2])


def chain_qp():
    """A banded QP with a coupled H (a difference penalty, as a torque-rate term makes), a chain of
    equalities x_{k+1} − x_k = 0.1 and bounds, two of which are active: x_i ≤ 0.35 for the last two."""
    n = 12
    D = sp.diags([np.ones(n - 1), -np.ones(n - 1)], [1, 0], shape=(n - 1, n)).tocsr()
    H = (sp.identity(n) + 5.0 * (D.T @ D)).tocsc()
    g = -np.linspace(0.0, 1.0, n)
    A = sp.csc_matrix(D[: n // 2])
    b = 0.1 * np.ones(A.shape[0])
    C = sp.identity(n, format="csc")
    return QpProblem(H=H, g=g, A=A, b=b, C=C, l=-np.ones(n), u=np.r_[np.ones(n - 2), 0.35, 0.35])


def test_split_hessian_reproduces_the_coupled_block():
    from pipeline.optimise.qp import split_hessian
    H = chain_qp().H
    s = split_hessian(H)
    J = s.coupled
    full = np.diag(s.diagonal)
    full[np.ix_(J, J)] += (s.lower @ sp.diags(s.pivots) @ s.lower.T).toarray()
    np.testing.assert_allclose(full, H.toarray(), atol=1e-12)
    assert np.all(s.pivots >= 0.0)
    assert split_hessian(sp.identity(3, format="csc")) is None


def test_proxqp_form_and_screening_give_the_plain_solution():
    """The lifted, screened, fixed-μ solve and the plain one (every row, ProxQP's μ schedule)
    agree, with the two bounds active and the rest inactive."""
    problem = chain_qp()
    sol = solve_qp(problem)
    plain = solve_qp(problem, QpSettings(screen_inequalities=False, mu_eq=None, mu_in=None))
    np.testing.assert_allclose(sol.x, plain.x, atol=1e-8)
    np.testing.assert_allclose(sol.y, plain.y, atol=1e-7)
    np.testing.assert_allclose(sol.z, plain.z, atol=1e-7)
    assert np.flatnonzero(np.abs(sol.z) > 1e-8).tolist() == [10, 11]
    assert sol.primal_residual <= 1e-9 and sol.dual_residual <= 1e-9
    # the equality rows are handed to ProxQP band-ordered, the multipliers come back in the caller's order
    shuffled = QpProblem(H=problem.H, g=problem.g, A=problem.A[::-1].tocsc(), b=problem.b[::-1], C=problem.C,
                         l=problem.l, u=problem.u)
    np.testing.assert_allclose(solve_qp(shuffled).y, sol.y[::-1], atol=1e-7)


def test_a_capped_fixed_mu_solve_falls_back_to_proxqps_schedule_and_returns_the_same_solution():
    """With μ held fixed ProxQP's inner line search can crawl on a QP far from its solution, so the
    fixed-μ solve is capped; a capped solve fails and the fallback (every row, ProxQP's own μ
    schedule) answers. A cap of one outer iteration forces that path here."""
    from pipeline.optimise.qp import solve_qp_once

    problem = chain_qp()
    capped = QpSettings(fixed_mu_max_iter=1, fixed_mu_max_iter_in=1)
    with pytest.raises(QpFailure, match="MAX_ITER"):
        solve_qp_once(problem, capped)
    sol = solve_qp(problem, capped)
    plain = solve_qp(problem, QpSettings(screen_inequalities=False, mu_eq=None, mu_in=None))
    np.testing.assert_allclose(sol.x, plain.x, atol=1e-10)
    assert sol.primal_residual <= 1e-9 and sol.dual_residual <= 1e-9
    with pytest.raises(QpFailure):
        solve_qp(problem, QpSettings(fixed_mu_max_iter=1, fixed_mu_max_iter_in=1, fallback=False))


def test_proxqp_reuse_gives_the_same_form_and_the_same_iterates():
    """``ProxqpReuse``: the form filled into the traced pattern is ``proxqp_form``'s entry for
    entry, and a warm-started QP solved by updating the previous ProxQP object gives the bits a
    fresh object gives."""
    from pipeline.optimise.proxqp_reuse import ProxqpReuse
    from pipeline.optimise.qp import proxqp_form, solve_qp_once, split_hessian

    problem = chain_qp()
    split = split_hessian(problem.H)
    reuse = ProxqpReuse()
    rng = np.random.default_rng(3)
    first = solve_qp_once(problem, QpSettings(), None, split, reuse)
    warm = (first.x, first.y, first.z)
    for _ in range(3):
        A = problem.A.copy()
        A.data = A.data * (1.0 + 0.1 * rng.standard_normal(A.nnz))
        moved = replace(problem, A=A, b=problem.b + 0.01 * rng.standard_normal(problem.b.shape))
        rows = np.arange(2, 7)
        ours, theirs = reuse.form(moved, split, rows).problem, proxqp_form(moved, split, rows).problem
        for name in ("H", "A", "C"):
            a, b = getattr(ours, name), getattr(theirs, name)
            assert a.shape == b.shape
            np.testing.assert_array_equal(a.indptr, b.indptr)
            np.testing.assert_array_equal(a.indices, b.indices)
            np.testing.assert_array_equal(a.data, b.data)
        for name in ("g", "b", "l", "u"):
            np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))
        reused = solve_qp_once(moved, QpSettings(), warm, split, reuse)
        fresh = solve_qp_once(moved, QpSettings(), warm, split)
        np.testing.assert_array_equal(reused.x, fresh.x)
        np.testing.assert_array_equal(reused.y, fresh.y)
        np.testing.assert_array_equal(reused.z, fresh.z)
        warm = (reused.x, reused.y, reused.z)


def test_equality_kkt_solves_a_qp_without_active_rows_exactly_and_hands_the_others_to_proxqp():
    """``QpSettings.equality_kkt``: with no inequality row active the QP is its KKT system, solved
    by one LDLᵀ to round-off; with rows active (the chain's two bounds) the equality-constrained
    solution violates them and ProxQP solves the QP with them, as without the setting."""
    pytest.importorskip("qdldl")
    from pipeline.optimise.qp import KKT_SOLVED

    problem = chain_qp()
    loose = replace(problem, u=10.0 * np.ones(problem.n))
    exact = solve_qp(loose, QpSettings(equality_kkt=True))
    plain = solve_qp(loose, QpSettings(screen_inequalities=False, mu_eq=None, mu_in=None))
    assert exact.status == KKT_SOLVED and exact.iterations == 0
    assert exact.primal_residual <= 1e-13 and exact.dual_residual <= 1e-13
    np.testing.assert_allclose(exact.x, plain.x, atol=1e-8)
    np.testing.assert_allclose(exact.y, plain.y, atol=1e-7)
    assert not exact.z.any()
    bound = solve_qp(problem, QpSettings(equality_kkt=True))
    assert bound.status != KKT_SOLVED
    np.testing.assert_allclose(bound.x, solve_qp(problem).x, atol=1e-8)
    assert np.flatnonzero(np.abs(bound.z) > 1e-8).tolist() == [10, 11]
