"""A polynomial map of a state space into another, y = Θᵀ φ(x) (thesis eq. 3.32), and its fit.

φ(x) holds every monomial of the normalised state z = (x − x_mean) / x_scale up to ``degree``
(the same features as the attractor field, ``pipeline.polynomials``), so each output is one
polynomial and the coefficients of different monomials have comparable sizes. The map is used for
T: Small's state → Large's state and for its fitted inverse T⁻¹.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.field.build import amplitude
from pipeline.polynomials import monomial_exponents, ridge_fit


@dataclass(frozen=True)
class PolynomialMap:
    """y = coefficientsᵀ φ(x): (..., n) → (..., n).

    Fields (P monomials, n coordinates):
        degree: the highest total degree of a monomial.
        exponents: (P, n) int, row p the powers of z's entries in monomial p (constant first).
        x_mean: (n,) and x_scale: (n,), in the input's units: z = (x − x_mean) / x_scale.
        coefficients: (P, n), column a the polynomial of output a, in the output's units.
    """

    degree: int
    exponents: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray
    coefficients: np.ndarray

    @property
    def size(self) -> int:
        """P, the number of monomials."""
        return int(self.exponents.shape[0])

    def features(self, x: np.ndarray) -> np.ndarray:
        """φ(x): (..., n) → (..., P)."""
        z = (np.asarray(x, dtype=float) - self.x_mean) / self.x_scale
        return np.prod(z[..., None, :] ** self.exponents, axis=-1)

    def feature_jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂φ/∂x: (..., n) → (..., P, n), in 1/(input units)."""
        z = (np.asarray(x, dtype=float) - self.x_mean) / self.x_scale
        n = self.exponents.shape[1]
        cols = []
        for c in range(n):
            e = self.exponents.copy()
            k = e[:, c].astype(float)
            e[:, c] = np.maximum(e[:, c] - 1, 0)   # k = 0 there, so the clipped power is harmless
            cols.append(k * np.prod(z[..., None, :] ** e, axis=-1) / self.x_scale[c])
        return np.stack(cols, axis=-1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """y (..., n) at x (..., n)."""
        return self.features(x) @ self.coefficients

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂y/∂x (..., n, n) at x (..., n): entry [a, j] = ∂y_a/∂x_j."""
        return np.einsum("pa,...pj->...aj", self.coefficients, self.feature_jacobian(x))

    def with_coefficients(self, coefficients: np.ndarray) -> "PolynomialMap":
        """The same features with other coefficients (P, n)."""
        coefficients = np.asarray(coefficients, dtype=float)
        if coefficients.shape != self.coefficients.shape:
            raise ValueError(f"coefficients have shape {coefficients.shape}, "
                             f"expected {self.coefficients.shape}")
        return PolynomialMap(degree=self.degree, exponents=self.exponents, x_mean=self.x_mean,
                             x_scale=self.x_scale, coefficients=coefficients)

    @classmethod
    def identity(cls, degree: int, x_mean: np.ndarray, x_scale: np.ndarray) -> "PolynomialMap":
        """y = x written in the monomials of ``degree`` ≥ 1: x = x_mean + x_scale · z."""
        if degree < 1:
            raise ValueError(f"degree {degree}: the identity needs degree ≥ 1")
        x_mean = np.asarray(x_mean, dtype=float)
        x_scale = np.asarray(x_scale, dtype=float)
        n = x_mean.shape[0]
        exps = monomial_exponents(n, degree)
        coef = np.zeros((exps.shape[0], n))
        coef[0] = x_mean
        coef[1:n + 1] = np.diag(x_scale)   # the linear monomials z_0 … z_{n−1} follow the constant
        return cls(degree=degree, exponents=exps, x_mean=x_mean, x_scale=x_scale, coefficients=coef)


def fit_polynomial_map(X: np.ndarray, Y: np.ndarray, degree: int, ridge: float) -> PolynomialMap:
    """The polynomial map of ``degree`` taking X (K, n) closest to Y (K, n) by ridge least squares.

    Normalised by X's mean and amplitude (half peak-to-peak); each output column is fitted with
    ``pipeline.polynomials.ridge_fit`` (|Φ θ − y|² + ridge·K·|θ|²). Used for T⁻¹ on the pairs
    (T(x), x).
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if X.ndim != 2 or X.shape != Y.shape:
        raise ValueError(f"X {X.shape} and Y {Y.shape} must both be (K, n)")
    exps = monomial_exponents(X.shape[1], degree)
    template = PolynomialMap(degree=degree, exponents=exps, x_mean=X.mean(axis=0),
                             x_scale=amplitude(X), coefficients=np.zeros((exps.shape[0], X.shape[1])))
    phi = template.features(X)
    coef = np.column_stack([ridge_fit(phi, Y[:, a], ridge) for a in range(Y.shape[1])])
    return template.with_coefficients(coef)
