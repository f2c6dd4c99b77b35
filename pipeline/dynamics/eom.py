"""The full equations of motion over many knots, and their exact derivatives (Pinocchio RNEA).

    e(q, v, a, u, f) = M(q) a + h(q, v) + D v − S u − Σ_f J_f(q)ᵀ f        (nv rows, base included)

``rnea_batch`` evaluates RNEA and its derivatives at K knots (one ``computeRNEADerivatives`` each)
into arrays; the contact-force part and its q-derivative come from ``point_kinematics``. The
impact's ∂(M(q) w)/∂q comes from ``mass_times_dq``: RNEA derivatives at zero velocity with
acceleration w, minus the gravity term's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots.multibody import Multibody


def symmetric(m: np.ndarray) -> np.ndarray:
    """The full matrix from Pinocchio's upper triangle (``data.M``)."""
    u = np.triu(m)
    return u + np.triu(u, 1).T


@dataclass(frozen=True)
class RneaBatch:
    """At K knots: tau (K, nv) = M a + h [N, N·m], dq, dv (K, nv, nv) its derivatives, M (K, nv, nv)."""

    tau: np.ndarray
    dq: np.ndarray
    dv: np.ndarray
    M: np.ndarray


def rnea_batch(robot: Multibody, data: pin.Data, Q: np.ndarray, V: np.ndarray,
               A: np.ndarray) -> RneaBatch:
    """RNEA and its derivatives at each row of Q, V, A (each (K, nv))."""
    K, nv = Q.shape[0], robot.nv
    tau, dq, dv, M = (np.empty((K, nv)), np.empty((K, nv, nv)), np.empty((K, nv, nv)),
                      np.empty((K, nv, nv)))
    model = robot.model
    for k in range(K):
        pin.computeRNEADerivatives(model, data, Q[k], V[k], A[k])
        tau[k] = data.tau
        dq[k] = data.dtau_dq
        dv[k] = data.dtau_dv
        M[k] = data.M
    upper = np.triu(np.ones((nv, nv), dtype=bool))
    M = np.where(upper, M, np.transpose(M, (0, 2, 1)))
    return RneaBatch(tau=tau, dq=dq, dv=dv, M=M)


def mass_times_dq(robot: Multibody, data: pin.Data, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """∂(M(q) w)/∂q (nv, nv) for a fixed vector w."""
    zero = np.zeros(robot.nv)
    pin.computeRNEADerivatives(robot.model, data, q, zero, w)
    with_w = np.array(data.dtau_dq)
    return with_w - np.array(pin.computeGeneralizedGravityDerivatives(robot.model, data, q))


def mass_matrix(robot: Multibody, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """M(q) (nv, nv), symmetric."""
    pin.crba(robot.model, data, q)
    return symmetric(data.M)
