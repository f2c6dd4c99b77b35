"""SVD/PCA of a motion's samples and the rank chosen by an energy threshold (thesis 4.2.2, 5.4.6)."""
from __future__ import annotations

import numpy as np

from pipeline.errors import InputError
from pipeline.reduce.basis import MotionBasis


def principal_basis(samples: np.ndarray, variables: tuple[str, ...], energy_threshold: float,
                    scale: np.ndarray | None = None) -> MotionBasis:
    """Principal directions of ``samples`` (N, d).

    The mean is removed; with ``scale`` (d,) the coordinates are divided by it before the SVD (and
    the basis is returned in the original units, orthonormalised). The rank is the smallest r
    with Σ_{i≤r} σ_i² / Σ σ_i² ≥ ``energy_threshold``.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(variables):
        raise InputError(f"samples of shape {x.shape} do not match the variables {variables}")
    if not np.all(np.isfinite(x)):
        raise InputError("samples contain NaN or inf", field="samples")
    s = np.ones(x.shape[1]) if scale is None else np.asarray(scale, dtype=float)
    mean = x.mean(axis=0)
    _, sigma, vt = np.linalg.svd((x - mean) / s, full_matrices=False)
    energy = np.cumsum(sigma ** 2) / max(np.sum(sigma ** 2), 1e-300)
    rank = int(np.searchsorted(energy, energy_threshold - 1e-12) + 1)
    rank = min(rank, x.shape[1])
    basis, _ = np.linalg.qr((vt[:rank].T * s[:, None]))
    coords = (x - mean) @ basis
    return MotionBasis(mean=mean, singular_values=sigma, basis=basis, rank=rank,
                       energy_threshold=float(energy_threshold), energy=energy, coordinates=coords,
                       variables=tuple(variables))
