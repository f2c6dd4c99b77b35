"""The run's Rerun recording (``run.rrd``): human markers, the reference motion and the simulations
on one timeline ``"t"`` (duration, seconds).

The reference cycle (and the human's) is repeated periodically over the simulated duration so the
PyBullet runs can be compared with it frame by frame. Every series is decimated to at most
``max_rate_hz`` samples per second to keep the file small.

Drawing needs only three lengths of the robot (``RobotGeometry``) and its configuration
q = (x, z, θ1, θ2): (x, z) is the leg link's origin, midway between the feet, in the world's
x–z (frontal) plane; the leg link is rotated by θ1 about the world y axis, the head by θ1 + θ2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from pipeline.mocap.motion import MARKERS, HumanMotion
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory
from pipeline.robots.multibody import load_multibody
from pipeline.sim.rollout import Rollout, SimulationOutput

APP_ID = "motion-convert"
TIMELINE = "t"

ENTITY_PATHS = {
    "/": "world frame, right-handed, z up (static view coordinates)",
    "human/markers": "Points3D: the virtual markers head_top, belly, right_toe, left_toe per source "
                     "frame, repeated each cycle [m]",
    "human/stick": "LineStrips3D: the human two-link stick figure, each toe → belly → head_top [m]",
    "robot/reference/links": "LineStrips3D: the optimised reference robot from RobotTrajectory.q — "
                             "stance foot pivot → other foot, feet midpoint → head joint (leg), "
                             "head joint → head CoM [m]",
    "robot/reference/torque": "Scalars: reference head motor torque τ [N·m]",
    "robot/reference/floor_force/normal": "Scalars: reference stance-foot floor normal force [N]",
    "robot/reference/floor_force/tangential": "Scalars: reference stance-foot floor tangential force [N]",
    "robot/reference/eom_residual": "Scalars: max |M a + h − Sᵀτ − Jᵀλ| over the coordinates at each "
                                    "knot of the reference [N·m or N]",
    "robot/reference/theta1": "Scalars: reference leg tilt θ1 [rad]",
    "robot/reference/theta2": "Scalars: reference head angle θ2 [rad]",
    "robot/reference/joint/<joint>": "Scalars: every coordinate q of the reference, by its joint's "
                                     "name in the robot's description [m or rad] (core motions)",
    "robot/reference/contact/<contact>/normal": "Scalars: the floor's normal force on each contact point "
                                                "of the robot's description, 0 while inactive [N] (core)",
    "robot/reference/contact/<contact>/tangential": "Scalars: its tangential (world x) force [N] (core)",
    "robot/reference/motor/<motor>": "Scalars: each motor's torque, by its joint's name [N·m] (core)",
    "sim/pybullet/reference_start/links": "LineStrips3D: the PyBullet run of the optimised controller "
                                          "from the reference start, from Rollout.q [m]",
    "sim/pybullet/reference_start/theta1": "Scalars: simulated θ1, optimised controller, reference start [rad]",
    "sim/pybullet/reference_start/theta2": "Scalars: simulated θ2, optimised controller, reference start [rad]",
    "sim/pybullet/reference_start/torque": "Scalars: applied (clipped) torque, optimised controller, "
                                           "reference start [N·m]",
    "sim/pybullet/<label>/theta1": "Scalars: simulated θ1 of each perturbed start of the optimised "
                                   "controller, <label> = Rollout.label (e.g. perturbed-0) [rad]",
    "sim/baseline/reference_start/theta1": "Scalars: simulated θ1 of the unoptimised-human-data "
                                           "controller from the reference start [rad]",
    "sim/baseline/<label>/theta1": "Scalars: simulated θ1 of each perturbed start of the "
                                   "unoptimised-human-data controller [rad]",
}
"""Entity path → what is logged there (units in brackets)."""


@dataclass(frozen=True)
class RobotGeometry:
    """The robot lengths needed to draw it (drawing only; the dynamics use the robot model).

    Attributes:
        foot_spacing_m: distance between the two feet along the leg link's x axis [m].
        leg_length_m: l1, from the feet midpoint up the leg to the head joint [m].
        head_com_m: l3, from the head joint to the head's centre of mass [m].
    """

    foot_spacing_m: float = 0.06
    leg_length_m: float = 0.21
    head_com_m: float = 0.11


def robot_points(q: np.ndarray, geometry: RobotGeometry) -> dict[str, np.ndarray]:
    """World points of the robot for configurations q = (x, z, θ1, θ2, …), shape (..., ≥4).

    Returns (..., 3) arrays: "right_foot", "left_foot" (at ±w/2 on the leg link's x axis; the
    right foot is on +x so it is the lower one when θ1 > 0), "base" (feet midpoint), "head_joint"
    (l1 up the leg), "head_com" (l3 along the head, at θ1 + θ2 from vertical).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1] < 4:
        raise ValueError(f"q needs (x, z, θ1, θ2) in its last axis, got shape {q.shape}")
    x, z, t1, t2 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    zero = np.zeros_like(x)
    base = np.stack([x, zero, z], axis=-1)
    lateral = np.stack([np.cos(t1), zero, -np.sin(t1)], axis=-1)  # leg link x axis
    up = np.stack([np.sin(t1), zero, np.cos(t1)], axis=-1)  # leg link z axis
    head_dir = np.stack([np.sin(t1 + t2), zero, np.cos(t1 + t2)], axis=-1)
    half = 0.5 * geometry.foot_spacing_m
    head_joint = base + geometry.leg_length_m * up
    return {
        "right_foot": base + half * lateral,
        "left_foot": base - half * lateral,
        "base": base,
        "head_joint": head_joint,
        "head_com": head_joint + geometry.head_com_m * head_dir,
    }


def configuration_from_theta(theta: np.ndarray, geometry: RobotGeometry) -> np.ndarray:
    """q = (x, z, θ1, θ2) with the stance foot (right when θ1 > 0) pinned at the world origin.

    For drawing runs whose configuration lacks the base coordinates. theta: (T, 2) → (T, 4).
    """
    theta = np.asarray(theta, dtype=float).reshape(-1, 2)
    t1 = theta[:, 0]
    side = np.where(t1 >= 0.0, 1.0, -1.0)  # +1: right foot (+w/2) is the pivot
    half = 0.5 * geometry.foot_spacing_m
    x = -side * half * np.cos(t1)
    z = side * half * np.sin(t1)
    return np.column_stack([x, z, theta])


def link_strips(q: np.ndarray, geometry: RobotGeometry) -> np.ndarray:
    """The three line strips of each configuration: (..., ≥4) → (..., 3, 2, 3).

    Strip 0: stance foot (the lower one) → other foot; 1: feet midpoint → head joint (leg);
    2: head joint → head CoM.
    """
    p = robot_points(q, geometry)
    right_stance = (p["right_foot"][..., 2] <= p["left_foot"][..., 2])[..., None]
    stance = np.where(right_stance, p["right_foot"], p["left_foot"])
    swing = np.where(right_stance, p["left_foot"], p["right_foot"])
    return np.stack([np.stack([stance, swing], axis=-2),
                     np.stack([p["base"], p["head_joint"]], axis=-2),
                     np.stack([p["head_joint"], p["head_com"]], axis=-2)], axis=-3)


def decimate(t_s: np.ndarray, max_rate_hz: float) -> np.ndarray:
    """Indices of the first sample in each 1/max_rate_hz time bin (≤ max_rate_hz samples per second)."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    bins = np.floor((t - t[0]) * float(max_rate_hz) + 1e-9).astype(np.int64)
    _, first = np.unique(bins, return_index=True)
    return np.sort(first)


def _cycle_samples(t_s: np.ndarray, period_s: float) -> np.ndarray:
    """Indices of one cycle's samples with t in [0, period), duplicates (switch knots) removed."""
    t = np.asarray(t_s, dtype=float)
    keep = np.flatnonzero(t < period_s - 1e-12)
    if keep.size == 0:
        return keep
    _, first = np.unique(t[keep], return_index=True)
    return keep[np.sort(first)]


def periodic_schedule(t_s: np.ndarray, period_s: float, duration_s: float,
                      max_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(sample index, time) pairs repeating one cycle's samples over [0, duration], decimated."""
    idx = _cycle_samples(t_s, period_s)
    if idx.size == 0 or not (period_s > 0):
        return np.zeros(0, dtype=int), np.zeros(0)
    n_cycles = max(1, int(math.ceil(duration_s / period_s - 1e-9)))
    t0 = np.asarray(t_s, dtype=float)[idx]
    times = (t0[None, :] + period_s * np.arange(n_cycles)[:, None]).reshape(-1)
    which = np.tile(idx, n_cycles)
    inside = times <= max(duration_s, period_s) + 1e-12
    times, which = times[inside], which[inside]
    sel = decimate(times, max_rate_hz)
    return which[sel], times[sel]


def log_scalars(rec: rr.RecordingStream, path: str, t_s: np.ndarray, values: np.ndarray) -> None:
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size == 0:
        return
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=float))],
                     columns=rr.Scalars.columns(scalars=values))


def log_strips(rec: rr.RecordingStream, path: str, t_s: np.ndarray, strips: np.ndarray,
            colors: np.ndarray, radius: float) -> None:
    """Line strips per time sample as one column; strips: (T, S, P, 3). Style logged once, static."""
    strips = np.asarray(strips, dtype=float)
    if strips.shape[0] == 0:
        return
    n, per = strips.shape[0], strips.shape[1]
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=float))],
                     columns=rr.LineStrips3D.columns(strips=list(strips.reshape(n * per, *strips.shape[2:])))
                     .partition(np.full(n, per)))
    rec.log(path, rr.LineStrips3D.from_fields(colors=colors, radii=np.full(per, radius)), static=True)


def _rollout_q(rollout: Rollout, geometry: RobotGeometry) -> np.ndarray:
    q = np.asarray(rollout.q, dtype=float)
    if q.ndim == 2 and q.shape[1] >= 4 and q.shape[0] == len(rollout.t_s):
        return q
    return configuration_from_theta(np.asarray(rollout.x)[:, :2], geometry)


def _trajectory_q(trajectory: RobotTrajectory, geometry: RobotGeometry) -> np.ndarray:
    q = np.asarray(trajectory.q, dtype=float)
    if q.ndim == 2 and q.shape[1] >= 4 and q.shape[0] == len(trajectory.t_s):
        return q
    return configuration_from_theta(trajectory.theta_rad, geometry)


def _sim_path(rollout: Rollout) -> str:
    return "reference_start" if rollout.label == "reference" else rollout.label


LINK_COLORS = np.array([[200, 120, 40], [60, 110, 200], [200, 60, 60]], dtype=np.uint8)
SIM_COLORS = np.array([[120, 120, 120], [30, 160, 90], [30, 160, 90]], dtype=np.uint8)
HUMAN_COLORS = np.array([[180, 180, 60], [180, 180, 60]], dtype=np.uint8)


def write_recording(path: Path, human: HumanMotion | None, optimise_output: OptimiseOutput,
                    simulation_output: SimulationOutput | None, geometry: RobotGeometry,
                    max_rate_hz: float = 200.0) -> Path:
    """Write ``run.rrd`` at ``path`` with the entities of ``ENTITY_PATHS``; returns the path."""
    path = Path(path)
    rec = rr.RecordingStream(APP_ID)
    rec.save(path)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    ref = optimise_output.optimised
    period = float(ref.period_s)
    rollouts_opt = tuple(simulation_output.optimised) if simulation_output is not None else ()
    rollouts_base = tuple(simulation_output.baseline) if simulation_output is not None else ()
    ends = [float(r.t_s[-1]) for r in rollouts_opt + rollouts_base if len(r.t_s)]
    duration = max(ends + [period])

    # The reference, repeated over the simulated duration.
    k_idx, k_t = periodic_schedule(ref.t_s, period, duration, max_rate_hz)
    q_ref = _trajectory_q(ref, geometry)
    log_strips(rec, "robot/reference/links", k_t, link_strips(q_ref[k_idx], geometry), LINK_COLORS, 0.004)
    theta = np.asarray(ref.theta_rad, dtype=float)
    force = np.asarray(ref.contact_force_n, dtype=float)
    residual = np.max(np.abs(np.asarray(ref.eom_residual, dtype=float).reshape(len(ref.t_s), -1)), axis=1)
    log_scalars(rec, "robot/reference/theta1", k_t, theta[k_idx, 0])
    log_scalars(rec, "robot/reference/theta2", k_t, theta[k_idx, 1])
    log_scalars(rec, "robot/reference/torque", k_t, np.asarray(ref.tau_nm, dtype=float)[k_idx])
    log_scalars(rec, "robot/reference/floor_force/tangential", k_t, force[k_idx, 0])
    log_scalars(rec, "robot/reference/floor_force/normal", k_t, force[k_idx, 1])
    log_scalars(rec, "robot/reference/eom_residual", k_t, residual[k_idx])
    for name, series in _core_series(ref).items():
        log_scalars(rec, f"robot/reference/{name}", k_t, series[k_idx])

    # The human's source frames, repeated the same way.
    if human is not None and len(human.frame_t_s):
        frame_t = np.asarray(human.frame_t_s, dtype=float) - float(human.frame_t_s[0])
        f_idx, f_t = periodic_schedule(frame_t, float(human.period_s), duration, max_rate_hz)
        markers = np.asarray(human.frame_markers_m, dtype=float)
        i_head, i_belly = MARKERS.index("head_top"), MARKERS.index("belly")
        i_rt, i_lt = MARKERS.index("right_toe"), MARKERS.index("left_toe")
        if f_idx.size:
            m = markers[f_idx]  # (T, 4, 3)
            rec.send_columns("human/markers", indexes=[rr.TimeColumn(TIMELINE, duration=f_t)],
                             columns=rr.Points3D.columns(positions=m.reshape(-1, 3))
                             .partition(np.full(f_idx.size, len(MARKERS))))
            rec.log("human/markers", rr.Points3D.from_fields(labels=list(MARKERS), radii=0.01), static=True)
            # Each toe → belly → head_top; the left one stops at the belly (shared segment).
            right = m[:, [i_rt, i_belly, i_head]]
            left = np.concatenate([m[:, [i_lt, i_belly]], m[:, [i_belly]]], axis=1)  # pad to 3 points
            log_strips(rec, "human/stick", f_t, np.stack([right, left], axis=1), HUMAN_COLORS, 0.008)

    # The simulations.
    for rollout in rollouts_opt:
        t = np.asarray(rollout.t_s, dtype=float)
        sel = decimate(t, max_rate_hz)
        x = np.asarray(rollout.x, dtype=float)
        base = f"sim/pybullet/{_sim_path(rollout)}"
        log_scalars(rec, f"{base}/theta1", t[sel], x[sel, 0])
        if rollout.label == "reference":
            q = _rollout_q(rollout, geometry)
            log_strips(rec, f"{base}/links", t[sel], link_strips(q[sel], geometry), SIM_COLORS, 0.004)
            log_scalars(rec, f"{base}/theta2", t[sel], x[sel, 1])
            log_scalars(rec, f"{base}/torque", t[sel], np.asarray(rollout.u_nm, dtype=float)[sel])
    for rollout in rollouts_base:
        t = np.asarray(rollout.t_s, dtype=float)
        sel = decimate(t, max_rate_hz)
        x = np.asarray(rollout.x, dtype=float)
        log_scalars(rec, f"sim/baseline/{_sim_path(rollout)}/theta1", t[sel], x[sel, 0])

    rec.flush()
    rec.disconnect()
    return path


def _core_series(trajectory: RobotTrajectory) -> dict[str, np.ndarray]:
    """Per joint, per contact and per motor series of a motion made on the core (its description
    names them); empty for the thesis methods' two-link motions."""
    if not trajectory.contact_names:
        return {}
    robot = load_multibody(trajectory.robot)
    desc, joints = robot.description, robot.joint_names
    out = {f"joint/{j}": np.asarray(trajectory.q, dtype=float)[:, i] for i, j in enumerate(joints)}
    forces = np.asarray(trajectory.contact_forces_n, dtype=float)
    for c, name in enumerate(trajectory.contact_names):
        out[f"contact/{name}/tangential"] = forces[:, c, 0]
        out[f"contact/{name}/normal"] = forces[:, c, 1]
    torques = np.asarray(trajectory.motor_torque_nm, dtype=float)
    for m, motor in enumerate(desc.motor_joints):
        out[f"motor/{motor}"] = torques[:, m]
    return out


def expected_entity_paths(simulation_output: SimulationOutput | None,
                          optimise_output: OptimiseOutput | None = None) -> list[str]:
    """The concrete entity paths ``write_recording`` logs for these runs (``<label>`` expanded;
    ``<joint>``, ``<contact>``, ``<motor>`` from the optimised motion when given)."""
    paths = []
    core = _core_series(optimise_output.optimised) if optimise_output is not None else {}
    for p in ENTITY_PATHS:
        if p == "/":
            continue
        if any(tag in p for tag in ("<joint>", "<contact>", "<motor>")):
            stem = p.split("robot/reference/")[1].split("/<")[0]
            suffix = p.rsplit(">", 1)[1]
            paths += [f"robot/reference/{n}" for n in core
                      if n.startswith(stem + "/") and n.endswith(suffix)]
            continue
        if "<label>" in p:
            if simulation_output is not None:
                runs = (simulation_output.baseline if p.startswith("sim/baseline/")
                        else simulation_output.optimised)
                paths += [p.replace("<label>", _sim_path(r)) for r in runs if r.label != "reference"]
            continue
        paths.append(p)
    return paths
