"""Thesis chapter 5: time-series optimisation with differential relations ("thesis-ch5").

Design variables are the periodic angle series Θ (n, 2) at the human's n uniform samples and the
torque series T (n,). Velocities and accelerations are linear in Θ through the zero-phase filter
matrices of ``periodic_filters``: Θ̇ = D1 Θ, Θ̈ = D2 Θ (5.14–5.15), so the differential relations hold
by construction. The cost is the equation-of-motion residual in accelerations (5.21)

    J_m = Σ_k r_kᵀ W_m r_k,    r_k = θ̈_k − θ̈̂_k,    θ̈̂_k = forward dynamics(θ_k, θ̇_k, τ_k)

in the human's contact state at sample k (condition (a), 5.3.2: right stance where the human's
θ1 > 0). θ̈̂ and the floor force λ come from ``stance.forward`` (the pinned-foot constrained dynamics,
so θ̈̂ = M⁻¹(τ − C − K) of 5.22 with the right sign), and their exact derivatives give the gradient
(5.28–5.34) by the chain rule:

    ∂J/∂Θ = D2ᵀ S − A S − D1ᵀ (B S),   ∂J/∂τ_k = −c_kᵀ s_k,    s_k = 2 W_m r_k,

with A_k = ∂θ̈̂/∂θ, B_k = ∂θ̈̂/∂θ̇, c_k = ∂θ̈̂/∂τ at sample k (A S means the rows A_kᵀ s_k). The thesis has
no tracking term in chapter 5 (only the contact timing ties the result to the human; the head
trajectory is left free): ``Ch5Params.tracking_weight`` adds w Σ |θ_k − θ_h,k|² and is 0 by default.

Each iteration (``optimise``):
  1. gradient step ΔΘ = −P_Θ ∂J/∂Θ, ΔT = −δ_T ∂J/∂T (the thesis' δ, chosen from curvature bounds
     in ``step_sizes``; P_Θ = δ_Θ I is the thesis' plain gradient, the default "spectral" metric
     takes one δ per harmonic of Θ), halved whenever a step fails to lower the cost;
  2. floor-force correction (5.24–5.25) at every sample whose λ_n < F_min: a step along
     (dλ_n/dΘ, dλ_n/dT) whose length lifts the linearised λ_n to F_min, in the same metric;
  3. torque pulled back inside ±τ_max (5.26–5.27): τ ← τ − K_τ (τ − τ_max) (K_τ = 1: projection).
It stops when max |θ̈ − θ̈̂| ≤ tolerance with every λ_n ≥ F_min (then ``converged``) or after the
iteration cap. The final series are evaluated at the grid's knots by the same band-limited model
(trigonometric interpolation of Θ, D1 Θ, D2 Θ) and periodic linear interpolation of T (so τ stays
inside ±τ_max), then handed to ``orbit.trajectory_from_motion``, which takes the floor forces from
the base rows and recomputes every check. The method satisfies the dynamics only approximately:
the samples next to a stance switch straddle two dynamics, the impacts are not modelled (the
velocity is continuous across a switch), and D1, D2 differ from the exact derivatives by the
zero-phase gain f²/(f² + ω²).

Seed-text corrections (re-derived): 5.22 has the sign of C + K − τ flipped (θ̈̂ = M⁻¹(τ − C − K));
5.34 then needs a minus (∂J/∂τ_j = −2 r_jᵀ W_m M⁻¹ S); in 5.29 the left side is θ̈̂ (not θ̈) and the
first ∂C/∂θ term multiplies ∂θ_k/∂θ_ij (the extraction repeats ∂θ̇_k/∂θ_ij); 5.28 and 5.34 write θ̈̃
for θ̈̂. D2's leading minus (5.15) is right.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated, Callable, Literal

import numpy as np
from pydantic import Field

from pipeline.errors import InputError, UnknownNameError
from pipeline.mocap.motion import HumanMotion
from pipeline.optimise.orbit import OrbitProblem, trajectory_from_motion
from pipeline.optimise.periodic_filters import (PeriodicFilters, periodic_filters,
                                                periodic_interpolation)
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, NonNegative, Positive, stage_params
from pipeline.robots import stance
from pipeline.robots.inverse_dynamics import least_squares_inverse_dynamics
from pipeline.robots.model import RobotModel

METHOD = "thesis-ch5"


@stage_params("optimise.thesis_ch5")
class Ch5Params:
    """Parameters of the chapter-5 conversion (F_min and τ_max come from the ``OrbitProblem``'s limits).

    Attributes:
        cutoff_rad_s: f of G_sf and G_f [rad/s]. Default 200 rad/s ≈ 5.8 × the walk's highest
            significant harmonic (the 7th, 34.7 rad/s, which carries most of θ̈1 in the 8-harmonic
            import): the zero-phase gain f²/(f² + ω²) is 0.97 there and 0.9994 on the fundamental,
            and f stays below half the Nyquist rate (496 rad/s at n = 200). Measured on the walk
            (n = 200): the optimised Θ differs from the double integral of its own D2 Θ by at most
            0.7 mrad (2.8 at f = 100, 22 at f = 30, 0.2 at f = 400); the final residual and the
            iteration count (39) do not depend on f with the spectral metric.
        weight_theta1, weight_theta2: diagonal of W_m [s⁴/rad²] on the θ̈1, θ̈2 residuals.
        tracking_weight: w of w Σ |θ_k − θ_h,k|² [1/s⁴]; 0, as in the thesis (which has none).
        step_scale: each step is step_scale over its curvature bound (``step_sizes``); below 1
            keeps the joint (angle + torque) Gauss–Newton step stable.
        step_metric: "spectral" (δ per harmonic of Θ) or "euclidean" (the thesis' single δ_Θ; with
            it the low harmonics barely move: on the walk at f = 200 rad/s, 1000 iterations leave
            max |θ̈ − θ̈̂| at several rad/s², against 0.01 in 39 iterations with "spectral").
        iterations: iteration cap (each iteration is one forward-dynamics pass with derivatives over
            the n samples: about 40 ms at n = 200 on an idle machine).
        force_step_gain: fraction of the step that would lift a violating λ_n to F_min (5.24–5.25).
        torque_gain: K_τ of the torque pull-back (5.26–5.27), in (0, 1]; 1 projects onto ±τ_max.
        acceleration_tolerance_rad_s2: stop, and report converged, once max |θ̈ − θ̈̂| is at most this
            with every λ_n ≥ F_min [rad/s²] (0.01 ≈ 0.1 % of the walk's peak θ̈1).
    """

    cutoff_rad_s: Positive = 200.0
    weight_theta1: Positive = 1.0
    weight_theta2: Positive = 1.0
    tracking_weight: NonNegative = 0.0
    step_scale: Annotated[float, Field(gt=0, le=2)] = 0.9
    iterations: Count = 1000
    force_step_gain: NonNegative = 1.0
    torque_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    acceleration_tolerance_rad_s2: Positive = 0.01
    step_metric: Literal["spectral", "euclidean"] = "spectral"


@dataclass(frozen=True)
class Ch5Problem:
    """One chapter-5 conversion, built and not yet solved.

    Attributes:
        robot: the target robot.
        orbit: the ``OrbitProblem`` whose grid the result is evaluated on.
        filters: D1, D2 (and their factors) on the human's n samples.
        t_s: (n,) sample times [s] (the human's uniform t_s).
        sides: (n,) stance used at each sample: the human's (condition (a)).
        human_theta: (n, 2) human angles [rad] (the initial Θ and the tracking reference).
        theta0: (n, 2) initial Θ [rad]; tau0: (n,) initial T [N·m] (inverse dynamics, pulled
            inside the limit).
        weights: (2,) diagonal of W_m [s⁴/rad²]; tracking_weight [1/s⁴].
        torque_limit_nm: τ_max [N·m]; min_normal_force_n: F_min [N].
    """

    robot: RobotModel
    orbit: OrbitProblem
    filters: PeriodicFilters
    t_s: np.ndarray
    sides: np.ndarray
    human_theta: np.ndarray
    theta0: np.ndarray
    tau0: np.ndarray
    weights: np.ndarray
    tracking_weight: float
    torque_limit_nm: float
    min_normal_force_n: float

    @property
    def n(self) -> int:
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class Ch5Evaluation:
    """Cost, residual, gradient and floor force at one (Θ, T).

    Attributes (n samples):
        theta_dot (n, 2) = D1 Θ [rad/s]; theta_ddot (n, 2) = D2 Θ [rad/s²].
        model_theta_ddot: (n, 2) θ̈̂, the robot's forward dynamics [rad/s²].
        residual: (n, 2) θ̈ − θ̈̂ [rad/s²].
        j_m: Σ rᵀ W_m r; cost: j_m + tracking term.
        grad_theta: (n, 2) ∂cost/∂Θ; grad_tau: (n,) ∂cost/∂T.
        lam: (n, 2) forward-dynamics floor force (λ_t, λ_n) [N].
        dlam_n_dtheta, dlam_n_dtheta_dot: (n, 2) ∂λ_n,k/∂θ_k, ∂λ_n,k/∂θ̇_k; dlam_n_dtau: (n,).
        acc_d_theta, acc_d_theta_dot: (n, 2, 2) A_k, B_k; acc_d_tau: (n, 2) c_k.
    """

    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    model_theta_ddot: np.ndarray
    residual: np.ndarray
    j_m: float
    cost: float
    grad_theta: np.ndarray
    grad_tau: np.ndarray
    lam: np.ndarray
    dlam_n_dtheta: np.ndarray
    dlam_n_dtheta_dot: np.ndarray
    dlam_n_dtau: np.ndarray
    acc_d_theta: np.ndarray
    acc_d_theta_dot: np.ndarray
    acc_d_tau: np.ndarray

    @property
    def max_residual(self) -> float:
        """max |θ̈ − θ̈̂| [rad/s²] (the history's "constraint_violation")."""
        return float(np.max(np.abs(self.residual)))


@dataclass(frozen=True)
class Ch5Iteration:
    """What one iteration did (passed to the callback; its fields are the history's keys).

    Attributes:
        iteration: 0 for the initial point.
        cost: J_m plus the tracking term [(rad/s²)²]; j_m: J_m alone.
        constraint_violation: max_k,i |θ̈_ik − θ̈̂_ik| [rad/s²] (the EOM residual in accelerations).
        min_normal_force_n: min_k λ_n,k of the forward dynamics [N].
        max_abs_torque_nm: max_k |τ_k| [N·m].
        force_corrections: samples corrected by 5.24–5.25 in this iteration (λ_n < F_min before it).
        step_theta: largest eigenvalue of P_Θ [rad per unit gradient]; step_tau: δ_T.
        time_s: wall time since the start of the iterations [s].
    """

    iteration: int
    cost: float
    j_m: float
    constraint_violation: float
    min_normal_force_n: float
    max_abs_torque_nm: float
    force_corrections: int
    step_theta: float
    step_tau: float
    time_s: float


def build_ch5(problem: OrbitProblem, human: HumanMotion, params: Ch5Params) -> Ch5Problem:
    """The chapter-5 problem on the human's uniform samples, started from the human angles and the
    robot's least-squares inverse dynamics (computed with the filters' own Θ̇, Θ̈)."""
    robot = problem.robot
    t = np.asarray(human.t_s, dtype=float)
    n = t.shape[0]
    if not np.allclose(t, np.arange(n) * human.period_s / n, atol=1e-9 * human.period_s):
        raise InputError("must hold the uniform samples k·T/n of one period for the circulant filters",
                         field="HumanMotion.t_s")
    filters = periodic_filters(n, human.period_s, params.cutoff_rad_s)
    theta0 = np.array(human.theta_rad, dtype=float)
    sides = np.asarray(human.stance, dtype=np.int8)
    idr = least_squares_inverse_dynamics(robot, sides, theta0, filters.d1 @ theta0,
                                         filters.d2 @ theta0)
    tau_max = float(problem.limits.torque_limit_nm)
    tau0 = pull_back_torque(idr.tau_nm, tau_max, params.torque_gain)
    return Ch5Problem(robot=robot, orbit=problem, filters=filters, t_s=t, sides=sides,
                      human_theta=theta0.copy(), theta0=theta0, tau0=tau0,
                      weights=np.array([params.weight_theta1, params.weight_theta2]),
                      tracking_weight=float(params.tracking_weight), torque_limit_nm=tau_max,
                      min_normal_force_n=float(problem.limits.min_normal_force_n))


def evaluate(problem: Ch5Problem, theta: np.ndarray, tau: np.ndarray, data=None) -> Ch5Evaluation:
    """J_m (+ tracking), its exact gradient and the floor force at (Θ, T) (5.21–5.34)."""
    robot, fl = problem.robot, problem.filters
    data = data if data is not None else robot.new_data()
    n = problem.n
    thd = fl.d1 @ theta
    thdd = fl.d2 @ theta
    acc = np.zeros((n, 2))
    lam = np.zeros((n, 2))
    a_th = np.zeros((n, 2, 2))
    b_thd = np.zeros((n, 2, 2))
    c_tau = np.zeros((n, 2))
    lam_th = np.zeros((n, 2))
    lam_thd = np.zeros((n, 2))
    lam_tau = np.zeros(n)
    for k in range(n):
        fw = stance.forward(robot, data, int(problem.sides[k]), theta[k], thd[k], float(tau[k]),
                            derivatives=True)
        acc[k], lam[k] = fw.theta_ddot, fw.lam
        a_th[k], b_thd[k], c_tau[k] = fw.d_theta[:2], fw.d_theta_dot[:2], fw.d_tau[:2]
        lam_th[k], lam_thd[k], lam_tau[k] = fw.d_theta[3], fw.d_theta_dot[3], fw.d_tau[3]
    r = thdd - acc
    w = problem.weights
    j_m = float(np.sum(w * r * r))
    s = 2.0 * w * r                                    # (n, 2) ∂J_m/∂r_k
    grad_theta = (fl.d2.T @ s - np.einsum("kij,ki->kj", a_th, s)
                  - fl.d1.T @ np.einsum("kij,ki->kj", b_thd, s))
    grad_tau = -np.einsum("ki,ki->k", c_tau, s)
    cost = j_m
    if problem.tracking_weight > 0.0:
        e = theta - problem.human_theta
        cost += problem.tracking_weight * float(np.sum(e * e))
        grad_theta = grad_theta + 2.0 * problem.tracking_weight * e
    return Ch5Evaluation(theta_dot=thd, theta_ddot=thdd, model_theta_ddot=acc, residual=r,
                         j_m=j_m, cost=cost, grad_theta=grad_theta, grad_tau=grad_tau, lam=lam,
                         dlam_n_dtheta=lam_th, dlam_n_dtheta_dot=lam_thd, dlam_n_dtau=lam_tau,
                         acc_d_theta=a_th, acc_d_theta_dot=b_thd, acc_d_tau=c_tau)


def step_sizes(problem: Ch5Problem, ev: Ch5Evaluation, step_scale: float,
               metric: str = "spectral") -> tuple[np.ndarray, float]:
    """(P_Θ, δ_T): the angle step as an (n, n) matrix (ΔΘ = −P_Θ ∂J/∂Θ) and the torque step [N·m per
    unit gradient], each step_scale over a curvature bound of the Gauss–Newton model.

    The residual is r = D2 Θ − θ̈̂(Θ, D1 Θ, T); to first order its Jacobian is D2 − A − B D1 on Θ and
    −c on T (one entry per sample: a diagonal block). With w = max W_m, α = max ‖A_k‖, β = max ‖B_k‖
    and d1(ω), d2(ω) the filters' gains (``periodic_filters``):
        torque:   L_T = 2 max_k c_kᵀ W_m c_k;
        angles:   on harmonic ω the curvature is at most κ(ω) = 2 w (d2(ω) + α + β d1(ω))² + 2 w_track.
    ``metric`` "euclidean" is the thesis' plain gradient: one δ_Θ = step_scale / max κ for every
    harmonic, so P_Θ = δ_Θ I. Since d2(ω) → f², that δ_Θ ∝ 1/f⁴ and the low harmonics, whose
    κ ≈ 2 w α² is far smaller (α ≈ 140 s⁻² on the walk: max κ / min κ = 4.7·10³ at f = 100 rad/s,
    5.9·10⁴ at f = 200), barely move in a few thousand iterations.
    "spectral" takes the step per harmonic, δ(ω) = step_scale / κ(ω): P_Θ is the circulant with those
    eigenvalues (a fixed, symmetric positive-definite metric, so −P_Θ ∂J/∂Θ is still a descent
    direction and every harmonic moves at a rate set by its own curvature, not the highest one's).
    Blocks are separate because the torque's curvature (∝ 1/I_head² ≈ 10⁵) and the angles' differ by
    orders of magnitude; δ_Θ κ + δ_T L_T ≤ 2 step_scale keeps the joint step stable for step_scale < 1.
    """
    fl = problem.filters
    n = problem.n
    w = float(np.max(problem.weights))
    gain_d1 = np.abs(np.fft.fft(fl.d1[:, 0]))        # circulant: eigenvalue moduli from its DFT
    gain_d2 = np.abs(np.fft.fft(fl.d2[:, 0]))
    alpha = float(np.max(np.linalg.norm(ev.acc_d_theta, ord=2, axis=(1, 2))))
    beta = float(np.max(np.linalg.norm(ev.acc_d_theta_dot, ord=2, axis=(1, 2))))
    kappa = 2.0 * w * (gain_d2 + alpha + beta * gain_d1) ** 2 + 2.0 * problem.tracking_weight
    if metric == "euclidean":
        p_theta = step_scale / float(np.max(kappa)) * np.eye(n)
    elif metric == "spectral":
        col = np.fft.ifft(step_scale / kappa).real
        p_theta = col[(np.arange(n)[:, None] - np.arange(n)[None, :]) % n]
    else:
        raise UnknownNameError("step metric", metric, ("spectral", "euclidean"))
    l_tau = 2.0 * float(np.max(np.einsum("ki,i,ki->k", ev.acc_d_tau, problem.weights, ev.acc_d_tau)))
    return p_theta, step_scale / l_tau


def pull_back_torque(tau: np.ndarray, tau_max: float, gain: float) -> np.ndarray:
    """5.26–5.27: τ ← τ − K_τ (τ − τ_max) above the limit, τ ← τ − K_τ (τ + τ_max) below it."""
    tau = np.array(tau, dtype=float)
    over, under = tau > tau_max, tau < -tau_max
    # written as τ_max + (1 − K_τ)(τ − τ_max), the same update, so that K_τ = 1 lands exactly on the limit
    tau[over] = tau_max + (1.0 - gain) * (tau[over] - tau_max)
    tau[under] = -tau_max + (1.0 - gain) * (tau[under] + tau_max)
    return tau


def floor_force_correction(problem: Ch5Problem, ev: Ch5Evaluation, p_theta: np.ndarray,
                           step_tau: float, gain: float) -> tuple[np.ndarray, np.ndarray, int]:
    """5.24–5.25: (ΔΘ, ΔT, count) raising λ_n at the samples j where λ_n,j < F_min.

    λ_n,j depends on θ_j, θ̇_j = (D1 Θ)_j and τ_j, so its gradient is G_j = e_j a_jᵀ + D1[j, :]ᵀ b_jᵀ
    on Θ and c_j e_j on T (a, b, c: ``dlam_n_*``). The thesis moves along each G_j by a small
    constant δ_F. Here the move is Σ_j δ_F,j P G_j in the gradient step's own metric
    P = (P_Θ, δ_T), where angles and torque are comparable, with the δ_F,j solving
    Σ_l (G_jᵀ P G_l) δ_F,l = gain (F_min − λ_n,j) over the violating samples: at gain 1 it lifts every
    violating λ_n exactly to F_min to first order (neighbouring samples share Θ through D1, so the
    δ_F,j are solved for together rather than taken one sample at a time).
    """
    lam_n = ev.lam[:, 1]
    idx = np.flatnonzero(lam_n < problem.min_normal_force_n)
    if idx.size == 0:
        return np.zeros_like(problem.theta0), np.zeros_like(problem.tau0), 0
    n, m = problem.n, idx.size
    d1 = problem.filters.d1
    g_theta = d1[idx][:, :, None] * ev.dlam_n_dtheta_dot[idx][:, None, :]   # (m, n, 2)
    g_theta[np.arange(m), idx] += ev.dlam_n_dtheta[idx]
    g_tau = np.zeros((m, n))
    g_tau[np.arange(m), idx] = ev.dlam_n_dtau[idx]
    pg_theta = np.einsum("ab,mbi->mai", p_theta, g_theta)
    pg_tau = step_tau * g_tau
    gram = np.einsum("mai,lai->ml", g_theta, pg_theta) + g_tau @ pg_tau.T   # (m, m) G P Gᵀ
    deficit = gain * (problem.min_normal_force_n - lam_n[idx])
    delta_f = np.linalg.lstsq(gram, deficit, rcond=None)[0]
    return (np.einsum("m,mai->ai", delta_f, pg_theta), delta_f @ pg_tau, int(m))


def solve_ch5(problem: OrbitProblem, human: HumanMotion, params: Ch5Params,
              callback: Callable[[Ch5Iteration], None] | None = None) -> RobotTrajectory:
    """Run the chapter-5 method on ``problem`` (whose grid the result is sampled on) and return the
    ``RobotTrajectory`` with method "thesis-ch5" and every check recomputed independently."""
    ch5 = build_ch5(problem, human, params)
    theta, tau, rows, converged = optimise(ch5, params, callback)
    history = {k: np.array([getattr(r, k) for r in rows], dtype=float)
               for k in Ch5Iteration.__dataclass_fields__}
    return to_trajectory(ch5, theta, tau, converged=converged, iterations=len(rows) - 1,
                         history=history)


def optimise(ch5: Ch5Problem, params: Ch5Params,
             callback: Callable[[Ch5Iteration], None] | None = None):
    """The gradient iterations: returns (Θ, T, iteration rows, converged)."""
    data = ch5.robot.new_data()
    theta, tau = ch5.theta0.copy(), ch5.tau0.copy()
    t0 = time.perf_counter()
    ev = evaluate(ch5, theta, tau, data)
    p_theta, d_tau = step_sizes(ch5, ev, params.step_scale, params.step_metric)

    def done(e: Ch5Evaluation) -> bool:
        return (e.max_residual <= params.acceleration_tolerance_rad_s2
                and float(np.min(e.lam[:, 1])) >= ch5.min_normal_force_n)

    def record(it: int, e: Ch5Evaluation, corrections: int, t: np.ndarray) -> Ch5Iteration:
        row = Ch5Iteration(iteration=it, cost=e.cost, j_m=e.j_m, constraint_violation=e.max_residual,
                           min_normal_force_n=float(np.min(e.lam[:, 1])),
                           max_abs_torque_nm=float(np.max(np.abs(t))), force_corrections=corrections,
                           step_theta=float(np.max(np.fft.fft(p_theta[:, 0]).real)), step_tau=d_tau,
                           time_s=time.perf_counter() - t0)
        if callback:
            callback(row)
        return row

    rows = [record(0, ev, 0, tau)]
    converged = done(ev)
    for it in range(1, params.iterations + 1):
        if converged:
            break
        fix_theta, fix_tau, corrections = floor_force_correction(ch5, ev, p_theta, d_tau,
                                                                 params.force_step_gain)
        while True:
            new_theta = theta - p_theta @ ev.grad_theta + fix_theta
            new_tau = pull_back_torque(tau - d_tau * ev.grad_tau + fix_tau, ch5.torque_limit_nm,
                                       params.torque_gain)
            new_ev = evaluate(ch5, new_theta, new_tau, data)
            # a correction step may raise the cost; a bare gradient step that does is too long
            if corrections or new_ev.cost <= ev.cost or d_tau < 1e-30:
                break
            p_theta, d_tau = 0.5 * p_theta, 0.5 * d_tau
        theta, tau, ev = new_theta, new_tau, new_ev
        rows.append(record(it, ev, corrections, tau))
        converged = done(ev)
    return theta, tau, rows, converged


def to_trajectory(ch5: Ch5Problem, theta: np.ndarray, tau: np.ndarray, *, converged: bool,
                  iterations: int, history: dict) -> RobotTrajectory:
    """Θ, D1 Θ, D2 Θ by trigonometric interpolation and T by periodic linear interpolation at the
    orbit grid's knot times, then ``trajectory_from_motion`` (floor forces from the base rows and
    all independent checks)."""
    g = ch5.orbit.grid
    period = ch5.filters.period_s
    t = np.mod(g.t0_s + g.t_s, period)
    interp = periodic_interpolation(ch5.n, period, t)
    th = interp @ theta
    thd = interp @ (ch5.filters.d1 @ theta)
    thdd = interp @ (ch5.filters.d2 @ theta)
    tau_k = np.interp(t, np.append(ch5.t_s, period), np.append(tau, tau[0]))
    return trajectory_from_motion(ch5.orbit, th, thd, thdd, tau_k, method=METHOD,
                                  converged=converged, iterations=iterations, history=history)
