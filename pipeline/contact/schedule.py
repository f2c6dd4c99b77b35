"""The contact schedule of a periodic motion: the sequence of contact modes and their instants.

A mode names which contact points are active and as which kind (``pipeline.contact.kinds``).
The schedule is an artefact of its own (stage ``contact_schedule``), produced from the imported
motion — today from the human's stance switches, for the biped from its foot markers — and the
optimiser consumes it: nothing downstream infers contacts from a robot's angles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.contact.kinds import kind


@dataclass(frozen=True)
class ContactMode:
    """One mode: active points ``contacts`` with their ``kinds`` (same order) and, for ``slide``
    points, the sliding direction along world x (+1 or −1; 0 for other kinds).

    ``name`` labels the mode in reports (e.g. "right stance"); ``stance`` is the source motion's
    stance label for the mode (+1 right, −1 left, 0 none or both), which the two-link closed-loop
    code reads."""

    name: str
    contacts: tuple[str, ...]
    kinds: tuple[str, ...]
    slide_direction: tuple[int, ...]
    stance: int = 0

    def __post_init__(self) -> None:
        if not (len(self.contacts) == len(self.kinds) == len(self.slide_direction)):
            raise ValueError(f"mode {self.name!r}: contacts, kinds and slide_direction differ in length")
        for k, d in zip(self.kinds, self.slide_direction):
            kind(k)
            if (k == "slide") != (d in (-1, 1)):
                raise ValueError(f"mode {self.name!r}: a slide contact needs direction ±1, others 0")


@dataclass(frozen=True)
class ContactSchedule:
    """A periodic sequence of contact modes.

    The modes name contact points; the optimiser checks them against its robot's description.

    Attributes:
        period_s: cycle duration [s].
        t0_s: time of the first mode's start in the source motion's clock [s] (the cycle origin).
        modes: the modes in order; mode p starts at ``start_s[p]`` after t0 and the last one ends
            at the period, where the cycle closes on the first.
        start_s: (P,) mode start times after t0 [s]; start_s[0] = 0.
        travel: "none" (the cycle closes on itself: the tap dancer), "forward" (the base's x
            advances by a free stride length each cycle: a walk) or "backward" (it retreats by
            one: the moonwalk).
        source: how the schedule was made (for the report).
    """

    period_s: float
    t0_s: float
    modes: tuple[ContactMode, ...]
    start_s: np.ndarray
    travel: str
    source: str

    @property
    def durations_s(self) -> np.ndarray:
        """(P,) duration of each mode [s]."""
        return np.diff(np.append(self.start_s, self.period_s))

    @property
    def switch_times_s(self) -> np.ndarray:
        """(P,) each mode's start in the source motion's clock, modulo the period [s]."""
        return np.mod(self.t0_s + self.start_s, self.period_s)
