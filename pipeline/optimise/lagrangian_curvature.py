"""The curvature of the contact rows, Σ μ_i ∇²c_i + Σ ν_j ∇²d_j, knot block by knot block.

With the cost's Hessian alone the SQP's QP misses the constraints' curvature and the SQP
converges linearly: on the biped walk at N = 200 the step shrinks by 0.67 per iteration. The
curvature that matters there is that of the contact rows: the holds of the contact points, the
touchdown impacts (multipliers of about 6.5e3, against 3e-3 on the equations of motion) and the
nonlinear inequalities on the contact points (clearance, lift-off, slide direction: multipliers
of about 3, but without their curvature the SQP does not converge faster: measured on the biped
walk at N = 12 from a point at violation 1e-6, the full finite-difference Hessian of every
equality row took 12 iterations and did not converge, with the inequalities' added 4). This
module computes it for ``SqpSettings.hessian`` "lagrangian" and "projected":

    H_QP = H_cost + Σ_{contact rows i} μ_i ∇²c_i(x) + Σ_{contact inequalities j} ν_j ∇²d_j(x)

with μ, ν the previous QP's multipliers (the QP's Lagrangian is f + μᵀ c + νᵀ d: its
stationarity row is H Δ + ∇f + Jcᵀ μ + Jdᵀ ν = 0, ``pipeline.optimise.qp.residuals``; ν > 0 at
an upper bound, < 0 at a lower one). "lagrangian" passes that matrix as it is (indefinite in its
blocks: eigenvalues down to −2.5e5 at N = 40); "projected" projects each block onto the PSD cone.

Rows and their second derivatives (world axis r of point a, minus point b's for a loop;
J = ∂p/∂q (nv) the point's Jacobian row, dJ[i, j] = ∂J_i/∂q_j = ∂²p/∂q_i∂q_j from
``point_kinematics``, exact):

- position holds p(q_k) = 0 (floor, loop) or p(q_k) − p(q_{k−1}) = 0 (stick), and the clearance
  rows p_z(q_k) ≥ 0 of the inactive points: ∂²/∂q² = dJ at each knot (the stick row's two knots
  separately, with opposite signs);
- velocity holds J(q_k) v_k = 0, and the lift-off (J_z v⁺ ≥ 0) and slide-direction (d J_x v ≥ 0)
  rows: ∂²/∂v∂q = dJ, and ∂²/∂q² = Σ_i v_i ∂dJ[i]/∂q;
- acceleration holds at a phase's first knot (the point's classical acceleration,
  ``point_kinematics.point_acceleration``) in (q, v, a);
- touchdown impacts M(q_k)(v⁺ − v⁻) − Σ_h J_h(q_k)ᵀ Λ_h = 0 (nv rows, v⁻ = v_k, v⁺ the next phase's
  first knot's velocity): with μ (nv) their multipliers, ∂²(μᵀ c)/∂w∂q = ∂(M μ)/∂q
  (``eom.mass_times_dq``, exact) for w = v⁺ − v⁻, ∂²/∂Λ_h∂q = −μᵀ dJ_h, and
  ∂²/∂q² = ∂²(μᵀ M w)/∂q² − Σ_h Λ_h Σ_i μ_i ∂dJ_h[i]/∂q.

Not included: the equations of motion, the integration rows (their multipliers are small) and
the centre-of-mass margin rows (``HybridProblem.com_between``).

The third-derivative terms (∂dJ/∂q, ∂²(μᵀ M w)/∂q²) and the acceleration holds' Hessian are
central differences (step ``FD_STEP`` [rad or m]) of those exact first derivatives. Every such row
depends on one knot's q only, so the differences perturb coordinate j of every knot at once:
2 nq evaluations of the points' Jacobian derivatives at the knots that need them, 2 nq of
∂(M w)/∂q per touchdown, 2 (nq + nv) of the point accelerations per phase start and held point;
no evaluation of the other rows. Measured on the biped walk: the curvature matches central
differences of the transcription's own Jacobians to 7e-10 relative (N = 12); it takes 0.26 s
at N = 200 (19 point evaluations of 205 knots; a QP takes 0.45 s).

Blocks. The curvature's non-zeros fall into disjoint blocks of variables: one per knot (q_k, v_k,
and a_k at a phase's first knot), the two knots of a touchdown and its impulses Λ merged into one
(N = 12: 13 blocks of 18–49 variables; N = 200: 201). The cost's Hessian is diagonal on those
variables and does not couple them to any other (tracking on q, the acceleration weight on a; the
torque-rate term couples torques only), so for "projected" each block of H_cost + curvature is
replaced by its projection onto the PSD cone, eigenvalues below ``floor`` raised to it (acados'
PROJECT regularisation); the QP Hessian is then PSD and its non-zeros stay inside the knot
blocks and the touchdown pairs. Should the cost couple a block's variables to others, the
curvature alone is projected (floor 0) and added. Measured, that projection loses what the
curvature was for: the blocks' negative curvature is made positive by the rows that tie the
knots together (integration), which a block does not see, and clipping it adds curvature of the
size of the removed one. On the biped walk the SQP became slower than with the cost's Hessian
(N = 40: not converged after 60 iterations, violation 1.6e-5, against 32 iterations; near the
solution at N = 12: local rate 0.58 against the cost's 0.55 and the exact Hessian's quadratic
rate), so the SQP's "lagrangian" uses the exact matrix (``pipeline.optimise.sqp``).
Units: H_QP in cost units per product of the variables' units (dimensionless cost).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from pipeline.dynamics.eom import mass_times_dq
from pipeline.dynamics.point_kinematics import PointEvaluator, point_acceleration

# central-difference step on the exact first derivatives [rad or m; m/s, rad/s; m/s², rad/s²]
FD_STEP = 1e-5


def _sym(m: np.ndarray) -> np.ndarray:
    return 0.5 * (m + np.swapaxes(m, -1, -2))


class HoldImpactCurvature:
    """Σ μ_i ∇²c_i over the hold and impact rows of a ``HybridConstraints`` (module docstring).

    ``rows``: the indices of those rows in c (the nonlinear equalities); ``curvature(x, mu)`` the
    (n, n) sparse sum for μ over all of c (other rows' entries ignored); ``qp_hessian(x, mu,
    floor)`` H_cost + that sum, projected block by block."""

    def __init__(self, constraints, H_cost: sp.spmatrix):
        self.c = constraints
        P, L = constraints.problem, constraints.L
        self.problem, self.L, self.robot = P, L, constraints.robot
        self.data = self.robot.new_data()
        # a stick row p(q_k) − p(q_{k−1}) is separable: one contribution per knot, so that the
        # blocks stay one knot wide
        self.families = []
        for family in constraints.curvature_rows:
            self.families.append(family)
            if family[0] == "position" and family[1].rule == "stick":
                self.families.append(("position_previous",) + tuple(family[1:]))
        rows = lambda ineq: np.unique(np.concatenate(  # noqa: E731
            [f[3] for f in self.families if f[4] == ineq] + [np.zeros(0, dtype=np.int64)])).astype(np.int64)
        self.rows, self.inequality_rows = rows(False), rows(True)
        # the points (and knots) whose Jacobian derivatives are differenced
        points = sorted({p for fam, h, *_ in self.families if fam != "impact" for p in (h.a, h.b) if p >= 0}
                        | {p for fam, s, *_ in self.families if fam == "impact"
                           for h in P.terms[(s + 1) % L.P].holds for p in (h.a, h.b) if p >= 0})
        self.point_slot = {p: i for i, p in enumerate(points)}
        self.points = PointEvaluator(self.robot, tuple(P.frame_ids[p] for p in points)) if points else None
        fd_knots = sorted({int(k) for fam, _, knots, *_ in self.families if fam == "velocity" for k in knots}
                          | {int(knots[0]) for fam, _, knots, *_ in self.families if fam == "impact"})
        self.fd_knots = np.array(fd_knots, dtype=np.int64)
        self.fd_slot = np.full(L.K, -1, dtype=np.int64)
        self.fd_slot[self.fd_knots] = np.arange(self.fd_knots.size)
        # the variable blocks: connected components of the contributions' index sets
        n = L.n
        sets = [self._indices(f) for f in self.families]
        rr = np.concatenate([np.repeat(s[:, :1], s.shape[1], axis=1).reshape(-1) for s in sets]) if sets else []
        cc = np.concatenate([s.reshape(-1) for s in sets]) if sets else []
        graph = sp.csr_matrix((np.ones(len(rr)), (rr, cc)), shape=(n, n))
        touched = np.zeros(n, dtype=bool)
        touched[np.asarray(cc, dtype=np.int64)] = True
        _, label = connected_components(graph, directed=False)
        comps: dict[int, list[int]] = {}
        for i in np.flatnonzero(touched):
            comps.setdefault(int(label[i]), []).append(int(i))
        blocks = sorted((np.array(v, dtype=np.int64) for v in comps.values()), key=len)
        self.blocks = blocks
        # flat storage of every block's dense entries, blocks of one size contiguous
        self.offset = np.cumsum([0] + [b.size ** 2 for b in blocks])
        self.where_block = np.full(n, -1, dtype=np.int64)
        self.where_local = np.full(n, -1, dtype=np.int64)
        for i, b in enumerate(blocks):
            self.where_block[b] = i
            self.where_local[b] = np.arange(b.size)
        self.flat_rows = np.concatenate([np.repeat(b, b.size) for b in blocks]) if blocks else np.zeros(0, np.int64)
        self.flat_cols = np.concatenate([np.tile(b, b.size) for b in blocks]) if blocks else np.zeros(0, np.int64)
        H = sp.csr_matrix(H_cost)
        inside = np.asarray(H[self.flat_rows, self.flat_cols]).reshape(-1) if blocks else np.zeros(0)
        coo = H.tocoo()
        in_block = (self.where_block[coo.row] >= 0) | (self.where_block[coo.col] >= 0)
        same = in_block & (self.where_block[coo.row] == self.where_block[coo.col])
        # the cost couples a block to a variable outside it: project the curvature alone
        self.separable = not np.any(in_block & ~same & (coo.data != 0.0))
        if self.separable:
            keep = ~same
            self.H_rest = sp.csc_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=H.shape)
            self.H_inside = inside
        else:
            self.H_rest = sp.csc_matrix(H)
            self.H_inside = np.zeros_like(inside)
        self.sizes = np.array([b.size for b in blocks], dtype=np.int64)

    # -- structure ---------------------------------------------------------------------------
    def _indices(self, family) -> np.ndarray:
        """(m, s) variable indices of each of a family's m contributions."""
        fam, what, knots = family[:3]
        L, nq, nv = self.L, self.L.nq, self.L.nv
        if fam == "position":
            return L.q[knots][:, None] + np.arange(nq)
        if fam == "position_previous":   # a stick row's earlier knot: its own contribution
            return L.q[knots - 1][:, None] + np.arange(nq)
        if fam == "velocity":
            return np.concatenate([L.q[knots][:, None] + np.arange(nq), L.v[knots][:, None] + np.arange(nv)], axis=1)
        if fam == "acceleration":
            return L.q[knots][:, None] + np.arange(nq + 2 * nv)
        k, post = int(knots[0]), int(knots[1])
        nh = len(self.problem.terms[(what + 1) % L.P].holds)
        return np.concatenate([L.q[k] + np.arange(nq + nv), L.v[post] + np.arange(nv),
                               L.Lam[what] + np.arange(nh)])[None, :]

    # -- the curvature -----------------------------------------------------------------------
    def _point_derivatives(self, Q: np.ndarray):
        """dJ (K, F', 3, nv, nv) at every knot, and its q-derivative T (K_fd, F', 3, nv, nv, nq)
        at the differenced knots (central differences, all knots perturbed at once)."""
        dJ = self.points.evaluate(Q).dJ
        Qf = Q[self.fd_knots]
        nq = Q.shape[1]
        T = np.empty((Qf.shape[0],) + dJ.shape[1:] + (nq,))
        for j in range(nq):
            Qp, Qm = Qf.copy(), Qf.copy()
            Qp[:, j] += FD_STEP
            Qm[:, j] -= FD_STEP
            T[..., j] = (self.points.evaluate(Qp).dJ - self.points.evaluate(Qm).dJ) / (2.0 * FD_STEP)
        return dJ, T

    def _hold_array(self, arr: np.ndarray, h) -> np.ndarray:
        """A point array's (axis 1 = point slot, axis 2 = world axis) entries of hold h: a − b."""
        out = arr[:, self.point_slot[h.a], h.axis]
        if h.b >= 0:
            out = out - arr[:, self.point_slot[h.b], h.axis]
        return out

    def _contributions(self, x: np.ndarray, mu: np.ndarray, nu: np.ndarray):
        """Per family: (indices (m, s), values (m, s, s)) of μ-weighted second derivatives."""
        L = self.L
        nq, nv = L.nq, L.nv
        Q = x[L.q[:, None] + np.arange(nq)]
        V = x[L.v[:, None] + np.arange(nv)]
        A = x[L.a[:, None] + np.arange(nv)]
        dJ, T = self._point_derivatives(Q) if self.points is not None else (None, None)
        out = []
        for family in self.families:
            fam, what, knots, rows, inequality, sign = family
            idx = self._indices(family)
            w = sign * (nu if inequality else mu)[rows]
            if fam == "position":
                vals = _sym(self._hold_array(dJ, what)[knots]) * w[:, None, None]
            elif fam == "position_previous":
                vals = -_sym(self._hold_array(dJ, what)[knots - 1]) * w[:, None, None]
            elif fam == "velocity":
                Th = self._hold_array(T, what)[self.fd_slot[knots]]          # (m, nv, nv, nq)
                Hqq = np.einsum("ki,kijl->kjl", V[knots], Th)
                Hvq = self._hold_array(dJ, what)[knots]                        # [i (v), j (q)]
                vals = np.zeros((knots.size, nq + nv, nq + nv))
                vals[:, :nq, :nq] = _sym(Hqq)
                vals[:, nq:, :nq] = Hvq
                vals[:, :nq, nq:] = np.swapaxes(Hvq, 1, 2)
                vals *= w[:, None, None]
            elif fam == "acceleration":
                vals = w[:, None, None] * self._acceleration_hessian(what, Q[knots[0]], V[knots[0]],
                                                                     A[knots[0]])[None]
            else:
                vals = self._impact_hessian(what, int(knots[0]), int(knots[1]), x, Q, V, w, dJ, T)[None]
            out.append((idx, vals))
        return out

    def _acceleration_hessian(self, h, q, v, a) -> np.ndarray:
        """(3nv, 3nv) Hessian in (q, v, a) of hold h's acceleration row (central differences of
        the exact first derivatives in q and v; the row is linear in a)."""
        nv = self.L.nv
        frame = lambda p: self.problem.frame_ids[p]  # noqa: E731

        def grad(q_, v_):
            g = np.concatenate(point_acceleration(self.robot, self.data, frame(h.a), q_, v_, a)[1:], axis=1)[h.axis]
            if h.b >= 0:
                g = g - np.concatenate(point_acceleration(self.robot, self.data, frame(h.b), q_, v_, a)[1:],
                                       axis=1)[h.axis]
            return g

        G = np.zeros((3 * nv, 3 * nv))
        for j in range(2 * nv):
            dz = np.zeros(2 * nv)
            dz[j] = FD_STEP
            G[:, j] = (grad(q + dz[:nv], v + dz[nv:]) - grad(q - dz[:nv], v - dz[nv:])) / (2.0 * FD_STEP)
        G[:2 * nv, 2 * nv:] = G[2 * nv:, :2 * nv].T
        return _sym(G)

    def _impact_hessian(self, s, k, post, x, Q, V, mu, dJ, T) -> np.ndarray:
        """Hessian of μᵀ(impact rows) in (q_k, v_k, v_post, Λ_s)."""
        L, robot = self.L, self.robot
        nq, nv = L.nq, L.nv
        holds = self.problem.terms[(s + 1) % L.P].holds
        nh = len(holds)
        Lam = x[L.Lam[s]:L.Lam[s] + nh]
        q, wv = Q[k], V[post] - V[k]
        Hqq = np.zeros((nq, nq))
        for j in range(nq):
            dq = np.zeros(nq)
            dq[j] = FD_STEP
            Hqq[:, j] = (mass_times_dq(robot, self.data, q + dq, wv).T @ mu
                         - mass_times_dq(robot, self.data, q - dq, wv).T @ mu) / (2.0 * FD_STEP)
        slot = self.fd_slot[k]
        Hwq = mass_times_dq(robot, self.data, q, mu)                          # [i (w), j (q)]
        HLq = np.zeros((nh, nq))
        for i, h in enumerate(holds):
            Th = self._hold_array(T[slot:slot + 1], h)[0]                      # (nv, nv, nq)
            Hqq -= Lam[i] * np.einsum("i,ijl->jl", mu, Th)
            HLq[i] = -mu @ self._hold_array(dJ[k:k + 1], h)[0]
        size = nq + 2 * nv + nh
        H = np.zeros((size, size))
        H[:nq, :nq] = _sym(Hqq)
        H[nq:nq + nv, :nq] = -Hwq
        H[nq + nv:nq + 2 * nv, :nq] = Hwq
        H[nq + 2 * nv:, :nq] = HLq
        H[:nq, nq:] = H[nq:, :nq].T
        return H

    def _flat(self, x: np.ndarray, mu: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Every block's dense curvature entries, flat (``offset``)."""
        flat = np.zeros(int(self.offset[-1]))
        x, mu, nu = (np.asarray(a, dtype=float) for a in (x, mu, nu))
        for idx, vals in self._contributions(x, mu, nu):
            b = self.where_block[idx[:, 0]]
            loc = self.where_local[idx]
            s = self.sizes[b]
            pos = (self.offset[b][:, None, None] + loc[:, :, None] * s[:, None, None] + loc[:, None, :])
            np.add.at(flat, pos.reshape(-1), vals.reshape(-1))
        return flat

    def curvature(self, x: np.ndarray, mu: np.ndarray, nu: np.ndarray) -> sp.csc_matrix:
        """Σ μ_i ∇²c_i(x) + Σ ν_j ∇²d_j(x) over the hold, impact, clearance, lift-off and slide
        rows, (n, n) sparse symmetric; ``mu`` (n_c,) over all nonlinear equalities, ``nu`` (n_d,)
        over all nonlinear inequalities."""
        return sp.csc_matrix((self._flat(x, mu, nu), (self.flat_rows, self.flat_cols)), shape=(self.L.n, self.L.n))

    def qp_hessian(self, x: np.ndarray, mu: np.ndarray, nu: np.ndarray, floor: float | None) -> sp.csc_matrix:
        """H_cost + curvature with every block projected onto {B ⪰ floor I} (module docstring;
        without a separable cost: H_cost + the curvature's projection onto {B ⪰ 0}); with
        ``floor`` None, H_cost + curvature as it is (indefinite in general)."""
        flat = self._flat(x, mu, nu) + self.H_inside
        n = self.L.n
        if floor is None:
            return (self.H_rest + sp.csc_matrix((flat, (self.flat_rows, self.flat_cols)), shape=(n, n))).tocsc()
        out = np.empty_like(flat)
        floor_now = floor if self.separable else 0.0
        for size in np.unique(self.sizes):
            which = np.flatnonzero(self.sizes == size)
            lo, hi = self.offset[which[0]], self.offset[which[-1] + 1]
            B = _sym(flat[lo:hi].reshape(-1, size, size))
            lam, vec = np.linalg.eigh(B)
            out[lo:hi] = np.einsum("bij,bj,bkj->bik", vec, np.maximum(lam, floor_now), vec).reshape(-1)
        return (self.H_rest + sp.csc_matrix((out, (self.flat_rows, self.flat_cols)), shape=(n, n))).tocsc()


def block_min_eigenvalues(H: sp.spmatrix, blocks: list[np.ndarray]) -> np.ndarray:
    """The smallest eigenvalue of each diagonal block H[b, b] (for tests and reports)."""
    H = sp.csr_matrix(H)
    return np.array([float(np.linalg.eigvalsh(H[b][:, b].toarray()).min()) for b in blocks])
