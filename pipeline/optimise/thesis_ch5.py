"""Thesis ch. 5 ("thesis-ch5") on the core: position and torque series with differential relations,
for any robot description and contact schedule.

Design variables, on n uniform samples of the cycle (``sampled_cycle``; Δt = T/n), in this order in z
(size n nq + n nu, plus 1 when the schedule travels):

    P (n, nq) sample-major, the periodic part of every coordinate's position series [m, rad];
    U (n, nu) sample-major, the torque series [N·m];  d, the base's x travel over a cycle [m].

Positions, velocities and accelerations are linear in z through the zero-phase periodic filters of
``periodic_filters`` (5.14–5.15), so the differential relations hold by construction:

    Q = P + (t/T) d e_x,   V = D1 P + (d/T) e_x,   A = D2 P,

with e_x the base's x coordinate when the schedule travels ("forward"/"backward"; otherwise no d
and Q = P). The travel is a design variable, not fixed at the start's: what a walk advances by is
set by the legs (a sticking foot's displacement is held at zero, so d is the sum of the steps the
joint series make), and a fixed d would have to be met exactly by the legs of a start whose
stride is only approximately the retargeted one; as in the core (its d) and in ch. 6 (its free
Σ v_x), d is free, with its sign kept by a correction row (d ≥ 0 forward, d ≤ 0 backward).

Cost J = J_m + J_c + J_h, each a mean over the samples (as ch. 6's, with the same default weights,
so that the two methods minimise the same J and differ only in parametrisation and step):

- J_m = (w_m/n) Σ_k |a_k − â_k|² (5.21): the filters' accelerations against the robot's
  constrained forward dynamics â_k(q_k, v_k, u_k) in the mode of sample k (the source's contacts
  at that instant, condition (a)), the floating base's rows included;
- J_c: what each mode holds, as penalties (``CycleDynamics.hold_rows``; the thesis' J_c is the
  moonwalk's loop term, on a floating base every hold needs one): (w_p/n) Σ held positions² and
  sticking displacements² [m], plus (w_v/n) Σ (J_h v)² [m/s];
- J_h = (w_h/n) Σ_k Σ_j r_j (q_kj − q̂_kj)²: tracking of the motion joints, r_j the experiment's
  relative weights. The thesis has none in ch. 5 (on the two-link body the pinned foot and the
  contact timing tie the result to the human). On the core the base is free: J_m + J_c alone have
  a continuum of minimisers (any motion the robot can perform under the schedule), and the
  gradient method would stop wherever J_m first flattens; the weak default (1e3, as ch. 6) picks
  the minimiser nearest the source. 0 gives the thesis' cost.

Gradient (5.28–5.34 generalised): with R the stacked, weighted residuals (J = R·R), its Jacobian is
applied as an operator — on the EoM rows ∂r_k/∂z = e_k(D2 ·) − Â_q,k (·)_k − Â_v,k (D1 ·)_k − Â_u,k,
the hold and tracking rows chained the same way — so ∇J = 2 (D2ᵀ S_A + (Q part) + D1ᵀ S_V, …) by
the chain rule through D1, D2 and the exact derivatives of â, λ (``constrained_forward``); no
finite differences.

Step (5.3.3's gradient step, in a metric): Δz = −t M ∇J with
- "spectral" (default): the existing per-harmonic idea made generic. M is block-diagonal: for each
  coordinate j a circulant whose eigenvalue on harmonic ω is 1/κ_j(ω), κ_j(ω) the exact
  Gauss–Newton curvature of J along that coordinate's unit harmonic (every row of R that sees it:
  the EoM rows through D2's −ω²-like gain, Â_q and Â_v D1, the holds, the tracking); for the
  torques 1/κ per sample and motor; for d 1/κ_d. On the two-link body κ(ω) was a bound built from
  max ‖A_k‖, ‖B_k‖; here it is the diagonal of the Gauss–Newton Hessian in the (coordinate,
  harmonic) basis, computed in closed form from the samples' derivatives, at every iteration.
  The point is the thesis' own problem: D2's gain grows as ω², so a single δ moves the low
  harmonics (where the motion is) by ~(ω_low/ω_high)⁴ of the high ones.
- "euclidean": the thesis' plain gradient, one δ per variable type (positions, torques, d): M is
  1/max κ on each block.
The thesis' δ is a fixed constant; on the core the curvature differs by orders of magnitude
between robots and iterates, so t is the Gauss–Newton model's minimiser along −M ∇J times
``step_fraction``, halved while the cost rises (``max_backtracks``).

Corrections after each step (5.24–5.27, generalised), in the same metric M: every row violated at
the step's predicted point — a force row of the sample's mode (normal force ≥ f_min, friction
cone; λ depends on q_k, v_k = (D1 P)_k, u_k), a joint limit, the travel's sign and, with
``clearance``, a free contact point below the floor — moves along M ∇g by the fraction
``correction_gain`` of its linearised violation, all rows solved together (neighbouring samples
share P through D1); then the torques are pulled back inside the motors' limits (5.26–5.27,
K_τ = ``torque_gain``; 1 clips).

Stop: converged when max |a − â| ≤ ``acceleration_tolerance`` with no row violated, or when a step
that needed no correction lowers J by less than ``cost_tolerance`` of it; otherwise after
``iterations``.

Result: the series at the core grid's knots by the same band-limited model (trigonometric
interpolation of P, D1 P, D2 P, plus the travel's ramp) and periodic linear interpolation of U (so
τ stays inside the limits), forces by least squares, checks recomputed (``sampled_cycle.knot_result``).
The motion satisfies the dynamics only in J_m's least-squares sense, the holds only as penalties,
and has no impacts (v is continuous through the switches); D1, D2 differ from the exact
derivatives by the zero-phase gain f²/(f² + ω²): the checks report all of it.

Measured with the default params (250 iterations; none converges) on the tap dancer and the
biped walk and moonwalk: README, "The thesis' methods on the biped". On the synthetic rocking
cycle (n = 30, 100 iterations) "spectral" ends at J = 1.19, "euclidean" at 6.42. A full correction in the spectral metric lifts
the smallest λn by a third of its deficit in one iteration (it moves the joints' low harmonics,
where λ is far from linear; "euclidean" moves the torques, in which λ is linear); the next
iterations' corrections finish the lift.

Seed-text corrections (re-derived on the two-link body, still true of the generic form):
5.22 has the sign of C + K − τ flipped (θ̈̂ = M⁻¹(τ − C − K)); 5.34 then needs a minus
(∂J/∂τ_j = −2 r_jᵀ W_m ∂θ̈̂/∂τ); in 5.29 the left side is θ̈̂ (not θ̈) and the first ∂C/∂θ term
multiplies ∂θ_k/∂θ_ij (the extraction repeats ∂θ̇_k/∂θ_ij); 5.28 and 5.34 write θ̈̃ for θ̈̂.
D2's leading minus (5.15) is right.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated, Callable, Literal

import numpy as np
from pydantic import Field

from pipeline.errors import InputError
from pipeline.optimise.motion_checks import KnotMotion
from pipeline.optimise.periodic_filters import periodic_filters, periodic_interpolation
from pipeline.optimise.sampled_cycle import CycleDynamics, SampledCycle, SampleRows, knot_result, knot_torques
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, NonNegative, Positive, stage_params

METHOD = "thesis-ch5"


@stage_params("optimise.thesis_ch5")
class Ch5Params:
    """Settings of the ch. 5 gradient method (module docstring).

    Attributes:
        samples: n, samples per cycle; 0 takes the optimise stage's knot intervals N.
        cutoff_rad_s: f of G_sf and G_f [rad/s]. 200 rad/s: on the tap dancer's walk (T = 1.27 s)
            the 7th harmonic, which carries most of its acceleration, keeps a zero-phase gain
            f²/(f² + ω²) of 0.97 and the fundamental 0.9994. Above the samples' Nyquist rate
            (π n/T) the filters tend to exact spectral derivatives of the interpolant.
        weight_eom: w_m on |a − â|² [s⁴/m² or s⁴/rad²] (J is dimensionless).
        weight_tracking: w_h on the motion joints' squared deviations [1/rad²]; 1e3 (ch. 6's) makes
            a 0.03 rad deviation cost about as much as a 1 rad/s² residual; 0: the thesis' cost.
        weight_hold_position: w_p on held positions [1/m²] (1e6: 1 mm as 1 rad/s²).
        weight_hold_velocity: w_v on held velocities [s²/m²] (1e4: 1 cm/s as 1 rad/s²).
        step_metric: "spectral" (one step per coordinate and harmonic, and per torque sample) or
            "euclidean" (the thesis' single δ per variable type).
        step_fraction: fraction of the Gauss–Newton minimiser along the step direction, in (0, 1].
        max_backtracks: step halvings allowed when the cost goes up.
        iterations: iteration cap, 250 as ch. 6's (one forward-dynamics pass with derivatives over
            the n samples each, more when a step is halved: about 0.18 s at n = 200).
        correction_gain: fraction of the linearised force / limit violation removed per iteration
            (the thesis' δ_F), in (0, 1].
        torque_gain: K_τ of the torque pull-back (5.26–5.27), in (0, 1]; 1 clips onto the limit.
        clearance: also correct free contact points below the floor (off: the contact state enters
            only the dynamics, as in the thesis).
        acceleration_tolerance: stop (converged) once max |a − â| is at most this with no row
            violated [m/s², rad/s²].
        cost_tolerance: stop (converged) when a step without corrections lowers J by less than this
            fraction of it.
    """

    samples: Annotated[int, Field(ge=0)] = 0
    cutoff_rad_s: Positive = 200.0
    weight_eom: Positive = 1.0
    weight_tracking: NonNegative = 1e3
    weight_hold_position: NonNegative = 1e6
    weight_hold_velocity: NonNegative = 1e4
    step_metric: Literal["spectral", "euclidean"] = "spectral"
    step_fraction: Annotated[float, Field(gt=0, le=1)] = 0.8
    max_backtracks: Count = 4
    iterations: Count = 250
    correction_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    torque_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    clearance: bool = False
    acceleration_tolerance: Positive = 0.01
    cost_tolerance: NonNegative = 1e-10


@dataclass(frozen=True)
class Ch5Iteration:
    """One iteration (passed to the callback; the history holds the same fields as arrays).

    cost: J; j_m: its EoM part; constraint_violation: max |a − â| [m/s², rad/s²]; hold_error_m:
    largest held-position residual [m]; min_normal_force_n [N]; max_abs_torque_nm [N·m];
    travel_m: d [m] (0 without travel); step_length: t of the accepted step; corrections: rows
    corrected in the step that led here; time_s since the start [s].
    """

    iteration: int
    cost: float
    j_m: float
    constraint_violation: float
    hold_error_m: float
    min_normal_force_n: float
    max_abs_torque_nm: float
    travel_m: float
    step_length: float
    corrections: int
    time_s: float


@dataclass(frozen=True)
class Ch5Evaluation:
    """J and what the update needs at one z.

    cost: J = R·R; j_m: its EoM part; residual: R; eom: (n, nv) a − â; forces: the force rows'
    values (``force_rows``) with bounds forces_lo, forces_hi; normal_force_min [N]; hold_error_m [m].
    With derivatives: da (∂â/∂q (n, nv, nq), ∂â/∂v (n, nv, nv), ∂â/∂u (n, nv, nu)), the hold rows
    pos and vel, the force rows (their derivatives in each sample's q, v, u) and the gradient ∇J.
    """

    cost: float
    j_m: float
    residual: np.ndarray
    eom: np.ndarray
    forces: np.ndarray
    forces_lo: np.ndarray
    forces_hi: np.ndarray
    normal_force_min: float
    hold_error_m: float
    da: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    pos: SampleRows | None = None
    vel: SampleRows | None = None
    force_rows: SampleRows | None = None
    gradient: np.ndarray | None = None


@dataclass(frozen=True)
class Metric:
    """M of the step (module docstring), by blocks: position (n, nq) eigenvalues of each coordinate's
    circulant on the DFT bins (numpy order), torque (n, nu) per sample and motor, travel (scalar)."""

    position: np.ndarray
    torque: np.ndarray
    travel: float


class Ch5Problem:
    """The ch. 5 problem on a sampled cycle (module docstring), started from the cycle's motion."""

    def __init__(self, cycle: SampledCycle, params: Ch5Params, tracking: np.ndarray):
        self.cycle, self.params = cycle, params
        robot = cycle.problem.robot
        if robot.nq != robot.nv:
            raise InputError(f"needs positions that are coordinates (nq = nv); robot {robot.name} has "
                             f"nq = {robot.nq}, nv = {robot.nv}", field="robot")
        self.robot = robot
        self.nq, self.nu, self.n = robot.nq, robot.nu, cycle.n
        n = self.n
        self.period_s = n * cycle.dt_s
        self.filters = periodic_filters(n, self.period_s, params.cutoff_rad_s)
        self.d1, self.d2 = self.filters.d1, self.filters.d2
        self.eig_d1 = np.fft.fft(self.d1[:, 0])                 # circulant: eigenvalues on the bins
        self.eig_d2 = np.fft.fft(self.d2[:, 0])
        self.dyn = CycleDynamics(cycle)
        self.motion_index = list(robot.motion_index)
        self.tracking = np.asarray(tracking, dtype=float)
        self.travel = cycle.problem.travel
        self.bx = robot.base_index[0] if (robot.base_index and self.travel != "none") else None
        self.ramp = cycle.t_s / self.period_s                   # t_k / T
        self.n_p, self.n_u = n * self.nq, n * self.nu
        self.m = self.n_p + self.n_u + (1 if self.bx is not None else 0)
        self.torque_limit = np.asarray(cycle.problem.limits.torque_limit_nm, dtype=float)
        p = params
        self.s_m = np.sqrt(p.weight_eom / n)
        self.s_p = np.sqrt(p.weight_hold_position / n)
        self.s_v = np.sqrt(p.weight_hold_velocity / n)
        self.s_h = np.sqrt(p.weight_tracking * self.tracking / n)
        self.z0 = self._start()

    # -- layout ---------------------------------------------------------------------------------
    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(P (n, nq), U (n, nu), d) of z (d = 0 without travel); works on (m, r) stacks too."""
        z = np.asarray(z)
        tail = z.shape[1:]
        P = z[:self.n_p].reshape((self.n, self.nq) + tail)
        U = z[self.n_p:self.n_p + self.n_u].reshape((self.n, self.nu) + tail)
        d = z[-1] if self.bx is not None else np.zeros(tail)
        return P, U, d

    def pack(self, P, U, d=0.0) -> np.ndarray:
        parts = [np.asarray(P, dtype=float).reshape(-1), np.asarray(U, dtype=float).reshape(-1)]
        if self.bx is not None:
            parts.append(np.atleast_1d(np.asarray(d, dtype=float)))
        return np.concatenate(parts)

    def _start(self) -> np.ndarray:
        """The cycle's motion: P = its positions less the travel's ramp, U its torques clipped."""
        c = self.cycle
        P = c.q.copy()
        d = c.travel_m if self.bx is not None else 0.0
        if self.bx is not None:
            P[:, self.bx] -= self.ramp * d
        return self.pack(P, np.clip(c.u, -self.torque_limit, self.torque_limit), d)

    def series(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Q, V, A, U) at the samples (each (n, ·); on an (m, r) stack of directions, (n, ·, r))."""
        P, U, d = self.unpack(z)
        Q = P.copy()
        V = np.tensordot(self.d1, P, axes=(1, 0))
        A = np.tensordot(self.d2, P, axes=(1, 0))
        if self.bx is not None:
            ramp = self.ramp.reshape((-1,) + (1,) * (P.ndim - 2))
            Q[:, self.bx] = Q[:, self.bx] + ramp * d
            V[:, self.bx] = V[:, self.bx] + d / self.period_s
        return Q, V, A, U

    # -- cost -----------------------------------------------------------------------------------
    def evaluate(self, z: np.ndarray, derivatives: bool = True) -> Ch5Evaluation:
        Q, V, A, U = self.series(z)
        steps = self.dyn.forward(Q, V, U, derivatives)
        eom = A - np.array([s.a for s in steps])
        pos, vel = self.dyn.hold_rows(Q, V)
        forces, lo, hi = self.dyn.force_rows(steps)
        track = Q[:, self.motion_index] - self.cycle.reference
        residual = np.concatenate([self.s_m * eom.reshape(-1), self.s_p * pos.value, self.s_v * vel.value,
                                   (track * self.s_h).reshape(-1)])
        normal = [float(v) for v, lo_ in zip(forces.value, lo) if lo_ > 0.0]
        common = dict(cost=float(residual @ residual), j_m=float(self.s_m ** 2 * np.sum(eom * eom)),
                      residual=residual, eom=eom, forces=forces.value, forces_lo=lo, forces_hi=hi,
                      normal_force_min=min(normal, default=np.inf),
                      hold_error_m=float(np.max(np.abs(pos.value), initial=0.0)))
        if not derivatives:
            return Ch5Evaluation(**common)
        da = tuple(np.array([s.da[i] for s in steps]) for i in range(3))
        grad = 2.0 * self._adjoint(da, pos, vel, residual)
        return Ch5Evaluation(**common, da=da, pos=pos, vel=vel, force_rows=forces, gradient=grad)

    # -- the residual's Jacobian as an operator (the chain rule through D1, D2) ------------------
    @staticmethod
    def _rows_jvp(rows: SampleRows, dQ, dV, dU) -> np.ndarray:
        """∂rows · (dQ, dV, dU) (each (n, ·))."""
        out = np.zeros(rows.value.shape[0])
        if rows.dq is not None:
            out += np.einsum("rj,rj->r", rows.dq, dQ[rows.k])
        if rows.dv is not None:
            out += np.einsum("rj,rj->r", rows.dv, dV[rows.k])
        if rows.du is not None:
            out += np.einsum("rj,rj->r", rows.du, dU[rows.k])
        if rows.k_prev is not None:
            has = rows.k_prev >= 0
            out[has] += np.einsum("rj,rj->r", rows.dq_prev[has], dQ[rows.k_prev[has]])
        return out

    def jvp(self, ev: Ch5Evaluation, dz: np.ndarray) -> np.ndarray:
        """∂R/∂z · dz."""
        dQ, dV, dA, dU = self.series(dz)
        aq, av, au = ev.da
        deom = dA - np.einsum("kij,kj->ki", aq, dQ) - np.einsum("kij,kj->ki", av, dV) \
            - np.einsum("kij,kj->ki", au, dU)
        none = np.zeros_like(dU)
        return np.concatenate([self.s_m * deom.reshape(-1), self.s_p * self._rows_jvp(ev.pos, dQ, dV, none),
                               self.s_v * self._rows_jvp(ev.vel, dQ, dV, none),
                               (dQ[:, self.motion_index] * self.s_h).reshape(-1)])

    def _from_series(self, gQ, gV, gA, gU) -> np.ndarray:
        """The gradient in z of a function whose gradients in (Q, V, A, U) are given: the adjoint of
        ``series`` (gP = gQ + D1ᵀ gV + D2ᵀ gA; g_d = Σ_k (t_k/T) gQ_kx + Σ_k gV_kx / T)."""
        gP = gQ + np.tensordot(self.d1.T, gV, axes=(1, 0)) + np.tensordot(self.d2.T, gA, axes=(1, 0))
        tail = gQ.shape[2:]
        parts = [gP.reshape((self.n_p,) + tail), gU.reshape((self.n_u,) + tail)]
        if self.bx is not None:
            gd = np.tensordot(self.ramp, gQ[:, self.bx], axes=(0, 0)) + gV[:, self.bx].sum(axis=0) / self.period_s
            parts.append(np.asarray(gd)[None])
        return np.concatenate(parts)

    def vjp(self, ev: Ch5Evaluation, w: np.ndarray) -> np.ndarray:
        """(∂R/∂z)ᵀ w."""
        return self._adjoint(ev.da, ev.pos, ev.vel, w)

    def _adjoint(self, da, pos: SampleRows, vel: SampleRows, w: np.ndarray) -> np.ndarray:
        n, nq = self.n, self.nq
        r_pos, r_vel = pos.value.shape[0], vel.value.shape[0]
        w_eom = self.s_m * w[:n * nq].reshape(n, nq)
        w_pos = self.s_p * w[n * nq:n * nq + r_pos]
        w_vel = self.s_v * w[n * nq + r_pos:n * nq + r_pos + r_vel]
        w_track = w[n * nq + r_pos + r_vel:].reshape(n, -1) * self.s_h
        aq, av, au = da
        gQ = -np.einsum("kij,ki->kj", aq, w_eom)
        gV = -np.einsum("kij,ki->kj", av, w_eom)
        gU = -np.einsum("kij,ki->kj", au, w_eom)
        for rows, wr in ((pos, w_pos), (vel, w_vel)):
            if rows.dq is not None:
                np.add.at(gQ, rows.k, wr[:, None] * rows.dq)
            if rows.dv is not None:
                np.add.at(gV, rows.k, wr[:, None] * rows.dv)
            if rows.k_prev is not None:
                has = rows.k_prev >= 0
                np.add.at(gQ, rows.k_prev[has], wr[has, None] * rows.dq_prev[has])
        gQ[:, self.motion_index] += w_track
        return self._from_series(gQ, gV, w_eom, gU)

    def row_gradients(self, rows: SampleRows, select: np.ndarray | None = None) -> np.ndarray:
        """(r, m) ∂rows/∂z of rows that depend on one sample's q, v, u (force and clearance rows)."""
        idx = np.arange(rows.value.shape[0]) if select is None else np.asarray(select)
        r, n = idx.size, self.n
        gQ, gV = np.zeros((n, self.nq, r)), np.zeros((n, self.nq, r))
        gU = np.zeros((n, self.nu, r))
        cols = np.arange(r)
        k = rows.k[idx]
        if rows.dq is not None:
            gQ[k, :, cols] = rows.dq[idx]
        if rows.dv is not None:
            gV[k, :, cols] = rows.dv[idx]
        if rows.du is not None:
            gU[k, :, cols] = rows.du[idx]
        return self._from_series(gQ, gV, np.zeros_like(gQ), gU).T

    # -- the metric -----------------------------------------------------------------------------
    def metric(self, ev: Ch5Evaluation) -> Metric:
        """M at ev (module docstring): 1/κ on each block's basis directions, κ the Gauss–Newton
        curvature 2 |∂R/∂z · e|² along a unit harmonic e of one coordinate (closed form from the
        samples' derivatives), a unit torque sample, and d."""
        n = self.n
        l1, l2 = self.eig_d1, self.eig_d2
        aq, av, au = ev.da
        kappa = np.zeros((n, self.nq))
        # EoM rows: coefficient δ_ij λ2 − Â_q,kij − Â_v,kij λ1 on coordinate j's harmonic
        s_aa, s_bb = np.einsum("kij,kij->j", aq, aq), np.einsum("kij,kij->j", av, av)
        s_ab = np.einsum("kij,kij->j", aq, av)
        s_a, s_b = np.einsum("kjj->j", aq), np.einsum("kjj->j", av)
        kappa += self.s_m ** 2 * (n * np.abs(l2)[:, None] ** 2 + s_aa + np.abs(l1)[:, None] ** 2 * s_bb
                                  - 2.0 * l2.real[:, None] * s_a - 2.0 * (l2 * np.conj(l1)).real[:, None] * s_b
                                  + 2.0 * l1.real[:, None] * s_ab)
        # held positions: c e_k + c' e_{k−1} (a sticking point's displacement)
        pos, vel = ev.pos, ev.vel
        if pos.value.size:
            c = pos.dq
            cp = np.where((pos.k_prev >= 0)[:, None], pos.dq_prev, 0.0) if pos.k_prev is not None else 0.0 * c
            shift = np.cos(2.0 * np.pi * np.arange(n) / n)
            kappa += self.s_p ** 2 * (np.sum(c * c + cp * cp, axis=0) + 2.0 * shift[:, None] * np.sum(c * cp, axis=0))
        # held velocities: ∂(J v)/∂q + J λ1
        if vel.value.size:
            c, b = vel.dq, vel.dv
            kappa += self.s_v ** 2 * (np.sum(c * c, axis=0) + np.abs(l1)[:, None] ** 2 * np.sum(b * b, axis=0)
                                      + 2.0 * l1.real[:, None] * np.sum(c * b, axis=0))
        kappa[:, self.motion_index] += n * self.s_h ** 2
        kappa *= 2.0 / n                                       # |e_k|² = 1/n; J = R·R
        k_u = 2.0 * self.s_m ** 2 * np.einsum("kil,kil->kl", au, au)
        k_d = 0.0
        if self.bx is not None:
            e = np.zeros(self.m)
            e[-1] = 1.0
            jd = self.jvp(ev, e)
            k_d = 2.0 * float(jd @ jd)

        def inverse(k: np.ndarray) -> np.ndarray:
            k = np.asarray(k, dtype=float)
            tiny = 1e-12 * np.max(k, axis=0, keepdims=True) if k.ndim else 0.0
            out = np.zeros_like(k)
            ok = k > np.maximum(tiny, 0.0)
            out[ok] = 1.0 / k[ok]
            return out

        if self.params.step_metric == "euclidean":
            return Metric(position=np.full_like(kappa, 1.0 / np.max(kappa)),
                          torque=np.full_like(k_u, 1.0 / np.max(k_u)) if k_u.size else k_u,
                          travel=1.0 / k_d if k_d > 0.0 else 0.0)
        return Metric(position=inverse(kappa), torque=inverse(k_u), travel=1.0 / k_d if k_d > 0.0 else 0.0)

    def apply(self, metric: Metric, g: np.ndarray) -> np.ndarray:
        """M g for g (m,) or a stack (m, r)."""
        gP, gU, gd = self.unpack(g)
        shape = (self.n, self.nq) + (1,) * (gP.ndim - 2)
        P = np.fft.ifft(np.fft.fft(gP, axis=0) * metric.position.reshape(shape), axis=0).real
        U = gU * metric.torque.reshape((self.n, self.nu) + (1,) * (gU.ndim - 2))
        parts = [P.reshape((self.n_p,) + g.shape[1:]), U.reshape((self.n_u,) + g.shape[1:])]
        if self.bx is not None:
            parts.append((metric.travel * gd)[None])
        return np.concatenate(parts)

    # -- corrections (5.24–5.27) ----------------------------------------------------------------
    def limit_rows(self, z: np.ndarray, ev: Ch5Evaluation, dz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows g(z + dz) < 0 (force rows linearised at z; positions exact, being linear in z):
        their gradients (r, m) and predicted values (r,)."""
        grads, values = [], []
        rows = ev.force_rows
        if rows.value.size:
            dQ, dV, _, dU = self.series(dz)
            pred = rows.value + self._rows_jvp(rows, dQ, dV, dU)
            for bound, sign in ((ev.forces_lo, 1.0), (ev.forces_hi, -1.0)):
                finite = np.isfinite(bound)
                gap = sign * (pred - np.where(finite, bound, 0.0))
                bad = np.nonzero(finite & (gap < 0.0))[0]
                if bad.size:
                    grads.append(sign * self.row_gradients(rows, bad))
                    values.append(gap[bad])
        Q = self.series(z + dz)[0]
        robot = self.robot
        for j in np.nonzero(np.isfinite(robot.lower) | np.isfinite(robot.upper))[0]:
            for bound, sign in ((robot.lower[j], 1.0), (robot.upper[j], -1.0)):
                if not np.isfinite(bound):
                    continue
                gap = sign * (Q[:, j] - bound)
                bad = np.nonzero(gap < 0.0)[0]
                if bad.size:
                    g = np.zeros((bad.size, self.m))
                    g[np.arange(bad.size), bad * self.nq + j] = sign
                    if j == self.bx:
                        g[:, -1] = sign * self.ramp[bad]
                    grads.append(g)
                    values.append(gap[bad])
        if self.bx is not None:
            d = float((z + dz)[-1])
            sign = 1.0 if self.travel == "forward" else -1.0
            if sign * d < 0.0:
                g = np.zeros((1, self.m))
                g[0, -1] = sign
                grads.append(g)
                values.append(np.array([sign * d]))
        if self.params.clearance:
            rows = self.dyn.clearance_rows(Q)
            bad = np.nonzero(rows.value < 0.0)[0]
            if bad.size:
                grads.append(self.row_gradients(rows, bad))
                values.append(rows.value[bad])
        if not grads:
            return np.zeros((0, self.m)), np.zeros(0)
        return np.vstack(grads), np.concatenate(values)

    def correct(self, z: np.ndarray, ev: Ch5Evaluation, dz: np.ndarray, metric: Metric) -> tuple[np.ndarray, int]:
        """(Δz, rows) lifting every violated row by ``correction_gain`` of its linearised violation
        along M ∇g, the rows solved together: (G M Gᵀ) δ = −gain g, Δz = M Gᵀ δ."""
        grads, values = self.limit_rows(z, ev, dz)
        if values.size == 0:
            return np.zeros_like(z), 0
        directions = self.apply(metric, grads.T)
        delta, *_ = np.linalg.lstsq(grads @ directions, -self.params.correction_gain * values, rcond=1e-12)
        return directions @ delta, int(values.size)

    def pull_back_torque(self, z: np.ndarray) -> np.ndarray:
        """5.26–5.27: u ← u − K_τ (u − u_max) above the limit (and below −u_max); K_τ = 1 clips."""
        P, U, d = self.unpack(z)
        bound = np.clip(U, -self.torque_limit, self.torque_limit)
        k = self.params.torque_gain
        return self.pack(P, bound if k == 1.0 else bound + (1.0 - k) * (U - bound), d)

    def record(self, it: int, z: np.ndarray, ev: Ch5Evaluation, step: float, corrections: int,
               t0: float) -> Ch5Iteration:
        return Ch5Iteration(iteration=it, cost=ev.cost, j_m=ev.j_m,
                            constraint_violation=float(np.max(np.abs(ev.eom))),
                            hold_error_m=ev.hold_error_m, min_normal_force_n=float(ev.normal_force_min),
                            max_abs_torque_nm=float(np.max(np.abs(self.unpack(z)[1]), initial=0.0)),
                            travel_m=float(self.unpack(z)[2]), step_length=step, corrections=corrections,
                            time_s=time.perf_counter() - t0)


def descend(p: Ch5Problem, callback: Callable[[Ch5Iteration], None] | None = None
            ) -> tuple[np.ndarray, list[Ch5Iteration], bool]:
    """The corrected gradient descent in the metric M from ``p.z0``: (z, per-iteration rows, converged)."""
    t0 = time.perf_counter()
    prm = p.params
    z = p.z0.copy()
    ev = p.evaluate(z)
    rows = [p.record(0, z, ev, 0.0, 0, t0)]
    if callback:
        callback(rows[0])

    def satisfied(e: Ch5Evaluation, zz: np.ndarray) -> bool:
        return (float(np.max(np.abs(e.eom))) <= prm.acceleration_tolerance
                and p.limit_rows(zz, e, np.zeros_like(zz))[1].size == 0)

    converged = satisfied(ev, z)
    for it in range(1, prm.iterations + 1):
        if converged:
            break
        metric = p.metric(ev)
        d = -p.apply(metric, ev.gradient)
        jd = p.jvp(ev, d)
        curvature = 2.0 * float(jd @ jd)
        t = prm.step_fraction * (-float(ev.gradient @ d) / curvature if curvature > 0.0 else 0.0)
        for attempt in range(prm.max_backtracks + 1):
            dz = t * d
            corr, count = p.correct(z, ev, dz, metric)
            z_new = p.pull_back_torque(z + dz + corr)
            ev_new = p.evaluate(z_new)
            if count > 0 or ev_new.cost <= ev.cost or attempt == prm.max_backtracks:
                break
            t *= 0.5
        decrease = ev.cost - ev_new.cost
        z, ev = z_new, ev_new
        rows.append(p.record(it, z, ev, t, count, t0))
        if callback:
            callback(rows[-1])
        converged = satisfied(ev, z) or (count == 0 and 0.0 <= decrease <= prm.cost_tolerance * max(ev.cost, 1e-300))
    return z, rows, converged


def _history(rows: list[Ch5Iteration]) -> dict:
    return {k: np.array([getattr(r, k) for r in rows], dtype=float) for k in Ch5Iteration.__dataclass_fields__}


def knot_series(p: Ch5Problem, z: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q, v, a, u) at the core grid's knots: trigonometric interpolation of P, D1 P, D2 P (the
    filters' own band-limited model) plus the travel's ramp; u linear between samples (periodic)."""
    g = p.cycle.problem.grid
    P, U, d = p.unpack(z)
    E = periodic_interpolation(p.n, p.period_s, g.t_s)
    q, v, a = E @ P, E @ (p.d1 @ P), E @ (p.d2 @ P)
    if p.bx is not None:
        q[:, p.bx] += d * g.t_s / p.period_s
        v[:, p.bx] += d / p.period_s
    u = knot_torques(p.cycle, U)
    return q, v, a, u


def solve_ch5(cycle: SampledCycle, params: Ch5Params, tracking: np.ndarray, human_switch_times_s,
              callback: Callable[[Ch5Iteration], None] | None = None) -> tuple[RobotTrajectory, KnotMotion]:
    """Thesis ch. 5 on a sampled cycle; the result's checks are the core's, recomputed."""
    p = Ch5Problem(cycle, params, tracking)
    z, rows, converged = descend(p, callback)
    q, v, a, u = knot_series(p, z)
    return knot_result(cycle, q, v, a, u, method=METHOD, converged=converged, iterations=len(rows) - 1,
                       history=_history(rows), human_switch_times_s=human_switch_times_s)
