"""Thesis ch. 6 ("thesis-ch6"): the acceleration series as the design variable, by gradient descent.

Design variables (6.26–6.28), in this order in x (size 4 + 3n):

    θ_1 (2) [rad], θ̇_1 (2) [rad/s], θ̈ joint-major θ̈_{1,1..n}, θ̈_{2,1..n} [rad/s²], τ_1..n [N·m]

on the human's uniform samples (n = ``HumanMotion.t_s.size``, Δt = period / n). Angles and rates are
linear in x through the integration matrices (6.5–6.9, ``integration_matrices``; the default
"linear" scheme integrates piecewise-linear accelerations exactly).

Cost J = J_m + J_h, both means over the samples:

- J_m = (1/n) Σ_k (θ̈_k − θ̈̂_k)ᵀ W_m (θ̈_k − θ̈̂_k) (5.21/6.29): the design accelerations against the
  robot's constrained forward dynamics θ̈̂_k = ``stance.forward`` (θ_k, θ̇_k, τ_k) with the stance foot
  of the *human's* contact state at sample k (condition (a): right foot where the human's θ1 > 0).
  The thesis prints θ̈̂ = M⁻¹(C + K − τ) (5.22); the forward dynamics is M⁻¹(τ − C − K) (the sign
  here comes from Pinocchio, not from the thesis' formula).
- J_h = (1/n) Σ_k Σ_i w_h,i (θ_{k,i} − θʰ_{k,i})²: tracking of the human's angles. The thesis has
  no such term for the tap-dance robot (its J is J_m alone, J_c being the moonwalk's closed-loop
  term): there the human enters only as the starting point and the contact schedule. J_m alone
  has a whole family of minimisers (one input, two equations, three unknowns per sample); a weak
  explicit term picks the one nearest the human instead of leaving it to where the descent stops
  (``Ch6Params.weight_tracking``; 0 gives the thesis' cost).

Periodicity (6.10–6.11): Σ θ̈_ℓ = 0 and Σ θ̇_ℓ = 0 per joint are exactly the conditions for the
integrated series to close on itself (θ̇_{n+1} = θ̇_1, θ_{n+1} = θ_1; derivation in
``integration_matrices``). They are linear in x: C x = 0 with C (4 × (4 + 3n)). The start is closed
exactly (θ̈ ← θ̈ − mean θ̈, then θ̇_1 solves the rate sum) and every update — gradient step and
corrections alike — is projected onto the null space of C (6.31–6.34), so C x stays at round-off.

Update (6.32–6.34), steepest descent in scaled variables x = S z. S is diagonal and fixed, one
value per group (θ_1, θ̇_1, θ̈ of each joint, τ): the inverse RMS column norm of the residual
Jacobian at the start. Unscaled, the groups differ by orders of magnitude in units and
sensitivity and one step length cannot serve them all (60 full Cauchy steps on the walk: J 28.95
unscaled, 7.98 with a per-column scale — which over-weights the early samples' accelerations,
whose effect the causal integration carries over the whole rest of the cycle — 3.11 per group).
With N_z an orthonormal basis of null(C S), the thesis' basis is (∂C/∂Θ_set)^⊥ = S N_z and

    Δx = −t S N_z N_zᵀ S ∇J = −t S P_z S ∇J,    P_z = I − (CS)ᵀ((CS)(CS)ᵀ)⁻¹ CS.

The step t minimises the Gauss–Newton model of J along that direction (the Cauchy step,
t = −∇J·d / (2 |J_R d|²) for d = −S P_z S ∇J and J = |R|²), times ``step_fraction``: it needs no
tuning across robots and weights and costs no extra evaluation; if the cost still goes up (the
dynamics are nonlinear) the step is halved, up to ``max_backtracks`` times.

Corrections after each step (6.12–6.25), each also projected onto null(C) (and the summed update
once more, which removes the round-off the correction's small linear solve would leave in C x):
- floor force λ_n ≥ F_min (6.12–6.19) and the angle limits (6.20–6.23: the head joint range and,
  optionally, ``Ch6Params.stance_sign``, the stance side's sign of θ1 — the swing foot above the
  floor, the robot's switches inside the human's sample intervals): every violated row moves along
  its own gradient, with the coefficients δ chosen jointly so that the linearised violation is
  removed by the fraction ``correction_gain`` (the thesis leaves δ_f, K_θ as small constants);
- torque limits (6.24–6.25): τ ← τ − K_τ (τ − τ_max) with K_τ = ``torque_gain`` (1: clipping; τ is
  not in C, so the projection leaves it alone and |τ| ≤ τ_max holds exactly).

Result: the closed series is evaluated at the orbit grid's knot times with the scheme's own
interpolant (θ̈ linear between samples, θ̇ quadratic, θ cubic), the torque interpolated linearly,
and handed to ``orbit.trajectory_from_motion``. The motion satisfies the dynamics only in the
least-squares sense of J_m, and has no impacts (θ̇ is continuous through the switches): the checks
report both (``eom_residual_max``, ``periodicity_error`` after the impact map) as they are.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Annotated, Callable, Literal

import numpy as np
from pydantic import Field

from pipeline.errors import ParamError
from pipeline.mocap.motion import HumanMotion
from pipeline.optimise.integration_matrices import SCHEMES, IntegrationMatrices, integration_matrices
from pipeline.optimise.orbit import OrbitProblem, trajectory_from_motion
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, NonNegative, Positive, stage_params
from pipeline.robots import stance
from pipeline.robots.inverse_dynamics import least_squares_inverse_dynamics
from pipeline.robots.model import RobotModel

METHOD = "thesis-ch6"


@stage_params("optimise.thesis_ch6")
class Ch6Params:
    """Settings of the ch. 6 gradient method.

    Attributes:
        weight_eom: W_m diagonal for the (θ̈1, θ̈2) residuals [s⁴/rad²] (J is dimensionless).
        weight_tracking: w_h for the (θ1, θ2) deviations from the human [1/rad²]: 1e3 makes a
            0.03 rad deviation cost about as much as a 1 rad/s² acceleration residual. 0 is the
            thesis' cost.
        iterations: gradient steps (one forward-dynamics pass with derivatives each, ≈ 0.15 s at
            n = 200: the default runs in about 40 s on the walk).
        step_fraction: fraction of the Gauss–Newton Cauchy step taken, in (0, 1]. 0.8 breaks the
            two-step zigzag of steepest descent with an exact line search (on the walk, J after
            100 iterations: 1.48 at 0.8, 2.44 at 1.0, 1.82 at 0.5).
        max_backtracks: step halvings allowed when the cost goes up.
        correction_gain: fraction of the linearised floor-force / angle violation removed per
            iteration (the thesis' δ_f, K_θ), in (0, 1].
        torque_gain: K_τ of 6.24–6.25, in (0, 1] (1 clips to the limit).
        min_normal_force_n: F_min [N]; None takes the problem's limit.
        stance_sign: also correct θ1 to the stance side's sign (≥ 0 in right stance, ≤ 0 in left)
            at every sample. Off by default, as in the thesis (the contact state enters only the
            dynamics): on the walk it fights the descent (250 iterations: J 22.0 and max EOM
            residual 10 rad/s² with it, 1.23 and 0.66 rad/s² without; the swing foot then dips
            at most 0.34 mm below the floor near the switches).
        scheme: integration scheme, "linear" or "euler" (see ``integration_matrices``).
        cost_tolerance: stop (converged) when one step lowers J by less than this fraction.
    """

    weight_eom: tuple[Positive, Positive] = (1.0, 1.0)
    weight_tracking: tuple[NonNegative, NonNegative] = (1e3, 1e2)
    iterations: Count = 250
    step_fraction: Annotated[float, Field(gt=0, le=1)] = 0.8
    max_backtracks: Count = 4
    correction_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    torque_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    min_normal_force_n: float | None = None
    stance_sign: bool = False
    scheme: Literal[SCHEMES] = "linear"
    cost_tolerance: NonNegative = 1e-10


@dataclass(frozen=True)
class Ch6Iteration:
    """One iteration (passed to the callback; the history holds the same fields as arrays).

    cost: J at the iterate; constraint_violation: max |θ̈ − θ̈̂| [rad/s²]; periodicity: max |Σθ̈|
    [rad/s²], |Σθ̇| [rad/s] over both joints; step_length: t of the accepted step; corrections:
    violated force/angle rows corrected in the step that led here; min_normal_force_n: min λ_n of
    the forward dynamics [N]; max_abs_torque_nm [N·m]; time_s since the start [s].
    """

    iteration: int
    cost: float
    constraint_violation: float
    periodicity: float
    periodicity_theta_ddot: float
    periodicity_theta_dot: float
    step_length: float
    corrections: int
    min_normal_force_n: float
    max_abs_torque_nm: float
    time_s: float


@dataclass(frozen=True)
class Ch6Evaluation:
    """J and what the update needs at one x (n samples, m = 4 + 3n variables).

    residual: (4n,) R with J = R·R (EOM rows then tracking rows, weights folded in);
    jacobian: (4n, m) ∂R/∂x; eom: (n, 2) θ̈ − θ̈̂ [rad/s²]; normal_force: (n,) λ_n [N] and
    normal_force_jacobian: (n, m) ∂λ_n/∂x (None without derivatives).
    """

    cost: float
    residual: np.ndarray
    eom: np.ndarray
    normal_force: np.ndarray
    jacobian: np.ndarray | None = None
    normal_force_jacobian: np.ndarray | None = None

    @property
    def gradient(self) -> np.ndarray:
        return 2.0 * self.jacobian.T @ self.residual


@dataclass(frozen=True)
class Ch6Problem:
    """The ch. 6 problem on the human's samples, before anything is solved.

    Attributes:
        robot: the robot; orbit: the orbit problem (grid, limits) the result is reported on.
        params: the settings; integ: integration matrices (n samples, Δt [s]).
        sides: (n,) stance at each sample (sign of the human's θ1).
        t_s: (n,) sample times [s]; human_theta: (n, 2) human angles there [rad].
        closure: (4, m) C: rows Σθ̈ and Σθ̇ of joint 1, then of joint 2 (C x = 0 ⇔ closed cycle).
        scale: (m,) S, the fixed variable scaling of the descent.
        x0: (m,) the closed start (human accelerations and initial state, inverse-dynamics τ).
        min_normal_force_n, torque_limit_nm, head_limits_rad: the limits the corrections use.
    """

    robot: RobotModel
    orbit: OrbitProblem
    params: Ch6Params
    integ: IntegrationMatrices
    sides: np.ndarray
    t_s: np.ndarray
    human_theta: np.ndarray
    closure: np.ndarray
    scale: np.ndarray
    x0: np.ndarray
    min_normal_force_n: float
    torque_limit_nm: float
    head_limits_rad: tuple

    @property
    def n(self) -> int:
        return self.integ.n

    # -- layout -------------------------------------------------------------------------------
    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(θ_1 (2,), θ̇_1 (2,), Θ̈ (n, 2), τ (n,)) views of x."""
        n = self.n
        return x[0:2], x[2:4], x[4:4 + 2 * n].reshape(2, n).T, x[4 + 2 * n:]

    def motion(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Θ, Θ̇, Θ̈) each (n, 2) and τ (n,) at the samples."""
        th1, thd1, thdd, tau = self.unpack(x)
        theta, theta_dot = self.integ.integrate(th1, thd1, thdd)
        return theta, theta_dot, thdd, tau

    def closure_error(self, x: np.ndarray) -> np.ndarray:
        """(2, 2): [[Σθ̈1, Σθ̈2], [Σθ̇1, Σθ̇2]] (rows as in ``IntegrationMatrices.closure_error``)."""
        return (self.closure @ x).reshape(2, 2).T

    # -- the linear maps x → Θ, x → Θ̇ (per joint j: columns of θ_1,j, θ̇_1,j, θ̈_j) -----------
    def _columns(self, j: int) -> tuple[int, int, slice]:
        n = self.n
        return j, 2 + j, slice(4 + j * n, 4 + (j + 1) * n)

    def angle_jacobian(self, joint: int) -> np.ndarray:
        """(n, m) ∂θ_{k,joint}/∂x (exact: θ is linear in x)."""
        out = np.zeros((self.n, self.closure.shape[1]))
        c0, c1, block = self._columns(joint)
        out[:, c0] = 1.0
        out[:, c1] = self.integ.ramp
        out[:, block] = self.integ.P.T
        return out

    # -- cost -----------------------------------------------------------------------------------
    def evaluate(self, x: np.ndarray, derivatives: bool = True) -> Ch6Evaluation:
        """J, R, the EOM residual and λ_n at x; with ``derivatives`` also ∂R/∂x and ∂λ_n/∂x from
        ``stance.forward``'s derivatives and the chain rule through F1, F2 (V, P)."""
        robot, n, m = self.robot, self.n, x.size
        theta, theta_dot, thdd, tau = self.motion(x)
        data = robot.new_data()
        fwd_acc = np.zeros((n, 2))
        lam_n = np.zeros(n)
        d_th = np.zeros((n, 4, 2))
        d_thd = np.zeros((n, 4, 2))
        d_tau = np.zeros((n, 4))
        for k in range(n):
            f = stance.forward(robot, data, int(self.sides[k]), theta[k], theta_dot[k], float(tau[k]),
                               derivatives=derivatives)
            fwd_acc[k], lam_n[k] = f.theta_ddot, f.lam[1]
            if derivatives:
                d_th[k], d_thd[k], d_tau[k] = f.d_theta, f.d_theta_dot, f.d_tau
        eom = thdd - fwd_acc
        w_m = np.sqrt(np.asarray(self.params.weight_eom) / n)
        w_h = np.sqrt(np.asarray(self.params.weight_tracking) / n)
        residual = np.concatenate([(eom * w_m).T.reshape(-1),
                                   ((theta - self.human_theta) * w_h).T.reshape(-1)])
        cost = float(residual @ residual)
        if not derivatives:
            return Ch6Evaluation(cost=cost, residual=residual, eom=eom, normal_force=lam_n)
        integ = self.integ
        jac = np.zeros((4 * n, m))
        dlam = np.zeros((n, m))
        tau_cols = slice(4 + 2 * n, 4 + 3 * n)
        eye = np.eye(n)

        def through_motion(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """∂y_k/∂(θ_1,j, θ̇_1,j, θ̈_j) for y_k with ∂y_k/∂θ_k,j = a_k, ∂y_k/∂θ̇_k,j = b_k."""
            return a, a * integ.ramp + b, a[:, None] * integ.P.T + b[:, None] * integ.V.T

        for i in range(2):
            rows = slice(i * n, (i + 1) * n)
            for j in range(2):
                c0, c1, block = self._columns(j)
                col0, col1, blk = through_motion(-d_th[:, i, j], -d_thd[:, i, j])
                jac[rows, c0], jac[rows, c1] = col0, col1
                jac[rows, block] = blk + (eye if i == j else 0.0)
            jac[rows, tau_cols] = np.diag(-d_tau[:, i])
            jac[rows] *= w_m[i]
            jac[2 * n + i * n: 2 * n + (i + 1) * n] = w_h[i] * self.angle_jacobian(i)
        for j in range(2):
            c0, c1, block = self._columns(j)
            col0, col1, blk = through_motion(d_th[:, 3, j], d_thd[:, 3, j])
            dlam[:, c0], dlam[:, c1], dlam[:, block] = col0, col1, blk
        dlam[:, tau_cols] = np.diag(d_tau[:, 3])
        return Ch6Evaluation(cost=cost, residual=residual, eom=eom, normal_force=lam_n,
                             jacobian=jac, normal_force_jacobian=dlam)

    # -- the null-space projection (6.31–6.34) --------------------------------------------------
    def project(self, dx: np.ndarray) -> np.ndarray:
        """dx − S² Cᵀ (C S² Cᵀ)⁻¹ C dx: the update's part in null(C), S-orthogonally (S P_z S⁻¹ dx).

        ``dx`` may be (m,) or (m, r) (columns projected separately).
        """
        u = np.asarray(dx, dtype=float).reshape(self.scale.size, -1)
        s2c = (self.scale ** 2)[:, None] * self.closure.T     # (m, 4)
        u = u - s2c @ np.linalg.solve(self.closure @ s2c, self.closure @ u)
        return u.reshape(np.shape(dx))

    def null_space_step(self, v: np.ndarray) -> np.ndarray:
        """S P_z S v (6.31–6.34 with the basis S N_z): the update along a gradient v in the scaled
        metric, with C (S P_z S v) = 0. ``v`` may be (m,) or (m, r)."""
        v = np.asarray(v, dtype=float)
        return self.project((self.scale ** 2).reshape((-1,) + (1,) * (v.ndim - 1)) * v)


def _close(integ: IntegrationMatrices, theta_dot_1: np.ndarray,
           theta_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closed start: θ̈ ← θ̈ − mean θ̈ (Σθ̈ = 0), then θ̇_1 such that Σθ̇ = 0 (the only
    variable of that row not already fixed, coefficient n)."""
    thdd = theta_ddot - theta_ddot.mean(axis=0)
    rates = integ.V.sum(axis=1) @ thdd                      # Σ_k (Θ̈ V)_k per joint
    return -rates / integ.n, thdd


def _groups(n: int) -> tuple[slice, ...]:
    """Variable groups sharing one scale: θ_1, θ̇_1, θ̈ of joint 1, of joint 2, τ."""
    return (slice(0, 2), slice(2, 4), slice(4, 4 + n), slice(4 + n, 4 + 2 * n), slice(4 + 2 * n, 4 + 3 * n))


def build_ch6(problem: OrbitProblem, human: HumanMotion, params: Ch6Params = Ch6Params()) -> Ch6Problem:
    """The ch. 6 problem on the human's n uniform samples, started from the human."""
    robot, n = problem.robot, int(human.t_s.size)
    dt = human.period_s / n
    if not np.allclose(np.diff(human.t_s), dt, rtol=1e-9, atol=1e-12):
        raise ParamError(f"the human's samples are not uniform over the period ({n} samples, "
                         f"Δt = {dt:.6g} s expected)")
    integ = integration_matrices(n, dt, params.scheme)
    sides = np.where(human.theta_rad[:, 0] > 0.0, 1, -1).astype(np.int8)
    blocks = integ.closure_rows()                           # (2, 2 + n) for one joint
    m = 4 + 3 * n
    closure = np.zeros((4, m))
    for j in range(2):
        cols = [j, 2 + j] + list(range(4 + j * n, 4 + (j + 1) * n))
        closure[2 * j:2 * j + 2, cols] = blocks
    # start: human accelerations and initial state, robot least-squares inverse dynamics
    thd1, thdd = _close(integ, human.theta_dot_rad_s[0], human.theta_ddot_rad_s2)
    tau0 = least_squares_inverse_dynamics(robot, sides, human.theta_rad, human.theta_dot_rad_s,
                                          human.theta_ddot_rad_s2).tau_nm
    tau_max = float(problem.limits.torque_limit_nm)
    x0 = np.concatenate([human.theta_rad[0], thd1, thdd.T.reshape(-1), np.clip(tau0, -tau_max, tau_max)])
    f_min = (problem.limits.min_normal_force_n if params.min_normal_force_n is None
             else params.min_normal_force_n)
    proto = Ch6Problem(robot=robot, orbit=problem, params=params, integ=integ, sides=sides,
                       t_s=np.asarray(human.t_s, dtype=float), human_theta=human.theta_rad.copy(),
                       closure=closure, scale=np.ones(m), x0=x0, min_normal_force_n=float(f_min),
                       torque_limit_nm=tau_max, head_limits_rad=tuple(problem.limits.head_limits_rad))
    norms = np.linalg.norm(proto.evaluate(x0).jacobian, axis=0)
    scale = np.ones(m)
    for group in _groups(n):
        rms = float(np.sqrt(np.mean(norms[group] ** 2)))
        scale[group] = 1.0 / rms if rms > 0.0 else 1.0
    return replace(proto, scale=scale)


def _limit_rows(p: Ch6Problem, x: np.ndarray, ev: Ch6Evaluation, dx: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Violated rows g(x + dx) < 0 (linearised at x) of λ_n − F_min ≥ 0, the head range and the
    stance sign of θ1: their gradients (r, m) and predicted values (r,)."""
    grads, values = [ev.normal_force_jacobian], [ev.normal_force + ev.normal_force_jacobian @ dx
                                                 - p.min_normal_force_n]
    theta = p.motion(x + dx)[0]                             # exact: θ is linear in x
    lo, hi = p.head_limits_rad
    j2 = p.angle_jacobian(1)
    grads += [j2, -j2]
    values += [theta[:, 1] - lo, hi - theta[:, 1]]
    if p.params.stance_sign:
        grads.append(p.sides[:, None] * p.angle_jacobian(0))
        values.append(p.sides * theta[:, 0])
    grads, values = np.vstack(grads), np.concatenate(values)
    bad = values < 0.0
    return grads[bad], values[bad]


def _correct(p: Ch6Problem, x: np.ndarray, ev: Ch6Evaluation, dx: np.ndarray) -> tuple[np.ndarray, int]:
    """6.12–6.23: move every violated row along its (projected, scaled) gradient, coefficients δ
    solved jointly so the linearised violation shrinks by ``correction_gain``; returns Δx, count."""
    grads, values = _limit_rows(p, x, ev, dx)
    if values.size == 0:
        return np.zeros_like(x), 0
    directions = p.null_space_step(grads.T)                  # (m, r) S P_z S ∇g_j
    gram = grads @ directions
    delta, *_ = np.linalg.lstsq(gram, -p.params.correction_gain * values, rcond=1e-12)
    return directions @ delta, int(values.size)


def _clip_torque(p: Ch6Problem, x: np.ndarray) -> np.ndarray:
    """6.24–6.25: τ ← τ − K_τ (τ − τ_limit) where |τ| exceeds the limit."""
    out = x.copy()
    tau = out[4 + 2 * p.n:]
    bound = np.clip(tau, -p.torque_limit_nm, p.torque_limit_nm)
    k = p.params.torque_gain
    out[4 + 2 * p.n:] = bound if k == 1.0 else tau - k * (tau - bound)   # K_τ = 1: exactly on the limit
    return out


def _record(p: Ch6Problem, it: int, x: np.ndarray, ev: Ch6Evaluation, step: float, corrections: int,
            t0: float) -> Ch6Iteration:
    closure = np.abs(p.closure_error(x))
    return Ch6Iteration(iteration=it, cost=ev.cost, constraint_violation=float(np.max(np.abs(ev.eom))),
                        periodicity=float(closure.max()), periodicity_theta_ddot=float(closure[0].max()),
                        periodicity_theta_dot=float(closure[1].max()), step_length=step,
                        corrections=corrections, min_normal_force_n=float(ev.normal_force.min()),
                        max_abs_torque_nm=float(np.max(np.abs(p.unpack(x)[3]))),
                        time_s=time.perf_counter() - t0)


def descend(p: Ch6Problem, callback: Callable[[Ch6Iteration], None] | None = None
            ) -> tuple[np.ndarray, list[Ch6Iteration], bool]:
    """Run the projected gradient descent from ``p.x0``: (x, per-iteration rows, converged)."""
    t0 = time.perf_counter()
    x = p.x0.copy()
    ev = p.evaluate(x)
    rows = [_record(p, 0, x, ev, 0.0, 0, t0)]
    if callback:
        callback(rows[0])
    converged = False
    for it in range(1, p.params.iterations + 1):
        grad = ev.gradient
        d = -p.null_space_step(grad)
        jd = ev.jacobian @ d
        curvature = 2.0 * float(jd @ jd)
        slope = float(grad @ d)
        t = p.params.step_fraction * (-slope / curvature if curvature > 0.0 else 0.0)
        for attempt in range(p.params.max_backtracks + 1):
            dx = t * d
            corr, count = _correct(p, x, ev, dx)
            # the sum is projected once more: corrections solved from near-singular systems
            # would otherwise carry their round-off into C x
            x_new = _clip_torque(p, x + p.project(dx + corr))
            ev_new = p.evaluate(x_new)
            # corrections may raise J on purpose (they restore limits); a plain step may not
            if count > 0 or ev_new.cost <= ev.cost or attempt == p.params.max_backtracks:
                break
            t *= 0.5
        decrease = ev.cost - ev_new.cost
        x, ev = x_new, ev_new
        rows.append(_record(p, it, x, ev, t, count, t0))
        if callback:
            callback(rows[-1])
        if count == 0 and 0.0 <= decrease <= p.params.cost_tolerance * max(ev.cost, 1e-300):
            converged = True
            break
    return x, rows, converged


def _history(rows: list[Ch6Iteration]) -> dict:
    keys = Ch6Iteration.__dataclass_fields__.keys()
    return {k: np.array([getattr(r, k) for r in rows], dtype=float) for k in keys}


def knot_motion(p: Ch6Problem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(θ, θ̇, θ̈) (K, 2) and τ (K,) at the orbit grid's knots, from the scheme's interpolant
    (the torque linearly between samples, periodic)."""
    g = p.orbit.grid
    period = p.n * p.integ.dt_s
    t = np.mod(g.t0_s + g.t_s - p.t_s[0], period)          # from the first sample
    th1, thd1, thdd, tau = p.unpack(x)
    theta, theta_dot, theta_ddot = p.integ.evaluate(th1, thd1, thdd, t)
    tau_k = np.interp(t, np.append(p.t_s - p.t_s[0], period), np.append(tau, tau[0]))
    return theta, theta_dot, theta_ddot, tau_k


def solve_ch6(problem: OrbitProblem, human: HumanMotion, params: Ch6Params = Ch6Params(),
              callback: Callable[[Ch6Iteration], None] | None = None) -> RobotTrajectory:
    """Thesis ch. 6 conversion of ``human`` for ``problem.robot``; the result's checks are the
    independent ones of ``orbit.trajectory_from_motion`` (approximate dynamics, no impacts)."""
    p = build_ch6(problem, human, params)
    x, rows, converged = descend(p, callback)
    theta, theta_dot, theta_ddot, tau = knot_motion(p, x)
    return trajectory_from_motion(problem, theta, theta_dot, theta_ddot, tau, method=METHOD,
                                  converged=converged, iterations=len(rows) - 1, history=_history(rows))
