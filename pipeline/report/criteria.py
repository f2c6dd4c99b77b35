"""Validation criteria as data: each figure of merit, its threshold, and whether it met it.

A criterion is a value compared with a threshold:

- ``"<="``: passes when ``value <= threshold``;
- ``">="``: passes when ``value >= threshold`` (a yes/no criterion has a bool value and the
  threshold ``True``: it passes only when the value is ``True``);
- ``"in"``: passes when ``threshold[0] <= value <= threshold[1]`` (closed interval).

A value that is missing or NaN fails, whatever the comparison: nothing passes silently.

Groups (``Criterion.group``):

- ``"optimised motion"`` (gating): the optimised trajectory's independently recomputed
  ``checks`` (``pipeline.optimise.verify``) against the report's tolerances;
- ``"pybullet"`` (gating): the optimised controller's closed loop in PyBullet;
- ``"baseline"`` (informational, ``gating=False``): the same figures for the unoptimised human
  data (the motion taken as recorded, thesis fig. 5.5's "unoptimised data") and its controller,
  so the report shows the difference the optimisation makes;
- ``"pinocchio hybrid closed loop"`` (informational): the field's check on the Pinocchio hybrid
  model (``FieldOutput.hybrid_check``).

Only gating criteria decide whether the run passes (``all_gating_passed``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from pipeline.field.attractor import FieldOutput
from pipeline.mocap.motion import HumanMotion
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory
from pipeline.robots.registry import description
from pipeline.sim.rollout import Rollout, SimulationOutput

COMPARISONS = ("<=", ">=", "in")

GROUP_MOTION = "optimised motion"
GROUP_PYBULLET = "pybullet"
GROUP_BASELINE = "baseline"
GROUP_HYBRID = "pinocchio hybrid closed loop"
GROUP_ROBUSTNESS = "robustness"
GROUPS = (GROUP_MOTION, GROUP_PYBULLET, GROUP_BASELINE, GROUP_HYBRID, GROUP_ROBUSTNESS)


@dataclass(frozen=True)
class Criterion:
    """One validation criterion and its outcome.

    Attributes:
        id: stable dotted name, e.g. ``"motion.eom_residual_max"``, ``"baseline.pybullet.reference_cycles"``.
        description: one sentence saying what is measured.
        value: the measured figure (float, int, or bool for yes/no criteria); NaN when unavailable.
        threshold: a number, ``True`` for yes/no criteria, or ``(low, high)`` for ``"in"``.
        comparison: ``"<="``, ``">="`` or ``"in"``.
        unit: unit of value and threshold (``"N·m"``, ``"m"``, ``"cycles"``, ``""``…).
        passed: whether the value met the threshold (always False for a NaN value).
        group: one of ``GROUPS``.
        gating: whether this criterion decides the run's pass/fail; informational ones do not.
    """

    id: str
    description: str
    value: Any
    threshold: Any
    comparison: str
    unit: str
    passed: bool
    group: str
    gating: bool = True


def is_missing(value: Any) -> bool:
    """True for None, NaN, or anything that is not a finite-or-infinite number or a bool."""
    if isinstance(value, (bool, np.bool_)):
        return False
    try:
        return math.isnan(float(value))
    except (TypeError, ValueError):
        return True


def compare(value: Any, threshold: Any, comparison: str) -> bool:
    """Whether ``value`` meets ``threshold`` under ``comparison``; a missing/NaN value never does."""
    if comparison not in COMPARISONS:
        raise ValueError(f"unknown comparison {comparison!r}; valid choices: {', '.join(COMPARISONS)}")
    if is_missing(value):
        return False
    if isinstance(threshold, (bool, np.bool_)):
        if comparison != ">=":
            raise ValueError("a yes/no criterion uses comparison '>=' with threshold True")
        return bool(value) >= bool(threshold)
    if comparison == "in":
        low, high = threshold
        if is_missing(low) or is_missing(high):
            return False
        return float(low) <= float(value) <= float(high)
    if is_missing(threshold):
        return False
    if comparison == "<=":
        return float(value) <= float(threshold)
    return float(value) >= float(threshold)


def criterion(id: str, description: str, value: Any, threshold: Any, comparison: str, unit: str,
              group: str, gating: bool = True) -> Criterion:
    """Build a ``Criterion``, computing ``passed`` (NaN/missing → failed)."""
    if isinstance(value, (np.bool_,)):
        value = bool(value)
    elif isinstance(value, (np.integer,)):
        value = int(value)
    elif isinstance(value, (np.floating,)):
        value = float(value)
    elif value is None:
        value = float("nan")
    if isinstance(threshold, (list, np.ndarray)):
        threshold = tuple(float(t) for t in threshold)
    return Criterion(id=id, description=description, value=value, threshold=threshold,
                     comparison=comparison, unit=unit, passed=compare(value, threshold, comparison),
                     group=group, gating=gating)


def _check(trajectory: RobotTrajectory, key: str) -> float:
    """A scalar entry of ``trajectory.checks``; NaN when absent or not a number."""
    value = trajectory.checks.get(key) if isinstance(trajectory.checks, dict) else None
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def reference_rollout(rollouts: Sequence[Rollout]) -> Rollout | None:
    """The run labelled ``"reference"``, else the first one, else None."""
    for r in rollouts:
        if r.label == "reference":
            return r
    return rollouts[0] if rollouts else None


def perturbed_rollouts(rollouts: Sequence[Rollout]) -> list[Rollout]:
    """Every run that is not the reference start."""
    ref = reference_rollout(rollouts)
    return [r for r in rollouts if r is not ref]


def motion_criteria(params: Any, trajectory: RobotTrajectory, human: HumanMotion | None,
                    group: str, prefix: str, gating: bool) -> list[Criterion]:
    """The optimised-motion criteria for one trajectory (the optimised one, or the baseline)."""
    f_min = float(trajectory.min_normal_force_n)
    # the motion's cone is the smaller of the μ it was optimised against and the floor's
    mu = min(float(trajectory.friction_mu), float(description(trajectory.robot).friction_mu))
    limit = float(params.torque_limit_nm) + float(params.torque_slack_nm)
    what = "the unoptimised human data" if not gating else "the optimised motion"
    free = bool(trajectory.checks.get("free_period", False))
    out = [
        criterion(f"{prefix}eom_residual_max",
                  f"max |M a + h − Sᵀτ − Jᵀλ| over the knots of {what}, recomputed independently",
                  _check(trajectory, "eom_residual_max"), float(params.eom_residual_max), "<=", "N·m",
                  group, gating),
        criterion(f"{prefix}min_normal_force_bound",
                  "the floor normal force bound f_min the motion was built for is not negative",
                  f_min, 0.0, ">=", "N", group, gating),
        criterion(f"{prefix}min_normal_force",
                  f"min stance-foot floor normal force of {what} ≥ f_min",
                  _check(trajectory, "min_normal_force_n"), f_min, ">=", "N", group, gating),
        criterion(f"{prefix}max_abs_torque",
                  f"max |τ| of the head motor ≤ torque limit {params.torque_limit_nm:g} N·m "
                  f"(+{params.torque_slack_nm:g} slack)",
                  _check(trajectory, "max_abs_torque_nm"), limit, "<=", "N·m", group, gating),
        criterion(f"{prefix}max_friction_ratio",
                  "max |F_t| / F_n at the stance foot ≤ friction coefficient μ (the smaller of the optimiser's and the floor's)",
                  _check(trajectory, "max_friction_ratio"), mu, "<=", "", group, gating),
        criterion(f"{prefix}switch_time_error",
                  "max |robot − human| stance switch instant"
                  + (" (free period: the robot chose its own phase durations; informational)" if free else ""),
                  _check(trajectory, "switch_time_error_s"), float(params.switch_time_tolerance_s),
                  "<=", "s", group, gating and not free),
        criterion(f"{prefix}periodicity_error",
                  "max |x(T⁺) − x(0)| over the state after the impact map",
                  _check(trajectory, "periodicity_error"), float(params.periodicity_tolerance), "<=",
                  "", group, gating),
        criterion(f"{prefix}stance_foot_drift",
                  "max displacement of the stance-foot pivot during its phase",
                  _check(trajectory, "stance_foot_drift_m"), float(params.stance_drift_tolerance_m),
                  "<=", "m", group, gating),
        criterion(f"{prefix}swing_clearance_min",
                  "min height of the swing foot above the floor during a phase",
                  _check(trajectory, "swing_clearance_min_m"), float(params.swing_clearance_min_m),
                  ">=", "m", group, gating),
        criterion(f"{prefix}joint_limit_violation",
                  "max joint-limit violation",
                  _check(trajectory, "joint_limit_violation_rad"),
                  float(params.joint_limit_tolerance_rad), "<=", "rad", group, gating),
    ]
    if human is not None:
        out.append(criterion(
            f"{prefix}period_matches_human",
            (f"|robot cycle period − human cycle period|: free period, the robot found "
             f"{float(trajectory.period_s):.4f} s against the human's {float(human.period_s):.4f} s "
             "(thesis §5.5; informational)") if free else
            "|robot cycle period − human cycle period| (the period is fixed to the human's)",
            abs(float(trajectory.period_s) - float(human.period_s)),
            float(params.switch_time_tolerance_s), "<=", "s", group, gating and not free))
        out += tracking_criteria(params, trajectory, group, prefix, gating)
    if gating:
        out.append(criterion(f"{prefix}converged", f"the optimiser ({trajectory.method}) reached its tolerances",
                             bool(trajectory.converged), True, ">=", "", group, gating))
    return out


def tracking_criteria(params: Any, trajectory: RobotTrajectory, group: str, prefix: str,
                      gating: bool) -> list[Criterion]:
    """RMS over the cycle of robot − human θ1 and θ2 [deg] ≤ ``params.max_tracking_rms_deg``."""
    rms = trajectory.checks.get("tracking_rms_rad") if isinstance(trajectory.checks, dict) else None
    out = []
    for i, limit in enumerate(params.max_tracking_rms_deg):
        try:
            value = math.degrees(float(rms[i]))
        except (TypeError, ValueError, IndexError):
            value = float("nan")
        out.append(criterion(f"{prefix}tracking_rms_theta{i + 1}",
                             f"RMS of robot − human θ{i + 1} over the cycle (how closely the motion "
                             f"follows the human's)", value, float(limit), "<=", "deg", group, gating))
    return out


def stance_agreement_criterion(params: Any, human: HumanMotion) -> Criterion:
    """The imported cycle's stance agreement (θ1's sign names the weight-bearing foot) ≥ threshold."""
    return criterion("human.stance_agreement",
                     "fraction of the human's frames where θ1's sign names the foot that bears the "
                     "weight (the two-link model's stance rule)", float(human.stance_agreement),
                     float(params.min_stance_agreement), ">=", "", GROUP_MOTION, True)


def closed_loop_criteria(params: Any, rollouts: Sequence[Rollout], reference_period_s: float,
                         group: str, prefix: str, gating: bool, engine: str) -> list[Criterion]:
    """Closed-loop criteria for the runs of one controller in one simulator."""
    ref = reference_rollout(rollouts)
    nan = float("nan")
    n_min = int(params.min_cycles)
    perturbed = perturbed_rollouts(rollouts)
    survivors = sum(1 for r in perturbed if r.cycles >= n_min)
    tol = float(params.period_tolerance_fraction)
    period_band = (reference_period_s * (1.0 - tol), reference_period_s * (1.0 + tol))
    return [
        criterion(f"{prefix}reference_cycles",
                  f"complete cycles before the end or a fall from the reference start ({engine})",
                  ref.cycles if ref is not None else nan, n_min, ">=", "cycles", group, gating),
        criterion(f"{prefix}perturbed_survivors",
                  f"perturbed starts that completed ≥ {n_min} cycles "
                  f"({len(perturbed)} run{'' if len(perturbed) == 1 else 's'}, {engine})",
                  survivors if perturbed else nan, int(params.min_perturbed_survivors), ">=",
                  "runs", group, gating),
        criterion(f"{prefix}orbit_rms_fraction",
                  "steady-state RMS distance to the reference orbit / amplitude, reference start",
                  ref.orbit_rms_fraction if ref is not None else nan,
                  float(params.orbit_rms_max_fraction), "<=", "", group, gating),
        criterion(f"{prefix}step_period",
                  f"steady cycle period within ±{100 * tol:g} % of the human's "
                  f"{reference_period_s:.4g} s, reference start",
                  ref.period_s if ref is not None else nan, period_band, "in", "s", group, gating),
    ]


def hybrid_criteria(params: Any, rollouts: Iterable[Rollout], reference_period_s: float) -> list[Criterion]:
    """Informational criteria for each run of the Pinocchio hybrid closed-loop check."""
    out = []
    tol = float(params.period_tolerance_fraction)
    band = (reference_period_s * (1.0 - tol), reference_period_s * (1.0 + tol))
    for r in rollouts:
        stem = f"hybrid.{r.controller}.{r.label}."
        who = f"{r.controller} controller, {r.label} start, Pinocchio hybrid model"
        out += [
            criterion(stem + "no_fall", f"no fall over the {r.t_s[-1] if len(r.t_s) else 0:.1f} s "
                      f"trial ({r.cycles} cycles; {who})", not bool(r.fell), True, ">=", "",
                      GROUP_HYBRID, False),
            criterion(stem + "orbit_rms_fraction", f"steady RMS distance to the orbit / amplitude ({who})",
                      r.orbit_rms_fraction, float(params.orbit_rms_max_fraction), "<=", "",
                      GROUP_HYBRID, False),
            criterion(stem + "step_period", f"steady cycle period within ±{100 * tol:g} % of the human's ({who})",
                      r.period_s, band, "in", "s", GROUP_HYBRID, False),
        ]
    return out


def yardstick_criteria(params: Any, tracking_output: Any) -> list[Criterion]:
    """The tracking yardstick's row (``stages.track``), informational: the project's controller
    is the clock-free field; this is what a phase-clocked feed-forward + PD law does with the same
    motion in the same engine."""
    r = tracking_output.result
    fell = f"fell at {r.run.fall_time_s:.2f} s: {r.run.fall_reason}" if r.run.fell else "no fall"
    own = "".join(f", {name} {kp:g} / {kd:g}" for name, (kp, kd) in tracking_output.motor_gains.items())
    return [criterion(
        "pybullet.tracking.cycles",
        f"PyBullet, tracking yardstick (the motion's feed-forward torques + joint PD, kp "
        f"{tracking_output.kp_nm_per_rad:g} N·m/rad, kd {tracking_output.kd_nm_s_per_rad:g} N·m·s/rad{own}, "
        f"on a phase clock that restarts at early touchdowns; not the project's controller): whole "
        f"phase-clock cycles completed in {tracking_output.cycles_asked} periods of run time ({fell}; "
        f"informational)",
        int(r.cycles), int(min(params.min_cycles, tracking_output.cycles_asked)), ">=", "cycles",
        GROUP_PYBULLET, False)] + perturbed_yardstick_criteria(params, tracking_output)


def perturbed_yardstick_criteria(params: Any, tracking_output: Any) -> list[Criterion]:
    """The tracking yardstick from its random perturbed starts (none when the track stage ran
    none), informational: how many completed the cycles the reference start is asked for."""
    runs = getattr(tracking_output, "perturbed", ())
    if not runs:
        return []
    need = int(min(params.min_cycles, tracking_output.cycles_asked))
    cycles = ", ".join(str(int(p.result.cycles)) for p in runs)
    return [criterion(
        "pybullet.tracking.perturbed_survivors",
        f"PyBullet, tracking yardstick from {len(runs)} random starts (seed "
        f"{tracking_output.perturbation_seed}, every coordinate within ±"
        f"{tracking_output.perturbation_fraction:g} of its amplitude, put back on the stance "
        f"contacts; {tracking_output.perturbation_discarded} draws discarded inside the floor): "
        f"starts completing {need} cycles (cycles per start: {cycles}; informational)",
        int(tracking_output.perturbed_survivors(need)),
        int(min(getattr(params, "min_perturbed_survivors", len(runs)), len(runs))), ">=", "starts",
        GROUP_PYBULLET, False)]


def evaluate(params: Any, human: HumanMotion | None, optimise_output: OptimiseOutput,
             field_output: FieldOutput | None, simulation_output: SimulationOutput,
             tracking_output: Any = None) -> list[Criterion]:
    """Every criterion of the run, in report order (motion, pybullet, baseline, hybrid).

    ``params`` is a ``tapdance_part.ReportParams`` (any object with its threshold attributes);
    ``tracking_output`` a ``stages.track.TrackingOutput`` or None.
    """
    period = float(simulation_output.reference_period_s)
    out = motion_criteria(params, optimise_output.optimised, human, GROUP_MOTION, "motion.", True)
    if human is not None:
        out.append(stance_agreement_criterion(params, human))
    out += closed_loop_criteria(params, simulation_output.optimised, period, GROUP_PYBULLET,
                                "pybullet.", True, "PyBullet, optimised controller")
    if tracking_output is not None:
        out += yardstick_criteria(params, tracking_output)
    out += motion_criteria(params, optimise_output.baseline, human, GROUP_BASELINE,
                           "baseline.motion.", False)
    out += closed_loop_criteria(params, simulation_output.baseline, period, GROUP_BASELINE,
                                "baseline.pybullet.", False, "PyBullet, unoptimised-data controller")
    if field_output is not None:
        out += hybrid_criteria(params, field_output.hybrid_check, period)
    robustness = getattr(simulation_output, "robustness", None)
    if robustness is not None:
        from pipeline.report.robustness_criteria import robustness_criteria  # imports this module
        # the random starts' share replaces the count over the few logged perturbed starts
        out = [c for c in out if c.id != "pybullet.perturbed_survivors"]
        out += robustness_criteria(params, robustness)
    return out


def all_gating_passed(criteria: Iterable[Criterion]) -> bool:
    """True when every gating criterion passed (and there is at least one)."""
    gating = [c for c in criteria if c.gating]
    return bool(gating) and all(c.passed for c in gating)
