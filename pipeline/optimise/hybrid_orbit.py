"""A motion → a hybrid periodic orbit of any robot on the core: problem, initial guess, solve, result.

``build_problem`` poses the conversion of a reference motion (values of the robot's motion
joints over one cycle) under a ``ContactSchedule``; ``baseline`` is the reference as it is, the
other coordinates solved so that the active contacts are held, with the robot's least-squares
inverse dynamics as inputs (what the thesis calls the data before conversion) — it is also the
SQP's initial guess; ``solve`` runs the SQP on ``pipeline.optimise.transcription`` and
``decode`` turns the solution into a ``RobotTrajectory`` whose checks are recomputed by
``motion_checks``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pinocchio as pin

from pipeline.contact.grid import phase_grid
from pipeline.contact.mode_terms import mode_terms, problem_frames
from pipeline.contact.schedule import ContactSchedule
from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.optimise.motion_checks import KnotMotion, check_motion, eom_residual, impact_map
from pipeline.optimise.sqp import SqpIteration, SqpSettings, require_feasible, solve_sqp
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.optimise.transcription import (HybridProblem, Layout, TranscriptionLimits,
                                             TranscriptionWeights, build_transcription, unload_rows)
from pipeline.robots.multibody import Multibody


@dataclass(frozen=True)
class MotionReference:
    """The motion to convert, in the robot's motion joints: callables of time t [s] (source
    clock) giving values (n,), rates and accelerations for arrays of t, its period [s] and the
    source's switch instants [s] (what the robot must keep)."""

    evaluate: Callable[[np.ndarray, int], np.ndarray]
    period_s: float
    switch_times_s: np.ndarray


def build_problem(robot: Multibody, schedule: ContactSchedule, reference: MotionReference,
                  weights: TranscriptionWeights, limits: TranscriptionLimits, samples: int,
                  free_period: bool = False, subspace=None, com_between: tuple[str, str] | None = None,
                  com_margin_m: float = 0.0,
                  unload_at_lift_off: bool = False,
                  continuous_torque_at_lift_off: bool = False) -> tuple[HybridProblem, np.ndarray, np.ndarray]:
    """The problem, and the reference's rates and accelerations at the knots ((K, n) each).
    ``com_between``: two contact point names bounding the centre of mass's x (by ``com_margin_m``);
    ``unload_at_lift_off``, ``continuous_torque_at_lift_off``: ``HybridProblem``'s."""
    grid = phase_grid(schedule, samples)
    names, frames = problem_frames(robot)
    terms = tuple(mode_terms(robot, m, names, limits.friction_mu, limits.min_normal_force_n)
                  for m in schedule.modes)
    t = np.mod(grid.t0_s + grid.t_s, reference.period_s)
    ref, ref_d, ref_dd = (reference.evaluate(t, d) for d in (0, 1, 2))
    span = reference.evaluate(np.linspace(0.0, reference.period_s, 400, endpoint=False), 0)
    amplitude = 0.5 * (span.max(axis=0) - span.min(axis=0))
    problem = HybridProblem(robot=robot, terms=terms, frame_ids=frames, grid=grid, reference=ref,
                            amplitude=amplitude, limits=limits, weights=weights,
                            travel=schedule.travel, free_period=free_period, subspace=subspace,
                            com_between=(None if not com_between else
                                         (names.index(com_between[0]), names.index(com_between[1]))),
                            com_margin_m=float(com_margin_m), unload_at_lift_off=bool(unload_at_lift_off),
                            continuous_torque_at_lift_off=bool(continuous_torque_at_lift_off))
    return problem, ref_d, ref_dd


def _hold_arrays(kin, holds, which: str) -> np.ndarray:
    """Per hold, the held coordinate's position (n, H), Jacobian row (n, H, nv) or its
    q-derivative (n, H, nv, nv) from batched point kinematics (a − b for a loop)."""
    src = {"p": kin.p, "J": kin.J, "dJ": kin.dJ}[which]
    out = [src[:, h.a, h.axis] - (src[:, h.b, h.axis] if h.b >= 0 else 0.0) for h in holds]
    return np.stack(out, axis=1)


def _held_state(problem: HybridProblem, ref, ref_d, ref_dd, prior=None) -> tuple[np.ndarray, ...]:
    """(q, v, a) with the motion joints on the reference and the other coordinates solved so that
    each mode's holds are met: Gauss–Newton (minimum-norm steps) on positions, a phase's first knot
    from the previous knot (or from ``prior``'s q) and the phase's other knots together from the
    first one (or from ``prior``), a stuck coordinate held where the phase's first knot puts it;
    velocities and accelerations by minimum-norm least squares on J v = 0 and J a + J̇ v = 0, as
    corrections of ``prior``'s v and a. ``prior``: optional (q, v, a) (K, nq) each, a
    whole-configuration guess such as a kinematic retargeting (without one, the free coordinates a
    hold does not fix stay where the phase's first knot left them)."""
    robot, g = problem.robot, problem.grid
    motion = list(robot.motion_index)
    free = [i for i in range(robot.nq) if i not in motion]
    ev = PointEvaluator(robot, problem.frame_ids)
    K = g.knots
    q = np.zeros((K, robot.nq))
    v = np.zeros((K, robot.nv))
    a = np.zeros((K, robot.nv))
    previous = np.zeros(robot.nq)

    def solve_positions(Q: np.ndarray, holds, anchors: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Gauss–Newton on the free coordinates of Q (n, nq); returns Q and the anchors used."""
        stick = np.array([h.rule == "stick" for h in holds])
        for _ in range(20):
            kin = ev.evaluate(Q, derivatives=False)
            pos = _hold_arrays(kin, holds, "p")
            if anchors is None:
                anchors = pos[0].copy()
            res = pos - np.where(stick, anchors, 0.0)
            if np.max(np.abs(res)) < 1e-13:
                break
            J = _hold_arrays(kin, holds, "J")[:, :, free]
            Q[:, free] -= np.einsum("kfh,kh->kf", np.linalg.pinv(J), res)
        return Q, anchors

    for p in range(g.phases):
        T = problem.terms[p]
        ks = np.arange(int(g.start[p]), int(g.end[p]) + 1)
        Q = (prior[0][ks] if prior is not None else np.tile(previous, (ks.shape[0], 1))).copy()
        Q[:, motion] = ref[ks]
        if T.holds:
            Q[:1], anchors = solve_positions(Q[:1], T.holds, None)
            if prior is None:
                Q[1:, free] = Q[0, free]
            Q[1:], _ = solve_positions(Q[1:], T.holds, anchors)
        q[ks] = Q
        previous = Q[-1]
        if prior is not None:
            v[ks], a[ks] = prior[1][ks], prior[2][ks]
        v[np.ix_(ks, motion)] = ref_d[ks]
        a[np.ix_(ks, motion)] = ref_dd[ks]
        if not T.holds:
            continue
        kin = ev.evaluate(Q)
        Jh, dJh = _hold_arrays(kin, T.holds, "J"), _hold_arrays(kin, T.holds, "dJ")
        pinv = np.linalg.pinv(Jh[:, :, free])
        V = v[ks]
        V[:, free] += np.einsum("kfh,kh->kf", pinv, -np.einsum("khi,ki->kh", Jh, V))
        v[ks] = V
        jdot_v = np.einsum("khij,ki,kj->kh", dJh, V, V)
        A = a[ks]
        A[:, free] += np.einsum("kfh,kh->kf", pinv, -np.einsum("khi,ki->kh", Jh, A) - jdot_v)
        a[ks] = A
    return q, v, a


def inverse_dynamics(problem: HybridProblem, q, v, a, phase: np.ndarray | None = None) -> tuple[np.ndarray, list]:
    """Least-squares (u, λ) per knot for the given motion: [S, J_f c_f] [u; λ] = RNEA + D v;
    ``phase``: the mode of each row of q (default: the grid's knots)."""
    robot, g = problem.robot, problem.grid
    phase = g.phase if phase is None else phase
    model, data = robot.model, robot.new_data()
    U = np.zeros((q.shape[0], robot.nu))
    lams = []
    for k in range(q.shape[0]):
        T = problem.terms[phase[k]]
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        gen = pin.rnea(model, data, q[k], v[k], a[k]) + robot.damping * v[k]
        cols = [robot.S]
        if T.n_lambda:
            F = np.zeros((robot.nv, T.n_lambda))
            for f in T.forces:
                J = pin.getFrameJacobian(model, data, problem.frame_ids[f.point], pin.LOCAL_WORLD_ALIGNED)
                F += np.outer(J[f.axis], f.coef)
            cols.append(F)
        sol = np.linalg.lstsq(np.hstack(cols), gen, rcond=None)[0]
        U[k] = sol[:robot.nu]
        lams.append(sol[robot.nu:])
    return U, lams


def baseline(problem: HybridProblem, ref_d: np.ndarray, ref_dd: np.ndarray, prior=None) -> KnotMotion:
    """The unoptimised reference on the robot (module docstring; ``prior``: see ``_held_state``)."""
    q, v, a = _held_state(problem, problem.reference, ref_d, ref_dd, prior)
    u, lams = inverse_dynamics(problem, q, v, a)
    return KnotMotion(q=q, v=v, a=a, u=u, lam=tuple(lams))


def switch_impulses(problem: HybridProblem, m: KnotMotion) -> list[np.ndarray]:
    """Per switch, the impulses Λ [N·s] of the mode after it that the impact map gives from the
    motion's pre-switch state (``impact_map``)."""
    g = problem.grid
    out = []
    for s in range(g.phases):
        pre = int(g.end[s])
        _, Lam = impact_map(problem.robot, m.q[pre], m.v[pre], problem.terms[(s + 1) % g.phases],
                            problem.frame_ids)
        out.append(np.asarray(Lam, dtype=float))
    return out


def pack(problem: HybridProblem, layout: Layout, m: KnotMotion) -> np.ndarray:
    """x in the layout's order from a knot motion (γ = 0, impulses by least squares, stride from
    the base's x, phase durations the schedule's)."""
    x = np.zeros(layout.n)
    g = problem.grid
    for k in range(g.knots):
        x[layout.q[k]:layout.q[k] + layout.nq] = m.q[k]
        x[layout.v[k]:layout.v[k] + layout.nv] = m.v[k]
        x[layout.a[k]:layout.a[k] + layout.nv] = m.a[k]
        x[layout.u[k]:layout.u[k] + layout.nu] = m.u[k]
        x[layout.lam[k]:layout.lam[k] + m.lam[k].shape[0]] = m.lam[k]
    for s, Lam in enumerate(switch_impulses(problem, m)):
        x[layout.Lam[s]:layout.Lam[s] + Lam.shape[0]] = Lam
    bx = problem.robot.base_index[0]
    x[layout.d] = m.q[int(g.end[-1]), bx] - m.q[int(g.start[0]), bx]   # q(T) − q(0) along x
    if layout.T >= 0:
        x[layout.T:layout.T + g.phases] = g.dt * g.intervals
    return x


def unpack(problem: HybridProblem, layout: Layout, x: np.ndarray) -> tuple[KnotMotion, dict]:
    """The knot motion in x, and the rest: "gamma_max" (largest velocity-correction multiplier γ
    [m or rad], unscaled),
    "impulses" (per switch), "travel_m", "durations_s"."""
    g = problem.grid
    q = x[layout.q[:, None] + np.arange(layout.nq)]
    v = x[layout.v[:, None] + np.arange(layout.nv)]
    a = x[layout.a[:, None] + np.arange(layout.nv)]
    u = x[layout.u[:, None] + np.arange(layout.nu)]
    lam = tuple(np.array(x[layout.lam[k]:layout.lam[k] + problem.terms[g.phase[k]].n_lambda])
                for k in range(g.knots))
    durations = (np.array(x[layout.T:layout.T + g.phases]) if layout.T >= 0 else g.dt * g.intervals)
    dt = durations / g.intervals
    gam = [dt[g.phase[k]] ** 2 * x[layout.gam[k]:layout.gam[k] + len(problem.terms[g.phase[k]].holds)]
           for k in range(g.knots) if layout.gam[k] >= 0]
    extra = {
        "gamma_max": float(max((np.max(np.abs(v_)) for v_ in gam if v_.size), default=0.0)),
        "impulses": [np.array(x[layout.Lam[s]:layout.Lam[s] + len(problem.terms[(s + 1) % g.phases].holds)])
                     for s in range(g.phases)],
        "travel_m": float(x[layout.d]),
        "durations_s": durations,
    }
    return KnotMotion(q=q, v=v, a=a, u=u, lam=lam), extra


def contact_forces(problem: HybridProblem, m: KnotMotion) -> np.ndarray:
    """(K, C, 2) world (x, z) floor force on each contact point [N] (zero while inactive)."""
    names = problem.robot.description.contact_names
    out = np.zeros((problem.grid.knots, len(names), 2))
    for k in range(problem.grid.knots):
        T = problem.terms[problem.grid.phase[k]]
        for f in T.forces:
            if f.point < len(names):
                out[k, f.point, 0 if f.axis == 0 else 1] += float(f.coef @ m.lam[k])
    return out


def decode(problem: HybridProblem, m: KnotMotion, extra: dict, *, human_switch_times_s,
           method: str, converged: bool, iterations: int, history: dict) -> RobotTrajectory:
    """A ``RobotTrajectory`` (fields for the two-link downstream stages kept: θ are the motion
    joints, ``tau_nm`` the first motor, ``contact_force_n`` the sum over contacts) with checks
    recomputed independently."""
    robot, g = problem.robot, problem.grid
    lim = problem.limits
    unloaded = tuple((k, contact) for _, k, _, contact in unload_rows(problem, Layout(problem)))
    checks = check_motion(robot, problem.terms, problem.frame_ids, g, m, travel_m=extra["travel_m"],
                          reference=problem.reference,
                          human_switch_times_s=human_switch_times_s, unloaded=unloaded)
    checks["velocity_correction_max"] = extra["gamma_max"]
    durations = np.asarray(extra["durations_s"], dtype=float)
    period = float(durations.sum())
    checks["free_period"] = bool(problem.free_period)
    if problem.free_period:
        # the robot's own instants: t0 plus the found phase durations
        starts = np.mod(g.t0_s + np.concatenate([[0.0], np.cumsum(durations)[:-1]]), period)
        human = np.asarray(human_switch_times_s, dtype=float)
        checks["switch_time_error_s"] = float(np.max(np.abs(((starts - human) + period / 2) % period - period / 2)))
    t = np.concatenate([np.concatenate([[0.0], np.cumsum(durations)])[p] + durations[p] / g.intervals[p]
                        * np.arange(g.intervals[p] + 1) for p in range(g.phases)])
    motion = list(robot.motion_index)
    forces = contact_forces(problem, m)
    stance = np.array([problem.terms[p].mode.stance for p in g.phase], dtype=np.int8)
    impulses = np.zeros((g.phases, 2))
    for s in range(g.phases):
        after = problem.terms[(s + 1) % g.phases]
        for i, h in enumerate(after.holds):
            if h.a < len(robot.description.contacts) and h.contact in after.mode.contacts:
                impulses[s, 0 if h.axis == 0 else 1] += extra["impulses"][s][i]
    return RobotTrajectory(
        robot=robot.name, method=method, period_s=period, t_s=g.t0_s + t, phase=stance,
        phase_start=g.start.copy(), phase_end=g.end.copy(),
        switch_times_s=np.asarray(human_switch_times_s, dtype=float),
        q=m.q.copy(), v=m.v.copy(), a=m.a.copy(), theta_rad=m.q[:, motion].copy(),
        theta_dot_rad_s=m.v[:, motion].copy(), theta_ddot_rad_s2=m.a[:, motion].copy(),
        tau_nm=m.u[:, 0].copy(), contact_force_n=forces.sum(axis=1), impact_impulse_ns=impulses,
        eom_residual=eom_residual(robot, problem.terms, problem.frame_ids, g, m),
        human_theta_rad=problem.reference.copy(),
        torque_limit_nm=float(np.max(lim.torque_limit_nm)), friction_mu=lim.friction_mu,
        min_normal_force_n=lim.min_normal_force_n, converged=converged, iterations=iterations,
        history=history, checks=checks, motor_torque_nm=m.u.copy(), contact_forces_n=forces,
        contact_names=tuple(robot.description.contact_names), travel_m=extra["travel_m"],
        mode_names=tuple(t_.mode.name for t_ in problem.terms))


def baseline_trajectory(problem: HybridProblem, base: KnotMotion, human_switch_times_s) -> RobotTrajectory:
    """The unoptimised baseline (``baseline``) as a checked ``RobotTrajectory``."""
    layout = Layout(problem)
    extra = unpack(problem, layout, pack(problem, layout, base))[1]
    return decode(problem, base, extra, human_switch_times_s=human_switch_times_s,
                  method="human-unoptimised", converged=False, iterations=0, history={})


@dataclass(frozen=True)
class HybridSolve:
    """The solved trajectory, the unoptimised baseline, the SQP's wall times [s], and the solution
    as a knot motion with its phases' durations [s] (what ``pipeline.optimise.refine`` reads)."""

    optimised: RobotTrajectory
    baseline: RobotTrajectory
    wall_time_s: np.ndarray
    motion: KnotMotion | None = None
    durations_s: np.ndarray | None = None


def solve(problem: HybridProblem, ref_d: np.ndarray, ref_dd: np.ndarray, human_switch_times_s,
          settings: SqpSettings, callback: Callable[[SqpIteration], None] | None = None,
          prior=None, guess: KnotMotion | None = None) -> HybridSolve:
    """Solve by SQP from the baseline, or from ``guess`` (a motion at this problem's knots, e.g. a
    coarser solve refined, ``pipeline.optimise.refine``); ``prior``: see ``_held_state``. Raises
    ``StageFailure`` when a QP fails or the result is infeasible (nothing is returned, so nothing
    can be cached)."""
    base = baseline(problem, ref_d, ref_dd, prior)
    layout = Layout(problem)
    x0 = pack(problem, layout, base if guess is None else guess)
    nlp, layout = build_transcription(problem, x0)
    result = solve_sqp(nlp, settings, callback)
    require_feasible(nlp, result, settings)
    m, extra = unpack(problem, layout, result.x)
    optimised = decode(problem, m, extra, human_switch_times_s=human_switch_times_s, method="sqp",
                       converged=result.converged, iterations=result.iterations, history=result.history)
    unoptimised = baseline_trajectory(problem, base, human_switch_times_s)
    return HybridSolve(optimised=optimised, baseline=unoptimised, wall_time_s=result.wall_time_s,
                       motion=m, durations_s=np.asarray(extra["durations_s"], dtype=float))
