"""Choose the field's degree and gain weight for a linear source body by closed-loop trials on
its own discrete model (the model the reference motion satisfies), never on PyBullet.

Each candidate field h is run as x_{k+1} = A_d x_k + B_d h(x_k) for ``cycles`` reference periods
from the reference start and perturbed starts (``pipeline.sim.starts``). A run diverges when a
state leaves ``divergence_factor`` × the reference's amplitude. The score is 100 per diverged
start plus the survivors' mean (final orbit distance + |period / reference − 1|); lowest wins,
ties to the lower degree.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.field.build import FieldSettings, fit_field_on_cycle
from pipeline.field.linearise import LinearisedCycle
from pipeline.linear.regulated_motion import RegulatedMotion
from pipeline.sim.oscillation import oscillation_figures
from pipeline.sim.starts import initial_states


@dataclass(frozen=True)
class DiscreteRun:
    """A run on the discrete model: t_s (T,), x (T, 4), u (T,), diverged, and its figures."""

    label: str
    t_s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    diverged: bool
    cycles: int
    period_s: float
    final_distance: float
    orbit_rms_fraction: float


def run_discrete(motion: RegulatedMotion, controller: Callable[[np.ndarray], float], x0: np.ndarray,
                 cycles: int, label: str, divergence_factor: float = 20.0) -> DiscreteRun:
    """x_{k+1} = A_d x_k + B_d u_k with u_k = controller(x_k), for ``cycles`` periods."""
    steps = cycles * motion.samples
    amp = np.maximum(0.5 * np.ptp(motion.x, axis=0), 1e-12)
    centre = motion.x.mean(axis=0)
    xs = np.empty((steps + 1, 4))
    us = np.zeros(steps + 1)
    xs[0] = x0
    diverged, last = False, steps
    for k in range(steps):
        us[k] = float(controller(xs[k]))
        xs[k + 1] = motion.A_d @ xs[k] + motion.B_d * us[k]
        if not np.all(np.isfinite(xs[k + 1])) or np.any(np.abs(xs[k + 1] - centre) > divergence_factor * amp):
            diverged, last = True, k + 1
            break
    t = np.arange(last + 1) * motion.dt_s
    x, u = xs[:last + 1], us[:last + 1]
    fig = oscillation_figures(t, x, motion.x, motion.period_s)
    return DiscreteRun(label=label, t_s=t, x=x, u=u, diverged=diverged, cycles=fig.cycles,
                       period_s=fig.period_s, final_distance=fig.final_distance,
                       orbit_rms_fraction=fig.orbit_rms_fraction)


@dataclass(frozen=True)
class SmoothTrial:
    degree: int
    gradient_weight: float
    field: AttractorField
    runs: tuple
    score: float

    def summary(self) -> dict:
        return {"degree": self.degree, "gradient_weight": self.gradient_weight,
                "score": float(self.score), "fit_rms": float(self.field.fit_rms_nm),
                "diverged": int(sum(r.diverged for r in self.runs)), "starts": len(self.runs),
                "final_distance": [float(r.final_distance) for r in self.runs],
                "period_s": [float(r.period_s) for r in self.runs]}


def trial_score(runs: tuple, reference_period_s: float) -> float:
    bad = [r for r in runs if r.diverged or not np.isfinite(r.period_s)]
    good = [r for r in runs if r not in bad]
    quality = (float(np.mean([r.final_distance + abs(r.period_s / reference_period_s - 1.0) for r in good]))
               if good else 1.0)
    return 100.0 * len(bad) + quality


def select_smooth_field(motion: RegulatedMotion, lin: LinearisedCycle, base: FieldSettings,
                        degrees: tuple, gradient_weights: tuple, cycles: int, perturbed_starts: int,
                        fraction: float, seed: int,
                        on_trial: Callable[[SmoothTrial], None] | None = None) -> tuple[SmoothTrial, tuple]:
    """(best trial, every trial in the order tried)."""
    starts = initial_states(motion.x, perturbed_starts, fraction, seed)
    trials = []
    for degree in degrees:
        for weight in gradient_weights:
            settings = replace(base, degree=int(degree), gradient_weight=float(weight))
            field = fit_field_on_cycle(lin, settings, f"regulated {motion.body}")
            runs = tuple(run_discrete(motion, field, x0, cycles, label) for label, x0 in starts)
            trial = SmoothTrial(degree=int(degree), gradient_weight=float(weight), field=field,
                                runs=runs, score=trial_score(runs, motion.period_s))
            trials.append(trial)
            if on_trial:
                on_trial(trial)
    best = min(trials, key=lambda t: (t.score, t.degree))
    return best, tuple(trials)
