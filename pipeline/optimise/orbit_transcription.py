"""Direct transcription of a hybrid periodic orbit of a pivot robot into a ``NonlinearProgram``.

Decision variables at each knot k of a ``HybridGrid`` (9 per knot, in this order):

    θ1, θ2 [rad], θ̇1, θ̇2 [rad/s], θ̈1, θ̈2 [rad/s²], τ [N·m], λ_t, λ_n [N]

Constraints (hard, none as penalties):
- full equations of motion, base rows included, at every knot, for that knot's stance foot
  (``pipeline.robots.stance.residual``) — nonlinear, 4 rows per knot;
- inside a phase, piecewise-linear accelerations integrate exactly to the next knot
  (θ_{k+1} = θ_k + Δt θ̇_k + Δt²(2θ̈_k + θ̈_{k+1})/6, θ̇_{k+1} = θ̇_k + Δt(θ̈_k + θ̈_{k+1})/2) — linear;
- at each phase's last knot the swinging foot touches the floor (θ1 = 0), positions are continuous
  across the switch and the velocities jump by the impact map (``pipeline.robots.impact``); the
  second switch maps the end of the cycle onto its start: the orbit is periodic;
- the swing foot stays above the floor (θ1 ≥ 0 in right stance, ≤ 0 in left: the swing foot's
  height is w·sin|θ1|), the stance foot's normal force ≥ f_min, |λ_t| ≤ μ λ_n, |τ| ≤ τ_max, the
  head inside its joint range.

The stance foot itself is fixed by construction: q is a function of θ with that foot pinned.

Cost: (1/K) Σ_k [w1 ((θ1 − θ1ʰ)/A1)² + w2 ((θ2 − θ2ʰ)/A2)² + wτ (τ/τ_max)²
+ wṫ ((τ_{k+1} − τ_k)/τ_max)²] with A the human's amplitudes (so weights are dimensionless).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from pipeline.optimise.grid import HybridGrid
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.robots import impact as impact_map
from pipeline.robots import stance
from pipeline.robots.model import RobotModel

VARS = ("theta1", "theta2", "theta1_dot", "theta2_dot", "theta1_ddot", "theta2_ddot", "tau",
        "lambda_t", "lambda_n")
NVAR = len(VARS)
TH, THD, THDD, TAU, LAM = slice(0, 2), slice(2, 4), slice(4, 6), 6, slice(7, 9)
EOM_ROWS = ("x", "z", "tilt", "head")
INF = 1e20


@dataclass(frozen=True)
class OrbitWeights:
    """Dimensionless cost weights: θ1 tracking, θ2 tracking, effort (τ/τ_max)², and torque rate
    ((τ_{k+1} − τ_k)/τ_max)² between neighbouring knots of a phase (smooth inputs make the
    attractor field easier to fit)."""

    theta1: float = 1.0
    theta2: float = 0.05
    effort: float = 0.1
    torque_rate: float = 0.0


@dataclass(frozen=True)
class OrbitLimits:
    """Limits the motion must respect: |τ| ≤ torque_limit_nm [N·m], λ_n ≥ min_normal_force_n [N],
    |λ_t| ≤ friction_mu·λ_n, head_limits_rad (lower, upper) [rad]."""

    torque_limit_nm: float
    min_normal_force_n: float
    friction_mu: float
    head_limits_rad: tuple


@dataclass(frozen=True)
class OrbitLayout:
    """Where each knot's variables live in x."""

    knots: int

    def index(self, k: int, j: int) -> int:
        return NVAR * k + j

    def unpack(self, x: np.ndarray) -> np.ndarray:
        """(K, 9) view of x in the order of ``VARS``."""
        return np.asarray(x).reshape(self.knots, NVAR)


def _eom_and_impact(robot: RobotModel, grid: HybridGrid, layout: OrbitLayout):
    data = robot.new_data()
    K = layout.knots
    n = NVAR * K
    switches = [(grid.end[p], grid.start[(p + 1) % len(grid.sides)], int(grid.sides[p]))
                for p in range(len(grid.sides))]
    n_rows = 4 * K + 2 * len(switches)

    # sparsity pattern is fixed: build index arrays once
    rows, cols = [], []
    for k in range(K):
        for i in range(4):
            for j in range(NVAR):
                rows.append(4 * k + i)
                cols.append(NVAR * k + j)
    for s, (pre, post, _) in enumerate(switches):
        base = 4 * K + 2 * s
        for i in range(2):
            rows.append(base + i)
            cols.append(NVAR * post + 2 + i)          # θ̇_post
            for j in range(4):                        # θ_pre, θ̇_pre
                rows.append(base + i)
                cols.append(NVAR * pre + j)
    rows, cols = np.array(rows), np.array(cols)

    def constraints(x: np.ndarray):
        y = layout.unpack(x)
        c = np.empty(n_rows)
        vals = []
        for k in range(K):
            side = int(grid.phase[k])
            r = stance.residual(robot, data, side, y[k, TH], y[k, THD], y[k, THDD], y[k, TAU],
                                y[k, LAM])
            c[4 * k:4 * k + 4] = r.e
            block = np.hstack([r.d_theta, r.d_theta_dot, r.d_theta_ddot, r.d_tau[:, None],
                               r.d_lambda])  # (4, 9)
            vals.append(block.reshape(-1))
        for s, (pre, post, old) in enumerate(switches):
            imp = impact_map.impact(robot, data, old, y[pre, TH], y[pre, THD], derivatives=True)
            base = 4 * K + 2 * s
            c[base:base + 2] = y[post, THD] - imp.theta_dot_plus
            for i in range(2):
                vals.append(np.concatenate([[1.0], -imp.d_theta[i], -imp.d_theta_dot[i]]))
        jac = sp.csc_matrix((np.concatenate(vals), (rows, cols)), shape=(n_rows, n))
        return c, jac

    labels = [f"eom[k={k},{EOM_ROWS[i]}]" for k in range(K) for i in range(4)]
    for s, (pre, post, old) in enumerate(switches):
        labels += [f"impact[switch={s},theta{i + 1}_dot]" for i in range(2)]
    return constraints, tuple(labels)


def build_orbit_problem(robot: RobotModel, grid: HybridGrid, human_theta: np.ndarray,
                        human_amplitude: np.ndarray, limits: OrbitLimits, weights: OrbitWeights,
                        x0: np.ndarray) -> tuple[NonlinearProgram, OrbitLayout]:
    """The orbit NLP (see the module docstring). ``human_theta``: (K, 2) reference at the knots;
    ``human_amplitude``: (2,) [rad] normalising the tracking terms; ``x0``: (9K,) initial guess."""
    K = grid.knots
    layout = OrbitLayout(K)
    n = NVAR * K
    idx = layout.index

    # cost
    h = np.zeros(n)
    g = np.zeros(n)
    for k in range(K):
        for j, w, a in ((0, weights.theta1, human_amplitude[0]), (1, weights.theta2, human_amplitude[1])):
            h[idx(k, j)] = 2.0 * w / (a * a) / K
            g[idx(k, j)] = -2.0 * w / (a * a) / K * human_theta[k, j]
        h[idx(k, TAU)] = 2.0 * weights.effort / limits.torque_limit_nm ** 2 / K
    H = sp.diags(h, format="csc")
    if weights.torque_rate > 0.0:
        rr, rc, rv = [], [], []
        row = 0
        for p in range(len(grid.sides)):
            for k in range(int(grid.start[p]), int(grid.end[p])):
                rr += [row, row]
                rc += [idx(k + 1, TAU), idx(k, TAU)]
                rv += [1.0, -1.0]
                row += 1
        D = sp.csc_matrix((rv, (rr, rc)), shape=(row, n))
        H = (H + (2.0 * weights.torque_rate / limits.torque_limit_nm ** 2 / K) * (D.T @ D)).tocsc()

    # linear equalities
    er, ec, ev, b, eq_labels = [], [], [], [], []

    def eq(terms, rhs, label):
        row = len(b)
        for col, val in terms:
            er.append(row), ec.append(col), ev.append(val)
        b.append(rhs)
        eq_labels.append(label)

    for p in range(len(grid.sides)):
        dt = float(grid.dt[p])
        for k in range(int(grid.start[p]), int(grid.end[p])):
            for i in range(2):
                eq([(idx(k + 1, i), 1.0), (idx(k, i), -1.0), (idx(k, 2 + i), -dt),
                    (idx(k, 4 + i), -dt * dt / 3.0), (idx(k + 1, 4 + i), -dt * dt / 6.0)], 0.0,
                   f"integrate_theta{i + 1}[k={k}]")
                eq([(idx(k + 1, 2 + i), 1.0), (idx(k, 2 + i), -1.0), (idx(k, 4 + i), -dt / 2.0),
                    (idx(k + 1, 4 + i), -dt / 2.0)], 0.0, f"integrate_theta{i + 1}_dot[k={k}]")
        pre, post = int(grid.end[p]), int(grid.start[(p + 1) % len(grid.sides)])
        eq([(idx(pre, 0), 1.0)], 0.0, f"touchdown[phase={p}]")
        for i in range(2):
            eq([(idx(post, i), 1.0), (idx(pre, i), -1.0)], 0.0, f"continuity_theta{i + 1}[switch={p}]")
    A = sp.csc_matrix((ev, (er, ec)), shape=(len(b), n))

    # linear inequalities
    ir, ic, iv, lo, up, in_labels = [], [], [], [], [], []

    def ineq(terms, low, high, label):
        row = len(lo)
        for col, val in terms:
            ir.append(row), ic.append(col), iv.append(val)
        lo.append(low), up.append(high), in_labels.append(label)

    interior = np.ones(K, dtype=bool)
    interior[grid.start] = False
    interior[grid.end] = False
    mu = limits.friction_mu
    for k in range(K):
        side = int(grid.phase[k])
        if interior[k]:
            ineq([(idx(k, 0), float(side))], 0.0, INF, f"swing_clearance[k={k}]")
        ineq([(idx(k, LAM.start + 1), 1.0)], limits.min_normal_force_n, INF, f"normal_force[k={k}]")
        ineq([(idx(k, LAM.start), 1.0), (idx(k, LAM.start + 1), -mu)], -INF, 0.0, f"friction+[k={k}]")
        ineq([(idx(k, LAM.start), -1.0), (idx(k, LAM.start + 1), -mu)], -INF, 0.0, f"friction-[k={k}]")
        ineq([(idx(k, TAU), 1.0)], -limits.torque_limit_nm, limits.torque_limit_nm, f"torque[k={k}]")
        ineq([(idx(k, 1), 1.0)], limits.head_limits_rad[0], limits.head_limits_rad[1], f"head_range[k={k}]")
    C = sp.csc_matrix((iv, (ir, ic)), shape=(len(lo), n))

    constraints, nl_labels = _eom_and_impact(robot, grid, layout)
    scale = np.tile(np.array([0.1, 0.1, 1.0, 1.0, 10.0, 10.0, 1.0, 10.0, 10.0]), K)
    nlp = NonlinearProgram(x0=np.asarray(x0, dtype=float), H=H, g=g, A=A, b=np.array(b),
                           eq_labels=tuple(eq_labels), C=C, l=np.array(lo), u=np.array(up),
                           ineq_labels=tuple(in_labels), constraints=constraints,
                           nl_labels=nl_labels, variable_scale=scale)
    return nlp, layout
