"""Input sequences that pull perturbed states back onto the reference (thesis eqs. 2.14–2.22).

Stacking j steps of the linearised cycle from reference index i,

    X = A_set x_i + B_set U + C_set,      X = (x_{i+1}, …, x_{i+j}),  U = (u_i, …, u_{i+j−1}),

the sequence minimising Σ_k ‖W (x_r,k − x_k)‖² + ε ‖U − U_r‖² is

    U = G (X_r − A_set x_i − C_set) + ε (B_wᵀB_w + εI)⁻¹ U_r,   G = (B_wᵀB_w + εI)⁻¹ B_wᵀ W,

(eq. 2.21 with a state weighting W and a small ridge ε keeping it well posed). U is affine in x_i:
its first entry's gradient K_i = −(G A_set)[0] is the local feedback gain the field should have.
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


@dataclass(frozen=True)
class PullbackLaw:
    """U(x) = gain_matrix @ (X_r − A_set x − C_set) + offset, and the first input's gradient."""

    st: Stack
    gain_matrix: np.ndarray  # (j, 4j)
    offset: np.ndarray       # (j,)

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """U for one (4,) or many (n, 4) perturbed starts: (j,) or (n, j)."""
        x = np.asarray(x, dtype=float)
        r = self.st.X_r - x @ self.st.A_set.T - self.st.C_set
        return r @ self.gain_matrix.T + self.offset

    def predicted(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Predicted states (…, j, 4) after applying U from x."""
        X = x @ self.st.A_set.T + U @ self.st.B_set.T + self.st.C_set
        return X.reshape(*X.shape[:-1], -1, 4)

    @property
    def first_gain(self) -> np.ndarray:
        """K_i = ∂u_i/∂x_i (4,) [N·m per state unit]."""
        return -(self.gain_matrix @ self.st.A_set)[0]


def pullback_law(st: Stack, state_weight: np.ndarray, ridge: float) -> PullbackLaw:
    """The affine law of eq. 2.21 (weighted, ridge ε) for one stack."""
    j = st.U_r.shape[0]
    w = np.tile(state_weight, j)
    Bw = st.B_set * w[:, None]
    lhs = Bw.T @ Bw + ridge * np.eye(j)
    G = np.linalg.solve(lhs, Bw.T * w)
    offset = ridge * np.linalg.solve(lhs, st.U_r)
    return PullbackLaw(st=st, gain_matrix=G, offset=offset)


def pullback(st: Stack, x: np.ndarray, state_weight: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """(U (j,), predicted states (j, 4)) for a perturbed start x (4,)."""
    law = pullback_law(st, state_weight, ridge)
    U = law.inputs(x)
    return U, law.predicted(x, U)
