"""Closed-loop simulation on the Pinocchio hybrid model: stance flow, guard θ1 = 0, impact map.

The same model the orbit was optimised on, integrated by RK4 with the controller sampled every
``control_period_s`` (zero-order hold). A stance switch is detected when θ1 crosses 0 away from
the stance foot; the crossing is located by bisection inside the step, the impact map applied,
and integration resumes on the other foot. A run stops as fallen when the stance foot's normal
force becomes negative (it would lift), when |θ1| exceeds ``tilt_limit_rad``, or when the head
leaves its joint range. The pinned foot does not slip here: friction is PyBullet's to check.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.robots import stance
from pipeline.robots.model import RobotModel
from pipeline.sim import flow
from pipeline.sim.metrics import cycles_and_period, orbit_rms_fraction, rising_crossings
from pipeline.sim.rollout import Rollout


@dataclass(frozen=True)
class HybridSimSettings:
    """duration_s [s], step_s (RK4 step) [s], control_period_s [s], tilt_limit_rad [rad],
    log_every (steps between logged samples)."""

    duration_s: float = 20.0
    step_s: float = 0.001
    control_period_s: float = 0.00633
    tilt_limit_rad: float = 0.35
    log_every: int = 5


def simulate_hybrid(robot: RobotModel, controller: Callable[[np.ndarray], float], x0: np.ndarray,
                    settings: HybridSimSettings, *, label: str, controller_name: str,
                    x_ref: np.ndarray, initial_side: int | None = None,
                    progress: Callable[[float], None] | None = None) -> Rollout:
    """Run u = clip(h(x)) from x0 on the hybrid model; returns the logged ``Rollout``."""
    data = robot.new_data()
    limit = robot.torque_limit_nm
    lo, hi = robot.head_limits_rad
    x = np.asarray(x0, dtype=float).copy()
    side = initial_side if initial_side is not None else (1 if x[0] > 0 or (x[0] == 0 and x[2] >= 0) else -1)
    t = 0.0
    n_steps = int(round(settings.duration_s / settings.step_s))
    ctrl_every = max(1, int(round(settings.control_period_s / settings.step_s)))
    ts, xs, us, qs, fs = [], [], [], [], []
    u = 0.0
    fell, fall_t, reason = False, float("nan"), ""
    for n in range(n_steps):
        if n % ctrl_every == 0:
            u = float(np.clip(controller(x), -limit, limit))
        lam = flow.flow(robot, data, side, x, u).lam
        if n % settings.log_every == 0:
            q, _, _ = stance.pinned_state(robot, side, x[:2], x[2:])
            forces = np.zeros(2)
            forces[0 if side > 0 else 1] = lam[1]
            ts.append(t), xs.append(x.copy()), us.append(u), qs.append(q), fs.append(forces)
        if lam[1] < 0.0:
            fell, fall_t, reason = True, t, f"stance foot unloaded (normal force {lam[1]:.2f} N)"
            break
        xn = flow.rk4_step(robot, data, side, x, u, settings.step_s).x
        if side * xn[0] < 0.0:
            # bisection for the guard θ1 = 0 inside the step
            a, b = 0.0, settings.step_s
            for _ in range(40):
                mid = 0.5 * (a + b)
                xm = flow.rk4_step(robot, data, side, x, u, mid).x
                if side * xm[0] < 0.0:
                    b = mid
                else:
                    a = mid
            xm = flow.rk4_step(robot, data, side, x, u, b).x
            xm[0] = 0.0
            reset = flow.impact_reset(robot, data, side, xm, u)
            side = -side
            x = reset.x
            rest = settings.step_s - b
            if rest > 1e-12:
                x = flow.rk4_step(robot, data, side, x, u, rest).x
        else:
            x = xn
        t += settings.step_s
        if abs(x[0]) > settings.tilt_limit_rad:
            fell, fall_t, reason = True, t, f"tilt |θ1| = {abs(x[0]):.3f} rad past {settings.tilt_limit_rad} rad"
            break
        if x[1] < lo - 1e-6 or x[1] > hi + 1e-6:
            fell, fall_t, reason = True, t, f"head angle {x[1]:.3f} rad outside its range [{lo}, {hi}]"
            break
        if not np.all(np.isfinite(x)):
            fell, fall_t, reason = True, t, "state not finite"
            break
        if progress and n % 1000 == 0:
            progress(t)
    t_arr, x_arr = np.array(ts), np.array(xs)
    sw = rising_crossings(t_arr, x_arr[:, 0]) if len(ts) > 1 else np.zeros(0)
    cycles, period = cycles_and_period(sw)
    steady = t_arr >= 0.5 * t_arr[-1] if len(ts) else np.zeros(0, dtype=bool)
    rms = orbit_rms_fraction(x_arr[steady], x_ref) if (not fell and steady.any()) else float("nan")
    return Rollout(label=label, controller=controller_name, engine="pinocchio-hybrid",
                   x0=np.asarray(x0, dtype=float), t_s=t_arr, x=x_arr, u_nm=np.array(us),
                   q=np.array(qs), normal_force_n=np.array(fs), fell=fell, fall_time_s=fall_t,
                   fall_reason=reason, cycles=cycles, period_s=period, orbit_rms_fraction=rms,
                   switch_times_s=sw)
