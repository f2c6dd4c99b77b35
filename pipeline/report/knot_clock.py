"""Each knot of a core motion on its schedule: the phase it belongs to, and its time on the
schedule's clock (the recorded stride's or the clip's), which the tracking rows and figures compare
the motion against."""
from __future__ import annotations

import numpy as np

from pipeline.contact.schedule import ContactSchedule
from pipeline.optimise.trajectory import RobotTrajectory


def knot_phases(trajectory: RobotTrajectory) -> np.ndarray:
    """(K,) phase index of each knot (the knot at a switch appears twice: once in each phase)."""
    out = np.full(len(trajectory.t_s), -1, dtype=int)
    for p, (a, b) in enumerate(zip(trajectory.phase_start, trajectory.phase_end)):
        out[int(a):int(b) + 1] = p
    return out


def reference_clock(trajectory: RobotTrajectory, schedule: ContactSchedule) -> np.ndarray:
    """(K,) each knot's time in the schedule's (the imported stride's) clock [s]: phase p's start
    there plus the knot's fraction of the phase × the schedule's duration of it (the identity for
    a motion on the schedule's period; a free-period motion is mapped phase by phase)."""
    t = np.asarray(trajectory.t_s, dtype=float)
    out = np.zeros_like(t)
    durations = schedule.durations_s
    for p, (a, b) in enumerate(zip(trajectory.phase_start, trajectory.phase_end)):
        a, b = int(a), int(b)
        span = t[b] - t[a]
        frac = (t[a:b + 1] - t[a]) / span if span > 0 else np.zeros(b - a + 1)
        out[a:b + 1] = schedule.t0_s + schedule.start_s[p] + frac * durations[p]
    return out
