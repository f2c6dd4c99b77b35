"""The controller's robustness, measured: many random starts on both models, the box's corners,
pushes, model errors and basin slices — what the simulate stage adds to the reference runs.

Every figure is a closed-loop trial of the unchanged field; nothing is fitted to these starts
(the field's own selection draws its starts from another seed). Trials run in parallel on the
sweep backend (``pipeline.sim.sweep``); the results do not depend on which.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.sim.basin_map import SLICES, basin_map
from pipeline.sim.bullet import BulletSettings
from pipeline.sim.hybrid import HybridSimSettings
from pipeline.sim.model_errors import model_errors
from pipeline.sim.pushes import PushTask, run_push_search
from pipeline.sim.starts import corner_starts, random_starts
from pipeline.sim.sweep import SweepBackend, run_tasks
from pipeline.sim.trials import BulletTask, bullet_sweep, hybrid_sweep


@dataclass(frozen=True)
class RobustnessPlan:
    """What to measure (the ``[simulate]`` table's robustness keys; see ``stages.simulate``).

    seed: random starts' seed; fraction: half-width of the start box / amplitude;
    hybrid_starts, pybullet_starts: random starts per model; corners: also the box's 16 corners;
    cycles: periods per start run; hybrid_step_s, control_period_s [s]; push_phases: fractions of
    the cycle after a left → right switch; push_max_ns [N·s], push_iterations, push_after_switch,
    push_recovery_cycles: the bisection (``pushes``); mass_fraction, friction_fraction: the model
    errors; map_points, map_fraction, map_cycles: the basin slices (``basin_map``).
    """

    seed: int
    fraction: float
    hybrid_starts: int
    pybullet_starts: int
    corners: bool
    cycles: int
    hybrid_step_s: float
    control_period_s: float
    push_phases: tuple
    push_max_ns: float
    push_iterations: int
    push_after_switch: int
    push_recovery_cycles: int
    mass_fraction: float
    friction_fraction: float
    map_points: int
    map_fraction: float
    map_cycles: int


@dataclass(frozen=True)
class Robustness:
    """The measured robustness of one controller.

    Fields:
        hybrid_random, hybrid_corners: outcomes on the Pinocchio hybrid model.
        pybullet_random, pybullet_corners: outcomes in PyBullet.
        pushes: one ``PushSearch`` per (direction, phase).
        model_errors: PyBullet outcomes from the reference start, labelled by the error.
        basin_maps: ``BasinMap`` slices on the hybrid model.
        plan: the ``RobustnessPlan`` as a dict (seed, counts, sizes).
    """

    hybrid_random: tuple
    hybrid_corners: tuple
    pybullet_random: tuple
    pybullet_corners: tuple
    pushes: tuple
    model_errors: tuple
    basin_maps: tuple
    plan: dict


def survivors(outcomes: tuple, min_cycles: int) -> int:
    """How many outcomes completed ``min_cycles`` without a fall."""
    return sum(1 for o in outcomes if o.survived(min_cycles))


def measure(robot: str, controller: Callable, x_ref: np.ndarray, period_s: float,
            bullet: BulletSettings, plan: RobustnessPlan, backend: SweepBackend,
            log: Callable[[str], None] = lambda s: None) -> tuple[Robustness, list]:
    """Every trial of ``plan``; returns the ``Robustness`` and the logged PyBullet rollouts of the
    reference start and the first five random starts (for figures and the recording)."""
    rnd = random_starts(x_ref, max(plan.hybrid_starts, plan.pybullet_starts), plan.fraction, plan.seed)
    corners = corner_starts(x_ref, plan.fraction) if plan.corners else []
    hybrid = HybridSimSettings(duration_s=plan.cycles * period_s, step_s=plan.hybrid_step_s,
                               control_period_s=plan.control_period_s)
    h_out = hybrid_sweep(robot, controller, rnd[:plan.hybrid_starts] + corners, hybrid, x_ref, backend)
    log(f"hybrid model: {len(h_out)} starts run")

    tasks = [BulletTask(robot, controller, x_ref[0], "reference", bullet, x_ref, keep_rollout=True)]
    tasks += [BulletTask(robot, controller, x, lab, bullet, x_ref, keep_rollout=i < 5)
              for i, (lab, x) in enumerate(rnd[:plan.pybullet_starts])]
    tasks += [BulletTask(robot, controller, x, lab, bullet, x_ref) for lab, x in corners]
    errors = model_errors(plan.mass_fraction, plan.friction_fraction)
    tasks += [BulletTask(robot, controller, x_ref[0], e.label, bullet, x_ref, scale=e) for e in errors]
    p_out = bullet_sweep(tasks, backend)
    log(f"PyBullet: {len(p_out)} runs")
    n_rnd = plan.pybullet_starts
    rollouts = [r.rollout for r in p_out if r.rollout is not None]

    push_tasks = [PushTask(robot=robot, controller=controller, x0=x_ref[0], settings=bullet,
                           x_ref=x_ref, period_s=period_s, direction=d, phase=float(ph),
                           max_ns=plan.push_max_ns, iterations=plan.push_iterations,
                           after_switch=plan.push_after_switch,
                           recovery_cycles=plan.push_recovery_cycles)
                  for ph in plan.push_phases for d in (+1, -1)]
    pushes = run_tasks(run_push_search, push_tasks, backend)
    log(f"pushes: {len(pushes)} bisections")

    maps = tuple(basin_map(robot, controller, x_ref, axes, plan.map_fraction, plan.map_points,
                           plan.map_cycles, period_s, plan.hybrid_step_s, plan.control_period_s,
                           backend) for axes in SLICES) if plan.map_points > 0 else ()
    n_h = plan.hybrid_starts
    result = Robustness(
        hybrid_random=tuple(h_out[:n_h]), hybrid_corners=tuple(h_out[n_h:]),
        pybullet_random=tuple(r.outcome for r in p_out[1:1 + n_rnd]),
        pybullet_corners=tuple(r.outcome for r in p_out[1 + n_rnd:1 + n_rnd + len(corners)]),
        pushes=tuple(pushes),
        model_errors=tuple(r.outcome for r in p_out[1 + n_rnd + len(corners):]),
        basin_maps=maps,
        plan={k: (list(v) if isinstance(v, tuple) else v) for k, v in plan.__dict__.items()})
    return result, rollouts

