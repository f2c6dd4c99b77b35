"""Contacts: what a point can hold, the contact schedule of a motion, and what a mode imposes.

Modules, and the names a user imports from them (``KINDS``, ``ContactKind``, ``kind``,
``ContactMode`` and ``ContactSchedule`` also from here):

- ``kinds``        what an active point holds and pushes with (``point``, ``roller``, ``slide``): ``KINDS``,
  ``ContactKind``, ``kind``
- ``schedule``     the contact schedule artefact, its modes and instants: ``ContactSchedule``, ``ContactMode``
- ``from_stance``  a schedule from a two-stance motion: ``two_stance_schedule``
- ``from_gait``    a schedule from a walk's heel and toe contact tracks: ``gait_schedule``
- ``grid``         the knot grid of a schedule, each phase's ends on the switches: ``phase_grid``, ``PhaseGrid``,
  ``knot_layout``
- ``mode_terms``   a mode's holds, forces and limits as index lists: ``mode_terms``, ``ModeTerms``
"""
from pipeline.contact.kinds import KINDS, ContactKind, kind
from pipeline.contact.schedule import ContactMode, ContactSchedule

__all__ = ["KINDS", "ContactKind", "kind", "ContactMode", "ContactSchedule"]
