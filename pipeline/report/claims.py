"""The thesis' claims about converted motions, and what a trajectory's own numbers say of them.

Claims (thesis ch. 5, ``../shared/docs/thesis-notes.md`` §5):

- fig. 5.1 — the robot switches stance at the human's instants;
- fig. 5.8 — Small needs head angular accelerations above 80 rad/s², Large (heavy head) below
  60 rad/s²;
- fig. 5.9 — Small spends longer at the 1.5 N·m torque limit than Large (heavy head);
- fig. 5.5 — a controller built from the unoptimised human data is unstable, one built from the
  optimised motion stable (``baseline_field_claim``, from ``stages.baseline_field``'s runs and
  ``stages.validate_field``'s reference run).

``motion_figures`` measures a ``RobotTrajectory``; ``single_robot_claims`` judges what one
trajectory can confirm (5.1, 5.8 for its own robot); the comparative claim (5.9, and 5.8 as a
pair) is judged by ``compare_small_and_large`` from two trajectories. Every verdict is computed
from the numbers it prints; none is written in advance.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.optimise.trajectory import RobotTrajectory

HEAD_ACCELERATION_CLAIMS = {
    "tapdance_small": (">", 80.0),         # fig. 5.8: Small needs more than 80 rad/s²
    "tapdance_large_heavy": ("<", 60.0),   # fig. 5.8: Large (heavy head) less than 60 rad/s²
}


@dataclass(frozen=True)
class MotionFigures:
    """Figures of one converted motion.

    Attributes:
        robot, method: as in the trajectory.
        peak_head_acceleration_rad_s2: max |θ̈2| over the knots [rad/s²].
        time_at_torque_limit_s: time with |τ| ≥ 0.99 τ_max over one cycle [s] (knot-weighted).
        time_at_torque_limit_fraction: the same as a fraction of the period.
        max_abs_torque_nm: max |τ| [N·m].
        theta1_crossings_s: instants θ1 crosses zero (the robot's own stance switches) [s].
        switch_offset_s: largest distance from a human switch instant to the nearest robot
            crossing [s] (NaN when the robot does not cross).
    """

    robot: str
    method: str
    peak_head_acceleration_rad_s2: float
    time_at_torque_limit_s: float
    time_at_torque_limit_fraction: float
    max_abs_torque_nm: float
    theta1_crossings_s: tuple
    switch_offset_s: float


def theta1_crossings(traj: RobotTrajectory) -> np.ndarray:
    """Times [s] where θ1 changes sign or is exactly zero at a switch knot, modulo the period."""
    t, th = traj.t_s, traj.theta_rad[:, 0]
    out = [t[k] for k in np.concatenate([traj.phase_start, traj.phase_end]) if th[k] == 0.0]
    s = np.sign(th)
    for k in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        out.append(t[k] - th[k] * (t[k + 1] - t[k]) / (th[k + 1] - th[k]))
    return np.unique(np.round(np.mod(np.array(out, dtype=float), traj.period_s), 12))


def motion_figures(traj: RobotTrajectory, at_limit: float = 0.99) -> MotionFigures:
    """Measure ``traj`` (see ``MotionFigures``)."""
    dt = np.gradient(traj.t_s)
    dup = np.zeros(traj.t_s.shape[0], dtype=bool)
    dup[traj.phase_end] = True   # pre-impact knots share their instant with the next phase's first
    weights = np.where(dup, 0.0, dt)
    weights *= traj.period_s / max(weights.sum(), 1e-12)
    limited = np.abs(traj.tau_nm) >= at_limit * traj.torque_limit_nm
    t_lim = float(np.sum(weights[limited]))
    cross = theta1_crossings(traj)
    if cross.size:
        d = np.abs(((traj.switch_times_s[:, None] - cross[None, :]) + traj.period_s / 2) % traj.period_s
                   - traj.period_s / 2)
        offset = float(np.max(np.min(d, axis=1)))
    else:
        offset = float("nan")
    return MotionFigures(robot=traj.robot, method=traj.method,
                         peak_head_acceleration_rad_s2=float(np.max(np.abs(traj.theta_ddot_rad_s2[:, 1]))),
                         time_at_torque_limit_s=t_lim, time_at_torque_limit_fraction=t_lim / traj.period_s,
                         max_abs_torque_nm=float(np.max(np.abs(traj.tau_nm))),
                         theta1_crossings_s=tuple(float(c) for c in cross), switch_offset_s=offset)


@dataclass(frozen=True)
class ClaimVerdict:
    """One claim, the measured figure it rests on, and whether our numbers confirm it."""

    figure: str
    claim: str
    measured: str
    confirmed: bool


def single_robot_claims(traj: RobotTrajectory, switch_tolerance_s: float) -> list[ClaimVerdict]:
    """What one trajectory can say of figs. 5.1 and 5.8."""
    f = motion_figures(traj)
    out = [ClaimVerdict(
        "5.1", "the robot switches stance at the human's instants",
        f"largest offset between a human switch and the robot's θ1 zero crossing: "
        f"{f.switch_offset_s * 1e3:.3g} ms (tolerance {switch_tolerance_s * 1e3:.3g} ms)",
        bool(np.isfinite(f.switch_offset_s) and f.switch_offset_s <= switch_tolerance_s))]
    if traj.robot in HEAD_ACCELERATION_CLAIMS:
        op, bound = HEAD_ACCELERATION_CLAIMS[traj.robot]
        ok = f.peak_head_acceleration_rad_s2 > bound if op == ">" else f.peak_head_acceleration_rad_s2 < bound
        out.append(ClaimVerdict(
            "5.8", f"{traj.robot} needs head angular accelerations {'above' if op == '>' else 'below'} "
                   f"{bound:g} rad/s²",
            f"peak |θ̈2| {f.peak_head_acceleration_rad_s2:.1f} rad/s²", bool(ok)))
    return out


def compare_small_and_large(small: RobotTrajectory, large: RobotTrajectory) -> list[ClaimVerdict]:
    """Figs. 5.8 (as a pair) and 5.9 from a Small and a Large (heavy head) trajectory."""
    fs, fl = motion_figures(small), motion_figures(large)
    return [
        ClaimVerdict("5.8", "Small needs more head angular acceleration than Large (heavy head)",
                     f"peak |θ̈2| Small {fs.peak_head_acceleration_rad_s2:.1f}, Large "
                     f"{fl.peak_head_acceleration_rad_s2:.1f} rad/s²",
                     fs.peak_head_acceleration_rad_s2 > fl.peak_head_acceleration_rad_s2),
        ClaimVerdict("5.9", "Small spends longer at the torque limit than Large (heavy head)",
                     f"time at |τ| ≥ 0.99·τ_max per cycle: Small {fs.time_at_torque_limit_s:.3f} s, "
                     f"Large {fl.time_at_torque_limit_s:.3f} s",
                     fs.time_at_torque_limit_s > fl.time_at_torque_limit_s),
    ]


def baseline_field_claim(baseline: Any, validation: Any, min_cycles: int) -> list[ClaimVerdict]:
    """Fig. 5.5's claim from the baseline's field runs (``stages.baseline_field.BaselineField``)
    and the optimised field's run from its first knot (``validate_field``'s reference): confirmed
    when the baseline's field walks fewer than ``min_cycles`` cycles from every start and the
    optimised field at least ``min_cycles``; [] without either artefact."""
    if baseline is None or validation is None or not baseline.runs:
        return []
    ref = validation.runs["field"][0]
    each = "; ".join(f"from the {r.label} {r.cycles} cycles"
                     + (f" (fell at {r.run.fall_time_s:.2f} s)" if r.run.fell else " (no fall)") for r in baseline.runs)
    unstable = all(r.cycles < min_cycles for r in baseline.runs)
    stable = ref.cycles >= min_cycles
    return [ClaimVerdict(
        "5.5", "a field built on the unoptimised human data is unstable, one built on the optimised motion stable",
        f"PyBullet, {baseline.cycles_asked} periods: the baseline's field (j {baseline.horizon}, σ "
        f"{baseline.blend_width:g}, ε {baseline.input_ridge:g}; its data's EoM residual "
        f"{baseline.eom_residual_max_nm:.3g} N·m) {each}; the optimised motion's field from its first knot "
        f"{ref.cycles} cycles in {validation.cycles_asked} periods (threshold {min_cycles})",
        bool(unstable and stable))]
