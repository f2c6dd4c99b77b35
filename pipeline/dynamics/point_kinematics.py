"""World positions of robot points, their Jacobians and the Jacobians' derivatives, over many knots.

For a point p on a body, Pinocchio's WORLD joint Jacobian of the body's joint gives each support
joint's spatial axis S_i = (v_i, ω_i) (world frame, at the world origin). Then

    J_p[:, i]          = v_i + ω_i × p                                       (3, nv)
    ∂J_p[:, i] / ∂q_j  = [j ≺ i] (ω_j × v_i + v_j × ω_i + (ω_j × ω_i) × p) + ω_i × J_p[:, j]

with j ≺ i when joint j is a strict ancestor of joint i (∂S_i/∂q_j = S_j ×̂ S_i, the spatial cross
product) — exact, no finite differences. The transcription uses the contractions it needs:
∂(J_p w)/∂q and ∂(J_pᵀ f)/∂q for a world vector f. Everything is evaluated for K configurations
at once: one Pinocchio pass per knot fills arrays, the rest is vectorised numpy.

Valid for models whose joints all have one degree of freedom (nq = nv), as
``pipeline.robots.multibody`` requires.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots.multibody import Multibody


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b along axis 1 of (K, 3, …) arrays (broadcasting the rest)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


@dataclass(frozen=True)
class PointKinematics:
    """Points of K configurations: p (K, F, 3) [m], J (K, F, 3, nv), dJ (K, F, 3, nv, nv) with
    dJ[k, f, r, i, j] = ∂J[k, f, r, i]/∂q_j (``None`` unless asked)."""

    p: np.ndarray
    J: np.ndarray
    dJ: np.ndarray | None


class PointEvaluator:
    """Evaluates a fixed list of frames (their origins) for batches of configurations.

    Build it once per problem (it precomputes the joint ancestry); ``evaluate(Q)`` for Q (K, nq).
    """

    def __init__(self, robot: Multibody, frames: tuple[int, ...]):
        self.robot = robot
        self.model = robot.model
        self.data = robot.new_data()
        self.frames = tuple(int(f) for f in frames)
        self.parents = tuple(int(self.model.frames[f].parentJoint) for f in self.frames)
        nv = self.model.nv
        anc = np.zeros((nv, nv))  # anc[j, i] = 1 when joint of column j is a strict ancestor of i's
        for jid in range(1, self.model.njoints):
            i = self.model.joints[jid].idx_v
            for sup in self.model.supports[jid]:
                if 0 < sup < jid:
                    anc[self.model.joints[sup].idx_v, i] = 1.0
        self.ancestor = anc

    def evaluate(self, Q: np.ndarray, derivatives: bool = True) -> PointKinematics:
        model, data = self.model, self.data
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        K, F, nv = Q.shape[0], len(self.frames), model.nv
        p = np.empty((K, F, 3))
        S = np.empty((K, F, 6, nv))
        for k in range(K):
            pin.computeJointJacobians(model, data, Q[k])
            pin.updateFramePlacements(model, data)
            for f, (fid, jid) in enumerate(zip(self.frames, self.parents)):
                p[k, f] = data.oMf[fid].translation
                S[k, f] = pin.getJointJacobian(model, data, jid, pin.WORLD)
        v, w = S[:, :, :3, :], S[:, :, 3:, :]              # (K, F, 3, nv)
        flat = lambda x: x.reshape(K * F, 3, *x.shape[3:])  # noqa: E731
        vf, wf, pf = flat(v), flat(w), p.reshape(K * F, 3)
        J = vf + _cross(wf, pf[:, :, None])                 # (KF, 3, nv)
        if not derivatives:
            return PointKinematics(p=p, J=J.reshape(K, F, 3, nv), dJ=None)
        # term[., r, i, j] over pairs (i, j): ω_j × v_i + v_j × ω_i + (ω_j × ω_i) × p
        wj, vj = wf[:, :, None, :], vf[:, :, None, :]       # index j on the last axis
        wi, vi = wf[:, :, :, None], vf[:, :, :, None]       # index i on the third axis
        wji = _cross(wj, wi)
        anc = _cross(wj, vi) + _cross(vj, wi) + _cross(wji, pf[:, :, None, None])
        dJ = anc * self.ancestor.T[None, None, :, :] + _cross(wi, J[:, :, None, :])
        return PointKinematics(p=p, J=J.reshape(K, F, 3, nv), dJ=dJ.reshape(K, F, 3, nv, nv))


def point_acceleration(robot: Multibody, data: pin.Data, frame_id: int, q: np.ndarray, v: np.ndarray,
                       a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Classical world acceleration (3,) of frame ``frame_id``'s origin [m/s²] and its derivatives
    (3, nv) in q, v, a (Pinocchio's point acceleration derivatives, LOCAL_WORLD_ALIGNED)."""
    model = robot.model
    frame = model.frames[frame_id]
    pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
    _, dq, dv, da = pin.getPointClassicAccelerationDerivatives(
        model, data, frame.parentJoint, frame.placement, pin.LOCAL_WORLD_ALIGNED)
    pin.updateFramePlacements(model, data)
    value = pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED).linear
    return np.array(value), np.array(dq), np.array(dv), np.array(da)
