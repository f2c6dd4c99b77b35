"""Choose the field's degree and gain weight by closed-loop trials on the Pinocchio hybrid model.

The thesis calls the polynomial degree a tuning knob. Here it is tuned by a rule, not by hand:
each candidate (degree, gradient weight) is fitted and run in closed loop on the hybrid model
(the optimiser's own model, not PyBullet, which stays the independent check) from the reference
start and from ``perturbed_starts`` perturbed ones (±``fraction`` of each coordinate's amplitude,
sign patterns from their own seed, so they are not the simulate stage's). The candidate whose
fewest starts fall wins, then the one whose falls come latest, then the smallest mean over the
surviving starts of |period / reference period − 1| + orbit RMS fraction (``score``).

With ``basin_starts`` > 0 the candidates are first ranked by their basin: the share of that many
random starts (uniform in x_ref[0] ± ``basin_fraction`` × amplitude, from ``basin_seed``, not the
simulate stage's seed) and of the box's 16 corners that run ``basin_cycles`` cycles on the
hybrid model without a fall (``pipeline.sim.trials.hybrid_sweep``, in parallel); ``score``
breaks ties. Only candidates whose reference start keeps the gait (no fall, period within 5 %)
are ranked by basin at all: a larger basin around another gait does not count. The candidates are then every combination of degree, gain weight, pull-back
horizon j, input ridge ε (how much torque the pull-back law may spend) and spread.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.field.build import FieldSettings, fit_field
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.model import RobotModel
from pipeline.sim.hybrid import HybridSimSettings, simulate_hybrid
from pipeline.sim.rollout import Rollout
from pipeline.sim.starts import corner_starts, initial_states, random_starts
from pipeline.sim.sweep import SweepBackend
from pipeline.sim.trials import hybrid_sweep


@dataclass(frozen=True)
class Trial:
    """One candidate: its settings, field, closed-loop rollouts (reference start first) and score
    (lower is better)."""

    degree: int
    gradient_weight: float
    field: AttractorField
    rollouts: tuple
    score: float
    basin_share: float = float("nan")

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
                "starts": len(self.rollouts), "score": float(self.score),
                "j": int(self.field.settings["j"]), "input_ridge": float(self.field.settings["input_ridge"]),
                "spread": float(self.field.settings["spread"]), "basin_share": float(self.basin_share)}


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


@dataclass(frozen=True)
class BasinTrials:
    """How the candidates' basins are measured (``basin_starts`` = 0: not at all)."""

    basin_starts: int = 0
    basin_seed: int = 2
    basin_fraction: float = 0.1
    basin_cycles: int = 10
    substeps: int = 3
    backend: SweepBackend = SweepBackend()


def basin_share(robot: RobotModel, field: AttractorField, period_s: float,
                trials: BasinTrials) -> float:
    """Share of the random starts and box corners surviving ``basin_cycles`` on the hybrid model."""
    x_ref = field.reference_x
    starts = (random_starts(x_ref, trials.basin_starts, trials.basin_fraction, trials.basin_seed)
              + corner_starts(x_ref, trials.basin_fraction))
    control = period_s / x_ref.shape[0]
    sim = HybridSimSettings(duration_s=trials.basin_cycles * period_s, step_s=control / trials.substeps,
                            control_period_s=control)
    outs = hybrid_sweep(robot.name, field, starts, sim, x_ref, trials.backend, orbit_distance=False)
    return float(np.mean([not o.fell for o in outs]))


def select_field(robot: RobotModel, traj: RobotTrajectory, base: FieldSettings,
                 degrees: tuple[int, ...], gradient_weights: tuple[float, ...], cycles: int,
                 substeps: int, name: str, perturbed_starts: int = 2, fraction: float = 0.1,
                 seed: int = 1,
                 on_trial: Callable[[Trial], None] | None = None, js: tuple[int, ...] = (),
                 input_ridges: tuple[float, ...] = (), spreads: tuple[float, ...] = (),
                 basin: BasinTrials = BasinTrials()) -> tuple[Trial, list[Trial]]:
    """Fit and try every candidate (module docstring); return the best trial and all of them."""
    trials: list[Trial] = []
    grid = itertools.product(degrees, gradient_weights, js or (base.j,),
                             input_ridges or (base.input_ridge,), spreads or (base.spread,))
    for degree, gw, j, ridge, spread in grid:
        settings = replace(base, degree=degree, gradient_weight=gw, j=j, input_ridge=ridge,
                           spread=spread)
        field, lin = fit_field(robot, traj, settings)
        control = traj.period_s / lin.size
        sim = HybridSimSettings(duration_s=cycles * traj.period_s, step_s=control / substeps,
                                control_period_s=control)
        starts = initial_states(lin.x_ref, perturbations=perturbed_starts, fraction=fraction,
                                seed=seed)
        rolls = tuple(simulate_hybrid(robot, field, x0, sim, label=label, controller_name=name,
                                      x_ref=lin.x_ref) for label, x0 in starts)
        share = (basin_share(robot, field, traj.period_s, basin)
                 if basin.basin_starts > 0 else float("nan"))
        trial = Trial(degree=degree, gradient_weight=gw, field=field, rollouts=rolls,
                      score=score(rolls, traj.period_s, sim.duration_s), basin_share=share)
        trials.append(trial)
        if on_trial:
            on_trial(trial)
    best = min(trials, key=lambda t: (0 if _keeps_the_gait(t, traj.period_s) else 1,
                                      -t.basin_share if np.isfinite(t.basin_share) else 0.0, t.score))
    return best, trials


def _keeps_the_gait(trial: Trial, period_s: float, tolerance: float = 0.05) -> bool:
    """The reference start does not fall and its period is within ``tolerance`` of the reference:
    a large basin around a different gait does not count."""
    r = trial.rollout
    return (not r.fell) and bool(np.isfinite(r.period_s)) and abs(r.period_s / period_s - 1.0) <= tolerance
