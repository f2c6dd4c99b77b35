"""A nonlinear program with a quadratic cost, linear constraints and nonlinear equalities.

    minimise ½ xᵀ H x + gᵀ x
    subject to  A x = b,   l ≤ C x ≤ u,   c(x) = 0,   l_d ≤ d(x) ≤ u_d

This is the form every transcription in ``pipeline.optimise`` builds and every SQP solves. Row
labels name each constraint ("eom[k=12,tilt]"), so a failure can say which ones are violated.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class NonlinearProgram:
    """The problem as a value.

    Attributes:
        x0: (n,) initial guess.
        H: (n, n) cost Hessian (CSC, symmetric PSD); g: (n,) linear cost term.
        A, b, eq_labels: linear equalities (n_lin, n), (n_lin,), n_lin names.
        C, l, u, ineq_labels: linear inequalities (n_in, n), (n_in,), (n_in,), names.
        constraints: x ↦ (c (n_nl,), Jc (n_nl, n) CSC) — the nonlinear equalities and their Jacobian.
        nl_labels: n_nl names.
        variable_scale: (n,) typical magnitude of each variable (for step-size tests).
        inequalities: x ↦ (d (n_d,), Jd (n_d, n) CSC) — nonlinear inequalities, or None;
            bounds ``d_lower``, ``d_upper`` (n_d,) and names ``nl_ineq_labels``.
        lagrangian_hessian: (x, μ (n_nl,), ν (n_d,), floor) ↦ a PSD (n, n) CSC QP Hessian with
            the curvature of some nonlinear equalities and inequalities weighted by their
            multipliers μ, ν (the QP's sign convention: f + μᵀ c + νᵀ d), or None
            (``SqpSettings.hessian``; ``pipeline.optimise.lagrangian_curvature``).
    """

    x0: np.ndarray
    H: sp.csc_matrix
    g: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    eq_labels: tuple
    C: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray
    ineq_labels: tuple
    constraints: Callable[[np.ndarray], tuple[np.ndarray, sp.csc_matrix]]
    nl_labels: tuple
    variable_scale: np.ndarray
    inequalities: Callable[[np.ndarray], tuple[np.ndarray, sp.csc_matrix]] | None = None
    d_lower: np.ndarray | None = None
    d_upper: np.ndarray | None = None
    nl_ineq_labels: tuple = ()
    lagrangian_hessian: Callable[[np.ndarray, np.ndarray, np.ndarray, float], sp.csc_matrix] | None = None

    @property
    def n(self) -> int:
        return self.x0.shape[0]

    def cost(self, x: np.ndarray) -> float:
        return float(0.5 * x @ (self.H @ x) + self.g @ x)

    def violations(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Absolute violation of each constraint group at x: "nonlinear", "linear", "inequality",
        "nonlinear_inequality"."""
        c, _ = self.constraints(x)
        cx = self.C @ x
        out = {"nonlinear": np.abs(c), "linear": np.abs(self.A @ x - self.b),
               "inequality": np.maximum(0.0, np.maximum(cx - self.u, self.l - cx)),
               "nonlinear_inequality": np.zeros(0)}
        if self.inequalities is not None:
            d, _ = self.inequalities(x)
            out["nonlinear_inequality"] = np.maximum(0.0, np.maximum(d - self.d_upper, self.d_lower - d))
        return out

    def max_violation(self, x: np.ndarray) -> float:
        return max(float(np.max(v)) if v.size else 0.0 for v in self.violations(x).values())

    def worst_constraints(self, x: np.ndarray, count: int = 8) -> list[tuple[str, float]]:
        """The ``count`` most violated constraints at x, by name."""
        out = []
        violations = self.violations(x)
        for group, labels in (("nonlinear", self.nl_labels), ("linear", self.eq_labels),
                              ("inequality", self.ineq_labels),
                              ("nonlinear_inequality", self.nl_ineq_labels)):
            v = violations[group]
            out += [(labels[i], float(v[i])) for i in np.argsort(-v)[:count] if v[i] > 0]
        return sorted(out, key=lambda p: -p[1])[:count]
