"""Thesis ch. 4 ("thesis-ch4") on the core: mapping-based motion conversion by gradient descent, on
n uniform samples of the core's problem (``sampled_cycle``).

Find the coefficients Θ_T of the state-space map ξ = T(x) = Θ_T φ(x̂) (``state_map``, 4.8–4.14) and
the robot inputs M = [μ_k] at the n representative points that minimise (4.25) with a hold term:

    J = Σ_k (w1 |J1k|² + w2 |J2k|² + w4 J4k² + w_p |Ck|² + w_v |Hk|²) + w3 Σ_h |J3h|²

    J1k = v_k − Θ_q φ'(x_k) ẋ_k                          velocity consistency (4.18, 4.26) [m/s, rad/s]
    J2k = Θ_T φ'(x_k) ẋ_k − (v_k, â(q_k, v_k, μ_k))     dynamics consistency (4.21, 4.27)
    J3h = r_j(t_h) − q_j(t_h)                            key poses (4.22, 4.28) [rad or m]
    J4k = E_r − E(ξ_k)                                   kinetic energy (4.24, 4.29) [J]
    Ck, Hk: the positions [m] and velocities J_h v [m/s] of what sample k's mode holds

- x = (r, ṙ) is the human state: the motion's reference coordinates (the retargeted motion joints;
  the tap dancer's θ1, θ2) and their rates, ẋ = (ṙ, r̈) from the reference's own derivatives.
- ξ = (q, v) is the core robot's *whole* state, floating base included (nq + nv rows of Θ_T);
  Θ_q, Θ_v its position and velocity rows. The map's rate along the human flow is
  ξ̇_A = Θ_T φ'(x) ẋ (the thesis' ξ̇_A; its position part is q̇ = v only when nq = nv).
- â is sample k's constrained forward dynamics in its mode (the source's contacts at that
  instant, the thesis' condition (a); ``constrained_forward`` through ``CycleDynamics``), with
  exact derivatives. J2's position rows are −J1 (q̇_A − v): (4.25) as written counts velocity
  consistency twice, and this module keeps it so. The EoM residual reported is J2's
  acceleration rows [m/s², rad/s²].
- J3: the key poses are the stance-switch instants t_h (every phase's start on the core's grid);
  the key-pose joints (``key_pose_joints``, default the tap dancer's leg angle "tilt") match
  the reference there. On the tap dancer this is the thesis' and the two-link version's key pose,
  θ1 = 0 at double support (the schedule's switches are the human's θ1 zero crossings), θ2 left
  free (which lets E_r reshape θ2, figs. 4.12–4.13).
- E = ½ vᵀ M(q) v, the whole body's kinetic energy; its q gradient from RNEA derivatives of a
  zero-gravity copy of the model (∂(M(q) v)/∂q).

What changed from the two-link version (and why):
- The robot state is the core's (q, v): the base coordinates the two-link minimal coordinates
  eliminated are rows of the map too, so nothing pins the stance foot except the dynamics'
  acceleration-level holds. The hold term (w_p, w_v, as ch. 5's and ch. 6's J_c on the same
  samples, ``CycleDynamics.hold_rows``) keeps the held points on the floor; the thesis has none
  (its pinned model holds them exactly). One smooth map over the cycle must put the base where
  either foot holds it, which is not smooth in x at a switch; what is left shows in the hold
  drift the checks report.
- Representative points: the cycle's n uniform samples from the grid's origin (a switch), each in
  its phase's mode; n = ``representative_points``, 40 by default, not the thesis' 20. The map has
  nq + nv rows of P features (8 × 23 for the tap dancer at ℓ = 5, twice the two-link version's
  rows) and 20 samples do not determine it: between them it is free, and the longer the descent
  the further the knots stray. Measured on tapdance-small (E_r = 0.1 J), the EoM residual at the
  knots after 300 / 1500 / 8000 iterations at n = 20: 1.8 / 7.1 / 17.2; at n = 40 after 1000
  iterations 1.67 (hold drift 2.5 mm), at n = 60 1.52 (1.8 mm) for 1.7 times the time. The key
  poses are extra points where only J3 is evaluated (the two-link version also summed J1, J2,
  J4 there).
- Θ_T0: the identity map on the motion joints (4.33: q_j = r_j, v_j = ṙ_j); the rows the human
  state does not name (the base) start as the least-squares affine function of x through the
  sampled start (``sample_cycle``: the reference with the holds met). M0: the start's torques,
  the robot's least-squares inverse dynamics on it (the two-link version's default, for the same
  reason: the human's torques, 4.34's M0 = U, are those of a 73.6 kg body).
  ``initial_inputs = "human"`` is refused: the core's reference carries no human torques.
- Step: "fixed" is the thesis' plain gradient descent (4.30–4.31) with the constant δ = ``step``,
  halved (and kept halved) whenever the cost rises, since δ tuned on the two-link body's units
  is not a stable step on the core's; "scaled" (default) is steepest descent in variables scaled
  by one factor per group — each row of Θ_T, each motor's inputs — the inverse RMS column norm of
  the residual Jacobian at the start, with the Gauss–Newton model's minimiser along it
  (× ``step_fraction``) as the step: the gradient is the same, the rows differ by orders of
  magnitude (base position against head velocity) and a single δ moves only the largest. One
  factor per column instead amplifies the directions the samples determine worst (measured at
  n = 20, 300 iterations: EoM residual at the knots 4.3 per column, 1.8 per row).
- Weights: the thesis' ones, but the key poses' 1e4 (``Ch4Weights``: a unit weight leaves them
  loose against the core's J2 and the hold term).
- Iterations: 1000 by default (thesis: 8000); at n = 40 one iteration is one constrained forward
  dynamics pass with derivatives over the samples (about 70 ms), and the cost has levelled off
  (J from 3.2e4 to 51 on tapdance-small).
- Refused: a schedule that travels (a map of the periodic human state is periodic: it cannot
  advance the base), nq ≠ nv (q̇ ≠ v), key-pose joints that are not motion joints, a reduced
  dimension above the human state's.

Output: the human state at the core grid's knot times mapped through T gives q and v (4.15–4.16);
a is the map's rate along the human flow, Θ_v φ'(x) ẋ (ξ̇_A's acceleration part), *not* the robot's
dynamics, so the trajectory's EoM residual measures how far the converted motion is from the
robot's dynamics; u is M linear between samples, periodic (``knot_torques``); forces by least
squares and checks recomputed (``sampled_cycle.knot_result``). The map is continuous in the human
state, so the motion has no impacts: the checks report them.

Measured with the defaults on tapdance-small (E_r = 0.1 J; README, "Experiments"): J from 3.2e4
to 59 in 1000 iterations (23 s), EoM residual at the knots 1.65, periodicity 0.086, hold drift
1.3 mm, min λn 31.5 N, |τ| ≤ 0.22 N·m, tracking RMS 3.45° / 1.60°, θ1 crossing zero 8 ms off the
human's switches; the two-link version had 1.6, 0.072, no drift (pinned), 31.8 N, 0.136 N·m,
2.73° / 0.24°, 1.8 ms. E_r = 0 J changes next to nothing (EoM residual 1.65, |τ| ≤ 0.22 N·m).

Gradient: J = R·R for the stacked weighted residual R; ∂R/∂(Θ_T, M) is exact (ξ_k is linear in
Θ_T through φ(x_k), ξ̇_A through φ'(x_k) ẋ_k; â's and λ's derivatives from ``constrained_forward``,
the holds' from ``point_kinematics``), ∇J = 2 (∂R)ᵀ R. No finite differences.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Annotated, Callable, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from pipeline.dynamics.eom import symmetric
from pipeline.errors import ParamError
from pipeline.optimise.motion_checks import KnotMotion
from pipeline.optimise.sampled_cycle import CycleDynamics, SampledCycle, knot_result, knot_torques
from pipeline.optimise.state_map import StateMap, state_map
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, NonNegative, Positive, stage_params

METHOD = "thesis-ch4"
INITIAL_INPUTS = ("robot_inverse_dynamics", "human")


@stage_params("optimise.thesis_ch4.weights")
class Ch4Weights:
    """Weights of the terms of (4.25) and of the hold term; the thesis' cost is ones on the four
    and no hold term. Each multiplies a sum of squares in its own units: w1 on (m/s, rad/s)², w2
    on those and (m/s², rad/s²)², w3 on (rad or m)², w4 on J², hold_position on m² (1e6: 1 mm
    as 1 rad/s², ch. 5's and ch. 6's), hold_velocity on (m/s)² (1e4: 1 cm/s as 1 rad/s²).

    key_pose is 1e4, not the thesis' 1: against the core's J2 (the base's rows included) and the
    hold term a unit weight leaves the key poses loose. Measured on tapdance-small (n = 40, 1000
    iterations): at 1 the leg angle at the switches ends 0.049 rad off the human's and θ1 crosses
    zero 36 ms off the human's switch instants; at 1e4, 0.0099 rad and 8 ms, with the EoM residual
    at the knots 1.65 instead of 1.67 and the hold drift 1.3 mm instead of 2.5 mm."""

    velocity: NonNegative = 1.0
    acceleration: NonNegative = 1.0
    key_pose: NonNegative = 1e4
    energy: NonNegative = 1.0
    hold_position: NonNegative = 1e6
    hold_velocity: NonNegative = 1e4


@stage_params("optimise.thesis_ch4")
class Ch4Params:
    """Parameters of the thesis-ch4 conversion (module docstring).

    Attributes:
        order: ℓ, highest power of the reduced state in φ (thesis: 5).
        reduced_dimension: dim x̂ (thesis: 4 → 2), at most the human state's 2 n_motion.
        representative_points: n, the uniform samples of the cycle (thesis: 20; 40 here, see the
            module docstring), at least 4.
        key_pose_joints: the motion joints whose reference the robot matches at the switches
            (J3); default the tap dancer's leg angle ("tilt", the thesis' θ1).
        step: δ of the "fixed" step (4.30–4.31), in (design variable)² per unit of J (thesis: 2e-7).
        step_rule: "scaled" (default: scaled steepest descent, Gauss–Newton step length) or
            "fixed" (the thesis' δ, halved on a rise).
        step_fraction: fraction of the Gauss–Newton step length taken by "scaled", in (0, 1].
        max_backtracks: halvings of a step that raises the cost.
        iterations: gradient steps (thesis: 8000; 1000 here, see the module docstring).
        reference_energy_j: E_r [J], constant over the cycle (thesis: 0.1 J; 0 J for figs. 4.12–4.13).
        weights: the terms' weights (``Ch4Weights``).
        initial_inputs: how M0 is formed: "robot_inverse_dynamics" (the start's least-squares
            inverse dynamics); "human" (M0 = U, eq. 4.34) is refused on the core.
        gradient_tolerance: stop (and report converged) once |∇J| ≤ this × |∇J| at the start.
    """

    order: Annotated[int, Field(ge=1)] = 5
    reduced_dimension: Annotated[int, Field(ge=1)] = 2
    representative_points: Annotated[int, Field(ge=4)] = 40
    key_pose_joints: tuple[str, ...] = ("tilt",)
    step: Positive = 2e-7
    step_rule: Literal["scaled", "fixed"] = "scaled"
    step_fraction: Annotated[float, Field(gt=0, le=1)] = 0.8
    max_backtracks: Count = 4
    iterations: Count = 1000
    reference_energy_j: NonNegative = 0.1
    weights: Ch4Weights = field(default_factory=Ch4Weights)
    initial_inputs: Literal[INITIAL_INPUTS] = "robot_inverse_dynamics"
    gradient_tolerance: NonNegative = 1e-6

    @property
    def samples(self) -> int:
        """n, the samples of the cycle the optimise stage builds (``representative_points``)."""
        return self.representative_points


class KineticEnergy:
    """E(q, v) = ½ vᵀ M(q) v [J] with ∂E/∂q = ½ vᵀ ∂(M(q) v)/∂q and ∂E/∂v = M(q) v."""

    def __init__(self, robot):
        self.model = pin.Model(robot.model)
        self.model.gravity.setZero()
        self.data = self.model.createData()

    def __call__(self, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        model, data = self.model, self.data
        mv = symmetric(pin.crba(model, data, q)) @ v
        pin.computeRNEADerivatives(model, data, q, np.zeros(model.nv), v)   # τ = M(q) v without gravity
        return 0.5 * float(v @ mv), 0.5 * (v @ np.array(data.dtau_dq)), mv


@dataclass(frozen=True)
class Ch4Evaluation:
    """J and its parts at (Θ_T, M), the residuals and, with derivatives, ∂R and ∇J.

    Attributes:
        cost: J = R·R; parts: {"J1", "J2", "J3", "J4", "Jc"} weighted sums of squares.
        residual: R; jacobian: ∂R/∂z (z = (Θ_T row-major, M sample-major)) or None.
        q, v: (n, nq), (n, nv) ξ_k; rate: (n, nq + nv) ξ̇_A; a_hat: (n, nv) â [m/s², rad/s²].
        eom: (n, nv) J2's acceleration rows v̇_A − â; key: (m,) J3 [rad or m]; energy_j: (n,) E(ξ_k).
        hold_error_m: the largest held-position residual [m].
    """

    cost: float
    parts: dict
    residual: np.ndarray
    q: np.ndarray
    v: np.ndarray
    rate: np.ndarray
    a_hat: np.ndarray
    eom: np.ndarray
    key: np.ndarray
    energy_j: np.ndarray
    hold_error_m: float
    jacobian: np.ndarray | None = None

    @property
    def gradient(self) -> np.ndarray:
        return 2.0 * self.jacobian.T @ self.residual

    @property
    def acceleration_residual_max(self) -> float:
        """max |J2's acceleration rows| [m/s², rad/s²]."""
        return float(np.max(np.abs(self.eom)))


class Ch4Problem:
    """The optimisation of (4.25) on a sampled cycle, built and not yet solved (module docstring).

    Attributes:
        cycle: the samples; robot; state_map: φ and T_x; x, x_dot: (n, d) human states and rates
        at the samples; key_t_s: (m_t,) switch instants after the grid's origin [s]; key_x:
        (m_t, d) the human states there; key_index: the key-pose joints' q indices; key_ref:
        (m_t, len(key_index)) their reference at the switches; features, feature_rates: (n, P)
        φ(x_k) and φ'(x_k) ẋ_k; key_features: (m_t, P); theta0 (nq + nv, P), mu0 (n, nu): the start.
    """

    def __init__(self, cycle: SampledCycle, params: Ch4Params):
        problem = cycle.problem
        robot = problem.robot
        self.cycle, self.params, self.robot = cycle, params, robot
        if params.initial_inputs == "human":
            raise ParamError('[optimise.thesis_ch4] initial_inputs = "human" (M0 = U, eq. 4.34) is not '
                             "available on the core: its reference carries no human torques; use "
                             '"robot_inverse_dynamics"')
        if problem.travel != "none":
            raise ParamError(f"[optimise] method = \"thesis-ch4\" cannot convert a schedule that travels "
                             f"({problem.travel!r}): its map of the periodic human state is periodic and "
                             f"cannot advance the base; use thesis-ch5, thesis-ch6 or sqp")
        if robot.nq != robot.nv:
            raise ParamError(f"[optimise] method = \"thesis-ch4\" needs nq = nv (q̇ = v along the map); "
                             f"robot {robot.name} has nq = {robot.nq}, nv = {robot.nv}")
        if cycle.reference_of is None:
            raise ParamError("thesis-ch4 needs the cycle's reference as a function of time (sample_cycle)")
        joints = tuple(robot.description.motion_joints)
        unknown = [j for j in params.key_pose_joints if j not in joints]
        if unknown:
            raise ParamError(f"[optimise.thesis_ch4] key_pose_joints names {', '.join(map(repr, unknown))}, "
                             f"not a motion joint of {robot.name}; its motion joints: {', '.join(joints)}")
        n_motion = len(joints)
        if params.reduced_dimension > 2 * n_motion:
            raise ParamError(f"[optimise.thesis_ch4] reduced_dimension = {params.reduced_dimension}: the "
                             f"human state (the {n_motion} motion joints and their rates) has "
                             f"{2 * n_motion} dimensions")
        self.nq, self.nv, self.nu, self.n = robot.nq, robot.nv, robot.nu, cycle.n
        self.D = self.nq + self.nv
        self.motion_index = list(robot.motion_index)
        g = problem.grid
        # the human state (r, ṙ) and its rate at the samples, over a dense cycle for the SVD
        ref = cycle.reference_of
        self.x, self.x_dot = self.human_state(cycle.t_s)
        dense = np.linspace(0.0, g.period_s, 200, endpoint=False)
        self.state_map: StateMap = state_map(np.hstack([ref(dense, 0), ref(dense, 1)]), order=params.order,
                                             rank=params.reduced_dimension)
        self.P = self.state_map.n_features
        self.features = self.state_map.features(self.x)
        self.feature_rates = self.state_map.feature_rate(self.x, self.x_dot)
        self.key_t_s = np.unique(g.t_s[g.start])
        self.key_x = self.human_state(self.key_t_s)[0]
        self.key_features = self.state_map.features(self.key_x)
        self.key_index = [self.motion_index[joints.index(j)] for j in params.key_pose_joints]
        self.key_ref = ref(self.key_t_s, 0)[:, [joints.index(j) for j in params.key_pose_joints]]
        self.dyn = CycleDynamics(cycle)
        self.energy = KineticEnergy(robot)
        self.theta0 = self._identity_start()
        self.mu0 = np.asarray(cycle.u, dtype=float).copy()
        self.m = self.D * self.P + self.n * self.nu
        self.scale = np.ones(self.m)
        if params.step_rule == "scaled":
            # one scale per group — each row of Θ_T (one coordinate of ξ), each motor's μ — the inverse
            # RMS column norm of ∂R/∂z at the start (per column, the poorly determined directions
            # of the map between the samples would be the ones amplified)
            norms = np.linalg.norm(self.evaluate(self.pack(self.theta0, self.mu0)).jacobian, axis=0)
            k = self.D * self.P
            groups = [slice(i * self.P, (i + 1) * self.P) for i in range(self.D)] + \
                [np.arange(k + i, self.m, self.nu) for i in range(self.nu)]
            for grp in groups:
                rms = float(np.sqrt(np.mean(norms[grp] ** 2)))
                self.scale[grp] = 1.0 / rms if rms > 0.0 else 1.0

    def human_state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, ẋ) (len(t), 2 n_motion) at times t after the grid's origin: x = (r, ṙ), ẋ = (ṙ, r̈)."""
        r, rd, rdd = (self.cycle.reference_of(t, d) for d in (0, 1, 2))
        return np.hstack([r, rd]), np.hstack([rd, rdd])

    def _identity_start(self) -> np.ndarray:
        """Θ_T0: the identity on the motion joints (4.33); the other rows the least-squares affine
        function of x through the sampled start's q, v."""
        c, nm = self.cycle, len(self.motion_index)
        theta = np.zeros((self.D, self.P))
        affine = self.features[:, :1 + 2 * nm]
        start = np.hstack([c.q, c.v])
        fit, *_ = np.linalg.lstsq(affine, start, rcond=None)
        theta[:, :1 + 2 * nm] = fit.T
        for m, i in enumerate(self.motion_index):
            for row, col in ((i, 1 + m), (self.nq + i, 1 + nm + m)):
                theta[row, :] = 0.0
                theta[row, col] = 1.0
        return theta

    # -- layout ---------------------------------------------------------------------------------
    def pack(self, theta: np.ndarray, mu: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(theta).reshape(-1), np.asarray(mu).reshape(-1)])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Θ_T (nq + nv, P), M (n, nu)) of z."""
        k = self.D * self.P
        return z[:k].reshape(self.D, self.P), z[k:].reshape(self.n, self.nu)

    # -- the cost -------------------------------------------------------------------------------
    def evaluate(self, z: np.ndarray, derivatives: bool = True) -> Ch4Evaluation:
        """J of (4.25) with the hold term at z, and with ``derivatives`` its residual's Jacobian."""
        w, n, nq, nv, nu, D = self.params.weights, self.n, self.nq, self.nv, self.nu, self.D
        theta, mu = self.unpack(z)
        xi = self.features @ theta.T                     # (n, D)
        rate = self.feature_rates @ theta.T              # (n, D) ξ̇_A
        Q, V = xi[:, :nq], xi[:, nq:]
        steps = self.dyn.forward(Q, V, mu, derivatives)
        a_hat = np.array([s.a for s in steps])
        key_xi = self.key_features @ theta.T
        s1, s2, s3, s4, sp, sv = (np.sqrt(x) for x in (w.velocity, w.acceleration, w.key_pose, w.energy,
                                                        w.hold_position, w.hold_velocity))
        j1 = V - rate[:, :nq]
        eom = rate[:, nq:] - a_hat
        j3 = self.key_ref - key_xi[:, self.key_index]
        en = [self.energy(Q[k], V[k]) for k in range(n)]
        e = np.array([x[0] for x in en])
        j4 = self.params.reference_energy_j - e
        pos, vel = self.dyn.hold_rows(Q, V)
        blocks = [s1 * j1.reshape(-1), s2 * (-j1).reshape(-1), s2 * eom.reshape(-1), s3 * j3.reshape(-1),
                  s4 * j4, sp * pos.value, sv * vel.value]
        R = np.concatenate(blocks)
        sq = [float(b @ b) for b in blocks]
        parts = {"J1": sq[0], "J2": sq[1] + sq[2], "J3": sq[3], "J4": sq[4], "Jc": sq[5] + sq[6]}
        common = dict(cost=float(R @ R), parts=parts, residual=R, q=Q, v=V, rate=rate, a_hat=a_hat, eom=eom,
                      key=j3.reshape(-1), energy_j=e,
                      hold_error_m=float(np.max(np.abs(pos.value), initial=0.0)))
        if not derivatives:
            return Ch4Evaluation(**common)
        # each row: its point (sample k, or n + h for a key pose), ∂/∂ξ (D,), ∂/∂ξ̇_A (D,), ∂/∂μ (nu,)
        rows_k, Gx, Ga, Gu = [], [], [], []

        def add(k, gx=None, ga=None, gu=None):
            r = len(k)
            rows_k.append(np.asarray(k, dtype=int))
            Gx.append(np.zeros((r, D)) if gx is None else gx)
            Ga.append(np.zeros((r, D)) if ga is None else ga)
            Gu.append(np.zeros((r, nu)) if gu is None else gu)

        ks = np.repeat(np.arange(n), nv)                 # sample-major rows (k, j)
        eye_v = np.tile(np.eye(nv), (n, 1))              # (n nv, nv)
        zq = np.zeros((n * nv, nq))
        add(ks, s1 * np.hstack([zq, eye_v]), -s1 * np.hstack([eye_v, zq]))            # J1
        add(ks, -s2 * np.hstack([zq, eye_v]), s2 * np.hstack([eye_v, zq]))            # J2, q̇_A − v
        da_q = np.concatenate([s.da[0] for s in steps])  # (n nv, nq)
        da_v = np.concatenate([s.da[1] for s in steps])
        da_u = np.concatenate([s.da[2] for s in steps])
        add(ks, -s2 * np.hstack([da_q, da_v]), s2 * np.hstack([np.zeros((n * nv, nq)), eye_v]), -s2 * da_u)
        mk = self.key_ref.shape[1]
        gk = np.zeros((j3.size, D))
        gk[np.arange(j3.size), np.tile(self.key_index, self.key_ref.shape[0])] = -s3
        add(n + np.repeat(np.arange(self.key_ref.shape[0]), mk), gk)                   # J3
        add(np.arange(n), -s4 * np.array([np.concatenate([x[1], x[2]]) for x in en]))  # J4
        if pos.value.size:
            add(pos.k, sp * np.hstack([pos.dq, np.zeros((pos.value.size, nv))]))
        if vel.value.size:
            add(vel.k, sv * np.hstack([vel.dq, vel.dv]))
        K, Gx, Ga, Gu = (np.concatenate(x) for x in (rows_k, Gx, Ga, Gu))
        phi = np.vstack([self.features, self.key_features])
        rates = np.vstack([self.feature_rates, np.zeros_like(self.key_features)])
        jt = np.einsum("ri,rp->rip", Gx, phi[K]) + np.einsum("ri,rp->rip", Ga, rates[K])
        jac = np.zeros((R.size, self.m))
        jac[:, :D * self.P] = jt.reshape(R.size, -1)
        on_sample = K < n
        for i in range(nu):
            r = np.nonzero(on_sample)[0]
            jac[r, D * self.P + K[r] * nu + i] += Gu[r, i]
        if pos.value.size and pos.k_prev is not None:          # a sticking point's previous sample
            start = R.size - vel.value.size - pos.value.size
            has = np.nonzero(pos.k_prev >= 0)[0]
            g_prev = np.zeros((has.size, D))
            g_prev[:, :nq] = sp * pos.dq_prev[has]
            jac[start + has, :D * self.P] += np.einsum("ri,rp->rip", g_prev, phi[pos.k_prev[has]]).reshape(has.size, -1)
        return Ch4Evaluation(**common, jacobian=jac)


@dataclass(frozen=True)
class Ch4Iteration:
    """One descent step (passed to the callback; the history holds the same fields as arrays):
    cost J; its parts J1..J4, Jc; constraint_violation: max |v̇_A − â| [m/s², rad/s²];
    hold_error_m [m]; max_abs_key [rad or m]; gradient_norm; step_length; time_s since the start."""

    iteration: int
    cost: float
    J1: float
    J2: float
    J3: float
    J4: float
    Jc: float
    constraint_violation: float
    hold_error_m: float
    max_abs_key: float
    gradient_norm: float
    step_length: float
    time_s: float


def _row(it: int, ev: Ch4Evaluation, step: float, t0: float) -> Ch4Iteration:
    return Ch4Iteration(iteration=it, cost=ev.cost, **ev.parts, constraint_violation=ev.acceleration_residual_max,
                        hold_error_m=ev.hold_error_m, max_abs_key=float(np.max(np.abs(ev.key), initial=0.0)),
                        gradient_norm=float(np.linalg.norm(ev.gradient)), step_length=step,
                        time_s=time.perf_counter() - t0)


def descend(p: Ch4Problem, callback: Callable[[Ch4Iteration], None] | None = None
            ) -> tuple[np.ndarray, list[Ch4Iteration], bool]:
    """Gradient descent (4.30–4.31) from (Θ_T0, M0): (z, per-iteration rows, converged)."""
    params = p.params
    t0 = time.perf_counter()
    z = p.pack(p.theta0, p.mu0)
    ev = p.evaluate(z)
    rows = [_row(0, ev, 0.0, t0)]
    if callback:
        callback(rows[0])
    g0 = rows[0].gradient_norm
    delta = params.step
    converged = False
    for it in range(1, params.iterations + 1):
        grad = ev.gradient
        if params.step_rule == "fixed":
            d, t = -grad, delta
        else:
            d = -(p.scale ** 2) * grad
            jd = ev.jacobian @ d
            curvature = 2.0 * float(jd @ jd)
            t = params.step_fraction * (-float(grad @ d) / curvature if curvature > 0.0 else 0.0)
        for attempt in range(params.max_backtracks + 1):
            z_new = z + t * d
            ev_new = p.evaluate(z_new)
            if ev_new.cost <= ev.cost or attempt == params.max_backtracks:
                break
            t *= 0.5
        if params.step_rule == "fixed":
            delta = t
        z, ev = z_new, ev_new
        rows.append(_row(it, ev, t, t0))
        if callback:
            callback(rows[-1])
        if rows[-1].gradient_norm <= params.gradient_tolerance * g0:
            converged = True
            break
    return z, rows, converged


def _history(rows: list[Ch4Iteration]) -> dict:
    return {k: np.array([getattr(r, k) for r in rows], dtype=float) for k in Ch4Iteration.__dataclass_fields__}


def knot_motion(p: Ch4Problem, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(q, v, a, u) at the core grid's knots: the human's knot states through T, a the map's rate
    along the human flow, u = M linear between samples (module docstring)."""
    theta, mu = p.unpack(z)
    x, x_dot = p.human_state(p.cycle.problem.grid.t_s)
    xi = p.state_map.features(x) @ theta.T
    rate = p.state_map.feature_rate(x, x_dot) @ theta.T
    return xi[:, :p.nq], xi[:, p.nq:], rate[:, p.nq:], knot_torques(p.cycle, mu)


def solve_ch4(cycle: SampledCycle, params: Ch4Params, tracking: np.ndarray, human_switch_times_s,
              callback: Callable[[Ch4Iteration], None] | None = None) -> tuple[RobotTrajectory, KnotMotion]:
    """Thesis ch. 4 on a sampled cycle; the result's checks are the core's, recomputed.
    ``tracking`` is not used: the map starts at the identity and J has no tracking term (the
    thesis' cost); the key poses tie the motion to the human at the switches."""
    p = Ch4Problem(cycle, params)
    z, rows, converged = descend(p, callback)
    q, v, a, u = knot_motion(p, z)
    return knot_result(cycle, q, v, a, u, method=METHOD, converged=converged, iterations=len(rows) - 1,
                       history=_history(rows), human_switch_times_s=human_switch_times_s)
