"""Build the trajectory-attractor field from a reference cycle (thesis ch. 2).

1. linearise the hybrid dynamics along the cycle (``linearise``);
2. around each reference point x_r,i draw m perturbed states, seeded, in the hyperplane
   transverse to the cycle (in amplitude-normalised coordinates), σ = ``spread`` × amplitude.
   Transverse, because a state shifted *along* the cycle is on the reference, and eq. 2.21
   anchored at x_r,i would pull it back in time — a clock the field must not have;
3. for each, the j-step sequence of eq. 2.21 (``pullback``) that pulls it back, and the first
   ``pairs_per_sequence`` (state, input) pairs along its predicted path;
4. fit u = Θ φ(x) on all pairs by ridge least squares on normalised monomials (``polynomial``).
   With ``gradient_weight`` > 0 the fit also matches, at each reference point, the transverse
   part of the pull-back law's gain K_i = ∂u/∂x (exact, from the same equations): the pairs alone
   carry the gains only through their spread, and a field that misses them does not attract.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.field.linearise import LinearisedCycle, linearise_cycle
from pipeline.polynomials import monomial_exponents, ridge_fit
from pipeline.field.pullback import pullback_law, stack
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.model import RobotModel


@dataclass(frozen=True)
class FieldSettings:
    """Settings of the field fit.

    Attributes:
        m: perturbed states per reference point.
        j: horizon of eq. 2.21 [steps].
        degree: polynomial degree of φ.
        spread: perturbation σ as a fraction of each coordinate's amplitude.
        pairs_per_sequence: pairs kept along each pulled-back path (≤ j).
        input_ridge: ε of eq. 2.21, on (U − U_r) [1/(N·m)²] against normalised state errors.
        velocity_weight: weight of rate errors relative to angle errors in eq. 2.21.
        gradient_weight: weight of the gain-matching rows (0: pairs only, as the thesis).
        fit_ridge: Tikhonov weight of the polynomial fit.
        seed: perturbation seed.
        substeps: RK4 substeps per interval in the linearisation.
    """

    m: int = 10
    j: int = 60
    degree: int = 5
    spread: float = 0.1
    pairs_per_sequence: int = 20
    input_ridge: float = 10.0
    velocity_weight: float = 0.3
    gradient_weight: float = 0.3
    fit_ridge: float = 1e-9
    seed: int = 0
    substeps: int = 2


def amplitude(x: np.ndarray) -> np.ndarray:
    """Half peak-to-peak of each column, floored at 1e-6."""
    return np.maximum(0.5 * (x.max(axis=0) - x.min(axis=0)), 1e-6)


def transverse_projectors(x_ref: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(M, 4, 4) projectors onto the hyperplane normal to the cycle's tangent (normalised coords)."""
    z = x_ref / scale
    tangent = np.roll(z, -1, axis=0) - np.roll(z, 1, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    return np.eye(4)[None] - tangent[:, :, None] * tangent[:, None, :]


@dataclass(frozen=True)
class TrainingSet:
    """pairs: X (P, 4), U (P,); per reference point: gains (M, 4) of eq. 2.21's law and
    projectors (M, 4, 4) onto the transverse hyperplane."""

    X: np.ndarray
    U: np.ndarray
    gains: np.ndarray
    projectors: np.ndarray


def training_set(lin: LinearisedCycle, settings: FieldSettings,
                 progress: Callable[[int], None] | None = None) -> TrainingSet:
    """All (x, u) pairs and the reference gains (see the module docstring)."""
    rng = np.random.default_rng(settings.seed)
    amp = amplitude(lin.x_ref)
    weight = np.array([1.0, 1.0, settings.velocity_weight, settings.velocity_weight]) / amp
    proj = transverse_projectors(lin.x_ref, amp)
    keep = min(settings.pairs_per_sequence, settings.j)
    xs, us, gains = [], [], []
    for i in range(lin.size):
        law = pullback_law(stack(lin, i, settings.j), weight, settings.input_ridge)
        gains.append(law.first_gain)
        normal = rng.standard_normal((settings.m, 4)) @ proj[i].T
        x0 = lin.x_ref[i] + settings.spread * amp * normal
        U = law.inputs(x0)                          # (m, j)
        X = law.predicted(x0, U)                    # (m, j, 4)
        path = np.concatenate([x0[:, None, :], X[:, :-1, :]], axis=1)
        xs.append(path[:, :keep].reshape(-1, 4))
        us.append(U[:, :keep].reshape(-1))
        if progress:
            progress(i)
    return TrainingSet(X=np.vstack(xs), U=np.concatenate(us), gains=np.array(gains), projectors=proj)


def _feature_gradients(z: np.ndarray, exps: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """∂φ/∂x (n, 4, P) at normalised states z (n, 4)."""
    out = []
    for c in range(4):
        e = exps.copy()
        coef = e[:, c].astype(float)
        e[:, c] = np.maximum(e[:, c] - 1, 0)
        out.append(coef * np.prod(z[:, None, :] ** e[None], axis=-1) / scale[c])
    return np.stack(out, axis=1)


def fit_field(robot: RobotModel, traj: RobotTrajectory, settings: FieldSettings,
              progress: Callable[[int], None] | None = None) -> tuple[AttractorField, LinearisedCycle]:
    """The field for ``traj`` and the linearised cycle it was built on."""
    lin = linearise_cycle(robot, traj, settings.substeps)
    return fit_field_on_cycle(lin, settings, traj.method, progress), lin


def fit_field_on_cycle(lin: LinearisedCycle, settings: FieldSettings, source_method: str,
                       progress: Callable[[int], None] | None = None) -> AttractorField:
    """The field around any linearised reference cycle (a tap-dance orbit, a regulated cart–pole
    motion…): the pairs and gains of eq. 2.21 and their polynomial fit (module docstring)."""
    data = training_set(lin, settings, progress)
    mean = lin.x_ref.mean(axis=0)
    scale = amplitude(lin.x_ref)
    exps = monomial_exponents(4, settings.degree)
    phi = np.prod(((data.X - mean) / scale)[:, None, :] ** exps[None], axis=-1)
    rows, targets = [phi], [data.U]
    if settings.gradient_weight > 0.0:
        # gain rows, in input units per amplitude, projected on the transverse hyperplane
        dphi = _feature_gradients((lin.x_ref - mean) / scale, exps, scale) * scale[None, :, None]
        dphi = np.einsum("mab,mbp->map", data.projectors, dphi).reshape(-1, exps.shape[0])
        gains = np.einsum("mab,mb->ma", data.projectors, data.gains * scale).reshape(-1)
        w = settings.gradient_weight * np.sqrt(phi.shape[0] / gains.shape[0])
        rows.append(w * dphi)
        targets.append(w * gains)
    coef = ridge_fit(np.vstack(rows), np.concatenate(targets), settings.fit_ridge)
    rms = float(np.sqrt(np.mean((phi @ coef - data.U) ** 2)))
    return AttractorField(
        degree=settings.degree, exponents=exps, x_mean=mean, x_scale=scale, coefficients=coef,
        ridge=settings.fit_ridge, fit_rms_nm=rms, n_pairs=int(data.U.shape[0]), reference_x=lin.x_ref,
        reference_u_nm=lin.u_ref, source_method=source_method,
        settings={"m": settings.m, "j": settings.j, "degree": settings.degree,
                  "spread": settings.spread, "pairs_per_sequence": settings.pairs_per_sequence,
                  "input_ridge": settings.input_ridge, "velocity_weight": settings.velocity_weight,
                  "gradient_weight": settings.gradient_weight, "seed": settings.seed,
                  "substeps": settings.substeps,
                  "max_linearisation_defect": float(lin.defect.max())})
