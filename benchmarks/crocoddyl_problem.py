"""The orbit problem posed for Crocoddyl (a baseline to benchmark the SQP against).

Needs Crocoddyl 3.2.1 in an interpreter with pin 4.0.0 (its wheel is built against libpinocchio
4.0.0; benchmarks/README.md says how to make that side interpreter). Crocoddyl is imported lazily,
so this module imports without it and ``require_crocoddyl`` says what is missing.

The same hybrid cycle as ``orbit_transcription`` on the same ``HybridGrid``, as a multiple-shooting
optimal-control problem solved by box-FDDP:

- state x = (q, v) of the full planar base, q = (x, z, θ1, θ2); control u = head torque τ [N·m];
- each stance interval is an ``IntegratedActionModelEuler`` (semi-implicit Euler, step = the
  phase's Δt) of a ``DifferentialActionModelContactFwdDynamics`` with a ``ContactModel3D`` in
  ``LOCAL_WORLD_ALIGNED`` axes on the stance foot, so its force λ is the world (x, y, z) floor force
  (a ``ContactModel2D`` gives λ in the foot's own axes, which tilt with the leg, and Crocoddyl's
  friction cone is fixed in those axes). The y row of the contact Jacobian is identically zero on
  the planar base; a JMinvJᵀ damping of 1e-12 (``contact_damping``) makes the y force exactly 0
  and leaves the x–z dynamics those of a 2-D contact (checked: the same solutions to round-off).
  The actuation is ``HeadActuation`` below: Sᵀu on the head joint only, minus the URDF's viscous
  damping D v (Crocoddyl's forward dynamics has no joint damping of its own);
- at each switch an ``ActionModelImpulseFwdDynamics`` (plastic, restitution 0) with an
  ``ImpulseModel3D`` on the touching-down foot — Crocoddyl 3.2.1 has no 2-D impulse model; the same
  1e-12 damping makes its y impulse exactly zero and the x–z impulse is the plastic impact map's;
- node layout: the shooting problem's states xs[0..K−1] are the grid's K knots (the last knot of
  each phase is the pre-impact state, the impulse node maps it to the next phase's first knot),
  xs[K] is the post-impact state after the cycle's last switch.

Costs (the SQP's, as far as the formulation allows; ``CrocoddylSettings`` holds every weight):
- tracking w1 ((θ1 − θ1ʰ)/A1)² + w2 ((θ2 − θ2ʰ)/A2)² and effort wτ (τ/τ_max)², each with the factor
  1/K of ``orbit_transcription``'s (1/K) Σ_k, at every knot (running nodes integrate l·Δt, so their
  weights are divided by Δt; impulse nodes carry the tracking term only, they have no control);
- NOT posed: the torque-rate term wṫ ((τ_{k+1} − τ_k)/τ_max)² — a Crocoddyl cost sees one node's
  (x, u) only, the previous control is not available without augmenting the state;
- touchdown: the swing foot at its floor anchor at each phase's last knot — a quadratic penalty
  (the SQP has it as a hard equality θ1 = 0);
- periodicity: Crocoddyl's shooting problem has a FIXED initial state x0 and no periodic
  constraint, so x0 is the human's state at the cycle origin (the SQP optimises it; a warm start
  replaces it with the warm start's knot 0) and a terminal quadratic penalty ties the final
  post-impact state xs[K] to x0;
- torque limits |τ| ≤ τ_max are control boxes (box-FDDP, exact);
- the SQP's other inequalities are quadratic-barrier penalties (``ActivationModelQuadraticBarrier``:
  ½‖r − clamp(r, lb, ub)‖², zero inside the bounds), at every running node, per knot like the
  other costs:
  - floor force: Crocoddyl's own ``ResidualModelContactFrictionCone`` on the world-aligned force
    with a ``FrictionCone`` (normal = world z, μ = ``OrbitLimits.friction_mu``, 4 facets, outer
    approximation, min_nforce = ``OrbitLimits.min_normal_force_n``): its rows are λx ∓ μ λz ≤ 0,
    λy ∓ μ λz ≤ 0 (λy ≡ 0) and λz ≥ f_min, i.e. exactly the SQP's |λt| ≤ μ λn and λn ≥ f_min;
    weight ``force_weight`` [1/N²];
  - swing-foot clearance: ``ResidualModelFrameTranslation`` of the swing foot, its height ≥ the
    floor (the anchor's z) at the phases' interior knots (not at the first knot after a touchdown,
    where it leaves the floor; the last knot is the impulse node); weight ``clearance_weight``
    [1/m²] (the SQP: side·θ1 ≥ 0, the same set);
  - head range: ``ResidualModelState`` with bounds on θ2 only; weight ``head_range_weight``
    [1/rad²].
  These are penalties, not constraints: where a bound is active at the optimum it is violated by
  about (the cost's gradient) / weight, and FDDP then converges slowly or stalls (with f_min or μ
  tightened until they bind, it stopped after 20–80 iterations with violations left). At the
  default limits none of them is active at the solutions it finds, so there they are exact.

Initial guesses (``payload``'s ``guess``): "human" (the human's states and the clipped
least-squares inverse-dynamics torques), "rollout" (the same torques rolled out from x0: no gaps,
but the open-loop rollout falls over within the first step), "warm" (any trajectory on the knots,
e.g. a thesis method's output or the SQP's orbit; its knot 0 becomes x0).

Binary compatibility: the Crocoddyl 3.2.1 wheels are built against libpinocchio 4.0.0 and read a
4.1.0 ``pinocchio.Model`` with the wrong layout (gravity reads as zero, contact dynamics crash).
``check_compatible`` detects this before anything is solved. With the project's pin 4.1.0 the
solve therefore runs in a side interpreter that has pin 4.0.0 and crocoddyl 3.2.1:
``run_payload`` is the whole solve as arrays in, arrays out, and ``python -m
benchmarks/crocoddyl_problem.py IN.npz OUT.npz`` runs it there (that side needs only numpy,
pinocchio and crocoddyl, with the repository root on PYTHONPATH). The caller then checks the
solution with its own Pinocchio.
"""
from __future__ import annotations

import sys
import time
import types
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np
import pinocchio as pin

from pipeline.robots import stance
from pipeline.robots.inverse_dynamics import least_squares_inverse_dynamics

INSTALL_HINT = "pip install 'pin==4.0.0' 'crocoddyl==3.2.1' 'numpy>=2,<3' (in a side interpreter)"


class CrocoddylUnavailable(ImportError):
    """Crocoddyl is missing, or cannot work with this interpreter's Pinocchio."""


def require_crocoddyl():
    """The ``crocoddyl`` module, or a ``CrocoddylUnavailable`` saying how to install it."""
    try:
        import crocoddyl
    except ImportError as err:  # depends on the environment
        raise CrocoddylUnavailable(
            f"the Crocoddyl baseline needs crocoddyl 3.2.1, which is not installed: "
            f"{INSTALL_HINT}, then pass its python as --crocoddyl-python or CROCODDYL_PYTHON "
            f"(benchmarks/README.md)") from err
    return crocoddyl


def check_compatible(model: pin.Model) -> None:
    """Raise ``CrocoddylUnavailable`` unless Crocoddyl's free forward dynamics on ``model`` equal
    ``pin.aba`` (they differ when the Crocoddyl binary was built against another Pinocchio ABI)."""
    crocoddyl = require_crocoddyl()
    state = crocoddyl.StateMultibody(model)
    act = crocoddyl.ActuationModelFull(state)
    dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, act, crocoddyl.CostModelSum(state, act.nu))
    rng = np.random.default_rng(0)
    q, v, u = (0.1 * rng.standard_normal(model.nv) for _ in range(3))
    d = dam.createData()
    dam.calc(d, np.concatenate([q, v]), u)
    ref = pin.aba(model, model.createData(), q, v, u)
    if not np.allclose(np.asarray(d.xout), ref, atol=1e-8):
        raise CrocoddylUnavailable(
            f"crocoddyl {getattr(crocoddyl, '__version__', '?')} does not work with pinocchio "
            f"{pin.__version__} in this interpreter (its forward dynamics disagree with pin.aba by "
            f"{np.max(np.abs(np.asarray(d.xout) - ref)):.3g}: a binary built against another "
            f"libpinocchio); use a side environment with pin 4.0.0 and crocoddyl 3.2.1 "
            f"(benchmarks/README.md)")


@dataclass(frozen=True)
class CrocoddylSettings:
    """Penalty weights and solver settings of the Crocoddyl formulation.

    Every weight below is per knot, like the SQP's (1/K) Σ_k: a running node's cost is divided by
    its Δt so that Crocoddyl's ∫ l dt gives weight · ½‖r‖² at that knot.

    Attributes:
        periodicity_weight: weight on ½‖xs[K] − x0‖² (dimensionless per unit of m, rad, m/s, rad/s).
        touchdown_weight: weight on ½‖foot − anchor‖² (x, z) [1/m²] at each pre-impact knot.
        force_weight: weight [1/N²] on ½‖A λ − clamp(A λ, lb, ub)‖² with (A, lb, ub) Crocoddyl's
            linearised friction cone on the world-aligned stance-foot force: λn ≥ f_min and
            |λt| ≤ μ λn (f_min, μ are the problem's ``OrbitLimits``); 0 leaves the forces free.
        clearance_weight: weight [1/m²] on ½ min(0, z_swing − z_floor)², the swing foot's height
            below the floor at interior knots of each phase; 0 leaves it free.
        head_range_weight: weight [1/rad²] on ½ (distance of θ2 outside the head range)².
        cone_facets: facets of the linearised cone (4: two of them are |λy| ≤ μ λn, with λy ≡ 0
            on the planar base; the outer approximation is used, so |λt| ≤ μ λn exactly).
        contact_damping: JMinvJᵀ damping of the stance contact dynamics, needed because the 3-D
            contact's y row is identically zero on the planar base (it makes λy exactly 0).
        contact_gains: the stance contact's Baumgarte gains (position, velocity).
        max_iterations: box-FDDP iteration cap; stop_threshold: its ``th_stop``.
        init_regularization: the first iteration's regularisation (Crocoddyl's ``init_reg``).
    """

    periodicity_weight: float = 1e4
    touchdown_weight: float = 1e6
    force_weight: float = 1.0
    clearance_weight: float = 1e6
    head_range_weight: float = 1e2
    cone_facets: int = 4
    contact_damping: float = 1e-12
    contact_gains: tuple = (0.0, 0.0)
    max_iterations: int = 200
    stop_threshold: float = 1e-12
    init_regularization: float = 1e-9


@dataclass
class CrocoddylOrbit:
    """The shooting problem and what is needed to read its solution back on the knots."""

    problem: object           # crocoddyl.ShootingProblem
    models: list              # running models, one per node 0..K−1
    dynamic: np.ndarray       # (K,) bool: node k integrates stance dynamics (False: impulse node)
    dt: np.ndarray            # (K,) node k's time step [s] (0 at impulse nodes)
    x0: np.ndarray            # (8,) fixed initial state
    xs_guess: list
    us_guess: list
    contact_name: list        # (K,) name of node k's contact ("" at impulse nodes)
    keep: list                # Python objects the C++ models point to


def _actuation_class(crocoddyl):
    class HeadActuation(crocoddyl.ActuationModelAbstract):
        """τ_gen = Sᵀ u − D v: one motor on the head joint, the URDF's viscous damping."""

        def __init__(self, state, selection: np.ndarray, damping: np.ndarray):
            crocoddyl.ActuationModelAbstract.__init__(self, state, 1)
            self.selection = np.asarray(selection, dtype=float)
            self.damping = np.asarray(damping, dtype=float)
            self.nv = state.nv

        def calc(self, data, x, u):
            data.tau[:] = self.selection * u[0] - self.damping * x[self.nv:]

        def calcDiff(self, data, x, u):
            pass  # constant derivatives, set once in createData

        def commands(self, data, x, tau):
            data.u[:] = tau[self.selection > 0]

        def torqueTransform(self, data, x, u):
            pass

        def createData(self):
            data = crocoddyl.ActuationDataAbstract(self)
            # eigenpy shows the (nv, 1) blocks as 1-D views of Crocoddyl's memory
            data.dtau_du[:] = self.selection.reshape(np.shape(data.dtau_du))
            dx = np.zeros((self.nv, 2 * self.nv))
            dx[:, self.nv:] = -np.diag(self.damping)
            data.dtau_dx[:, :] = dx
            data.Mtau[:] = self.selection.reshape(np.shape(data.Mtau))
            return data

    return HeadActuation


def full_state(robot, side: int, theta, theta_dot) -> np.ndarray:
    """(q, v) (8,) with foot ``side`` pinned."""
    q, v, _ = stance.pinned_state(robot, side, theta, theta_dot)
    return np.concatenate([q, v])


def build(problem, settings: CrocoddylSettings = CrocoddylSettings(), x0=None) -> CrocoddylOrbit:
    """The shooting problem for an ``orbit.OrbitProblem`` (see the module docstring); ``x0``
    replaces the human's state at the cycle origin as the fixed initial state."""
    crocoddyl = require_crocoddyl()
    robot, grid, w, lim = problem.robot, problem.grid, problem.weights, problem.limits
    model = robot.model
    state = crocoddyl.StateMultibody(model)
    nv, K = robot.nv, grid.knots
    Actuation = _actuation_class(crocoddyl)
    actuation = Actuation(state, robot.actuation, robot.damping)
    amp = problem.human_amplitude
    taumax = lim.torque_limit_nm
    # ½ rᵀ W r per unit time, times Δt, must give (1/K) w (r/A)²  →  W = 2 w / (A² K Δt)
    track = np.zeros(2 * nv)
    track[2], track[3] = w.theta1 / amp[0] ** 2, w.theta2 / amp[1] ** 2
    human = [full_state(robot, int(grid.phase[k]), problem.human_theta[k], problem.human_theta_dot[k])
             for k in range(K)]
    idr = least_squares_inverse_dynamics(robot, grid.phase, problem.human_theta,
                                         problem.human_theta_dot, problem.human_theta_ddot)
    tau0 = np.clip(idr.tau_nm, -taumax, taumax)
    cone = crocoddyl.FrictionCone(np.eye(3), float(lim.friction_mu), int(settings.cone_facets), False,
                                  float(lim.min_normal_force_n), np.inf)
    head_lo, head_hi = (float(h) for h in lim.head_limits_rad)
    starts = {int(s) for s in grid.start}

    def tracking_cost(costs, k: int, scale: float, nu: int):
        res = crocoddyl.ResidualModelState(state, human[k], nu)
        act = crocoddyl.ActivationModelWeightedQuad(2.0 * track * scale)
        costs.addCost("track", crocoddyl.CostModelResidual(state, act, res), 1.0)

    def barrier(lb, ub):
        return crocoddyl.ActivationModelQuadraticBarrier(
            crocoddyl.ActivationBounds(np.asarray(lb, dtype=float), np.asarray(ub, dtype=float)))

    def inequality_costs(costs, k: int, side: int, scale: float):
        """The SQP's inequalities as quadratic barriers (zero inside the bounds)."""
        if settings.force_weight > 0.0:
            res = crocoddyl.ResidualModelContactFrictionCone(state, robot.foot_frame[side], cone, 1)
            costs.addCost("friction_cone", crocoddyl.CostModelResidual(
                state, barrier(cone.lb, cone.ub), res), settings.force_weight * scale)
        if settings.clearance_weight > 0.0 and k not in starts:
            floor = float(stance.foot_anchor(robot, -side)[1])
            res = crocoddyl.ResidualModelFrameTranslation(state, robot.foot_frame[-side], np.zeros(3), 1)
            costs.addCost("clearance", crocoddyl.CostModelResidual(
                state, barrier([-np.inf, -np.inf, floor], [np.inf] * 3), res),
                settings.clearance_weight * scale)
        if settings.head_range_weight > 0.0:
            lb, ub = np.full(2 * nv, -np.inf), np.full(2 * nv, np.inf)
            lb[3], ub[3] = head_lo, head_hi
            res = crocoddyl.ResidualModelState(state, np.zeros(2 * nv), 1)
            costs.addCost("head_range", crocoddyl.CostModelResidual(state, barrier(lb, ub), res),
                          settings.head_range_weight * scale)

    models, dynamic, dts, names = [], np.zeros(K, dtype=bool), np.zeros(K), []
    ends = {int(e): p for p, e in enumerate(grid.end)}
    for k in range(K):
        side = int(grid.phase[k])
        if k in ends:   # pre-impact knot: the other foot touches down
            p = ends[k]
            new = -side
            costs = crocoddyl.CostModelSum(state, 0)
            tracking_cost(costs, k, 1.0 / K, 0)
            anchor = stance.foot_anchor(robot, new)
            foot = crocoddyl.ResidualModelFrameTranslation(
                state, robot.foot_frame[new], np.array([anchor[0], 0.0, anchor[1]]), 0)
            act = crocoddyl.ActivationModelWeightedQuad(np.array([1.0, 0.0, 1.0]))
            costs.addCost("touchdown", crocoddyl.CostModelResidual(state, act, foot),
                          settings.touchdown_weight)
            impulses = crocoddyl.ImpulseModelMultiple(state)
            impulses.addImpulse(f"impulse_{p}", crocoddyl.ImpulseModel3D(
                state, robot.foot_frame[new], pin.LOCAL_WORLD_ALIGNED))
            m = crocoddyl.ActionModelImpulseFwdDynamics(state, impulses, costs, 0.0,
                                                        float(settings.contact_damping), False)
            names.append("")
        else:
            p = 0 if side == int(grid.sides[0]) else 1
            dt = float(grid.dt[p])
            m = _stance_model(crocoddyl, state, actuation, robot, side, settings)
            costs = m.costs
            tracking_cost(costs, k, 1.0 / (K * dt), 1)
            res = crocoddyl.ResidualModelControl(state, 1)
            act = crocoddyl.ActivationModelWeightedQuad(np.array([2.0 * w.effort / taumax ** 2 / (K * dt)]))
            costs.addCost("effort", crocoddyl.CostModelResidual(state, act, res), 1.0)
            inequality_costs(costs, k, side, 1.0 / dt)
            m.u_lb, m.u_ub = np.array([-taumax]), np.array([taumax])
            m = crocoddyl.IntegratedActionModelEuler(m, dt)
            m.u_lb, m.u_ub = np.array([-taumax]), np.array([taumax])
            dynamic[k], dts[k] = True, dt
            names.append(f"foot_{side:+d}")
        models.append(m)
    x0 = human[0].copy() if x0 is None else np.asarray(x0, dtype=float).copy()
    # terminal node: post-impact state of the next cycle's first stance, tied to x0
    term = _stance_model(crocoddyl, state, actuation, robot, int(grid.sides[0]), settings)
    res = crocoddyl.ResidualModelState(state, x0, 1)
    term.costs.addCost("periodicity", crocoddyl.CostModelResidual(state, res), settings.periodicity_weight)
    terminal = crocoddyl.IntegratedActionModelEuler(term, 0.0)
    shooting = crocoddyl.ShootingProblem(x0, models, terminal)
    xs = [h.copy() for h in human] + [x0.copy()]
    us = [np.array([tau0[k]]) if dynamic[k] else np.zeros(0) for k in range(K)]
    return CrocoddylOrbit(problem=shooting, models=models, dynamic=dynamic, dt=dts, x0=x0,
                          xs_guess=xs, us_guess=us, contact_name=names, keep=[actuation])


def _stance_model(crocoddyl, state, actuation, robot, side: int, settings: CrocoddylSettings):
    """Contact forward dynamics with foot ``side`` held at its anchor by a world-aligned 3-D
    contact (its force is the world (x, y, z) floor force; y ≡ 0, see ``contact_damping``)."""
    contacts = crocoddyl.ContactModelMultiple(state, 1)
    anchor = stance.foot_anchor(robot, side)
    contacts.addContact(f"foot_{side:+d}", crocoddyl.ContactModel3D(
        state, robot.foot_frame[side], np.array([anchor[0], 0.0, anchor[1]]), pin.LOCAL_WORLD_ALIGNED,
        1, np.asarray(settings.contact_gains, dtype=float)))
    costs = crocoddyl.CostModelSum(state, 1)
    return crocoddyl.DifferentialActionModelContactFwdDynamics(
        state, actuation, contacts, costs, float(settings.contact_damping), False)


@dataclass(frozen=True)
class KnotSolution:
    """A Crocoddyl solution read on the knots (K of them; ``dynamic`` marks the nodes that integrate
    stance dynamics, the others are impulse nodes at the pre-impact knots).

    q, v: (K, 4); a: (K, 4) = (v_{k+1} − v_k)/Δt, the acceleration its semi-implicit Euler step
    applies (NaN at impulse nodes); tau: (K,) [N·m] (NaN at impulse nodes); force: (K, 2) stance-foot
    floor force, world (x, z) [N], from the contact model's data (NaN at impulse nodes); impulse:
    (P, 2) world (x, z) impulse of each touching-down foot [N·s]; x_final: (8,) xs[K].
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    force: np.ndarray
    dynamic: np.ndarray
    impulse: np.ndarray
    x_final: np.ndarray


def read_solution(orbit: CrocoddylOrbit, xs, us, datas=None) -> KnotSolution:
    """Knot values of (xs, us); forces are recomputed with ``datas`` (fresh ones if None)."""
    K = len(orbit.models)
    X = np.array([np.asarray(x) for x in xs])
    nq = X.shape[1] // 2
    q, v = X[:K, :nq].copy(), X[:K, nq:].copy()
    a = np.full((K, nq), np.nan)
    tau = np.full(K, np.nan)
    force = np.full((K, 2), np.nan)
    impulses = []
    datas = datas if datas is not None else [m.createData() for m in orbit.models]
    for k, (m, d) in enumerate(zip(orbit.models, datas)):
        m.calc(d, X[k], np.asarray(us[k]))
        if orbit.dynamic[k]:
            a[k] = (X[k + 1, nq:] - X[k, nq:]) / orbit.dt[k]
            tau[k] = float(np.asarray(us[k])[0])
            multibody = d.differential.multibody
            cd = multibody.contacts.contacts.todict()[orbit.contact_name[k]]
        else:
            multibody = d.multibody
            cd = next(iter(multibody.impulses.impulses.todict().values()))
        # both are LOCAL_WORLD_ALIGNED 3-D models: f.linear is the world (x, y, z) force/impulse
        f = np.asarray(cd.f.linear)
        if orbit.dynamic[k]:
            force[k] = (f[0], f[2])
        else:
            impulses.append((f[0], f[2]))
    return KnotSolution(q=q, v=v, a=a, tau=tau, force=force, dynamic=orbit.dynamic.copy(),
                        impulse=np.array(impulses), x_final=X[K].copy())


@dataclass
class CrocoddylResult:
    """Solution and per-iteration history ("time_s", "cost", "gap" = Crocoddyl's ffeas, "stop")."""

    xs: list
    us: list
    iterations: int
    converged: bool
    solve_time_s: float
    history: dict = field(default_factory=dict)


def solve(orbit: CrocoddylOrbit, settings: CrocoddylSettings = CrocoddylSettings(),
          on_iteration: Callable[[float, object], None] | None = None, xs_init=None,
          us_init=None) -> CrocoddylResult:
    """Box-FDDP from the human guess (or ``xs_init``/``us_init``). ``on_iteration(t, solver)`` is
    called after every iteration with the solve time so far [s]; its own time is excluded."""
    crocoddyl = require_crocoddyl()
    solver = crocoddyl.SolverBoxFDDP(orbit.problem)
    solver.th_stop = settings.stop_threshold
    hist = {"time_s": [], "cost": [], "gap": [], "stop": []}
    clock = {"t0": 0.0, "excluded": 0.0}

    class Recorder(crocoddyl.CallbackAbstract):
        def __init__(self):
            crocoddyl.CallbackAbstract.__init__(self)

        def __call__(self, s):
            entered = time.perf_counter()
            t = entered - clock["t0"] - clock["excluded"]
            hist["time_s"].append(t)
            hist["cost"].append(float(s.cost))
            hist["gap"].append(float(s.ffeas))
            hist["stop"].append(float(s.stoppingCriteria()))
            if on_iteration is not None:
                on_iteration(t, s)
            clock["excluded"] += time.perf_counter() - entered

    solver.setCallbacks([Recorder()])
    xs0 = orbit.xs_guess if xs_init is None else [np.asarray(x, dtype=float) for x in xs_init]
    us0 = orbit.us_guess if us_init is None else [np.asarray(u, dtype=float) for u in us_init]
    clock["t0"] = time.perf_counter()
    converged = solver.solve(xs0, us0, settings.max_iterations, False, settings.init_regularization)
    total = time.perf_counter() - clock["t0"] - clock["excluded"]
    return CrocoddylResult(xs=[np.array(x) for x in solver.xs], us=[np.array(u) for u in solver.us],
                           iterations=int(solver.iter), converged=bool(converged),
                           solve_time_s=total, history={k: np.array(v) for k, v in hist.items()})


# --- arrays in, arrays out: the same solve in this interpreter or in a side one ----------------

GRID_FIELDS = ("period_s", "t0_s", "sides", "intervals", "dt", "start", "end", "t_s", "phase")


GUESSES = ("human", "rollout", "warm")


def payload(problem, settings: CrocoddylSettings, repeat: int = 1, warm_start=None,
            trace: bool = True, guess: str | None = None) -> dict:
    """The arrays ``run_payload`` needs for ``problem`` (an ``orbit.OrbitProblem``); ``trace``: also
    re-solve once recording every iterate.

    ``guess`` (default "warm" with a ``warm_start``, else "human"):
    - "human": xs = the human's states, us = the clipped least-squares inverse-dynamics torques;
    - "rollout": the same us, xs = Crocoddyl's rollout of them from x0 (a dynamically feasible
      guess: no gaps);
    - "warm": ``warm_start`` = (x0 (8,), xs (K+1, 8), us (K,)), which also replaces x0."""
    guess = guess or ("warm" if warm_start is not None else "human")
    if guess not in GUESSES:
        raise ValueError(f"unknown Crocoddyl initial guess {guess!r}: expected one of {GUESSES}")
    if (guess == "warm") != (warm_start is not None):
        raise ValueError("a warm_start is needed for guess 'warm', and only for it")
    g, lim = problem.grid, problem.limits
    out = {f"grid_{k}": np.asarray(getattr(g, k)) for k in GRID_FIELDS}
    out.update(robot=np.array(problem.robot.name), human_theta=problem.human_theta,
               human_theta_dot=problem.human_theta_dot, human_theta_ddot=problem.human_theta_ddot,
               human_amplitude=problem.human_amplitude,
               weights=np.array([problem.weights.theta1, problem.weights.theta2, problem.weights.effort]),
               limits=np.array([lim.torque_limit_nm, lim.min_normal_force_n, lim.friction_mu,
                                *lim.head_limits_rad], dtype=float),
               repeat=np.array(repeat), trace=np.array(bool(trace)), guess=np.array(guess))
    for k, val in asdict(settings).items():
        out[f"setting_{k}"] = np.asarray(val)
    if warm_start is not None:
        out["warm_x0"], out["warm_xs"], out["warm_us"] = (np.asarray(a, dtype=float) for a in warm_start)
    return out


def run_payload(arrays: dict) -> dict:
    """Build, check compatibility, solve ``repeat`` times (timed) and once more recording every
    iterate's knot values (for time-to-tolerance). Returns arrays only; "guess_*" are the initial
    guess's knot values (``read_solution`` of it), so the caller can start its SQP there too."""
    from pipeline.optimise.grid import HybridGrid
    from pipeline.robots.model import load_robot

    crocoddyl = require_crocoddyl()
    robot = load_robot(str(arrays["robot"]))
    check_compatible(robot.model)
    grid = HybridGrid(**{k: (arrays[f"grid_{k}"].item() if arrays[f"grid_{k}"].ndim == 0
                             else arrays[f"grid_{k}"]) for k in GRID_FIELDS})
    w, lim = arrays["weights"], arrays["limits"]
    ns = types.SimpleNamespace
    problem = ns(robot=robot, grid=grid, human_theta=arrays["human_theta"],
                 human_theta_dot=arrays["human_theta_dot"], human_theta_ddot=arrays["human_theta_ddot"],
                 human_amplitude=arrays["human_amplitude"],
                 weights=ns(theta1=float(w[0]), theta2=float(w[1]), effort=float(w[2])),
                 limits=ns(torque_limit_nm=float(lim[0]), min_normal_force_n=float(lim[1]),
                           friction_mu=float(lim[2]), head_limits_rad=(float(lim[3]), float(lim[4]))))
    settings = CrocoddylSettings(**{f.name: (tuple(arrays[f"setting_{f.name}"].tolist())
                                             if arrays[f"setting_{f.name}"].ndim else
                                             arrays[f"setting_{f.name}"].item())
                                    for f in CrocoddylSettings.__dataclass_fields__.values()})
    guess = str(arrays["guess"])
    x0 = arrays.get("warm_x0")
    t0 = time.perf_counter()
    orbit = build(problem, settings, x0=x0)
    setup = time.perf_counter() - t0
    xs_init, us_init = list(orbit.xs_guess), list(orbit.us_guess)
    if guess == "warm":
        xs_init = [np.asarray(x, dtype=float) for x in arrays["warm_xs"]]
        us_init = [np.array([u]) if orbit.dynamic[k] else np.zeros(0)
                   for k, u in enumerate(arrays["warm_us"])]
    elif guess == "rollout":
        xs_init = [np.array(x) for x in orbit.problem.rollout(us_init)]
    datas = [m.createData() for m in orbit.models]
    start = read_solution(orbit, xs_init, us_init, datas)
    walls, result = [], None
    for _ in range(int(arrays["repeat"])):
        result = solve(orbit, settings, xs_init=xs_init, us_init=us_init)
        walls.append(result.solve_time_s)
    iterates = {"q": [], "v": [], "a": [], "tau": [], "force": [], "x_final": []}

    def record(t, solver):
        sol = read_solution(orbit, solver.xs, solver.us, datas)
        for key in iterates:
            iterates[key].append(getattr(sol, key))

    traced_time = np.zeros(0)
    if bool(arrays.get("trace", True)):
        traced_time = solve(orbit, settings, on_iteration=record, xs_init=xs_init,
                            us_init=us_init).history["time_s"]
    final = read_solution(orbit, result.xs, result.us, datas)
    fields = ("q", "v", "a", "tau", "force", "dynamic", "impulse", "x_final")
    out = {f"final_{k}": getattr(final, k) for k in fields}
    out.update({f"guess_{k}": getattr(start, k) for k in fields})
    out.update({f"iter_{k}": np.array(v) for k, v in iterates.items()})
    out.update({f"history_{k}": v for k, v in result.history.items()})
    out["traced_time_s"] = traced_time
    out.update(walls=np.array(walls), setup_s=np.array(setup), iterations=np.array(result.iterations),
               converged=np.array(result.converged), x0=orbit.x0,
               versions=np.array(f"crocoddyl {getattr(crocoddyl, '__version__', '?')}, "
                                 f"pinocchio {pin.__version__}"))
    return out


def run_in_interpreter(python: str, arrays: dict, workdir: str, repo_root: str,
                       timeout_s: float = 1800.0) -> dict:
    """``run_payload`` in another Python (one with crocoddyl and a compatible Pinocchio)."""
    import os
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        src, dst = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        np.savez(src, **arrays)
        env = dict(os.environ)
        env["PYTHONPATH"] = repo_root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        script = os.path.join(repo_root, "benchmarks", "crocoddyl_problem.py")
        proc = subprocess.run([python, script, src, dst],
                              cwd=repo_root, env=env, capture_output=True, text=True, timeout=timeout_s)
        if proc.returncode != 0:
            raise CrocoddylUnavailable(f"the Crocoddyl solve in {python} failed (exit {proc.returncode}): "
                                       f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''}")
        with np.load(dst) as z:
            return {k: z[k] for k in z.files}


def main(argv: list[str]) -> int:
    """``python -m benchmarks/crocoddyl_problem.py IN.npz OUT.npz``."""
    if len(argv) != 2:
        print("usage: python benchmarks/crocoddyl_problem.py IN.npz OUT.npz", file=sys.stderr)
        return 2
    with np.load(argv[0]) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(argv[1], **run_payload(arrays))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
