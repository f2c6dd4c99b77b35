"""Diagnostic (not a test): the thesis' polynomial field u = Θ φ(x) against the blended local field,
on biped7's walk, in PyBullet — the measurement behind ``pipeline.field.local_affine``'s choice.

Brings ``biped-walk`` up to ``fit_core_field`` (cached), then builds the thesis' training pairs in
the field's 17 coordinates: at every reference point, ``--pairs-per-point`` perturbed states
transverse to the cycle (σ = 0.1 of each amplitude, seeded), the pull-back law's inputs along
the first 20 steps of each predicted path; fits every motor's Θ by ridge least squares on the
amplitude-normalised monomials up to ``--degree`` with the law's gains as extra rows (gradient
weight 0.3, as the tap dancer's), and runs it in PyBullet from the motion's first knot for 10
periods, sampled at the motion's mean interval. Prints the fit RMS per motor [N·m] and the
cycles walked, then the same for the blended local field of the stage.

    .venv/bin/python benchmarks/core_field_fit.py [--degree 2 3] [--pairs-per-point 10]
"""
from __future__ import annotations

import argparse
import io

import numpy as np
from rich.console import Console

from pipeline.engine.runner import run
from pipeline.experiment import load_experiment
from pipeline.field.core_linearise import without
from pipeline.field.pullback import pullback_law, stack
from pipeline.polynomials import monomial_exponents, ridge_fit
from pipeline.robots.multibody import load_multibody
from pipeline.sim.field_runs import FieldLaw, run_law
from pipeline.sim.multibody_bullet import BulletWorld


def polynomial_field(lin, field, degree: int, per_point: int, keep: int = 20, spread: float = 0.1,
                     gradient_weight: float = 0.3, seed: int = 0):
    """(h(q, v), fit RMS per motor [N·m], monomials) of the thesis' fit (module docstring)."""
    rng = np.random.default_rng(seed)
    xr, n = lin.x_ref, lin.x_ref.shape[1]
    amp = np.maximum(0.5 * (xr.max(0) - xr.min(0)), 1e-6)
    z = xr / amp
    tangent = np.roll(z, -1, 0) - np.roll(z, 1, 0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    xs, us = [], []
    for i in range(lin.size):
        law = pullback_law(stack(lin, i, field.settings.j), field.weight, field.settings.input_ridge)
        P = np.eye(n) - np.outer(tangent[i], tangent[i])
        x0 = xr[i] + spread * amp * (rng.standard_normal((per_point, n)) @ P.T)
        U = law.inputs(x0)
        X = law.predicted(x0, U)
        path = np.concatenate([x0[:, None], X[:, :-1]], axis=1)
        m = field.gains.shape[1]
        xs.append(path[:, :keep].reshape(-1, n))
        us.append(U.reshape(per_point, -1, m)[:, :keep].reshape(-1, m))
    X, U = np.vstack(xs), np.vstack(us)
    mean, exps = xr.mean(0), monomial_exponents(n, degree)
    phi = np.prod(((X - mean) / amp)[:, None, :] ** exps[None], axis=-1)
    zr = (xr - mean) / amp
    dphi = []
    for c in range(n):
        e = exps.copy()
        coef = e[:, c].astype(float)
        e[:, c] = np.maximum(e[:, c] - 1, 0)
        dphi.append(coef * np.prod(zr[:, None, :] ** e[None], axis=-1))
    dphi = np.stack(dphi, axis=1).reshape(-1, exps.shape[0])          # per normalised unit
    w = gradient_weight * np.sqrt(phi.shape[0] / dphi.shape[0])
    theta = np.stack([ridge_fit(np.vstack([phi, w * dphi]),
                                np.concatenate([U[:, o], w * (field.gains[:, o, :] * amp).reshape(-1)]), 1e-9)
                      for o in range(U.shape[1])], axis=1)
    rms = np.sqrt(np.mean((phi @ theta - U) ** 2, axis=0))
    index, limit = list(field.state_index), field.torque_limit_nm

    def h(q, v):
        x = (np.concatenate([q, v])[index] - mean) / amp
        return np.clip(np.prod(x[None, :] ** exps, axis=-1) @ theta, -limit, limit)
    return h, rms, exps.shape[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degree", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--pairs-per-point", type=int, default=10)
    args = ap.parse_args()
    result = run(load_experiment("biped-walk"), until="fit_core_field", console=Console(file=io.StringIO()))
    motion = result.output("optimise").optimised
    out = result.output("fit_core_field")
    mb = load_multibody(motion.robot)
    lin = without(out.cycle, mb.base_index[0])
    control = motion.period_s / lin.size
    laws = [(f"polynomial degree {d}", *polynomial_field(lin, out.field, d, args.pairs_per_point))
            for d in args.degree]
    laws.append((f"local field (σ {out.field.blend_width:g})", out.field, None, lin.size))
    for name, h, rms, size in laws:
        with BulletWorld(motion.robot) as world:
            r = run_law(world, FieldLaw(h, control), name, motion.q[0], motion.v[0], 10.0,
                        motion.period_s, motion.travel_m, log_every=50)
        fit = "" if rms is None else f", fit RMS {np.round(rms, 3).tolist()} N·m"
        print(f"{name} ({size} {'monomials' if rms is not None else 'pieces'}{fit}): {r.cycles} cycles "
              f"walked in 10 periods" + (f", fell at {r.run.fall_time_s:.2f} s ({r.run.fall_reason})"
                                         if r.run.fell else ", no fall"))


if __name__ == "__main__":
    main()
