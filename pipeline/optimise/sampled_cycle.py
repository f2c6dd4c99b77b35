"""A cycle on n uniform samples, for the thesis' series methods on the core (ch. 5 and ch. 6).

The thesis' methods work on the human's uniform samples, not on the core's knot grid (whose phases
end on the switches). ``sample_cycle`` puts n samples Δt = T/n apart from the schedule's origin,
names the contact mode of each (the phase it falls in: the thesis' condition (a), the robot's
contacts those of the source at that instant), and interpolates a starting motion — the core's
baseline, the reference with the holds met and least-squares inverse dynamics — onto them.

What the series methods share, evaluated here for all samples at once:

- ``forward``: each sample's constrained forward dynamics â(q, v, u), λ in its mode, with exact
  derivatives (``pipeline.dynamics.constrained_forward``) — the thesis' θ̈̂ of J_m (5.21/6.29);
- ``hold_rows``: what the mode holds, as residuals the methods penalise (the thesis' J_c, its
  closed-loop term for the moonwalk's y_m = 0, generalised to every hold): positions of floor and
  loop holds [m], a sticking point's displacement from the previous sample of its phase [m], and
  every held velocity J_h v [m/s], with their derivatives in the samples' q and v;
- ``clearance_rows``: inactive contact points' heights z [m] (to stay ≥ 0), with ∂z/∂q;
- ``force_rows``: the modes' force rows (normal force ≥ f_min, friction cone) of each sample's λ;

each as ``SampleRows``: rows that depend on one sample (and a sticking point's on the one before),
which a method chains onto its own variables;
- ``knot_result``: a series evaluated at the core grid's knots, forces and torques there by the
  core's least-squares inverse dynamics, as a ``RobotTrajectory`` whose checks are recomputed by
  ``motion_checks`` (so the approximate dynamics and the missing impacts show as they are).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.interpolate import CubicSpline

from pipeline.dynamics.constrained_forward import ConstrainedForward, ForwardStep
from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.optimise.hybrid_orbit import decode, inverse_dynamics, switch_impulses
from pipeline.optimise.motion_checks import KnotMotion
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.optimise.transcription import HybridProblem


@dataclass(frozen=True)
class SampledCycle:
    """n samples of one cycle on a core problem.

    Attributes:
        problem: the core's problem (robot, modes, knot grid, limits, reference at the knots).
        dt_s: Δt [s]; t_s: (n,) sample times after the grid's origin (k Δt) [s].
        phase: (n,) the phase (mode) each sample lies in.
        reference: (n, n_motion) the motion joints' reference at the samples [rad or m].
        q, v, a, u: the starting motion at the samples ((n, nq), (n, nv), (n, nv), (n, nu)):
            positions interpolated from the start's knots, then v and a those of the periodic
            cubic spline through them, u by least-squares inverse dynamics.
        travel_m: the start's base x travel over the cycle [m].
        reference_of: the motion joints' reference as a function ``(t, d)`` of times t after the
            grid's origin [s] (any, wrapped onto the source's period) and the derivative order d:
            (len(t), n_motion) [rad or m, /s^d] (``None`` when the cycle was built by hand).
    """

    problem: HybridProblem
    dt_s: float
    t_s: np.ndarray
    phase: np.ndarray
    reference: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    travel_m: float = 0.0
    reference_of: Callable[[np.ndarray, int], np.ndarray] | None = None

    @property
    def n(self) -> int:
        return int(self.t_s.shape[0])


def _phase_of(problem: HybridProblem, t: np.ndarray) -> np.ndarray:
    g = problem.grid
    starts = g.t_s[g.start]
    return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, g.phases - 1)


def _along_phases(problem: HybridProblem, values: np.ndarray, t: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Knot values (K, d) interpolated linearly in time at ``t`` inside each one's phase."""
    g = problem.grid
    out = np.zeros((t.shape[0], values.shape[1]))
    for p in range(g.phases):
        at = phase == p
        if not at.any():
            continue
        ks = np.arange(int(g.start[p]), int(g.end[p]) + 1)
        for j in range(values.shape[1]):
            out[at, j] = np.interp(t[at], g.t_s[ks], values[ks, j])
    return out


def sample_cycle(problem: HybridProblem, start: KnotMotion, samples: int,
                 reference: Callable[[np.ndarray, int], np.ndarray], period_s: float,
                 configuration: Callable[[np.ndarray, int], np.ndarray] | None = None) -> SampledCycle:
    """``samples`` uniform samples of the problem's cycle; ``start`` (a motion at the problem's
    knots, e.g. ``hybrid_orbit.baseline``) interpolated onto them (``SampledCycle``);
    ``reference(t, 0)`` the motion joints' reference at source times t [s] (period ``period_s``).
    ``configuration(t, d)``: optionally the source's whole configuration on the robot (a kinematic
    retargeting, (len(t), nq), d-th time derivative, its base's x advancing by the travel each
    period, so read at source times past the period's end unwrapped), used instead of
    ``start``'s positions: the start solves the coordinates the reference leaves free from the
    holds, phase by phase, and they jump where the holds change (measured on the biped walk: spline accelerations of
    5 000 rad/s² at the ankles, inverse-dynamics torques of 30 N·m against 4.1 N·m motors)."""
    g = problem.grid
    if samples < 4:
        raise ValueError(f"a sampled cycle needs at least 4 samples, not {samples}")
    dt = g.period_s / samples
    t = dt * np.arange(samples)
    phase = _phase_of(problem, t)
    robot = problem.robot
    bx = robot.base_index[0] if robot.base_index else None
    if configuration is None:
        q = _along_phases(problem, start.q, t, phase)
        travel = float(start.q[int(g.end[-1]), bx] - start.q[int(g.start[0]), bx]) if bx is not None else 0.0
    else:
        # source times not wrapped: the configuration's x carries the travel across the cycle's end
        q = np.asarray(configuration(g.t0_s + t, 0), dtype=float)
        ends = np.asarray(configuration(np.array([g.t0_s, g.t0_s + g.period_s]), 0), dtype=float)
        travel = float(ends[1, bx] - ends[0, bx]) if bx is not None else 0.0
    # smooth and periodic: the periodic cubic spline through the sampled positions (the base's x
    # less its travel d); the start's velocity jumps at impacts have no place in a series without them
    trend = np.zeros(robot.nq)
    if bx is not None:
        trend[bx] = travel / g.period_s
    periodic = q - t[:, None] * trend
    spline = CubicSpline(np.append(t, g.period_s), np.vstack([periodic, periodic[:1]]), bc_type="periodic")
    v = spline(t, 1) + trend
    a = spline(t, 2)
    u, _ = inverse_dynamics(problem, q, v, a, phase)
    def reference_of(times: np.ndarray, d: int) -> np.ndarray:
        return np.asarray(reference(np.mod(g.t0_s + np.asarray(times, dtype=float), period_s), d), dtype=float)

    return SampledCycle(problem=problem, dt_s=float(dt), t_s=t, phase=phase, reference=reference_of(t, 0),
                        q=q, v=v, a=a, u=u, travel_m=travel, reference_of=reference_of)


@dataclass(frozen=True)
class SampleRows:
    """Residual rows each of which depends on one sample k (and, for a sticking point's
    displacement, on the sample before it): value (r,); k (r,); dq (r, nq), dv (r, nv), du (r, nu)
    their derivatives in that sample's q, v, u (``None``: no dependence); k_prev (r,) the earlier
    sample (−1: none) and dq_prev (r, nq) the derivative in its q."""

    value: np.ndarray
    k: np.ndarray
    dq: np.ndarray | None = None
    dv: np.ndarray | None = None
    du: np.ndarray | None = None
    k_prev: np.ndarray | None = None
    dq_prev: np.ndarray | None = None


def _rows(values, ks, dq=None, dv=None, du=None, k_prev=None, dq_prev=None, width=(0, 0, 0)) -> SampleRows:
    nq, nv, nu = width
    as_2d = lambda x, w: None if x is None else np.array(x, dtype=float).reshape(-1, w)  # noqa: E731
    return SampleRows(value=np.array(values, dtype=float), k=np.array(ks, dtype=int), dq=as_2d(dq, nq),
                      dv=as_2d(dv, nv), du=as_2d(du, nu),
                      k_prev=None if k_prev is None else np.array(k_prev, dtype=int),
                      dq_prev=as_2d(dq_prev, nq))


class CycleDynamics:
    """The samples' forward dynamics and hold / clearance / force rows (module docstring)."""

    def __init__(self, cycle: SampledCycle):
        self.cycle = cycle
        p = cycle.problem
        self.forward_model = ConstrainedForward(p.robot, p.frame_ids)
        self.points = PointEvaluator(p.robot, p.frame_ids)
        self.n_contacts = len(p.robot.description.contacts)
        r = p.robot
        self.width = (r.nq, r.nv, r.nu)

    def forward(self, Q: np.ndarray, V: np.ndarray, U: np.ndarray, derivatives: bool = True) -> list[ForwardStep]:
        """Each sample's â, λ in its mode (with derivatives in its own q, v, u)."""
        terms = self.cycle.problem.terms
        return [self.forward_model(terms[p].holds, terms[p].forces, Q[k], V[k], U[k], derivatives)
                for k, p in enumerate(self.cycle.phase)]

    def hold_rows(self, Q: np.ndarray, V: np.ndarray) -> tuple[SampleRows, SampleRows]:
        """(positions [m], velocities [m/s]) of what each sample's mode holds: floor and loop holds'
        positions, a sticking point's displacement since the previous sample of its phase, and
        every held velocity J_h v."""
        c = self.cycle
        terms = c.problem.terms
        kin = self.points.evaluate(Q, derivatives=True)

        def row(arr, k, h):
            return arr[k, h.a, h.axis] - (arr[k, h.b, h.axis] if h.b >= 0 else 0.0)

        pos = {"v": [], "k": [], "dq": [], "kp": [], "dqp": []}
        vel = {"v": [], "k": [], "dq": [], "dv": []}
        nq = Q.shape[1]
        for k in range(Q.shape[0]):
            p = int(c.phase[k])
            prev = k - 1 if k > 0 and c.phase[k - 1] == p else -1
            for h in terms[p].holds:
                J = row(kin.J, k, h)
                if h.rule != "stick" or prev >= 0:
                    stick = h.rule == "stick"
                    pos["v"].append(row(kin.p, k, h) - (row(kin.p, prev, h) if stick else 0.0))
                    pos["k"].append(k)
                    pos["dq"].append(J)
                    pos["kp"].append(prev if stick else -1)
                    pos["dqp"].append(-row(kin.J, prev, h) if stick else np.zeros(nq))
                vel["v"].append(float(J @ V[k]))
                vel["k"].append(k)
                vel["dq"].append(np.einsum("ij,i->j", row(kin.dJ, k, h), V[k]))   # ∂(J v)/∂q
                vel["dv"].append(J)
        return (_rows(pos["v"], pos["k"], dq=pos["dq"], k_prev=pos["kp"], dq_prev=pos["dqp"], width=self.width),
                _rows(vel["v"], vel["k"], dq=vel["dq"], dv=vel["dv"], width=self.width))

    def clearance_rows(self, Q: np.ndarray) -> SampleRows:
        """Heights z [m] of the contact points each sample's mode leaves free (to stay ≥ 0)."""
        c = self.cycle
        kin = self.points.evaluate(Q, derivatives=False)
        values, ks, grads = [], [], []
        for k in range(Q.shape[0]):
            active = set(c.problem.terms[int(c.phase[k])].active_points)
            for point in range(self.n_contacts):
                if point not in active:
                    values.append(kin.p[k, point, 2])
                    ks.append(k)
                    grads.append(kin.J[k, point, 2])
        return _rows(values, ks, dq=grads, width=self.width)

    def force_rows(self, steps: list[ForwardStep]) -> tuple[SampleRows, np.ndarray, np.ndarray]:
        """The modes' force rows G λ (normal force ≥ f_min, friction cone) of each sample's λ [N],
        with their derivatives, and their bounds (lo, hi)."""
        c = self.cycle
        values, ks, dq, dv, du, lo, hi = [], [], [], [], [], [], []
        for k, step in enumerate(steps):
            T = c.problem.terms[int(c.phase[k])]
            if not T.lambda_rows.shape[0]:
                continue
            G = T.lambda_rows
            values.extend(G @ step.lam)
            ks.extend([k] * G.shape[0])
            lo.extend(T.lambda_lo)
            hi.extend(T.lambda_hi)
            if step.dlam is not None:
                dq.extend(G @ step.dlam[0])
                dv.extend(G @ step.dlam[1])
                du.extend(G @ step.dlam[2])
        has = steps and steps[0].dlam is not None
        return (_rows(values, ks, dq=dq if has else None, dv=dv if has else None, du=du if has else None,
                      width=self.width), np.array(lo, dtype=float), np.array(hi, dtype=float))


def knot_torques(cycle: SampledCycle, U: np.ndarray) -> np.ndarray:
    """(K, nu) the samples' torques U (n, nu) [N·m] at the core grid's knots, linear between samples
    and periodic (a series method's torque at the knots)."""
    g = cycle.problem.grid
    period = g.period_s
    t_samples = np.append(cycle.t_s, period)
    return np.column_stack([np.interp(np.mod(g.t_s, period), t_samples, np.append(U[:, i], U[0, i]))
                            for i in range(U.shape[1])])


def knot_result(cycle: SampledCycle, q: np.ndarray, v: np.ndarray, a: np.ndarray, u: np.ndarray, *,
                method: str, converged: bool, iterations: int, history: dict,
                human_switch_times_s) -> tuple[RobotTrajectory, KnotMotion]:
    """The motion (q, v, a, u at the grid's knots) as the core reports it: forces by the core's
    least-squares inverse dynamics, impulses by the impact map from each pre-switch state, checks
    recomputed (``hybrid_orbit.decode``)."""
    problem = cycle.problem
    g = problem.grid
    _, lams = inverse_dynamics(problem, q, v, a)
    motion = KnotMotion(q=q, v=v, a=a, u=u, lam=tuple(lams))
    bx = problem.robot.base_index[0] if problem.robot.base_index else None
    travel = float(q[int(g.end[-1]), bx] - q[int(g.start[0]), bx]) if bx is not None else 0.0
    extra = {"gamma_max": 0.0, "impulses": switch_impulses(problem, motion), "travel_m": travel,
             "durations_s": g.dt * g.intervals}
    trajectory = decode(problem, motion, extra, human_switch_times_s=human_switch_times_s, method=method,
                        converged=converged, iterations=iterations, history=history)
    return trajectory, motion
