"""Single-input pole placement by Ackermann's formula (thesis 3.4–3.7).

The source's feedback v = u + Kᵀx turns ẋ = A x + B u into ẋ = Ã x + B v with Ã = A − B Kᵀ;
K is chosen so that Ã has the characteristic polynomial of the target's α. The polynomial is
given by its coefficients rather than by its roots, so repeated and complex poles need no
special treatment (Ackermann's formula, K = e_nᵀ C⁻¹ p(A), only uses p(A)).
"""
from __future__ import annotations

import numpy as np

from pipeline.errors import MappingError
from pipeline.mapping.controllability import check_single_input_pair, controllability_matrix

#: Largest accepted scaled coefficient error (``polynomial_mismatch``) after placement.
PLACEMENT_TOLERANCE = 1e-8


def characteristic_polynomial(M: np.ndarray) -> np.ndarray:
    """Coefficients (n + 1,) of det(sI − M), highest power first (monic), real for a real M."""
    M = np.asarray(M)
    coefficients = np.poly(M)
    return np.real(coefficients) if not np.iscomplexobj(M) else coefficients


def polynomial_scale(coefficients: np.ndarray) -> float:
    """ρ = max_i |c_i / c_0|^{1/i}: the size of the roots (it bounds them within a factor 2)."""
    c = np.asarray(coefficients, dtype=complex) / coefficients[0]
    powers = [abs(c[i]) ** (1.0 / i) for i in range(1, len(c))]
    rho = max(powers, default=0.0)
    return float(rho) if rho > 0.0 else 1.0


def polynomial_mismatch(found: np.ndarray, wanted: np.ndarray) -> float:
    """Relative coefficient error of two monic polynomials of degree n, independent of units.

    Both are rescaled by s → ρ s with ρ = ``polynomial_scale(wanted)`` (coefficient i divided by
    ρ^i), which makes the coefficients of a polynomial with roots of size ρ of order one; the
    result is max_i |f̃_i − w̃_i| / max_i |w̃_i|."""
    f = np.asarray(found, dtype=complex) / found[0]
    w = np.asarray(wanted, dtype=complex) / wanted[0]
    rho = polynomial_scale(w)
    weights = rho ** -np.arange(len(w), dtype=float)
    return float(np.max(np.abs((f - w) * weights)) / np.max(np.abs(w * weights)))


def place_poles_single_input(A, B, target_char_poly) -> np.ndarray:
    """K (n,) with det(sI − (A − B Kᵀ)) = ``target_char_poly`` (coefficients, highest first).

    Ackermann: K = e_nᵀ C⁻¹ p(A), C = [B, AB, …, A^{n−1}B]. The columns of C are scaled to unit
    norm before solving (their sizes grow like |λ|^k). The result is verified: MappingError if
    the closed-loop polynomial differs from the target by more than ``PLACEMENT_TOLERANCE``
    (``polynomial_mismatch``)."""
    A, b = check_single_input_pair(A, B, "source")
    n = A.shape[0]
    p = np.asarray(target_char_poly)
    if p.shape != (n + 1,) or not np.all(np.isfinite(p)) or p[0] == 0:
        raise MappingError(
            f"target characteristic polynomial has shape {p.shape} (leading coefficient "
            f"{p.flat[0] if p.size else 'none'}): a system with {n} states needs {n + 1} finite "
            "coefficients with a non-zero leading one",
            {"coefficients": p.tolist(), "states": n})
    if np.iscomplexobj(p):
        if np.max(np.abs(p.imag)) > 1e-12 * np.max(np.abs(p)):
            raise MappingError("target characteristic polynomial has complex coefficients: "
                               "a real gain cannot place non-conjugate poles",
                               {"coefficients": p.tolist()})
        p = p.real
    p = p.astype(float) / p[0]
    p_of_A = np.zeros((n, n))
    for c in p:  # Horner: p(A) = (((A + c1 I) A + c2 I) A + …)
        p_of_A = p_of_A @ A + c * np.eye(n)
    C = controllability_matrix(A, b)
    column_norms = np.linalg.norm(C, axis=0)
    # e_nᵀ C⁻¹ = e_nᵀ S⁻¹ (C S⁻¹)⁻¹ with S = diag(column norms); solve with the scaled matrix.
    e_n = np.zeros(n)
    e_n[-1] = 1.0 / column_norms[-1]
    w = np.linalg.solve((C / column_norms).T, e_n)
    K = w @ p_of_A
    found = characteristic_polynomial(A - np.outer(b, K))
    error = polynomial_mismatch(found, p)
    if not error <= PLACEMENT_TOLERANCE:
        raise MappingError(
            f"pole placement missed the target polynomial: scaled coefficient error {error:.3g} > "
            f"{PLACEMENT_TOLERANCE:g} (controllability matrix condition {np.linalg.cond(C):.3g})",
            {"K": K.tolist(), "found": found.tolist(), "wanted": p.tolist(), "error": error,
             "controllability_condition": float(np.linalg.cond(C))})
    return K
