"""A contact schedule from a two-stance motion (the tap dancer's): right stance from the
left→right switch to the right→left one, then left stance; the points of each stance are named
by the experiment (``[contact_schedule]``), as ``point`` contacts unless it says otherwise."""
from __future__ import annotations

import numpy as np

from pipeline.contact.schedule import ContactMode, ContactSchedule


def _mode(name: str, contacts: tuple[str, ...], kinds: tuple[str, ...], stance: int) -> ContactMode:
    kinds = kinds or tuple("point" for _ in contacts)
    return ContactMode(name=name, contacts=tuple(contacts), kinds=tuple(kinds),
                       slide_direction=tuple(0 for _ in contacts), stance=stance)


def two_stance_schedule(period_s: float, switch_times_s: np.ndarray,
                        right: tuple[str, ...], left: tuple[str, ...], source: str,
                        right_kinds: tuple[str, ...] = (), left_kinds: tuple[str, ...] = ()) -> ContactSchedule:
    """``switch_times_s`` = [left→right, right→left] in the motion's clock, in [0, period) [s]."""
    t_lr, t_rl = float(switch_times_s[0]), float(switch_times_s[1])
    right_s = (t_rl - t_lr) % period_s
    modes = (_mode("right stance", right, right_kinds, +1),
             _mode("left stance", left, left_kinds, -1))
    return ContactSchedule(period_s=float(period_s), t0_s=t_lr, modes=modes,
                           start_s=np.array([0.0, right_s]), travel="none", source=source)
