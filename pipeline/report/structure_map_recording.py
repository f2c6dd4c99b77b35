"""The Rerun recording (``run.rrd``) of a nonlinear-map experiment: the three PyBullet runs drawn
side by side (source own at world y = 0, target mapped at y = 0.5 m, target unchanged at y = 1 m)
and their θ1, θ2 and torques, with the reference orbits X_r and T(X_r) repeated each period."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from pipeline.mapping.structure_runs import StructureMapSimulation
from pipeline.report.recording import (APP_ID, LINK_COLORS, RobotGeometry, configuration_from_theta,
                                       decimate, link_strips, log_scalars, log_strips)
from pipeline.robots.registry import body

LANES_M = {"own": 0.0, "mapped": 0.5, "unchanged": 1.0}

STRUCTURE_MAP_ENTITY_PATHS = {
    "/": "world frame, right-handed, z up (static view coordinates)",
    "reference/source/theta1": "Scalars: θ1 of the source's reference X_r, repeated each period [rad]",
    "reference/source/theta2": "Scalars: θ2 of X_r [rad]",
    "reference/target/theta1": "Scalars: θ1 of the image T(X_r) [rad]",
    "reference/target/theta2": "Scalars: θ2 of T(X_r) [rad]",
    "sim/<controller>/reference_start/links": "LineStrips3D: the simulated robot, controller = own | mapped | unchanged [m]",
    "sim/<controller>/<label>/theta1": "Scalars: simulated θ1 of every run [rad]",
    "sim/<controller>/<label>/theta2": "Scalars: simulated θ2 [rad]",
    "sim/<controller>/<label>/torque": "Scalars: applied (clipped) head torque [N·m]",
}


def _geometry(name: str) -> RobotGeometry:
    b = body(name)
    return RobotGeometry(foot_spacing_m=b.foot_spacing_m, leg_length_m=b.leg_length_m, head_com_m=b.head_com_m)


def write_structure_map_recording(path: Path, x_ref: np.ndarray, sim: StructureMapSimulation,
                                  max_rate_hz: float = 100.0) -> Path:
    rec = rr.RecordingStream(APP_ID)
    rec.save(str(path))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    runs = [("own", r) for r in sim.own] + [("mapped", r) for r in sim.mapped] + [("unchanged", r) for r in sim.unchanged]
    duration = max((float(r.t_s[-1]) for _, r in runs if len(r.t_s)), default=sim.reference_period_s)
    M = x_ref.shape[0]
    cycles = int(np.ceil(duration / sim.reference_period_s))
    t_ref = (np.arange(M)[None, :] * sim.reference_period_s / M
             + sim.reference_period_s * np.arange(cycles)[:, None]).reshape(-1)
    keep = decimate(t_ref, max_rate_hz)
    for who, ref in (("source", x_ref), ("target", sim.mapped_reference)):
        tiled = np.tile(ref, (cycles, 1))[keep]
        log_scalars(rec, f"reference/{who}/theta1", t_ref[keep], tiled[:, 0])
        log_scalars(rec, f"reference/{who}/theta2", t_ref[keep], tiled[:, 1])
    for controller, r in runs:
        sel = decimate(r.t_s, max_rate_hz)
        base = f"sim/{controller}/{'reference_start' if r.label == 'reference' else r.label}"
        log_scalars(rec, f"{base}/theta1", r.t_s[sel], r.x[sel, 0])
        log_scalars(rec, f"{base}/theta2", r.t_s[sel], r.x[sel, 1])
        finite = sel[np.isfinite(r.u_nm[sel])]
        log_scalars(rec, f"{base}/torque", r.t_s[finite], r.u_nm[finite])
        if r.label == "reference":
            robot = sim.source if controller == "own" else sim.target
            geometry = _geometry(robot)
            q = np.asarray(r.q, dtype=float)
            if q.ndim != 2 or q.shape[0] != len(r.t_s) or not np.all(np.isfinite(q[sel])):
                q = configuration_from_theta(r.x[:, :2], geometry)
            strips = link_strips(q[sel], geometry).copy()
            strips[..., 1] += LANES_M[controller]
            log_strips(rec, f"{base}/links", r.t_s[sel], strips, LINK_COLORS, 0.004)
    rec.flush()
    rec.disconnect()
    return Path(path)
