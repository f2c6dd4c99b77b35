"""A recorded walk's Rerun recording (``run.rrd``): the human's landmarks, the optimised robot and
its PyBullet runs — the clock-free field's and the tracking yardstick's — side by side, on one
timeline ``"t"`` (duration, seconds).

They walk in parallel lanes along world y (``LANES_M``): the human's sagittal landmarks
(``RecordedCycle.frame_points_m``, scaled to the robot), the optimised cycle repeated with its
forward travel over the longest run's time, and the PyBullet runs' logs (the field's from the
reference start). The robots are line
strips per link from Pinocchio's forward kinematics (``pipeline.report.robot_drawing``); scalars
per joint, contact point and motor carry the names of the robot's description. Every series is
decimated to at most ``max_rate_hz`` samples per second.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from pipeline.mocap.planar_chain import POINTS
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.report.recording import APP_ID, TIMELINE, decimate, log_scalars, log_strips, periodic_schedule
from pipeline.report.robot_drawing import segment_plan, segments
from pipeline.robots.multibody import load_multibody

LANES_M = {"human": -0.4, "robot": 0.0, "pybullet": 0.4, "field": 0.8}
"""World y of each lane [m]."""

ENTITY_PATHS = {
    "/": "world frame, right-handed, z up (static view coordinates)",
    "human/landmarks": "Points3D: the human's sagittal landmarks per stride frame (IK fit, scaled to "
                       "the robot), repeated each cycle with the stride's travel, lane y = −0.4 m [m]",
    "human/stick": "LineStrips3D: the human's chain, shoulder → hip → each knee → ankle → heel → toe [m]",
    "robot/optimised/links": "LineStrips3D: the optimised robot, one strip per link from Pinocchio's "
                             "forward kinematics, the cycle repeated with its travel, lane y = 0 [m]",
    "robot/optimised/joint/<joint>": "Scalars: each coordinate of the optimised motion [m or rad]",
    "robot/optimised/contact/<contact>/normal": "Scalars: floor normal force on each contact point [N]",
    "robot/optimised/contact/<contact>/tangential": "Scalars: its tangential (world x) force [N]",
    "robot/optimised/motor/<motor>": "Scalars: each motor's torque [N·m]",
    "sim/track/links": "LineStrips3D: the PyBullet tracking yardstick's run, from its log, lane y = +0.4 m [m]",
    "sim/track/joint/<joint>": "Scalars: each coordinate of the PyBullet run [m or rad]",
    "sim/track/motor/<motor>": "Scalars: each motor's applied (clipped) command [N·m]",
    "sim/track/contact/<contact>/normal": "Scalars: PyBullet's floor normal force on each contact point [N]",
    "sim/field/links": "LineStrips3D: the clock-free field's PyBullet run from the reference start, lane "
                       "y = +0.8 m [m]",
    "sim/field/joint/<joint>": "Scalars: each coordinate of the field's run [m or rad]",
    "sim/field/motor/<motor>": "Scalars: each motor's applied (clipped) command [N·m]",
    "sim/field/contact/<contact>/normal": "Scalars: PyBullet's floor normal force on each contact point [N]",
}
"""Entity path → what is logged there (units in brackets)."""

HUMAN_CHAIN = (("shoulder", "hip"), ("hip", "right_knee"), ("right_knee", "right_ankle"),
               ("right_ankle", "right_heel"), ("right_heel", "right_toe"), ("right_ankle", "right_toe"),
               ("hip", "left_knee"), ("left_knee", "left_ankle"), ("left_ankle", "left_heel"),
               ("left_heel", "left_toe"), ("left_ankle", "left_toe"))
ROBOT_COLOR = np.array([60, 110, 200], dtype=np.uint8)
SIM_COLOR = np.array([30, 160, 90], dtype=np.uint8)
HUMAN_COLOR = np.array([180, 150, 40], dtype=np.uint8)
FIELD_COLOR = np.array([200, 70, 60], dtype=np.uint8)


def _lane(points: np.ndarray, lane: str) -> np.ndarray:
    out = np.array(points, dtype=float)
    out[..., 1] += LANES_M[lane]
    return out


def _log_run(rec, prefix: str, run: Any, robot, plan, lane: str, color: np.ndarray, max_rate_hz: float) -> None:
    """A PyBullet run's log under ``prefix``: its links in ``lane``, joints, motors, normal forces."""
    t = np.asarray(run.t_s, dtype=float)
    ok = np.isfinite(t)
    t = t[ok]
    if not len(t):
        return
    sel = decimate(t, max_rate_hz)
    rq = np.asarray(run.q, dtype=float)[ok][sel]
    log_strips(rec, f"{prefix}/links", t[sel], _lane(segments(robot, rq, plan), lane),
               np.tile(color, (len(plan.pairs), 1)), 0.004)
    for i, j in enumerate(robot.joint_names):
        log_scalars(rec, f"{prefix}/joint/{j}", t[sel], rq[:, i])
    u = np.asarray(run.u, dtype=float)[ok][sel]
    for m, motor in enumerate(robot.description.motor_joints):
        log_scalars(rec, f"{prefix}/motor/{motor}", t[sel], u[:, m])
    normal = np.asarray(run.normal_force_n, dtype=float)[ok][sel]
    for c, name in enumerate(run.contact_names):
        log_scalars(rec, f"{prefix}/contact/{name}/normal", t[sel], normal[:, c])


def write_recorded_walk_recording(path: Path, cycle: RecordedCycle | None, optimise_output: OptimiseOutput,
                                  tracking_output: Any, max_rate_hz: float = 200.0,
                                  field_run: Any = None) -> Path:
    """Write ``run.rrd`` at ``path`` with the entities of ``ENTITY_PATHS``; returns the path.
    ``field_run``: the clock-free field's ``BulletRun`` from the reference start (None: none)."""
    path = Path(path)
    tr = optimise_output.optimised
    robot = load_multibody(tr.robot)
    plan = segment_plan(robot)
    rec = rr.RecordingStream(APP_ID)
    rec.save(path)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    period = float(tr.period_s)
    run = tracking_output.result.run if tracking_output is not None else None
    ends = [float(np.nanmax(r.t_s)) for r in (run, field_run) if r is not None and len(r.t_s)]
    duration = max(ends + [period])
    bx = robot.base_index[0] if robot.base_index else None

    # the optimised cycle, repeated with its travel
    t_rel = np.asarray(tr.t_s, dtype=float) - float(tr.t_s[0])
    k_idx, k_t = periodic_schedule(t_rel, period, duration, max_rate_hz)
    q = np.asarray(tr.q, dtype=float)[k_idx].copy()
    if bx is not None:
        q[:, bx] += np.floor(k_t / period + 1e-9) * float(tr.travel_m)
    segs = _lane(segments(robot, q, plan), "robot")
    log_strips(rec, "robot/optimised/links", k_t, segs, np.tile(ROBOT_COLOR, (len(plan.pairs), 1)), 0.004)
    q_all = np.asarray(tr.q, dtype=float)[k_idx]
    for i, j in enumerate(robot.joint_names):
        log_scalars(rec, f"robot/optimised/joint/{j}", k_t, q_all[:, i])
    forces = np.asarray(tr.contact_forces_n, dtype=float)[k_idx]
    for c, name in enumerate(tr.contact_names):
        log_scalars(rec, f"robot/optimised/contact/{name}/normal", k_t, forces[:, c, 1])
        log_scalars(rec, f"robot/optimised/contact/{name}/tangential", k_t, forces[:, c, 0])
    torques = np.asarray(tr.motor_torque_nm, dtype=float)[k_idx]
    for m, motor in enumerate(robot.description.motor_joints):
        log_scalars(rec, f"robot/optimised/motor/{motor}", k_t, torques[:, m])

    # the human's landmarks, repeated with the stride's travel
    if cycle is not None and len(cycle.frame_t_s):
        pts = np.asarray(cycle.frame_points_m, dtype=float)           # (F, 10, 2) sagittal x, z
        stride = float(pts[-1, POINTS.index("hip"), 0] - pts[0, POINTS.index("hip"), 0]) * (
            len(cycle.frame_t_s) / max(len(cycle.frame_t_s) - 1, 1))
        f_idx, f_t = periodic_schedule(np.asarray(cycle.frame_t_s, dtype=float), float(cycle.period_s),
                                       duration, max_rate_hz)
        if f_idx.size:
            xyz = np.zeros((f_idx.size, len(POINTS), 3))
            xyz[..., 0] = pts[f_idx, :, 0] + np.floor(f_t / float(cycle.period_s) + 1e-9)[:, None] * stride
            xyz[..., 2] = pts[f_idx, :, 1]
            xyz = _lane(xyz, "human")
            rec.send_columns("human/landmarks", indexes=[rr.TimeColumn(TIMELINE, duration=f_t)],
                             columns=rr.Points3D.columns(positions=xyz.reshape(-1, 3))
                             .partition(np.full(f_idx.size, len(POINTS))))
            rec.log("human/landmarks", rr.Points3D.from_fields(labels=list(POINTS), radii=0.006), static=True)
            pairs = [(POINTS.index(a), POINTS.index(b)) for a, b in HUMAN_CHAIN]
            strips = np.stack([np.stack([xyz[:, a], xyz[:, b]], axis=1) for a, b in pairs], axis=1)
            log_strips(rec, "human/stick", f_t, strips, np.tile(HUMAN_COLOR, (len(pairs), 1)), 0.003)

    # the PyBullet runs, from their logs
    if run is not None:
        _log_run(rec, "sim/track", run, robot, plan, "pybullet", SIM_COLOR, max_rate_hz)
    if field_run is not None:
        _log_run(rec, "sim/field", field_run, robot, plan, "field", FIELD_COLOR, max_rate_hz)
    rec.flush()
    rec.disconnect()
    return path


def expected_entity_paths(optimise_output: OptimiseOutput, tracking_output: Any = None,
                          with_human: bool = True, field_run: Any = None) -> list[str]:
    """The concrete entity paths ``write_recorded_walk_recording`` logs (names expanded)."""
    tr = optimise_output.optimised
    robot = load_multibody(tr.robot)
    names = {"<joint>": robot.joint_names, "<contact>": tuple(tr.contact_names),
             "<motor>": robot.description.motor_joints}
    out = []
    for p in ENTITY_PATHS:
        if p == "/" or (p.startswith("human/") and not with_human) \
                or (p.startswith("sim/track/") and tracking_output is None) \
                or (p.startswith("sim/field/") and field_run is None):
            continue
        tag = next((t for t in names if t in p), None)
        out += [p.replace(tag, n) for n in names[tag]] if tag else [p]
    return out
