"""The source body's reference motion X_r (thesis 3.2.2): the optimal regulator holds the body
upright while an external target pattern moves it.

The regulator is u_k = −k·(x_k − r_k) with the target state r_k = (p_k, 0, ṗ_k, 0) for a cart
position pattern p(t) (the first coordinate; the others held at their equilibrium), a sum of
sinusoids with period P. The closed loop x_{k+1} = (A_d − B_d kᵀ) x_k + B_d kᵀ r_k is stable, so
it has exactly one P-periodic solution; it is solved directly (no transient to wait out):

    x_0 = (I − Φ^N)⁻¹ Σ_k Φ^{N−1−k} B_d kᵀ r_k,   Φ = A_d − B_d kᵀ,  N = samples per cycle,

and the inputs are u_k = −k·(x_k − r_k). The motion satisfies the discrete model exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TargetPattern:
    """p(t) = Σ_h a_h sin(2π h t / P + φ_h) for the first state coordinate.

    Attributes:
        period_s: P [s].
        amplitudes: a_h per harmonic h = 1, 2, … [unit of the first coordinate, m for a cart].
        phases_rad: φ_h per harmonic [rad] (missing ones are 0).
    """

    period_s: float
    amplitudes: tuple
    phases_rad: tuple = ()

    def __post_init__(self) -> None:
        if not self.period_s > 0.0:
            raise ValueError(f"period_s = {self.period_s!r}: must be > 0 s")
        if len(self.amplitudes) == 0 or not any(a != 0 for a in self.amplitudes):
            raise ValueError(f"amplitudes = {self.amplitudes!r}: need at least one non-zero harmonic")
        if len(self.phases_rad) > len(self.amplitudes):
            raise ValueError(f"phases_rad has {len(self.phases_rad)} entries for "
                             f"{len(self.amplitudes)} harmonics")

    def position_and_rate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p(t), ṗ(t)) at times t_s."""
        t = np.asarray(t_s, dtype=float)
        w = 2.0 * np.pi / self.period_s
        p, pd = np.zeros_like(t), np.zeros_like(t)
        for h, a in enumerate(self.amplitudes, start=1):
            phi = self.phases_rad[h - 1] if h - 1 < len(self.phases_rad) else 0.0
            p += a * np.sin(h * w * t + phi)
            pd += a * h * w * np.cos(h * w * t + phi)
        return p, pd


@dataclass(frozen=True)
class RegulatedMotion:
    """One cycle of the regulated source motion, N samples at dt_s.

    Fields: t_s (N,) [s]; x (N, 4) states; u (N,) inputs [N]; target (N, 4) the regulator's
    target state r_k; gain (4,) the LQR gain k; A_d (4, 4), B_d (4,) the discrete model it
    satisfies; dt_s, period_s [s]; body: the source body's name; defect: max |x_{k+1} −
    (A_d x_k + B_d u_k)| over the cycle (wrapping around), a check that it is a periodic solution.
    """

    t_s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    target: np.ndarray
    gain: np.ndarray
    A_d: np.ndarray
    B_d: np.ndarray
    dt_s: float
    period_s: float
    body: str
    defect: float

    @property
    def samples(self) -> int:
        return int(self.x.shape[0])


def regulated_motion(A_d: np.ndarray, B_d: np.ndarray, gain: np.ndarray, pattern: TargetPattern,
                     samples: int, body: str) -> RegulatedMotion:
    """The periodic regulated motion (module docstring) for a discrete model at dt = P / samples."""
    n = A_d.shape[0]
    if n != 4:
        raise ValueError(f"regulated_motion: a 4-state body is expected, got {n} states")
    dt = pattern.period_s / samples
    t = np.arange(samples) * dt
    p, pd = pattern.position_and_rate(t)
    r = np.zeros((samples, n))
    r[:, 0], r[:, 2] = p, pd
    phi = A_d - np.outer(B_d, gain)
    drive = r @ gain                                   # kᵀ r_k
    acc = np.zeros(n)
    for k in range(samples):                           # Σ Φ^{N−1−k} B kᵀ r_k by Horner
        acc = phi @ acc + B_d * drive[k]
    x0 = np.linalg.solve(np.eye(n) - np.linalg.matrix_power(phi, samples), acc)
    x = np.zeros((samples, n))
    x[0] = x0
    for k in range(samples - 1):
        x[k + 1] = phi @ x[k] + B_d * drive[k]
    u = -(x - r) @ gain
    nxt = x @ A_d.T + np.outer(u, B_d)
    defect = float(np.max(np.abs(nxt - np.roll(x, -1, axis=0))))
    return RegulatedMotion(t_s=t, x=x, u=u, target=r, gain=np.asarray(gain, dtype=float), A_d=A_d,
                           B_d=np.asarray(B_d, dtype=float), dt_s=float(dt),
                           period_s=float(pattern.period_s), body=body, defect=defect)
