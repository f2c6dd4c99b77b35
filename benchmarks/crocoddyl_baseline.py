"""Benchmark (not a test): our SQP against Crocoddyl's box-FDDP on the same orbit problem.

Builds the default conversion problem (tap-dance robot Small, the default experiment's weights, N
samples per cycle), solves it with our SQP and with Crocoddyl (``benchmarks/crocoddyl_problem.py``:
same grid, contact phases, impacts, tracking weights, and the floor-force, friction, clearance and
head-range inequalities as barrier penalties; see that module for what Crocoddyl cannot pose),
checks every solution with OUR code (``pipeline.optimise.verify.eom_residual``, the impact map, the
limits) and prints a Markdown table, also written to ``reports/benchmarks/crocoddyl.md``.

The race is on the torque-rate-0 problem (Crocoddyl's cost), both solvers from the SAME initial
guess, for each of: the human guess (θʰ, θ̇ʰ and the least-squares inverse-dynamics torques), the
rollout of those torques (Crocoddyl's ``problem.rollout``; the SQP starts from its knot values),
and the outputs of thesis-ch5 and thesis-ch6 (run once for their own rows; Crocoddyl's fixed x0 is
then their knot 0). A speed ratio is given only where Crocoddyl's solution holds the orbit
(converged, inequalities kept, periodicity ≤ 1e-2) and both reached the 1e-6 tolerance. Each SQP
from a Crocoddyl guess runs in a child process with a time limit (``--sqp-time-limit``).

How the equation-of-motion residual is measured: M a + h + D v − Sᵀτ − J_footᵀλ (RNEA and
Pinocchio's frame Jacobian) at the knots, each method with its own transcription's acceleration —
the SQP's θ̈ knot variables (its collocation enforces the dynamics at the knots), Crocoddyl's
a_k = (v_{k+1} − v_k)/Δt (what its semi-implicit Euler step applies: the residual is zero exactly
when its gaps are closed and its contact forces are consistent) and λ from its contact model's
data. Crocoddyl has no dynamics at the two pre-impact knots (impulse nodes), so its residual is
over the other N knots. Neither measures the integration error between knots.

Crocoddyl 3.2.1 does not work inside this project's interpreter (pin 4.1.0; see
``crocoddyl_problem``'s docstring): give a side interpreter with pin 4.0.0 + crocoddyl 3.2.1 with
``--crocoddyl-python`` (or the CROCODDYL_PYTHON environment variable).

    .venv/bin/python benchmarks/crocoddyl_baseline.py [--samples 200] [--repeat 3]
        [--crocoddyl-python PATH] [--sqp-time-limit 300] [--no-warm-start-diagnostic]
"""
from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import queue
import time
from pathlib import Path

import numpy as np

from pipeline.errors import StageFailure
import crocoddyl_problem as cp
from pipeline.optimise import orbit
from pipeline.optimise.orbit_transcription import NVAR, TAU, TH, THD, THDD, LAM, OrbitLimits, OrbitWeights
from pipeline.optimise.sqp import SqpSettings, solve_sqp
from pipeline.optimise.verify import eom_residual, foot_positions
from pipeline.robots import impact as impact_map
from pipeline.robots import stance
from pipeline.robots.model import load_robot
from stages.import_motion import ImportParams, import_motion
from stages.optimise import OptimiseParams

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "reports" / "benchmarks"
TOL = 1e-6


# --- the problem and the independent checks -------------------------------------------------

def make_problem(samples: int, torque_rate: float | None = None, robot_name: str = "tapdance_small"):
    """(problem, human, params, settings): the default experiment's conversion at N = ``samples``."""
    human, _ = import_motion(ImportParams(samples_per_cycle=samples))
    p = OptimiseParams(robot=robot_name)
    robot = load_robot(robot_name)
    limits = OrbitLimits(p.torque_limit_nm or robot.torque_limit_nm, p.min_normal_force_n,
                         p.friction_mu, robot.head_limits_rad)
    rate = p.weight_torque_rate if torque_rate is None else torque_rate
    weights = OrbitWeights(p.weight_theta1, p.weight_theta2, p.weight_effort, rate)
    problem = orbit.build(robot, human, limits, weights)
    settings = SqpSettings(max_iterations=p.max_iterations, constraint_tolerance=p.constraint_tolerance,
                           step_tolerance=p.step_tolerance)
    return problem, human, p, settings


def violations(problem, q, tau, force, mask) -> dict:
    """How far a solution at the knots breaks the SQP's inequalities (0 when it keeps them):
    torque [N·m], λn ≥ f_min and |λt| ≤ μ λn [N] at the ``mask`` knots, and the swing foot's
    depth below the floor [m] at the interior knots of each phase."""
    robot, g, lim = problem.robot, problem.grid, problem.limits
    mask = np.asarray(mask, dtype=bool)
    lam = force[mask]
    feet = foot_positions(robot, q)
    interior = np.ones(g.knots, dtype=bool)
    interior[g.start] = False
    interior[g.end] = False
    depth = max([0.0] + [float(robot.foot_local[-int(g.phase[k])][1] - feet[-int(g.phase[k])][k][1])
                         for k in np.flatnonzero(interior)])
    return {
        "torque_violation_nm": float(max(0.0, np.max(np.abs(tau[mask])) - lim.torque_limit_nm)),
        "normal_violation_n": float(max(0.0, lim.min_normal_force_n - np.min(lam[:, 1]))),
        "friction_violation_n": float(max(0.0, np.max(np.abs(lam[:, 0]) - lim.friction_mu * lam[:, 1]))),
        "clearance_violation_m": depth,
    }


def knot_metrics(problem, q, v, a, tau, force, theta, theta_dot, mask) -> dict:
    """Our checks on a solution given at the K knots; ``mask`` selects the knots where the method
    imposes dynamics (EoM residual, forces, torque, friction are evaluated there)."""
    robot, g = problem.robot, problem.grid
    mask = np.asarray(mask, dtype=bool)
    res = eom_residual(robot, g.phase[mask], q[mask], v[mask], a[mask], tau[mask], force[mask])
    data = robot.new_data()
    period = 0.0
    for p in range(len(g.sides)):
        pre, post = int(g.end[p]), int(g.start[(p + 1) % len(g.sides)])
        imp = impact_map.impact(robot, data, int(g.phase[pre]), theta[pre], theta_dot[pre])
        period = max(period, float(np.max(np.abs(theta[post] - theta[pre]))),
                     float(np.max(np.abs(theta_dot[post] - imp.theta_dot_plus))))
    feet = foot_positions(robot, q)
    drift = max(float(np.max(np.abs(feet[int(g.phase[k])][k] - np.array([robot.foot_local[int(g.phase[k])][0], 0.0]))))
                for k in range(g.knots))
    m = {
        "eom_max": float(np.max(np.abs(res))),
        "eom_rms": float(np.sqrt(np.mean(res ** 2))),
        "min_normal_n": float(np.min(force[mask][:, 1])),
        "periodicity": period,
        "foot_drift_m": drift,
        "tracking_rms_deg": np.degrees(np.sqrt(np.mean((theta - problem.human_theta) ** 2, axis=0))),
        "max_abs_tau": float(np.max(np.abs(tau[mask]))),
    }
    m.update(violations(problem, q, tau, force, mask))
    return m


def sqp_knots(problem, x):
    """(q, v, a, tau, force, theta, theta_dot) at the knots from the SQP's variables."""
    y = np.asarray(x).reshape(problem.grid.knots, NVAR)
    K = problem.grid.knots
    q, v, a = (np.zeros((K, 4)) for _ in range(3))
    for k in range(K):
        q[k], v[k], a[k] = stance.pinned_state(problem.robot, int(problem.grid.phase[k]), y[k, TH],
                                               y[k, THD], y[k, THDD])
    return q, v, a, y[:, TAU].copy(), y[:, LAM].copy(), y[:, TH].copy(), y[:, THD].copy()


def sqp_eom_max(problem, x) -> float:
    q, v, a, tau, force, _, _ = sqp_knots(problem, x)
    return float(np.max(np.abs(eom_residual(problem.robot, problem.grid.phase, q, v, a, tau, force))))


def knot_vars(theta, theta_dot, theta_ddot, tau, force) -> np.ndarray:
    """The SQP's variable vector from knot values ((K, 2), (K, 2), (K, 2), (K,), (K, 2)); rows that
    are NaN (Crocoddyl's impulse nodes have no acceleration, torque or force) take the previous
    knot's values."""
    y = np.column_stack([theta, theta_dot, theta_ddot, tau, force]).astype(float)
    if not np.all(np.isfinite(y[0])):
        raise ValueError("initial guess: the first knot has no finite acceleration/torque/force")
    for k in range(1, y.shape[0]):
        bad = ~np.isfinite(y[k])
        y[k, bad] = y[k - 1, bad]
    return y.reshape(-1)


# --- the methods ----------------------------------------------------------------------------

def run_sqp(problem, settings, repeat: int, trace: bool = True, x_init=None) -> dict:
    """Timed SQP solves (best of ``repeat``), then (``trace``) one traced solve for time-to-tolerance.
    ``x_init``: the initial guess (the SQP's variable vector), default the human baseline."""
    t0 = time.perf_counter()
    program, _ = orbit.nlp(problem)
    if x_init is not None:
        program = dataclasses.replace(program, x0=np.asarray(x_init, dtype=float))
    setup = time.perf_counter() - t0
    walls, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = solve_sqp(program, settings)
        walls.append(time.perf_counter() - t0)
    # traced: the SQP evaluates its constraints at the accepted iterate just before the callback
    last = {"x": program.x0}

    def constraints(z):
        last["x"] = z
        return program.constraints(z)

    traced = dataclasses.replace(program, constraints=constraints)
    t_first = {"t": None}
    excluded = {"s": 0.0}

    started = {"t": 0.0}

    def callback(row):
        entered = time.perf_counter()
        if row.iteration == 0:
            started["t"] = entered
        if t_first["t"] is None and sqp_eom_max(problem, last["x"]) <= TOL and row.constraint_violation <= TOL:
            t_first["t"] = entered - started["t"] - excluded["s"]
        excluded["s"] += time.perf_counter() - entered

    if trace:
        solve_sqp(traced, settings, callback)
    q, v, a, tau, force, theta, theta_dot = sqp_knots(problem, result.x)
    m = knot_metrics(problem, q, v, a, tau, force, theta, theta_dot, np.ones(problem.grid.knots, bool))
    m.update(setup_s=setup, wall_s=min(walls), walls=walls, iterations=result.iterations,
             converged=result.converged, t_tol=t_first["t"])
    return m


def _sqp_child(out, problem, settings, repeat, x_init):
    try:
        out.put(("ok", run_sqp(problem, settings, repeat, x_init=x_init)))
    except StageFailure as err:
        out.put(("failed", str(err).splitlines()[0]))


def run_sqp_limited(problem, settings, repeat: int, limit_s: float, x_init=None) -> tuple[str, object]:
    """``run_sqp`` in a child process: ("ok", metrics), ("failed", why) when the SQP raised a
    ``StageFailure``, or ("timeout", why) when it had not finished within ``limit_s`` [s] (the
    child is then ended: a ProxSuite QP cannot be interrupted from Python)."""
    ctx = multiprocessing.get_context("fork")
    out = ctx.Queue()
    child = ctx.Process(target=_sqp_child, args=(out, problem, settings, repeat, x_init))
    child.start()
    try:
        return out.get(timeout=limit_s)
    except queue.Empty:
        return "timeout", f"not finished within {limit_s:.0f} s ({repeat} timed + 1 traced solve)"
    finally:
        if child.is_alive():
            child.terminate()
        child.join()


def crocoddyl_arrays(problem, settings, repeat, python, warm_start=None, trace=True, guess=None):
    arrays = cp.payload(problem, settings, repeat=repeat, warm_start=warm_start, trace=trace, guess=guess)
    if python:
        OUT_DIR.mkdir(parents=True, exist_ok=True)
        return cp.run_in_interpreter(python, arrays, str(OUT_DIR), str(REPO))
    return cp.run_payload(arrays)


def crocoddyl_metrics(problem, out: dict) -> dict:
    """Our checks on a ``run_payload`` result (this interpreter's Pinocchio, our code).

    ``t_tol``: the traced solve's time at the first iterate whose EoM residual AND inequality
    violations (torque, λn ≥ f_min, friction, swing clearance) are all ≤ ``TOL`` (the SQP's
    criterion minus the periodicity, which Crocoddyl only penalises); None if never."""
    K = problem.grid.knots
    mask = out["final_dynamic"].astype(bool)
    q, v = out["final_q"], out["final_v"]
    theta, theta_dot = q[:, 2:4].copy(), v[:, 2:4].copy()
    m = knot_metrics(problem, q, v, out["final_a"], out["final_tau"], out["final_force"], theta,
                     theta_dot, mask)
    # the cycle closes on the fixed x0 (xs[0]); xs[K] is where the last impulse really lands
    xK = out["final_x_final"]
    m["terminal_gap"] = float(np.max(np.abs(xK - out["x0"])))
    t_tol = None
    for i in range(out["iter_q"].shape[0]):
        iq, itau, iforce = out["iter_q"][i], out["iter_tau"][i], out["iter_force"][i]
        res = eom_residual(problem.robot, problem.grid.phase[mask], iq[mask], out["iter_v"][i][mask],
                           out["iter_a"][i][mask], itau[mask], iforce[mask])
        if np.max(np.abs(res)) <= TOL and max(violations(problem, iq, itau, iforce, mask).values()) <= TOL:
            t_tol = float(out["traced_time_s"][i])
            break
    walls = out["walls"].tolist()
    m.update(setup_s=float(out["setup_s"]), wall_s=min(walls), walls=walls,
             iterations=int(out["iterations"]), converged=bool(out["converged"]), t_tol=t_tol,
             versions=str(out["versions"]), K=K)
    return m


def guess_vars(out: dict) -> np.ndarray:
    """The SQP's variables for the initial guess Crocoddyl was started from (its "guess_*" knots)."""
    q, v = out["guess_q"], out["guess_v"]
    return knot_vars(q[:, 2:4], v[:, 2:4], out["guess_a"][:, 2:4], out["guess_tau"], out["guess_force"])


def trajectory_warm_start(traj) -> tuple[tuple, np.ndarray]:
    """(Crocoddyl warm start (x0, xs, us), the SQP's variables) from a ``RobotTrajectory`` on the
    problem's knots: x0 = its knot 0 (Crocoddyl's fixed initial state), xs[K] = x0."""
    X = np.hstack([traj.q, traj.v])
    warm = (X[0], np.vstack([X, X[:1]]), np.asarray(traj.tau_nm))
    return warm, knot_vars(traj.theta_rad, traj.theta_dot_rad_s, traj.theta_ddot_rad_s2, traj.tau_nm,
                           traj.contact_force_n)


def thesis_methods(problem, human) -> tuple[list[tuple[str, dict]], list[str], dict]:
    """Rows for every thesis method (``pipeline.optimise.methods``), and their trajectories by name
    (the warm starts). A method posed on the two-link problem is solved here on ``problem``; one
    posed on the core's sampled problem (thesis-ch5, thesis-ch6) is read from its experiment
    ``tapdance-small-<method>`` through the pipeline's cache (run up to optimise), and used when
    its knots are this problem's (same count and instants; the tap dancer's core and two-link
    models share the URDF's coordinates)."""
    from pipeline.engine.runner import run as run_experiment
    from pipeline.experiment import load_experiment
    from pipeline.optimise import methods

    rows, notes, trajs = [], [], {}
    for m in methods.METHODS.values():
        if m.problem == "core":
            continue
        try:
            t0 = time.perf_counter()
            if m.problem == "two-link":
                traj = m.solve(problem, human, getattr(OptimiseParams(method=m.name), m.params_table))
                wall = time.perf_counter() - t0
            else:
                out = run_experiment(load_experiment(f"tapdance-small-{m.name}"), until="optimise")
                traj = out.output("optimise").optimised
                wall = float(np.nan)
                t_knots = np.asarray(problem.grid.t0_s + problem.grid.t_s)
                if traj.q.shape[0] != problem.grid.knots or not np.allclose(traj.t_s, t_knots, atol=1e-9):
                    notes.append(f"{m.name}: its knots ({traj.q.shape[0]}) are not this problem's "
                                 f"({problem.grid.knots}); not compared")
                    continue
        except Exception as err:  # a method that fails: report, do not stop the benchmark
            notes.append(f"{m.name}: failed ({type(err).__name__}: {err})")
            continue
        mask = np.ones(problem.grid.knots, bool)
        metrics = knot_metrics(problem, traj.q, traj.v, traj.a, traj.tau_nm, traj.contact_force_n,
                               traj.theta_rad, traj.theta_dot_rad_s, mask)
        metrics.update(setup_s=float("nan"), wall_s=wall, walls=[wall], iterations=int(traj.iterations),
                       converged=bool(traj.converged), t_tol="n/a")
        rows.append((m.name, metrics))
        trajs[m.name] = traj
    return rows, notes, trajs


# --- the table ------------------------------------------------------------------------------

HEADER = ("| method | initial guess | setup [s] | wall [s] | iterations | time/iter [ms] | EoM max | "
          "EoM RMS | min λn [N] | torque viol. [N·m] | friction viol. [N] | clearance viol. [m] | "
          f"periodicity | t(EoM ≤ {TOL:.0e}) [s] | tracking RMS θ1, θ2 [°] |")


def row(name: str, guess: str, m: dict) -> str:
    per_it = 1e3 * m["wall_s"] / m["iterations"] if m["iterations"] else float("nan")
    t_tol = ("never" if m["t_tol"] is None else m["t_tol"] if isinstance(m["t_tol"], str)
             else f"{m['t_tol']:.3f}")
    tr = m["tracking_rms_deg"]
    setup = "–" if not np.isfinite(m["setup_s"]) else f"{m['setup_s']:.2f}"
    return (f"| {name} | {guess} | {setup} | {m['wall_s']:.3f} | "
            f"{m['iterations']}{'' if m['converged'] else ' (not conv.)'} "
            f"| {per_it:.1f} | {m['eom_max']:.1e} | {m['eom_rms']:.1e} | {m['min_normal_n']:.2f} "
            f"| {m['torque_violation_nm']:.1e} | {m['friction_violation_n']:.1e} "
            f"| {m['clearance_violation_m']:.1e} | {m['periodicity']:.1e} "
            f"| {t_tol} | {tr[0]:.2f}, {tr[1]:.2f} |")


def failed_row(name: str, guess: str, why: str) -> str:
    return f"| {name} | {guess} | {why} |" + " |" * (HEADER.count("|") - 4)


def holds_orbit(m: dict, problem) -> bool:
    """Whether a Crocoddyl solution is a usable orbit: converged, no inequality broken by more than
    ``TOL``, EoM ≤ ``TOL``, periodicity within 1e-2 (its penalty leaves ~1e-3)."""
    broken = max(m["torque_violation_nm"], m["normal_violation_n"], m["friction_violation_n"],
                 m["clearance_violation_m"])
    return bool(m["converged"] and broken <= TOL and m["eom_max"] <= TOL and m["periodicity"] <= 1e-2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3, help="timed solves per method (best reported)")
    ap.add_argument("--crocoddyl-python", default=os.environ.get("CROCODDYL_PYTHON", ""),
                    help="interpreter with pin 4.0.0 + crocoddyl 3.2.1 (default: this one)")
    ap.add_argument("--max-iterations", type=int, default=cp.CrocoddylSettings.max_iterations)
    ap.add_argument("--sqp-time-limit", type=float, default=300.0,
                    help="seconds allowed for each SQP row started from a Crocoddyl guess")
    ap.add_argument("--no-warm-start-diagnostic", action="store_true",
                    help="skip the extra Crocoddyl run started from the SQP's orbit")
    args = ap.parse_args()

    problem, human, _, settings = make_problem(args.samples)
    problem0, _, _, _ = make_problem(args.samples, torque_rate=0.0)
    print(f"problem: {problem.robot.name}, N = {args.samples}, K = {problem.grid.knots} knots, "
          f"period {problem.grid.period_s:.3f} s, |τ| ≤ {problem.limits.torque_limit_nm} N·m")
    rows, notes, races = [], [], []
    sqp = run_sqp(problem, settings, args.repeat)
    rows.append(row("SQP (ours), default weights (torque-rate 10)", "human", sqp))
    extra, extra_notes, trajs = thesis_methods(problem, human)

    # the same initial guess for both solvers, on the torque-rate-0 problem (Crocoddyl's cost)
    starts = [("human", "human: θʰ, θ̇ʰ, clipped ID τ", None, None)]
    starts.append(("rollout", "rollout of the ID τ from x0ʰ", None, None))
    for name in ("thesis-ch5", "thesis-ch6"):
        if name in trajs:
            warm, x_sqp = trajectory_warm_start(trajs[name])
            starts.append(("warm", f"{name} output (x0 = its knot 0)", warm, x_sqp))
    csettings = cp.CrocoddylSettings(max_iterations=args.max_iterations)
    for guess, label, warm, x_sqp in starts:
        print(f"initial guess: {label}", flush=True)
        try:
            out = crocoddyl_arrays(problem0, csettings, args.repeat, args.crocoddyl_python,
                                   warm_start=warm, guess=guess)
        except cp.CrocoddylUnavailable as err:
            notes.append(f"Crocoddyl: not available — {err}")
            break
        croc = crocoddyl_metrics(problem0, out)
        if guess == "rollout":
            x_sqp = guess_vars(out)
        status, s0 = run_sqp_limited(problem0, settings, args.repeat, args.sqp_time_limit, x_sqp)
        if status == "ok":
            rows.append(row("SQP (ours), torque-rate 0 (Crocoddyl's cost)", label, s0))
        else:
            rows.append(failed_row("SQP (ours), torque-rate 0 (Crocoddyl's cost)", label, f"{status}: {s0}"))
            notes.append(f"SQP from {label}: {status}: {s0}")
            s0 = {"status": status}
        rows.append(row("Crocoddyl BoxFDDP", label, croc))
        notes.append(f"Crocoddyl from {label}: final state vs fixed x0 {croc['terminal_gap']:.2e}, "
                     f"stance-foot drift {croc['foot_drift_m']:.1e} m, max |τ| {croc['max_abs_tau']:.3f} N·m, "
                     f"min λn {croc['min_normal_n']:.1f} N; "
                     + ("holds the orbit" if holds_orbit(croc, problem0) else "does NOT find the orbit"))
        races.append((label, s0, croc))
    if races:
        notes.insert(0, f"Crocoddyl: {races[0][2]['versions']}")
    if races and not args.no_warm_start_diagnostic:
        # diagnostic, not a race: start Crocoddyl on the SQP's own orbit (x0 = its first knot)
        program, _ = orbit.nlp(problem0)
        res = solve_sqp(program, settings)
        q, v, a, tau, force, theta, theta_dot = sqp_knots(problem0, res.x)
        X = np.hstack([q, v])
        warm = crocoddyl_arrays(problem0, csettings, 1, args.crocoddyl_python,
                                warm_start=(X[0], np.vstack([X, X[:1]]), np.nan_to_num(tau)))
        wm = crocoddyl_metrics(problem0, warm)
        rows.append(row("Crocoddyl BoxFDDP, diagnostic", "ON the SQP orbit (x0 = its knot 0)", wm))
        notes.append(f"diagnostic run: final state vs x0 {wm['terminal_gap']:.2e}, "
                     f"stance-foot drift {wm['foot_drift_m']:.1e} m")
    ratios = []
    for label, s0, croc in races:
        if "status" in s0 or s0["t_tol"] is None or croc["t_tol"] is None or not holds_orbit(croc, problem0):
            why = (f"the SQP {s0['status']}" if "status" in s0 else "the SQP never got there" if s0["t_tol"] is None
                   else "Crocoddyl does not find the orbit" if not holds_orbit(croc, problem0)
                   else "Crocoddyl never got there")
            ratios.append(f"from {label}: no ratio ({why})")
            continue
        ratios.append(f"from {label}: Crocoddyl / SQP time to {TOL:.0e} = {croc['t_tol']:.3f} / "
                      f"{s0['t_tol']:.3f} s = {croc['t_tol'] / s0['t_tol']:.2f}×; to convergence "
                      f"{croc['wall_s']:.3f} / {s0['wall_s']:.3f} s = {croc['wall_s'] / s0['wall_s']:.2f}× "
                      f"(target: SQP ≥ 10× faster)")
    rows += [row(n, "human (its own)", m) for n, m in extra]

    lines = [f"# SQP vs Crocoddyl on the orbit problem (N = {args.samples}, {problem.robot.name})", "",
             HEADER, "|" + "|".join(["---"] * (HEADER.count("|") - 1)) + "|"]
    lines += rows
    lines += ["", "Speed (same initial guess, torque-rate 0):"] + [f"- {r}" for r in ratios]
    lines += ["", "Thesis methods (stages.optimise.METHODS except \"sqp\"):"] + \
             [f"- {n}" for n in (extra_notes or [f"{len(extra)} row(s) above"])]
    lines += ["", "Notes:"] + [f"- {n}" for n in notes] + [
        "- wall = solver only, best of the timed solves; setup = building the problem; time/iter = wall / iterations.",
        "- EoM residual [N or N·m] from pipeline.optimise.verify.eom_residual at the knots where the method "
        "imposes dynamics (SQP: all K with its θ̈ variables; Crocoddyl: the N Euler knots with "
        "a = (v_{k+1} − v_k)/Δt and λ from its contact data).",
        f"- t(EoM ≤ {TOL:.0e}): solve time of the first iterate whose residual and inequality violations "
        "(torque, λn ≥ f_min, friction, swing clearance) are within tolerance — for the SQP every "
        "constraint, periodicity included; Crocoddyl only penalises periodicity — the check's own time excluded.",
        "- periodicity: max |θ⁺ − θ⁻|, |θ̇⁺ − Δ(θ⁻, θ̇⁻)| over both switches with our impact map; for Crocoddyl "
        "the cycle-closing switch compares the pre-impact knot with the FIXED x0.",
        "- clearance viol.: the swing foot's largest depth below the floor at the phases' interior knots.",
        "- Crocoddyl poses λn ≥ f_min, friction (its linearised cone), swing clearance and head range as "
        "quadratic-barrier penalties (CrocoddylSettings); it cannot pose the torque-rate cost, a free "
        "initial state / periodic constraint (terminal penalty instead) or a hard touchdown (penalty).",
        "- the thesis rows solve the default problem from their own start; their outputs are the warm starts."]
    text = "\n".join(lines) + "\n"
    print()
    print(text)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "crocoddyl.md").write_text(text, encoding="utf-8")
    print(f"written: {(OUT_DIR / 'crocoddyl.md').relative_to(REPO)}")


if __name__ == "__main__":
    main()
