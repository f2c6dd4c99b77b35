"""Sequential quadratic programming with ProxSuite QPs and an ℓ1 merit line search.

Each iteration linearises the nonlinear equalities at the current point (exact Jacobians from the
transcription) and solves, with ``pipeline.optimise.qp``,

    minimise ½ Δᵀ (H + ρ I) Δ + (H x + g)ᵀ Δ
    subject to  A Δ = b − A x,   Jc Δ = −c(x),   l − C x ≤ C Δ ≤ u − C x,
                l_d − d(x) ≤ Jd Δ ≤ u_d − d(x)      (nonlinear inequalities, when the NLP has them)

then backtracks on φ(x) = f(x) + ν (‖c(x)‖₁ + ‖A x − b‖₁ + ‖max(0, d violation)‖₁) with ν above the
largest multiplier. The Hessian is the cost's (Gauss–Newton for a quadratic cost): no second
derivatives of the dynamics, unless ``SqpSettings.hessian`` says otherwise (below). Wall-clock times are kept apart from the iteration history
(``SqpResult.wall_time_s``): the history is cached content and must be the same on every rerun.
Convergence: max constraint violation ≤ ``constraint_tolerance`` and the step's largest scaled
entry ≤ ``step_tolerance``.

The Lagrangian Hessian (``SqpSettings.hessian``). With the cost's Hessian the SQP converges
linearly (biped walk, N = 200: the step shrinks by 0.67 an iteration). With "lagrangian", an
iteration whose starting violation is at most ``hessian_local_violation`` takes the NLP's
``lagrangian_hessian`` at the previous QP's multipliers of the nonlinear rows (the
transcription's: the cost's Hessian plus the contact rows' curvature,
``pipeline.optimise.lagrangian_curvature``), as it is, indefinite; the others keep the cost's:
those farther away, the one after an exact step already shorter than ``hessian_settled_step``,
and every one after a QP with it failed. Such a QP is convex only on the feasible set of its
active rows (measured on the biped walk at N = 40: on the equality rows' null space its smallest
eigenvalue is −1.1e-2, in the ankles' accelerations, positive once the active force bounds are
added), which PIQP's multistage factorisation meets only with its equality regularisation small
from its first iteration (``hessian_qp_piqp_delta_init``) and not always: a QP that fails is
solved again with the cost's Hessian (its failed attempt capped at ``hessian_qp_piqp_max_iter``
PIQP iterations). Measured on the biped walk: N = 12, 11 iterations instead of 19 (same cost to
1e-12); N = 200 after the N = 40 solve, 5 fine iterations instead of 21 (the 3rd and 4th with
the exact Hessian). The tap dancer's SQP is unchanged by it
(4 iterations either way at N = 200, ProxQP). "projected" takes the curvature projected onto the
PSD cone block by block from the second iteration on: every QP convex, but slower than the
cost's Hessian (``pipeline.optimise.lagrangian_curvature``).

Elastic steps. Far from a solution the linearised nonlinear constraints can contradict the
linear ones (bounds on forces and torques): the QP is primal infeasible although the NLP has a
solution. At an iteration whose QP reports ``PROXQP_PRIMAL_INFEASIBLE`` (or does not solve within
ProxQP's iteration cap, the mark of a nearly inconsistent QP) the step is taken from the elastic
QP instead: every linearised nonlinear row gets a free slack s,

    Jc Δ + s_c = −c(x),   l_d − d(x) ≤ Jd Δ + s_d ≤ u_d − d(x),

charged (γ/2) |s|² in the cost while the linear constraints stay hard. That QP is feasible
whenever the linear constraints are; for large γ its step is the least-squares restoration of
the linearised constraints, with the cost as a 1/γ tie-break. γ starts at ``elastic_penalty``
and is raised ×``elastic_increase`` after every elastic step, up to ``elastic_penalty_max``; the
line search's predicted decrease is the linearised one, ‖c‖₁ − ‖s‖₁. Every iteration first tries
the plain QP, so once the linearisation is consistent again the steps are the plain SQP's. An
elastic step that is small with γ at its cap ends the solve: x is then a local minimiser of the
constraint violation, the NLP locally infeasible, and the result says so (``converged`` False).
Any other QP failure stops the solve with a ``SqpFailure`` naming the iteration, the QP status
and the most violated constraints. A solve whose QPs are all feasible takes no elastic step: its
path is the one without them.

Why a quadratic and not SNOPT's ℓ1 slack penalty (s = s⁺ − s⁻, s± ≥ 0, γ Σ s±, exact once γ
exceeds the multipliers): its 2m rows s± ≥ 0 are inequality rows of ProxQP's sparse backend,
which eliminates all inequality rows last as one dense block. Measured on the first QP of the
biped walk at N = 20 (986 variables, 845 nonlinear rows): the ℓ1 form solved in 435 s (3840
ProxQP iterations), this one in 16 s, both leaving the linearised violation nowhere near zero
(the linearisation is inconsistent), so the exactness of ℓ1 buys nothing at such a point, and
near a solution the plain QP is feasible again.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import scipy.sparse as sp

from pipeline.errors import StageFailure
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.optimise.proxqp_reuse import ProxqpReuse
from pipeline.optimise.qp import (QpFailure, QpProblem, QpSettings, band_order,
                                  solve_qp, split_hessian)
from pipeline.optimise.value_layout import ValueLayout, coded, pattern_copy, same_pattern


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
        elastic: take an elastic step when a QP is primal infeasible (module docstring).
        elastic_penalty: γ of the first elastic step (cost units per squared unit of constraint).
        elastic_increase: factor on γ after each elastic step.
        elastic_penalty_max: cap on γ.
        elastic_qp_eps_abs: ProxQP's eps_abs for an elastic QP. It is a restoration step, not the
            step convergence is judged on, and ProxQP does not meet 1e-10 on it: measured on the
            biped walk at N = 12, 10 169 iterations ended at residuals 6e-10 / 1e-10.
        elastic_qp_eps_primal_inf: ProxQP's primal-infeasibility threshold for an elastic QP,
            which is feasible whenever the linear rows are: at ProxQP's 1e-4 it called such QPs
            of the biped walk infeasible.
        elastic_qp_piqp_kkt_solver: PIQP's KKT solver for an elastic QP (with ``qp.solver`` "piqp").
            Its slacks are the last variables and enter rows at every knot, so for PIQP's
            "sparse_multistage" they are one arrow as wide as the nonlinear rows, factorised
            densely: measured on the biped walk at N = 40, an elastic QP took 10 s and the next
            150 s and ended in NaN; "sparse_ldlt" orders the KKT matrix by AMD.
        hessian: "cost" (the cost's Hessian in every QP), "lagrangian" (the exact Lagrangian
            Hessian of ``NonlinearProgram.lagrangian_hessian`` near a solution) or "projected"
            (that Hessian projected onto the PSD cone block by block); module docstring.
        hessian_floor: the eigenvalue floor of the "projected" Hessian's blocks (cost units per
            product of the variables' units).
        hessian_local_violation: "lagrangian" takes the exact Hessian at an iterate whose max
            constraint violation is at most this (the constraints' units); farther away the
            cost's (measured on the biped walk at N = 40, iterations to convergence: 32 at 1e-1,
            31 at 1e-2, 27 at 1e-3, 28 at 1e-4, 32 with the cost's Hessian throughout; far from
            the solution the exact Hessian's steps are cut by the line search as much).
        hessian_settled_step: after an exact-Hessian step of scaled norm at most this, the next
            iteration takes the cost's Hessian: the error left is of the order of that step's
            square, so the next step is about as small with either Hessian, and the exact QP at
            a converged point is the one PIQP broke down on (biped walk, N = 40 and N = 200: the
            last iteration, 0.6–1.3 s lost to the failed attempt at N = 200).
        hessian_qp_piqp_delta_init: PIQP's initial equality regularisation for an exact-Hessian
            QP (``QpSettings.piqp_delta_init``; at PIQP's 1e-4 its multistage factorisation
            broke down into NaN).
        hessian_qp_piqp_max_iter: PIQP's iteration cap for an exact-Hessian QP (they solve in
            13–25; one that breaks down runs to the cap before the cost-Hessian QP replaces it).
        qp: ProxQP settings.
    """

    max_iterations: int = 30
    constraint_tolerance: float = 1e-8
    step_tolerance: float = 1e-4
    proximal: float = 1e-9
    min_step: float = 1e-3
    elastic: bool = True
    elastic_penalty: float = 1e2
    elastic_increase: float = 10.0
    elastic_penalty_max: float = 1e4
    elastic_qp_eps_abs: float = 1e-8
    elastic_qp_eps_primal_inf: float = 1e-12
    elastic_qp_piqp_kkt_solver: str = "sparse_ldlt"
    hessian: str = "cost"
    hessian_floor: float = 1e-8
    hessian_local_violation: float = 1e-3
    hessian_settled_step: float = 1e-2
    hessian_qp_piqp_delta_init: float = 1e-8
    hessian_qp_piqp_max_iter: int = 40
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
    elastic_penalty: float = 0.0   # γ of this iteration's elastic QP; 0: the plain QP
    elastic_slack: float = 0.0     # ‖s‖₁ of that QP (the linearised violation it leaves)
    hessian: int = 0               # the QP's Hessian: its index in ``HESSIANS`` (0: the cost's)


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


# the plain QP's failures that switch the iteration to an elastic step: infeasible, and not
# solved within ProxQP's iterations (measured on the biped walk at N = 24: a nearly inconsistent
# QP ran 27 112 iterations to a primal residual of 6.6e-6); Clarabel's and PIQP's statuses of the
# same meaning (``qp.solve_qp_clarabel``, ``qp.solve_qp_piqp``: PIQP ends an infeasible QP at its
# iteration cap)
ELASTIC_STATUSES = ("PROXQP_PRIMAL_INFEASIBLE", "PROXQP_MAX_ITER_REACHED",
                    "PrimalInfeasible", "AlmostPrimalInfeasible", "MaxIterations",
                    "PIQP_PRIMAL_INFEASIBLE", "PIQP_MAX_ITER_REACHED")


# the QP Hessians (``SqpSettings.hessian``)
HESSIANS = ("cost", "lagrangian", "projected")


class SqpFailure(StageFailure):
    """The SQP could not continue (a QP failed, or the iterate is not finite)."""


def _history(rows: list[SqpIteration]) -> dict:
    keys = SqpIteration.__dataclass_fields__.keys()
    return {k: np.array([getattr(r, k) for r in rows], dtype=float) for k in keys}


def _elastic_qp(problem: QpProblem, n_lin_eq: int, n_lin_in: int, eq_order: np.ndarray,
                in_order: np.ndarray, gamma: float) -> tuple[QpProblem, int]:
    """The elastic form of ``problem`` (module docstring) and its slack count m.

    ``problem``'s rows are permuted by ``eq_order`` / ``in_order`` from the stacking [linear;
    nonlinear]; the first ``n_lin_eq`` / ``n_lin_in`` rows of that stacking are the linear ones.
    Variables: (Δ (n), s (m)), the slacks ordered as [nonlinear equalities, nonlinear
    inequalities], each entering its own row with coefficient 1; no row is added. The cost is the
    elastic one divided by γ, ½ Δᵀ H Δ / γ + gᵀ Δ / γ + ½ |s|² (same solution; its multipliers
    are the elastic QP's / γ), so that ProxQP's absolute dual-residual and duality-gap tolerances
    keep their meaning at any γ."""
    n_eq, n_in = problem.A.shape[0], problem.C.shape[0]
    m_eq, m_in = n_eq - n_lin_eq, n_in - n_lin_in
    m = m_eq + m_in
    eq_pos = np.empty(n_eq, dtype=np.int64)
    eq_pos[eq_order] = np.arange(n_eq)
    in_pos = np.empty(n_in, dtype=np.int64)
    in_pos[in_order] = np.arange(n_in)
    E = sp.csr_matrix((np.ones(m_eq), (eq_pos[n_lin_eq:], np.arange(m_eq))), shape=(n_eq, m))
    D = sp.csr_matrix((np.ones(m_in), (in_pos[n_lin_in:], m_eq + np.arange(m_in))), shape=(n_in, m))
    H = sp.block_diag([problem.H / gamma, sp.identity(m)], format="csc")
    g = np.concatenate([problem.g / gamma, np.zeros(m)])
    return QpProblem(H=H, g=g, A=sp.hstack([problem.A, E], format="csc"), b=problem.b,
                     C=sp.hstack([problem.C, D], format="csc"), l=problem.l, u=problem.u), m


class _OrderedRows:
    """``sp.vstack([fixed, varying], format="csr")[order].tocsc()`` for a ``varying`` matrix whose
    sparsity pattern does not change: the stacking is traced once (``value_layout``) and afterwards
    only the values are copied in; the same matrix, entry for entry, as the stacking gives (1.2 ms
    a QP for the tap dancer at N = 200)."""

    def __init__(self, fixed: sp.spmatrix, order: np.ndarray):
        self.fixed, self.order = fixed, order
        self.pattern = self.layout = None

    def _stack(self, varying: sp.spmatrix) -> sp.csc_matrix:
        return sp.vstack([self.fixed, varying], format="csr")[self.order].tocsc()

    def __call__(self, varying: sp.spmatrix) -> sp.csc_matrix:
        if not sp.isspmatrix_csc(varying):
            return self._stack(varying)
        if not same_pattern(self.pattern, varying):
            offset = 1.0 + float(np.max(np.abs(self.fixed.data), initial=0.0))
            layout = ValueLayout.trace(self._stack(coded(varying, offset)), varying.nnz, offset)
            if layout is None:
                return self._stack(varying)
            self.layout, self.pattern = layout, pattern_copy(varying)
        return self.layout.fill(varying.data)


def solve_sqp(nlp: NonlinearProgram, settings: SqpSettings = SqpSettings(),
              callback: Callable[[SqpIteration], None] | None = None) -> SqpResult:
    """Solve ``nlp`` from ``nlp.x0``. Raises ``SqpFailure`` when a QP fails (other than by primal
    infeasibility, which switches to elastic mode when ``settings.elastic``)."""
    x = np.array(nlp.x0, dtype=float)
    n = nlp.n
    if settings.hessian not in HESSIANS:
        raise ValueError(f"SQP Hessian {settings.hessian!r}: one of {', '.join(HESSIANS)}")
    if settings.hessian != "cost" and nlp.lagrangian_hessian is None:
        raise ValueError(f'SQP Hessian "{settings.hessian}": this NLP has no lagrangian_hessian')
    proximal = settings.proximal * sp.identity(n, format="csc")
    H_cost = H = (nlp.H + proximal).tocsc()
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
    z_all = np.zeros(0)
    converged, message = False, "iteration limit reached"
    # H and the sparsity pattern of [A; Jc] and C do not change between iterations
    split = split_hessian(H)
    eq_order = band_order(sp.vstack([nlp.A, jc], format="csr"))
    ordered_eq = _OrderedRows(nlp.A, eq_order)
    # what the ProxQP solves with the cost's Hessian share (``proxqp_reuse``); elastic QPs apart
    reuse, elastic_reuse = ProxqpReuse(), ProxqpReuse()
    nonlinear_in = nlp.inequalities is not None
    d, jd = nlp.inequalities(x) if nonlinear_in else (np.zeros(0), sp.csc_matrix((0, n)))
    in_order = band_order(sp.vstack([nlp.C, jd], format="csr"))
    C_ordered = nlp.C.tocsr()[in_order].tocsc() if not nonlinear_in else None
    n_lin_eq, n_lin_in = nlp.A.shape[0], nlp.C.shape[0]
    gamma = 0.0          # the elastic penalty; 0 until a QP is infeasible
    elastic_split = None

    def ineq_violation(dz: np.ndarray) -> float:
        return float(np.sum(np.maximum(0.0, np.maximum(dz - nlp.d_upper, nlp.d_lower - dz)))) if nonlinear_in else 0.0

    def failure(it: int, err: QpFailure, mode: str) -> SqpFailure:
        return SqpFailure(
            f"SQP iteration {it}{mode}: {err}",
            {**err.details, "iteration": it, "constraint_violation": nlp.max_violation(x),
             "elastic_penalty": gamma, "worst_constraints": nlp.worst_constraints(x)})

    cost_split = split
    hessian_now, exact_failed = "cost", False
    for it in range(1, settings.max_iterations + 1):
        # the QP's Hessian (module docstring): from the second iteration on, with the previous
        # QP's multipliers of the nonlinear rows (each after the linear ones)
        hessian_now = "cost"
        if it > 1 and settings.hessian == "projected":
            hessian_now = "projected"
        elif (it > 1 and settings.hessian == "lagrangian" and not exact_failed
              and rows[-1].constraint_violation <= settings.hessian_local_violation
              and not (rows[-1].hessian == HESSIANS.index("lagrangian")
                       and rows[-1].step_norm <= settings.hessian_settled_step)):
            hessian_now = "lagrangian"
        if hessian_now == "cost":
            H, split = H_cost, cost_split
        else:
            floor = settings.hessian_floor if hessian_now == "projected" else None
            H = (nlp.lagrangian_hessian(x, y_all[n_lin_eq:], z_all[n_lin_in:], floor) + proximal).tocsc()
            split = None   # H changes: ``solve_qp`` splits each one itself
        A = ordered_eq(jc)
        b = np.concatenate([nlp.b - nlp.A @ x, -c])[eq_order]
        cx = nlp.C @ x
        if nonlinear_in:
            C_now = sp.vstack([nlp.C, jd], format="csr")[in_order].tocsc()
            lo = np.concatenate([nlp.l - cx, nlp.d_lower - d])[in_order]
            up = np.concatenate([nlp.u - cx, nlp.d_upper - d])[in_order]
        else:
            C_now, lo, up = C_ordered, (nlp.l - cx)[in_order], (nlp.u - cx)[in_order]
        problem = QpProblem(H=H, g=nlp.H @ x + nlp.g, A=A, b=b, C=C_now, l=lo, u=up)
        slack, elastic_now = 0.0, False
        try:
            try:
                qp_settings = settings.qp if hessian_now != "lagrangian" else \
                    replace(settings.qp, piqp_delta_init=settings.hessian_qp_piqp_delta_init,
                            piqp_max_iter=settings.hessian_qp_piqp_max_iter)
                sol = solve_qp(problem, qp_settings, None if warm is None else (np.zeros(n), *warm), split,
                               reuse if hessian_now == "cost" else None)
            except QpFailure:
                if hessian_now != "lagrangian":
                    raise
                exact_failed = True   # the rest of the solve takes the cost's Hessian
                # the exact Hessian's QP failed: this iteration's QP with the cost's Hessian
                hessian_now, H = "cost", H_cost
                problem = replace(problem, H=H_cost)
                sol = solve_qp(problem, settings.qp, None if warm is None else (np.zeros(n), *warm), cost_split,
                               reuse)
        except QpFailure as err:
            if not (settings.elastic and err.solution.status in ELASTIC_STATUSES):
                raise failure(it, err, "") from err
            elastic_now = True
            gamma = settings.elastic_penalty if gamma == 0.0 else gamma
        if elastic_now:
            elastic, m = _elastic_qp(problem, n_lin_eq, n_lin_in, eq_order, in_order, gamma)
            if hessian_now != "cost":
                this_split = split_hessian(elastic.H)
            else:
                if elastic_split is None:
                    elastic_split = split_hessian(elastic.H)
                this_split = elastic_split
            # the elastic QP's multipliers are those of the QP above divided by γ
            scaled = None if warm is None else (np.zeros(n + m), warm[0] / gamma, warm[1] / gamma)
            try:
                sol = solve_qp(elastic, replace(settings.qp, eps_abs=settings.elastic_qp_eps_abs,
                                                eps_primal_inf=settings.elastic_qp_eps_primal_inf,
                                                piqp_kkt_solver=settings.elastic_qp_piqp_kkt_solver),
                               scaled, this_split, elastic_reuse if hessian_now == "cost" else None)
            except QpFailure as err:
                raise failure(it, err, f" (elastic QP, γ = {gamma:.1e})") from err
            slack = float(np.sum(np.abs(sol.x[n:])))
            y_qp, z_qp = gamma * sol.y, gamma * sol.z
        else:
            y_qp, z_qp = sol.y, sol.z
        step = sol.x[:n]
        y_all = np.empty_like(y_qp)
        y_all[eq_order] = y_qp  # back in the order of nlp.eq_labels + nlp.nl_labels
        z_all = np.empty_like(z_qp)
        z_all[in_order] = z_qp  # back in the order of nlp.ineq_labels + nlp.nl_ineq_labels
        nu = max(nu, 1.1 * float(np.max(np.abs(y_qp))) if y_qp.size else nu)
        if nonlinear_in and z_qp.size:
            nu = max(nu, 1.1 * float(np.max(np.abs(z_qp))))

        def merit(z: np.ndarray) -> float:
            cz, _ = nlp.constraints(z)
            dz = nlp.inequalities(z)[0] if nonlinear_in else None
            return nlp.cost(z) + nu * (np.sum(np.abs(cz)) + np.sum(np.abs(nlp.A @ z - nlp.b))
                                       + (ineq_violation(dz) if nonlinear_in else 0.0))

        # directional derivative of the merit along the step (cost slope minus the ℓ1 decrease
        # the linearisation predicts: all of it, less the elastic slacks left)
        phi0 = merit(x)
        slope = float((nlp.H @ x + nlp.g) @ step) - nu * (np.sum(np.abs(c)) + np.sum(np.abs(nlp.A @ x - nlp.b))
                                                         + ineq_violation(d) - slack)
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
                           sol.primal_residual, sol.dual_residual, gamma if elastic_now else 0.0, slack,
                           HESSIANS.index(hessian_now))
        rows.append(row)
        times.append(time.perf_counter() - t0)
        if callback:
            callback(row)
        warm = (y_qp, z_qp)
        if viol <= settings.constraint_tolerance and step_norm <= settings.step_tolerance:
            converged, message = True, f"converged in {it} iterations"
            break
        if elastic_now:
            if step_norm <= settings.step_tolerance and gamma >= settings.elastic_penalty_max:
                message = (f"locally infeasible: a minimiser of the constraint violation (max "
                           f"{viol:.3e}) at γ = {gamma:.1e} after {it} iterations")
                break
            gamma = min(settings.elastic_penalty_max, gamma * settings.elastic_increase)
    return SqpResult(x=x, converged=converged, iterations=len(rows) - 1, history=_history(rows),
                     equality_duals=y_all, message=message, wall_time_s=np.array(times))


def require_feasible(nlp: NonlinearProgram, result: SqpResult, settings: SqpSettings) -> None:
    """Raise ``StageFailure`` (with the iteration, the violation and the most violated rows) when
    ``result`` ends with a constraint violation above ``settings.constraint_tolerance``."""
    violation = nlp.max_violation(result.x)
    if violation > settings.constraint_tolerance:
        raise StageFailure(
            f"SQP ended infeasible after {result.iterations} iterations: max constraint violation "
            f"{violation:.3e} > {settings.constraint_tolerance:.1e} ({result.message})",
            {"iteration": result.iterations, "constraint_violation": violation,
             "worst_constraints": nlp.worst_constraints(result.x)})
