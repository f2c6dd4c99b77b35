"""The discrete-time optimal regulator (LQR) that stabilises the source body (thesis 3.2.2)."""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from pipeline.errors import StageFailure


def discrete_lqr(A_d: np.ndarray, B_d: np.ndarray, q_diag: np.ndarray, r: float) -> np.ndarray:
    """Gain k (n,) of u_k = −k·x_k minimising Σ xᵀQx + r u², Q = diag(q_diag).

    Raises ``StageFailure`` when the Riccati equation has no stabilising solution, or when the
    closed loop A_d − B_d kᵀ is not stable (its spectral radius is in the details).
    """
    A_d = np.asarray(A_d, dtype=float)
    B = np.asarray(B_d, dtype=float).reshape(-1, 1)
    Q = np.diag(np.asarray(q_diag, dtype=float))
    try:
        P = solve_discrete_are(A_d, B, Q, np.array([[r]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise StageFailure(f"LQR: the discrete Riccati equation has no stabilising solution ({exc})",
                           {"q_diag": list(map(float, q_diag)), "r": float(r)}) from None
    k = np.linalg.solve(np.array([[r]]) + B.T @ P @ B, B.T @ P @ A_d).reshape(-1)
    radius = float(np.max(np.abs(np.linalg.eigvals(A_d - B @ k[None, :]))))
    if not radius < 1.0:
        raise StageFailure("LQR: the regulated loop is not stable",
                           {"spectral_radius": radius, "gain": k.tolist()})
    return k
