"""Integration as matrix products (thesis eqs. 6.5–6.9): accelerations → rates → angles.

The thesis writes a series as a row, Θ̈ = [θ̈_1 … θ̈_n] (one column per sample), and integrates by
multiplying on the right:

    Θ̇ = θ̇_1 F1 + Θ̈ F2,      Θ = θ_1 F1 + θ̇_1 F1 F2 + Θ̈ F2²                  (6.6, 6.7)

    F1 = [1 … 1] (1 × n),    F2[ℓ, k] = Δt if ℓ < k else 0 (n × n, strictly upper)   (6.8, 6.9)

so column k of Θ̈ F2 is Δt Σ_{ℓ<k} θ̈_ℓ: sample k only sums the accelerations *before* it (F2 strictly
upper triangular ⇔ causal). This project stores series as (n, dim) arrays (one row per sample), the
transpose of the thesis' rows, so ``Θ̈ F2`` is ``F2.T @ theta_ddot`` here.

Two discretisations, both written as Θ̇ = θ̇_1 F1 + Θ̈ V, Θ = θ_1 F1 + θ̇_1 F1 F2 + Θ̈ P:

- ``"euler"`` — the thesis literally (6.5): θ̇_{k+1} = θ̇_k + Δt θ̈_k, θ_{k+1} = θ_k + Δt θ̇_k, i.e.
  V = F2 and P = F2². First order: it does *not* integrate a constant acceleration exactly
  (θ_k = θ_1 + (k−1)Δt θ̇_1 + a Δt² (k−1)(k−2)/2 instead of a Δt² (k−1)²/2).
- ``"linear"`` (the default) — θ̈(t) linear between samples, integrated exactly on each interval:

      θ̇_{k+1} = θ̇_k + Δt (θ̈_k + θ̈_{k+1}) / 2
      θ_{k+1}  = θ_k + Δt θ̇_k + Δt² (2 θ̈_k + θ̈_{k+1}) / 6

  which gives V = the trapezoid weights (V[ℓ, k] = Δt for 1 < ℓ < k, Δt/2 for ℓ = 1 or ℓ = k, when
  k > 1) and, summing the position recursion, P = V F2 + (Δt²/6)(2 U + U') with U[ℓ, k] = [ℓ < k],
  U'[ℓ, k] = [2 ≤ ℓ ≤ k]. With V = F2 and the Δt² term dropped this is the thesis' F2². It is exact
  for polynomial motions up to cubic angles (linear accelerations), the same rule as the SQP
  transcription's integration rows (``orbit_transcription``), and between samples it defines the
  interpolant ``evaluate`` returns: θ̈ linear, θ̇ quadratic, θ cubic (C² overall).

Closing the series on itself (thesis 6.10–6.11). Extending either recursion one step past the
last sample (with θ̈_{n+1} := θ̈_1 for ``"linear"``, the periodic wrap) gives

    θ̇_{n+1} = θ̇_1 + Δt Σ_ℓ θ̈_ℓ,      θ_{n+1} = θ_1 + Δt Σ_ℓ θ̇_ℓ + c Δt² Σ_ℓ θ̈_ℓ

(c = 0 for "euler", 1/2 for "linear"), so θ̇_{n+1} = θ̇_1 and θ_{n+1} = θ_1 — the cycle closes —
exactly when Σ θ̈_ℓ = 0 and Σ θ̇_ℓ = 0. Both sums are linear in the design variables
(Σ_k θ̇_k = n θ̇_1 + Σ_ℓ θ̈_ℓ Σ_k V[ℓ, k]): ``closure_rows`` returns them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCHEMES = ("linear", "euler")


@dataclass(frozen=True)
class IntegrationMatrices:
    """The matrices of one uniform periodic series of n samples, Δt = ``dt_s`` [s] apart.

    Attributes:
        scheme: "linear" (exact for piecewise-linear accelerations) or "euler" (thesis 6.5).
        dt_s: sample spacing Δt [s].
        F1: (1, n) row of ones (6.8).
        F2: (n, n) strictly upper-triangular Δt matrix (6.9) [s].
        V: (n, n) acceleration → rate: Θ̇ = θ̇_1 F1 + Θ̈ V (V = F2 for "euler") [s].
        P: (n, n) acceleration → angle: Θ = θ_1 F1 + θ̇_1 F1 F2 + Θ̈ P (P = F2² for "euler") [s²].
    """

    scheme: str
    dt_s: float
    F1: np.ndarray
    F2: np.ndarray
    V: np.ndarray
    P: np.ndarray

    @property
    def n(self) -> int:
        return int(self.F1.shape[1])

    @property
    def ramp(self) -> np.ndarray:
        """(n,) F1 F2 = (k − 1) Δt: how the initial rate moves each sample's angle [s]."""
        return (self.F1 @ self.F2).reshape(-1)

    def integrate(self, theta_1: np.ndarray, theta_dot_1: np.ndarray,
                  theta_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Θ, Θ̇), each (n, dim), from θ_1, θ̇_1 (dim,) and the accelerations Θ̈ (n, dim)."""
        thdd = np.asarray(theta_ddot, dtype=float)
        theta_dot = np.asarray(theta_dot_1, dtype=float)[None, :] + self.V.T @ thdd
        theta = (np.asarray(theta_1, dtype=float)[None, :]
                 + self.ramp[:, None] * np.asarray(theta_dot_1, dtype=float)[None, :]
                 + self.P.T @ thdd)
        return theta, theta_dot

    def closure_rows(self) -> np.ndarray:
        """(2, 2 + n) rows of (Σ θ̈_ℓ, Σ θ̇_ℓ) as linear functions of one joint's [θ_1, θ̇_1, θ̈_1..n]."""
        n = self.n
        rows = np.zeros((2, 2 + n))
        rows[0, 2:] = 1.0
        rows[1, 1] = float(n)
        rows[1, 2:] = self.V.sum(axis=1)
        return rows

    def closure_error(self, theta_dot_1: np.ndarray, theta_ddot: np.ndarray) -> np.ndarray:
        """(2, dim) [Σ θ̈_ℓ [rad/s²], Σ θ̇_ℓ [rad/s]] of a series; zero ⇔ the cycle closes."""
        _, theta_dot = self.integrate(np.zeros_like(theta_dot_1), theta_dot_1, theta_ddot)
        return np.vstack([np.sum(theta_ddot, axis=0), np.sum(theta_dot, axis=0)])

    def evaluate(self, theta_1: np.ndarray, theta_dot_1: np.ndarray, theta_ddot: np.ndarray,
                 t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(θ, θ̇, θ̈) at times ``t_s`` [s] (sample ℓ at (ℓ − 1) Δt, period n Δt, each (len(t), dim)).

        The interpolant the scheme integrates exactly: for "linear" θ̈ linear between samples
        (wrapping θ̈_{n+1} = θ̈_1), θ̇ quadratic, θ cubic; for "euler" θ̈ held over each interval and
        the angle advanced by Δt θ̇_k per full interval (θ linear in between, its own recursion).
        The series should be closed (``closure_error`` = 0) for the wrap to be continuous.
        """
        thdd = np.asarray(theta_ddot, dtype=float)
        theta, theta_dot = self.integrate(theta_1, theta_dot_1, thdd)
        n, dt = self.n, self.dt_s
        t = np.mod(np.asarray(t_s, dtype=float).reshape(-1), n * dt)
        k = np.minimum(np.floor(t / dt).astype(int), n - 1)
        s = (t - k * dt)[:, None]
        a0 = thdd[k]
        if self.scheme == "euler":
            return theta[k] + s * theta_dot[k], theta_dot[k] + s * a0, a0.copy()
        jerk = (thdd[(k + 1) % n] - a0) / dt
        acc = a0 + jerk * s
        rate = theta_dot[k] + a0 * s + jerk * s ** 2 / 2
        angle = theta[k] + theta_dot[k] * s + a0 * s ** 2 / 2 + jerk * s ** 3 / 6
        return angle, rate, acc


def integration_matrices(n: int, dt_s: float, scheme: str = "linear") -> IntegrationMatrices:
    """F1, F2 (6.8–6.9) and the scheme's V, P for n ≥ 2 samples Δt = ``dt_s`` [s] apart."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown integration scheme {scheme!r}; valid choices: {', '.join(SCHEMES)}")
    if n < 2 or not dt_s > 0.0:
        raise ValueError(f"integration matrices need n ≥ 2 and Δt > 0 (got n = {n}, Δt = {dt_s})")
    idx = np.arange(n)
    upper = (idx[:, None] < idx[None, :]).astype(float)        # U[ℓ, k] = [ℓ < k]
    F1 = np.ones((1, n))
    F2 = dt_s * upper
    if scheme == "euler":
        return IntegrationMatrices(scheme, float(dt_s), F1, F2, F2.copy(), F2 @ F2)
    # trapezoid: Δt/2 (θ̈_ℓ over intervals j < k with j = ℓ) + Δt/2 (θ̈_ℓ with j + 1 = ℓ ≤ k)
    shifted = ((idx[:, None] >= 1) & (idx[:, None] <= idx[None, :])).astype(float)  # U'[ℓ, k]
    V = 0.5 * dt_s * (upper + shifted)
    P = V @ F2 + dt_s ** 2 / 6.0 * (2.0 * upper + shifted)
    return IntegrationMatrices(scheme, float(dt_s), F1, F2, V, P)
