"""Polynomial features and the ridge least-squares fit Θ = U Φ(X)^# (thesis eqs. 2.24–2.31)."""
from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np


def monomial_exponents(dimension: int, degree: int) -> np.ndarray:
    """(P, dimension) exponents of every monomial of total degree ≤ ``degree`` (constant first)."""
    rows = []
    for d in range(degree + 1):
        for combo in combinations_with_replacement(range(dimension), d):
            e = np.zeros(dimension, dtype=np.int64)
            for c in combo:
                e[c] += 1
            rows.append(e)
    return np.array(rows, dtype=np.int64)


def ridge_fit(features: np.ndarray, targets: np.ndarray, ridge: float) -> np.ndarray:
    """θ minimising |Φ θ − u|² + ridge·P·|θ|² (features (n, P), targets (n,)) — solved by a QR of the
    augmented system for accuracy."""
    n, p = features.shape
    aug = np.vstack([features, np.sqrt(ridge * n) * np.eye(p)])
    rhs = np.concatenate([targets, np.zeros(p)])
    coef, *_ = np.linalg.lstsq(aug, rhs, rcond=None)
    return coef
