"""Build the trajectory-attractor field from a reference cycle (thesis ch. 2).

1. linearise the hybrid dynamics along the cycle (``linearise``);
2. around each reference point draw m perturbed states (Gaussian, σ = ``spread`` × the cycle's
   amplitude of each coordinate, seeded);
3. for each, the j-step input sequence that pulls it back (``pullback``, eq. 2.21), giving j
   (state, input) pairs along its predicted path;
4. fit u = Θ φ(x) on all j·m·M pairs by ridge least squares on normalised monomials (``polynomial``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.field.linearise import LinearisedCycle, linearise_cycle
from pipeline.field.polynomial import monomial_exponents, ridge_fit
from pipeline.field.pullback import pullback, stack
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.model import RobotModel


@dataclass(frozen=True)
class FieldSettings:
    """m perturbed states per reference point, j-step horizon, polynomial degree, perturbation
    spread (fraction of amplitude), ridge on the fit, ridge on the pull-back inputs [1/(N·m)²],
    weight of the rate errors relative to the angle errors in the pull-back, seed, and RK4
    substeps per interval for the linearisation."""

    m: int = 20
    j: int = 60
    degree: int = 3
    spread: float = 0.1
    fit_ridge: float = 1e-7
    input_ridge: float = 10.0
    velocity_weight: float = 0.3
    seed: int = 0
    substeps: int = 2


def amplitude(x: np.ndarray) -> np.ndarray:
    """Half peak-to-peak of each column, floored at 1e-6."""
    return np.maximum(0.5 * (x.max(axis=0) - x.min(axis=0)), 1e-6)


def training_pairs(lin: LinearisedCycle, settings: FieldSettings,
                   progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(X (P, 4), U (P,)) with P = j·m·M pairs."""
    rng = np.random.default_rng(settings.seed)
    amp = amplitude(lin.x_ref)
    weight = np.array([1.0, 1.0, settings.velocity_weight, settings.velocity_weight]) / amp
    xs, us = [], []
    for i in range(lin.size):
        st = stack(lin, i, settings.j)
        for _ in range(settings.m):
            x0 = lin.x_ref[i] + settings.spread * amp * rng.standard_normal(4)
            U, X = pullback(st, x0, weight, settings.input_ridge)
            path = np.vstack([x0, X[:-1]])
            xs.append(path)
            us.append(U)
        if progress:
            progress(i)
    return np.vstack(xs), np.concatenate(us)


def fit_field(robot: RobotModel, traj: RobotTrajectory, settings: FieldSettings,
              progress: Callable[[int], None] | None = None) -> tuple[AttractorField, LinearisedCycle]:
    """The field for ``traj`` and the linearised cycle it was built on."""
    lin = linearise_cycle(robot, traj, settings.substeps)
    X, U = training_pairs(lin, settings, progress)
    mean = lin.x_ref.mean(axis=0)
    scale = amplitude(lin.x_ref)
    exps = monomial_exponents(4, settings.degree)
    z = (X - mean) / scale
    phi = np.prod(z[:, None, :] ** exps[None, :, :], axis=-1)
    coef = ridge_fit(phi, U, settings.fit_ridge)
    rms = float(np.sqrt(np.mean((phi @ coef - U) ** 2)))
    field = AttractorField(
        degree=settings.degree, exponents=exps, x_mean=mean, x_scale=scale, coefficients=coef,
        ridge=settings.fit_ridge, fit_rms_nm=rms, n_pairs=int(U.shape[0]), reference_x=lin.x_ref,
        reference_u_nm=lin.u_ref, source_method=traj.method,
        settings={"m": settings.m, "j": settings.j, "degree": settings.degree,
                  "spread": settings.spread, "input_ridge": settings.input_ridge,
                  "seed": settings.seed, "substeps": settings.substeps,
                  "max_linearisation_defect": float(lin.defect.max())})
    return field, lin
