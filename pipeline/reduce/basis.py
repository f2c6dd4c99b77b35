"""The SVD/PCA basis of a motion (thesis 4.2.2, 5.4.6)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotionBasis:
    """Principal directions of a motion's samples.

    Fields (d = coordinates, r = chosen rank):
        mean: (d,) sample mean that was removed.
        singular_values: (d,) all singular values, descending.
        basis: (d, r) orthonormal columns (Q1): x ≈ mean + basis @ z.
        rank: r, the smallest rank whose energy fraction reaches ``energy_threshold``.
        energy_threshold: the threshold used.
        energy: (d,) cumulative energy fraction Σσ²_{≤i} / Σσ².
        coordinates: (N, r) reduced coordinates of the samples.
        variables: names of the d coordinates.
    """

    mean: np.ndarray
    singular_values: np.ndarray
    basis: np.ndarray
    rank: int
    energy_threshold: float
    energy: np.ndarray
    coordinates: np.ndarray
    variables: tuple
