"""One direct transcription of a hybrid periodic motion, for any robot description and contact schedule.

Decision variables, knot by knot (knot k in phase p, mode m = the schedule's mode p):

    q_k (nq) [m, rad], v_k (nv) [m/s, rad/s], a_k (nv) [m/s², rad/s²], u_k (nu) [N·m],
    λ_k (the mode's force variables, [N]), γ_k (one per hold of the mode, not at a phase's first
    knot)

then, per switch s (end of phase s → start of the next), the touchdown impulses Λ_s (one per
hold of the mode after the switch) [N·s]; the base's x travel over the cycle d [m] (the motion is
periodic modulo that translation; d ≥ 0 when the schedule travels forward, d ≤ 0 when it travels
backward (the moonwalk) — for a motion in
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
- at each switch: positions continuous (the last switch closes the cycle: q(T) = q(0) + d e_x,
  the cycle ends d further along world x); at a touchdown (the mode after it holds something the
  mode before did not) an inelastic impact M(q)(v⁺ − v⁻) = Σ_h J_h(q)ᵀ Λ_h over the holds after
  it, with J v⁺ = 0 (the new phase's velocity holds), normal impulses ≥ 0 and in the cone, points
  that leave the floor lifting (ż⁺ ≥ 0); at a lift-off (a switch that only releases holds) no
  impact: v⁺ = v⁻ and Λ = 0;
- a hold the previous mode also had (a foot that stays down across a switch, a closed loop) is
  not repeated at the phase's first knot at position level, nor at velocity level after a
  lift-off: continuity implies it there, and the repeated rows made every QP's equality rows
  rank-deficient with right-hand sides that disagree off the solution (measured on the biped
  walk at N = 12: the first QP's linearised rows inconsistent by 9.8e-4 in ℓ1, HiGHS; after the
  change consistent);
- inactive contact points above the floor (z ≥ 0); a sliding point sliding its way;
- optionally the centre of mass's x between two contact points by a margin (against tipping);
- force limits (normal ≥ f_min, friction cone), |u| ≤ the motors' limits, joint limits;
- optionally (``unload_at_lift_off``) at every lift-off switch s, each contact point the switch
  releases (active in the mode before it, not in the mode after) carries no normal force at the
  last knot of the phase before it: one linear row ``unload[switch=s,<contact>]`` on that knot's
  normal-force variable, λ_n = 0 [N]. Only that point's normal-force lower bound at only that
  knot is relaxed from f_min to 0 (the bound would contradict the row); its friction cone there
  then holds its tangential force at 0 too. The row is the knot's only linear equality on λ (the
  others on it are the equations of motion), and a point is released once per switch, so no
  equality row repeats. Without the option a lift-off may release a point under load (the biped
  walk's left toe at 10.8 N), where the hybrid closed loop (``pipeline.sim.core_hybrid``) lets a
  point go only when its normal force reaches 0 N;
- optionally (``continuous_torque_at_lift_off``) at every lift-off switch the motor torques are
  the same at the knots either side of it, u⁺ = u⁻ (nu linear rows
  ``torque_continuity[switch=s,<motor>]``): a lift-off keeps q and v, so a state feedback gives
  one torque there, and a motion whose torques jump at it cannot be its attractor (measured on the
  biped walk with ``unload_at_lift_off``: a 1.62 N·m jump at the right hip). u at those two knots
  appears otherwise only in their equations of motion and the torque bounds, so the rows repeat
  nothing.

Cost (dimensionless): (1/K) Σ_k [Σ_j w_j ((q_kj − r_kj)/A_j)² + w_u Σ (u_k/u_max)²
+ w_du Σ ((u_{k+1} − u_k)/u_max)² + w_a Σ (a_k/A_REF)²] over the motion joints j with reference r
and amplitude A.

The constraint Jacobians are exact (Pinocchio RNEA derivatives, frame Jacobians and their
derivatives from ``point_kinematics``); their sparsity pattern is built once and each evaluation
fills its values in place (``_Assembler``), every row family evaluated for a whole phase at once
(no per-knot Python objects: 4 ms for the tap dancer at N = 200, of which Pinocchio 3 ms).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from pipeline.contact.grid import PhaseGrid
from pipeline.contact.kinds import Z
from pipeline.contact.mode_terms import Hold, ModeTerms
from pipeline.dynamics.eom import mass_times_dq, rnea_batch
from pipeline.dynamics.point_kinematics import PointEvaluator, point_acceleration
from pipeline.optimise.lagrangian_curvature import HoldImpactCurvature
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.robots.multibody import Multibody

INF = np.inf
# the acceleration's reference magnitude [m/s², rad/s²] (its cost weight's unit, its step scale)
A_REF = 10.0


@dataclass(frozen=True)
class TranscriptionWeights:
    """Cost weights: ``tracking`` (one per motion joint, per squared amplitude), ``effort`` on
    (u/u_max)², ``torque_rate`` on ((u_{k+1} − u_k)/u_max)² inside a phase, ``acceleration`` on
    (a/A_REF)² over every coordinate (A_REF = 10 m/s², rad/s²)."""

    tracking: tuple[float, ...]
    effort: float = 0.1
    torque_rate: float = 0.0
    acceleration: float = 0.0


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
        travel: "none", "forward" or "backward" (the schedule's); free_period: phase durations as
            variables.
        subspace: optional (basis (n_motion, r), mean (n_motion,)) the motion joints must stay in.
        com_between: optional (low, high) contact points whose world x bound the centre of
            mass's x, each by ``com_margin_m`` [m] (a margin against tipping over a foot).
        unload_at_lift_off: at every lift-off switch, the normal force [N] of each point it
            releases is 0 at the last knot of the phase before it (that knot's f_min bound of
            that point relaxed to 0; module docstring).
        continuous_torque_at_lift_off: at every lift-off switch, the same motor torques [N·m] at
            the knots either side of it (module docstring).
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
    com_between: tuple[int, int] | None = None
    com_margin_m: float = 0.0
    unload_at_lift_off: bool = False
    continuous_torque_at_lift_off: bool = False


def _hold_keys(terms: ModeTerms) -> set[tuple[int, int, int, str]]:
    """What a mode holds: (point a, point b, axis, rule) of each of its holds."""
    return {(h.a, h.b, h.axis, h.rule) for h in terms.holds}


def released_points(before: ModeTerms, after: ModeTerms) -> tuple[int, ...]:
    """The contact points a switch from mode ``before`` to mode ``after`` releases: active
    before, not after."""
    return tuple(c for c in before.active_points if c not in after.active_points)


def normal_force_row(terms: ModeTerms, contact: str) -> int:
    """The row of ``terms.lambda_rows`` that is ``contact``'s normal force [N] (the row its
    f_min bound applies to)."""
    return terms.lambda_row_labels.index(f"{contact}.normal_force")


def unload_rows(problem: HybridProblem, layout: Layout) -> list[tuple[int, int, int, str]]:
    """(switch, knot, row of ``lambda_rows``, contact) of each normal force that
    ``unload_at_lift_off`` holds at 0: every point a lift-off releases, at the last knot of the
    phase before it. Empty when the option is off."""
    if not problem.unload_at_lift_off:
        return []
    g, names = problem.grid, problem.robot.description.contact_names
    out = []
    for s in range(layout.P):
        if layout.touchdown[s]:
            continue
        before, after = problem.terms[s], problem.terms[(s + 1) % layout.P]
        for c in released_points(before, after):
            out.append((s, int(g.end[s]), normal_force_row(before, names[c]), names[c]))
    return out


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
        # a switch is a touchdown when the mode after it holds something the mode before did not;
        # any other switch only releases holds (a lift-off): no impact, the velocity carries on
        self.touchdown = np.array([bool(_hold_keys(problem.terms[(s + 1) % self.P])
                                        - _hold_keys(problem.terms[s])) for s in range(self.P)])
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
        """A batch of n dense blocks: rows (n, r), cols (n, c), values (n, r, c)."""
        values = np.asarray(values, dtype=float)
        if not self.frozen and not self.probes:
            rr = np.asarray(rows, dtype=np.int64)[:, :, None]
            cc = np.asarray(cols, dtype=np.int64)[:, None, :]
            self.rows.append(np.broadcast_to(rr, values.shape).reshape(-1))
            self.cols.append(np.broadcast_to(cc, values.shape).reshape(-1))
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


class _Rows:
    """Row counters of the equalities and inequalities during one evaluation, and (on the first)
    their labels and bounds. ``eq(n, r, name)`` gives (n, r) row indices; ``name(i, j)`` labels row
    j of block i."""

    def __init__(self, owner: "HybridConstraints", label: bool):
        self.owner, self.label = owner, label
        self.n_eq = self.n_in = 0
        self.c: list[np.ndarray] = []
        self.d: list[np.ndarray] = []

    def eq(self, n: int, r: int, name) -> np.ndarray:
        out = self.n_eq + np.arange(n * r).reshape(n, r)
        self.n_eq += n * r
        if self.label:
            self.owner.eq_labels.extend(name(i, j) for i in range(n) for j in range(r))
        return out

    def record(self, family: str, what, knots: np.ndarray, r: np.ndarray, inequality: bool = False,
               sign: float = 1.0) -> None:
        """On the labelling pass, note rows ``r`` (of c, or of d when ``inequality``) of a hold or
        impact family for ``pipeline.optimise.lagrangian_curvature``: (family, the hold or the
        switch, knots, rows, inequality, sign of the row against the family's form)."""
        if self.label:
            self.owner.curvature_rows.append((family, what, np.array(knots), np.array(r).reshape(-1),
                                              inequality, sign))

    def ineq(self, n: int, name: str | None, lo: float, hi: float, names=None) -> np.ndarray:
        out = self.n_in + np.arange(n).reshape(n, 1)
        self.n_in += n
        if self.label:
            self.owner.ineq_labels.extend([name] * n if names is None else [names(i) for i in range(n)])
            self.owner.ineq_lower.extend([lo] * n)
            self.owner.ineq_upper.extend([hi] * n)
        return out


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
        # the hold and impact rows (``_Rows.record``), for the Lagrangian curvature
        self.curvature_rows: list[tuple] = []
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
        """c, Jc, d, Jd at x. Batched: one Pinocchio pass per knot (kinematics, RNEA
        derivatives), then every row family is evaluated for all knots of a phase at once."""
        P, L, robot, g = self.problem, self.L, self.robot, self.problem.grid
        nq, nv, nu = L.nq, L.nv, L.nu
        Q = x[L.q[:, None] + np.arange(nq)]
        V = x[L.v[:, None] + np.arange(nv)]
        A = x[L.a[:, None] + np.arange(nv)]
        U = x[L.u[:, None] + np.arange(nu)]
        kin = self.points.evaluate(Q)
        kp, kJ, kdJ = kin.p, kin.J, kin.dJ
        rn = rnea_batch(robot, self.data, Q, V, A)
        D = robot.damping
        rows = _Rows(self, not self._labelled)
        eq, ineq = self.eq, self.ineq
        I_q = np.eye(nq)
        span = lambda starts, size: np.asarray(starts)[:, None] + np.arange(size)  # noqa: E731
        names = robot.joint_names
        holds_cache: dict = {}

        def hold(h):
            key = (h.a, h.b, h.axis)
            if key not in holds_cache:
                p_, J_, dJ_ = kp[:, h.a, h.axis], kJ[:, h.a, h.axis], kdJ[:, h.a, h.axis]
                if h.b >= 0:
                    p_, J_, dJ_ = (p_ - kp[:, h.b, h.axis], J_ - kJ[:, h.b, h.axis],
                                   dJ_ - kdJ[:, h.b, h.axis])
                holds_cache[key] = (p_, J_, dJ_)
            return holds_cache[key]

        for p in range(L.P):
            T = P.terms[p]
            ks = np.arange(int(g.start[p]), int(g.end[p]) + 1)
            n = ks.shape[0]
            nl, nh = T.n_lambda, len(T.holds)
            lam = x[span(L.lam[ks], nl)] if nl else np.zeros((n, 0))
            # equations of motion
            e = rn.tau[ks] + D * V[ks] - U[ks] @ robot.S.T
            dq = rn.dq[ks].copy()
            dlam = np.zeros((n, nv, nl))
            for f in T.forces:
                phi = lam @ f.coef
                Jf = kJ[ks, f.point, f.axis]
                e -= Jf * phi[:, None]
                dq -= phi[:, None, None] * kdJ[ks, f.point, f.axis]
                dlam -= Jf[:, :, None] * f.coef[None, None, :]
            r = rows.eq(n, nv, lambda i, j: f"eom[k={ks[i]},{names[j]}]")
            rows.c.append(e)
            block = np.concatenate([dq, rn.dv[ks] + np.diag(D), rn.M[ks],
                                    np.broadcast_to(-robot.S, (n, nv, nu))], axis=2)
            eq.add(r, span(L.q[ks], 3 * nv + nu), block)
            if nl:
                eq.add(r, span(L.lam[ks], nl), dlam)
            # holds at position level (stick: p_k = p_{k−1} from the second knot on)
            previous = _hold_keys(P.terms[(p - 1) % L.P])
            for h in T.holds:
                ph, Jh, _ = hold(h)
                tag = f"{h.contact}.{'xyz'[h.axis]}"
                if h.rule == "stick":
                    kk = ks[1:]
                    r = rows.eq(kk.shape[0], 1, lambda i, j: f"hold[k={kk[i]},{tag},stick]")
                    rows.record("position", h, kk, r)
                    rows.c.append((ph[kk] - ph[kk - 1])[:, None])
                    eq.add(r, span(L.q[kk], nq), Jh[kk][:, None, :])
                    eq.add(r, span(L.q[kk - 1], nq), -Jh[kk - 1][:, None, :])
                else:
                    # a floor or loop hold the previous mode also had is implied at this phase's
                    # first knot by the positions' continuity across the switch: its row there
                    # would repeat the previous phase's last one (module docstring)
                    kk = ks[1:] if (h.a, h.b, h.axis, h.rule) in previous else ks
                    r = rows.eq(kk.shape[0], 1, lambda i, j: f"hold[k={kk[i]},{tag},{h.rule}]")
                    rows.record("position", h, kk, r)
                    rows.c.append(ph[kk][:, None])
                    eq.add(r, span(L.q[kk], nq), Jh[kk][:, None, :])
            # ... and at velocity level (after a lift-off the velocity carries on across the
            # switch, so the first knot's rows would repeat the previous phase's last ones)
            kv = ks if L.touchdown[(p - 1) % L.P] else ks[1:]
            for h in T.holds:
                _, Jh, dJh = hold(h)
                tag = f"{h.contact}.{'xyz'[h.axis]}"
                r = rows.eq(kv.shape[0], 1, lambda i, j: f"hold_velocity[k={kv[i]},{tag}]")
                rows.record("velocity", h, kv, r)
                rows.c.append(np.einsum("ki,ki->k", Jh[kv], V[kv])[:, None])
                eq.add(r, span(L.q[kv], nq), np.einsum("ki,kij->kj", V[kv], dJh[kv])[:, None, :])
                eq.add(r, span(L.v[kv], nv), Jh[kv][:, None, :])
            # ... and at acceleration level at the phase's first knot
            k0 = int(ks[0])
            acc: dict = {}
            for h in T.holds:
                for pt in (h.a, h.b):
                    if pt >= 0 and pt not in acc:
                        acc[pt] = self._point_acceleration(Q[k0], V[k0], A[k0], pt)
            for h in T.holds:
                val, dq_, dv_, da_ = (x_[h.axis] for x_ in acc[h.a])
                if h.b >= 0:
                    val, dq_, dv_, da_ = (val - acc[h.b][0][h.axis], dq_ - acc[h.b][1][h.axis],
                                          dv_ - acc[h.b][2][h.axis], da_ - acc[h.b][3][h.axis])
                r = rows.eq(1, 1, lambda i, j: f"hold_acceleration[k={k0},{h.contact}.{'xyz'[h.axis]}]")
                rows.record("acceleration", h, np.array([k0]), r)
                rows.c.append(np.array([[val]]))
                eq.add(r, span([L.q[k0]], 3 * nv), np.concatenate([dq_, dv_, da_])[None, None, :])
            # integration over the phase's intervals
            kk = ks[1:]
            m = kk.shape[0]
            dt, ddt = self._dt(x, p)
            gs = dt * dt   # γ is stored as γ/Δt² (of the order of the held accelerations' error)
            gam = gs * x[span(L.gam[kk], nh)] if nh else np.zeros((m, 0))
            rq = Q[kk] - Q[kk - 1] - dt * V[kk - 1] - dt * dt * (2 * A[kk - 1] + A[kk]) / 6.0
            dqk = np.broadcast_to(I_q, (m, nq, nq)).copy()
            Jg = np.zeros((m, nq, nh))
            corr = np.zeros((m, nq))
            for i, h in enumerate(T.holds):
                _, Jh, dJh = hold(h)
                rq -= Jh[kk] * gam[:, i:i + 1]
                corr -= Jh[kk] * (gam[:, i:i + 1] / gs)
                dqk -= gam[:, i, None, None] * dJh[kk]
                Jg[:, :, i] = -gs * Jh[kk]
            r = rows.eq(m, nq, lambda i, j: f"integrate_q[k={kk[i]}][{j}]")
            rows.c.append(rq)
            eq.add(r, span(L.q[kk - 1], nq + 2 * nv),
                   np.broadcast_to(np.hstack([-I_q, -dt * I_q, -dt * dt / 3.0 * I_q]), (m, nq, nq + 2 * nv)))
            eq.add(r, span(L.q[kk], nq), dqk)
            eq.add(r, span(L.a[kk], nv), np.broadcast_to(-dt * dt / 6.0 * I_q, (m, nq, nv)))
            if nh:
                eq.add(r, span(L.gam[kk], nh), Jg)
            if L.T >= 0:
                dT = -(V[kk - 1] + dt * (2 * A[kk - 1] + A[kk]) / 3.0) * ddt + corr * (2.0 * dt * ddt)
                eq.add(r, span(np.full(m, L.T + p), 1), dT[:, :, None])
            rv = V[kk] - V[kk - 1] - 0.5 * dt * (A[kk - 1] + A[kk])
            r = rows.eq(m, nv, lambda i, j: f"integrate_v[k={kk[i]}][{j}]")
            rows.c.append(rv)
            eq.add(r, span(L.v[kk - 1], 2 * nv),
                   np.broadcast_to(np.hstack([-I_q, -0.5 * dt * I_q]), (m, nv, 2 * nv)))
            eq.add(r, span(L.v[kk], 2 * nv), np.broadcast_to(np.hstack([I_q, -0.5 * dt * I_q]), (m, nv, 2 * nv)))
            if L.T >= 0:
                eq.add(r, span(np.full(m, L.T + p), 1), (-0.5 * (A[kk - 1] + A[kk]) * ddt)[:, :, None])
            # the impact at the phase's end (after a lift-off: none, the velocity carries on, a
            # linear row of ``build_transcription``)
            k, s = int(ks[-1]), p
            post = int(g.start[(p + 1) % L.P])
            Tn = P.terms[(p + 1) % L.P]
            Lam = x[L.Lam[s]:L.Lam[s] + len(Tn.holds)]
            touchdown = bool(L.touchdown[s])
            w = V[post] - V[k]
            ri = rn.M[k] @ w
            dqi = mass_times_dq(robot, self.data, Q[k], w)
            JL = np.zeros((nv, len(Tn.holds)))
            for i, h in enumerate(Tn.holds):
                _, Jh, dJh = hold(h)
                ri = ri - Jh[k] * Lam[i]
                dqi -= Lam[i] * dJh[k]
                JL[:, i] = -Jh[k]
            if touchdown:
                r = rows.eq(1, nv, lambda i, j: f"impact[switch={s},{names[j]}]")
                rows.record("impact", s, np.array([k, post]), r)
                rows.c.append(ri[None])
                eq.add(r, span([L.q[k]], nq), dqi[None])
                eq.add(r, span([L.v[k]], nv), -rn.M[k][None])
                eq.add(r, span([L.v[post]], nv), rn.M[k][None])
                if len(Tn.holds):
                    eq.add(r, span([L.Lam[s]], len(Tn.holds)), JL[None])
            # points that leave the floor lift off (at a touchdown; after a plain lift-off the
            # leaving point's vertical velocity is held 0 up to the switch and carries on)
            for c in T.active_points:
                if c in Tn.active_points or not touchdown:
                    continue
                Jz, dJz = kJ[post, c, Z], kdJ[post, c, Z]
                r = rows.ineq(1, f"lift_off[switch={s},{self._point_name(c)}]", 0.0, INF)
                rows.record("velocity", Hold(c, -1, Z, "lift_off", self._point_name(c)), np.array([post]), r,
                            inequality=True)
                rows.d.append(np.array([[Jz @ V[post]]]))
                ineq.add(r, span([L.q[post]], nq), (V[post] @ dJz)[None, None])
                ineq.add(r, span([L.v[post]], nv), Jz[None, None])
            # inactive points stay above the floor
            prev_T, next_T = P.terms[(p - 1) % L.P], P.terms[(p + 1) % L.P]
            for c in range(len(robot.description.contacts)):
                if c in T.active_points:
                    continue
                keep = np.ones(n, dtype=bool)
                if c in next_T.active_points:
                    keep[-1] = False
                if c in prev_T.active_points:
                    keep[0] = False
                kc = ks[keep]
                r = rows.ineq(kc.shape[0], None, 0.0, INF,
                              lambda i: f"clearance[k={kc[i]},{self._point_name(c)}]")
                rows.record("position", Hold(c, -1, Z, "clearance", self._point_name(c)), kc, r,
                            inequality=True)
                rows.d.append(kp[kc, c, Z][:, None])
                ineq.add(r, span(L.q[kc], nq), kJ[kc, c, Z][:, None, :])
            if P.com_between is not None:
                lo_pt, hi_pt = P.com_between
                com, Jcom = self._com(Q[ks])
                for pt, sign, tag in ((lo_pt, 1.0, "low"), (hi_pt, -1.0, "high")):
                    r = rows.ineq(n, None, P.com_margin_m, INF,
                                  lambda i: f"com_margin[k={ks[i]},{tag},{self._point_name(pt)}]")
                    rows.d.append(sign * (com[:, 0] - kp[ks, pt, 0])[:, None])
                    ineq.add(r, span(L.q[ks], nq), sign * (Jcom[:, 0] - kJ[ks, pt, 0])[:, None, :])
            for c, direction, cname in T.slides:
                Jx, dJx = kJ[ks, c, 0], kdJ[ks, c, 0]
                r = rows.ineq(n, None, 0.0, INF, lambda i: f"slide_direction[k={ks[i]},{cname}]")
                rows.record("velocity", Hold(c, -1, 0, "slide", cname), ks, r, inequality=True,
                            sign=float(direction))
                rows.d.append(direction * np.einsum("ki,ki->k", Jx, V[ks])[:, None])
                ineq.add(r, span(L.q[ks], nq), direction * np.einsum("ki,kij->kj", V[ks], dJx)[:, None, :])
                ineq.add(r, span(L.v[ks], nv), direction * Jx[:, None, :])
        c = np.concatenate([v.reshape(-1) for v in rows.c])
        d = np.concatenate([v.reshape(-1) for v in rows.d]) if rows.d else np.zeros(0)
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
        (``point_kinematics.point_acceleration``)."""
        return point_acceleration(self.robot, self.data, self.problem.frame_ids[point], q, v, a)

    def _com(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre of mass (n, 3) [m] and its Jacobian (n, 3, nv) at each configuration."""
        model, data = self.robot.model, self.data
        com = np.empty((Q.shape[0], 3))
        J = np.empty((Q.shape[0], 3, model.nv))
        for i, q in enumerate(Q):
            J[i] = pin.jacobianCenterOfMass(model, data, q)
            com[i] = data.com[0]
        return com, J

    def _point_name(self, c: int) -> str:
        contacts = self.robot.description.contact_names
        return contacts[c] if c < len(contacts) else f"point{c}"

    def equalities(self, x):
        c, jc, _, _ = self.evaluate(x)
        return c, jc

    def inequalities(self, x):
        _, _, d, jd = self.evaluate(x)
        return d, jd


class _LazyCurvature:
    """``HoldImpactCurvature(cons, H).qp_hessian``, built on its first call (a solve with the
    cost's Hessian never builds it); ``curvature`` the object itself."""

    def __init__(self, cons: HybridConstraints, H: sp.csc_matrix):
        self.cons, self.H, self._curvature = cons, H, None

    @property
    def curvature(self) -> HoldImpactCurvature:
        if self._curvature is None:
            self._curvature = HoldImpactCurvature(self.cons, self.H)
        return self._curvature

    def __call__(self, x: np.ndarray, mu: np.ndarray, nu: np.ndarray, floor: float) -> sp.csc_matrix:
        return self.curvature.qp_hessian(x, mu, nu, floor)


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
        h[L.a[k] + np.arange(nv)] += 2.0 * problem.weights.acceleration / A_REF ** 2 / K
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
                terms.append((L.d, 1.0))   # q(T) = q(0) + d e_x: the cycle ends d further on
            eq(terms, 0.0, f"continuity[switch={s},{robot.joint_names[i]}]")
        if not L.touchdown[s]:
            # a lift-off: no impact, the velocity carries on and no impulse acts
            for i in range(nv):
                eq([(L.v[post] + i, 1.0), (L.v[pre] + i, -1.0)], 0.0,
                   f"velocity_continuity[switch={s},{robot.joint_names[i]}]")
            for j in range(len(problem.terms[(s + 1) % L.P].holds)):
                eq([(L.Lam[s] + j, 1.0)], 0.0, f"no_impulse[switch={s}][{j}]")
    # unload_at_lift_off: each point a lift-off releases carries no normal force at the last knot
    # before it (its f_min bound there relaxed to 0 below)
    unloaded = unload_rows(problem, L)
    for s, k, r, contact in unloaded:
        T = problem.terms[g.phase[k]]
        eq([(L.lam[k] + j, T.lambda_rows[r, j]) for j in range(T.n_lambda) if T.lambda_rows[r, j]], 0.0,
           f"unload[switch={s},{contact}]")
    relaxed = {(k, r) for _, k, r, _ in unloaded}
    if problem.continuous_torque_at_lift_off:
        for s in range(L.P):
            if L.touchdown[s]:
                continue
            pre, post = int(g.end[s]), int(g.start[(s + 1) % L.P])
            for j in range(nu):
                eq([(L.u[post] + j, 1.0), (L.u[pre] + j, -1.0)], 0.0,
                   f"torque_continuity[switch={s},{robot.description.motors[j].joint}]")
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
                 0.0 if (k, r) in relaxed else T.lambda_lo[r], T.lambda_hi[r], f"{T.lambda_row_labels[r]}[k={k}]")
        for j in range(nu):
            ineq([(L.u[k] + j, 1.0)], -ulim[j], ulim[j], f"torque[k={k},{robot.description.motors[j].joint}]")
        for i in limited:
            ineq([(L.q[k] + i, 1.0)], robot.lower[i], robot.upper[i], f"joint_limit[k={k},{robot.joint_names[i]}]")
    for s in range(L.P):
        Tn = problem.terms[(s + 1) % L.P]
        for r in range(Tn.impulse_rows.shape[0] if L.touchdown[s] else 0):
            ineq([(L.Lam[s] + j, Tn.impulse_rows[r, j]) for j in range(len(Tn.holds)) if Tn.impulse_rows[r, j]],
                 Tn.impulse_lo[r], Tn.impulse_hi[r], f"{Tn.impulse_row_labels[r]}[switch={s}]")
    if problem.travel == "forward":
        ineq([(L.d, 1.0)], 0.0, INF, "travel_forward")
    elif problem.travel == "backward":
        ineq([(L.d, 1.0)], -INF, 0.0, "travel_backward")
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
        scale[L.a[k]:L.a[k] + nv] = A_REF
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
        nl_ineq_labels=tuple(cons.ineq_labels),
        lagrangian_hessian=_LazyCurvature(cons, H))
    assert len(cons.eq_labels) == c0.shape[0], (len(cons.eq_labels), c0.shape)
    return nlp, L
