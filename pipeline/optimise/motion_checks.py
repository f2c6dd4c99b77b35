"""Independent checks of a motion on the core: every figure recomputed through a separate code path.

The equations-of-motion residual uses ``pin.rnea`` and Pinocchio's frame Jacobians
(``getFrameJacobian``, LOCAL_WORLD_ALIGNED), not the transcription's ``point_kinematics``; contact
positions come from ``framesForwardKinematics``; the impact is solved again as a KKT system
(``impact_map``) from the pre-impact state and compared with the post-impact knot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.contact.grid import PhaseGrid
from pipeline.contact.mode_terms import ModeTerms
from pipeline.robots.multibody import Multibody


@dataclass(frozen=True)
class KnotMotion:
    """A motion at the knots of a grid: q, v, a (K, nv); u (K, nu) [N·m]; lam: per knot the mode's
    force variables (list of arrays) [N]; positions of the problem's points come from q."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    lam: tuple


def _frame_state(robot: Multibody, data: pin.Data, fid: int) -> tuple[np.ndarray, np.ndarray]:
    return (np.array(data.oMf[fid].translation),
            pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3].copy())


def eom_residual(robot: Multibody, terms: tuple[ModeTerms, ...], frame_ids: tuple[int, ...],
                 grid: PhaseGrid, m: KnotMotion) -> np.ndarray:
    """(K, nv) residual RNEA + D v − S u − Σ J_fᵀ f [N, N·m] at each knot."""
    model, data = robot.model, robot.new_data()
    out = np.zeros_like(m.v)
    for k in range(m.q.shape[0]):
        T = terms[grid.phase[k]]
        pin.computeJointJacobians(model, data, m.q[k])
        pin.updateFramePlacements(model, data)
        gen = pin.rnea(model, data, m.q[k], m.v[k], m.a[k]) + robot.damping * m.v[k] - robot.S @ m.u[k]
        for f in T.forces:
            _, J = _frame_state(robot, data, frame_ids[f.point])
            gen = gen - J[f.axis] * float(f.coef @ m.lam[k])
        out[k] = gen
    return out


def impact_map(robot: Multibody, q: np.ndarray, v_minus: np.ndarray, after: ModeTerms,
               frame_ids: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Post-impact velocity v⁺ and the holds' impulses Λ [N·s] solving
    M (v⁺ − v⁻) = Σ J_hᵀ Λ_h, J_h v⁺ = 0 for the holds of the mode after the impact."""
    model, data = robot.model, robot.new_data()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.crba(model, data, q)
    M = np.triu(data.M) + np.triu(data.M, 1).T
    rows = []
    for h in after.holds:
        _, J = _frame_state(robot, data, frame_ids[h.a])
        row = J[h.axis].copy()
        if h.b >= 0:
            row -= _frame_state(robot, data, frame_ids[h.b])[1][h.axis]
        rows.append(row)
    J = np.array(rows).reshape(len(rows), robot.nv)
    nv, nh = robot.nv, J.shape[0]
    kkt = np.zeros((nv + nh, nv + nh))
    kkt[:nv, :nv], kkt[:nv, nv:], kkt[nv:, :nv] = M, -J.T, J
    sol = np.linalg.lstsq(kkt, np.concatenate([M @ v_minus, np.zeros(nh)]), rcond=None)[0]
    return sol[:nv], sol[nv:]


def point_positions(robot: Multibody, frame_ids: tuple[int, ...], q: np.ndarray) -> np.ndarray:
    """(K, F, 3) world positions of the points [m]."""
    model, data = robot.model, robot.new_data()
    out = np.zeros((q.shape[0], len(frame_ids), 3))
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[k])
        for f, fid in enumerate(frame_ids):
            out[k, f] = data.oMf[fid].translation
    return out


def check_motion(robot: Multibody, terms: tuple[ModeTerms, ...], frame_ids: tuple[int, ...],
                 grid: PhaseGrid, m: KnotMotion, *, travel_m: float, reference: np.ndarray,
                 human_switch_times_s: np.ndarray, unloaded: tuple[tuple[int, str], ...] = ()) -> dict:
    """Figures of a motion, recomputed (keys as ``RobotTrajectory.checks``, plus
    ``contact_drift_velocity_m_s`` — the largest held-point speed — and ``loop_error_m``).
    ``unloaded``: (knot, contact) pairs whose normal force the problem holds at 0 (a point a
    lift-off releases, ``transcription.unload_rows``): left out of ``min_normal_force_n`` (its
    bound there is 0, not f_min), their largest |force| reported as ``released_force_max_n`` and
    the pairs as ``unloaded_at_lift_off``."""
    released = 0.0
    res = eom_residual(robot, terms, frame_ids, grid, m)
    pts = point_positions(robot, frame_ids, m.q)
    model, data = robot.model, robot.new_data()
    n_contacts = len(robot.description.contacts)
    drift = speed = loop = 0.0
    clearance = np.inf
    min_normal, ratio = np.inf, 0.0
    for p in range(grid.phases):
        T = terms[p]
        ks = range(int(grid.start[p]), int(grid.end[p]) + 1)
        for k in ks:
            pin.computeJointJacobians(model, data, m.q[k])
            pin.updateFramePlacements(model, data)
            for h in T.holds:
                pos = pts[k, h.a, h.axis] - (pts[k, h.b, h.axis] if h.b >= 0 else 0.0)
                J = _frame_state(robot, data, frame_ids[h.a])[1][h.axis]
                if h.b >= 0:
                    J = J - _frame_state(robot, data, frame_ids[h.b])[1][h.axis]
                speed = max(speed, abs(float(J @ m.v[k])))
                if h.rule == "stick":
                    drift = max(drift, abs(pos - (pts[grid.start[p], h.a, h.axis])))
                elif h.rule == "floor":
                    drift = max(drift, abs(pos))
                else:
                    loop = max(loop, abs(pos))
            inactive = [c for c in range(n_contacts) if c not in T.active_points]
            interior = grid.start[p] < k < grid.end[p]
            for c in inactive:
                if interior:
                    clearance = min(clearance, float(pts[k, c, 2]))
            lam = m.lam[k]
            for contact in T.mode.contacts:
                idx = {ax: i for i, (name, ax) in enumerate(T.lambda_owner) if name == contact}
                lz = float(lam[idx[2]])
                if (k, contact) in unloaded:
                    released = max(released, max(abs(float(lam[i])) for i in idx.values()))
                    continue
                min_normal = min(min_normal, lz)
                if 0 in idx:
                    ratio = max(ratio, abs(float(lam[idx[0]])) / max(lz, 1e-12))
    period_err, min_impulse = 0.0, np.inf
    for s in range(grid.phases):
        pre, post = int(grid.end[s]), int(grid.start[(s + 1) % grid.phases])
        after = terms[(s + 1) % grid.phases]
        v_plus, Lam = impact_map(robot, m.q[pre], m.v[pre], after, frame_ids)
        dq = m.q[post] - m.q[pre]
        if (s + 1) % grid.phases == 0 and robot.base_index:
            dq[robot.base_index[0]] += travel_m   # q(0) = q(T) − d e_x
        period_err = max(period_err, float(np.max(np.abs(dq))), float(np.max(np.abs(m.v[post] - v_plus))))
        for i, h in enumerate(after.holds):
            if h.rule == "floor" and h.axis == 2 and h.contact in after.mode.contacts:
                min_impulse = min(min_impulse, float(Lam[i]))
    starts = np.mod(grid.t0_s + grid.t_s[grid.start], grid.period_s)
    dsw = np.abs(((starts - np.asarray(human_switch_times_s)) + grid.period_s / 2) % grid.period_s
                 - grid.period_s / 2)
    limited = np.isfinite(robot.lower)
    over = np.maximum(m.q[:, limited] - robot.upper[limited], robot.lower[limited] - m.q[:, limited])
    motion = m.q[:, list(robot.motion_index)]
    return {
        "eom_residual_max": float(np.max(np.abs(res))),
        "eom_residual_rms": float(np.sqrt(np.mean(res ** 2))),
        "periodicity_error": period_err,
        "stance_foot_drift_m": float(drift),
        "contact_drift_velocity_m_s": float(speed),
        "loop_error_m": float(loop),
        "swing_clearance_min_m": float(clearance) if np.isfinite(clearance) else 0.0,
        "min_normal_force_n": float(min_normal),
        "released_force_max_n": float(released),
        "unloaded_at_lift_off": [[int(k), str(c)] for k, c in unloaded],
        "max_friction_ratio": float(ratio),
        "max_abs_torque_nm": float(np.max(np.abs(m.u))),
        "switch_time_error_s": float(np.max(dsw)),
        "joint_limit_violation_rad": float(max(0.0, np.max(over))) if over.size else 0.0,
        "min_impact_normal_impulse_ns": float(min_impulse) if np.isfinite(min_impulse) else 0.0,
        "tracking_rms_rad": [float(v) for v in np.sqrt(np.mean((motion - reference) ** 2, axis=0))],
    }
