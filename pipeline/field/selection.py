"""Choose the field's degree and gain weight by closed-loop trials on the Pinocchio hybrid model.

The thesis calls the polynomial degree a tuning knob. Here it is tuned by a rule, not by hand:
each candidate (degree, gradient weight) is fitted and run in closed loop on the hybrid model
(the optimiser's own model, not PyBullet, which stays the independent check) from the reference
start and from ``perturbed_starts`` perturbed ones (±``fraction`` of each coordinate's amplitude,
sign patterns from their own seed, so they are not the simulate stage's). The candidate whose
fewest starts fall wins, then the one whose falls come latest, then the smallest mean over the
surviving starts of |period / reference period − 1| + orbit RMS fraction (``score``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.field.build import FieldSettings, fit_field
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.model import RobotModel
from pipeline.sim.hybrid import HybridSimSettings, simulate_hybrid
from pipeline.sim.rollout import Rollout
from pipeline.sim.starts import initial_states


@dataclass(frozen=True)
class Trial:
    """One candidate: its settings, field, closed-loop rollouts (reference start first) and score
    (lower is better)."""

    degree: int
    gradient_weight: float
    field: AttractorField
    rollouts: tuple
    score: float

    @property
    def rollout(self) -> Rollout:
        """The reference-start rollout."""
        return self.rollouts[0]

    def summary(self) -> dict:
        r = self.rollout
        return {"degree": self.degree, "gradient_weight": self.gradient_weight,
                "fell": bool(r.fell), "survived_s": float(r.fall_time_s if r.fell else r.t_s[-1]),
                "cycles": int(r.cycles), "period_s": float(r.period_s),
                "orbit_rms_fraction": float(r.orbit_rms_fraction),
                "starts_fallen": int(sum(x.fell for x in self.rollouts)),
                "starts": len(self.rollouts), "score": float(self.score)}


def score(rollouts: tuple, reference_period_s: float, duration_s: float) -> float:
    """100 per fallen start, plus 10 × the run fractions they lost, plus the survivors' mean
    |period / reference − 1| + orbit RMS fraction (1 when none survived). Lower is better."""
    fallen = [r for r in rollouts if r.fell or not np.isfinite(r.period_s)]
    lost = sum(1.0 - (r.fall_time_s if np.isfinite(r.fall_time_s) else 0.0) / duration_s for r in fallen)
    alive = [r for r in rollouts if r not in fallen]
    quality = (float(np.mean([abs(r.period_s / reference_period_s - 1.0)
                              + (r.orbit_rms_fraction if np.isfinite(r.orbit_rms_fraction) else 1.0)
                              for r in alive])) if alive else 1.0)
    return 100.0 * len(fallen) + 10.0 * lost + quality


def select_field(robot: RobotModel, traj: RobotTrajectory, base: FieldSettings,
                 degrees: tuple[int, ...], gradient_weights: tuple[float, ...], cycles: int,
                 substeps: int, name: str, perturbed_starts: int = 2, fraction: float = 0.1,
                 seed: int = 1,
                 on_trial: Callable[[Trial], None] | None = None) -> tuple[Trial, list[Trial]]:
    """Fit and try every (degree, gradient weight); return the best trial and all of them."""
    trials: list[Trial] = []
    for degree in degrees:
        for gw in gradient_weights:
            field, lin = fit_field(robot, traj, replace(base, degree=degree, gradient_weight=gw))
            control = traj.period_s / lin.size
            sim = HybridSimSettings(duration_s=cycles * traj.period_s, step_s=control / substeps,
                                    control_period_s=control)
            starts = initial_states(lin.x_ref, perturbations=perturbed_starts, fraction=fraction,
                                    seed=seed)
            rolls = tuple(simulate_hybrid(robot, field, x0, sim, label=label, controller_name=name,
                                          x_ref=lin.x_ref) for label, x0 in starts)
            trial = Trial(degree=degree, gradient_weight=gw, field=field, rollouts=rolls,
                          score=score(rolls, traj.period_s, sim.duration_s))
            trials.append(trial)
            if on_trial:
                on_trial(trial)
    best = min(trials, key=lambda t: t.score)
    return best, trials
