"""Constrained forward dynamics of one contact mode, and its exact derivatives.

For a robot with holds h (world axis of a point, or of a point minus another: a closed loop) and
force variables λ (each acting on a point along a world axis with a coefficient row, as a mode's
``ForceTerm``s give them), the accelerations a and forces λ at a state (q, v) under inputs u solve

    M(q) a + h(q, v) + D v − S u − F(q) λ = 0          (nv rows: the equations of motion)
    J_h(q) a + α_h(q, v)            + ε λ = 0          (one row per hold: held at acceleration level)

with F = Σ_f J_{p_f}[axis_f]ᵀ c_fᵀ (the generalised force of λ), J_h the held rows of the points'
Jacobians and α_h = J̇_h v their classical accelerations at a = 0. ε [m/(s²·N)] is a small
compliance (``COMPLIANCE``): a foot flat on two points holds four rows of a three-degree-of-freedom
body, the rigid system is singular and its forces are not unique; with ε the solution is the
rigid one's minimum-norm force split in the limit ε → 0, and the held accelerations are violated
by ε λ (1e-6 m/s² for 100 N).

The derivatives come from differentiating both rows at the solution (a, λ), with
K = [[M, −F], [J_h, ε I]] their Jacobian in (a, λ):

    ∂(a, λ)/∂(q, v, u) = −K⁻¹ [[∂ID/∂q − ∂(F λ)/∂q, ∂ID/∂v + D, −S], [∂α/∂q, ∂α/∂v, 0]]

with ∂ID/∂q, ∂ID/∂v Pinocchio's RNEA derivatives at (q, v, a), ∂(Fλ)/∂q from the points'
Jacobian derivatives (``point_kinematics``), and ∂α/∂(q, v) — the classical point acceleration's
derivatives at (q, v, a), whose ∂/∂a part is J_h — from Pinocchio's
``getPointClassicAccelerationDerivatives``. No finite differences.

Holds and forces are read by attribute (``a``, ``b``, ``axis``; ``point``, ``axis``, ``coef``), as
``pipeline.contact.mode_terms`` builds them; points index ``frame_ids``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.dynamics.eom import symmetric
from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.robots.multibody import Multibody

# the contact compliance ε [m/(s²·N)] (module docstring)
COMPLIANCE = 1e-8


@dataclass(frozen=True)
class ForwardStep:
    """a (nv,) [m/s², rad/s²] and λ (n_λ,) [N] at one state; with derivatives ``da`` and ``dlam``,
    each a tuple (∂/∂q (·, nv), ∂/∂v (·, nv), ∂/∂u (·, nu)); otherwise ``None``."""

    a: np.ndarray
    lam: np.ndarray
    da: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    dlam: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


class ConstrainedForward:
    """Forward dynamics under any set of holds and force terms, for one robot and one list of
    frames (the points the holds and forces index). Build once, call per state."""

    def __init__(self, robot: Multibody, frame_ids: tuple[int, ...], compliance: float = COMPLIANCE):
        self.robot = robot
        self.model = robot.model
        self.data = robot.new_data()
        self.frame_ids = tuple(int(f) for f in frame_ids)
        self.points = PointEvaluator(robot, self.frame_ids)
        self.compliance = float(compliance)

    def _point_acceleration(self, point: int, derivatives: bool):
        """Classical world acceleration (3,) of a point after ``forwardKinematics(q, v, a)`` (or its
        derivatives' pass), and ∂/∂q, ∂/∂v (3, nv) when asked."""
        model, data = self.model, self.data
        fid = self.frame_ids[point]
        if derivatives:
            frame = model.frames[fid]
            _, dq, dv, _ = pin.getPointClassicAccelerationDerivatives(
                model, data, frame.parentJoint, frame.placement, pin.LOCAL_WORLD_ALIGNED)
            return None, np.array(dq), np.array(dv)
        pin.updateFramePlacements(model, data)
        return np.array(pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear), None, None

    def __call__(self, holds, forces, q: np.ndarray, v: np.ndarray, u: np.ndarray,
                 derivatives: bool = True) -> ForwardStep:
        robot, model, data = self.robot, self.model, self.data
        nv, nh = robot.nv, len(holds)
        n_lam = int(max((len(f.coef) for f in forces), default=0))
        if n_lam != nh:
            raise ValueError(f"constrained forward dynamics needs one force variable per hold: "
                             f"{nh} holds, {n_lam} force variables")
        kin = self.points.evaluate(q[None], derivatives=derivatives)
        Jp = kin.J[0]                                           # (F, 3, nv)
        F = np.zeros((nv, n_lam))
        for f in forces:
            F += np.outer(Jp[f.point, f.axis], f.coef)
        Jh = np.array([Jp[h.a, h.axis] - (Jp[h.b, h.axis] if h.b >= 0 else 0.0) for h in holds]).reshape(nh, nv)
        # values at a = 0: the bias h + D v and the holds' α = J̇ v
        zero = np.zeros(nv)
        bias = pin.rnea(model, data, q, v, zero) + robot.damping * v
        pin.forwardKinematics(model, data, q, v, zero)
        alpha = np.zeros(nh)
        for i, h in enumerate(holds):
            alpha[i] = self._point_acceleration(h.a, False)[0][h.axis]
            if h.b >= 0:
                alpha[i] -= self._point_acceleration(h.b, False)[0][h.axis]
        M = symmetric(pin.crba(model, data, q))
        K = np.block([[M, -F], [Jh, self.compliance * np.eye(nh)]])
        sol = np.linalg.solve(K, np.concatenate([robot.S @ u - bias, -alpha]))
        a, lam = sol[:nv], sol[nv:]
        if not derivatives:
            return ForwardStep(a=a, lam=lam)
        pin.computeRNEADerivatives(model, data, q, v, a)
        dID_dq, dID_dv = np.array(data.dtau_dq), np.array(data.dtau_dv)
        dF_dq = np.zeros((nv, nv))
        for f in forces:
            dF_dq += float(f.coef @ lam) * kin.dJ[0, f.point, f.axis]   # ∂(J[axis]ᵀ w)/∂q
        pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
        dalpha_dq, dalpha_dv = np.zeros((nh, nv)), np.zeros((nh, nv))
        for i, h in enumerate(holds):
            _, dq, dv = self._point_acceleration(h.a, True)
            dalpha_dq[i], dalpha_dv[i] = dq[h.axis], dv[h.axis]
            if h.b >= 0:
                _, dq, dv = self._point_acceleration(h.b, True)
                dalpha_dq[i] -= dq[h.axis]
                dalpha_dv[i] -= dv[h.axis]
        rhs_q = np.vstack([dID_dq - dF_dq, dalpha_dq])
        rhs_v = np.vstack([dID_dv + np.diag(robot.damping * np.ones(nv)), dalpha_dv])
        rhs_u = np.vstack([-robot.S, np.zeros((nh, robot.nu))])
        dq_, dv_, du_ = (-np.linalg.solve(K, r) for r in (rhs_q, rhs_v, rhs_u))
        return ForwardStep(a=a, lam=lam, da=(dq_[:nv], dv_[:nv], du_[:nv]),
                           dlam=(dq_[nv:], dv_[nv:], du_[nv:]))
