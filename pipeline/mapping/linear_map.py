"""The linear map ξ = T x between two controllable single-input systems (thesis ch. 3.2).

Source ẋ = A x + B u, target ξ̇ = α ξ + β μ, both with n states. Pole placement on the source
(v = u + Kᵀx, Ã = A − B Kᵀ, eqs. 3.4–3.7) gives Ã the eigenvalues of α; the map then satisfies

    T Ã = α T,   T B = β                                         (3.9–3.10)

so that T(Ã x + B v) = α (T x) + β v: the target driven by μ = v moves as the image of the source.
T is unique. Two equivalent routes compute it:

* "eigenvectors" (distinct eigenvalues): Ã = T1 Λ T1⁻¹, α = T2 Λ T2⁻¹ with the eigenvalues
  matched one-to-one, T = T2 D T1⁻¹ (3.22), where the free eigenvector scaling D = diag(d) is
  fixed by T B = β: d_i = (T2⁻¹β)_i / (T1⁻¹B)_i. Controllability makes every (T1⁻¹B)_i ≠ 0.
* "controllability" (repeated or nearly repeated eigenvalues, where a single-input system has a
  Jordan block and no eigenbasis): T = C_α C_Ã⁻¹ with C_Ã = [B, ÃB, …], C_α = [β, αβ, …]; by
  Cayley–Hamilton this is the same T since Ã and α share their characteristic polynomial.

Either T is then polished by least-squares Newton steps on the linear equations above (Kronecker
form: n² unknowns, n² + n equations), which brings the residuals to rounding level.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from pipeline.errors import MappingError
from pipeline.mapping.controllability import (as_single_input_pair, check_single_input_pair,
                                              controllability_matrix)
from pipeline.mapping.pole_placement import (characteristic_polynomial, place_poles_single_input,
                                             polynomial_mismatch)

#: T is real when max |Im T| ≤ this × max |T| (it must be, up to rounding, for real systems).
IMAGINARY_TOLERANCE = 1e-9
#: Matched eigenvalues of Ã and α may differ by at most this × their scale (else placement failed).
MATCH_TOLERANCE = 1e-6
#: Newton refinements of T; stops earlier once a step no longer lowers the residual.
REFINEMENT_STEPS = 3


@dataclass(frozen=True)
class LinearMap:
    """ξ = T x between a source (A, B) and a target (α, β) (thesis 3.3–3.22).

    Fields (n states):
        T, T_inv: (n, n) the map and its inverse, x = T⁻¹ ξ.
        K: (n,) source pole-placement gain, Ã = A − B Kᵀ, v = u + Kᵀx (3.4–3.7).
        eigenvalues: (n,) complex eigenvalues of α (= of Ã), in the order the map used.
        scaling: (n,) complex d_i of eq. 3.22 in that order (NaN on the controllability route).
        route: "eigenvectors" or "controllability" (see the module doc).
        eigenvalue_separation: min_{i≠j} |λ_i − λ_j| / max |λ|, the smaller of its values for
            α and for Ã; the eigenvector route is used when it exceeds ``repeated_tolerance``.
        characteristic_polynomial_error: scaled coefficient error between det(sI − Ã) and
            det(sI − α) after pole placement (``pole_placement.polynomial_mismatch``).
        similarity_residual: max |T Ã − α T| (absolute, in the units of α T).
        relative_similarity_residual: ‖T Ã − α T‖_F / (‖α‖_F ‖T‖_F).
        input_residual: max |T B − β| (absolute, in the units of β).
    """

    T: np.ndarray
    T_inv: np.ndarray
    K: np.ndarray
    eigenvalues: np.ndarray
    scaling: np.ndarray
    route: str
    eigenvalue_separation: float
    characteristic_polynomial_error: float
    similarity_residual: float
    relative_similarity_residual: float
    input_residual: float

    @property
    def condition_number(self) -> float:
        """2-norm condition number of T: how much the map stretches some directions over others."""
        return float(np.linalg.cond(self.T))

    def map_state(self, x) -> np.ndarray:
        """ξ = T x for source states x of shape (..., n)."""
        return np.asarray(x, dtype=float) @ self.T.T

    def unmap_state(self, xi) -> np.ndarray:
        """x = T⁻¹ ξ for target states ξ of shape (..., n)."""
        return np.asarray(xi, dtype=float) @ self.T_inv.T

    def mapped_input(self, u_source, xi) -> np.ndarray:
        """Target input μ = v = u + Kᵀx, x = T⁻¹ξ, that makes the target at ξ move as the image of
        the source at x driven by u: T(A x + B u) = α ξ + β μ. u (...) and ξ (..., n) broadcast."""
        return np.asarray(u_source, dtype=float) + self.unmap_state(xi) @ self.K

    def unmapped_input(self, mu_target, x) -> np.ndarray:
        """Source input u = μ − Kᵀx that reproduces the target input μ at source state x (..., n)."""
        return np.asarray(mu_target, dtype=float) - np.asarray(x, dtype=float) @ self.K


def _relative_separation(eigenvalues: np.ndarray) -> float:
    """min_{i≠j} |λ_i − λ_j| / max |λ| (inf for n = 1, 0 when every eigenvalue is zero)."""
    n = eigenvalues.size
    if n < 2:
        return float("inf")
    scale = float(np.max(np.abs(eigenvalues)))
    if scale == 0.0:
        return 0.0
    gaps = np.abs(eigenvalues[:, None] - eigenvalues[None, :])[~np.eye(n, dtype=bool)]
    return float(np.min(gaps) / scale)


def _match_eigenvalues(target: np.ndarray, source: np.ndarray) -> np.ndarray:
    """Permutation p with source[p[i]] ≈ target[i], conjugate pairs matched to conjugate pairs.

    The assignment (linear_sum_assignment on |λ_i − λ'_j|) is solved over the eigenvalues with
    Im ≥ 0 only; each one with Im > 0 then takes its partner's conjugate along, so the pairs stay
    consistent by construction. (LAPACK returns real eigenvalues of a real matrix with Im exactly 0
    and complex ones in exactly conjugate pairs.)"""
    upper_t, upper_s = np.flatnonzero(target.imag >= 0), np.flatnonzero(source.imag >= 0)
    if upper_t.size != upper_s.size or np.sum(target.imag == 0) != np.sum(source.imag == 0):
        raise MappingError(
            "eigenvalues of the pole-placed source and of the target do not pair up: "
            f"{np.sum(target.imag == 0)} vs {np.sum(source.imag == 0)} real ones (nearly repeated "
            "eigenvalues split into complex pairs under rounding: a larger repeated_tolerance sends "
            "them to the controllability route)",
            {"target_eigenvalues": target.tolist(), "source_eigenvalues": source.tolist()})
    cost = np.abs(target[upper_t][:, None] - source[upper_s][None, :])
    # A real eigenvalue must not be matched to a complex one (or vice versa).
    mixed = (target[upper_t].imag[:, None] == 0) != (source[upper_s].imag[None, :] == 0)
    cost = np.where(mixed, cost + 1e3 * (1.0 + cost.max()), cost)
    rows, cols = linear_sum_assignment(cost)
    perm = np.full(target.size, -1)
    for r, c in zip(rows, cols):
        i, j = upper_t[r], upper_s[c]
        perm[i] = j
        if target[i].imag > 0:
            i_conj = int(np.argmin(np.abs(target - np.conj(target[i]))))
            j_conj = int(np.argmin(np.abs(source - np.conj(source[j]))))
            perm[i_conj] = j_conj
    if np.any(perm < 0) or np.unique(perm).size != perm.size:
        raise MappingError("eigenvalue matching is not one-to-one",
                           {"target_eigenvalues": target.tolist(), "source_eigenvalues": source.tolist(),
                            "permutation": perm.tolist()})
    return perm


def _eigenvector_route(A_cl: np.ndarray, b: np.ndarray, alpha: np.ndarray, beta: np.ndarray):
    """(T complex, eigenvalues of α, d) from the eigendecompositions of Ã and α (eq. 3.22)."""
    lam_t, T2 = np.linalg.eig(alpha)
    lam_s, T1 = np.linalg.eig(A_cl)
    lam_t, lam_s = lam_t.astype(complex), lam_s.astype(complex)
    perm = _match_eigenvalues(lam_t, lam_s)
    lam_s, T1 = lam_s[perm], T1[:, perm]
    scale = max(float(np.max(np.abs(lam_t))), np.finfo(float).tiny)
    mismatch = float(np.max(np.abs(lam_t - lam_s)) / scale)
    if mismatch > MATCH_TOLERANCE:
        raise MappingError(
            f"matched eigenvalues of Ã = A − B Kᵀ and α differ by {mismatch:.3g} × their scale "
            f"(> {MATCH_TOLERANCE:g}): pole placement did not reach the target",
            {"target_eigenvalues": lam_t.tolist(), "source_eigenvalues": lam_s.tolist()})
    source_modes = np.linalg.solve(T1, b.astype(complex))      # T1⁻¹ B
    target_modes = np.linalg.solve(T2, beta.astype(complex))   # T2⁻¹ β
    d = target_modes / source_modes
    T = (T2 * d) @ np.linalg.inv(T1)
    return T, lam_t, d


def _controllability_route(A_cl: np.ndarray, b: np.ndarray, alpha: np.ndarray, beta: np.ndarray):
    """T = C_α C_Ã⁻¹, solved as C_Ãᵀ Tᵀ = C_αᵀ with C_Ã's columns scaled to unit norm."""
    C_src, C_tgt = controllability_matrix(A_cl, b), controllability_matrix(alpha, beta)
    norms = np.linalg.norm(C_src, axis=0)
    # T = C_α S⁻¹ (C_Ã S⁻¹)⁻¹ with S = diag(column norms of C_Ã).
    return np.linalg.solve((C_src / norms).T, (C_tgt / norms).T).T


def _residuals(T: np.ndarray, A_cl: np.ndarray, b: np.ndarray, alpha: np.ndarray, beta: np.ndarray):
    """(T Ã − α T, T B − β)."""
    return T @ A_cl - alpha @ T, T @ b - beta


def _refine(T: np.ndarray, A_cl: np.ndarray, b: np.ndarray, alpha: np.ndarray, beta: np.ndarray):
    """T after least-squares Newton steps on [T Ã − α T = 0, T B = β] (row-major vec(T)).

    vec(T Ã) = (I ⊗ Ãᵀ) vec T, vec(α T) = (α ⊗ I) vec T, T B = (I ⊗ Bᵀ) vec T. The two blocks are
    weighted by 1/(‖Ã‖_F + ‖α‖_F) and 1/‖B‖ so that both are of order ‖T‖; the system is
    consistent with a unique solution, so weights change only the conditioning, not the answer."""
    n = T.shape[0]
    eye = np.eye(n)
    w_sim = 1.0 / max(np.linalg.norm(A_cl) + np.linalg.norm(alpha), np.finfo(float).tiny)
    w_in = 1.0 / max(np.linalg.norm(b), np.finfo(float).tiny)
    M = np.vstack([w_sim * (np.kron(eye, A_cl.T) - np.kron(alpha, eye)),
                   w_in * np.kron(eye, b[None, :])])

    def weighted_residual(T_):
        r_sim, r_in = _residuals(T_, A_cl, b, alpha, beta)
        return np.concatenate([w_sim * r_sim.ravel(), w_in * r_in])

    r = weighted_residual(T)
    for _ in range(REFINEMENT_STEPS):
        step, *_ = np.linalg.lstsq(M, -r, rcond=None)
        T_new = T + step.reshape(n, n)
        r_new = weighted_residual(T_new)
        if not np.linalg.norm(r_new) < np.linalg.norm(r):
            break
        T, r = T_new, r_new
    return T


def linear_map(A, B, alpha, beta, *, repeated_tolerance: float = 1e-6) -> LinearMap:
    """The map ξ = T x from the source ẋ = A x + B u to the target ξ̇ = α ξ + β μ (thesis 3.2).

    A, α: (n, n); B, β: (n,) or (n, 1); both pairs controllable. ``repeated_tolerance`` is the
    relative eigenvalue separation (see ``LinearMap.eigenvalue_separation``) below which the
    controllability route replaces the eigenvector route. MappingError on mismatched or bad
    shapes, more than one input, non-finite entries, an uncontrollable pair (its rank and
    singular values in ``details``), failed pole placement or a T that is not real."""
    A, b = as_single_input_pair(A, B, "source")
    alpha, beta = as_single_input_pair(alpha, beta, "target")
    n, n_t = A.shape[0], alpha.shape[0]
    if n != n_t:
        raise MappingError(
            f"source has {n} states, target has {n_t}: thesis assumption 1 needs equal dimensions",
            {"source_states": n, "target_states": n_t})
    A, b = check_single_input_pair(A, b, "source")
    alpha, beta = check_single_input_pair(alpha, beta, "target")

    target_poly = characteristic_polynomial(alpha)
    K = place_poles_single_input(A, b, target_poly)
    A_cl = A - np.outer(b, K)
    poly_error = polynomial_mismatch(characteristic_polynomial(A_cl), target_poly)

    lam_alpha = np.linalg.eigvals(alpha).astype(complex)
    separation = min(_relative_separation(lam_alpha),
                     _relative_separation(np.linalg.eigvals(A_cl).astype(complex)))
    if separation > repeated_tolerance:
        route = "eigenvectors"
        T_c, eigenvalues, scaling = _eigenvector_route(A_cl, b, alpha, beta)
        imaginary = float(np.max(np.abs(T_c.imag)))
        size = float(np.max(np.abs(T_c)))
        if imaginary > IMAGINARY_TOLERANCE * size:
            raise MappingError(
                f"the map T has imaginary part {imaginary:.3g} (× max|T| = {imaginary / size:.3g} > "
                f"{IMAGINARY_TOLERANCE:g}): eigenvalues were not matched as conjugate pairs",
                {"T_imag_max": imaginary, "T_abs_max": size, "eigenvalues": eigenvalues.tolist(),
                 "scaling": scaling.tolist()})
        T = T_c.real
    else:
        route = "controllability"
        T = _controllability_route(A_cl, b, alpha, beta)
        eigenvalues = lam_alpha
        scaling = np.full(n, np.nan + 0j)

    T = _refine(T, A_cl, b, alpha, beta)
    r_sim, r_in = _residuals(T, A_cl, b, alpha, beta)
    relative = float(np.linalg.norm(r_sim) / max(np.linalg.norm(alpha) * np.linalg.norm(T),
                                                  np.finfo(float).tiny))
    return LinearMap(T=T, T_inv=np.linalg.inv(T), K=K, eigenvalues=eigenvalues, scaling=scaling,
                     route=route, eigenvalue_separation=separation,
                     characteristic_polynomial_error=poly_error,
                     similarity_residual=float(np.max(np.abs(r_sim))),
                     relative_similarity_residual=relative,
                     input_residual=float(np.max(np.abs(r_in))))
