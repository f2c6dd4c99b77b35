"""Validation criteria as data: each figure of merit, its threshold, and whether it met it.

A criterion is a value compared with a threshold:

- ``"<="``: passes when ``value <= threshold``;
- ``">="``: passes when ``value >= threshold`` (a yes/no criterion has a bool value and the
  threshold ``True``: it passes only when the value is ``True``);
- ``"in"``: passes when ``threshold[0] <= value <= threshold[1]`` (closed interval).

A value that is missing or NaN fails, whatever the comparison: nothing passes silently.

Each report's criteria module names its own groups (``Criterion.group``: a report section and a
JUnit test suite). Only gating criteria decide whether the run passes (``all_gating_passed``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

COMPARISONS = ("<=", ">=", "in")


@dataclass(frozen=True)
class Criterion:
    """One validation criterion and its outcome.

    Attributes:
        id: stable dotted name, e.g. ``"motion.eom_residual_max"``, ``"baseline.pybullet.reference_cycles"``.
        description: one sentence saying what is measured.
        value: the measured figure (float, int, or bool for yes/no criteria); NaN when unavailable.
        threshold: a number, ``True`` for yes/no criteria, or ``(low, high)`` for ``"in"``.
        comparison: ``"<="``, ``">="`` or ``"in"``.
        unit: unit of value and threshold (``"N·m"``, ``"m"``, ``"cycles"``, ``""``…).
        passed: whether the value met the threshold (always False for a NaN value).
        group: the report section it belongs to (its JUnit test suite), e.g. ``"optimised motion"``.
        gating: whether this criterion decides the run's pass/fail; informational ones do not.
    """

    id: str
    description: str
    value: Any
    threshold: Any
    comparison: str
    unit: str
    passed: bool
    group: str
    gating: bool = True


def is_missing(value: Any) -> bool:
    """True for None, NaN, or anything that is not a finite-or-infinite number or a bool."""
    if isinstance(value, (bool, np.bool_)):
        return False
    try:
        return math.isnan(float(value))
    except (TypeError, ValueError):
        return True


def compare(value: Any, threshold: Any, comparison: str) -> bool:
    """Whether ``value`` meets ``threshold`` under ``comparison``; a missing/NaN value never does."""
    if comparison not in COMPARISONS:
        raise ValueError(f"unknown comparison {comparison!r}; valid choices: {', '.join(COMPARISONS)}")
    if is_missing(value):
        return False
    if isinstance(threshold, (bool, np.bool_)):
        if comparison != ">=":
            raise ValueError("a yes/no criterion uses comparison '>=' with threshold True")
        return bool(value) >= bool(threshold)
    if comparison == "in":
        low, high = threshold
        if is_missing(low) or is_missing(high):
            return False
        return float(low) <= float(value) <= float(high)
    if is_missing(threshold):
        return False
    if comparison == "<=":
        return float(value) <= float(threshold)
    return float(value) >= float(threshold)


def criterion(id: str, description: str, value: Any, threshold: Any, comparison: str, unit: str,
              group: str, gating: bool = True) -> Criterion:
    """Build a ``Criterion``, computing ``passed`` (NaN/missing → failed)."""
    if isinstance(value, (np.bool_,)):
        value = bool(value)
    elif isinstance(value, (np.integer,)):
        value = int(value)
    elif isinstance(value, (np.floating,)):
        value = float(value)
    elif value is None:
        value = float("nan")
    if isinstance(threshold, (list, np.ndarray)):
        threshold = tuple(float(t) for t in threshold)
    return Criterion(id=id, description=description, value=value, threshold=threshold,
                     comparison=comparison, unit=unit, passed=compare(value, threshold, comparison),
                     group=group, gating=gating)


def all_gating_passed(criteria: Iterable[Criterion]) -> bool:
    """True when every gating criterion passed (and there is at least one)."""
    gating = [c for c in criteria if c.gating]
    return bool(gating) and all(c.passed for c in gating)
