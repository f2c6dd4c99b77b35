"""One quadratic program and its ProxSuite solve, with the status checked and residuals recomputed.

    minimise ½ xᵀ H x + gᵀ x   subject to   A x = b,   l ≤ C x ≤ u

Matrices are scipy CSC (ProxQP's sparse backend). The caller recomputes nothing: ``solve_qp``
returns residuals measured here from the returned x, y, z, never the solver's own claim.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite
import scipy.sparse as sp

from pipeline.errors import StageFailure


@dataclass(frozen=True)
class QpProblem:
    """A QP as a value (print it, test it, keep it in a failure report).

    Shapes: H (n, n), g (n,), A (n_eq, n), b (n_eq,), C (n_in, n), l, u (n_in,).
    """

    H: sp.csc_matrix
    g: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    C: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray

    @property
    def n(self) -> int:
        return self.g.shape[0]


@dataclass(frozen=True)
class QpSettings:
    """ProxQP tolerances: eps_abs (absolute primal/dual residual and duality gap), eps_rel, max_iter.

    The duality gap is checked too: without it ProxQP may stop with an inequality's multiplier
    non-zero while the constraint is still 1e-6 away from active (seen on a two-variable box QP).
    """

    eps_abs: float = 1e-10
    eps_rel: float = 0.0
    max_iter: int = 10_000
    check_duality_gap: bool = True


@dataclass(frozen=True)
class QpSolution:
    """x (n,), equality duals y (n_eq,), inequality duals z (n_in,), and the recomputed residuals:
    primal = max(|A x − b|, violation of l ≤ C x ≤ u), dual = |H x + g + Aᵀ y + Cᵀ z| (∞-norms)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    status: str
    iterations: int
    primal_residual: float
    dual_residual: float


class QpFailure(StageFailure):
    """ProxQP did not solve a QP; ``problem`` and the solver's ``solution`` are kept for post-mortem."""

    def __init__(self, message: str, problem: QpProblem, solution: QpSolution, details=None):
        super().__init__(message, details)
        self.problem, self.solution = problem, solution


def residuals(problem: QpProblem, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[float, float]:
    """(primal, dual) residuals of (x, y, z), in the ∞-norm."""
    eq = problem.A @ x - problem.b if problem.A.shape[0] else np.zeros(0)
    cx = problem.C @ x if problem.C.shape[0] else np.zeros(0)
    ineq = np.maximum(cx - problem.u, problem.l - cx) if cx.size else np.zeros(0)
    primal = 0.0
    if eq.size:
        primal = max(primal, float(np.max(np.abs(eq))))
    if ineq.size:
        primal = max(primal, float(np.max(ineq)))
    dual_vec = problem.H @ x + problem.g
    if problem.A.shape[0]:
        dual_vec = dual_vec + problem.A.T @ y
    if problem.C.shape[0]:
        dual_vec = dual_vec + problem.C.T @ z
    return max(primal, 0.0), float(np.max(np.abs(dual_vec)))


def solve_qp(problem: QpProblem, settings: QpSettings = QpSettings(),
             warm_start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> QpSolution:
    """Solve with ProxQP's sparse backend; raise ``QpFailure`` unless the status is PROXQP_SOLVED."""
    n, n_eq, n_in = problem.n, problem.A.shape[0], problem.C.shape[0]
    qp = proxsuite.proxqp.sparse.QP(n, n_eq, n_in)
    qp.settings.eps_abs = settings.eps_abs
    qp.settings.eps_rel = settings.eps_rel
    qp.settings.max_iter = settings.max_iter
    qp.settings.check_duality_gap = settings.check_duality_gap
    qp.settings.eps_duality_gap_abs = settings.eps_abs
    qp.settings.eps_duality_gap_rel = 0.0
    qp.settings.verbose = False
    if warm_start is not None:
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
    qp.init(problem.H, problem.g, problem.A, problem.b, problem.C, problem.l, problem.u)
    if warm_start is not None:
        qp.solve(*warm_start)
    else:
        qp.solve()
    res = qp.results
    x, y, z = np.array(res.x), np.array(res.y), np.array(res.z)
    primal, dual = residuals(problem, x, y, z)
    status = str(res.info.status).split(".")[-1]
    sol = QpSolution(x=x, y=y, z=z, status=status, iterations=int(res.info.iter),
                     primal_residual=primal, dual_residual=dual)
    if res.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.all(np.isfinite(x)):
        raise QpFailure(f"QP not solved: status {status} after {sol.iterations} iterations "
                        f"(primal residual {primal:.3e}, dual residual {dual:.3e})", problem, sol,
                        {"qp_status": status, "qp_iterations": sol.iterations,
                         "primal_residual": primal, "dual_residual": dual})
    return sol
