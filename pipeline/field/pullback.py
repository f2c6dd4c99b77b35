"""Input sequences that pull perturbed states back onto the reference (thesis eqs. 2.14–2.22).

Stacking j steps of the linearised cycle from reference index i,

    X = A_set x_i + B_set U + C_set,      X = (x_{i+1}, …, x_{i+j}),  U = (u_i, …, u_{i+j−1}),

the sequence minimising Σ_k ‖W (x_r,k − x_k)‖² + ε ‖U − U_r‖² is

    U = G (X_r − A_set x_i − C_set) + ε (B_wᵀB_w + εI)⁻¹ U_r,   G = (B_wᵀB_w + εI)⁻¹ B_wᵀ W,

(eq. 2.21 with a state weighting W and a small ridge ε keeping it well posed). U is affine in x_i:
its first entry's gradient K_i = −(G A_set)[0] is the local feedback gain the field should have.

Any cycle with n states and m inputs stacks the same way (a ``LinearisedCycle`` of the tap dancer:
n = 4, B (M, 4), one input; a ``core_linearise.CoreLinearisedCycle``: n = nq + nv − 1 after
``core_linearise.without`` drops the base's x, B (M, n, m)); U then holds the j inputs of m
entries each, input by input within a step.

The state's dimension may change from step to step: A_k (n_{k+1}, n_k), B_k (n_{k+1}, m), C_k
and x_r,k+1 (n_{k+1},), as in ``contact_tangent.TangentCycle``, whose state at each point is the
tangent space of that point's contact holds (r_k coordinates: the biped's single and double
supports differ). X then stacks blocks of n_{i+1}, …, n_{i+j} rows (``Stack.sizes``) and the
problem is the same linear least squares; its state weight is one matrix W_s per block, the cost
Σ_s ‖W_s (x_r − x)_s‖² (a tangent state z weighted in the measured coordinates: W_s = W T_s).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag


@dataclass(frozen=True)
class Stack:
    """A_set (N, n_i), B_set (N, mj), C_set (N,), X_r (N,), U_r (mj,) for a start index, N = Σ sizes;
    sizes: the rows of each of the j predicted states (n_{i+1}, …, n_{i+j})."""

    A_set: np.ndarray
    B_set: np.ndarray
    C_set: np.ndarray
    X_r: np.ndarray
    U_r: np.ndarray
    sizes: tuple[int, ...] = ()


def stack(lin, i: int, j: int) -> Stack:
    """The j-step prediction matrices from reference index i (indices wrap around the cycle).

    ``lin`` is any cycle with ``size``, ``A``, ``B``, ``C``, ``x_ref``, ``u_ref`` indexable by step:
    arrays of one dimension (``LinearisedCycle``, ``CoreLinearisedCycle``) or tuples of per-step
    arrays whose dimension changes (module docstring)."""
    M = lin.size

    def B_of(k: int) -> np.ndarray:
        b = np.asarray(lin.B[k], dtype=float)
        return b[:, None] if b.ndim == 1 else b

    m = B_of(i).shape[1]
    u_ref = np.asarray(lin.u_ref, dtype=float).reshape(M, m)
    n = np.asarray(lin.A[i]).shape[1]
    phi = np.eye(n)
    c = np.zeros(n)
    Bcols = np.zeros((n, m * j))
    A_rows, B_rows, C_rows, X_rows, sizes = [], [], [], [], []
    U_r = np.zeros(m * j)
    for s in range(j):
        k = (i + s) % M
        Ak, Bk, Ck = np.asarray(lin.A[k], dtype=float), B_of(k), np.asarray(lin.C[k], dtype=float)
        phi = Ak @ phi
        c = Ak @ c + Ck
        Bcols = Ak @ Bcols
        Bcols[:, m * s:m * s + m] = Bk
        A_rows.append(phi)
        B_rows.append(Bcols.copy())
        C_rows.append(c)
        X_rows.append(np.asarray(lin.x_ref[(k + 1) % M], dtype=float))
        sizes.append(Ak.shape[0])
        U_r[m * s:m * s + m] = u_ref[k]
    return Stack(A_set=np.vstack(A_rows), B_set=np.vstack(B_rows), C_set=np.concatenate(C_rows),
                 X_r=np.concatenate(X_rows), U_r=U_r, sizes=tuple(sizes))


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
        return int(self.st.B_set.shape[1] // len(self.st.sizes))

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """U for one (n,) or many (s, n) perturbed starts: (mj,) or (s, mj)."""
        x = np.asarray(x, dtype=float)
        r = self.st.X_r - x @ self.st.A_set.T - self.st.C_set
        return r @ self.gain_matrix.T + self.offset

    def predicted_stacked(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Predicted states, stacked (…, Σ sizes), after applying U from x."""
        return x @ self.st.A_set.T + U @ self.st.B_set.T + self.st.C_set

    def predicted(self, x: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Predicted states (…, j, n) after applying U from x (a stack of one dimension)."""
        if len(set(self.st.sizes)) > 1:
            raise ValueError(f"the stack's states change dimension ({self.st.sizes}): use predicted_stacked")
        X = self.predicted_stacked(x, U)
        return X.reshape(*X.shape[:-1], -1, self.st.sizes[0])

    @property
    def first_gain(self) -> np.ndarray:
        """K_i = ∂u_i/∂x_i [N·m per state unit]: (n,) for one input, (m, n) for m > 1."""
        K = -(self.gain_matrix @ self.st.A_set)[:self.n_inputs]
        return K[0] if self.n_inputs == 1 else K


def pullback_law(st: Stack, state_weight, ridge: float) -> PullbackLaw:
    """The affine law of eq. 2.21 (weighted, ridge ε) for one stack.

    ``state_weight``: the diagonal (n,) of W, the same at every step (a stack of one dimension), or
    one matrix W_s (p_s, n_s) per predicted state (module docstring)."""
    if isinstance(state_weight, np.ndarray) and state_weight.ndim == 1:
        j = len(st.sizes)
        w = np.tile(state_weight, j)
        Bw = st.B_set * w[:, None]
        lhs = Bw.T @ Bw + ridge * np.eye(st.B_set.shape[1])
        G = np.linalg.solve(lhs, Bw.T * w)
    else:
        blocks = [np.asarray(W, dtype=float) for W in state_weight]
        if tuple(W.shape[1] for W in blocks) != st.sizes:
            raise ValueError(f"state weights of {tuple(W.shape[1] for W in blocks)} columns for predicted "
                             f"states of {st.sizes}")
        Wset = block_diag(*blocks)
        Bw = Wset @ st.B_set
        lhs = Bw.T @ Bw + ridge * np.eye(st.B_set.shape[1])
        G = np.linalg.solve(lhs, Bw.T @ Wset)
    offset = ridge * np.linalg.solve(lhs, st.U_r)
    return PullbackLaw(st=st, gain_matrix=G, offset=offset)


def pullback(st: Stack, x: np.ndarray, state_weight: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """(U (mj,), predicted states (j, n)) for a perturbed start x (n,)."""
    law = pullback_law(st, state_weight, ridge)
    U = law.inputs(x)
    return U, law.predicted(x, U)
