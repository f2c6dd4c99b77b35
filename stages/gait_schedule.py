"""Stage ``gait_schedule``: a recorded stride's heel and toe contacts → the contact schedule.

Modes from each heel's and toe's contact track (``pipeline.contact.from_gait``): e.g. right heel
+ left toe (double support after the right heel strike), right heel, right flat, right toe + left
heel, left flat; a strike is an impact; the base travels forward (``travel``; "backward" for the
moonwalk, whose heels, alone on their foot, take the import robot's default kind ``roller``).
"""
from __future__ import annotations

from typing import Literal

from pipeline.contact.from_gait import FLAT_STICK, TRAVELS, gait_schedule
from pipeline.contact.schedule import ContactSchedule
from pipeline.engine.stage import StageContext, Stage
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.errors import InputError
from pipeline.params import Positive, stage_params


@stage_params("gait_schedule")
class GaitScheduleParams:
    """min_mode_s: switches closer than this [s, the human's clock] are one switch;
    flat_stick: of a flat foot, the point that sticks ("heel", "toe"; the other a roller) or "both";
    travel: "forward" or "backward", the way the base goes each cycle (the stride's own travel must
    agree). A point down alone on its foot is the import robot's default kind of it
    (``RecordedCycle.contact_kinds``)."""

    min_mode_s: Positive = 0.04
    flat_stick: Literal[FLAT_STICK] = "heel"
    travel: Literal[TRAVELS] = "forward"


def run(params: GaitScheduleParams, ctx: StageContext, *, import_markers: RecordedCycle) -> ContactSchedule:
    c = import_markers
    sign = {"forward": 1.0, "backward": -1.0}[params.travel]
    if c.config_joints and c.travel_m * sign <= 0.0:
        raise InputError(f"[gait_schedule] travel = {params.travel!r}, but the stride travels "
                         f"{c.travel_m:+.4f} m per cycle", file=c.source, field="travel")
    schedule = gait_schedule(c.frame_t_s, c.frame_contact, c.contact_points, c.period_s,
                             params.min_mode_s * c.time_scale, params.flat_stick,
                             f"heel and toe contacts of {c.source}",
                             lone_kinds=dict(zip(c.contact_points, c.contact_kinds)), travel=params.travel)
    ctx.log("gait_schedule: " + "; ".join(
        f"{m.name} {d:.3f} s ({', '.join(f'{p} {k}' for p, k in zip(m.contacts, m.kinds))})"
        for m, d in zip(schedule.modes, schedule.durations_s)))
    return schedule


STAGE = Stage.from_function(run, name="gait_schedule", version=2, params=GaitScheduleParams,
                            output=ContactSchedule)
