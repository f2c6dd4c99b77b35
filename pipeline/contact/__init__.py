"""Contacts: the kinds of contact a point can make (``kinds``), the contact schedule of a motion
(``schedule``) and what a mode of that schedule imposes on the equations (``mode_terms``)."""
from pipeline.contact.kinds import KINDS, ContactKind, kind
from pipeline.contact.schedule import ContactMode, ContactSchedule

__all__ = ["KINDS", "ContactKind", "kind", "ContactMode", "ContactSchedule"]
