"""A contact schedule from a two-stance motion (the tap dancer's): right stance from the
left→right switch to the right→left one, then left stance; the points of each stance are named
by the experiment (``[contact_schedule]``), their kinds default to the robot description's."""
from __future__ import annotations

import numpy as np

from pipeline.contact.schedule import ContactMode, ContactSchedule
from pipeline.robots.description import RobotDescription


def _mode(desc: RobotDescription, name: str, contacts: tuple[str, ...], kinds: tuple[str, ...],
          stance: int) -> ContactMode:
    kinds = kinds or tuple(desc.contact(c).kind for c in contacts)
    for c in contacts:
        desc.contact(c)
    return ContactMode(name=name, contacts=tuple(contacts), kinds=tuple(kinds),
                       slide_direction=tuple(0 for _ in contacts), stance=stance)


def two_stance_schedule(desc: RobotDescription, period_s: float, switch_times_s: np.ndarray,
                        right: tuple[str, ...], left: tuple[str, ...], source: str,
                        right_kinds: tuple[str, ...] = (), left_kinds: tuple[str, ...] = ()) -> ContactSchedule:
    """``switch_times_s`` = [left→right, right→left] in the motion's clock, in [0, period) [s]."""
    t_lr, t_rl = float(switch_times_s[0]), float(switch_times_s[1])
    right_s = (t_rl - t_lr) % period_s
    modes = (_mode(desc, "right stance", right, right_kinds, +1),
             _mode(desc, "left stance", left, left_kinds, -1))
    return ContactSchedule(robot=desc.name, period_s=float(period_s), t0_s=t_lr, modes=modes,
                           start_s=np.array([0.0, right_s]), travel="none", source=source)
