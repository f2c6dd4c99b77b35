"""The linear models ẋ = A x + B u of a source and a target body, taken from the robots
themselves (Pinocchio's ABA derivatives at the equilibrium, ``smooth_system.linearise``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.mapping.controllability import RANK_TOLERANCE, controllability_matrix
from pipeline.robots.smooth_system import linearise, load_smooth_system


@dataclass(frozen=True)
class LinearBody:
    """One body's linear model at its equilibrium x = 0, u = 0.

    Attributes:
        name: robot name; kind: "cartpole" or "two_mass".
        A: (4, 4) [1/s, 1/s² …]; B: (4,) input column [per N].
        eigenvalues: (4,) complex open-loop eigenvalues [1/s].
        controllability_singular_values: (4,) of the row- and column-scaled controllability matrix,
            relative to the largest (``pipeline.mapping.controllability``).
        state_names, state_units: the coordinates of x.
        input_limit_n: |u| limit [N].
    """

    name: str
    kind: str
    A: np.ndarray
    B: np.ndarray
    eigenvalues: np.ndarray
    controllability_singular_values: np.ndarray
    state_names: tuple
    state_units: tuple
    input_limit_n: float


@dataclass(frozen=True)
class LinearModels:
    """The linear_models stage's output: the source (the body whose controller is designed) and
    the target (the body it is carried to)."""

    source: LinearBody
    target: LinearBody


def _scaled_singular_values(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    C = controllability_matrix(A, B)
    C = C / np.maximum(np.linalg.norm(C, axis=0, keepdims=True), 1e-300)
    C = C / np.maximum(np.linalg.norm(C, axis=1, keepdims=True), 1e-300)
    s = np.linalg.svd(C, compute_uv=False)
    return s / s[0]


def linear_body(name: str) -> LinearBody:
    """The linear model of smooth robot ``name`` at its equilibrium."""
    system = load_smooth_system(name)
    A, B = linearise(system)
    return LinearBody(name=name, kind=system.kind, A=A, B=B, eigenvalues=np.linalg.eigvals(A),
                      controllability_singular_values=_scaled_singular_values(A, B),
                      state_names=tuple(system.state_names), state_units=tuple(system.state_units),
                      input_limit_n=float(system.input_limit))


def is_controllable(body: LinearBody) -> bool:
    """Whether the model's scaled controllability matrix has full rank (``RANK_TOLERANCE``)."""
    return bool(body.controllability_singular_values[-1] > RANK_TOLERANCE)
