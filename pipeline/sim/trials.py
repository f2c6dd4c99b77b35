"""The tasks a sweep hands to its workers, and the functions that run them.

Each task is a small frozen dataclass (robot name, field, starts, settings) that pickles to a
worker process or a Ray node; each function is module level, loads what it needs there (robots
are cached per process) and returns plain results. ``hybrid_sweep`` splits a list of starts into
tasks and gathers the results in the starts' order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from pipeline.robots.model import load_robot
from pipeline.sim.batch_flow import BatchFlow
from pipeline.sim.batch_hybrid import simulate_batch
from pipeline.sim.hybrid import HybridSimSettings
from pipeline.sim.outcome import TrialOutcome
from pipeline.sim.sweep import SweepBackend, chunks, run_tasks

_FLOWS: dict[str, BatchFlow] = {}
CHUNK = 32
"""Hybrid starts per lockstep batch. Fixed, so that the batches (and so every floating-point
operation) are the same whichever backend and however many workers run them."""


def batch_flow(robot_name: str) -> BatchFlow:
    """The checked ``BatchFlow`` of a robot, built once per process."""
    if robot_name not in _FLOWS:
        _FLOWS[robot_name] = BatchFlow(load_robot(robot_name))
    return _FLOWS[robot_name]


@dataclass(frozen=True)
class HybridTask:
    """Starts x0 (k, 4) with their labels, run in lockstep on the hybrid model."""

    robot: str
    controller: Callable
    x0: np.ndarray
    labels: tuple
    settings: HybridSimSettings
    x_ref: np.ndarray
    orbit_distance: bool = True


def run_hybrid_task(task: HybridTask) -> list[TrialOutcome]:
    return simulate_batch(load_robot(task.robot), task.controller, task.x0, task.settings,
                          task.x_ref, list(task.labels), batch_flow(task.robot),
                          orbit_distance=task.orbit_distance)


def hybrid_sweep(robot: str, controller: Callable, starts: Sequence[tuple[str, np.ndarray]],
                 settings: HybridSimSettings, x_ref: np.ndarray, backend: SweepBackend,
                 orbit_distance: bool = True) -> list[TrialOutcome]:
    """Every start on the hybrid model, in lockstep batches of about ``CHUNK``; outcomes in start
    order."""
    if not starts:
        return []
    parts = chunks(list(starts), -(-len(starts) // CHUNK))
    tasks = [HybridTask(robot=robot, controller=controller,
                        x0=np.array([x for _, x in part]), labels=tuple(lab for lab, _ in part),
                        settings=settings, x_ref=np.asarray(x_ref), orbit_distance=orbit_distance)
             for part in parts]
    return [o for res in run_tasks(run_hybrid_task, tasks, backend) for o in res]
