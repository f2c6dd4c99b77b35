"""Zero-order-hold discretisation of ẋ = A x + B u (exact, by the matrix exponential)."""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) with x_{k+1} = A_d x_k + B_d u_k when u is held over each step of dt_s [s].

    A_d = e^{A dt}, B_d = ∫₀^dt e^{A s} ds B, both from one exponential of the block matrix
    [[A, B], [0, 0]] (Van Loan), so A need not be invertible (a cart has a zero eigenvalue).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    n = A.shape[0]
    if dt_s <= 0.0:
        raise ValueError(f"dt_s = {dt_s!r}: must be > 0 s")
    block = np.zeros((n + 1, n + 1))
    block[:n, :n] = A
    block[:n, n] = B
    E = expm(block * dt_s)
    return E[:n, :n], E[:n, n].copy()
