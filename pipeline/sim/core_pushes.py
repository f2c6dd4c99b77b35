"""The largest horizontal push a state-feedback field of any robot description recovers from in
PyBullet, by bisection; and one model-error run.

A trial runs the field (``field_runs.FieldLaw``) from the motion's first knot and pushes it
(``core_disturbances.CorePush``, on the base link's centre of mass) after k = ``after_cycles``
whole periods T of the motion for the run to settle, at the phase φ of the next: by the motion's
clock, at run time (k + φ) T (``core_disturbances.push_time_s`` says what that phase means for a
field on its own pace); or, with the trial's ``body_clock`` (``pipeline.sim.body_phase``), at the
first instant after k T at which the unpushed run's own phase — its state's nearest point on the
motion's cycle — passes φ: the pushed run is the unpushed one up to the push, so the push meets the
body at its phase φ whatever its pace. The run goes on to (k + 1 + R) T, R = ``recovery_cycles``.
The push is recovered when the run does not fall and walks, counted by ``field_runs.walked_cycles``
(a walk by its travel, a motion in place by its oscillations), at least n₀ − 1 whole cycles, n₀
those of the same run unpushed (run first, once per field and shared by its bisections): one cycle
of allowance, the push's own, in which the pace may lag — so a robot knocked into standing still, or into shuffling at a fraction of the pace, has not recovered even
when it stays up, while a field whose own pace differs from the motion's (which the unpushed run
shows) is not failed for it. An unpushed run that falls before the push time leaves the bisection
undefined (NaN); one that falls after it fails every impulse (0 recovered).

Bisection (``bisect_impulse``, recovery assumed monotone in the impulse): first ``max_ns`` itself;
recovered, the answer is ``max_ns`` (not bracketed above); else ``iterations`` halvings of [0,
``max_ns``], so the largest recovered impulse found is within ``max_ns / 2^iterations`` below the
smallest failed one. Directions: +1 (world +x, the walk's forward) and −1.

Measured on the tap dancer's core field (``tapdance-small`` with σ 0.1, ε 0.3, k = 3, R = 10, [0, 0.5] N·s in
6 halvings; the unpushed run walks 12 of its 14 periods, pace 0.85): largest recovered +x / −x
0.297 / 0.258 N·s at φ 0.1, 0.164 / ≥ 0.5 at 0.25, **0.031** / 0.438 at 0.4, 0.477 / 0.227 at
0.75 — every failure a fall (the leg touching the floor) but −x at 0.4, which stayed up but rocked only
5 cycles. Model errors, 34 periods (the nominal run: 29 cycles): masses ×0.9, ×1.1, friction ×0.7,
×1.3: 29 cycles each; the leg (base link) ×1.1: 34; the leg ×0.9 fell at 1.96 s. 21 min for
the whole ``validate_field`` on two cores shared with another job, of which the trials took about 5.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from pipeline.robots.multibody import load_multibody
from pipeline.sim.body_phase import BodyClock
from pipeline.sim.core_disturbances import (CoreModelError, CorePush, PushHook, apply_model_error,
                                            push_time_s)
from pipeline.sim.field_runs import FieldLaw, WalkRun, run_law
from pipeline.sim.multibody_bullet import BulletWorld
from pipeline.sim.push_energy import PushEnergy, push_energy, standing_contact


@dataclass(frozen=True)
class Bisection:
    """``largest_recovered`` (0 if none), ``smallest_failed`` (NaN when ``max`` was recovered),
    ``trials`` (K, 2): every value tried and whether it was recovered (1/0), in order; ``reason``:
    why the run at ``smallest_failed`` failed ("" when none did)."""

    largest_recovered: float
    smallest_failed: float
    trials: np.ndarray
    reason: str


def bisect_impulse(recovered: Callable[[float], tuple[bool, str]], max_value: float,
                   iterations: int) -> Bisection:
    """Bisect ``recovered(value) → (ok, why)`` on [0, ``max_value``] (module docstring)."""
    if not (max_value > 0.0 and iterations >= 0):
        raise ValueError(f"max {max_value}, iterations {iterations}: need max > 0, iterations ≥ 0")
    ok, why = recovered(max_value)
    tried = [(max_value, ok)]
    if ok:
        return Bisection(max_value, math.nan, np.array(tried, dtype=float), "")
    lo, hi, reason = 0.0, max_value, why
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        ok, why = recovered(mid)
        tried.append((mid, ok))
        if ok:
            lo = mid
        else:
            hi, reason = mid, why
    return Bisection(lo, hi, np.array(tried, dtype=float), reason)


@dataclass(frozen=True)
class FieldTrial:
    """What a trial runs: the field from (q0, v0) in the robot's world. ``control_period_s``: the
    field's sampling [s]; ``period_s``, ``travel_m``, ``reference_q``: the motion's period [s],
    travel per period [m] and cycle of positions (``walked_cycles``); ``body_clock``: the
    motion's cycle to time pushes by the body's own phase (``body_phase``; None: by the motion's
    clock, module docstring)."""

    robot: str
    field: Any
    control_period_s: float
    q0: Any
    v0: Any
    period_s: float
    travel_m: float
    reference_q: Any
    log_every: int = 1000
    body_clock: BodyClock | None = None


@dataclass(frozen=True)
class CorePushTask:
    """One bisection: ``direction`` ±1 along world x at ``phase`` of cycle ``after_cycles``;
    ``unpushed``: the trial's run unpushed over the same time (``run_unpushed``), shared by every
    bisection of one field (None: the task runs it itself — the runs are deterministic, so the
    result is the same); ``mid_stance``: the phase is the middle of a stance (carried to the
    result)."""

    trial: FieldTrial
    direction: int
    phase: float
    max_ns: float
    iterations: int
    after_cycles: int
    recovery_cycles: int
    link: str = ""
    unpushed: Any = None
    mid_stance: bool = False


@dataclass(frozen=True)
class CorePushSearch:
    """One bisection's result: ``direction`` ±1, ``phase``; the largest recovered and smallest
    failed impulse [N·s] (``Bisection``; both NaN when the unpushed run fell before the push time);
    ``trials`` (K, 2) impulses tried [N·s] and recovered (1/0); ``fall_reason``: why the run at
    the smallest failed impulse failed; ``unpushed_cycles``: n₀, the cycles of the run unpushed
    (module docstring), −1 when it fell before the push time; ``time_s``: the push's run time [s]
    (NaN: not pushed); ``energy``: at the unpushed run's state then, what the largest recovered
    and smallest failed pushes give the body against its barrier to tipping over its stance point
    (``push_state_energy``; None: not on one sticking point, or a push on a link other than the
    base's, which the energy figures do not model); ``mid_stance``: the phase is the
    middle of a stance (``validate_field``'s ``push_mid_stance``)."""

    direction: int
    phase: float
    largest_recovered_ns: float
    smallest_failed_ns: float
    trials: np.ndarray
    fall_reason: str
    unpushed_cycles: int = -1
    time_s: float = math.nan
    energy: PushEnergy | None = None
    mid_stance: bool = False

    @property
    def label(self) -> str:
        return (f"{'+' if self.direction > 0 else '−'}x at phase {self.phase:.4g}"
                + (" (mid-stance)" if self.mid_stance else ""))


def _run(trial: FieldTrial, cycles: float, error: CoreModelError | None = None,
         push: CorePush | None = None) -> tuple[WalkRun, float]:
    law = FieldLaw(trial.field, trial.control_period_s)
    hook = PushHook(push) if push is not None else None
    with BulletWorld(trial.robot) as world:
        if error is not None:
            apply_model_error(world, error)
        r = run_law(world, law, "push" if push else (error.label if error else "nominal"),
                    trial.q0, trial.v0, cycles, trial.period_s, trial.travel_m, trial.log_every,
                    trial.reference_q, before_step=hook)
    return r, (hook.applied_time_s if hook is not None else math.nan)


class _NotReached(Exception):
    pass


BODY_PHASE_LOG_EVERY = 2
"""Physics steps per logged sample of the unpushed run when pushes are timed by the body's phase
(1 ms at the 0.5 ms step: the timing's resolution)."""


def run_unpushed(trial: FieldTrial, after_cycles: int, recovery_cycles: int) -> WalkRun:
    """The trial's run without a push over a bisection's run time, (k + 1 + R) periods (module
    docstring): what every push of one field is judged against, and, with a ``body_clock``, what
    the pushes are timed on (logged every ``BODY_PHASE_LOG_EVERY`` steps; the logging does not
    change the run)."""
    if trial.body_clock is not None:
        trial = replace(trial, log_every=BODY_PHASE_LOG_EVERY)
    return _run(trial, float(after_cycles + 1 + recovery_cycles))[0]


def push_time(trial: FieldTrial, unpushed: WalkRun, after_cycles: int, phase: float) -> float:
    """The run time of a push [s] (module docstring): (k + φ) T by the motion's clock, or with a
    ``body_clock`` the first instant after k T at which the unpushed run's own phase passes φ (NaN
    when it does not before the run ends or falls)."""
    if trial.body_clock is None:
        return push_time_s(after_cycles, phase, trial.period_s)
    run = unpushed.run
    return trial.body_clock.crossing_time(run.t_s, np.hstack([run.q, run.v]), after_cycles * trial.period_s, phase)


def run_core_push_search(task: CorePushTask) -> CorePushSearch:
    """Bisect the impulse for one direction and phase (module docstring; a sweep task)."""
    total = float(task.after_cycles + 1 + task.recovery_cycles)
    base = task.unpushed if task.unpushed is not None else run_unpushed(task.trial, task.after_cycles,
                                                                        task.recovery_cycles)
    t_push = push_time(task.trial, base, task.after_cycles, task.phase)
    if math.isnan(t_push) or (base.run.fell and base.run.fall_time_s <= t_push):
        why = (f"the unpushed run fell at {base.run.fall_time_s:.2f} s, before the push: {base.run.fall_reason}"
               if base.run.fell else f"the unpushed run did not reach its phase {task.phase:g} after "
                                     f"{task.after_cycles} periods")
        return CorePushSearch(task.direction, task.phase, math.nan, math.nan, np.zeros((0, 2)), why,
                              mid_stance=task.mid_stance)
    need = base.cycles - 1

    def recovered(impulse: float) -> tuple[bool, str]:
        push = CorePush(impulse_ns=task.direction * impulse, time_s=t_push, link=task.link)
        r, _ = _run(task.trial, total, push=push)
        if r.run.fell:
            return False, f"fell at {r.run.fall_time_s:.2f} s: {r.run.fall_reason}"
        if r.cycles < need:
            return False, f"walked {r.cycles} cycles, the unpushed run {base.cycles}"
        return True, ""

    b = bisect_impulse(recovered, task.max_ns, task.iterations)
    return CorePushSearch(task.direction, task.phase, b.largest_recovered, b.smallest_failed,
                          b.trials, b.reason, int(base.cycles), t_push,
                          None if task.link else push_state_energy(task.trial.robot, base, t_push,
                                                                   (b.largest_recovered, b.smallest_failed)),
                          task.mid_stance)


def push_state_energy(robot: str, unpushed: WalkRun, t_push: float, impulses_ns) -> PushEnergy | None:
    """What the pushes of ``impulses_ns`` [N·s] (their sizes; NaN and 0 left out) give the body
    at the unpushed run's last logged state at or before ``t_push`` [s], against its tipping
    barrier (``pipeline.sim.push_energy``); None when it stands then on anything but one sticking
    point (the contacts with a normal force), or no impulse is left."""
    run = unpushed.run
    t = np.asarray(run.t_s, float)
    ok = np.isfinite(np.asarray(run.q, float)).all(axis=1) & (t <= t_push + 1e-12)
    sizes = sorted({abs(float(x)) for x in impulses_ns if math.isfinite(x) and x != 0.0})
    if not ok.any() or not sizes:
        return None
    i = int(np.nonzero(ok)[0][-1])
    mb = load_multibody(robot)
    loaded = [c for c, f in zip(run.contact_names, np.asarray(run.normal_force_n)[i]) if f > 0.0]
    contact = standing_contact(mb, loaded)
    if contact is None:
        return None
    return push_energy(mb, contact, np.asarray(run.q[i], float), np.asarray(run.v[i], float), sizes)


@dataclass(frozen=True)
class ModelErrorTask:
    """One model-error run: ``cycles`` periods of the trial under ``error``."""

    trial: FieldTrial
    error: CoreModelError
    cycles: float


def run_model_error(task: ModelErrorTask) -> WalkRun:
    """The field run from the trial's start in a world with ``task.error`` (a sweep task)."""
    return _run(task.trial, task.cycles, error=task.error)[0]
