"""The largest horizontal push the controller recovers from, found by bisection in PyBullet.

A push is an impulse along world x on the leg's centre of mass (``disturbances.Push``), given
``after_switch`` cycles into a run from the reference start, at a phase of the cycle. The run
goes on for ``recovery_cycles`` cycles after the push; the push counts as recovered when the run
does not fall. For one direction and phase, the impulse is bisected between 0 and ``max_ns``
(recovery assumed monotone in the impulse): first ``max_ns`` itself, then ``iterations`` halvings,
so the answer is bracketed to ``max_ns / 2^iterations``.

Outward means towards the stance foot's side (the way the body would tip over it): +x in right
stance (the right foot is on the +x side), −x in left stance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from pipeline.sim.bullet import BulletSettings, simulate_pybullet
from pipeline.sim.disturbances import Push


@dataclass(frozen=True)
class PushTask:
    """One bisection: ``direction`` ±1 along world x, ``phase`` of the cycle after the switch."""

    robot: str
    controller: Callable
    x0: np.ndarray
    settings: BulletSettings
    x_ref: np.ndarray
    period_s: float
    direction: int
    phase: float
    max_ns: float
    iterations: int
    after_switch: int
    recovery_cycles: int


@dataclass(frozen=True)
class PushSearch:
    """The result of one bisection.

    Fields:
        direction: ±1 along world x; phase: fraction of the cycle after a left → right switch.
        outward: whether the push points towards the stance foot's side (module docstring).
        largest_recovered_ns: the largest impulse tried that was recovered [N·s] (0 if none;
            NaN when the run never reached the push).
        smallest_failed_ns: the smallest that was not [N·s] (NaN when ``max_ns`` was recovered).
        trials: (K, 2) every impulse tried [N·s] and whether it was recovered (1/0), in order.
        fall_reason: why the run at ``smallest_failed_ns`` fell ("" when none did).
    """

    direction: int
    phase: float
    outward: bool
    largest_recovered_ns: float
    smallest_failed_ns: float
    trials: np.ndarray
    fall_reason: str

    @property
    def label(self) -> str:
        side = "outward" if self.outward else "inward"
        return f"{'+' if self.direction > 0 else '−'}x ({side}) at phase {self.phase:g}"


class _NotApplied(Exception):
    """The run never reached the push (it fell or stopped stepping first)."""


def _recovered(task: PushTask, impulse_ns: float) -> tuple[bool, str]:
    push = Push(impulse_ns=impulse_ns * task.direction, after_switch=task.after_switch,
                phase=task.phase, period_s=task.period_s)
    duration = (task.after_switch + 1 + task.recovery_cycles) * task.period_s
    events: dict = {}
    r = simulate_pybullet(task.robot, task.controller, task.x0,
                          replace(task.settings, duration_s=duration), label="push",
                          controller_name="optimised", x_ref=task.x_ref, push=push, events=events)
    if math.isnan(events.get("push_time_s", math.nan)):
        raise _NotApplied(f"the run {'fell' if r.fell else 'stopped stepping'} before the push "
                          f"({r.cycles} cycles)")
    return (not r.fell), r.fall_reason


def run_push_search(task: PushTask) -> PushSearch:
    """Bisect the impulse for one direction and phase (module docstring). When the run never
    reaches the push, both bounds are NaN and ``fall_reason`` says why."""
    tried = []
    try:
        ok, why = _recovered(task, task.max_ns)
    except _NotApplied as exc:
        return PushSearch(direction=task.direction, phase=task.phase,
                          outward=(task.direction > 0) == (task.phase < 0.5),
                          largest_recovered_ns=math.nan, smallest_failed_ns=math.nan,
                          trials=np.zeros((0, 2)), fall_reason=str(exc))
    tried.append((task.max_ns, ok))
    lo, hi, reason = 0.0, (math.nan if ok else task.max_ns), ("" if ok else why)
    if ok:
        lo = task.max_ns
    else:
        for _ in range(task.iterations):
            mid = 0.5 * (lo + hi)
            ok, why = _recovered(task, mid)
            tried.append((mid, ok))
            if ok:
                lo = mid
            else:
                hi, reason = mid, why
    outward = (task.direction > 0) == (task.phase < 0.5)
    return PushSearch(direction=task.direction, phase=task.phase, outward=outward,
                      largest_recovered_ns=lo, smallest_failed_ns=hi,
                      trials=np.array(tried, dtype=float), fall_reason=reason)
