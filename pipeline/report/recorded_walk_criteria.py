"""Validation criteria of a recorded walk on a legged robot (the ``biped`` chain): the optimised
motion checked against its robot's description and its contact schedule, the tracking yardstick
in PyBullet, and the clock-free field's runs in PyBullet (``stages.validate_field``).

Every figure is recomputed here from the artefacts (the motion's q, v, a, motor torques and contact
forces; the schedule's modes and instants; the robot's description and URDF through
``pipeline.robots.multibody``), not read from the optimiser's own ``checks``, so that a motion
corrupted after the solve fails. Names come from the description: joints, contact points and
motors by name, no robot's names in the code.

Groups:

- ``"optimised motion"`` (gating): equations of motion (every row, and the base's rows apart),
  periodicity modulo the travel, the impact map at every switch, the active contacts'
  normal forces and friction, no force on an inactive point, each motor's torque limit, the joint
  limits, the held points' drift and speed, the inactive points above the floor, the switch
  instants and modes against the schedule's, convergence; for a schedule that travels backward
  (the moonwalk) also the travel's direction (d < 0) and the sliding heels' height y_m (a roller
  point's |z| while it is active: the thesis' closed-loop condition, eqs. 5.37–5.38);
- ``"tracking"`` (informational): RMS of robot − human per motion joint [deg];
- ``"pybullet"``: the tracking yardstick (``stages.track``: informational unless
  ``yardstick_gating``), its perturbed starts when the track stage ran any (read with defaults:
  older artefacts have none), and the clock-free field's runs (gating: the project's controller;
  a chain without them fails, saying so), beside the same pieces on a clock (informational); for
  a schedule that travels backward, the field's run from the reference start must travel backward;
  and the field's pushes and model errors when ``validate_field`` ran them
  (``recorded_walk_robustness``, gating).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from pipeline.contact.kinds import X, Z, kind
from pipeline.contact.mode_terms import mode_terms, problem_frames
from pipeline.contact.schedule import ContactSchedule
from pipeline.mocap.motion import HumanMotion
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.optimise.motion_checks import impact_map
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.report.clip_criteria import clip_field_criteria, clip_motion_criteria
from pipeline.report.knot_clock import knot_phases, reference_clock
from pipeline.report.criteria import Criterion, criterion
from pipeline.report.recorded_walk_robustness import (hybrid_corner_criteria, hybrid_criteria, hybrid_slice_criteria,
                                                      redrawn_text, resting_split, robustness_criteria, start_text)
from pipeline.robots.multibody import Multibody, load_multibody
from pipeline.sim.field_runs import IN_PLACE_M, period_travels
from pipeline.sim.start_energy import energy_spread

GROUP_MOTION = "optimised motion"
GROUP_TRACKING = "tracking"
GROUP_PYBULLET = "pybullet"


@dataclass(frozen=True)
class KnotContacts:
    """Per knot, the contact mode in force: ``phase`` (K,) the phase index of each knot and, per
    phase, the mode's contacts with their kinds (from the schedule)."""

    phase: np.ndarray
    modes: tuple


def eom_residual(robot: Multibody, trajectory: RobotTrajectory) -> np.ndarray:
    """(K, nv) RNEA(q, v, a) + D v − S u − Σ_c J_c(x, z)ᵀ f_c [N, N·m]: the artefact's motion,
    motor torques and world contact forces, through Pinocchio's frame Jacobians (LOCAL_WORLD_ALIGNED).
    A robot with closed loops: the loops' forces are not in the artefact (its residual is
    ``trajectory.eom_residual`` instead; ``eom_residual_source`` says which)."""
    if robot.description.loops:
        return np.asarray(trajectory.eom_residual, dtype=float)
    model, data = robot.model, robot.new_data()
    q, v, a = (np.asarray(x, dtype=float) for x in (trajectory.q, trajectory.v, trajectory.a))
    u = np.asarray(trajectory.motor_torque_nm, dtype=float)
    forces = np.asarray(trajectory.contact_forces_n, dtype=float)
    frames = [robot.contact_frame[name] for name in trajectory.contact_names]
    out = np.zeros_like(v)
    for k in range(q.shape[0]):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        gen = pin.rnea(model, data, q[k], v[k], a[k]) + robot.damping * v[k] - robot.S @ u[k]
        for c, fid in enumerate(frames):
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            gen = gen - J[X] * forces[k, c, 0] - J[Z] * forces[k, c, 1]
        out[k] = gen
    return out


def eom_residual_source(robot: Multibody) -> str:
    return ("the artefact's own residual (the loops' forces are not in it)" if robot.description.loops
            else "recomputed from q, v, a, the motor torques and the contact forces")


def _points(robot: Multibody, trajectory: RobotTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """(K, C, 3) world positions [m] and velocities [m/s] of the motion's contact points."""
    model, data = robot.model, robot.new_data()
    frames = [robot.contact_frame[name] for name in trajectory.contact_names]
    K = len(trajectory.t_s)
    pos, vel = np.zeros((K, len(frames), 3)), np.zeros((K, len(frames), 3))
    for k in range(K):
        pin.forwardKinematics(model, data, trajectory.q[k], trajectory.v[k])
        pin.updateFramePlacements(model, data)
        for c, fid in enumerate(frames):
            pos[k, c] = data.oMf[fid].translation
            vel[k, c] = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    return pos, vel


def _worst(values: dict[str, float], default: float = 0.0) -> tuple[float, str]:
    finite = {k: v for k, v in values.items() if not (isinstance(v, float) and math.isnan(v))}
    if len(finite) < len(values):
        return float("nan"), next(k for k in values if k not in finite)
    if not finite:
        return default, "none"
    name = max(finite, key=finite.get)
    return float(finite[name]), name


@dataclass(frozen=True)
class MotionFigures:
    """What the gating rows read, recomputed from the artefacts (units in the names)."""

    eom_rows: np.ndarray                  # (nv,) max |residual| per coordinate [N or N·m]
    periodicity: float                    # max |state(T⁺) − state(0)| modulo travel [m, rad, m/s, rad/s]
    switch_jump: float                    # max |state after − impact map of state before| at the
                                          # switches inside the cycle
    min_normal_n: dict                    # contact → smallest normal force while active [N]
    friction_excess_n: dict               # contact → max |f_t| − μ_eff f_n while active [N]
    friction_ratio: float                 # max |f_t| / f_n over active sticking points
    inactive_force_n: dict                # contact → largest |f| while inactive [N]
    torque_nm: dict                       # motor → max |τ| [N·m]
    joint_limit_excess_rad: dict          # joint → largest excess past a position limit [rad or m]
    hold_drift_m: dict                    # contact → largest held-coordinate drift while active [m]
    hold_speed_m_s: dict                  # contact → largest held-axis speed while active [m/s]
    clearance_m: dict                     # contact → lowest height while inactive [m]
    switch_error_s: float                 # max |phase start − schedule's switch| and |T − schedule T|
    modes_match: bool                     # the phases are the schedule's modes, in order
    tracking_rms_rad: dict                # motion joint → RMS robot − human [rad]
    roller_height_m: dict = None          # roller contact → largest |z| at the knots while active [m]


def motion_figures(robot: Multibody, trajectory: RobotTrajectory, schedule: ContactSchedule,
                   human: RecordedCycle | None) -> MotionFigures:
    """Recompute every figure of the gating rows (module docstring)."""
    tr = trajectory
    desc = robot.description
    names = tuple(tr.contact_names)
    q, v = np.asarray(tr.q, dtype=float), np.asarray(tr.v, dtype=float)
    forces = np.asarray(tr.contact_forces_n, dtype=float)
    phase = knot_phases(tr)
    P = len(tr.phase_start)
    modes = schedule.modes
    modes_match = (P == len(modes) and tuple(tr.mode_names) == tuple(m.name for m in modes)
                   and bool(np.all(phase >= 0)))
    res = eom_residual(robot, tr)
    mu = min(float(tr.friction_mu), float(desc.friction_mu))

    # contacts: forces, holds, clearance
    pos, vel = _points(robot, tr)
    min_normal = {n: float("inf") for n in names}
    excess = {n: -float("inf") for n in names}
    inactive = {n: 0.0 for n in names}
    drift = {n: 0.0 for n in names}
    speed = {n: 0.0 for n in names}
    clearance = {n: float("inf") for n in names}
    rolling = {}                       # a roller point's |z| while active (y_m of the moonwalk)
    ratio = 0.0
    anchor: dict[str, float] = {}      # a sticking point's x where its run of sticking phases began
    checks = tr.checks if isinstance(tr.checks, dict) else {}
    released = [list(pair) for pair in checks.get("unloaded_at_lift_off", ())]
    for p in range(min(P, len(modes))):
        mode = modes[p]
        ks = np.arange(int(tr.phase_start[p]), int(tr.phase_end[p]) + 1)
        prev = modes[p - 1] if p > 0 else None
        for c, name in enumerate(names):
            if name not in mode.contacts:
                clearance[name] = min(clearance[name], float(pos[ks, c, Z].min()))
                inactive[name] = max(inactive[name], float(np.abs(forces[ks, c]).max()))
                anchor.pop(name, None)
                continue
            k_ = kind(mode.kinds[mode.contacts.index(name)])
            fn, ft = forces[ks, c, 1], forces[ks, c, 0]
            # a point a lift-off releases unloaded is held at 0 N there, not at f_min
            held = np.array([[int(k), name] not in released for k in ks], dtype=bool)
            if held.any():
                min_normal[name] = min(min_normal[name], float(fn[held].min()))
            mu_eff = mu if (X in k_.force_axes or k_.tangential_from_normal) else 0.0
            excess[name] = max(excess[name], float(np.max(np.abs(ft) - mu_eff * fn)))
            if X in k_.force_axes:
                ratio = max(ratio, float(np.max(np.abs(ft) / np.maximum(fn, 1e-12))))
            for axis in k_.floor_axes:
                drift[name] = max(drift[name], float(np.abs(pos[ks, c, axis]).max()))
            if k_.name == "roller":
                rolling[name] = max(rolling.get(name, 0.0), float(np.abs(pos[ks, c, Z]).max()))
            for axis in k_.stick_axes:
                sticking_before = (prev is not None and name in prev.contacts and X in
                                   kind(prev.kinds[prev.contacts.index(name)]).stick_axes)
                if not sticking_before or name not in anchor:
                    anchor[name] = float(pos[ks[0], c, axis])
                drift[name] = max(drift[name], float(np.abs(pos[ks, c, axis] - anchor[name]).max()))
            for axis in k_.held_axes:
                speed[name] = max(speed[name], float(np.abs(vel[ks, c, axis]).max()))
            if not k_.stick_axes:
                anchor.pop(name, None)

    # switches: continuity and the impact map inside the cycle; the wrap modulo the travel
    frame_names, frame_ids = problem_frames(robot)
    terms = [mode_terms(robot, m, frame_names, mu, float(tr.min_normal_force_n)) for m in modes]
    periodicity = switch_jump = float("nan")
    if modes_match:
        periodicity = switch_jump = 0.0
        for s in range(P):
            pre, post = int(tr.phase_end[s]), int(tr.phase_start[(s + 1) % P])
            v_plus, _ = impact_map(robot, q[pre], v[pre], terms[(s + 1) % P], frame_ids)
            dq = q[post] - q[pre]
            if s == P - 1 and robot.base_index:
                dq[robot.base_index[0]] += float(tr.travel_m)   # q(0) = q(T) − d e_x
            jump = max(float(np.abs(dq).max()), float(np.abs(v[post] - v_plus).max()))
            if s == P - 1:
                periodicity = jump
            else:
                switch_jump = max(switch_jump, jump)

    # switch instants and period against the schedule's
    if modes_match:
        T = float(schedule.period_s)
        starts = np.mod(np.asarray(tr.t_s, dtype=float)[np.asarray(tr.phase_start, dtype=int)], T)
        d = np.abs(((starts - schedule.switch_times_s) + T / 2) % T - T / 2)
        switch_error = max(float(d.max()), abs(float(tr.period_s) - T))
    else:
        switch_error = float("nan")

    torques = np.asarray(tr.motor_torque_nm, dtype=float)
    torque = {m: float(np.abs(torques[:, i]).max()) if torques.size else float("nan")
              for i, m in enumerate(desc.motor_joints)}
    limits = {}
    for i, j in enumerate(robot.joint_names):
        if np.isfinite(robot.lower[i]) or np.isfinite(robot.upper[i]):
            limits[j] = float(max(0.0, np.max(q[:, i] - robot.upper[i]), np.max(robot.lower[i] - q[:, i])))

    tracking = {}
    if human is not None:
        t_ref = reference_clock(tr, schedule)
        ref = human.evaluate(np.mod(t_ref, human.period_s), 0)
        for i, j in enumerate(human.joints):
            tracking[j] = float(np.sqrt(np.mean((q[:, robot.index(j)] - ref[:, i]) ** 2)))
    return MotionFigures(
        eom_rows=np.abs(res).max(axis=0), periodicity=periodicity, switch_jump=switch_jump,
        min_normal_n=min_normal, friction_excess_n=excess, friction_ratio=ratio,
        inactive_force_n=inactive, torque_nm=torque, joint_limit_excess_rad=limits,
        hold_drift_m=drift, hold_speed_m_s=speed, clearance_m=clearance, switch_error_s=switch_error,
        modes_match=modes_match, tracking_rms_rad=tracking, roller_height_m=rolling)


def motion_criteria(params: Any, robot: Multibody, trajectory: RobotTrajectory,
                    schedule: ContactSchedule, human: RecordedCycle | None) -> list[Criterion]:
    """The gating rows of the optimised motion, and the informational tracking rows."""
    f = motion_figures(robot, trajectory, schedule, human)
    desc = robot.description
    base = list(robot.base_index)
    f_min = float(trajectory.min_normal_force_n)
    mu = min(float(trajectory.friction_mu), float(desc.friction_mu))
    free = bool(trajectory.checks.get("free_period", False)) if isinstance(trajectory.checks, dict) else False
    worst_row = int(np.argmax(f.eom_rows)) if f.eom_rows.size else 0
    g = GROUP_MOTION
    normal, n_at = _worst({k: -v for k, v in f.min_normal_n.items() if math.isfinite(v)})
    released = (trajectory.checks.get("unloaded_at_lift_off", ()) if isinstance(trajectory.checks, dict)
                else ())
    friction, fr_at = _worst({k: v for k, v in f.friction_excess_n.items() if math.isfinite(v)})
    inactive, in_at = _worst(f.inactive_force_n)
    drift, dr_at = _worst(f.hold_drift_m)
    speed, sp_at = _worst(f.hold_speed_m_s)
    low, lo_at = _worst({k: -v for k, v in f.clearance_m.items() if math.isfinite(v)})
    limit, li_at = _worst(f.joint_limit_excess_rad)
    out = [
        criterion("motion.eom_residual_max",
                  f"max |M a + h + D v − S τ − Σ Jᵀ f| over every coordinate and knot, "
                  f"{eom_residual_source(robot)} (largest in {robot.joint_names[worst_row]})",
                  float(f.eom_rows.max()), float(params.eom_residual_max), "<=", "N·m", g),
        criterion("motion.eom_residual_base",
                  "max equation-of-motion residual in the base's rows ("
                  + ", ".join(robot.joint_names[i] for i in base)
                  + "): the floating base moves only by the contact forces",
                  float(f.eom_rows[base].max()) if base else 0.0, float(params.eom_residual_max),
                  "<=", "N·m", g),
        criterion("motion.periodicity",
                  f"max |x(T⁺) − x(0)| over the state after the impact map, the base's x less the "
                  f"travel of {float(trajectory.travel_m):.4f} m",
                  f.periodicity, float(params.periodicity_tolerance), "<=", "", g),
        criterion("motion.switch_impact_map",
                  "max |x after − x before| at each switch inside the cycle, the velocities after "
                  "the impact map of the mode that starts (a lift-off: continuity)",
                  f.switch_jump, float(params.periodicity_tolerance), "<=", "", g),
        criterion("motion.min_normal_force",
                  f"min floor normal force on an active contact point (lowest: {n_at}) ≥ f_min "
                  f"{f_min:g} N (the [optimise] bound) − {params.normal_force_tolerance_n:g} N"
                  + (f"; the {len(released)} points released unloaded at a lift-off "
                     f"([optimise] unload_at_lift_off) are left out there, where their bound is 0 N"
                     if released else ""),
                  -normal if math.isfinite(normal) else float("nan"),
                  f_min - float(params.normal_force_tolerance_n), ">=", "N", g),
        criterion("motion.friction_cone",
                  f"max |f_t| − μ f_n on an active contact point [N] (worst: {fr_at}; μ = {mu:g}, the "
                  f"smaller of the motion's and the floor's; a roller carries no tangential force, "
                  f"a sliding point μ f_n); largest |f_t| / f_n of a sticking point {f.friction_ratio:.6f}",
                  friction, float(params.friction_tolerance_n), "<=", "N", g),
        criterion("motion.inactive_force",
                  f"max |f| on a contact point that its mode leaves inactive (largest: {in_at})",
                  inactive, float(params.normal_force_tolerance_n), "<=", "N", g),
    ]
    for m in desc.motors:
        out.append(criterion(
            f"motion.torque.{m.joint}",
            f"max |τ| of motor {m.joint} ≤ its limit {m.torque_limit_nm:g} N·m (the robot's "
            f"description) + {params.torque_slack_nm:g} N·m",
            f.torque_nm.get(m.joint, float("nan")), m.torque_limit_nm + float(params.torque_slack_nm),
            "<=", "N·m", g))
    out += [
        criterion("motion.joint_limits",
                  f"max excess of a joint past its URDF position limit (largest: {li_at})",
                  limit, float(params.joint_limit_tolerance_rad), "<=", "rad", g),
        criterion("motion.hold_drift",
                  f"max drift of a held contact coordinate while its point is active: a sticking "
                  f"point's x from where it touched down, an active point's height (worst: {dr_at})",
                  drift, float(params.hold_tolerance_m), "<=", "m", g),
        criterion("motion.hold_speed",
                  f"max speed of a held contact coordinate while its point is active (worst: {sp_at})",
                  speed, float(params.hold_speed_tolerance_m_s), "<=", "m/s", g),
        criterion("motion.inactive_clearance",
                  f"min height above the floor of a contact point while inactive (lowest: {lo_at})",
                  -low if math.isfinite(low) else float("nan"), float(params.clearance_min_m),
                  ">=", "m", g),
        criterion("motion.schedule_modes",
                  "the motion's phases are the schedule's modes, in order ("
                  + ", ".join(mm.name for mm in schedule.modes) + ")",
                  bool(f.modes_match), True, ">=", "", g),
        criterion("motion.switch_times",
                  "max |switch instant − the schedule's| over the phases, and |period − the "
                  "schedule's period|" + (" (free period: the robot chose its own phase durations; "
                                         "informational)" if free else ""),
                  f.switch_error_s, float(params.switch_time_tolerance_s), "<=", "s", g, not free),
        criterion("motion.converged", f"the optimiser ({trajectory.method}) reached its tolerances",
                  bool(trajectory.converged), True, ">=", "", g),
    ]
    if schedule.travel == "backward":
        out += backward_criteria(params, trajectory, f)
    for joint, rms in f.tracking_rms_rad.items():
        out.append(criterion(
            f"tracking.rms.{joint}",
            f"RMS over the knots of robot − human {joint} (the imported stride, retargeted; "
            f"informational)", math.degrees(rms), float(params.max_tracking_rms_deg), "<=", "deg",
            GROUP_TRACKING, False))
    return out


def backward_criteria(params: Any, trajectory: RobotTrajectory, f: MotionFigures) -> list[Criterion]:
    """A schedule travelling backward (the moonwalk): the cycle's travel d < 0, and y_m, the
    sliding (roller) heels' height while they slide, ≤ ``sliding_height_max_m``."""
    heights = dict(f.roller_height_m or {})
    y_m, at = _worst(heights, float("nan"))
    return [
        criterion("motion.travel_backward",
                  f"the base's x travel per cycle d ≤ −{IN_PLACE_M:g} m (a smaller |d| is a motion in "
                  f"place): the body travels backwards every cycle (the schedule's travel \"backward\")",
                  float(trajectory.travel_m), -IN_PLACE_M, "<=", "m", GROUP_MOTION),
        criterion("motion.sliding_heel_height",
                  f"y_m: max |z| of a sliding heel (a roller point: no friction, z held) at the knots "
                  f"while it slides (worst: {at or 'no roller point'}; thesis eqs. 5.37–5.38)",
                  y_m, float(params.sliding_height_max_m), "<=", "m", GROUP_MOTION),
    ]


def yardstick_criteria(params: Any, tracking_output: Any) -> list[Criterion]:
    """The PyBullet tracking yardstick (``stages.track``) and its perturbed starts, if any."""
    if tracking_output is None:
        return [criterion("pybullet.yardstick.cycles", "PyBullet tracking yardstick: no track stage ran",
                          float("nan"), int(params.yardstick_min_cycles), ">=", "cycles",
                          GROUP_PYBULLET, bool(params.yardstick_gating))]
    r = tracking_output.result
    fell = f"fell at {r.run.fall_time_s:.2f} s: {r.run.fall_reason}" if r.run.fell else "no fall"
    own = "".join(f", {name} {kp:g} / {kd:g}" for name, (kp, kd) in sorted(tracking_output.motor_gains.items()))
    role = "gating" if params.yardstick_gating else "informational"
    out = [criterion(
        "pybullet.yardstick.cycles",
        f"PyBullet tracking yardstick (feed-forward torques + joint PD on a phase clock, kp "
        f"{tracking_output.kp_nm_per_rad:g} N·m/rad, kd {tracking_output.kd_nm_s_per_rad:g} N·m·s/rad{own}; "
        f"not the project's controller): phase-clock cycles completed in {tracking_output.cycles_asked} "
        f"periods of run time from the reference start ({fell}; {role})",
        int(r.cycles), int(params.yardstick_min_cycles), ">=", "cycles", GROUP_PYBULLET,
        bool(params.yardstick_gating))]
    perturbed = tuple(getattr(tracking_output, "perturbed", ()) or ())
    n_min = int(params.yardstick_min_cycles)
    if perturbed:
        cycles = [int(p.result.cycles) for p in perturbed]
        text = (f"PyBullet tracking yardstick from {len(perturbed)} random starts (seed "
                f"{tracking_output.perturbation_seed}, every coordinate of the state at "
                f"{start_text(getattr(tracking_output, 'perturbation_knot', 0))} within ±"
                f"{tracking_output.perturbation_fraction:g} of its amplitude, kept on the stance "
                f"contacts): starts completing ≥ {n_min} cycles (cycles per start {cycles}; {role})")
        value = sum(c >= n_min for c in cycles)
    elif getattr(tracking_output, "perturbation_requested", 0):
        text = (f"perturbed starts of the yardstick completing ≥ {n_min} cycles: none of the "
                f"{tracking_output.perturbation_requested} asked could be drawn (the stance contacts "
                f"of {tracking_output.perturbation_unprojected} draws could not be put back; {role})")
        value = 0
    elif not params.yardstick_gating:   # asked for none, and the yardstick decides nothing: no row
        return out
    else:
        text = f"perturbed starts of the yardstick completing ≥ {n_min} cycles: the track stage ran none ({role})"
        value = float("nan")
    asked = int(getattr(tracking_output, "perturbation_requested", 0) or len(perturbed))
    needed = int(min(params.min_perturbed_survivors, asked)) if asked else int(params.min_perturbed_survivors)
    out.append(criterion("pybullet.yardstick.perturbed_survivors", text, value, needed, ">=", "runs",
                         GROUP_PYBULLET, bool(params.yardstick_gating)))
    return out


def field_criteria(params: Any, validation: Any = None, travel: str = "forward",
                   x_index: int | None = None, period_s: float = float("nan"), energy: str = "") -> list[Criterion]:
    """The clock-free field in PyBullet (``stages.validate_field``), gating: cycles walked from the
    reference start, and the perturbed starts that walked as many; then the same pieces on a clock
    (informational: the comparison). A chain without the stage fails the first row, saying so.
    ``travel``: the schedule's; "backward" adds a gating row: the field's run from the reference
    start travels backward (``WalkRun.travel_m`` < 0), and backward in every whole period of it
    (the largest travel over one period, ``x_index`` the base's x, < 0). ``energy``: how large the
    random starts are in energy (``start_energy.EnergySpread.text``), written in their rows."""
    n_min = int(params.field_min_cycles)
    if validation is None:
        return [criterion("pybullet.field.cycles",
                          f"clock-free field in PyBullet ≥ {n_min} cycles from the reference start: not "
                          f"built for this chain (no validate_field artefact)",
                          float("nan"), n_min, ">=", "cycles", GROUP_PYBULLET, True)]
    out = []
    for controller, role, gating in (("field", "the clock-free field (the project's controller)", True),
                                     ("clocked", "the field's pieces on a clock (informational)", False)):
        runs = validation.runs[controller]
        ref, rest = runs[0], runs[1:]
        fell = (f"fell at {ref.run.fall_time_s:.2f} s: {ref.run.fall_reason}" if ref.run.fell
                else "no fall")
        out.append(criterion(
            f"pybullet.{controller}.cycles",
            f"PyBullet, {role}: cycles walked in {validation.cycles_asked} periods from the reference "
            f"start ({fell}; speed {ref.speed_ratio:.2f} of the motion's)",
            int(ref.cycles), n_min, ">=", "cycles", GROUP_PYBULLET, gating))
        if travel == "backward":
            per = (period_travels(ref.run, x_index, period_s) if x_index is not None
                   else np.zeros(0))
            worst = float(per.max()) if per.size else float("nan")
            out.append(criterion(
                f"pybullet.{controller}.travel_backward",
                f"PyBullet, {role}: the base's x travel of the run from the reference start "
                f"{float(ref.travel_m):.3f} m in all ({ref.cycles} cycles walked); the largest over one "
                f"of its {per.size} whole periods ≤ −{IN_PLACE_M:g} m: backwards every period",
                worst, -IN_PLACE_M, "<=", "m", GROUP_PYBULLET, gating))
        asked = max(len(rest), int(getattr(validation, "perturbation_requested", 0) or 0))
        if asked:
            unprojected = int(getattr(validation, "perturbation_unprojected", 0) or 0)
            missing = (f"; only {len(rest)} of {asked} could be drawn ({unprojected} draws whose "
                       f"stance contacts could not be put back): the missing ones count as fallen"
                       if len(rest) < asked else "")
            out.append(criterion(
                f"pybullet.{controller}.perturbed_survivors",
                f"PyBullet, {role}: of {asked} random starts (seed {validation.perturbation_seed}, "
                f"every coordinate of the state at {start_text(getattr(validation, 'perturbation_knot', 0))} "
                f"within ±{validation.perturbation_fraction:g} of its amplitude, kept on the stance contacts; "
                f"{validation.perturbation_discarded} draws discarded inside the floor"
                f"{redrawn_text(getattr(validation, 'perturbation_resting_discarded', 0))}{missing}"
                f"{'; ' + energy if energy else ''}), "
                f"those walking ≥ {n_min} cycles (cycles per start {[r.cycles for r in rest]}"
                + resting_split(rest, getattr(validation, "perturbation_resting", ()), n_min, "walk") + ")",
                int(validation.survivors(controller, n_min)),
                int(min(params.min_perturbed_survivors, asked)), ">=", "runs", GROUP_PYBULLET,
                gating and bool(getattr(params, "robustness_gating", True))))
    return out


def _energy_text(robot: Multibody, trajectory: RobotTrajectory, validation: Any) -> str:
    """The PyBullet random starts' energy spread (``start_energy``), from each run's first sample;
    "" without them."""
    runs = tuple(validation.runs["field"][1:]) if validation is not None else ()
    if not runs or not all(hasattr(r.run, "q") and len(r.run.q) for r in runs):
        return ""
    knot = int(getattr(validation, "perturbation_knot", 0))
    return energy_spread(robot, trajectory, knot, [(r.run.q[0], r.run.v[0]) for r in runs]).text()


def evaluate_recorded_walk(params: Any, human: RecordedCycle | None, schedule: ContactSchedule,
                           optimise_output: Any, tracking_output: Any = None,
                           validation: Any = None, hybrid: Any = None,
                           clip: HumanMotion | None = None) -> list[Criterion]:
    """Every criterion of a recorded walk, in report order (motion, tracking, pybullet).
    ``params``: a ``recorded_walk_part.RecordedReportParams`` (any object with its attributes);
    ``clip``: the imported clip of a clip's chain, whose rows (``clip_criteria``) follow the
    motion's and the field's."""
    trajectory = optimise_output.optimised
    robot = load_multibody(trajectory.robot)
    out = motion_criteria(params, robot, trajectory, schedule, human)
    if clip is not None:
        out += clip_motion_criteria(params, robot, trajectory, schedule, clip)
    out += yardstick_criteria(params, tracking_output)
    x = robot.base_index[0] if robot.base_index else None
    out += field_criteria(params, validation, schedule.travel, x, float(trajectory.period_s),
                          _energy_text(robot, trajectory, validation))
    if clip is not None:
        out += clip_field_criteria(params, trajectory, clip, validation)
    out += robustness_criteria(params, validation)
    out += hybrid_criteria(params, hybrid)
    out += hybrid_corner_criteria(hybrid)
    out += hybrid_slice_criteria(hybrid)
    return out


def criteria_by_id(criteria: Sequence[Criterion]) -> dict[str, Criterion]:
    return {c.id: c for c in criteria}
