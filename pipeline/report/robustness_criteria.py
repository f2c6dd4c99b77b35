"""Criteria on the optimised controller's robustness (``pipeline.sim.robustness.Robustness``).

Gating (group ``"robustness"``): the fraction of random starts that complete ``min_cycles``
on the hybrid model and in PyBullet (≥ ``min_survival_fraction``); the largest push recovered at
mid stance (phases 0.25 and 0.75 of the cycle, the smaller of the two) outward and inward
(≥ ``min_push_ns``); every model error surviving ``min_cycles``. Informational: the box's
corners on both models, the pushes at the other phases, and each basin slice's surviving share.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.report.criteria import GROUP_ROBUSTNESS, Criterion, criterion
from pipeline.sim.robustness import Robustness, survivors

MID_STANCE_PHASES = (0.25, 0.75)


def _fraction(outcomes: tuple, min_cycles: int) -> float:
    return survivors(outcomes, min_cycles) / len(outcomes) if outcomes else float("nan")


def _starts(params: Any, rb: Robustness, kind: str, engine: str, outcomes: tuple, gating: bool) -> Criterion:
    plan = rb.plan
    n = int(params.min_cycles)
    box = f"±{100 * plan['fraction']:g} % of each coordinate's amplitude around the reference start"
    what = (f"{len(outcomes)} random starts uniform in {box}, seed {plan['seed']}" if kind == "random"
            else f"the {len(outcomes)} corners of the box {box}")
    return criterion(f"robust.{engine}.{kind}_survival",
                     f"share of {what} that completed ≥ {n} cycles ({survivors(outcomes, n)} of "
                     f"{len(outcomes)}; {'Pinocchio hybrid model' if engine == 'hybrid' else 'PyBullet'})",
                     _fraction(outcomes, n), float(params.min_survival_fraction), ">=", "",
                     GROUP_ROBUSTNESS, gating)


def _push(params: Any, rb: Robustness, outward: bool, phases: tuple, gating: bool, stem: str) -> Criterion | None:
    found = [p for p in rb.pushes if p.outward == outward and any(abs(p.phase - q) < 1e-9 for q in phases)]
    if not found:
        return None
    value = min(p.largest_recovered_ns for p in found)
    where = ", ".join(f"{p.phase:g}: {p.largest_recovered_ns:.3f}" for p in found)
    side = "outward (towards the stance foot)" if outward else "inward (towards the swing foot)"
    plan = rb.plan
    return criterion(f"robust.push.{stem}_{'outward' if outward else 'inward'}",
                     f"largest horizontal impulse on the leg's centre of mass, {side}, recovered "
                     f"(no fall in {plan['push_recovery_cycles']} cycles after it) at phase(s) "
                     f"{where} N·s (bisection on [0, {plan['push_max_ns']:g}] N·s, "
                     f"{plan['push_iterations']} halvings; PyBullet)",
                     value, float(params.min_push_ns), ">=", "N·s", GROUP_ROBUSTNESS, gating)


def robustness_criteria(params: Any, rb: Robustness | None) -> list[Criterion]:
    """Every robustness criterion (empty when nothing was measured); the gating ones gate only
    when ``params.robustness_gating``."""
    if rb is None:
        return []
    gate = bool(getattr(params, "robustness_gating", True))
    out = [_starts(params, rb, "random", "hybrid", rb.hybrid_random, gate),
           _starts(params, rb, "random", "pybullet", rb.pybullet_random, gate)]
    if rb.hybrid_corners:
        out.append(_starts(params, rb, "corner", "hybrid", rb.hybrid_corners, False))
    if rb.pybullet_corners:
        out.append(_starts(params, rb, "corner", "pybullet", rb.pybullet_corners, False))
    others = tuple(sorted({float(p.phase) for p in rb.pushes} - set(MID_STANCE_PHASES)))
    for outward in (True, False):
        out.append(_push(params, rb, outward, MID_STANCE_PHASES, gate, "mid_stance"))
        out.append(_push(params, rb, outward, others, False, "other_phases"))
    n = int(params.min_cycles)
    for o in rb.model_errors:
        key = o.label.replace(" ", "_").replace("×", "x").replace("/", "_").replace("(", "").replace(")", "")
        out.append(criterion(f"robust.model_error.{key}",
                             f"{o.label}: completed ≥ {n} cycles from the reference start "
                             f"({o.cycles} cycles{', fell: ' + o.fall_reason if o.fell else ''}; PyBullet)",
                             o.survived(n), True, ">=", "", GROUP_ROBUSTNESS, gate))
    for m in rb.basin_maps:
        axes = "_".join(str(int(a)) for a in m.axes)
        out.append(criterion(f"robust.basin_map.{axes}",
                             f"share of the {m.survived.size} starts of the {m.title} slice "
                             f"(±{100 * m.fraction:g} % of amplitude) with no fall in {m.cycles} cycles "
                             f"(Pinocchio hybrid model)",
                             float(np.mean(m.survived)), float(params.min_survival_fraction), ">=", "",
                             GROUP_ROBUSTNESS, False))
    return [c for c in out if c is not None]
