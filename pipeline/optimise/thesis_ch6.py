"""Thesis ch. 6 ("thesis-ch6") on the core: the acceleration series as the design variable, for any
robot description and contact schedule.

Design variables (6.26–6.28), in this order in x (size nq + nv + n (nv + nu)):

    q_1 (nq) [m, rad], v_1 (nv) [m/s, rad/s], A coordinate-major a_{1..n, 1}, …, a_{1..n, nv}
    [m/s², rad/s²], U motor-major u_{1..n, 1}, … [N·m]

on n uniform samples of the cycle (``sampled_cycle``; Δt = T/n). Positions and velocities are
linear in x through the integration matrices (6.5–6.9, ``integration_matrices``; the default
"linear" scheme integrates piecewise-linear accelerations exactly): Q = LQ x, V = LV x, constant.

Cost J = J_m + J_c + J_h, each a mean over the samples:

- J_m = (w_m/n) Σ_k |a_k − â_k|² (5.21/6.29): the design accelerations against the robot's
  constrained forward dynamics â_k(q_k, v_k, u_k) in the mode of sample k (the source's contacts at
  that instant, the thesis' condition (a)); on a floating base this includes the base's rows.
- J_c: what each mode holds, as penalties (the thesis' J_c is the moonwalk's y_m = 0 loop term; on
  a floating base every hold needs one, since â keeps a held point's acceleration at zero but
  nothing else keeps its position): (w_p/n) Σ positions² of floor and loop holds and of a
  sticking point's displacement since the previous sample of its phase [m], plus (w_v/n) Σ (J_h v)²
  [m/s].
- J_h = (w_h/n) Σ_k Σ_j r_j (q_kj − q̂_kj)²: tracking of the motion joints, r_j the experiment's
  relative tracking weights (the largest 1). The thesis has none for the tap dancer; a weak term
  picks the minimiser of J_m nearest the source (0: the thesis' cost).

Periodicity (6.10–6.11): Σ a_ℓ = 0 and Σ v_ℓ = 0 per coordinate close the series on itself; for a
schedule that travels, the base's x rate sum is left free, so x advances by d = Δt Σ v_x per cycle
(the core's periodicity modulo travel). The rows are linear, C x = 0; the start is closed exactly
and every update is projected onto null(C) in the scaled metric (6.31–6.34), so C x stays at
round-off.

Update: steepest descent in scaled variables (one scale per group — q_1, v_1, each coordinate's
accelerations, each motor's torques — the inverse RMS column norm of the residual Jacobian at the
start), Δx = −t S P_z S ∇J, with t the Gauss–Newton Cauchy step times ``step_fraction``, halved
while the cost rises (``max_backtracks``). Corrections after each step (6.12–6.25), also projected:
every violated force row (normal force ≥ f_min, friction cone), joint limit and, with
``clearance``, every free contact point below the floor moves along its own gradient by the
fraction ``correction_gain`` of its linearised violation; torques are clipped to the motors'
limits (6.24–6.25, K_τ = ``torque_gain``).

Result: the closed series at the core grid's knots (the scheme's own interpolant: a linear, v
quadratic, q cubic; u linear, periodic), forces by least squares, checks recomputed
(``sampled_cycle.knot_result``). The motion satisfies the dynamics only in J_m's least-squares
sense and has no impacts (v is continuous through the switches): the checks report both.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated, Callable, Literal

import numpy as np
from pydantic import Field

from pipeline.dynamics.eom import mass_matrix
from pipeline.optimise.integration_matrices import SCHEMES, IntegrationMatrices, integration_matrices
from pipeline.optimise.motion_checks import KnotMotion
from pipeline.optimise.sampled_cycle import CycleDynamics, SampledCycle, SampleRows, knot_result, knot_torques
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, NonNegative, Positive, stage_params

METHOD = "thesis-ch6"


@stage_params("optimise.thesis_ch6")
class Ch6Params:
    """Settings of the ch. 6 gradient method (module docstring).

    Attributes:
        samples: n, samples per cycle; 0 takes the optimise stage's knot intervals N.
        weight_eom: w_m on |a − â|² [s⁴/m² or s⁴/rad²] (J is dimensionless).
        weight_tracking: w_h on the motion joints' squared deviations [1/rad²]: 1e3 makes a
            0.03 rad deviation cost about as much as a 1 rad/s² acceleration residual.
        weight_hold_position: w_p on held positions [1/m²]: 1e6 makes a 1 mm hold error cost as
            much as a 1 rad/s² residual.
        weight_hold_velocity: w_v on held velocities [s²/m²] (1e4: 1 cm/s as 1 rad/s²).
        iterations: gradient steps (one forward-dynamics pass with derivatives each).
        step_fraction: fraction of the Gauss–Newton Cauchy step taken, in (0, 1] (0.8 breaks
            steepest descent's two-step zigzag).
        max_backtracks: step halvings allowed when the cost goes up.
        correction_gain: fraction of the linearised force / limit violation removed per
            iteration (the thesis' δ_f, K_θ), in (0, 1].
        torque_gain: K_τ of 6.24–6.25, in (0, 1] (1 clips to the limit).
        step: "steepest" (the thesis' 6.32–6.34: steepest descent with the Cauchy step) or
            "gauss-newton" (the same residuals, projection and corrections, the step a damped
            Gauss–Newton one inside null(C); ``initial_damping`` its Levenberg–Marquardt term,
            ×10 on a rise, ÷3 on a decrease).
        eom_metric: W_m of J_m: "identity" (w_m I, the thesis' diagonal) or "mass" (w_m times the
            diagonal of the samples' mean mass matrix over its mean: a link's acceleration
            residual weighs by its inertia; the biped's 0.1 kg feet otherwise dominate J_m).
        clearance: also correct free contact points below the floor (off: the thesis' contact
            state enters only the dynamics).
        scheme: integration scheme, "linear" or "euler" (see ``integration_matrices``).
        cost_tolerance: stop (converged) when one step lowers J by less than this fraction.
    """

    samples: Annotated[int, Field(ge=0)] = 0
    weight_eom: Positive = 1.0
    weight_tracking: NonNegative = 1e3
    weight_hold_position: NonNegative = 1e6
    weight_hold_velocity: NonNegative = 1e4
    iterations: Count = 250
    step_fraction: Annotated[float, Field(gt=0, le=1)] = 0.8
    max_backtracks: Count = 4
    correction_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    torque_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    clearance: bool = False
    step: Literal["steepest", "gauss-newton"] = "steepest"
    eom_metric: Literal["identity", "mass"] = "identity"
    initial_damping: Positive = 1e-3
    scheme: Literal[SCHEMES] = "linear"
    cost_tolerance: NonNegative = 1e-10


@dataclass(frozen=True)
class Ch6Iteration:
    """One iteration (passed to the callback; the history holds the same fields as arrays).

    cost: J; constraint_violation: max |a − â| [m/s², rad/s²]; periodicity: max |C x| (the closure
    sums); hold_error_m: largest held-position residual [m]; step_length: t of the accepted step;
    corrections: rows corrected in the step that led here; min_normal_force_n [N];
    max_abs_torque_nm [N·m]; time_s since the start [s].
    """

    iteration: int
    cost: float
    constraint_violation: float
    periodicity: float
    hold_error_m: float
    step_length: float
    corrections: int
    min_normal_force_n: float
    max_abs_torque_nm: float
    time_s: float


@dataclass(frozen=True)
class Ch6Evaluation:
    """J and what the update needs at one x: residual R (J = R·R) and ∂R/∂x; the EoM residual
    (n, nv); the force rows (values, ∂/∂x or None, lo, hi); the largest hold error [m]."""

    cost: float
    residual: np.ndarray
    eom: np.ndarray
    forces: np.ndarray
    forces_lo: np.ndarray
    forces_hi: np.ndarray
    normal_force_min: float
    hold_error_m: float
    jacobian: np.ndarray | None = None
    forces_jacobian: np.ndarray | None = None

    @property
    def gradient(self) -> np.ndarray:
        return 2.0 * self.jacobian.T @ self.residual


class Ch6Problem:
    """The ch. 6 problem on a sampled cycle (module docstring), started from the cycle's motion."""

    def __init__(self, cycle: SampledCycle, params: Ch6Params, tracking: np.ndarray):
        self.cycle, self.params = cycle, params
        robot = cycle.problem.robot
        self.robot = robot
        self.nq, self.nv, self.nu, n = robot.nq, robot.nv, robot.nu, cycle.n
        self.n = n
        self.integ: IntegrationMatrices = integration_matrices(n, cycle.dt_s, params.scheme)
        self.dyn = CycleDynamics(cycle)
        self.motion_index = list(robot.motion_index)
        self.tracking = np.asarray(tracking, dtype=float)
        self.m = self.nq + self.nv + n * (self.nv + self.nu)
        self.a0 = self.nq + self.nv
        self.u0 = self.a0 + n * self.nv
        # the constant linear maps x → Q (n, nq, m), V (n, nv, m), A, U
        m, integ = self.m, self.integ
        LQ, LV = np.zeros((n, self.nq, m)), np.zeros((n, self.nv, m))
        for j in range(self.nv):
            LQ[:, j, j] = 1.0
            LQ[:, j, self.nq + j] = integ.ramp
            LQ[:, j, self.a0 + j * n:self.a0 + (j + 1) * n] = integ.P.T
            LV[:, j, self.nq + j] = 1.0
            LV[:, j, self.a0 + j * n:self.a0 + (j + 1) * n] = integ.V.T
        self.LQ, self.LV = LQ, LV
        # closure rows C (Σ a_j, Σ v_j per coordinate; a travelling base's Σ v_x left free)
        blocks = integ.closure_rows()
        base_x = robot.base_index[0] if robot.base_index else None
        rows = []
        for j in range(self.nv):
            cols = [self.nq + j] + list(range(self.a0 + j * n, self.a0 + (j + 1) * n))
            for r in (0, 1):
                if r == 1 and j == base_x and cycle.problem.travel != "none":
                    continue
                row = np.zeros(m)
                row[cols] = blocks[r, 1:]
                rows.append(row)
        self.closure = np.array(rows)
        self.torque_limit = np.asarray(cycle.problem.limits.torque_limit_nm, dtype=float)
        if params.eom_metric == "mass":
            data = robot.new_data()
            diag = np.mean([np.diag(mass_matrix(robot, data, q)) for q in cycle.q], axis=0)
            self.eom_metric = diag / diag.mean()
        else:
            self.eom_metric = np.ones(self.nv)
        self.scale = np.ones(m)
        self._null = None
        self.x0 = self._closed_start()
        norms = np.linalg.norm(self.evaluate(self.x0).jacobian, axis=0)
        groups = ([slice(0, self.nq), slice(self.nq, self.a0)]
                  + [slice(self.a0 + j * n, self.a0 + (j + 1) * n) for j in range(self.nv)]
                  + [slice(self.u0 + i * n, self.u0 + (i + 1) * n) for i in range(self.nu)])
        for g in groups:
            rms = float(np.sqrt(np.mean(norms[g] ** 2)))
            self.scale[g] = 1.0 / rms if rms > 0.0 else 1.0

    # -- layout ---------------------------------------------------------------------------------
    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_1 (nq,), v_1 (nv,), A (n, nv), U (n, nu)) of x."""
        n = self.n
        return (x[:self.nq], x[self.nq:self.a0], x[self.a0:self.u0].reshape(self.nv, n).T,
                x[self.u0:].reshape(self.nu, n).T)

    def pack(self, q1, v1, A, U) -> np.ndarray:
        return np.concatenate([q1, v1, np.asarray(A).T.reshape(-1), np.asarray(U).T.reshape(-1)])

    def motion(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Q, V, A, U) at the samples."""
        q1, v1, A, U = self.unpack(x)
        Q, V = self.integ.integrate(q1, v1, A)
        return Q, V, A, U

    def _closed_start(self) -> np.ndarray:
        """The cycle's motion closed: a ← a − mean a, then v_1 solving each Σ v row left in C."""
        c = self.cycle
        A = c.a - c.a.mean(axis=0)
        v1 = c.v[0].copy()
        rates = self.integ.V.sum(axis=1) @ A                     # Σ_k (A V)_k per coordinate
        base_x = self.robot.base_index[0] if self.robot.base_index else None
        for j in range(self.nv):
            if not (j == base_x and c.problem.travel != "none"):
                v1[j] = -rates[j] / self.n
        U = np.clip(c.u, -self.torque_limit, self.torque_limit)
        return self.pack(c.q[0], v1, A, U)

    # -- chaining rows of samples onto x --------------------------------------------------------
    def chain(self, rows: SampleRows) -> np.ndarray:
        """(r, m) ∂rows/∂x."""
        out = np.zeros((rows.value.shape[0], self.m))
        if rows.dq is not None:
            out += np.einsum("rj,rjm->rm", rows.dq, self.LQ[rows.k])
        if rows.dv is not None:
            out += np.einsum("rj,rjm->rm", rows.dv, self.LV[rows.k])
        if rows.du is not None:
            for i in range(self.nu):
                out[np.arange(out.shape[0]), self.u0 + i * self.n + rows.k] += rows.du[:, i]
        if rows.k_prev is not None:
            has = rows.k_prev >= 0
            if has.any():
                out[has] += np.einsum("rj,rjm->rm", rows.dq_prev[has], self.LQ[rows.k_prev[has]])
        return out

    # -- cost -----------------------------------------------------------------------------------
    def evaluate(self, x: np.ndarray, derivatives: bool = True) -> Ch6Evaluation:
        p, n = self.params, self.n
        Q, V, A, U = self.motion(x)
        steps = self.dyn.forward(Q, V, U, derivatives)
        a_hat = np.array([s.a for s in steps])
        eom = A - a_hat
        pos, vel = self.dyn.hold_rows(Q, V)
        forces, lo, hi = self.dyn.force_rows(steps)
        ref = self.cycle.reference
        w_p, w_v = (np.sqrt(w / n) for w in (p.weight_hold_position, p.weight_hold_velocity))
        w_m = np.sqrt(p.weight_eom * self.eom_metric / n)
        w_h = np.sqrt(p.weight_tracking * self.tracking / n)
        track = (Q[:, self.motion_index] - ref) * w_h
        residual = np.concatenate([(eom * w_m).T.reshape(-1), w_p * pos.value, w_v * vel.value,
                                   track.T.reshape(-1)])
        normal = [float(v) for v, lo_ in zip(forces.value, lo) if lo_ > 0.0]
        common = dict(cost=float(residual @ residual), residual=residual, eom=eom, forces=forces.value,
                      forces_lo=lo, forces_hi=hi, normal_force_min=min(normal, default=np.inf),
                      hold_error_m=float(np.max(np.abs(pos.value), initial=0.0)))
        if not derivatives:
            return Ch6Evaluation(**common)
        # ∂(a_k − â_k)/∂x: the A selection minus â's derivatives chained through LQ, LV, U
        dq = np.array([s.da[0] for s in steps])                  # (n, nv, nq)
        dv = np.array([s.da[1] for s in steps])
        du = np.array([s.da[2] for s in steps])                  # (n, nv, nu)
        d_eom = -(np.einsum("kij,kjm->kim", dq, self.LQ) + np.einsum("kij,kjm->kim", dv, self.LV))
        ks = np.arange(n)
        for i in range(self.nv):
            d_eom[ks, i, self.a0 + i * n + ks] += 1.0
        for j in range(self.nu):
            d_eom[ks, :, self.u0 + j * n + ks] -= du[:, :, j]
        d_eom = np.transpose(d_eom, (1, 0, 2)).reshape(n * self.nv, self.m)   # coordinate-major rows
        d_track = np.transpose(self.LQ[:, self.motion_index, :] * w_h[None, :, None], (1, 0, 2)
                               ).reshape(-1, self.m)
        jac = np.vstack([np.repeat(w_m, n)[:, None] * d_eom, w_p * self.chain(pos), w_v * self.chain(vel), d_track])
        return Ch6Evaluation(**common, jacobian=jac, forces_jacobian=self.chain(forces))

    # -- the null-space projection (6.31–6.34) --------------------------------------------------
    def project(self, dx: np.ndarray) -> np.ndarray:
        """dx − S² Cᵀ (C S² Cᵀ)⁻¹ C dx: the part of dx in null(C), S-orthogonally ((m,) or (m, r))."""
        u = np.asarray(dx, dtype=float).reshape(self.m, -1)
        s2c = (self.scale ** 2)[:, None] * self.closure.T
        u = u - s2c @ np.linalg.solve(self.closure @ s2c, self.closure @ u)
        return u.reshape(np.shape(dx))

    def null_space_step(self, v: np.ndarray) -> np.ndarray:
        """S P_z S v: the update along a gradient v in the scaled metric, with C (S P_z S v) = 0."""
        v = np.asarray(v, dtype=float)
        return self.project((self.scale ** 2).reshape((-1,) + (1,) * (v.ndim - 1)) * v)

    def gauss_newton_step(self, ev: Ch6Evaluation, damping: float) -> np.ndarray:
        """The damped Gauss–Newton step inside null(C), in the scaled variables:
        dx = S N dz with dz minimising |R + J_R S N dz|² + damping |dz|² (N: an orthonormal basis
        of null(C S))."""
        if self._null is None:
            _, sv, vt = np.linalg.svd(self.closure * self.scale[None, :])
            self._null = vt[int(np.sum(sv > 1e-12 * sv[0])):].T
        B = (ev.jacobian * self.scale[None, :]) @ self._null
        dz = np.linalg.solve(B.T @ B + damping * np.eye(B.shape[1]), -B.T @ ev.residual)
        return self.scale * (self._null @ dz)

    # -- corrections (6.12–6.25) ----------------------------------------------------------------
    def limit_rows(self, x: np.ndarray, ev: Ch6Evaluation, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows g(x + dx) < 0 (linearised at x): force rows, joint limits, optionally clearance;
        their gradients (r, m) and predicted values (r,)."""
        grads, values = [], []
        F, dF = ev.forces, ev.forces_jacobian
        if F.size:
            pred = F + dF @ dx
            low, high = np.isfinite(ev.forces_lo), np.isfinite(ev.forces_hi)
            grads += [dF[low], -dF[high]]
            values += [pred[low] - ev.forces_lo[low], ev.forces_hi[high] - pred[high]]
        Q = self.motion(x + dx)[0]                               # exact: Q is linear in x
        robot = self.robot
        for j in np.nonzero(np.isfinite(robot.lower))[0]:
            grads += [self.LQ[:, j, :], -self.LQ[:, j, :]]
            values += [Q[:, j] - robot.lower[j], robot.upper[j] - Q[:, j]]
        if self.params.clearance:
            rows = self.dyn.clearance_rows(Q)
            if rows.value.size:
                grads.append(self.chain(rows))
                values.append(rows.value)
        if not grads:
            return np.zeros((0, self.m)), np.zeros(0)
        grads, values = np.vstack(grads), np.concatenate(values)
        bad = values < 0.0
        return grads[bad], values[bad]

    def correct(self, x: np.ndarray, ev: Ch6Evaluation, dx: np.ndarray) -> tuple[np.ndarray, int]:
        grads, values = self.limit_rows(x, ev, dx)
        if values.size == 0:
            return np.zeros_like(x), 0
        directions = self.null_space_step(grads.T)
        delta, *_ = np.linalg.lstsq(grads @ directions, -self.params.correction_gain * values, rcond=1e-12)
        return directions @ delta, int(values.size)

    def clip_torque(self, x: np.ndarray) -> np.ndarray:
        q1, v1, A, U = self.unpack(x)
        bound = np.clip(U, -self.torque_limit, self.torque_limit)
        k = self.params.torque_gain
        return self.pack(q1, v1, A, bound if k == 1.0 else U - k * (U - bound))

    def record(self, it: int, x: np.ndarray, ev: Ch6Evaluation, step: float, corrections: int,
               t0: float) -> Ch6Iteration:
        return Ch6Iteration(iteration=it, cost=ev.cost, constraint_violation=float(np.max(np.abs(ev.eom))),
                            periodicity=float(np.max(np.abs(self.closure @ x))),
                            hold_error_m=ev.hold_error_m, step_length=step, corrections=corrections,
                            min_normal_force_n=float(ev.normal_force_min),
                            max_abs_torque_nm=float(np.max(np.abs(self.unpack(x)[3]))),
                            time_s=time.perf_counter() - t0)


def descend(p: Ch6Problem, callback: Callable[[Ch6Iteration], None] | None = None
            ) -> tuple[np.ndarray, list[Ch6Iteration], bool]:
    """The projected, corrected gradient descent from ``p.x0``: (x, per-iteration rows, converged)."""
    t0 = time.perf_counter()
    x = p.x0.copy()
    ev = p.evaluate(x)
    rows = [p.record(0, x, ev, 0.0, 0, t0)]
    if callback:
        callback(rows[0])
    converged = False
    damping = p.params.initial_damping
    for it in range(1, p.params.iterations + 1):
        grad = ev.gradient
        if p.params.step == "gauss-newton":
            d = p.gauss_newton_step(ev, damping)
            t = 1.0
        else:
            d = -p.null_space_step(grad)
            jd = ev.jacobian @ d
            curvature = 2.0 * float(jd @ jd)
            t = p.params.step_fraction * (-float(grad @ d) / curvature if curvature > 0.0 else 0.0)
        for attempt in range(p.params.max_backtracks + 1):
            if p.params.step == "gauss-newton" and attempt > 0:
                damping *= 10.0
                d, t = p.gauss_newton_step(ev, damping), 1.0
            dx = t * d
            corr, count = p.correct(x, ev, dx)
            # the sum projected once more: corrections solved from near-singular systems would
            # otherwise carry their round-off into C x
            x_new = p.clip_torque(x + p.project(dx + corr))
            ev_new = p.evaluate(x_new)
            if count > 0 or ev_new.cost <= ev.cost or attempt == p.params.max_backtracks:
                break
            t *= 0.5
        decrease = ev.cost - ev_new.cost
        if decrease > 0.0:
            damping = max(damping / 3.0, 1e-12)
        x, ev = x_new, ev_new
        rows.append(p.record(it, x, ev, t, count, t0))
        if callback:
            callback(rows[-1])
        if count == 0 and 0.0 <= decrease <= p.params.cost_tolerance * max(ev.cost, 1e-300):
            converged = True
            break
    return x, rows, converged


def _history(rows: list[Ch6Iteration]) -> dict:
    return {k: np.array([getattr(r, k) for r in rows], dtype=float) for k in Ch6Iteration.__dataclass_fields__}


def knot_series(p: Ch6Problem, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q, v, a, u) at the core grid's knots: the scheme's interpolant, the torque linear between
    samples (periodic); the cycle's last knot one travel d further along the base's x."""
    g = p.cycle.problem.grid
    period = p.n * p.integ.dt_s
    q1, v1, A, U = p.unpack(x)
    q, v, a = p.integ.evaluate(q1, v1, A, g.t_s)
    u = knot_torques(p.cycle, U)
    robot = p.robot
    if robot.base_index:
        bx = robot.base_index[0]
        V = p.motion(x)[1]
        travel = p.integ.dt_s * float(V[:, bx].sum()) + (0.5 if p.integ.scheme == "linear" else 0.0) \
            * p.integ.dt_s ** 2 * float(A[:, bx].sum())
        q[g.t_s >= period - 1e-12, bx] += travel
    return q, v, a, u


def solve_ch6(cycle: SampledCycle, params: Ch6Params, tracking: np.ndarray, human_switch_times_s,
              callback: Callable[[Ch6Iteration], None] | None = None) -> tuple[RobotTrajectory, KnotMotion]:
    """Thesis ch. 6 on a sampled cycle; the result's checks are the core's, recomputed."""
    p = Ch6Problem(cycle, params, tracking)
    x, rows, converged = descend(p, callback)
    q, v, a, u = knot_series(p, x)
    return knot_result(cycle, q, v, a, u, method=METHOD, converged=converged, iterations=len(rows) - 1,
                       history=_history(rows), human_switch_times_s=human_switch_times_s)
