"""Stage ``contact_schedule``: the imported motion's contact modes and switch instants.

From a two-stance motion (the DeepMimic clips on the two-link body): right stance from the
human's left→right switch to its right→left switch, then left stance. The contact points of each
stance are named here (they must be contact points of the robot that ``optimise`` converts to).
"""
from __future__ import annotations

from typing import Annotated, Any, Literal, Mapping

from pydantic import Field, model_validator

from pipeline.contact.from_stance import two_stance_schedule
from pipeline.contact.kinds import KINDS
from pipeline.contact.schedule import ContactSchedule
from pipeline.engine.stage import Stage, StageContext
from pipeline.mocap.motion import HumanMotion
from pipeline.params import Refusal, stage_params

STANCE_KINDS = tuple(k for k in KINDS if k != "slide")
"""The contact kinds a stance can hold (a two-stance schedule has no sliding direction)."""
Name = Annotated[str, Field(min_length=1)]


@stage_params("contact_schedule")
class ContactScheduleParams:
    """right_contacts / left_contacts: the robot's contact points that bear the weight in the
    human's right / left stance; right_kinds / left_kinds: their contact kinds, "point" or
    "roller" (empty: all "point"; no "slide": a two-stance schedule has no sliding direction;
    see ``pipeline.contact.kinds``)."""

    right_contacts: Annotated[tuple[Name, ...], Field(min_length=1)] = ("right_foot",)
    left_contacts: Annotated[tuple[Name, ...], Field(min_length=1)] = ("left_foot",)
    right_kinds: tuple[Literal[STANCE_KINDS], ...] = ()
    left_kinds: tuple[Literal[STANCE_KINDS], ...] = ()

    @model_validator(mode="after")
    def _one_kind_per_contact(self) -> ContactScheduleParams:
        for side in ("right", "left"):
            contacts, kinds = getattr(self, f"{side}_contacts"), getattr(self, f"{side}_kinds")
            if kinds and len(kinds) != len(contacts):
                raise Refusal(f"{side}_kinds", f"must be empty or one kind per contact point ({len(contacts)})",
                              kinds)
        return self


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
