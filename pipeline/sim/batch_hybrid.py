"""Many closed-loop trials on the Pinocchio hybrid model at once, in lockstep.

The same closed loop as ``pipeline.sim.hybrid.simulate_hybrid`` — RK4 steps of ``step_s``, the
controller sampled every ``control_period_s`` (zero-order hold), the guard θ1 = 0 located inside
the step, the inelastic impact map, then the rest of the step on the new foot; a fall is the
stance foot's normal force going negative, |θ1| past ``tilt_limit_rad``, the head outside its
range or a state that is not finite — but for an array of starts: the stance flow is evaluated
for every live trial by one ``BatchFlow`` call, and the controller on all their states at once.
The impact map stays Pinocchio's (``pipeline.robots.impact``), one call per touchdown.

The guard is found by a safeguarded Newton iteration on the RK4 map's step length (bracketed,
bisection when Newton leaves the bracket) to |θ1| ≤ 1e-12 rad. The orbit distance is measured on
line over the later half of the run, at every control instant, against the reference cycle
refined tenfold (the nearest point in amplitude-normalised coordinates, as
``metrics.orbit_rms_fraction``), so no path is kept.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from pipeline.robots import impact as impact_map
from pipeline.robots.model import RobotModel
from pipeline.sim.batch_flow import BatchFlow
from pipeline.sim.hybrid import HybridSimSettings
from pipeline.sim.metrics import cycles_and_period, dense_reference
from pipeline.sim.outcome import TrialOutcome

ENGINE = "pinocchio-hybrid"
GUARD_TOLERANCE_RAD = 1e-12


def _start_side(x0: np.ndarray) -> np.ndarray:
    """The stance foot of each start, as ``simulate_hybrid``: sign of θ1; at 0, of θ̇1."""
    return np.where((x0[:, 0] > 0) | ((x0[:, 0] == 0) & (x0[:, 2] >= 0)), 1, -1)


def _guard(bf: BatchFlow, side: np.ndarray, x: np.ndarray, u: np.ndarray, h: float,
           x_end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(τ (n,), x(τ) (n, 4)): where each step's θ1 reaches 0, 0 < τ ≤ h."""
    a = np.zeros(x.shape[0])
    b = np.full(x.shape[0], h)
    tau = h * x[:, 0] / (x[:, 0] - x_end[:, 0])
    xm = x_end
    for _ in range(50):
        xm = bf.rk4(side, x, u, tau)
        th = xm[:, 0]
        if np.all(np.abs(th) <= GUARD_TOLERANCE_RAD):
            break
        past = side * th < 0.0
        b = np.where(past, tau, b)
        a = np.where(past, a, tau)
        rate = xm[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = tau - th / rate
        ok = np.isfinite(newton) & (newton > a) & (newton < b)
        tau = np.where(ok, newton, 0.5 * (a + b))
    xm = xm.copy()
    xm[:, 0] = 0.0
    return tau, xm


def simulate_batch(robot: RobotModel, controller: Callable[[np.ndarray], np.ndarray],
                   x0: np.ndarray, settings: HybridSimSettings, x_ref: np.ndarray,
                   labels: list[str] | None = None, batch_flow: BatchFlow | None = None,
                   orbit_distance: bool = True) -> list[TrialOutcome]:
    """Run u = clip(h(x)) from every row of x0 (n, 4); one ``TrialOutcome`` per start.

    ``controller`` takes (k, 4) states and returns (k,) torques [N·m] (an ``AttractorField`` does).
    """
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    n = x0.shape[0]
    labels = labels or [f"start-{i}" for i in range(n)]
    bf = batch_flow or BatchFlow(robot)
    data = robot.new_data()
    limit = robot.torque_limit_nm
    lo, hi = robot.head_limits_rad
    h = settings.step_s
    steps = int(round(settings.duration_s / h))
    ctrl_every = max(1, int(round(settings.control_period_s / h)))
    steady_from = steps // 2

    x = x0.copy()
    side = _start_side(x0)
    u = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    fall_t = np.full(n, np.nan)
    reasons = [""] * n
    switches: list[list[float]] = [[] for _ in range(n)]
    ref = dense_reference(np.asarray(x_ref, dtype=float))
    amp = np.maximum(0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0)), 1e-9)
    tree = cKDTree(ref / amp) if orbit_distance else None
    err2 = np.zeros((n, 2))
    samples = np.zeros(n)

    def fall(idx: np.ndarray, t: float, why: Callable[[int], str]) -> None:
        for i in idx:
            alive[i], fall_t[i], reasons[i] = False, t, why(i)

    for k in range(steps):
        t = k * h
        live = np.nonzero(alive)[0]
        if live.size == 0:
            break
        if k % ctrl_every == 0:
            u[live] = np.clip(np.asarray(controller(x[live]), dtype=float), -limit, limit)
            if tree is not None and k >= steady_from:
                _, nearest = tree.query(x[live] / amp)
                err2[live] += (x[live, :2] - ref[nearest, :2]) ** 2
                samples[live] += 1
        xs, ss, us = x[live], side[live], u[live]
        normal = bf.normal_force(ss, xs, us)
        unloaded = normal < 0.0
        if np.any(unloaded):
            fall(live[unloaded], t, lambda i: "stance foot unloaded")
            keep = ~unloaded
            live, xs, ss, us = live[keep], xs[keep], ss[keep], us[keep]
        xn = bf.rk4(ss, xs, us, h)
        crossed = ss * xn[:, 0] < 0.0
        if np.any(crossed):
            c = np.nonzero(crossed)[0]
            tau, xm = _guard(bf, ss[c], xs[c], us[c], h, xn[c])
            for j, i in enumerate(c):
                imp = impact_map.impact(robot, data, int(ss[i]), xm[j, :2], xm[j, 2:])
                xm[j, 2:] = imp.theta_dot_plus
                if ss[i] < 0:  # left → right: one more cycle boundary
                    switches[live[i]].append(t + float(tau[j]))
            ss = ss.copy()
            ss[c] = -ss[c]
            rest = h - tau
            xn[c] = np.where((rest > 1e-12)[:, None], bf.rk4(ss[c], xm, us[c], rest), xm)
        x[live], side[live] = xn, ss
        t1 = t + h
        tilt = np.abs(xn[:, 0]) > settings.tilt_limit_rad
        head = (xn[:, 1] < lo - 1e-6) | (xn[:, 1] > hi + 1e-6)
        bad = ~np.all(np.isfinite(xn), axis=1)
        fall(live[bad], t1, lambda i: "state not finite")
        fall(live[tilt & ~bad], t1, lambda i: f"tilt |θ1| = {abs(x[i, 0]):.3f} rad past "
                                              f"{settings.tilt_limit_rad} rad")
        fall(live[head & ~tilt & ~bad], t1, lambda i: f"head angle {x[i, 1]:.3f} rad outside "
                                                      f"its range [{lo}, {hi}]")

    out = []
    for i in range(n):
        cycles, period = cycles_and_period(np.array(switches[i]))
        fell = not alive[i]
        rms = (float(np.mean(np.sqrt(err2[i] / samples[i]) / amp[:2]))
               if (not fell and samples[i] > 0) else float("nan"))
        out.append(TrialOutcome(label=labels[i], engine=ENGINE, x0=x0[i].copy(), fell=fell,
                                fall_time_s=float(fall_t[i]), fall_reason=reasons[i],
                                cycles=int(cycles), period_s=float(period),
                                orbit_rms_fraction=rms, duration_s=float(steps * h),
                                switch_times_s=np.array(switches[i]), x_end=x[i].copy()))
    return out
