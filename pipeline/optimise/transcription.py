"""One direct transcription of a hybrid periodic motion, for any robot description and contact schedule.

Decision variables, knot by knot (knot k in phase p, mode m = the schedule's mode p):

    q_k (nq) [m, rad], v_k (nv) [m/s, rad/s], a_k (nv) [m/s², rad/s²], u_k (nu) [N·m],
    λ_k (the mode's force variables, [N]), γ_k (one per hold of the mode, not at a phase's first
    knot)

then, per switch s (end of phase s → start of the next), the touchdown impulses Λ_s (one per
hold of the mode after the switch) [N·s]; the base's x travel over the cycle d [m] (the motion is
periodic modulo that translation; d ≥ 0 when the schedule travels forward — for a motion in
place, fixing d = 0 would repeat what the holds already imply for bodies such as the tap dancer,
whose feet are level on one link, and make every QP's equality rows rank-deficient, with
right-hand sides that disagree by round-off: measured, ProxQP then stalls at a primal residual
of 1.5e-9); each phase's duration T_p [s] when ``free_period`` is on.

Constraints (all hard):
- full equations of motion at every knot, base rows included (``pipeline.dynamics.eom``):
  RNEA(q, v, a) + D v − S u − Σ J_fᵀ f(λ) = 0;
- every hold of the mode (``pipeline.contact.mode_terms``) at position level (floor: p = 0; stick:
  p_k = p_{k−1} along the phase; loop: p_a = p_b) and at velocity level (J v = 0), so nothing drifts;
- inside a phase, piecewise-linear accelerations integrate exactly between knots,
  q_k = q_{k−1} + Δt v_{k−1} + Δt² (2 a_{k−1} + a_k)/6 + Σ_h J_h(q_k)ᵀ γ_h,
  v_k = v_{k−1} + Δt (a_{k−1} + a_k)/2,
  where the γ terms are velocity-correction multipliers that keep the position and velocity
  holds consistent with the integration (after Posa, Kuindersma & Tedrake, ICRA 2016); they are
  O(Δt³) and reported. At each phase's first knot the holds are also held at acceleration level
  (J a + J̇ v = 0), which fixes the components of that acceleration the equations of motion
  leave free (without those rows they are free directions of every QP; fixing them instead by
  dropping γ from the first interval made the QPs ill-conditioned: singular values of O(Δt²));
- at each switch: positions continuous (the last switch closes the cycle, base x shifted by d),
  an inelastic impact M(q)(v⁺ − v⁻) = Σ_h J_h(q)ᵀ Λ_h over the holds after it, with J v⁺ = 0
  (the new phase's velocity holds), normal impulses ≥ 0 and in the cone, points that leave the
  floor lifting (ż⁺ ≥ 0);
- inactive contact points above the floor (z ≥ 0); a sliding point sliding its way;
- force limits (normal ≥ f_min, friction cone), |u| ≤ the motors' limits, joint limits.

Cost (dimensionless): (1/K) Σ_k [Σ_j w_j ((q_kj − r_kj)/A_j)² + w_u Σ (u_k/u_max)²
+ w_du Σ ((u_{k+1} − u_k)/u_max)²] over the motion joints j with reference r and amplitude A.

The constraint Jacobians are exact (Pinocchio RNEA derivatives, frame Jacobians and their
derivatives from ``point_kinematics``); their sparsity pattern is built once and each evaluation
fills its values in place (``_Assembler``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from pipeline.contact.grid import PhaseGrid
from pipeline.contact.kinds import Z
from pipeline.contact.mode_terms import ModeTerms
from pipeline.dynamics.eom import mass_times_dq, rnea_batch
from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.robots.multibody import Multibody

INF = np.inf


@dataclass(frozen=True)
class TranscriptionWeights:
    """Cost weights: ``tracking`` (one per motion joint, per squared amplitude), ``effort`` on
    (u/u_max)², ``torque_rate`` on ((u_{k+1} − u_k)/u_max)² inside a phase."""

    tracking: tuple[float, ...]
    effort: float = 0.1
    torque_rate: float = 0.0


@dataclass(frozen=True)
class TranscriptionLimits:
    """f_min [N], floor μ, motor limits (nu,) [N·m], and the free period's bounds as fractions of
    the schedule's phase durations (lower, upper)."""

    min_normal_force_n: float
    friction_mu: float
    torque_limit_nm: np.ndarray
    period_bounds: tuple[float, float] = (0.7, 1.3)


@dataclass(frozen=True)
class HybridProblem:
    """Everything that defines one conversion on the core, before anything is solved.

    Attributes:
        robot: the robot; terms: (P,) the terms of each phase's mode; frame_ids: the points
            the terms index; grid: the knots.
        reference: (K, n_motion) motion-joint reference at the knots [rad or m];
        amplitude: (n_motion,) its half ranges (normalise the tracking terms).
        travel: "none" or "forward" (the schedule's); free_period: phase durations as variables.
        subspace: optional (basis (n_motion, r), mean (n_motion,)) the motion joints must stay in.
    """

    robot: Multibody
    terms: tuple[ModeTerms, ...]
    frame_ids: tuple[int, ...]
    grid: PhaseGrid
    reference: np.ndarray
    amplitude: np.ndarray
    limits: TranscriptionLimits
    weights: TranscriptionWeights
    travel: str = "none"
    free_period: bool = False
    subspace: tuple[np.ndarray, np.ndarray] | None = None


class Layout:
    """Where every variable lives in x (offsets computed once)."""

    def __init__(self, problem: HybridProblem):
        robot, g = problem.robot, problem.grid
        nq, nv, nu = robot.nq, robot.nv, robot.nu
        self.nq, self.nv, self.nu = nq, nv, nu
        self.K, self.P = g.knots, g.phases
        self.is_start = np.zeros(self.K, dtype=bool)
        self.is_start[g.start] = True
        self.has_gamma = ~self.is_start
        off = 0
        self.q, self.v, self.a, self.u, self.lam, self.gam = ([] for _ in range(6))
        for k in range(self.K):
            t = problem.terms[g.phase[k]]
            self.q.append(off)
            self.v.append(off + nq)
            self.a.append(off + nq + nv)
            self.u.append(off + nq + 2 * nv)
            self.lam.append(off + nq + 2 * nv + nu)
            off += nq + 2 * nv + nu + t.n_lambda
            self.gam.append(off if self.has_gamma[k] else -1)
            off += len(t.holds) if self.has_gamma[k] else 0
        self.Lam = []
        for s in range(self.P):
            self.Lam.append(off)
            off += len(problem.terms[(s + 1) % self.P].holds)
        self.d = off    # the base's x travel over the cycle: periodic modulo translation
        off += 1
        self.T = -1
        if problem.free_period:
            self.T = off
            off += self.P
        self.n = off
        for name in ("q", "v", "a", "u", "lam", "gam", "Lam"):
            setattr(self, name, np.array(getattr(self, name), dtype=np.int64))

    def block(self, k: int, what: str, size: int) -> slice:
        start = int(getattr(self, what)[k])
        return slice(start, start + size)


class _Assembler:
    """Collects (rows, cols, values) blocks in a fixed order. ``probe`` passes record the pattern
    and values; ``freeze`` keeps the entries that were non-zero in some probe (the structural
    non-zeros: dense blocks carry many structural zeros, e.g. the base translation columns of
    ∂RNEA/∂q) and builds a fixed 0/1 matrix summing them into CSC data (duplicates add up);
    afterwards each pass only fills values."""

    def __init__(self):
        self.rows: list[np.ndarray] | None = []
        self.cols: list[np.ndarray] | None = []
        self.vals: list[np.ndarray] = []
        self.probes: list[np.ndarray] = []
        self.frozen = False
        self.sum = self.indices = self.indptr = self.keep = None
        self.shape = None

    def add(self, rows, cols, values) -> None:
        values = np.asarray(values, dtype=float)
        if not self.frozen and not self.probes:
            rr, cc = np.meshgrid(np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64),
                                 indexing="ij")
            self.rows.append(rr.reshape(-1))
            self.cols.append(cc.reshape(-1))
        self.vals.append(values.reshape(-1))

    def _take(self) -> np.ndarray:
        vals = np.concatenate(self.vals) if self.vals else np.zeros(0)
        self.vals = []
        return vals

    def probe(self, n_rows: int, n_cols: int) -> None:
        """End of a probe pass (the pattern is taken from the first one)."""
        self.probes.append(self._take())
        self.shape = (n_rows, n_cols)

    def freeze(self) -> None:
        rows = np.concatenate(self.rows) if self.rows else np.zeros(0, dtype=np.int64)
        cols = np.concatenate(self.cols) if self.cols else np.zeros(0, dtype=np.int64)
        self.keep = np.flatnonzero(np.any(np.array(self.probes) != 0.0, axis=0)) if self.probes[0].size \
            else np.zeros(0, dtype=np.int64)
        rows, cols = rows[self.keep], cols[self.keep]
        n_rows, n_cols = self.shape
        key = cols * n_rows + rows
        unique, inverse = np.unique(key, return_inverse=True)
        self.sum = sp.csr_matrix((np.ones(key.shape[0]), (inverse, np.arange(key.shape[0]))),
                                 shape=(unique.shape[0], key.shape[0]))
        self.indices = (unique % n_rows).astype(np.int32)
        self.indptr = np.searchsorted(unique // n_rows, np.arange(n_cols + 1)).astype(np.int32)
        self.rows = self.cols = None
        self.probes = []
        self.frozen = True

    def matrix(self, n_rows: int, n_cols: int) -> sp.csc_matrix:
        vals = self._take()
        if not self.frozen:
            raise RuntimeError("the pattern is not frozen: probe first")
        data = self.sum @ vals[self.keep]
        return sp.csc_matrix((data, self.indices.copy(), self.indptr.copy()), shape=self.shape)


def _hold_rows(kin_p, kin_J, kin_dJ, k: int, h) -> tuple[float, np.ndarray, np.ndarray]:
    """Position, Jacobian row (nv,) and its q-derivative (nv, nv) of hold h at knot k."""
    p = kin_p[k, h.a, h.axis]
    J = kin_J[k, h.a, h.axis]
    dJ = kin_dJ[k, h.a, h.axis]
    if h.b >= 0:
        p = p - kin_p[k, h.b, h.axis]
        J = J - kin_J[k, h.b, h.axis]
        dJ = dJ - kin_dJ[k, h.b, h.axis]
    return p, J, dJ


class HybridConstraints:
    """The nonlinear equalities c(x) and inequalities d(x) of a ``HybridProblem`` with their exact
    Jacobians; one evaluation computes both (kept for the last x)."""

    def __init__(self, problem: HybridProblem, layout: Layout):
        self.problem, self.L = problem, layout
        self.robot = problem.robot
        self.points = PointEvaluator(problem.robot, problem.frame_ids)
        self.data = problem.robot.new_data()
        self.eq = _Assembler()
        self.ineq = _Assembler()
        self._last_x = None
        self._last = None
        self.eq_labels: list[str] = []
        self.ineq_labels: list[str] = []
        self.ineq_lower: list[float] = []
        self.ineq_upper: list[float] = []
        self._labelled = False

    def _dt(self, x: np.ndarray, p: int) -> tuple[float, float]:
        """Interval Δt of phase p [s] and dΔt/dT_p."""
        g = self.problem.grid
        n = float(g.intervals[p])
        if self.L.T >= 0:
            return float(x[self.L.T + p]) / n, 1.0 / n
        return float(g.dt[p]), 0.0

    def evaluate(self, x: np.ndarray):
        if self._last_x is not None and np.array_equal(x, self._last_x):
            return self._last
        out = self._evaluate(np.asarray(x, dtype=float))
        self._last_x, self._last = np.array(x, copy=True), out
        return out

    def _evaluate(self, x: np.ndarray):
        P, L, robot, g = self.problem, self.L, self.robot, self.problem.grid
        nq, nv, nu, K = L.nq, L.nv, L.nu, L.K
        Q = x[L.q[:, None] + np.arange(nq)]
        V = x[L.v[:, None] + np.arange(nv)]
        A = x[L.a[:, None] + np.arange(nv)]
        U = x[L.u[:, None] + np.arange(nu)]
        kin = self.points.evaluate(Q)
        kp, kJ, kdJ = kin.p, kin.J, kin.dJ
        rn = rnea_batch(robot, self.data, Q, V, A)
        D = robot.damping
        c_vals: list[float] = []
        d_vals: list[float] = []
        eq, ineq = self.eq, self.ineq
        label = not self._labelled
        eqr = [0]
        inr = [0]
        I_q = np.eye(nq)

        def eq_row(count: int, name: str | None = None):
            r = np.arange(eqr[0], eqr[0] + count)
            eqr[0] += count
            if label and name is not None:
                self.eq_labels.extend([name] if count == 1 else [f"{name}[{i}]" for i in range(count)])
            return r

        def in_row(name: str, lo: float, hi: float):
            r = np.arange(inr[0], inr[0] + 1)
            inr[0] += 1
            if label:
                self.ineq_labels.append(name)
                self.ineq_lower.append(lo)
                self.ineq_upper.append(hi)
            return r

        cols = lambda start, size: np.arange(start, start + size)  # noqa: E731
        names = robot.joint_names
        for k in range(K):
            p = int(g.phase[k])
            T = P.terms[p]
            lam = x[L.lam[k]:L.lam[k] + T.n_lambda]
            # equations of motion
            r = eq_row(nv)
            if label:
                self.eq_labels.extend(f"eom[k={k},{names[i]}]" for i in range(nv))
            e = rn.tau[k] + D * V[k] - robot.S @ U[k]
            dq = rn.dq[k].copy()
            dlam = np.zeros((nv, T.n_lambda))
            for f in T.forces:
                phi = float(f.coef @ lam)
                Jf = kJ[k, f.point, f.axis]
                e = e - Jf * phi
                dq -= phi * kdJ[k, f.point, f.axis]
                dlam -= np.outer(Jf, f.coef)
            c_vals.append(e)
            eq.add(r, cols(L.q[k], 3 * nv + nu),
                   np.hstack([dq, rn.dv[k] + np.diag(D), rn.M[k], -robot.S]))
            if T.n_lambda:
                eq.add(r, cols(L.lam[k], T.n_lambda), dlam)
            # holds: position, then velocity
            for h in T.holds:
                ph, Jh, _ = _hold_rows(kp, kJ, kdJ, k, h)
                if h.rule == "stick":
                    if L.is_start[k]:
                        continue
                    pp, Jp, _ = _hold_rows(kp, kJ, kdJ, k - 1, h)
                    r = eq_row(1, f"hold[k={k},{h.contact}.{'xyz'[h.axis]},stick]")
                    c_vals.append([ph - pp])
                    eq.add(r, cols(L.q[k], nq), Jh[None])
                    eq.add(r, cols(L.q[k - 1], nq), -Jp[None])
                else:
                    r = eq_row(1, f"hold[k={k},{h.contact}.{'xyz'[h.axis]},{h.rule}]")
                    c_vals.append([ph])
                    eq.add(r, cols(L.q[k], nq), Jh[None])
            for h in T.holds:
                _, Jh, dJh = _hold_rows(kp, kJ, kdJ, k, h)
                r = eq_row(1, f"hold_velocity[k={k},{h.contact}.{'xyz'[h.axis]}]")
                c_vals.append([Jh @ V[k]])
                eq.add(r, cols(L.q[k], nq), (V[k] @ dJh)[None])
                eq.add(r, cols(L.v[k], nv), Jh[None])
            if L.is_start[k] and T.holds:
                acc = {}
                for h in T.holds:
                    for pt in (h.a, h.b):
                        if pt >= 0 and pt not in acc:
                            acc[pt] = self._point_acceleration(Q[k], V[k], A[k], pt)
                for h in T.holds:
                    val, dq_, dv_, da_ = (x_[h.axis] for x_ in acc[h.a])
                    if h.b >= 0:
                        val, dq_, dv_, da_ = (val - acc[h.b][0][h.axis], dq_ - acc[h.b][1][h.axis],
                                              dv_ - acc[h.b][2][h.axis], da_ - acc[h.b][3][h.axis])
                    r = eq_row(1, f"hold_acceleration[k={k},{h.contact}.{'xyz'[h.axis]}]")
                    c_vals.append([val])
                    eq.add(r, cols(L.q[k], 3 * nv), np.concatenate([dq_, dv_, da_])[None])
            # integration from the previous knot
            if not L.is_start[k]:
                dt, ddt = self._dt(x, p)
                # γ is stored scaled by Δt² (the variable is γ/Δt², of the order of the held
                # accelerations' discretisation error): unscaled, it is O(Δt³) and the QPs at
                # N = 200 were ill-conditioned enough that ProxQP did not converge
                gs = dt * dt
                gam = gs * x[L.gam[k]:L.gam[k] + len(T.holds)] if L.has_gamma[k] else np.zeros(len(T.holds))
                rq = Q[k] - Q[k - 1] - dt * V[k - 1] - dt * dt * (2 * A[k - 1] + A[k]) / 6.0
                dqk = I_q.copy()
                Jg = np.zeros((nq, len(T.holds)))
                for i, h in enumerate(T.holds):
                    _, Jh, dJh = _hold_rows(kp, kJ, kdJ, k, h)
                    rq = rq - Jh * gam[i]
                    dqk -= gam[i] * dJh
                    Jg[:, i] = -gs * Jh
                r = eq_row(nq, f"integrate_q[k={k}]")
                c_vals.append(rq)
                eq.add(r, cols(L.q[k - 1], nq + 2 * nv),
                       np.hstack([-I_q, -dt * I_q, -dt * dt / 3.0 * I_q]))
                eq.add(r, cols(L.q[k], nq), dqk)
                eq.add(r, cols(L.a[k], nv), -dt * dt / 6.0 * I_q)
                if len(T.holds) and L.has_gamma[k]:
                    eq.add(r, cols(L.gam[k], len(T.holds)), Jg)
                if L.T >= 0:
                    dgs = 2.0 * dt * ddt   # d(Δt²)/dT_p, through the γ scaling
                    extra = sum((-kJ[k, h.a, h.axis] + (kJ[k, h.b, h.axis] if h.b >= 0 else 0.0))
                                * (gam[i] / gs) * dgs for i, h in enumerate(T.holds)) if L.has_gamma[k] else 0.0
                    eq.add(r, [L.T + p], (-(V[k - 1] + dt * (2 * A[k - 1] + A[k]) / 3.0) * ddt + extra)[:, None])
                rv = V[k] - V[k - 1] - 0.5 * dt * (A[k - 1] + A[k])
                r = eq_row(nv, f"integrate_v[k={k}]")
                c_vals.append(rv)
                eq.add(r, cols(L.v[k - 1], 2 * nv), np.hstack([-I_q, -0.5 * dt * I_q]))
                eq.add(r, cols(L.v[k], 2 * nv), np.hstack([I_q, -0.5 * dt * I_q]))
                if L.T >= 0:
                    eq.add(r, [L.T + p], (-0.5 * (A[k - 1] + A[k]) * ddt)[:, None])
            # impact at the end of the phase
            if k == g.end[p]:
                s, post = p, int(g.start[(p + 1) % L.P])
                Tn = P.terms[(p + 1) % L.P]
                Lam = x[L.Lam[s]:L.Lam[s] + len(Tn.holds)]
                w = V[post] - V[k]
                ri = rn.M[k] @ w
                dqi = mass_times_dq(robot, self.data, Q[k], w)
                JL = np.zeros((nv, len(Tn.holds)))
                for i, h in enumerate(Tn.holds):
                    _, Jh, dJh = _hold_rows(kp, kJ, kdJ, k, h)
                    ri = ri - Jh * Lam[i]
                    dqi -= Lam[i] * dJh
                    JL[:, i] = -Jh
                r = eq_row(nv)
                if label:
                    self.eq_labels.extend(f"impact[switch={s},{names[i]}]" for i in range(nv))
                c_vals.append(ri)
                eq.add(r, cols(L.q[k], nq), dqi)
                eq.add(r, cols(L.v[k], nv), -rn.M[k])
                eq.add(r, cols(L.v[post], nv), rn.M[k])
                if len(Tn.holds):
                    eq.add(r, cols(L.Lam[s], len(Tn.holds)), JL)
                # points that leave the floor lift off
                for c in T.active_points:
                    if c in Tn.active_points:
                        continue
                    Jz, dJz = kJ[post, c, Z], kdJ[post, c, Z]
                    r = in_row(f"lift_off[switch={s},{self._point_name(c)}]", 0.0, INF)
                    d_vals.append([Jz @ V[post]])
                    ineq.add(r, cols(L.q[post], nq), (V[post] @ dJz)[None])
                    ineq.add(r, cols(L.v[post], nv), Jz[None])
            # inactive points stay above the floor
            prev_T = P.terms[(p - 1) % L.P]
            next_T = P.terms[(p + 1) % L.P]
            for c in range(len(P.frame_ids)):
                if c >= len(robot.description.contacts) or c in T.active_points:
                    continue
                if k == g.end[p] and c in next_T.active_points:
                    continue
                if L.is_start[k] and c in prev_T.active_points:
                    continue
                r = in_row(f"clearance[k={k},{self._point_name(c)}]", 0.0, INF)
                d_vals.append([kp[k, c, Z]])
                ineq.add(r, cols(L.q[k], nq), kJ[k, c, Z][None])
            for c, direction, cname in T.slides:
                Jx, dJx = kJ[k, c, 0], kdJ[k, c, 0]
                r = in_row(f"slide_direction[k={k},{cname}]", 0.0, INF)
                d_vals.append([direction * (Jx @ V[k])])
                ineq.add(r, cols(L.q[k], nq), direction * (V[k] @ dJx)[None])
                ineq.add(r, cols(L.v[k], nv), direction * Jx[None])
        c = np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in c_vals])
        d = (np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in d_vals])
             if d_vals else np.zeros(0))
        self._labelled = True
        if not eq.frozen:
            eq.probe(c.shape[0], L.n)
            ineq.probe(d.shape[0], L.n)
            return c, None, d, None
        return c, eq.matrix(c.shape[0], L.n), d, ineq.matrix(d.shape[0], L.n)

    def freeze_pattern(self, x0: np.ndarray, probes: int = 2, seed: int = 0) -> None:
        """Fix the Jacobians' sparsity: the entries non-zero at x0 or at ``probes`` random points
        near it (entries zero at all of them are structural zeros)."""
        rng = np.random.default_rng(seed)
        self._evaluate(x0)
        for _ in range(probes):
            self._evaluate(x0 + rng.normal(scale=0.05, size=x0.shape) * np.maximum(np.abs(x0), 1.0))
        self.eq.freeze()
        self.ineq.freeze()

    def _point_acceleration(self, q, v, a, point: int):
        """Classical world acceleration (3,) of a point [m/s²] and its derivatives (3, nv) in q, v, a
        (Pinocchio's point acceleration derivatives)."""
        model, data = self.robot.model, self.data
        frame = model.frames[self.problem.frame_ids[point]]
        pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
        _, dq, dv, da = pin.getPointClassicAccelerationDerivatives(
            model, data, frame.parentJoint, frame.placement, pin.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacements(model, data)
        value = pin.getFrameClassicalAcceleration(model, data, self.problem.frame_ids[point],
                                                  pin.LOCAL_WORLD_ALIGNED).linear
        return np.array(value), np.array(dq), np.array(dv), np.array(da)

    def _point_name(self, c: int) -> str:
        contacts = self.robot.description.contact_names
        return contacts[c] if c < len(contacts) else f"point{c}"

    def equalities(self, x):
        c, jc, _, _ = self.evaluate(x)
        return c, jc

    def inequalities(self, x):
        _, _, d, jd = self.evaluate(x)
        return d, jd


def build_transcription(problem: HybridProblem, x0: np.ndarray) -> tuple[NonlinearProgram, Layout]:
    """The NLP of ``problem`` (module docstring) started from ``x0`` (Layout order)."""
    L = Layout(problem)
    robot, g = problem.robot, problem.grid
    nq, nv, nu, K = L.nq, L.nv, L.nu, L.K
    if x0.shape != (L.n,):
        raise ValueError(f"initial guess has {x0.shape} entries, the layout {L.n}")
    motion = np.array(robot.motion_index, dtype=np.int64)
    # cost
    h = np.zeros(L.n)
    lin = np.zeros(L.n)
    w = np.asarray(problem.weights.tracking, dtype=float)
    amp = np.maximum(np.asarray(problem.amplitude, dtype=float), 1e-6)
    ulim = np.asarray(problem.limits.torque_limit_nm, dtype=float)
    for k in range(K):
        idx = L.q[k] + motion
        h[idx] += 2.0 * w / amp ** 2 / K
        lin[idx] += -2.0 * w / amp ** 2 / K * problem.reference[k]
        h[L.u[k] + np.arange(nu)] += 2.0 * problem.weights.effort / ulim ** 2 / K
    H = sp.diags(h, format="csc")
    if problem.weights.torque_rate > 0.0:
        rr, rc, rv, row = [], [], [], 0
        for p in range(L.P):
            for k in range(int(g.start[p]), int(g.end[p])):
                for j in range(nu):
                    rr += [row, row]
                    rc += [int(L.u[k + 1]) + j, int(L.u[k]) + j]
                    rv += [1.0 / ulim[j], -1.0 / ulim[j]]
                    row += 1
        Dm = sp.csc_matrix((rv, (rr, rc)), shape=(row, L.n))
        H = (H + (2.0 * problem.weights.torque_rate / K) * (Dm.T @ Dm)).tocsc()

    # linear equalities: continuity (the last switch closes the cycle), gauge, subspace
    er, ec, ev, b, eq_labels = [], [], [], [], []

    def eq(terms, rhs, label):
        row = len(b)
        for col, val in terms:
            er.append(row), ec.append(int(col)), ev.append(val)
        b.append(rhs)
        eq_labels.append(label)

    base_x = robot.base_index[0] if robot.base_index else None
    for s in range(L.P):
        pre, post = int(g.end[s]), int(g.start[(s + 1) % L.P])
        wrap = (s + 1) % L.P == 0
        for i in range(nq):
            terms = [(L.q[post] + i, 1.0), (L.q[pre] + i, -1.0)]
            if wrap and L.d >= 0 and i == base_x:
                terms.append((L.d, -1.0))
            eq(terms, 0.0, f"continuity[switch={s},{robot.joint_names[i]}]")
    if base_x is not None:
        eq([(L.q[0] + base_x, 1.0)], float(x0[L.q[0] + base_x]), "gauge[base x at knot 0]")
    if problem.subspace is not None:
        basis, mean = problem.subspace
        proj = np.eye(motion.shape[0]) - basis @ basis.T
        for k in range(K):
            for i in range(motion.shape[0]):
                if np.allclose(proj[i], 0.0):
                    continue
                eq([(L.q[k] + motion[j], proj[i, j]) for j in range(motion.shape[0]) if proj[i, j] != 0.0],
                   float(proj[i] @ mean), f"subspace[k={k},row={i}]")
    A = sp.csc_matrix((ev, (er, ec)), shape=(len(b), L.n))

    # linear inequalities: forces, impulses, torques, joint limits, phase durations
    ir, ic, iv, lo, up, in_labels = [], [], [], [], [], []

    def ineq(terms, low, high, label):
        row = len(lo)
        for col, val in terms:
            ir.append(row), ic.append(int(col)), iv.append(val)
        lo.append(low), up.append(high), in_labels.append(label)

    limited = [i for i in range(nq) if np.isfinite(robot.lower[i]) or np.isfinite(robot.upper[i])]
    for k in range(K):
        T = problem.terms[g.phase[k]]
        for r in range(T.lambda_rows.shape[0]):
            ineq([(L.lam[k] + j, T.lambda_rows[r, j]) for j in range(T.n_lambda) if T.lambda_rows[r, j]],
                 T.lambda_lo[r], T.lambda_hi[r], f"{T.lambda_row_labels[r]}[k={k}]")
        for j in range(nu):
            ineq([(L.u[k] + j, 1.0)], -ulim[j], ulim[j], f"torque[k={k},{robot.description.motors[j].joint}]")
        for i in limited:
            ineq([(L.q[k] + i, 1.0)], robot.lower[i], robot.upper[i], f"joint_limit[k={k},{robot.joint_names[i]}]")
    for s in range(L.P):
        Tn = problem.terms[(s + 1) % L.P]
        for r in range(Tn.impulse_rows.shape[0]):
            ineq([(L.Lam[s] + j, Tn.impulse_rows[r, j]) for j in range(len(Tn.holds)) if Tn.impulse_rows[r, j]],
                 Tn.impulse_lo[r], Tn.impulse_hi[r], f"{Tn.impulse_row_labels[r]}[switch={s}]")
    if problem.travel == "forward":
        ineq([(L.d, 1.0)], 0.0, INF, "travel_forward")
    if L.T >= 0:
        lo_f, hi_f = problem.limits.period_bounds
        durations = g.dt * g.intervals
        for p in range(L.P):
            ineq([(L.T + p, 1.0)], lo_f * durations[p], hi_f * durations[p], f"phase_duration[phase={p}]")
    C = sp.csc_matrix((iv, (ir, ic)), shape=(len(lo), L.n))

    cons = HybridConstraints(problem, L)
    cons.freeze_pattern(np.asarray(x0, dtype=float))
    c0, _, d0, _ = cons.evaluate(np.asarray(x0, dtype=float))
    scale = np.ones(L.n)
    for k in range(K):
        scale[L.q[k]:L.q[k] + nq] = 0.1
        scale[L.a[k]:L.a[k] + nv] = 10.0
        scale[L.u[k]:L.u[k] + nu] = ulim
        scale[L.lam[k]:L.lam[k] + problem.terms[g.phase[k]].n_lambda] = 10.0
        if L.gam[k] >= 0:
            scale[L.gam[k]:L.gam[k] + len(problem.terms[g.phase[k]].holds)] = 1.0
    scale[L.d] = 0.1
    if L.T >= 0:
        scale[L.T:L.T + L.P] = 0.1
    nlp = NonlinearProgram(
        x0=np.asarray(x0, dtype=float), H=H, g=lin, A=A, b=np.array(b), eq_labels=tuple(eq_labels),
        C=C, l=np.array(lo), u=np.array(up), ineq_labels=tuple(in_labels),
        constraints=cons.equalities, nl_labels=tuple(cons.eq_labels), variable_scale=scale,
        inequalities=cons.inequalities if d0.shape[0] else None,
        d_lower=np.array(cons.ineq_lower), d_upper=np.array(cons.ineq_upper),
        nl_ineq_labels=tuple(cons.ineq_labels))
    assert len(cons.eq_labels) == c0.shape[0], (len(cons.eq_labels), c0.shape)
    return nlp, L
