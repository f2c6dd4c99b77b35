"""Choose the field's degree and gain weight by closed-loop trials on the Pinocchio hybrid model.

The thesis calls the polynomial degree a tuning knob. Here it is tuned by a rule, not by hand:
each candidate (degree, gradient weight) is fitted and run in closed loop on the hybrid model
(the optimiser's own model, not PyBullet, which stays the independent check) from the reference
start; the candidate that survives longest wins, ties broken by the smallest
|period / reference period − 1| + orbit RMS fraction.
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


@dataclass(frozen=True)
class Trial:
    """One candidate: its settings, field, closed-loop rollout and score (lower is better)."""

    degree: int
    gradient_weight: float
    field: AttractorField
    rollout: Rollout
    score: float

    def summary(self) -> dict:
        r = self.rollout
        return {"degree": self.degree, "gradient_weight": self.gradient_weight,
                "fell": bool(r.fell), "survived_s": float(r.fall_time_s if r.fell else r.t_s[-1]),
                "cycles": int(r.cycles), "period_s": float(r.period_s),
                "orbit_rms_fraction": float(r.orbit_rms_fraction), "score": float(self.score)}


def score(rollout: Rollout, reference_period_s: float, duration_s: float) -> float:
    """Survival first (a fall scores 10 + the fraction of the run lost), then period and orbit error."""
    if rollout.fell or not np.isfinite(rollout.period_s):
        lived = rollout.fall_time_s if np.isfinite(rollout.fall_time_s) else 0.0
        return 10.0 + (1.0 - lived / duration_s)
    rms = rollout.orbit_rms_fraction if np.isfinite(rollout.orbit_rms_fraction) else 1.0
    return abs(rollout.period_s / reference_period_s - 1.0) + rms


def select_field(robot: RobotModel, traj: RobotTrajectory, base: FieldSettings,
                 degrees: tuple[int, ...], gradient_weights: tuple[float, ...], cycles: int,
                 substeps: int, name: str,
                 on_trial: Callable[[Trial], None] | None = None) -> tuple[Trial, list[Trial]]:
    """Fit and try every (degree, gradient weight); return the best trial and all of them."""
    trials: list[Trial] = []
    for degree in degrees:
        for gw in gradient_weights:
            field, lin = fit_field(robot, traj, replace(base, degree=degree, gradient_weight=gw))
            control = traj.period_s / lin.size
            sim = HybridSimSettings(duration_s=cycles * traj.period_s, step_s=control / substeps,
                                    control_period_s=control)
            roll = simulate_hybrid(robot, field, lin.x_ref[0], sim, label="reference",
                                   controller_name=name, x_ref=lin.x_ref)
            trial = Trial(degree=degree, gradient_weight=gw, field=field, rollout=roll,
                          score=score(roll, traj.period_s, sim.duration_s))
            trials.append(trial)
            if on_trial:
                on_trial(trial)
    best = min(trials, key=lambda t: t.score)
    return best, trials
