"""One quadratic program and its ProxSuite solve, with the status checked and residuals recomputed.

    minimise ½ xᵀ H x + gᵀ x   subject to   A x = b,   l ≤ C x ≤ u

Matrices are scipy CSC (ProxQP's sparse backend). The caller recomputes nothing: ``solve_qp``
returns residuals measured here from the returned x, y, z, never the solver's own claim.
With ``QpSettings.solver = "clarabel"`` the QP goes to Clarabel instead (``solve_qp_clarabel``,
an interior-point method, for the QPs ProxQP does not solve), with ``"piqp"`` to PIQP
(``solve_qp_piqp``, a proximal interior-point method; what follows is about ProxQP). With
``QpSettings.equality_kkt`` a QP whose working set has no inequality row is solved by one LDLᵀ
of its KKT matrix instead (``pipeline.optimise.equality_kkt``; off by default).

What ProxQP is given is an equivalent QP with the same solution (x, y, z), shaped for how
ProxQP 0.8's sparse backend works; on the orbit problem this turned its time per QP from
growing as N^2.8 into linear in N. The reasons, each measured on the orbit transcription:

- Ordering. ProxQP orders its KKT matrix [H Aᵀ Cᵀ; A −μ 0; C 0 −μ] with Eigen's AMD, which
  treats every node without a *structural* diagonal entry as dense and puts it last, in index
  order; the constraint columns never have one (−μ is added at factorisation). So the variables
  are eliminated first, then the equality rows in the order given, then the inequality rows.
  With a torque-rate term, H couples τ_k and τ_{k+1} along a whole phase, and eliminating that
  chain before any constraint row makes all its constraint rows one dense block: 1.5·10⁶ factor
  entries at N = 400 (quadratic in N), against 1.05·10⁵ here. ``proxqp_form`` therefore writes
  the coupled part of H as H_JJ = L D Lᵀ (``split_hessian``: unit lower L, D ≥ 0 diagonal),
  adds variables w = Lᵀ x_J with the equality rows w − Lᵀ x_J = 0 and the cost ½ wᵀ D w (H
  becomes diagonal, the QP is the same), and sorts the equality rows by first column
  (``band_order``), which keeps the Schur complement of a knot-major transcription banded.
- μ updates. When ProxQP's BCL schedule changes μ it applies one sparse rank-one update per
  constraint row, each along the elimination-tree path to the root. For a banded problem that
  path has O(N) columns, so every μ change costs O(N²): about 0.8 s at N = 800, and a QP made
  4–6 of them. ``mu_eq``/``mu_in`` hold μ fixed instead (``mu_update_factor`` = 1); with μ fixed
  ProxQP meets its residual test in fewer iterations but with a less accurate step along the
  directions that only the SQP's 10⁻⁹ proximal weight pins down, so it solves to
  ``eps_abs × fixed_mu_tolerance``; that matches ProxQP's own schedule to ~10⁻⁹.
- Inequality rows are eliminated last, so ProxQP's factor storage (sized for every row active)
  holds a dense block over them all, n_in²/2 entries; its Automatic backend switches to a
  matrix-free MINRES when that passes 10⁷ (N = 800), so ``sparse_backend`` is SparseCholesky,
  and ``screen_inequalities`` gives ProxQP only a working set of rows (``solve_qp_once``).
- A solve that fails this way is retried once with every row and ProxQP's own μ schedule
  (``fallback``), the formulation used before, so a hard QP costs more but is not lost. With μ
  fixed, a QP far from its solution can make ProxQP's inner line search crawl (measured: the first
  QP of an SQP started from the thesis-ch6 motion ran 18 000 inner iterations in 20 outer ones,
  over 200 s in all, where ProxQP's own schedule solves it in 23 iterations, 0.1 s), so the
  fixed-μ solve is capped at ``fixed_mu_max_iter`` outer and ``fixed_mu_max_iter_in`` inner
  iterations before the fallback takes over.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import clarabel
import numpy as np
import piqp
import proxsuite
import scipy.sparse as sp
import scipy.sparse.linalg as spla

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

    ``sparse_backend``, ``screen_inequalities``, ``mu_eq``/``mu_in`` and ``fallback`` are how the QP
    is given to ProxQP (module docstring); they change the cost of a solve, not its solution.

    The duality gap is checked too: without it ProxQP may stop with an inequality's multiplier
    non-zero while the constraint is still 1e-6 away from active (seen on a two-variable box QP).
    """

    eps_abs: float = 1e-10
    eps_rel: float = 0.0
    max_iter: int = 10_000
    check_duality_gap: bool = True
    sparse_backend: str = "SparseCholesky"   # a proxsuite.proxqp.SparseBackend name
    screen_inequalities: bool = True
    mu_eq: float | None = 1e-5   # ProxQP's μ_eq, μ_in held fixed; None: ProxQP's own BCL schedule
    mu_in: float | None = 1e-4
    fixed_mu_tolerance: float = 1e-2  # with μ fixed, ProxQP's eps_abs is eps_abs × this
    fixed_mu_max_iter: int = 200      # with μ fixed: ProxQP's outer iterations at most
    fixed_mu_max_iter_in: int = 10    # and inner iterations per outer one (then the fallback solves)
    fallback: bool = True        # a failed solve is retried (fixed μ at plain eps_abs, then every row and ProxQP's schedule)
    eps_primal_inf: float = 1e-4  # ProxQP's primal-infeasibility test (its default)
    solver: str = "proxqp"        # "proxqp", "clarabel" (``solve_qp_clarabel``) or "piqp" (``solve_qp_piqp``)
    clarabel_max_iter: int = 200  # Clarabel's iteration cap (it takes 15–60 on the core's QPs)
    piqp_max_iter: int = 120      # PIQP's iteration cap (``PIQP_SOLVED``: 80 and 200 measured worse)
    piqp_kkt_solver: str = "sparse_multistage"   # a piqp.KKTSolver name (``solve_qp_piqp``)
    piqp_gap_rel: float = 1e-8    # PIQP's relative duality-gap tolerance (its absolute one is eps_abs)
    piqp_almost_eps: float = 1e-7  # at PIQP's iteration cap, residuals ≤ this are a solution (``solve_qp_piqp``)
    piqp_delta_init: float | None = None  # PIQP's initial equality regularisation δ; None: PIQP's (1e-4)
    equality_kkt: bool = False    # with ProxQP, a QP whose working set has no inequality row solved by one LDLᵀ (``equality_kkt``)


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


def band_order(matrix: sp.spmatrix) -> np.ndarray:
    """Row permutation sorting rows by their first non-zero column (stable); empty rows last.

    Transcriptions stack constraints by kind (all dynamics rows, then all integration rows…);
    interleaving them along the knots keeps the constraint part of ProxQP's KKT matrix banded
    (see the module docstring for why ProxQP keeps the rows in the order given).
    """
    m = matrix.tocsr()
    first = np.full(m.shape[0], m.shape[1], dtype=np.int64)
    nonempty = np.diff(m.indptr) > 0
    first[nonempty] = np.minimum.reduceat(m.indices, m.indptr[:-1][nonempty]) if nonempty.any() else 0
    return np.argsort(first, kind="stable")


@dataclass(frozen=True)
class HessianSplit:
    """H = diag(h) + E_Jᵀ L diag(d) Lᵀ E_J: ``coupled`` (J, the variables with an off-diagonal
    entry), ``lower`` (L, unit lower, |J| × |J|), ``pivots`` (d ≥ 0), ``diagonal`` (h, 0 on J)."""

    coupled: np.ndarray
    lower: sp.csc_matrix
    pivots: np.ndarray
    diagonal: np.ndarray


def split_hessian(H: sp.spmatrix) -> HessianSplit | None:
    """The split above, or None when H is diagonal or its coupled block has no LDLᵀ in natural
    order with d ≥ 0 (then H is passed to ProxQP as it is)."""
    H = sp.csc_matrix(H)
    off = sp.triu(H, 1).tocoo()
    keep = off.data != 0.0
    if not keep.any():
        return None
    J = np.unique(np.concatenate([off.row[keep], off.col[keep]]))
    HJ = H[J][:, J].tocsc()
    try:
        lu = spla.splu(HJ, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:
        return None
    if not (np.array_equal(lu.perm_r, np.arange(J.size)) and np.array_equal(lu.perm_c, np.arange(J.size))):
        return None
    L, d = lu.L.tocsc(), lu.U.diagonal().copy()
    scale = max(float(np.max(np.abs(HJ.data))), 1e-300)
    if np.any(d < -1e-12 * scale) or abs(L @ sp.diags(d) @ L.T - HJ).max() > 1e-12 * scale:
        return None
    h = H.diagonal().copy()
    h[J] = 0.0
    return HessianSplit(coupled=J, lower=L, pivots=np.maximum(d, 0.0), diagonal=h)


@dataclass(frozen=True)
class ProxqpForm:
    """The QP handed to ProxQP (``problem``: variables x then w, rows permuted by ``eq_order``) and
    how to map its solution back."""

    problem: QpProblem
    n: int
    n_eq: int
    eq_order: np.ndarray
    split: HessianSplit | None


def proxqp_form(problem: QpProblem, split: HessianSplit | None = None,
                rows: np.ndarray | None = None) -> ProxqpForm:
    """The equivalent QP ProxQP factorises with fill linear in the size of a banded problem
    (module docstring). ``split``: ``split_hessian(problem.H)``, computed here when not given;
    ``rows``: the inequality rows to keep (all when None)."""
    n, n_eq = problem.n, problem.A.shape[0]
    split = split_hessian(problem.H) if split is None else split
    C, l, u = problem.C, problem.l, problem.u
    if rows is not None:
        C, l, u = sp.csr_matrix(C)[rows], l[rows], u[rows]
    if split is None:
        H, g, A, b = problem.H, problem.g, problem.A, problem.b
    else:
        J, k = split.coupled, split.coupled.size
        H = sp.diags(np.concatenate([split.diagonal, split.pivots]), format="csc")
        g = np.concatenate([problem.g, np.zeros(k)])
        pick = sp.csr_matrix((np.ones(k), (np.arange(k), J)), shape=(k, n))
        W = sp.hstack([-(split.lower.T @ pick), sp.identity(k)], format="csr")
        A = sp.vstack([sp.hstack([problem.A, sp.csr_matrix((n_eq, k))]), W], format="csr")
        b = np.concatenate([problem.b, np.zeros(k)])
        C = sp.hstack([C, sp.csr_matrix((C.shape[0], k))], format="csc")
    order = band_order(A) if A.shape[0] else np.arange(0)
    A = sp.csr_matrix(A)[order].tocsc()
    return ProxqpForm(problem=QpProblem(H=sp.csc_matrix(H), g=g, A=A, b=b[order], C=sp.csc_matrix(C),
                                        l=l, u=u),
                      n=n, n_eq=n_eq, eq_order=order, split=split)


def _proxqp(P: QpProblem, settings: QpSettings, guess=None):
    """One ProxQP solve of ``P`` (already in ProxQP form) from ``guess`` = (x, y, z) or cold:
    ProxQP's results."""
    return _proxqp_solver(P, settings, guess).results


def _proxqp_solver(P: QpProblem, settings: QpSettings, guess=None):
    """The ProxQP object that solved ``P`` (``_proxqp``), for ``ProxqpReuse`` to update."""
    qp = proxsuite.proxqp.sparse.QP(P.n, P.A.shape[0], P.C.shape[0])
    fixed = settings.mu_eq is not None and settings.mu_in is not None
    eps = settings.eps_abs * (settings.fixed_mu_tolerance if fixed else 1.0)
    qp.settings.eps_abs = eps
    qp.settings.eps_rel = settings.eps_rel
    qp.settings.max_iter = min(settings.max_iter, settings.fixed_mu_max_iter) if fixed else settings.max_iter
    if fixed:
        qp.settings.max_iter_in = settings.fixed_mu_max_iter_in
    qp.settings.check_duality_gap = settings.check_duality_gap
    qp.settings.eps_duality_gap_abs = eps
    qp.settings.eps_duality_gap_rel = 0.0
    qp.settings.verbose = False
    qp.settings.eps_primal_inf = settings.eps_primal_inf
    qp.settings.sparse_backend = getattr(proxsuite.proxqp.SparseBackend, settings.sparse_backend)
    if guess is not None:
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
    if fixed:
        qp.settings.mu_update_factor = 1.0
        qp.settings.default_mu_eq = settings.mu_eq
        qp.settings.default_mu_in = settings.mu_in
    qp.init(P.H, P.g, P.A, P.b, P.C, P.l, P.u)
    if guess is not None:
        qp.solve(*guess)
    else:
        qp.solve()
    return qp


def solve_qp(problem: QpProblem, settings: QpSettings = QpSettings(),
             warm_start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
             split: HessianSplit | None = None, reuse=None) -> QpSolution:
    """``solve_qp_once``; if that fails and ``settings.fallback``: with μ fixed, once more at
    ProxQP's plain ``eps_abs`` test (not ``eps_abs × fixed_mu_tolerance``) and 5× its iteration
    caps, and if that fails too, once more with every inequality row and ProxQP's own μ schedule
    (the error raised is then the last one's). The middle retry is for large cold QPs:
    on the core's tap dancer at N = 800 the first QP stalled at a primal residual of 1e-10
    against the fixed-μ test's 1e-12 and the μ-schedule fallback then took 145 s.

    ``reuse``: a ``proxqp_reuse.ProxqpReuse`` shared by the QPs of one SQP solve (ProxQP only):
    the same solutions, with the form's sparsity work and the ProxQP object reused."""
    if settings.solver == "clarabel":
        return solve_qp_clarabel(problem, settings)
    if settings.solver == "piqp":
        return solve_qp_piqp(problem, settings)
    if settings.solver != "proxqp":
        raise ValueError(f"QP solver {settings.solver!r}: one of proxqp, clarabel, piqp")
    split = split_hessian(problem.H) if split is None else split
    try:
        return solve_qp_once(problem, settings, warm_start, split, reuse)
    except QpFailure:
        fixed = settings.mu_eq is not None and settings.mu_in is not None
        if settings.fallback and fixed and settings.fixed_mu_tolerance < 1.0:
            relaxed = replace(settings, fixed_mu_tolerance=1.0,
                              fixed_mu_max_iter=5 * settings.fixed_mu_max_iter,
                              fixed_mu_max_iter_in=5 * settings.fixed_mu_max_iter_in)
            try:
                return solve_qp_once(problem, relaxed, warm_start, split, reuse)
            except QpFailure:
                pass
        plain = replace(settings, screen_inequalities=False, mu_eq=None, mu_in=None)
        if not settings.fallback or plain == settings:
            raise
        return solve_qp_once(problem, plain, warm_start, split, reuse)


def solve_qp_once(problem: QpProblem, settings: QpSettings = QpSettings(),
                  warm_start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                  split: HessianSplit | None = None, reuse=None) -> QpSolution:
    """Solve with ProxQP's sparse backend (on ``proxqp_form(problem, split, rows)``); raise
    ``QpFailure`` unless the status is PROXQP_SOLVED. ``split``: pass ``split_hessian(H)`` when
    solving many QPs with the same H; ``reuse``: a ``proxqp_reuse.ProxqpReuse`` (``solve_qp``).

    With ``settings.screen_inequalities`` ProxQP is given only a working set of inequality rows:
    those with a non-zero warm-start multiplier or violated at the warm-start point (at 0 when
    cold). After each solve, rows left out that the solution violates by more than eps_abs join
    the set and ProxQP is warm-started again. At the end every row is satisfied and the rows left
    out have z = 0, so (x, y, z) satisfies the KKT conditions of the whole QP: the solution is the
    one of the QP with every row (it is unique, H being positive definite).
    """
    n_in = problem.C.shape[0]
    split = split_hessian(problem.H) if split is None else split
    if settings.screen_inequalities and n_in:
        x0 = np.zeros(problem.n) if warm_start is None else np.asarray(warm_start[0], dtype=float)
        cx0 = problem.C @ x0
        keep = (cx0 > problem.u + settings.eps_abs) | (cx0 < problem.l - settings.eps_abs)
        if warm_start is not None:
            keep |= np.asarray(warm_start[2]) != 0
    else:
        keep = np.ones(n_in, dtype=bool)
    if settings.equality_kkt and (settings.screen_inequalities or not n_in) and not keep.any():
        exact = _solve_equality_kkt(problem, settings, reuse)
        if isinstance(exact, QpSolution):
            return exact
        keep |= exact   # the rows the equality-constrained solution violates: ProxQP with them
    guess = None
    iterations = 0
    z_full = np.zeros(n_in)
    while True:
        rows = np.flatnonzero(keep)
        form = proxqp_form(problem, split, rows) if reuse is None else reuse.form(problem, split, rows)
        if guess is None and warm_start is not None:
            guess = _lift_guess(form, warm_start[0], warm_start[1], np.asarray(warm_start[2])[rows])
        elif guess is not None:
            guess = (guess[0], guess[1], z_full[rows])
        res = _proxqp(form.problem, settings, guess) if reuse is None else reuse.solve(form.problem, settings, guess)
        iterations += int(res.info.iter)
        solved = res.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        z_full = np.zeros(n_in)
        z_full[rows] = np.array(res.z)
        if not solved or keep.all():
            break
        cx = problem.C @ np.array(res.x)[:form.n]
        added = ~keep & ((cx > problem.u + settings.eps_abs) | (cx < problem.l - settings.eps_abs))
        if not added.any():
            break
        keep |= added
        guess = (np.array(res.x), np.array(res.y), None)
    x = np.array(res.x)[:form.n]
    y_lifted = np.empty(form.problem.A.shape[0])
    y_lifted[form.eq_order] = np.array(res.y)
    y, z = y_lifted[:form.n_eq], z_full
    primal, dual = residuals(problem, x, y, z)
    status = str(res.info.status).split(".")[-1]
    sol = QpSolution(x=x, y=y, z=z, status=status, iterations=iterations,
                     primal_residual=primal, dual_residual=dual)
    if not solved or not np.all(np.isfinite(x)):
        raise QpFailure(f"QP not solved: status {status} after {sol.iterations} iterations "
                        f"(primal residual {primal:.3e}, dual residual {dual:.3e})", problem, sol,
                        {"qp_status": status, "qp_iterations": sol.iterations,
                         "primal_residual": primal, "dual_residual": dual})
    return sol


def _solve_equality_kkt(problem: QpProblem, settings: QpSettings, reuse=None):
    """``QpSettings.equality_kkt``: the QP's solution when its equality-constrained solution (one
    LDLᵀ of the KKT matrix, ``equality_kkt.EqualityKkt``) satisfies every inequality row (within
    eps_abs, its residuals within eps_abs too: then z = 0 and the KKT conditions of the whole QP
    hold), else the mask of the rows it violates (none when the residuals missed: ProxQP solves)."""
    from pipeline.optimise.equality_kkt import EqualityKkt

    kkt = reuse.kkt if reuse is not None else EqualityKkt()
    x, y = kkt.solve(problem.H, problem.g, problem.A, problem.b)
    n_in = problem.C.shape[0]
    cx = problem.C @ x if n_in else np.zeros(0)
    violated = (cx > problem.u + settings.eps_abs) | (cx < problem.l - settings.eps_abs)
    z = np.zeros(n_in)
    primal, dual = residuals(problem, x, y, z) if np.all(np.isfinite(x)) and np.all(np.isfinite(y)) \
        else (np.inf, np.inf)
    if max(primal, dual) > settings.eps_abs:
        return np.zeros(n_in, dtype=bool)
    if violated.any():
        return violated
    return QpSolution(x=x, y=y, z=z, status=KKT_SOLVED, iterations=0, primal_residual=primal,
                      dual_residual=dual)


# the status of a QP solved by ``_solve_equality_kkt`` (no ProxQP iteration: 0 in the SQP's history)
KKT_SOLVED = "KKT_SOLVED"


def _lift_guess(form: ProxqpForm, x: np.ndarray, y: np.ndarray, z: np.ndarray):
    """A warm start (x, y, z) of the original QP as one of ``form.problem``: w = Lᵀ x_J and, from
    w's stationarity D w + y_w = 0, y_w = −D w."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if form.split is None:
        x2, y2 = x, y
    else:
        w = form.split.lower.T @ x[form.split.coupled]
        x2 = np.concatenate([x, w])
        y2 = np.concatenate([y, -form.split.pivots * w])
    return x2, y2[form.eq_order], np.asarray(z, dtype=float)


# Clarabel's statuses that are solutions: "AlmostSolved" is its reduced-accuracy stop (residuals
# of about 1e-8 on the core's QPs), taken as a step like any other: the SQP judges convergence on
# the nonlinear program's own violation and step, not on one QP's residuals
CLARABEL_SOLVED = ("Solved", "AlmostSolved")


def solve_qp_clarabel(problem: QpProblem, settings: QpSettings = QpSettings()) -> QpSolution:
    """Solve with Clarabel (an interior-point method: no warm start, nor screening of the rows).

    For the QPs ProxQP handles badly: nearly singular H (free directions that cost almost nothing)
    with degenerate rows (multipliers of 1e6). Measured on the biped walk at N = 12 (weight_acceleration
    1e-3): the second SQP iteration's QP, warm-started, ran ProxQP to its iteration caps (27 271
    iterations, primal residual 2.5e-5) and into an elastic step; Clarabel solves each of that
    solve's QPs (N = 12: 14–114 iterations, 0.03–0.17 s; N = 40: 16–37, 0.6–1.4 s). Rows: A x = b as a zero cone, l ≤ C x ≤ u as the
    finite sides of a non-negative cone. Raises ``QpFailure`` with Clarabel's status (e.g.
    "PrimalInfeasible", "MaxIterations") unless it is one of ``CLARABEL_SOLVED``."""
    n_eq = problem.A.shape[0]
    C = sp.csr_matrix(problem.C)
    upper, lower = np.isfinite(problem.u), np.isfinite(problem.l)
    rows = sp.vstack([sp.csr_matrix(problem.A), C[upper], -C[lower]], format="csc")
    rhs = np.concatenate([problem.b, problem.u[upper], -problem.l[lower]])
    cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(int(upper.sum() + lower.sum()))]
    options = clarabel.DefaultSettings()
    options.verbose = False
    options.max_iter = settings.clarabel_max_iter
    options.tol_gap_abs = options.tol_gap_rel = options.tol_feas = settings.eps_abs
    out = clarabel.DefaultSolver(sp.triu(sp.csc_matrix(problem.H), format="csc"), np.asarray(problem.g, dtype=float),
                                 rows, rhs, cones, options).solve()
    x, dual = np.array(out.x), np.array(out.z)
    y = dual[:n_eq]
    z = np.zeros(problem.C.shape[0])
    n_up = int(upper.sum())
    z[upper] += dual[n_eq:n_eq + n_up]
    z[lower] -= dual[n_eq + n_up:]
    status = str(out.status)
    primal, dual_res = residuals(problem, x, y, z) if np.all(np.isfinite(x)) else (np.inf, np.inf)
    sol = QpSolution(x=x, y=y, z=z, status=status, iterations=int(out.iterations),
                     primal_residual=primal, dual_residual=dual_res)
    if status not in CLARABEL_SOLVED or not np.all(np.isfinite(x)):
        raise QpFailure(f"QP not solved: Clarabel status {status} after {sol.iterations} iterations "
                        f"(primal residual {primal:.3e}, dual residual {dual_res:.3e})", problem, sol,
                        {"qp_status": status, "qp_iterations": sol.iterations,
                         "primal_residual": primal, "dual_residual": dual_res})
    return sol


# PIQP's statuses that are solutions: "PIQP_ALMOST_SOLVED" is not PIQP's own but the iteration cap
# reached with the residuals recomputed here ≤ ``QpSettings.piqp_almost_eps``, the counterpart of
# Clarabel's "AlmostSolved" (``CLARABEL_SOLVED``). Measured on the biped walk at N = 200: from the
# 20th QP of the SQP on, a third of the QPs ended at the cap with primal residuals of 2e-9–9e-9 and
# dual ones of 6e-11–4e-10; as failures they became elastic steps, whose large steps the line
# search cut to α = 0.001, and the SQP stalled at a violation of 2e-3. The cap (``piqp_max_iter``),
# the QPs PIQP solves taking 13–58 iterations: at 200 the N = 200 SQP converged in 29 iterations,
# 17.9–24.6 s, 7 s of it in the 3 QPs at the cap; at 120 in 28, 13.5–15.6 s (N = 40: 32
# iterations, 2.7–2.8 s, against 39 in 3.0–7.2 s); at 80 and 100 one QP more failed and the SQP
# took an elastic step (18.2 s and 14.8 s)
PIQP_ALMOST_SOLVED = "PIQP_ALMOST_SOLVED"
PIQP_SOLVED = ("PIQP_SOLVED", PIQP_ALMOST_SOLVED)

# multipliers beyond which a QP PIQP did not solve is called most likely infeasible in the failure's
# message: PIQP 0.6.4 does not report primal infeasibility on a QP whose rows contradict each other
# (x0 = 2 against 0 ≤ x0 ≤ 1: its multipliers grew to 1e15 over 250 iterations, status
# PIQP_MAX_ITER_REACHED); the core's solved QPs have multipliers up to about 1e6
PIQP_DIVERGED_MULTIPLIER = 1e10


def solve_qp_piqp(problem: QpProblem, settings: QpSettings = QpSettings()) -> QpSolution:
    """Solve with PIQP's sparse interface (a proximal interior-point method: no warm start, nor
    screening of the rows). Raises ``QpFailure`` with PIQP's status (e.g. "PIQP_MAX_ITER_REACHED",
    "PIQP_NUMERICS") unless it is one of ``PIQP_SOLVED`` with a finite x; an infeasible QP
    ends at the iteration cap (``PIQP_DIVERGED_MULTIPLIER``).

    Rows as PIQP takes them: A x = b, and l ≤ C x ≤ u with infinite sides left out by PIQP; the
    duals come back as z = z_u − z_l (> 0 at an upper bound, like ProxQP's). Tolerances: eps_abs
    and eps_rel on the primal and dual residuals, and with ``check_duality_gap`` eps_abs (absolute)
    and ``piqp_gap_rel`` (relative) on the duality gap. At eps_abs alone the gap test is out of
    reach on the biped walk's QPs: with multipliers of 1e4–1e5 the gap is dominated by yᵀ(b − A x),
    and at primal and dual residuals of 4e-12 and 5e-14 it stayed at 7e-9 for 180 iterations
    (N = 40, the 23rd QP of the SQP); with ``piqp_gap_rel`` = 1e-8, 35 of that SQP's 36 QPs
    solve in 17–58 iterations (mean 63 ms per QP against Clarabel's 0.76 s).

    Settings that differ from PIQP's defaults, measured on those 36 QPs: ``piqp_kkt_solver``
    "sparse_multistage", which factorises the knots' block-tridiagonal KKT matrix (with an
    arrow for the rows that couple the ends of the cycle): on the tap dancer at N = 200 its solve
    takes 18–23 ms (set-up 5–11 ms) against 30–34 ms for "sparse_ldlt_cond" and 47–55 ms for
    "sparse_ldlt"; on the biped it is 10× faster than "sparse_ldlt". The preconditioner scales
    the cost as well (``preconditioner_scale_cost``: without it the multistage factorisation broke
    down into NaN on all 36 QPs), and the regularisation is kept ≥ 1e-11 (PIQP's fine-tuning lower
    limit is 1e-13: it went down to 1.6e-12 and broke down into NaN on 12 of the 36). With an
    indefinite H (the SQP's exact Lagrangian Hessian, ``SqpSettings.hessian``) the multistage
    factorisation needs the equality rows' regularisation δ small from the start
    (``piqp_delta_init``): measured on the biped walk at N = 40, a QP whose H has negative
    eigenvalues in its knot blocks broke down into NaN at PIQP's δ₀ = 1e-4 and solved in 20
    iterations (35 ms) at 1e-8, as with "sparse_ldlt" (116 ms). ``update`` with the
    same sparsity pattern across the SQP's iterations is not used: it saved 0–10 % of a QP's
    time (tap dancer N = 200, biped N = 40), within the machine's spread."""
    n_eq, n_in = problem.A.shape[0], problem.C.shape[0]
    solver = piqp.SparseSolver()
    options = solver.settings
    options.verbose = False
    options.kkt_solver = getattr(piqp.KKTSolver, settings.piqp_kkt_solver)
    options.max_iter = min(settings.max_iter, settings.piqp_max_iter)
    options.eps_abs = settings.eps_abs
    options.eps_rel = settings.eps_rel
    options.check_duality_gap = settings.check_duality_gap
    options.eps_duality_gap_abs = settings.eps_abs
    options.eps_duality_gap_rel = settings.piqp_gap_rel
    options.preconditioner_scale_cost = True
    options.reg_lower_limit = options.reg_finetune_lower_limit = 1e-11
    if settings.piqp_delta_init is not None:
        options.delta_init = settings.piqp_delta_init
    solver.setup(sp.triu(sp.csc_matrix(problem.H), format="csc"), np.asarray(problem.g, dtype=float),
                 sp.csc_matrix(problem.A) if n_eq else None, np.asarray(problem.b, dtype=float) if n_eq else None,
                 sp.csc_matrix(problem.C) if n_in else None,
                 np.asarray(problem.l, dtype=float) if n_in else None,
                 np.asarray(problem.u, dtype=float) if n_in else None)
    out = solver.solve()
    res = solver.result
    x = np.array(res.x)
    y = np.array(res.y) if n_eq else np.zeros(0)
    z = np.array(res.z_u) - np.array(res.z_l) if n_in else np.zeros(0)
    status = str(out).split(".")[-1]
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z)))
    primal, dual_res = residuals(problem, x, y, z) if finite else (np.inf, np.inf)
    sol = QpSolution(x=x, y=y, z=z, status=status, iterations=int(res.info.iter),
                     primal_residual=primal, dual_residual=dual_res)
    if out == piqp.PIQP_MAX_ITER_REACHED and finite and max(primal, dual_res) <= settings.piqp_almost_eps:
        status = PIQP_ALMOST_SOLVED
        sol = replace(sol, status=status)
    if status not in PIQP_SOLVED or not finite:
        multipliers = float(max(np.max(np.abs(y), initial=0.0), np.max(np.abs(z), initial=0.0)))
        why = ""
        if not finite:
            why = "; non-finite iterate (the KKT factorisation broke down)"
        elif multipliers > PIQP_DIVERGED_MULTIPLIER:
            why = (f"; multipliers of {multipliers:.1e}: the rows are most likely inconsistent "
                   f"(PIQP 0.6.4 reports a primal-infeasible QP as {status})")
        raise QpFailure(f"QP not solved: PIQP status {status} after {sol.iterations} iterations "
                        f"(primal residual {primal:.3e}, dual residual {dual_res:.3e}){why}", problem, sol,
                        {"qp_status": status, "qp_iterations": sol.iterations,
                         "primal_residual": primal, "dual_residual": dual_res,
                         "max_multiplier": multipliers})
    return sol
