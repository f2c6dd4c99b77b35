"""A clock-free attractor field for any robot description: the pull-back law's local affine pieces,
blended by the state's distance to the reference cycle (thesis ch. 2, eqs. 2.14–2.22, in the
state of a floating-base robot with several contacts).

Around each reference point x_r,i of a linearised cycle (``core_linearise``) the pull-back law of
eq. 2.21 (``pullback``) gives u ≈ u_r,i + K_i (x − x_r,i). The field is

    h(x) = Σ_i w_i(x) (u_r,i + K_i (x − x_r,i)),   w_i ∝ exp(−(d_i² − min_k d_k²) / (2σ²)),
    d_i = ‖W (x − x_r,i)‖,   W = diag(1 / amplitude) with rates weighted ``velocity_weight``,

a function of the measured state alone: no clock, no phase variable, no memory (σ = 0: the
nearest point's piece alone). The state is (q, v) without the base's forward position, which the
dynamics on a flat floor do not depend on. The output is clipped at the motors' torque limits.

Why not the thesis' polynomial Θ φ(x) (``build``): on biped7's walk (17 state coordinates, 6
motors, the same pull-back pairs) a degree-2 fit (171 monomials, fit RMS 0.06–0.09 N·m) and a
degree-3 fit (1 140 monomials, 0.03–0.05 N·m) both fell in PyBullet within half a cycle, while
the law's own pieces, indexed by time, walked; ``benchmarks/core_field_fit.py`` measures both.
A global polynomial in 17 coordinates cannot carry six gains that change sign with the stance.

In tangent coordinates (``fit_local_field(..., tangent=…)``, ``contact_tangent``) the law of each
point is built on the reduced model, its cost the same weighted error measured in the field's
coordinates (W T_k per predicted state), and its gain mapped back, K_i = K̃_i T_iᵀ: the field
still reads the whole measured state, and is blind to the directions no floor allows.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.field.contact_tangent import TangentCycle
from pipeline.field.core_linearise import CoreLinearisedCycle
from pipeline.field.pullback import pullback_law, stack


@dataclass(frozen=True)
class LocalFieldSettings:
    """j: pull-back horizon [steps]; input_ridge: ε of eq. 2.21 [1/(N·m)²] against
    amplitude-normalised state errors; velocity_weight: the rates' weight against the positions'
    (in the law and in the distance d_i); blend_width: σ of the blend (0: nearest point)."""

    j: int = 20
    input_ridge: float = 1.0
    velocity_weight: float = 0.3
    blend_width: float = 0.3

    def __post_init__(self) -> None:
        if self.j < 1 or not self.input_ridge > 0.0 or not self.velocity_weight > 0.0 \
                or not self.blend_width >= 0.0:
            raise ValueError(f"LocalFieldSettings: j = {self.j} (≥ 1), input_ridge = {self.input_ridge} "
                             f"(> 0), velocity_weight = {self.velocity_weight} (> 0), blend_width = "
                             f"{self.blend_width} (≥ 0)")


@dataclass(frozen=True)
class LocalAffineField:
    """h(x) (module docstring). Shapes (M points, n field coordinates, m motors):

    Attributes:
        state_index: (n,) which entries of the full state (q, v) the field reads.
        reference_x: (M, n); reference_u_nm: (M, m) [N·m]; gains: (M, m, n) K_i [N·m per unit].
        weight: (n,) W's diagonal [per m, rad, m/s, rad/s].
        blend_width: σ; torque_limit_nm: (m,) the clip.
        closed_loop_multiplier: largest |eigenvalue| of the linearised cycle's monodromy with
            u = u_r + K (x − x_r) at every point (< 1: the law attracts, on the linear model) — on
            the model the law was built on (the reduced model, in tangent coordinates).
        settings: the ``LocalFieldSettings`` used.
    """

    state_index: tuple[int, ...]
    reference_x: np.ndarray
    reference_u_nm: np.ndarray
    gains: np.ndarray
    weight: np.ndarray
    blend_width: float
    torque_limit_nm: np.ndarray
    closed_loop_multiplier: float
    settings: LocalFieldSettings

    def weights(self, x: np.ndarray) -> np.ndarray:
        """(M,) the blend weights w_i at the field state x (n,), summing to 1."""
        d2 = np.sum((self.weight * (x - self.reference_x)) ** 2, axis=1)
        if self.blend_width == 0.0:
            w = (d2 == d2.min()).astype(float)
        else:
            w = np.exp(-(d2 - d2.min()) / (2.0 * self.blend_width ** 2))
        return w / w.sum()

    def __call__(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """u = h(x) [N·m] at the measured (q, v) (full coordinates), clipped at the limits."""
        x = np.concatenate([q, v])[list(self.state_index)]
        pieces = self.reference_u_nm + np.einsum("imn,in->im", self.gains, x[None] - self.reference_x)
        return np.clip(self.weights(x) @ pieces, -self.torque_limit_nm, self.torque_limit_nm)


def amplitude(x: np.ndarray) -> np.ndarray:
    """Half peak-to-peak of each column, floored at 1e-6."""
    return np.maximum(0.5 * (x.max(axis=0) - x.min(axis=0)), 1e-6)


def fit_local_field(lin: CoreLinearisedCycle, state_index: tuple[int, ...], n_positions: int,
                    torque_limit_nm: np.ndarray, settings: LocalFieldSettings,
                    tangent: TangentCycle | None = None) -> LocalAffineField:
    """The field on ``lin`` (already in the field's coordinates, ``core_linearise.without``):
    the first ``n_positions`` coordinates are positions, the rest rates. With ``tangent`` (the
    reduced model of ``lin``, ``contact_tangent.tangent_cycle``) the laws are built on it and their
    gains mapped back (module docstring)."""
    n = lin.x_ref.shape[1]
    amp = amplitude(lin.x_ref)
    weight = np.concatenate([np.ones(n_positions), np.full(n - n_positions, settings.velocity_weight)]) / amp
    gains = []
    if tangent is None:
        for i in range(lin.size):
            law = pullback_law(stack(lin, i, settings.j), weight, settings.input_ridge)
            K = law.first_gain
            gains.append(K.reshape(-1, n))
        gains = np.array(gains)
        phi = np.eye(n)
        for i in range(lin.size):
            phi = (lin.A[i] + lin.B[i] @ gains[i]) @ phi
    else:
        if tangent.size != lin.size:
            raise ValueError(f"the tangent model has {tangent.size} points, the cycle {lin.size}")
        M, T = lin.size, tangent.basis
        reduced = []
        for i in range(M):
            blocks = [weight[:, None] * T[(i + s + 1) % M] for s in range(settings.j)]
            law = pullback_law(stack(tangent, i, settings.j), blocks, settings.input_ridge)
            reduced.append(law.first_gain.reshape(-1, T[i].shape[1]))
            gains.append(reduced[-1] @ T[i].T)
        gains = np.array(gains)
        phi = np.eye(T[0].shape[1])
        for i in range(M):
            phi = (tangent.A[i] + tangent.B[i] @ reduced[i]) @ phi
    multiplier = float(np.max(np.abs(np.linalg.eigvals(phi))))
    return LocalAffineField(state_index=tuple(int(i) for i in state_index), reference_x=lin.x_ref,
                            reference_u_nm=np.asarray(lin.u_ref, float).reshape(lin.size, -1),
                            gains=gains, weight=weight, blend_width=float(settings.blend_width),
                            torque_limit_nm=np.asarray(torque_limit_nm, float),
                            closed_loop_multiplier=multiplier, settings=settings)
