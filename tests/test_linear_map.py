"""Claims about the linear state-space map of thesis ch. 3.2: ξ = T x with T Ã = α T and T B = β,
Ã = A − B Kᵀ pole-placed onto α's eigenvalues; T is unique, real, and fixed by T B = β."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import MappingError
from pipeline.mapping.controllability import RANK_TOLERANCE, controllability_matrix
from pipeline.mapping.linear_map import linear_map
from pipeline.mapping.pole_placement import characteristic_polynomial

RESIDUAL_TOLERANCE = 1e-9  # the target for the linear T's equations


def second_order_system(M: np.ndarray, K_stiff: np.ndarray, D: np.ndarray, force_on: np.ndarray):
    """(A, B) of M q̈ + D q̇ + K q = f u with state x = (q, q̇)."""
    M_inv = np.linalg.inv(M)
    m = M.shape[0]
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-M_inv @ K_stiff, -M_inv @ D]])
    B = np.concatenate([np.zeros(m), M_inv @ force_on])
    return A, B


def cart_pendulum(pole_half_length_m: float = 0.25, cart_mass_kg: float = 1.0,
                  pole_mass_kg: float = 0.1, cart_damping_ns_m: float = 0.1,
                  pole_damping_nms_rad: float = 0.001, g_m_s2: float = 9.81):
    """Upright cart–pendulum linearised about θ = 0, x = (y m, θ rad, ẏ m/s, θ̇ rad/s), input: the
    force on the cart (N). The pole is a rod of length 2ℓ with its centre of mass at ℓ; gravity gives
    the negative stiffness m g ℓ on θ, so the open loop is unstable."""
    m, ell = pole_mass_kg, pole_half_length_m
    inertia = m * (2 * ell) ** 2 / 12
    M = np.array([[cart_mass_kg + m, m * ell], [m * ell, inertia + m * ell ** 2]])
    K_stiff = np.array([[0.0, 0.0], [0.0, -m * g_m_s2 * ell]])
    D = np.diag([cart_damping_ns_m, pole_damping_nms_rad])
    return second_order_system(M, K_stiff, D, np.array([1.0, 0.0]))


def two_mass_chain(m1_kg=1.0, m2_kg=1.0, k1_n_m=20.0, k2_n_m=10.0, c1_ns_m=0.2, c2_ns_m=0.2):
    """Wall–k1,c1–mass 1–k2,c2–mass 2, force on mass 2, x = (y1, y2, ẏ1, ẏ2) (thesis A.8–A.10):
    lightly damped, two complex eigenvalue pairs."""
    M = np.diag([m1_kg, m2_kg])
    K_stiff = np.array([[k1_n_m + k2_n_m, -k2_n_m], [-k2_n_m, k2_n_m]])
    D = np.array([[c1_ns_m + c2_ns_m, -c2_ns_m], [-c2_ns_m, c2_ns_m]])
    return second_order_system(M, K_stiff, D, np.array([0.0, 1.0]))


def companion(char_poly: np.ndarray):
    """Controllable canonical form (α, β = e_n) with the given monic characteristic polynomial."""
    n = len(char_poly) - 1
    alpha = np.zeros((n, n))
    alpha[:-1, 1:] = np.eye(n - 1)
    alpha[-1, :] = -np.asarray(char_poly[1:], dtype=float)[::-1]
    beta = np.zeros(n)
    beta[-1] = 1.0
    return alpha, beta


def jordan_target(split: float):
    """A target with eigenvalues −1 ∓ split, −2, −3 that is not in companion form; split = 0 gives a
    2×2 Jordan block at −1 (no eigenbasis)."""
    alpha = np.array([[-1.0 - split, 1.0, 0.0, 0.0],
                      [0.0, -1.0 + split, 0.0, 0.0],
                      [0.0, 0.0, -2.0, 0.0],
                      [0.0, 0.0, 0.0, -3.0]])
    return alpha, np.ones(4)


def random_controllable_pair(rng: np.random.Generator, n: int):
    A, B = rng.normal(size=(n, n)), rng.normal(size=n)
    assert np.linalg.cond(controllability_matrix(A, B)) < 1e8
    return A, B


def closed_loop(A, B, K):
    return A - np.outer(B, K)


def assert_map_equations_hold(lm, A, B, alpha, beta):
    """T Ã = α T and T B = β recomputed here, to the issue's tolerance, and as the map reports."""
    A_cl = closed_loop(A, B, lm.K)
    similarity = np.max(np.abs(lm.T @ A_cl - alpha @ lm.T))
    input_ = np.max(np.abs(lm.T @ B - beta))
    assert similarity <= RESIDUAL_TOLERANCE and input_ <= RESIDUAL_TOLERANCE
    assert lm.similarity_residual == pytest.approx(similarity, abs=1e-15)
    assert lm.input_residual == pytest.approx(input_, abs=1e-15)
    assert lm.relative_similarity_residual <= 1e-13
    assert np.allclose(lm.T @ lm.T_inv, np.eye(len(B)), atol=1e-12)


def sorted_eigenvalues(M):
    return np.sort_complex(np.linalg.eigvals(M))


# --- the map of a system onto itself ----------------------------------------------------------------

def test_a_system_mapped_onto_itself_gives_the_identity_and_no_feedback():
    A, B = cart_pendulum()
    lm = linear_map(A, B, A, B)
    assert np.max(np.abs(lm.T - np.eye(4))) <= 1e-10
    assert np.max(np.abs(lm.K)) <= 1e-10
    assert lm.route == "eigenvectors"
    assert_map_equations_hold(lm, A, B, A, B)


# --- a known answer: α = S A S⁻¹, β = S B ----------------------------------------------------------

@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_a_similar_target_is_recovered_exactly_with_zero_gain(n):
    rng = np.random.default_rng(100 + n)
    A, B = random_controllable_pair(rng, n)
    S = rng.normal(size=(n, n))
    alpha, beta = S @ A @ np.linalg.inv(S), S @ B
    lm = linear_map(A, B, alpha, beta)
    assert np.max(np.abs(lm.K)) <= 1e-10 * max(1.0, np.max(np.abs(A)))
    assert np.max(np.abs(lm.T - S)) <= 1e-10 * np.max(np.abs(S))
    assert_map_equations_hold(lm, A, B, alpha, beta)


@pytest.mark.parametrize("n", [2, 3, 4, 6])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_different_open_loop_poles_are_moved_onto_the_targets_and_the_map_equations_hold(n, seed):
    rng = np.random.default_rng(1000 * n + seed)
    A, B = random_controllable_pair(rng, n)
    alpha, beta = random_controllable_pair(rng, n)
    assert np.max(np.abs(sorted_eigenvalues(A) - sorted_eigenvalues(alpha))) > 0.1
    lm = linear_map(A, B, alpha, beta)
    eig_closed, eig_target = sorted_eigenvalues(closed_loop(A, B, lm.K)), sorted_eigenvalues(alpha)
    assert np.max(np.abs(eig_closed - eig_target)) <= 1e-9 * np.max(np.abs(eig_target))
    assert lm.characteristic_polynomial_error <= 1e-12
    assert_map_equations_hold(lm, A, B, alpha, beta)


def test_the_mapped_input_makes_the_target_move_as_the_image_of_the_source():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    lm = linear_map(A, B, alpha, beta)
    rng = np.random.default_rng(7)
    x, u = rng.normal(size=(5, 4)), rng.normal(size=5)
    xi = lm.map_state(x)
    source_velocity_mapped = (x @ A.T + np.outer(u, B)) @ lm.T.T
    target_velocity = xi @ alpha.T + np.outer(lm.mapped_input(u, xi), beta)
    assert np.max(np.abs(source_velocity_mapped - target_velocity)) <= 1e-12
    assert np.max(np.abs(lm.unmap_state(xi) - x)) <= 1e-12
    assert np.max(np.abs(lm.unmapped_input(lm.mapped_input(u, xi), x) - u)) <= 1e-12


# --- the scaling rule of eq. 3.22 -------------------------------------------------------------------

def test_scaling_the_target_input_by_c_scales_the_map_by_c_and_leaves_the_gain():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    lm = linear_map(A, B, alpha, beta)
    lm_scaled = linear_map(A, B, alpha, -3.5 * beta)
    assert np.max(np.abs(lm_scaled.T - (-3.5) * lm.T)) <= 1e-12 * np.max(np.abs(lm_scaled.T))
    assert np.max(np.abs(lm_scaled.K - lm.K)) == 0.0
    assert lm_scaled.input_residual <= 1e-12


def test_the_eigenvector_scaling_d_is_target_modes_over_source_modes_and_T_is_free_of_the_eigenvector_norms():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    lm = linear_map(A, B, alpha, beta)
    assert lm.route == "eigenvectors"
    lam, T2 = np.linalg.eig(alpha)
    assert np.max(np.abs(lam - lm.eigenvalues)) == 0.0
    lam_source, T1 = np.linalg.eig(closed_loop(A, B, lm.K))
    order = [int(np.argmin(np.abs(lam_source - value))) for value in lam]
    lam_source, T1 = lam_source[order], T1[:, order]
    assert np.max(np.abs(lam_source - lam)) <= 1e-12 * np.max(np.abs(lam))
    d = np.linalg.solve(T2, beta) / np.linalg.solve(T1, B)
    assert np.max(np.abs(d - lm.scaling)) <= 1e-12 * np.max(np.abs(d))
    # Rescaling the eigenvectors by arbitrary complex factors changes d but not T = T2 D T1⁻¹.
    rng = np.random.default_rng(3)
    f1, f2 = (rng.normal(size=4) + 1j * rng.normal(size=4) for _ in range(2))
    T1s, T2s = T1 * f1, T2 * f2
    ds = np.linalg.solve(T2s, beta) / np.linalg.solve(T1s, B)
    assert np.max(np.abs(ds - d)) > 0.1 * np.max(np.abs(d))
    T_rebuilt = (T2s * ds) @ np.linalg.inv(T1s)
    assert np.max(np.abs(T_rebuilt - lm.T)) <= 1e-12 * np.max(np.abs(lm.T))


# --- complex eigenvalues: an unstable pendulum onto a lightly damped spring chain -------------------

def test_a_cart_pendulum_maps_onto_the_two_mass_chain_with_a_real_map():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    assert np.max(np.linalg.eigvals(A).real) > 5.0  # the upright pendulum: λ ≈ +5.55 1/s
    assert np.sum(np.abs(np.linalg.eigvals(alpha).imag) > 1.0) == 4  # two lightly damped pairs
    lm = linear_map(A, B, alpha, beta)
    assert lm.route == "eigenvectors"
    assert lm.T.dtype == np.float64
    # The scaling comes in conjugate pairs exactly where the eigenvalues do, which keeps T real.
    for i, value in enumerate(lm.eigenvalues):
        partner = int(np.argmin(np.abs(lm.eigenvalues - np.conj(value))))
        assert abs(lm.scaling[partner] - np.conj(lm.scaling[i])) <= 1e-12 * np.max(np.abs(lm.scaling))
    eig_closed = sorted_eigenvalues(closed_loop(A, B, lm.K))
    assert np.max(np.abs(eig_closed - sorted_eigenvalues(alpha))) <= 1e-12
    assert_map_equations_hold(lm, A, B, alpha, beta)
    assert lm.condition_number == pytest.approx(17.17, abs=0.01)


def test_a_short_pendulum_maps_onto_a_long_one_with_a_well_conditioned_map():
    A, B = cart_pendulum(pole_half_length_m=0.25)
    alpha, beta = cart_pendulum(pole_half_length_m=0.5)
    lm = linear_map(A, B, alpha, beta)
    assert lm.route == "eigenvectors"
    assert_map_equations_hold(lm, A, B, alpha, beta)
    assert lm.condition_number == pytest.approx(1.408, abs=0.001)
    assert abs(lm.K[0]) <= 1e-12  # both carts are free (eigenvalue 0): the cart position needs no gain


# --- repeated eigenvalues: Jordan blocks, the controllability route ---------------------------------

def test_a_companion_target_with_a_double_eigenvalue_takes_the_controllability_route():
    A, B = cart_pendulum()
    alpha, beta = companion(np.poly([-1.0, -1.0, -2.0, -3.0]))
    lm = linear_map(A, B, alpha, beta)
    assert lm.route == "controllability"
    assert np.all(np.isnan(lm.scaling))
    assert lm.eigenvalue_separation < 1e-6
    assert_map_equations_hold(lm, A, B, alpha, beta)
    # Splitting the double root by ±δ changes the polynomial by δ² only, and a companion target's
    # map T = [q; qA; qA²; qA³], q = e_nᵀ C_A⁻¹, does not depend on the coefficients at all.
    split = linear_map(A, B, *companion(np.poly([-1.0 - 1e-4, -1.0 + 1e-4, -2.0, -3.0])))
    assert split.route == "eigenvectors"
    assert np.max(np.abs(split.T - lm.T)) <= 1e-12 * np.max(np.abs(lm.T))


@pytest.mark.parametrize("delta", [1e-4, 1e-5])
def test_a_jordan_block_target_gives_the_limit_of_the_nearby_distinct_eigenvalue_maps(delta):
    A, B = cart_pendulum()
    lm = linear_map(A, B, *jordan_target(0.0))
    assert lm.route == "controllability"
    assert_map_equations_hold(lm, A, B, *jordan_target(0.0))
    near = linear_map(A, B, *jordan_target(delta))
    assert near.route == "eigenvectors"
    assert_map_equations_hold(near, A, B, *jordan_target(delta))
    # T moves linearly with the split, ≈ 0.164 δ relative: it is continuous across the Jordan block.
    change = np.max(np.abs(near.T - lm.T)) / np.max(np.abs(lm.T))
    assert 0.1 * delta <= change <= 0.2 * delta


def test_a_triple_eigenvalue_in_six_states_is_mapped_to_rounding_level():
    rng = np.random.default_rng(11)
    A, B = random_controllable_pair(rng, 6)
    alpha, beta = companion(np.poly([-1.0, -1.0, -1.0, -2.0, -2.0, -3.0]))
    lm = linear_map(A, B, alpha, beta)
    assert lm.route == "controllability"
    assert characteristic_polynomial(closed_loop(A, B, lm.K)) == pytest.approx(np.poly(alpha), abs=1e-10)
    assert_map_equations_hold(lm, A, B, alpha, beta)


# --- refusals ---------------------------------------------------------------------------------------

def test_an_uncontrollable_source_is_refused_with_its_rank_and_singular_values():
    A = np.diag([-1.0, -2.0, -3.0, -4.0])
    B = np.array([1.0, 1.0, 0.0, 1.0])  # the mode at −3 gets no input
    alpha, beta = two_mass_chain()
    with pytest.raises(MappingError, match=r"source system is not controllable.*rank 3 of 4") as err:
        linear_map(A, B, alpha, beta)
    details = err.value.details
    assert details["system"] == "source" and details["rank"] == 3 and details["states"] == 4
    assert min(details["scaled_singular_values"]) <= RANK_TOLERANCE * max(details["scaled_singular_values"])
    assert len(details["singular_values"]) == 4


def test_an_uncontrollable_target_is_refused_and_named():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    alpha = alpha.copy()
    alpha[0, :], alpha[:, 0] = 0.0, 0.0
    alpha[0, 0] = -5.0  # y1 decoupled from everything, and the input does not reach it
    with pytest.raises(MappingError, match=r"target system is not controllable.*rank 3 of 4") as err:
        linear_map(A, B, alpha, beta)
    assert err.value.details["system"] == "target" and err.value.details["rank"] == 3


def test_mismatched_dimensions_are_refused_with_both_dimensions():
    A, B = cart_pendulum()
    alpha, beta = companion(np.poly([-1.0, -2.0, -3.0]))
    with pytest.raises(MappingError, match="source has 4 states, target has 3") as err:
        linear_map(A, B, alpha, beta)
    assert err.value.details == {"source_states": 4, "target_states": 3}


def test_two_input_columns_are_refused():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    with pytest.raises(MappingError, match="source input matrix has 2 columns") as err:
        linear_map(A, np.column_stack([B, B]), alpha, beta)
    assert err.value.details["inputs"] == 2
    with pytest.raises(MappingError, match=r"target input matrix has shape \(3,\): with 4 states"):
        linear_map(A, B, alpha, beta[:3])


def test_non_finite_and_non_square_systems_are_refused():
    A, B = cart_pendulum()
    alpha, beta = two_mass_chain()
    bad = alpha.copy()
    bad[2, 1] = np.nan
    with pytest.raises(MappingError, match=r"target system has non-finite entries: A at \[\(2, 1\)\]"):
        linear_map(A, B, bad, beta)
    with pytest.raises(MappingError, match=r"source state matrix has shape \(4, 3\)"):
        linear_map(A[:, :3], B, alpha, beta)
