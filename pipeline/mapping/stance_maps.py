"""One structure map per stance, T_R for the right stance and T_L for the left, joined by symmetry.

A single polynomial T shared by both stances has to meet the impact equation T(Δ_S(x⁻)) =
Δ_L(T(x⁻)) (``pipeline.mapping.impact_matching``) with x⁻ and Δ_S(x⁻) both next to the guard
θ1 = 0 and apart only in velocity, so it must bend sharply in velocity there, which distorts the
flow part. With one map per stance the post-impact state is in the new stance and is mapped by
the new stance's map: T_L(Δ_S(x⁻)) = Δ_L(T_R(x⁻)) for a right-stance x⁻, two different
polynomials on either side of the impact.

Symmetry. The tap-dance bodies are mirror images of themselves: in the minimal state x = (θ1, θ2,
θ̇1, θ̇2) the left stance at −x is the right stance at x with the head torque mirrored,

    F_L(−x) = −F_R(x),    G_L(−x) = G_R(x)    (ẋ_L(−x, −u) = −ẋ_R(x, u)),    Δ_L(−x⁻) = −Δ_R(x⁻)

(Δ_side the impact from stance ``side``; measured on tapdance_small and tapdance_large: exact,
differences ≤ 2e-12 of the fields, 0 for F and Δ; ``tests/test_nonlinear_map.py``). So if T_R
carries Small's right stance onto Large's (eqs. 3.30–3.31), T_L(x) = −T_R(−x) carries the left
stances, and the impact equation of a left-stance x⁻ is that of the right-stance −x⁻. The
unknowns are T_R's coefficients only; every point is folded into the right stance (x ↦ −x for the
left-stance ones) before the solve. T⁻¹ is likewise T_R⁻¹ (fitted on the pairs (T_R(x), x)) with
T_L⁻¹(ξ) = −T_R⁻¹(−ξ).

Stance of a point: right when θ1 > 0, left when θ1 < 0, and on the guard θ1 = 0 the stance it is
heading into, right when θ̇1 ≥ 0 (as ``pipeline.sim.bullet.initial_side``). ``StanceMaps`` chooses
T_R or T_L by the stance of its argument, so the forward map is chosen by the stance of x and the
inverse by the stance of ξ.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.mapping.polynomial_map import PolynomialMap


def stance_of(x: np.ndarray) -> np.ndarray:
    """(...,) int: +1 (right) or −1 (left) for states x (..., 4) (module docstring)."""
    x = np.asarray(x, dtype=float)
    right = (x[..., 0] > 0.0) | ((x[..., 0] == 0.0) & (x[..., 2] >= 0.0))
    return np.where(right, 1, -1).astype(np.int64)


def fold_to_right(x: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """sides · x: states x (K, 4) of stances ``sides`` (K,) written as their right-stance mirror
    images (−x for the left-stance ones) [rad, rad, rad/s, rad/s]."""
    return np.asarray(sides, dtype=float)[:, None] * np.asarray(x, dtype=float)


@dataclass(frozen=True)
class StanceMaps:
    """T_R for the right stance and its mirror T_L(x) = −T_R(−x) for the left (module docstring).

    Fields:
        right: T_R, a polynomial map of right-stance states (the left stance's is its mirror).
    """

    right: PolynomialMap

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """y (..., 4) at x (..., 4): T_R(x) where x is in right stance, −T_R(−x) where in left."""
        x = np.asarray(x, dtype=float)
        s = stance_of(x)[..., None].astype(float)
        return s * self.right(s * x)

    def left(self, x: np.ndarray) -> np.ndarray:
        """T_L(x) = −T_R(−x) at x (..., 4), whatever the stance of x."""
        return -self.right(-np.asarray(x, dtype=float))

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂y/∂x (..., 4, 4) at x (..., 4) within the stance of x: ∂T_L/∂x(x) = ∂T_R/∂x(−x)."""
        x = np.asarray(x, dtype=float)
        s = stance_of(x)[..., None].astype(float)
        return self.right.jacobian(s * x)
