"""Mapping-based motion conversion by gradient descent (thesis ch. 4, method "thesis-ch4").

Find the coefficients Θ_T of the state-space map ξ = T(x) = Θ_T φ(x̂) (``state_map``) and the
robot inputs M = [μ_k] at n representative points of the human cycle that minimise (4.25)

    J = Σ_k (w1 |J1k|² + w2 |J2k|² + w4 J4k²) + w3 Σ_h J3h²

    J1k = Θ_T2 φ(x_k) − Θ_T1 φ'(x_k) ẋ_k               velocity consistency (4.18, 4.26) [rad/s]
    J2k = Θ_T φ'(x_k) ẋ_k − (f(ξ_k) + g(ξ_k) μ_k)       dynamics consistency (4.21, 4.27)
    J3h = 0 − [Θ_T1 φ(x_ph)]_θ1                          key poses (4.22, 4.28) [rad]
    J4k = E_r − E(ξ_k)                                   kinetic energy (4.24, 4.29) [J]

with ξ_k = T(x_k), x = (θ1, θ2, θ̇1, θ̇2) the human state and ẋ = (θ̇, θ̈) its rate from the data.
f + g μ is the robot's stance dynamics ξ̇ = (θ̇, θ̈(θ, θ̇, μ)) with the stance foot the human's at
step k (condition (a): right stance when the human's θ1 > 0). The first two rows of J2k are
ξ̇_A's angle part minus ξ̇'s, i.e. −J1k: (4.25) as written counts velocity consistency twice;
this module keeps it so (unit weights are the thesis' cost), and reports J2's acceleration rows
[rad/s²] as the equation-of-motion residual ("constraint_violation").

Choices the thesis leaves open (or where the seed's text is ambiguous), made here:
- Representative points: 20 instants equally spaced in *time* over the cycle, offset by half a
  spacing from the left→right switch so none coincides with a key pose, plus the 2 key poses — the
  human's switch instants (θ1 = 0, double support). n = 22, and every term but J3 sums over all 22.
- Key pose = θ1 only (the seed: "キーポーズは両足接地する瞬間の θ1 (= 0 rad)"; θ2 stays free, which
  is what lets E_r reshape θ2, figs. 4.12–4.13). At a key pose the robot's stance foot is the one of
  the phase that starts there.
- M0: the thesis sets M0 = U, the human's inverse-dynamics inputs (4.34). For the recorded walk U
  is ~108 N·m on a body of 73.6 kg, against a 0.5 kg-head robot whose motor gives 1.5 N·m: with
  M0 = U the robot's head accelerations at the start are ~10⁴ times the human's and J is dominated
  by a torque offset the descent removes in its first few hundred iterations, which says nothing
  about the map. The default is therefore the *robot's* least-squares inverse dynamics on the human
  angles at each representative point (``least_squares_inverse_dynamics``: the torque that best
  explains the human motion on this robot, the "unoptimised" input of ``orbit.human_baseline``);
  ``initial_inputs = "human"`` takes U as the thesis does (periodically interpolated).
- The robot's dynamics and derivatives are ``stance.forward(..., derivatives=True)`` evaluated in
  batch (``_stance_batch``: the same Pinocchio calls and implicit-function derivatives, the
  per-sample Python work vectorised; the tests check it against ``stance.forward``). E is the
  kinetic energy ½ vᵀ M(q) v of the pinned robot; its gradient uses RNEA derivatives of a
  zero-gravity copy of the model (∂(M(q) v)/∂q).
- Output at the grid's knots: the human state x at the knot times (``problem.human_theta…``, from
  ``human.evaluate``) mapped through T gives θ = Θ_T1 φ(x) and θ̇ = Θ_T2 φ(x) (4.15–4.16); θ̈ is the
  map's Jacobian along the human flow, Θ_T2 φ'(x) ẋ (ξ̇_A's acceleration part, fig. 4.8's circles),
  *not* the robot's dynamics: so the trajectory's equation-of-motion residual measures how far the
  converted motion is from the robot's dynamics (θ̈ from the dynamics would zero that residual by
  construction and hide the error in the inconsistency between θ̇ and dθ/dt). τ at the knots is M
  interpolated linearly and periodically in time.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Annotated, Callable, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from pipeline.mocap.motion import HumanMotion
from pipeline.optimise import orbit
from pipeline.optimise.orbit import OrbitProblem
from pipeline.optimise.state_map import StateMap, state_map
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, NonNegative, Positive, stage_params
from pipeline.robots.inverse_dynamics import least_squares_inverse_dynamics
from pipeline.robots.model import LEFT, RIGHT, RobotModel

METHOD = "thesis-ch4"
INITIAL_INPUTS = ("robot_inverse_dynamics", "human")


@stage_params("optimise.thesis_ch4.weights")
class Ch4Weights:
    """Weights of the four terms of (4.25); the thesis' cost is all ones. Each multiplies a sum of
    squares in its own units: w1 on (rad/s)², w2 on (rad/s)² and (rad/s²)², w3 on rad², w4 on J²."""

    velocity: NonNegative = 1.0
    acceleration: NonNegative = 1.0
    key_pose: NonNegative = 1.0
    energy: NonNegative = 1.0


@stage_params("optimise.thesis_ch4")
class Ch4Params:
    """Parameters of the thesis-ch4 conversion.

    Attributes:
        order: ℓ, highest power of the reduced state in φ (thesis: 5).
        reduced_dimension: dim x̂ (thesis: 4 → 2).
        representative_points: instants equally spaced in time over the cycle (thesis: 20); the 2 key
            poses are added to them.
        step: δ of the descent (4.30–4.31), in units of (design variable)² per unit of J (thesis: 2e-7).
        iterations: gradient steps (thesis: 8000).
        reference_energy_j: E_r [J], constant over the cycle (thesis: 0.1 J; 0 J for figs. 4.12–4.13).
        weights: the terms' weights (``Ch4Weights``).
        initial_inputs: how M0 is formed: "robot_inverse_dynamics" (default, see the module
            docstring) or "human" (M0 = U, eq. 4.34).
        gradient_tolerance: stop (and report converged) once |∇J| ≤ this × |∇J| at the start.
    """

    order: Annotated[int, Field(ge=1)] = 5
    reduced_dimension: Annotated[int, Field(ge=1, le=4)] = 2
    representative_points: Annotated[int, Field(ge=2)] = 20
    step: Positive = 2e-7
    iterations: Count = 8000
    reference_energy_j: NonNegative = 0.1
    weights: Ch4Weights = field(default_factory=Ch4Weights)
    initial_inputs: Literal[INITIAL_INPUTS] = "robot_inverse_dynamics"
    gradient_tolerance: NonNegative = 1e-6


@dataclass(frozen=True)
class Ch4Problem:
    """The optimisation of (4.25), built and not yet solved (n representative points, P features).

    Attributes:
        robot: the target robot.
        state_map: φ and T_x.
        t_s: (n,) representative instants, absolute human time in [0, period) [s].
        x: (n, 4) human states there [rad, rad/s]; x_dot: (n, 4) their rates [rad/s, rad/s²].
        side: (n,) stance foot used in J2 and E (condition (a)).
        key: (n,) True at the key poses.
        key_theta1: (m,) key-pose angle θ1 [rad] (0: double support).
        features: (n, P) φ(x_k); feature_rates: (n, P) φ'(x_k) ẋ_k.
        theta0: (4, P) Θ_T0, the identity map; mu0: (n,) M0 [N·m].
        reference_energy_j: (n,) E_r,k [J].
        weights: the terms' weights.
    """

    robot: RobotModel
    state_map: StateMap
    t_s: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    side: np.ndarray
    key: np.ndarray
    key_theta1: np.ndarray
    features: np.ndarray
    feature_rates: np.ndarray
    theta0: np.ndarray
    mu0: np.ndarray
    reference_energy_j: np.ndarray
    weights: Ch4Weights


@dataclass(frozen=True)
class Ch4Evaluation:
    """J and its parts at (Θ_T, M), the residuals and, if asked, the gradient.

    Attributes:
        cost: J; parts: {"J1", "J2", "J3", "J4"} weighted sums of squares.
        xi: (n, 4) ξ_k = T(x_k); xi_dot_a: (n, 4) ξ̇_A = Θ_T φ' ẋ; theta_ddot_robot: (n, 2) θ̈ of
            the robot's dynamics at (ξ_k, μ_k) [rad/s²].
        j1: (n, 2); j2: (n, 4); j3: (m,); j4: (n,) residuals; energy_j: (n,) E(ξ_k) [J].
        grad_theta: (4, P) ∂J/∂Θ_T; grad_mu: (n,) ∂J/∂μ (None without ``gradient``).
    """

    cost: float
    parts: dict
    xi: np.ndarray
    xi_dot_a: np.ndarray
    theta_ddot_robot: np.ndarray
    j1: np.ndarray
    j2: np.ndarray
    j3: np.ndarray
    j4: np.ndarray
    energy_j: np.ndarray
    grad_theta: np.ndarray | None = None
    grad_mu: np.ndarray | None = None

    @property
    def acceleration_residual_max(self) -> float:
        """max |J2k's acceleration rows| [rad/s²]: how far the robot's dynamics are from holding."""
        return float(np.max(np.abs(self.j2[:, 2:])))


def representative_times(human: HumanMotion, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (n,), side (n,), key (n,)): ``count`` instants equally spaced in time from the left→right
    switch (offset by half a spacing), then the two switch instants (key poses), times in
    [0, period) [s]. ``side`` is the sign of the human's θ1 (condition (a)); at a key pose the stance
    of the phase that starts there (RIGHT after left→right, LEFT after right→left)."""
    period = human.period_s
    t_lr, t_rl = (float(s) for s in human.switch_times_s)
    t = np.mod(t_lr + (np.arange(count) + 0.5) * period / count, period)
    theta1 = human.evaluate(t, 0)[:, 0]
    side = np.where(theta1 > 0.0, RIGHT, LEFT)
    t_all = np.concatenate([t, [t_lr % period, t_rl % period]])
    side_all = np.concatenate([side, [RIGHT, LEFT]]).astype(np.int8)
    key = np.concatenate([np.zeros(count, bool), np.ones(2, bool)])
    return t_all, side_all, key


def _human_state(human: HumanMotion, t: np.ndarray, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    th, thd, thdd = (human.evaluate(t, d) for d in (0, 1, 2))
    th[key, 0] = 0.0  # the switch instants are θ1's zero crossings (to round-off)
    return np.hstack([th, thd]), np.hstack([thd, thdd])


def build_ch4(robot: RobotModel, human: HumanMotion, params: Ch4Params) -> Ch4Problem:
    """The problem of (4.25) on ``human``'s cycle for ``robot`` (nothing is optimised here)."""
    samples = np.hstack([human.theta_rad, human.theta_dot_rad_s])
    smap = state_map(samples, order=params.order, rank=params.reduced_dimension)
    t, side, key = representative_times(human, params.representative_points)
    x, x_dot = _human_state(human, t, key)
    if params.initial_inputs == "human":
        period = human.period_s
        mu0 = np.interp(t, human.t_s, human.human_torque_nm, period=period)
    else:
        mu0 = least_squares_inverse_dynamics(robot, side, x[:, :2], x[:, 2:], x_dot[:, 2:]).tau_nm
    return Ch4Problem(robot=robot, state_map=smap, t_s=t, x=x, x_dot=x_dot, side=side, key=key,
                      key_theta1=np.zeros(int(key.sum())), features=smap.features(x),
                      feature_rates=smap.feature_rate(x, x_dot), theta0=smap.identity_coefficients(),
                      mu0=np.asarray(mu0, dtype=float),
                      reference_energy_j=np.full(t.shape[0], float(params.reference_energy_j)),
                      weights=params.weights)


# ---- the robot's stance dynamics and kinetic energy, batched ------------------------------------

@dataclass(frozen=True)
class _Dynamics:
    theta_ddot: np.ndarray     # (n, 2) [rad/s²]
    d_theta: np.ndarray        # (n, 2, 2) ∂θ̈/∂θ
    d_theta_dot: np.ndarray    # (n, 2, 2) ∂θ̈/∂θ̇
    d_tau: np.ndarray          # (n, 2) ∂θ̈/∂τ
    energy: np.ndarray         # (n,) [J]
    d_energy: np.ndarray       # (n, 4) ∂E/∂(θ, θ̇)


_WORKSPACE: dict = {}
_UPPER = np.triu(np.ones((4, 4), dtype=bool))


def _workspace(robot: RobotModel) -> tuple[pin.Data, pin.Model, pin.Data]:
    """(data, zero-gravity model, its data) for ``robot``, made once per model."""
    key = id(robot.model)
    if key not in _WORKSPACE:
        model = pin.Model(robot.model)
        model.gravity.setZero()
        _WORKSPACE[key] = (robot.model, robot.new_data(), model, model.createData())
    return _WORKSPACE[key][1:]


def _symmetric(upper: np.ndarray) -> np.ndarray:
    """(n, 4, 4) inertia from Pinocchio's upper triangles (``stance.symmetric_mass``, batched)."""
    m = np.where(_UPPER, upper, 0.0)
    return m + np.swapaxes(np.triu(m, 1), 1, 2)


def _stance_batch(robot: RobotModel, side: np.ndarray, theta: np.ndarray, theta_dot: np.ndarray,
                  tau: np.ndarray) -> _Dynamics:
    """``stance.forward(..., derivatives=True)`` at n states at once (θ̈ and its derivatives only),
    and the kinetic energy E = ½ vᵀ M v with its gradient."""
    model = robot.model
    data, model0, data0 = _workspace(robot)
    n = theta.shape[0]
    r = np.stack([robot.foot_local[int(s)] for s in side])  # (n, 2)
    c, s = np.cos(theta[:, 0]), np.sin(theta[:, 0])
    g = np.stack([c * r[:, 0] + s * r[:, 1], -s * r[:, 0] + c * r[:, 1]], axis=1)
    gd = np.stack([-s * r[:, 0] + c * r[:, 1], -c * r[:, 0] - s * r[:, 1]], axis=1)
    pd = theta_dot[:, 0]
    q = np.column_stack([r[:, 0] - g[:, 0], r[:, 1] - g[:, 1], theta])        # anchor = foot_local
    v = np.column_stack([-gd * pd[:, None], theta_dot])
    a0 = np.column_stack([g * (pd ** 2)[:, None], np.zeros((n, 2))])
    P = np.zeros((n, 4, 2))
    P[:, 0:2, 0] = -gd
    P[:, 2, 0] = 1.0
    P[:, 3, 1] = 1.0
    JT = np.zeros((n, 4, 2))        # J_sᵀ
    JT[:, 0, 0] = JT[:, 1, 1] = 1.0
    JT[:, 2, :] = gd
    bias = np.empty((n, 4))
    mass = np.empty((n, 4, 4))
    for k in range(n):
        bias[k] = pin.rnea(model, data, q[k], v[k], a0[k])
        mass[k] = pin.crba(model, data, q[k])
    mass = _symmetric(mass)
    bias += robot.damping * v - robot.actuation * tau[:, None]
    kkt = np.concatenate([mass @ P, -JT], axis=2)                             # (n, 4, 4)
    sol = np.linalg.solve(kkt, -bias[..., None])[..., 0]
    thdd, lam = sol[:, :2], sol[:, 2:]
    a = a0 + (P @ thdd[..., None])[..., 0]
    dq = np.empty((n, 4, 4))
    dv = np.empty((n, 4, 4))
    dmv = np.empty((n, 4, 4))       # ∂(M(q) v)/∂q at fixed v
    zero = np.zeros(4)
    for k in range(n):
        pin.computeRNEADerivatives(model, data, q[k], v[k], a[k])
        dq[k], dv[k] = data.dtau_dq, data.dtau_dv
        pin.computeRNEADerivatives(model0, data0, q[k], zero, v[k])
        dmv[k] = data0.dtau_dq
    dv += np.diag(robot.damping)
    pdd = thdd[:, 0]
    dv_dth = np.zeros((n, 4, 2))
    dv_dth[:, 0:2, 0] = g * pd[:, None]
    da_dth = np.zeros((n, 4, 2))
    da_dth[:, 0:2, 0] = g * pdd[:, None] + gd * (pd ** 2)[:, None]
    da_dthd = np.zeros((n, 4, 2))
    da_dthd[:, 0:2, 0] = 2.0 * g * pd[:, None]
    djtl = np.zeros((n, 4, 2))
    djtl[:, 2, 0] = -np.sum(g * lam, axis=1)
    e_th = dq @ P + dv @ dv_dth + mass @ da_dth - djtl
    e_thd = dv @ P + mass @ da_dthd
    e_tau = np.broadcast_to(-robot.actuation, (n, 4))
    inv = np.linalg.inv(kkt)
    d_th = -(inv @ e_th)[:, :2]
    d_thd = -(inv @ e_thd)[:, :2]
    d_tau = -(inv @ e_tau[..., None])[:, :2, 0]
    mv = (mass @ v[..., None])[..., 0]
    energy = 0.5 * np.sum(v * mv, axis=1)
    de_th = 0.5 * np.einsum("ni,nij,njk->nk", v, dmv, P) + np.einsum("ni,nik->nk", mv, dv_dth)
    de_thd = np.einsum("nij,ni->nj", P, mv)
    return _Dynamics(theta_ddot=thdd, d_theta=d_th, d_theta_dot=d_thd, d_tau=d_tau,
                     energy=energy, d_energy=np.hstack([de_th, de_thd]))


# ---- the cost and its gradient -----------------------------------------------------------------

def evaluate(problem: Ch4Problem, theta_t: np.ndarray, mu: np.ndarray,
             gradient: bool = True) -> Ch4Evaluation:
    """J of (4.25) at (Θ_T (4, P), M (n,)) and, with ``gradient``, ∂J/∂Θ_T and ∂J/∂M (analytic)."""
    w = problem.weights
    phi, rate = problem.features, problem.feature_rates
    xi = phi @ theta_t.T                      # (n, 4) ξ_k = T(x_k)
    xa = rate @ theta_t.T                     # (n, 4) ξ̇_A
    dyn = _stance_batch(problem.robot, problem.side, xi[:, :2], xi[:, 2:], mu)
    j1 = xi[:, 2:] - xa[:, :2]
    j2 = xa - np.hstack([xi[:, 2:], dyn.theta_ddot])
    j3 = problem.key_theta1 - xi[problem.key, 0]
    j4 = problem.reference_energy_j - dyn.energy
    parts = {"J1": w.velocity * float(np.sum(j1 ** 2)), "J2": w.acceleration * float(np.sum(j2 ** 2)),
             "J3": w.key_pose * float(np.sum(j3 ** 2)), "J4": w.energy * float(np.sum(j4 ** 2))}
    out = dict(cost=sum(parts.values()), parts=parts, xi=xi, xi_dot_a=xa,
               theta_ddot_robot=dyn.theta_ddot, j1=j1, j2=j2, j3=j3, j4=j4, energy_j=dyn.energy)
    if not gradient:
        return Ch4Evaluation(**out)
    g_xi = np.zeros_like(xi)                  # ∂J/∂ξ_k
    g_xa = 2.0 * w.acceleration * j2          # ∂J/∂ξ̇_A,k
    g_xa[:, :2] -= 2.0 * w.velocity * j1
    g_xi[:, 2:] += 2.0 * w.velocity * j1
    # J2 = ξ̇_A − F(ξ, μ), F = (θ̇, θ̈(θ, θ̇, μ)): ∂F/∂ξ = [[0, I], [∂θ̈/∂θ, ∂θ̈/∂θ̇]]
    acc = j2[:, 2:]
    g_xi[:, 2:] -= 2.0 * w.acceleration * j2[:, :2]
    g_xi[:, :2] -= 2.0 * w.acceleration * np.einsum("ni,nij->nj", acc, dyn.d_theta)
    g_xi[:, 2:] -= 2.0 * w.acceleration * np.einsum("ni,nij->nj", acc, dyn.d_theta_dot)
    g_xi -= 2.0 * w.energy * j4[:, None] * dyn.d_energy
    g_xi[problem.key, 0] -= 2.0 * w.key_pose * j3
    grad_theta = g_xi.T @ phi + g_xa.T @ rate
    grad_mu = -2.0 * w.acceleration * np.sum(acc * dyn.d_tau, axis=1)
    return Ch4Evaluation(**out, grad_theta=grad_theta, grad_mu=grad_mu)


@dataclass(frozen=True)
class Ch4Iteration:
    """One descent step, as passed to the callback: the values *before* the step."""

    iteration: int
    cost: float
    parts: dict
    constraint_violation: float
    gradient_norm: float
    time_s: float


@dataclass(frozen=True)
class Ch4Result:
    """Θ_T (4, P), M (n,), the final evaluation, iterations, whether the gradient tolerance was
    reached, and the history (arrays "cost", "J1".."J4", "constraint_violation", "gradient_norm",
    "time_s", one entry per evaluated iterate, the start included)."""

    theta_t: np.ndarray
    mu: np.ndarray
    final: Ch4Evaluation
    iterations: int
    converged: bool
    history: dict


def descend(problem: Ch4Problem, params: Ch4Params,
            callback: Callable[[Ch4Iteration], None] | None = None) -> Ch4Result:
    """Plain gradient descent (4.30–4.31) from (Θ_T0, M0) with the fixed step δ."""
    theta_t, mu = problem.theta0.copy(), problem.mu0.copy()
    keys = ("cost", "J1", "J2", "J3", "J4", "constraint_violation", "gradient_norm", "time_s")
    hist = {k: [] for k in keys}
    t0 = time.perf_counter()
    g0 = None
    converged = False
    it = 0
    while True:
        ev = evaluate(problem, theta_t, mu)
        gnorm = float(np.sqrt(np.sum(ev.grad_theta ** 2) + np.sum(ev.grad_mu ** 2)))
        g0 = gnorm if g0 is None else g0
        row = Ch4Iteration(iteration=it, cost=ev.cost, parts=ev.parts,
                           constraint_violation=ev.acceleration_residual_max, gradient_norm=gnorm,
                           time_s=time.perf_counter() - t0)
        for k in ("cost", "constraint_violation", "gradient_norm", "time_s"):
            hist[k].append(getattr(row, k))
        for k, val in ev.parts.items():
            hist[k].append(val)
        if callback is not None:
            callback(row)
        if gnorm <= params.gradient_tolerance * g0 and it > 0:
            converged = True
            break
        if it >= params.iterations:
            break
        theta_t = theta_t - params.step * ev.grad_theta
        mu = mu - params.step * ev.grad_mu
        it += 1
    history = {k: np.asarray(v, dtype=float) for k, v in hist.items()}
    return Ch4Result(theta_t=theta_t, mu=mu, final=ev, iterations=it, converged=converged,
                     history=history)


def knot_motion(problem: Ch4Problem, result: Ch4Result, orbit_problem: OrbitProblem,
                period_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(θ, θ̇, θ̈ (K, 2), τ (K,)) at the grid's knots: the human's knot states through T, θ̈ from the
    map's Jacobian along the human flow, τ = M interpolated periodically (module docstring)."""
    op = orbit_problem
    x = np.hstack([op.human_theta, op.human_theta_dot])
    x_dot = np.hstack([op.human_theta_dot, op.human_theta_ddot])
    smap = problem.state_map
    xi = smap.apply(result.theta_t, x)
    xa = smap.feature_rate(x, x_dot) @ result.theta_t.T
    t_knots = np.mod(op.grid.t0_s + op.grid.t_s, period_s)
    tau = np.interp(t_knots, problem.t_s, result.mu, period=period_s)
    return xi[:, :2], xi[:, 2:], xa[:, 2:], tau


def solve_ch4(problem: OrbitProblem, human: HumanMotion, params: Ch4Params = Ch4Params(),
              callback: Callable[[Ch4Iteration], None] | None = None) -> RobotTrajectory:
    """Convert ``human`` for ``problem.robot`` by the thesis' ch. 4 method and check the result.

    The motion satisfies the robot's dynamics only as well as the descent got J2 down: the returned
    trajectory's ``checks`` (equation-of-motion residual, periodicity after the impact map, floor
    forces, torque) are recomputed independently and are not forced.
    """
    ch4 = build_ch4(problem.robot, human, params)
    result = descend(ch4, params, callback)
    theta, theta_dot, theta_ddot, tau = knot_motion(ch4, result, problem, human.period_s)
    return orbit.trajectory_from_motion(problem, theta, theta_dot, theta_ddot, tau, method=METHOD,
                                        converged=result.converged, iterations=result.iterations,
                                        history=result.history)
