"""Input sequences that pull perturbed states back onto the reference (thesis eqs. 2.14–2.22).

Stacking j steps of the linearised cycle from reference index i,

    X = A_set x_i + B_set U + C_set,      X = (x_{i+1}, …, x_{i+j}),  U = (u_i, …, u_{i+j−1}),

the sequence minimising Σ_k ‖W (x_r,k − x_k)‖² + ε ‖U − U_r‖² is

    U = G (X_r − A_set x_i − C_set) + ε (B_wᵀB_w + εI)⁻¹ U_r,   G = (B_wᵀB_w + εI)⁻¹ B_wᵀ W,

(eq. 2.21 with a state weighting W and a small ridge ε keeping it well posed). U is affine in x_i:
its first entry's gradient K_i = −(G A_set)[0] is the local feedback gain the field should have.

Any cycle with n states and m inputs stacks the same way (a ``LinearisedCycle`` of the tap dancer:
n = 4, B (M, 4), one input; a ``core_linearise.CoreLinearisedCycle``: n = nq + nv − 1 after
``core_linearise.without_coordinate`` drops the base's x, B (M, n, m)); U then holds the j inputs
of m entries each, input by input within a step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.field.linearise import LinearisedCycle


@dataclass(frozen=True)
class Stack:
    """A_set (nj, n), B_set (nj, mj), C_set (nj,), X_r (nj,), U_r (mj,) for a start index."""

    A_set: np.ndarray
    B_set: np.ndarray
    C_set: np.ndarray
    X_r: np.ndarray
    U_r: np.ndarray


def stack(lin: LinearisedCycle, i: int, j: int) -> Stack:
    """The j-step prediction matrices from reference index i (indices wrap around the cycle)."""
    M = lin.size
    n = lin.A.shape[1]
    B = lin.B if lin.B.ndim == 3 else lin.B[:, :, None]
    m = B.shape[2]
    u_ref = np.asarray(lin.u_ref, dtype=float).reshape(M, m)
    A_set = np.zeros((n * j, n))
    B_set = np.zeros((n * j, m * j))
    C_set = np.zeros(n * j)
    X_r = np.zeros(n * j)
    U_r = np.zeros(m * j)
    phi = np.eye(n)
    c = np.zeros(n)
    Bcols = np.zeros((n, m * j))
    for s in range(j):
        k = (i + s) % M
        Ak, Bk, Ck = lin.A[k], B[k], lin.C[k]
        phi = Ak @ phi
        c = Ak @ c + Ck
        Bcols = Ak @ Bcols
        Bcols[:, m * s:m * s + m] = Bk
        A_set[n * s:n * s + n] = phi
        B_set[n * s:n * s + n] = Bcols
        C_set[n * s:n * s + n] = c
        X_r[n * s:n * s + n] = lin.x_ref[(k + 1) % M]
        U_r[m * s:m * s + m] = u_ref[k]
    return Stack(A_set=A_set, B_set=B_set, C_set=C_set, X_r=X_r, U_r=U_r)


@dataclass(frozen=True)
class PullbackLaw:
    """U(x) = gain_matrix @ (X_r − A_set x − C_set) + offset, and the first input's gradient."""

    st: Stack
    gain_matrix: np.ndarray  # (mj, nj)
    offset: np.ndarray       # (mj,)

    @property
    def n_states(self) -> int:
        return int(self.st.A_set.shape[1])

    @property
    def n_inputs(self) -> int:
        return int(self.st.B_set.shape[1] * self.n_states // self.st.A_set.shape[0])

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """U for one (n,) or many (s, n) perturbed starts: (mj,) or (s, mj)."""
        x = np.asarray(x, dtype=float)
        r = self.st.X_r - x @ self.st.A_set.T - self.st.C_set
        return r @ self.gain_matrix.T + self.offset

    def predicted(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Predicted states (…, j, n) after applying U from x."""
        X = x @ self.st.A_set.T + U @ self.st.B_set.T + self.st.C_set
        return X.reshape(*X.shape[:-1], -1, self.n_states)

    @property
    def first_gain(self) -> np.ndarray:
        """K_i = ∂u_i/∂x_i [N·m per state unit]: (n,) for one input, (m, n) for m > 1."""
        K = -(self.gain_matrix @ self.st.A_set)[:self.n_inputs]
        return K[0] if self.n_inputs == 1 else K


def pullback_law(st: Stack, state_weight: np.ndarray, ridge: float) -> PullbackLaw:
    """The affine law of eq. 2.21 (weighted, ridge ε) for one stack."""
    j = st.A_set.shape[0] // st.A_set.shape[1]
    w = np.tile(state_weight, j)
    Bw = st.B_set * w[:, None]
    lhs = Bw.T @ Bw + ridge * np.eye(st.B_set.shape[1])
    G = np.linalg.solve(lhs, Bw.T * w)
    offset = ridge * np.linalg.solve(lhs, st.U_r)
    return PullbackLaw(st=st, gain_matrix=G, offset=offset)


def pullback(st: Stack, x: np.ndarray, state_weight: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """(U (mj,), predicted states (j, n)) for a perturbed start x (n,)."""
    law = pullback_law(st, state_weight, ridge)
    U = law.inputs(x)
    return U, law.predicted(x, U)
