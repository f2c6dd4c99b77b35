"""The polynomial state-space map ξ = T(x) = Θ_T φ(x̂), x̂ = T_x x (thesis eqs. 4.8–4.14).

x (d,) is the human state — on the tap dancer (θ1, θ2, θ̇1, θ̇2), in general the motion's reference
coordinates and their rates — and ξ = Θ_T φ(x) the robot's state (``thesis_ch4`` maps onto the
core robot's whole (q, v)). The features are

    φ(x) = [1, xᵀ, (x̂²)ᵀ, …, (x̂^ℓ)ᵀ]ᵀ                                     (4.10)

with x̂^d every monomial of total degree d of the reduced state x̂ (the ordering of
``pipeline.polynomials.monomial_exponents``). The linear term keeps the *full* state x, the
powers use the reduced one (the thesis' reason: reducing every term loses the motion along the
dropped directions). T_x = Q1ᵀ from the SVD X = [Q1 Q2] diag(S1, S2) [V1 V2]ᵀ of the human's
state samples, X (d, N) taken as it is — no mean removal, no scaling (4.11–4.14).

Θ_T (m, P) holds the coefficients of an m-dimensional image; for m = d, Θ_T0 = [0 I 0 …] (4.33) is
the identity map T(x) = x.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.polynomials import monomial_exponents

def reduction_from_samples(samples: np.ndarray, rank: int) -> tuple[np.ndarray, np.ndarray]:
    """(T_x (rank, d), singular values (d,)) from the SVD of the state samples ``samples`` (N, d)
    (rows are states; the thesis' X is its transpose). T_x = Q1ᵀ, the first ``rank`` left singular
    vectors of X; each row's sign is fixed so that its largest entry is positive (the SVD's sign is
    arbitrary, and a deterministic map is easier to compare)."""
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2 or x.shape[1] < 1 or x.shape[0] < x.shape[1]:
        raise InputError(f"state samples of shape {x.shape}: expected (N, d) with N ≥ d ≥ 1")
    if not np.all(np.isfinite(x)):
        raise InputError("state samples contain NaN or inf", field="samples")
    nx = x.shape[1]
    if not 1 <= rank <= nx:
        raise InputError(f"reduced dimension {rank}: must be in 1..{nx} (the state's dimension)")
    q, sigma, _ = np.linalg.svd(x.T, full_matrices=False)  # X = Q S Vᵀ, X (d, N)
    tx = q[:, :rank].T.copy()
    sign = np.sign(tx[np.arange(rank), np.argmax(np.abs(tx), axis=1)])
    return tx * sign[:, None], sigma


@dataclass(frozen=True)
class StateMap:
    """The feature map φ of (4.10) and the map T(x) = Θ_T φ(x) for coefficients Θ_T (4, P).

    Attributes:
        reduction: T_x (r, d), x̂ = T_x x.
        order: ℓ, the highest power of x̂.
        exponents: (Q, r) exponents of the monomials of x̂ of degree 2..ℓ, in feature order.
        singular_values: (d,) singular values of the human state samples (how much the reduction drops).
    Features: index 0 the constant, 1..d the full state x, d + 1.. the monomials of ``exponents``.
    """

    reduction: np.ndarray
    order: int
    exponents: np.ndarray
    singular_values: np.ndarray

    @property
    def dimension(self) -> int:
        """d, the human state's dimension."""
        return int(self.reduction.shape[1])

    @property
    def n_features(self) -> int:
        """P = 1 + d + Q."""
        return 1 + self.dimension + int(self.exponents.shape[0])

    def _powers(self, xh: np.ndarray) -> np.ndarray:
        """(n, Q) monomials of x̂ (n, r)."""
        return np.prod(xh[:, None, :] ** self.exponents[None, :, :], axis=2)

    def features(self, x: np.ndarray) -> np.ndarray:
        """φ(x) for states x (n, d): (n, P)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        xh = x @ self.reduction.T
        return np.hstack([np.ones((x.shape[0], 1)), x, self._powers(xh)])

    def feature_jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂φ/∂x at states x (n, d): (n, P, d) — zero for the constant, I for the linear term,
        ∂(x̂^e)/∂x̂ · T_x for the powers."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        n, r = x.shape[0], self.reduction.shape[0]
        xh = x @ self.reduction.T
        e = self.exponents
        dmono = np.zeros((n, e.shape[0], r))  # ∂ monomial / ∂ x̂_i
        for i in range(r):
            ei = e.copy()
            ei[:, i] = np.maximum(ei[:, i] - 1, 0)
            dmono[:, :, i] = e[None, :, i] * np.prod(xh[:, None, :] ** ei[None, :, :], axis=2)
        nx = self.dimension
        out = np.zeros((n, self.n_features, nx))
        out[:, 1:1 + nx, :] = np.eye(nx)
        out[:, 1 + nx:, :] = dmono @ self.reduction
        return out

    def feature_rate(self, x: np.ndarray, x_dot: np.ndarray) -> np.ndarray:
        """(∂φ/∂x) ẋ along a flow: (n, P) — the time derivative of φ(x(t))."""
        return np.einsum("npj,nj->np", self.feature_jacobian(x), np.atleast_2d(x_dot))

    def identity_coefficients(self) -> np.ndarray:
        """Θ_T0 = [0 I 0 …] (d, P) (eq. 4.33): T(x) = x."""
        nx = self.dimension
        theta = np.zeros((nx, self.n_features))
        theta[:, 1:1 + nx] = np.eye(nx)
        return theta

    def apply(self, coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
        """ξ = T(x) = Θ_T φ(x): (n, m) for states x (n, d) and Θ_T (m, P)."""
        return self.features(x) @ np.asarray(coefficients).T

    def jacobian(self, coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
        """∂T/∂x = Θ_T ∂φ/∂x: (n, m, d)."""
        return np.einsum("ip,npj->nij", np.asarray(coefficients), self.feature_jacobian(x))


def state_map(samples: np.ndarray, order: int = 5, rank: int = 2) -> StateMap:
    """The map of (4.8–4.14) for the human state samples ``samples`` (N, d): powers 2..``order``
    of the ``rank``-dimensional reduced state."""
    if order < 1:
        raise InputError(f"polynomial order {order}: must be ≥ 1")
    tx, sigma = reduction_from_samples(samples, rank)
    e = monomial_exponents(rank, order)
    return StateMap(reduction=tx, order=int(order), exponents=e[e.sum(axis=1) >= 2],
                    singular_values=sigma)
