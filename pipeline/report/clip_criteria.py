"""The rows of a core report that compare with a clip (the ``tapdance`` chain's ``import``):
how the motion follows the clip's angles, whether the clip's stance rule held, and whether the
field keeps the clip's period.

A clip's human motion is the thesis' two-link pair (θ1, θ2) (``pipeline.mocap.motion``), which the
optimiser tracks on the robot's motion joints in the description's order (``[motion] joints``:
θ1 on the first, θ2 on the second). The rows are recomputed from the motion's q at the knots and
the clip's Fourier series, each knot on the schedule's clock (``reference_clock``), not read from
the optimiser's ``checks``:

- ``tracking.rms.<joint>``: RMS over the knots of robot − clip angle [deg] ≤ the joint's bound in
  ``[report] clip_tracking_rms_deg`` (gating: the tap dance's (3°, 8°) for (θ1, θ2));
- ``human.stance_agreement``: the import's fraction of frames where θ1's sign names the foot that
  bears the weight ≥ ``min_stance_agreement`` (gating: the stance rule the schedule came from);
- ``pybullet.field.step_period``: the period of the field's PyBullet run from the reference start
  (the motion's period over the run's pace, ``field_runs.walked_cycles``) within
  ± ``period_tolerance_fraction`` of the clip's period (gating when ``[report] pace_gating``, as
  in the tap dance's report).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from pipeline.contact.schedule import ContactSchedule
from pipeline.errors import ParamError
from pipeline.mocap.motion import HumanMotion
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.report.criteria import Criterion, criterion
from pipeline.report.knot_clock import reference_clock
from pipeline.robots.multibody import Multibody

GROUP_TRACKING = "tracking"
GROUP_HUMAN = "optimised motion"
GROUP_PYBULLET = "pybullet"


def clip_tracking_rms_rad(robot: Multibody, trajectory: RobotTrajectory, schedule: ContactSchedule,
                          clip: HumanMotion) -> dict[str, float]:
    """Motion joint → RMS over the knots of q − the clip's angle [rad] (module docstring)."""
    joints = tuple(robot.description.motion_joints)
    theta = clip.evaluate(np.mod(reference_clock(trajectory, schedule), clip.period_s), 0)
    if theta.shape[1] != len(joints):
        raise ParamError(f"robot {robot.name}: [motion] joints names {len(joints)} joints "
                         f"({', '.join(joints)}); the clip {clip.source} has {theta.shape[1]} angles")
    q = np.asarray(trajectory.q, dtype=float)
    return {j: float(np.sqrt(np.mean((q[:, robot.index(j)] - theta[:, i]) ** 2)))
            for i, j in enumerate(joints)}


def clip_motion_criteria(params: Any, robot: Multibody, trajectory: RobotTrajectory,
                         schedule: ContactSchedule, clip: HumanMotion) -> list[Criterion]:
    """The stance agreement and the tracking rows (module docstring), in that order (the group of
    the motion's rows, then "tracking"); ``params``: a ``RecordedReportParams``."""
    rms = clip_tracking_rms_rad(robot, trajectory, schedule, clip)
    bounds = tuple(params.clip_tracking_rms_deg)
    if len(bounds) != len(rms):
        raise ParamError(f"[report] clip_tracking_rms_deg: {len(bounds)} bounds for the {len(rms)} motion "
                         f"joints of robot {robot.name} ({', '.join(rms)})")
    out = [criterion("human.stance_agreement",
                     "fraction of the clip's frames where θ1's sign names the foot that bears the "
                     "weight (the stance rule the contact schedule came from)",
                     float(clip.stance_agreement), float(params.min_stance_agreement), ">=", "",
                     GROUP_HUMAN, True)]
    out += [criterion(f"tracking.rms.{joint}",
                      f"RMS over the knots of robot {joint} − the clip's θ{i + 1} ({clip.source}; how "
                      f"closely the motion follows the human's)",
                      math.degrees(value), float(bound), "<=", "deg", GROUP_TRACKING, True)
            for i, ((joint, value), bound) in enumerate(zip(rms.items(), bounds))]
    return out


def clip_field_criteria(params: Any, trajectory: RobotTrajectory, clip: HumanMotion,
                        validation: Any = None) -> list[Criterion]:
    """The field's period against the clip's (module docstring); [] without PyBullet runs."""
    if validation is None:
        return []
    ref = validation.runs["field"][0]
    pace = float(ref.speed_ratio)
    period = float(trajectory.period_s) / pace if pace > 0 and math.isfinite(pace) else float("nan")
    tol = float(params.period_tolerance_fraction)
    band = (clip.period_s * (1.0 - tol), clip.period_s * (1.0 + tol))
    return [criterion(
        "pybullet.field.step_period",
        f"PyBullet, the clock-free field from the reference start: its cycle period (the motion's "
        f"{float(trajectory.period_s):.4f} s over its pace {pace:.3f}) within ±{100 * tol:g} % of the "
        f"clip's {clip.period_s:.4f} s" + ("" if params.pace_gating else " (informational)"),
        period, band, "in", "s", GROUP_PYBULLET, bool(params.pace_gating))]
