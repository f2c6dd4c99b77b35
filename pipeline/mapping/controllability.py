"""Validation and controllability test of a single-input linear system ẋ = A x + B u (thesis 3.2).

The map of ch. 3.2 exists and is unique only between controllable single-input pairs of equal
dimension, so every pair is checked here before anything is computed from it.

Rank tolerance. A controllability matrix C = [B, AB, …, A^{n−1}B] is badly scaled twice over:
its columns grow like |λ|^k (k = 0 … n−1) and its rows carry the units of the states (m, rad,
m/s, …). Rank is invariant under diagonal scaling of rows and columns, so the test first scales
every column, then every row, of C to unit Euclidean norm and only then takes the SVD. The pair
is controllable when every scaled singular value exceeds ``RANK_TOLERANCE`` (1e-10) times the
largest. An all-zero row or column is left at zero and therefore counts as rank-deficient.
"""
from __future__ import annotations

import numpy as np

from pipeline.errors import MappingError

#: Scaled singular values below this fraction of the largest one count as zero (see module doc).
RANK_TOLERANCE = 1e-10


def controllability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """C = [B, AB, …, A^{n−1}B], shape (n, n), for A (n, n) and a single input column B (n,)."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(-1)
    columns = [b]
    for _ in range(A.shape[0] - 1):
        columns.append(A @ columns[-1])
    return np.column_stack(columns)


def _unit_norm_scaled(C: np.ndarray) -> np.ndarray:
    """C with its columns, then its rows, scaled to unit Euclidean norm (zero ones left at zero)."""
    col = np.linalg.norm(C, axis=0)
    C = C / np.where(col > 0.0, col, 1.0)
    row = np.linalg.norm(C, axis=1)
    return C / np.where(row > 0.0, row, 1.0)[:, None]


def as_single_input_pair(A, B, which: str) -> tuple[np.ndarray, np.ndarray]:
    """A (n, n) and B (n,) as real float arrays, or MappingError naming ``which`` system.

    Checks shapes (A square, B of shape (n,) or (n, 1)), one input column, real and finite
    entries. Does not test controllability (see ``check_single_input_pair``)."""
    A_arr, B_arr = np.asarray(A), np.asarray(B)
    if np.iscomplexobj(A_arr) or np.iscomplexobj(B_arr):
        raise MappingError(f"{which} system has complex entries: the map needs a real system",
                           {"system": which})
    A_arr, B_arr = A_arr.astype(float), B_arr.astype(float)
    if A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1] or A_arr.shape[0] == 0:
        raise MappingError(f"{which} state matrix has shape {A_arr.shape}: it must be square (n, n)",
                           {"system": which, "A_shape": A_arr.shape})
    n = A_arr.shape[0]
    if B_arr.ndim == 2 and B_arr.shape[0] == n and B_arr.shape[1] > 1:
        raise MappingError(
            f"{which} input matrix has {B_arr.shape[1]} columns: the map of thesis ch. 3.2 is for "
            "single-input systems (one column)",
            {"system": which, "B_shape": B_arr.shape, "inputs": B_arr.shape[1]})
    if not (B_arr.shape == (n,) or B_arr.shape == (n, 1)):
        raise MappingError(
            f"{which} input matrix has shape {B_arr.shape}: with {n} states it must be ({n},) or ({n}, 1)",
            {"system": which, "B_shape": B_arr.shape, "states": n})
    B_arr = B_arr.reshape(n)
    bad_A, bad_B = np.argwhere(~np.isfinite(A_arr)), np.flatnonzero(~np.isfinite(B_arr))
    if bad_A.size or bad_B.size:
        raise MappingError(
            f"{which} system has non-finite entries: A at {[tuple(int(i) for i in ij) for ij in bad_A]}, "
            f"B at {[int(i) for i in bad_B]}",
            {"system": which, "A_nonfinite": bad_A.tolist(), "B_nonfinite": bad_B.tolist()})
    return A_arr, B_arr


def check_single_input_pair(A, B, which: str) -> tuple[np.ndarray, np.ndarray]:
    """A (n, n), B (n,) as float arrays after checking shape, finiteness and controllability.

    ``which`` ("source" or "target") names the system in the MappingError raised when a check
    fails; an uncontrollable pair's error reports the rank and the singular values (raw and
    scaled, see the module doc for the tolerance) of its controllability matrix."""
    A_arr, B_arr = as_single_input_pair(A, B, which)
    n = A_arr.shape[0]
    C = controllability_matrix(A_arr, B_arr)
    scaled = np.linalg.svd(_unit_norm_scaled(C), compute_uv=False)
    largest = scaled[0] if scaled.size else 0.0
    rank = int(np.sum(scaled > RANK_TOLERANCE * largest)) if largest > 0.0 else 0
    if rank < n:
        raw = np.linalg.svd(C, compute_uv=False)
        raise MappingError(
            f"{which} system is not controllable: its controllability matrix [B, AB, …, A^{n - 1}B] "
            f"has rank {rank} of {n} (scaled singular values {np.array2string(scaled, precision=3)}, "
            f"tolerance {RANK_TOLERANCE:g} × largest); the map of thesis ch. 3.2 needs a "
            "controllable pair",
            {"system": which, "rank": rank, "states": n, "singular_values": raw.tolist(),
             "scaled_singular_values": scaled.tolist(), "tolerance": RANK_TOLERANCE})
    return A_arr, B_arr
