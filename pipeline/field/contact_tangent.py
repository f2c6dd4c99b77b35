"""The linearised cycle restricted to the states its contacts allow: at each reference point, the
tangent space of the holds active there (thesis ch. 2's pull-back law then runs in it).

In full coordinates x = (q, v) the linear model of ``core_linearise`` has directions no floor
allows: a held contact lifted off the floor or pushed into it, or moving. The step keeps a held
contact's acceleration at zero, so such a perturbation stays (or is removed at the step's start,
for a velocity), and no torque moves it. Reference point i's consistent perturbations δx satisfy,
for every contact held in the mode of step i,

    position:  J_z δq = 0                         (the held point stays on the floor),
    velocity:  J δv + ∂(J v)/∂q δq = 0            (every held axis stays at rest: x and z of a
                                                   sticking ``point``, z of a ``roller``),

J the held point's Jacobian in world axes (rows of ``ContactDynamics``). Only the floor-normal
position rows are constraints: where along the floor a contact was put is a state (a step longer
than the reference's is a double support of its own), and with the base's forward position
dropped (``core_linearise.without``) a single stance has no such freedom anyway. T_i (n × r_i)
is an orthonormal basis of those δx in the field's coordinates (the kernel of the rows; the
base's forward position does not enter them), and the reduced model in deviation coordinates
z_i = T_iᵀ (x_i − x_r,i) is

    z_{i+1} = Ã_i z_i + B̃_i u_i + C̃_i,   Ã_i = T_{i+1}ᵀ A_i T_i,   B̃_i = T_{i+1}ᵀ B_i,
    C̃_i = T_{i+1}ᵀ (A_i x_r,i + C_i − x_r,i+1),

with r_i changing between modes (biped7's walk: 11 in double support, 14 on a heel, 12 on a flat
foot, of 17 coordinates; tapdance_small: 4 of 7, the two angles and their rates). ``leak`` says
how much of a consistent perturbation a step puts off the next point's manifold,
|(I − T_{i+1} T_{i+1}ᵀ) A_i T_i|₂ / |A_i T_i|₂: inside a mode the integration's drift off the
holds (tapdance_small, N = 200: ≤ 5e-6; biped7's walk, N = 40: ≤ 2e-3), and at a touchdown with
``touchdown = "fixed"`` the landing foot's height (tapdance_small: 2.7 %, 7e-8 with "event";
biped7: 0.75–4.5 %), which the reduced model drops.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.field.core_linearise import Z, ContactDynamics, CoreLinearisedCycle


@dataclass(frozen=True)
class TangentCycle:
    """The reduced model (module docstring), one entry per reference point i (M of them):

    Attributes:
        basis: T_i (n, r_i), orthonormal columns in the field's n coordinates.
        x_ref: (r_i,) zeros (deviation coordinates); u_ref: (M, m) [N·m].
        A: Ã_i (r_{i+1}, r_i); B: B̃_i (r_{i+1}, m); C: C̃_i (r_{i+1},).
        dt_s: (M,) the steps' durations [s]; leak: (M,) (module docstring).
    """

    basis: tuple
    x_ref: tuple
    u_ref: np.ndarray
    A: tuple
    B: tuple
    C: tuple
    dt_s: np.ndarray
    leak: np.ndarray

    @property
    def size(self) -> int:
        return len(self.basis)

    @property
    def dims(self) -> tuple[int, ...]:
        """r_i of each point."""
        return tuple(int(T.shape[1]) for T in self.basis)


def hold_rows(dyn: ContactDynamics, q: np.ndarray, v: np.ndarray, mode: int) -> np.ndarray:
    """(R, nq + nv) the rows of the consistency conditions of ``mode``'s holds at (q, v): the
    floor-normal position row of every held contact, then the velocity rows of every held axis
    (module docstring)."""
    mb = dyn.mb
    model, data = mb.model, dyn.data
    nv = mb.nv
    pin.computeForwardKinematicsDerivatives(model, data, q, v, np.zeros(nv))
    pin.updateFramePlacements(model, data)
    positions, velocities = [], []
    for c in np.nonzero(dyn.active(mode))[0]:
        f = dyn.frames[c]
        R = data.oMf[f].rotation
        J_local = pin.getFrameJacobian(model, data, f, pin.LOCAL)
        v_local = J_local[:3] @ v
        dv_dq, _ = pin.getFrameVelocityDerivatives(model, data, f, pin.LOCAL)
        # the world-axes velocity of the point is R v_local: ∂/∂q δq = R (∂v_local/∂q δq + ω(δq) × v_local)
        # with ω(δq) = J_local,angular δq the rotation δq gives the frame
        d_world = R @ (dv_dq[:3] - np.cross(v_local, J_local[3:].T).T)
        J_world = R @ J_local[:3]
        positions.append(np.concatenate([J_world[Z], np.zeros(nv)]))
        for axis in dyn.axes[mode][c]:
            velocities.append(np.concatenate([d_world[axis], J_world[axis]]))
    return np.array(positions + velocities).reshape(-1, mb.nq + nv)


def _kernel(G: np.ndarray, n: int) -> np.ndarray:
    """(n, n − rank) an orthonormal basis of G's kernel (rank at numpy's default tolerance)."""
    if G.shape[0] == 0:
        return np.eye(n)
    _, S, Vt = np.linalg.svd(G)
    rank = int(np.sum(S > S.max() * max(G.shape) * np.finfo(float).eps))
    return Vt[rank:].T


def tangent_basis(dyn: ContactDynamics, x: np.ndarray, mode: int, keep: tuple[int, ...],
                  tolerance: float = 1e-9) -> np.ndarray:
    """T (len(keep), r): an orthonormal basis of the consistent perturbations of the full state x in
    ``mode``, in the coordinates ``keep`` of (q, v) (module docstring). The coordinates left out
    must not enter the rows (the base's forward position on a flat floor: they do not, to 1e-31
    on biped7); one that enters by more than ``tolerance`` of the rows' size is refused."""
    mb = dyn.mb
    n = mb.nq + mb.nv
    G = hold_rows(dyn, x[:mb.nq], x[mb.nq:], mode)
    dropped = [c for c in range(n) if c not in set(keep)]
    if G.size and dropped:
        enters = float(np.abs(G[:, dropped]).max())
        if enters > tolerance * max(1.0, float(np.abs(G).max())):
            raise ValueError(f"state coordinates {dropped} enter the contact holds of mode {mode} (|row| up "
                             f"to {enters:.3g}): the tangent space cannot be taken without them")
    return _kernel(G[:, list(keep)], len(keep))


def tangent_cycle(dyn: ContactDynamics, cycle: CoreLinearisedCycle, lin: CoreLinearisedCycle,
                  keep: tuple[int, ...]) -> TangentCycle:
    """The reduced model of ``lin`` (the cycle in the field's coordinates, ``keep`` the indices of
    (q, v) it holds) at the reference states of ``cycle`` (the same cycle in full coordinates)."""
    M = lin.size
    if cycle.size != M or lin.x_ref.shape[1] != len(keep):
        raise ValueError(f"the cycles do not match: {cycle.size} and {M} points, {lin.x_ref.shape[1]} "
                         f"coordinates against {len(keep)} kept")
    T = tuple(tangent_basis(dyn, cycle.x_ref[i], int(cycle.mode[i]), keep) for i in range(M))
    A, B, C, leak = [], [], [], np.zeros(M)
    for i in range(M):
        nxt = (i + 1) % M
        AT = lin.A[i] @ T[i]
        A.append(T[nxt].T @ AT)
        B.append(T[nxt].T @ lin.B[i])
        C.append(T[nxt].T @ (lin.A[i] @ lin.x_ref[i] + lin.C[i] - lin.x_ref[nxt]))
        size = np.linalg.norm(AT, 2)
        leak[i] = float(np.linalg.norm(AT - T[nxt] @ A[-1], 2) / size) if size > 0 else 0.0
    return TangentCycle(basis=T, x_ref=tuple(np.zeros(t.shape[1]) for t in T),
                        u_ref=np.asarray(lin.u_ref, float).reshape(M, -1), A=tuple(A), B=tuple(B),
                        C=tuple(C), dt_s=np.asarray(lin.dt_s, float), leak=leak)
