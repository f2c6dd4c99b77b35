"""Sequential quadratic programming with ProxSuite QPs and an ℓ1 merit line search.

Each iteration linearises the nonlinear equalities at the current point (exact Jacobians from the
transcription) and solves, with ``pipeline.optimise.qp``,

    minimise ½ Δᵀ (H + ρ I) Δ + (H x + g)ᵀ Δ
    subject to  A Δ = b − A x,   Jc Δ = −c(x),   l − C x ≤ C Δ ≤ u − C x,
                l_d − d(x) ≤ Jd Δ ≤ u_d − d(x)      (nonlinear inequalities, when the NLP has them)

then backtracks on φ(x) = f(x) + ν (‖c(x)‖₁ + ‖A x − b‖₁ + ‖max(0, d violation)‖₁) with ν above the
largest multiplier. The Hessian is the cost's (Gauss–Newton for a quadratic cost): no second
derivatives of the dynamics. Wall-clock times are kept apart from the iteration history
(``SqpResult.wall_time_s``): the history is cached content and must be the same on every rerun. Convergence: max constraint violation ≤ ``constraint_tolerance`` and the step's
largest scaled entry ≤ ``step_tolerance``. A QP that is not solved stops the solve with a
``SqpFailure`` naming the iteration, the QP status and the most violated constraints.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp

from pipeline.errors import StageFailure
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.optimise.qp import (QpFailure, QpProblem, QpSettings, band_order,
                                  solve_qp, split_hessian)


@dataclass(frozen=True)
class SqpSettings:
    """SQP settings.

    Attributes:
        max_iterations: iteration cap.
        constraint_tolerance: max |violation| at convergence (units of each constraint: N, N·m, rad…).
        step_tolerance: max |Δ_i| / scale_i at convergence.
        proximal: ρ, a small proximal weight making each QP strictly convex.
        min_step: smallest line-search step before giving up the merit decrease (the step is
            then taken anyway and the iteration recorded as "non-monotone").
        qp: ProxQP settings.
    """

    max_iterations: int = 30
    constraint_tolerance: float = 1e-8
    step_tolerance: float = 1e-4
    proximal: float = 1e-9
    min_step: float = 1e-3
    qp: QpSettings = field(default_factory=QpSettings)


@dataclass(frozen=True)
class SqpIteration:
    """What one iteration did (passed to the callback and kept in the history)."""

    iteration: int
    cost: float
    constraint_violation: float
    step_length: float
    step_norm: float
    qp_iterations: int
    qp_primal_residual: float
    qp_dual_residual: float


@dataclass(frozen=True)
class SqpResult:
    """x (n,), whether it converged, the iterations, the per-iteration history (arrays) and the
    wall time after each iteration [s] (not part of the history: it differs between runs)."""

    x: np.ndarray
    converged: bool
    iterations: int
    history: dict
    equality_duals: np.ndarray
    message: str
    wall_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))


class SqpFailure(StageFailure):
    """The SQP could not continue (a QP failed, or the iterate is not finite)."""


def _history(rows: list[SqpIteration]) -> dict:
    keys = SqpIteration.__dataclass_fields__.keys()
    return {k: np.array([getattr(r, k) for r in rows], dtype=float) for k in keys}


def solve_sqp(nlp: NonlinearProgram, settings: SqpSettings = SqpSettings(),
              callback: Callable[[SqpIteration], None] | None = None) -> SqpResult:
    """Solve ``nlp`` from ``nlp.x0``. Raises ``SqpFailure`` when a QP fails."""
    x = np.array(nlp.x0, dtype=float)
    n = nlp.n
    H = (nlp.H + settings.proximal * sp.identity(n, format="csc")).tocsc()
    nu = 1.0
    rows: list[SqpIteration] = []
    t0 = time.perf_counter()
    # iteration 0: the initial point
    c, jc = nlp.constraints(x)
    first = SqpIteration(0, nlp.cost(x), nlp.max_violation(x), 0.0, 0.0, 0, 0.0, 0.0)
    times = [0.0]
    rows.append(first)
    if callback:
        callback(first)
    warm = None
    y_all = np.zeros(nlp.A.shape[0] + c.shape[0])
    converged, message = False, "iteration limit reached"
    # H and the sparsity pattern of [A; Jc] and C do not change between iterations
    split = split_hessian(H)
    eq_order = band_order(sp.vstack([nlp.A, jc], format="csr"))
    nonlinear_in = nlp.inequalities is not None
    d, jd = nlp.inequalities(x) if nonlinear_in else (np.zeros(0), sp.csc_matrix((0, n)))
    in_order = band_order(sp.vstack([nlp.C, jd], format="csr"))
    C_ordered = nlp.C.tocsr()[in_order].tocsc() if not nonlinear_in else None

    def ineq_violation(dz: np.ndarray) -> float:
        return float(np.sum(np.maximum(0.0, np.maximum(dz - nlp.d_upper, nlp.d_lower - dz)))) if nonlinear_in else 0.0

    for it in range(1, settings.max_iterations + 1):
        A = sp.vstack([nlp.A, jc], format="csr")[eq_order].tocsc()
        b = np.concatenate([nlp.b - nlp.A @ x, -c])[eq_order]
        cx = nlp.C @ x
        if nonlinear_in:
            C_now = sp.vstack([nlp.C, jd], format="csr")[in_order].tocsc()
            lo = np.concatenate([nlp.l - cx, nlp.d_lower - d])[in_order]
            up = np.concatenate([nlp.u - cx, nlp.d_upper - d])[in_order]
        else:
            C_now, lo, up = C_ordered, (nlp.l - cx)[in_order], (nlp.u - cx)[in_order]
        problem = QpProblem(H=H, g=nlp.H @ x + nlp.g, A=A, b=b, C=C_now, l=lo, u=up)
        try:
            sol = solve_qp(problem, settings.qp, warm, split)
        except QpFailure as err:
            raise SqpFailure(
                f"SQP iteration {it}: {err}",
                {**err.details, "iteration": it, "constraint_violation": nlp.max_violation(x),
                 "worst_constraints": nlp.worst_constraints(x)}) from err
        step = sol.x
        y_all = np.empty_like(sol.y)
        y_all[eq_order] = sol.y  # back in the order of nlp.eq_labels + nlp.nl_labels
        nu = max(nu, 1.1 * float(np.max(np.abs(sol.y))) if sol.y.size else nu)
        if nonlinear_in and sol.z.size:
            nu = max(nu, 1.1 * float(np.max(np.abs(sol.z))))

        def merit(z: np.ndarray) -> float:
            cz, _ = nlp.constraints(z)
            dz = nlp.inequalities(z)[0] if nonlinear_in else None
            return nlp.cost(z) + nu * (np.sum(np.abs(cz)) + np.sum(np.abs(nlp.A @ z - nlp.b))
                                       + (ineq_violation(dz) if nonlinear_in else 0.0))

        # directional derivative of the merit along the step (cost slope minus the ℓ1 decrease)
        phi0 = merit(x)
        slope = float((nlp.H @ x + nlp.g) @ step) - nu * (np.sum(np.abs(c)) + np.sum(np.abs(nlp.A @ x - nlp.b))
                                                         + ineq_violation(d))
        alpha = 1.0
        while True:
            trial = x + alpha * step
            if merit(trial) <= phi0 + 1e-4 * alpha * min(slope, 0.0) or alpha <= settings.min_step:
                break
            alpha *= 0.5
        x = trial
        if not np.all(np.isfinite(x)):
            raise SqpFailure(f"SQP iteration {it}: iterate is not finite", {"iteration": it})
        c, jc = nlp.constraints(x)
        if nonlinear_in:
            d, jd = nlp.inequalities(x)
        viol = nlp.max_violation(x)
        # convergence is judged on the full QP step, not the line-search-shortened one: a short
        # step after a failed merit decrease must not pass for a small one
        step_norm = float(np.max(np.abs(step) / nlp.variable_scale))
        row = SqpIteration(it, nlp.cost(x), viol, alpha, step_norm, sol.iterations,
                           sol.primal_residual, sol.dual_residual)
        rows.append(row)
        times.append(time.perf_counter() - t0)
        if callback:
            callback(row)
        warm = (np.zeros_like(step), sol.y, sol.z)
        if viol <= settings.constraint_tolerance and step_norm <= settings.step_tolerance:
            converged, message = True, f"converged in {it} iterations"
            break
    return SqpResult(x=x, converged=converged, iterations=len(rows) - 1, history=_history(rows),
                     equality_duals=y_all, message=message, wall_time_s=np.array(times))
