"""The fitted trajectory-attractor field u = h(x) = Θ φ(x) (thesis ch. 2, eqs. 2.24–2.31)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AttractorField:
    """A polynomial state-feedback law in the minimal state x = (θ1, θ2, θ̇1, θ̇2).

    φ(x) holds every monomial of the normalised state z = (x − x_mean) / x_scale up to ``degree``;
    ``exponents`` lists them (row p: the powers of z's four entries in monomial p).

    Fields (P monomials):
        degree: polynomial degree.
        exponents: (P, 4) int.
        x_mean: (4,) [rad, rad, rad/s, rad/s]; x_scale: (4,) same units.
        coefficients: (P,) Θ [N·m].
        ridge: Tikhonov weight used in the fit.
        fit_rms_nm: RMS of h(x) − u over the training pairs [N·m].
        n_pairs: number of (x, u) training pairs.
        reference_x: (M, 4) the reference states the field was built around.
        reference_u_nm: (M,) their reference inputs [N·m].
        source_method: the trajectory's method (``RobotTrajectory.method``).
        settings: m, j, perturbation size… as used.
    """

    degree: int
    exponents: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray
    coefficients: np.ndarray
    ridge: float
    fit_rms_nm: float
    n_pairs: int
    reference_x: np.ndarray
    reference_u_nm: np.ndarray
    source_method: str
    settings: dict

    def features(self, x: np.ndarray) -> np.ndarray:
        """φ(x): (..., 4) states → (..., P) monomials of the normalised state."""
        z = (np.asarray(x, dtype=float) - self.x_mean) / self.x_scale
        return np.prod(z[..., None, :] ** self.exponents, axis=-1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """u = h(x) [N·m] for (..., 4) states."""
        return self.features(x) @ self.coefficients


@dataclass(frozen=True)
class FieldOutput:
    """The fit_field stage's output: the field from the optimised motion, the one from the
    unoptimised human data, and the closed-loop check of each on the Pinocchio hybrid model."""

    optimised: AttractorField
    baseline: AttractorField
    hybrid_check: tuple  # tuple[pipeline.sim.rollout.Rollout, ...]
