"""The orbit problem posed for Crocoddyl (a baseline to benchmark the SQP against).

Needs Crocoddyl 3.2.1 in an interpreter with pin 4.0.0 (its wheel is built against libpinocchio
4.0.0; benchmarks/README.md says how to make that side interpreter). Crocoddyl is imported lazily,
so this module imports without it and ``require_crocoddyl`` says what is missing.

The same hybrid cycle as ``orbit_transcription`` on the same ``HybridGrid``, as a multiple-shooting
optimal-control problem solved by box-FDDP:

- state x = (q, v) of the full planar base, q = (x, z, θ1, θ2); control u = head torque τ [N·m];
- each stance interval is an ``IntegratedActionModelEuler`` (semi-implicit Euler, step = the
  phase's Δt) of a ``DifferentialActionModelContactFwdDynamics`` with a ``ContactModel2D`` (x–z) on
  the stance foot; the actuation is ``HeadActuation`` below: Sᵀu on the head joint only, minus the
  URDF's viscous damping D v (Crocoddyl's forward dynamics has no joint damping of its own);
- at each switch an ``ActionModelImpulseFwdDynamics`` (plastic, restitution 0) with an
  ``ImpulseModel3D`` on the touching-down foot — Crocoddyl 3.2.1 has no 2-D impulse model; on a
  planar base the 3-D impulse's y row of the Jacobian is identically zero, so a 1e-12 damping of
  JMinvJt makes its y impulse exactly zero and the x–z impulse is the plastic impact map's;
- node layout: the shooting problem's states xs[0..K−1] are the grid's K knots (the last knot of
  each phase is the pre-impact state, the impulse node maps it to the next phase's first knot),
  xs[K] is the post-impact state after the cycle's last switch.

Costs (the SQP's, as far as the formulation allows):
- tracking w1 ((θ1 − θ1ʰ)/A1)² + w2 ((θ2 − θ2ʰ)/A2)² and effort wτ (τ/τ_max)², each with the factor
  1/K of ``orbit_transcription``'s (1/K) Σ_k, at every knot (running nodes integrate l·Δt, so their
  weights are divided by Δt; impulse nodes carry the tracking term only, they have no control);
- NOT posed: the torque-rate term wṫ ((τ_{k+1} − τ_k)/τ_max)² — a Crocoddyl cost sees one node's
  (x, u) only, the previous control is not available without augmenting the state;
- touchdown: the swing foot at its floor anchor at each phase's last knot — a quadratic penalty
  (the SQP has it as a hard equality θ1 = 0);
- periodicity: Crocoddyl's shooting problem has a FIXED initial state x0 and no periodic
  constraint, so x0 is the human's state at the cycle origin (the SQP optimises it) and a
  terminal quadratic penalty ties the final post-impact state xs[K] to x0;
- torque limits |τ| ≤ τ_max are control boxes (box-FDDP); the floor-force, friction, swing-foot
  clearance and head-range inequalities are not posed (FDDP has no state or force inequalities):
  they are only measured afterwards.

Binary compatibility: the Crocoddyl 3.2.1 wheels are built against libpinocchio 4.0.0 and read a
4.1.0 ``pinocchio.Model`` with the wrong layout (gravity reads as zero, contact dynamics crash).
``check_compatible`` detects this before anything is solved. With the project's pin 4.1.0 the
solve therefore runs in a side interpreter that has pin 4.0.0 and crocoddyl 3.2.1:
``run_payload`` is the whole solve as arrays in, arrays out, and ``python -m
pipeline.optimise.crocoddyl_problem IN.npz OUT.npz`` runs it there (that side needs only numpy,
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
from pipeline.robots.model import RIGHT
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

    Attributes:
        periodicity_weight: weight on ½‖xs[K] − x0‖² (dimensionless per unit of m, rad, m/s, rad/s).
        touchdown_weight: weight on ½‖foot − anchor‖² (x, z) [1/m²] at each pre-impact knot.
        contact_gains: ContactModel2D's Baumgarte gains (position, velocity).
        max_iterations: box-FDDP iteration cap; stop_threshold: its ``th_stop``.
        init_regularization: the first iteration's regularisation (Crocoddyl's ``init_reg``).
    """

    periodicity_weight: float = 1e4
    touchdown_weight: float = 1e6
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
    foot_joint: int           # the feet's parent joint (the leg's tilt joint)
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
    gains = np.asarray(settings.contact_gains, dtype=float)

    def tracking_cost(costs, k: int, scale: float, nu: int):
        res = crocoddyl.ResidualModelState(state, human[k], nu)
        act = crocoddyl.ActivationModelWeightedQuad(2.0 * track * scale)
        costs.addCost("track", crocoddyl.CostModelResidual(state, act, res), 1.0)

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
            m = crocoddyl.ActionModelImpulseFwdDynamics(state, impulses, costs, 0.0, 1e-12, False)
            names.append("")
        else:
            p = 0 if side == int(grid.sides[0]) else 1
            dt = float(grid.dt[p])
            m = _stance_model(crocoddyl, state, actuation, robot, side, gains, nv)
            costs = m.costs
            tracking_cost(costs, k, 1.0 / (K * dt), 1)
            res = crocoddyl.ResidualModelControl(state, 1)
            act = crocoddyl.ActivationModelWeightedQuad(np.array([2.0 * w.effort / taumax ** 2 / (K * dt)]))
            costs.addCost("effort", crocoddyl.CostModelResidual(state, act, res), 1.0)
            m.u_lb, m.u_ub = np.array([-taumax]), np.array([taumax])
            m = crocoddyl.IntegratedActionModelEuler(m, dt)
            m.u_lb, m.u_ub = np.array([-taumax]), np.array([taumax])
            dynamic[k], dts[k] = True, dt
            names.append(f"foot_{side:+d}")
        models.append(m)
    x0 = human[0].copy() if x0 is None else np.asarray(x0, dtype=float).copy()
    # terminal node: post-impact state of the next cycle's first stance, tied to x0
    term = _stance_model(crocoddyl, state, actuation, robot, int(grid.sides[0]), gains, nv)
    res = crocoddyl.ResidualModelState(state, x0, 1)
    term.costs.addCost("periodicity", crocoddyl.CostModelResidual(state, res), settings.periodicity_weight)
    terminal = crocoddyl.IntegratedActionModelEuler(term, 0.0)
    shooting = crocoddyl.ShootingProblem(x0, models, terminal)
    xs = [h.copy() for h in human] + [x0.copy()]
    us = [np.array([tau0[k]]) if dynamic[k] else np.zeros(0) for k in range(K)]
    foot_joint = int(model.frames[robot.foot_frame[RIGHT]].parentJoint)
    return CrocoddylOrbit(problem=shooting, models=models, dynamic=dynamic, dt=dts, x0=x0,
                          xs_guess=xs, us_guess=us, contact_name=names, foot_joint=foot_joint,
                          keep=[actuation])


def _stance_model(crocoddyl, state, actuation, robot, side: int, gains, nv: int):
    contacts = crocoddyl.ContactModelMultiple(state, 1)
    anchor = stance.foot_anchor(robot, side)
    contacts.addContact(f"foot_{side:+d}", crocoddyl.ContactModel2D(
        state, robot.foot_frame[side], np.array([anchor[0], anchor[1]]), 1, gains))
    costs = crocoddyl.CostModelSum(state, 1)
    return crocoddyl.DifferentialActionModelContactFwdDynamics(state, actuation, contacts, costs, 0.0, False)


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
        # both report the force in the parent joint's frame (the leg): rotate it to the world
        rot = multibody.pinocchio.oMi[orbit.foot_joint].rotation
        f = rot @ np.asarray(cd.f.linear)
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


def payload(problem, settings: CrocoddylSettings, repeat: int = 1, warm_start=None,
            trace: bool = True) -> dict:
    """The arrays ``run_payload`` needs for ``problem`` (an ``orbit.OrbitProblem``); ``trace``: also
    re-solve once recording every iterate.
    ``warm_start``: optional (x0 (8,), xs (K+1, 8), us (K,)) replacing the human guess and x0."""
    g = problem.grid
    out = {f"grid_{k}": np.asarray(getattr(g, k)) for k in GRID_FIELDS}
    out.update(robot=np.array(problem.robot.name), human_theta=problem.human_theta,
               human_theta_dot=problem.human_theta_dot, human_theta_ddot=problem.human_theta_ddot,
               human_amplitude=problem.human_amplitude,
               weights=np.array([problem.weights.theta1, problem.weights.theta2, problem.weights.effort]),
               torque_limit_nm=np.array(problem.limits.torque_limit_nm), repeat=np.array(repeat),
               trace=np.array(bool(trace)))
    for k, val in asdict(settings).items():
        out[f"setting_{k}"] = np.asarray(val)
    if warm_start is not None:
        out["warm_x0"], out["warm_xs"], out["warm_us"] = (np.asarray(a, dtype=float) for a in warm_start)
    return out


def run_payload(arrays: dict) -> dict:
    """Build, check compatibility, solve ``repeat`` times (timed) and once more recording every
    iterate's knot values (for time-to-tolerance). Returns arrays only."""
    from pipeline.optimise.grid import HybridGrid
    from pipeline.robots.model import load_robot

    crocoddyl = require_crocoddyl()
    robot = load_robot(str(arrays["robot"]))
    check_compatible(robot.model)
    grid = HybridGrid(**{k: (arrays[f"grid_{k}"].item() if arrays[f"grid_{k}"].ndim == 0
                             else arrays[f"grid_{k}"]) for k in GRID_FIELDS})
    w = arrays["weights"]
    ns = types.SimpleNamespace
    problem = ns(robot=robot, grid=grid, human_theta=arrays["human_theta"],
                 human_theta_dot=arrays["human_theta_dot"], human_theta_ddot=arrays["human_theta_ddot"],
                 human_amplitude=arrays["human_amplitude"],
                 weights=ns(theta1=float(w[0]), theta2=float(w[1]), effort=float(w[2])),
                 limits=ns(torque_limit_nm=float(arrays["torque_limit_nm"])))
    settings = CrocoddylSettings(**{f.name: (tuple(arrays[f"setting_{f.name}"].tolist())
                                             if arrays[f"setting_{f.name}"].ndim else
                                             arrays[f"setting_{f.name}"].item())
                                    for f in CrocoddylSettings.__dataclass_fields__.values()})
    x0 = arrays.get("warm_x0")
    t0 = time.perf_counter()
    orbit = build(problem, settings, x0=x0)
    setup = time.perf_counter() - t0
    xs_init = us_init = None
    if "warm_xs" in arrays:
        xs_init = list(arrays["warm_xs"])
        us_init = [np.array([u]) if orbit.dynamic[k] else np.zeros(0)
                   for k, u in enumerate(arrays["warm_us"])]
    walls, result = [], None
    for _ in range(int(arrays["repeat"])):
        result = solve(orbit, settings, xs_init=xs_init, us_init=us_init)
        walls.append(result.solve_time_s)
    datas = [m.createData() for m in orbit.models]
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
    out = {f"final_{k}": getattr(final, k) for k in ("q", "v", "a", "tau", "force", "dynamic",
                                                     "impulse", "x_final")}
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
        proc = subprocess.run([python, "-m", "pipeline.optimise.crocoddyl_problem", src, dst],
                              cwd=repo_root, env=env, capture_output=True, text=True, timeout=timeout_s)
        if proc.returncode != 0:
            raise CrocoddylUnavailable(f"the Crocoddyl solve in {python} failed (exit {proc.returncode}): "
                                       f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''}")
        with np.load(dst) as z:
            return {k: z[k] for k in z.files}


def main(argv: list[str]) -> int:
    """``python -m pipeline.optimise.crocoddyl_problem IN.npz OUT.npz``."""
    if len(argv) != 2:
        print("usage: python -m pipeline.optimise.crocoddyl_problem IN.npz OUT.npz", file=sys.stderr)
        return 2
    with np.load(argv[0]) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(argv[1], **run_payload(arrays))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
