"""Input sequences that pull perturbed states back onto the reference (thesis eqs. 2.14–2.22).

Stacking j steps of the linearised cycle from reference index i,

    X = A_set x_i + B_set U + C_set,      X = (x_{i+1}, …, x_{i+j}),  U = (u_i, …, u_{i+j−1}),

the sequence minimising Σ_k ‖W (x_r,k − x_k)‖² + ε ‖U − U_r‖² is U = B_set^# (X_r − A_set x_i − C_set)
(W weighting, ε a small ridge keeping it well posed).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.field.linearise import LinearisedCycle


@dataclass(frozen=True)
class Stack:
    """A_set (4j, 4), B_set (4j, j), C_set (4j,), X_r (4j,), U_r (j,) for a start index."""

    A_set: np.ndarray
    B_set: np.ndarray
    C_set: np.ndarray
    X_r: np.ndarray
    U_r: np.ndarray


def stack(lin: LinearisedCycle, i: int, j: int) -> Stack:
    """The j-step prediction matrices from reference index i (indices wrap around the cycle)."""
    M = lin.size
    A_set = np.zeros((4 * j, 4))
    B_set = np.zeros((4 * j, j))
    C_set = np.zeros(4 * j)
    X_r = np.zeros(4 * j)
    U_r = np.zeros(j)
    phi = np.eye(4)
    c = np.zeros(4)
    Bcols = np.zeros((4, j))
    for s in range(j):
        k = (i + s) % M
        Ak, Bk, Ck = lin.A[k], lin.B[k], lin.C[k]
        phi = Ak @ phi
        c = Ak @ c + Ck
        Bcols = Ak @ Bcols
        Bcols[:, s] = Bk
        A_set[4 * s:4 * s + 4] = phi
        B_set[4 * s:4 * s + 4] = Bcols
        C_set[4 * s:4 * s + 4] = c
        X_r[4 * s:4 * s + 4] = lin.x_ref[(k + 1) % M]
        U_r[s] = lin.u_ref[k]
    return Stack(A_set=A_set, B_set=B_set, C_set=C_set, X_r=X_r, U_r=U_r)


def pullback(st: Stack, x: np.ndarray, state_weight: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """(U (j,), predicted states (j, 4)) for a perturbed start x (4,) — eq. 2.21 with weights."""
    j = st.U_r.shape[0]
    w = np.tile(state_weight, j)
    Bw = st.B_set * w[:, None]
    r = (st.X_r - st.A_set @ x - st.C_set) * w
    # min |Bw U − r|² + ridge |U − U_r|²
    lhs = Bw.T @ Bw + ridge * np.eye(j)
    rhs = Bw.T @ r + ridge * st.U_r
    U = np.linalg.solve(lhs, rhs)
    X = (st.A_set @ x + st.B_set @ U + st.C_set).reshape(j, 4)
    return U, X
