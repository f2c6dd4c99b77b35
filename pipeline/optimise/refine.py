"""Grid refinement: a motion solved on a coarse grid as the initial guess on a finer one.

Both grids come from the same contact schedule (``pipeline.contact.grid.phase_grid``), so they
have the same phases; a fine knot at fraction s of its phase's duration takes the coarse phase's
motion at the same fraction (phases whose durations the solve moved, ``free_period``, are matched
by fraction, not by time): q by the cubic Hermite polynomial of the two coarse knots around it
and their v (times the coarse interval), v, a, u and the mode's force variables λ linearly. The
fine problem's own rows then correct what interpolation leaves (the holds at position level, the
impacts' impulses, which ``hybrid_orbit.pack`` recomputes by least squares).

Why: the SQP's iterations cost the most on the fine grid and the coarse solve is cheap (the
biped walk, N = 40 → 200: ``benchmarks/biped_walk_sqp.py --coarse-samples``, figures in
``benchmarks/README.md``); the coarse solve starts from the same human guess, so the whole is
still a solve from the human data.
"""
from __future__ import annotations

import numpy as np

from pipeline.contact.grid import PhaseGrid
from pipeline.optimise.motion_checks import KnotMotion


def phase_fraction(grid: PhaseGrid) -> np.ndarray:
    """(K,) each knot's fraction of its phase, 0 at the phase's first knot, 1 at its last."""
    frac = np.zeros(grid.knots)
    for p in range(len(grid.start)):
        a, b = int(grid.start[p]), int(grid.end[p])
        frac[a:b + 1] = np.linspace(0.0, 1.0, b - a + 1)
    return frac


def refine(coarse: PhaseGrid, motion: KnotMotion, fine: PhaseGrid, coarse_durations_s: np.ndarray) -> KnotMotion:
    """The coarse ``motion`` (on grid ``coarse``, its phases lasting ``coarse_durations_s``) at the
    knots of ``fine`` (module docstring). Raises ValueError when the grids' phases differ."""
    P = len(coarse.start)
    if len(fine.start) != P:
        raise ValueError(f"refine: the coarse grid has {P} phases, the fine one {len(fine.start)}")
    frac_fine = phase_fraction(fine)
    K = fine.knots
    q = np.zeros((K, motion.q.shape[1]))
    v, a = np.zeros((K, motion.v.shape[1])), np.zeros((K, motion.a.shape[1]))
    u = np.zeros((K, motion.u.shape[1]))
    lam = [None] * K
    for p in range(P):
        ca, cb = int(coarse.start[p]), int(coarse.end[p])
        n = cb - ca                                     # coarse intervals in the phase
        h = float(coarse_durations_s[p]) / n            # coarse interval [s]
        for k in range(int(fine.start[p]), int(fine.end[p]) + 1):
            x = frac_fine[k] * n
            j = min(int(np.floor(x)), n - 1)
            s = x - j
            i0, i1 = ca + j, ca + j + 1
            h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
            h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
            q[k] = h00 * motion.q[i0] + h10 * h * motion.v[i0] + h01 * motion.q[i1] + h11 * h * motion.v[i1]
            v[k] = (1 - s) * motion.v[i0] + s * motion.v[i1]
            a[k] = (1 - s) * motion.a[i0] + s * motion.a[i1]
            u[k] = (1 - s) * motion.u[i0] + s * motion.u[i1]
            lam[k] = (1 - s) * np.asarray(motion.lam[i0]) + s * np.asarray(motion.lam[i1])
    return KnotMotion(q=q, v=v, a=a, u=u, lam=tuple(lam))
