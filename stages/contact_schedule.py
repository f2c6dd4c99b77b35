"""Stage ``contact_schedule``: the imported motion's contact modes and switch instants.

From a two-stance motion (the DeepMimic clips on the two-link body): right stance from the
human's left→right switch to its right→left switch, then left stance. The contact points of each
stance are named here (they must be contact points of the robot that ``optimise`` converts to).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from pipeline.contact.from_stance import two_stance_schedule
from pipeline.contact.kinds import KINDS
from pipeline.contact.schedule import ContactSchedule
from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.mocap.motion import HumanMotion


@dataclass(frozen=True)
class ContactScheduleParams:
    """right_contacts / left_contacts: the robot's contact points that bear the weight in the
    human's right / left stance; right_kinds / left_kinds: their contact kinds (empty: all
    "point"; see ``pipeline.contact.kinds``)."""

    right_contacts: tuple = ("right_foot",)
    left_contacts: tuple = ("left_foot",)
    right_kinds: tuple = ()
    left_kinds: tuple = ()

    def __post_init__(self) -> None:
        for key in ("right_contacts", "left_contacts", "right_kinds", "left_kinds"):
            value = getattr(self, key)
            if not isinstance(value, (tuple, list)) or not all(isinstance(v, str) and v for v in value):
                raise ParamError(f"[contact_schedule] {key} = {value!r}: must be a list of names")
            object.__setattr__(self, key, tuple(value))
        for side in ("right", "left"):
            contacts, kinds = getattr(self, f"{side}_contacts"), getattr(self, f"{side}_kinds")
            if not contacts:
                raise ParamError(f"[contact_schedule] {side}_contacts: at least one contact point")
            if kinds and len(kinds) != len(contacts):
                raise ParamError(f"[contact_schedule] {side}_kinds: one kind per contact point "
                                 f"({len(contacts)}), got {len(kinds)}")
            for k in kinds:
                if k not in KINDS:
                    raise ParamError(f"[contact_schedule] {side}_kinds: unknown kind {k!r}; "
                                     f"valid: {', '.join(KINDS)}")
            if any(k == "slide" for k in kinds):
                raise ParamError(f"[contact_schedule] {side}_kinds: a two-stance schedule has no "
                                 "sliding direction; use point or roller")


def run(params: ContactScheduleParams, inputs: Mapping[str, Any], ctx: StageContext) -> ContactSchedule:
    human: HumanMotion = inputs["import"]
    schedule = two_stance_schedule(human.period_s, human.switch_times_s, params.right_contacts,
                                   params.left_contacts, f"stance switches of {human.source}",
                                   params.right_kinds, params.left_kinds)
    durations = ", ".join(f"{m.name} {d:.3f} s ({'+'.join(m.contacts)})"
                          for m, d in zip(schedule.modes, schedule.durations_s))
    ctx.log(f"contact_schedule: {len(schedule.modes)} modes over {schedule.period_s:.3f} s from "
            f"t0 = {schedule.t0_s:.3f} s: {durations}")
    return schedule


STAGE = Stage(name="contact_schedule", version=1, params=ContactScheduleParams, inputs=("import",),
              output=ContactSchedule, run=run)
