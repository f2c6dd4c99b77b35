"""The imported human motion: the two-link model's angles over one closed cycle."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MARKERS = ("head_top", "belly", "right_toe", "left_toe")
"""Virtual marker names, in the order of the marker axis of ``frame_markers_m`` (thesis fig. 4.3)."""


@dataclass(frozen=True)
class HumanMotion:
    """One periodic cycle of a recorded motion, reduced to the human two-link model.

    Angles follow the thesis: θ1 is the leg link (toes' midpoint → belly) tilt from vertical in
    the frontal plane, positive toward the body's right; θ2 is the upper body (belly → head top)
    relative to the leg link, same sign convention. Stance is +1 (right foot) when θ1 > 0, −1 (left).

    Fields (N = samples per cycle, F = frames of the closed source cycle):
        source: clip file name relative to ``pybullet_data``.
        period_s: cycle duration [s].
        t_s: (N,) uniform sample times in [0, period) [s].
        theta_rad: (N, 2) θ1, θ2 [rad], from the Fourier series.
        theta_dot_rad_s: (N, 2) spectral first derivative [rad/s].
        theta_ddot_rad_s2: (N, 2) spectral second derivative [rad/s²].
        stance: (N,) int8, +1 right stance, −1 left stance (sign of θ1).
        switch_times_s: (2,) [left→right switch (θ1 rises through 0), right→left switch] [s].
        fourier_cos / fourier_sin: (H+1, 2) real Fourier coefficients; θ(t) = Σ_h a_h cos(hωt) + b_h sin(hωt).
        frame_t_s: (F,) source frame times [s].
        frame_theta_rad: (F, 2) per-frame angles before resampling [rad].
        frame_markers_m: (F, 4, 3) virtual markers in a z-up world frame [m] (order: MARKERS).
        frame_toe_height_m: (F, 2) right and left toe heights above the floor [m].
        stance_agreement: fraction of frames where sign(θ1) names the foot that bears the weight
            (the lower, slower one, from toe and heel heights and speeds).
        human_torque_nm: (N,) human model's waist torque from inverse dynamics [N·m].
    """

    source: str
    period_s: float
    t_s: np.ndarray
    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    theta_ddot_rad_s2: np.ndarray
    stance: np.ndarray
    switch_times_s: np.ndarray
    fourier_cos: np.ndarray
    fourier_sin: np.ndarray
    frame_t_s: np.ndarray
    frame_theta_rad: np.ndarray
    frame_markers_m: np.ndarray
    frame_toe_height_m: np.ndarray
    stance_agreement: float
    human_torque_nm: np.ndarray

    def evaluate(self, t_s: np.ndarray, derivative: int = 0) -> np.ndarray:
        """θ^(derivative)(t) from the Fourier series at arbitrary times [s]; returns (len(t), 2)."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        omega = 2.0 * np.pi / self.period_s
        h = np.arange(self.fourier_cos.shape[0])
        phase = np.outer(t, h * omega)  # (T, H+1)
        c, s = np.cos(phase), np.sin(phase)
        w = (h * omega) ** derivative
        # d^n/dt^n of cos and sin: rotate by n·π/2
        n = derivative % 4
        if n == 0:
            basis_a, basis_b = c, s
        elif n == 1:
            basis_a, basis_b = -s, c
        elif n == 2:
            basis_a, basis_b = -c, -s
        else:
            basis_a, basis_b = s, -c
        return (basis_a * w) @ self.fourier_cos + (basis_b * w) @ self.fourier_sin
