"""Convert a human cycle into a hybrid periodic orbit of a pivot robot: problem, solve, result.

``build`` makes the NLP (``orbit_transcription``) from the human motion; ``solve_orbit`` runs the
SQP and checks the result independently (``verify``); ``human_baseline`` is the unoptimised human
data with the robot's least-squares inverse dynamics (what the thesis calls the data before
conversion).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from pipeline.mocap.motion import HumanMotion
from pipeline.optimise.grid import HybridGrid, hybrid_grid
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.optimise.orbit_transcription import (LAM, NVAR, TAU, TH, THD, THDD, OrbitLayout,
                                                   OrbitLimits, OrbitWeights, build_orbit_problem)
from pipeline.optimise.sqp import SqpIteration, SqpSettings, require_feasible, solve_sqp
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.optimise.verify import check_trajectory, eom_residual
from pipeline.robots import impact as impact_map
from pipeline.robots import stance
from pipeline.robots.inverse_dynamics import least_squares_inverse_dynamics
from pipeline.robots.model import RobotModel


@dataclass(frozen=True)
class OrbitProblem:
    """Everything that defines one conversion, before anything is solved."""

    robot: RobotModel
    grid: HybridGrid
    human_theta: np.ndarray      # (K, 2) [rad] at the knots
    human_theta_dot: np.ndarray  # (K, 2) [rad/s]
    human_theta_ddot: np.ndarray  # (K, 2) [rad/s²]
    human_amplitude: np.ndarray  # (2,) [rad]
    human_switch_times_s: np.ndarray
    limits: OrbitLimits
    weights: OrbitWeights
    subspace: np.ndarray | None = None  # (2, r) basis the angles must stay in (with ``subspace_mean``)
    subspace_mean: np.ndarray | None = None


def build(robot: RobotModel, human: HumanMotion, limits: OrbitLimits, weights: OrbitWeights,
          samples: int | None = None, subspace: tuple[np.ndarray, np.ndarray] | None = None) -> OrbitProblem:
    """The conversion problem for ``robot`` on one human cycle (N = ``samples`` or the human's)."""
    n = int(samples or human.t_s.shape[0])
    grid = hybrid_grid(human.period_s, human.switch_times_s, n)
    t = grid.t0_s + grid.t_s
    th, thd, thdd = (human.evaluate(np.mod(t, human.period_s), d) for d in (0, 1, 2))
    th[grid.start, 0] = 0.0   # the switch instants are the zero crossings of θ1 (to round-off)
    th[grid.end, 0] = 0.0
    amp = 0.5 * (human.theta_rad.max(axis=0) - human.theta_rad.min(axis=0))
    basis, mean = (subspace if subspace is not None else (None, None))
    return OrbitProblem(robot=robot, grid=grid, human_theta=th, human_theta_dot=thd,
                        human_theta_ddot=thdd, human_amplitude=amp,
                        human_switch_times_s=np.asarray(human.switch_times_s, dtype=float),
                        limits=limits, weights=weights, subspace=basis, subspace_mean=mean)


def _knot_vars(problem: OrbitProblem, theta, theta_dot, theta_ddot, tau, force) -> np.ndarray:
    return np.column_stack([theta, theta_dot, theta_ddot, tau, force]).reshape(-1)


def human_baseline(problem: OrbitProblem) -> RobotTrajectory:
    """The human angles as they are, with the robot's least-squares inverse dynamics as inputs."""
    g = problem.grid
    idr = least_squares_inverse_dynamics(problem.robot, g.phase, problem.human_theta,
                                         problem.human_theta_dot, problem.human_theta_ddot)
    return trajectory(problem, _knot_vars(problem, problem.human_theta, problem.human_theta_dot,
                                          problem.human_theta_ddot, idr.tau_nm, idr.contact_force_n),
                      method="human-unoptimised", converged=False, iterations=0, history={})


def nlp(problem: OrbitProblem) -> tuple[NonlinearProgram, OrbitLayout]:
    """The transcription, started from the human baseline (angles and inverse-dynamics inputs)."""
    base = human_baseline(problem)
    x0 = _knot_vars(problem, base.theta_rad, base.theta_dot_rad_s, base.theta_ddot_rad_s2,
                    base.tau_nm, base.contact_force_n)
    program, layout = build_orbit_problem(problem.robot, problem.grid, problem.human_theta,
                                          problem.human_amplitude, problem.limits,
                                          problem.weights, x0)
    if problem.subspace is not None:
        program = _restrict_to_subspace(program, layout, problem.subspace, problem.subspace_mean)
    return program, layout


def _restrict_to_subspace(program: NonlinearProgram, layout: OrbitLayout, basis: np.ndarray,
                          mean: np.ndarray) -> NonlinearProgram:
    """Add (I − Q Qᵀ)(θ_k − mean) = 0 at every knot: the angles stay in the SVD subspace."""
    proj = np.eye(2) - basis @ basis.T
    rows, cols, vals, rhs, labels = [], [], [], [], []
    r = 0
    for k in range(layout.knots):
        for i in range(2):
            if np.allclose(proj[i], 0.0):
                continue
            for j in range(2):
                rows.append(r), cols.append(layout.index(k, j)), vals.append(proj[i, j])
            rhs.append(float(proj[i] @ mean))
            labels.append(f"subspace[k={k},row={i}]")
            r += 1
    if r == 0:
        return program
    extra = sp.csc_matrix((vals, (rows, cols)), shape=(r, program.n))
    return NonlinearProgram(
        x0=program.x0, H=program.H, g=program.g, A=sp.vstack([program.A, extra], format="csc"),
        b=np.concatenate([program.b, rhs]), eq_labels=program.eq_labels + tuple(labels),
        C=program.C, l=program.l, u=program.u, ineq_labels=program.ineq_labels,
        constraints=program.constraints, nl_labels=program.nl_labels,
        variable_scale=program.variable_scale)


def trajectory(problem: OrbitProblem, x: np.ndarray, *, method: str, converged: bool,
               iterations: int, history: dict) -> RobotTrajectory:
    """Decode knot variables into a ``RobotTrajectory`` and run the independent checks."""
    robot, g = problem.robot, problem.grid
    y = np.asarray(x).reshape(g.knots, NVAR)
    theta, theta_dot, theta_ddot = y[:, TH], y[:, THD], y[:, THDD]
    tau, force = y[:, TAU], y[:, LAM]
    q = np.zeros((g.knots, 4))
    v = np.zeros((g.knots, 4))
    a = np.zeros((g.knots, 4))
    for k in range(g.knots):
        q[k], v[k], a[k] = stance.pinned_state(robot, int(g.phase[k]), theta[k], theta_dot[k],
                                               theta_ddot[k])
    checks = check_trajectory(robot, phase=g.phase, phase_start=g.start, phase_end=g.end,
                              t_s=g.t0_s + g.t_s, period_s=g.period_s,
                              human_switch_times_s=problem.human_switch_times_s, q=q, v=v, a=a,
                              theta=theta, theta_dot=theta_dot, tau=tau, force=force,
                              human_theta=problem.human_theta)
    data = robot.new_data()
    impulses = np.array([impact_map.impact(robot, data, int(g.phase[e]), theta[e], theta_dot[e]).impulse_ns
                         for e in g.end])
    return RobotTrajectory(
        robot=robot.name, method=method, period_s=g.period_s, t_s=g.t0_s + g.t_s, phase=g.phase,
        phase_start=g.start, phase_end=g.end, switch_times_s=problem.human_switch_times_s,
        q=q, v=v, a=a, theta_rad=theta.copy(), theta_dot_rad_s=theta_dot.copy(),
        theta_ddot_rad_s2=theta_ddot.copy(), tau_nm=tau.copy(), contact_force_n=force.copy(),
        impact_impulse_ns=impulses,
        eom_residual=eom_residual(robot, g.phase, q, v, a, tau, force),
        human_theta_rad=problem.human_theta, torque_limit_nm=problem.limits.torque_limit_nm,
        friction_mu=problem.limits.friction_mu, min_normal_force_n=problem.limits.min_normal_force_n,
        converged=converged, iterations=iterations, history=history, checks=checks)


def solve_orbit(problem: OrbitProblem, settings: SqpSettings,
                callback: Callable[[SqpIteration], None] | None = None) -> RobotTrajectory:
    """Solve by SQP. Raises ``StageFailure`` when a QP fails or the result is infeasible."""
    program, layout = nlp(problem)
    result = solve_sqp(program, settings, callback)
    require_feasible(program, result, settings)
    return trajectory(problem, result.x, method="sqp", converged=result.converged,
                      iterations=result.iterations, history=result.history)
