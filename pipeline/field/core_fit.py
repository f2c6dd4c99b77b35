"""The linear model a core field is built on, and one field on it, for any motion under its
contact schedule: what ``stages.fit_core_field`` does for the optimised motion and
``stages.baseline_field`` for the unoptimised baseline (thesis fig. 5.5).

``core_linear_model`` linearises the motion's hybrid dynamics along it
(``core_linearise.linearise_core_cycle``), drops the base's forward position from the state when
nothing depends on it (``core_linearise.without``: on a flat floor nothing depends on where the
robot stands; otherwise ``kept_x`` says why it stays) and, with ``coordinates = "tangent"``,
restricts the cycle to the states the contacts allow (``contact_tangent.tangent_cycle``);
``core_field`` builds the pull-back law of eq. 2.21 at every reference point on it and blends its
local affine pieces (``local_affine.fit_local_field``).
"""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.contact.schedule import ContactSchedule
from pipeline.field.contact_tangent import TangentCycle, tangent_cycle
from pipeline.field.core_linearise import ContactDynamics, CoreLinearisedCycle, linearise_core_cycle, without
from pipeline.field.local_affine import LocalAffineField, LocalFieldSettings, fit_local_field
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody


@dataclass(frozen=True)
class CoreLinearModel:
    """``cycle``: the linearised cycle in full coordinates; ``lin``: the one the law is built on
    (the base's x dropped when ``dropped`` is its index; None: kept, ``kept_x`` the reason);
    ``index``: the field's coordinates in the stacked state (q, v); ``n_positions``: how many of
    them are positions; ``tangent``: the cycle restricted to the contacts' tangent space (None in
    full coordinates)."""

    cycle: CoreLinearisedCycle
    lin: CoreLinearisedCycle
    index: tuple[int, ...]
    n_positions: int
    dropped: int | None
    kept_x: str = ""
    tangent: TangentCycle | None = None


def core_linear_model(mb: Multibody, motion: RobotTrajectory, schedule: ContactSchedule, *, substeps: int,
                      touchdown: str, coordinates: str) -> CoreLinearModel:
    """The model (module docstring); ``substeps``, ``touchdown`` ("fixed" or "event") and
    ``coordinates`` ("full" or "tangent") as ``[fit_core_field]``'s."""
    cycle = linearise_core_cycle(mb, motion, schedule, substeps=substeps, touchdown=touchdown)
    lin, drop, kept = cycle, None, ""
    if mb.base_index:
        try:
            lin, drop = without(cycle, mb.base_index[0]), mb.base_index[0]
        except ValueError as exc:
            kept = str(exc)
    index = tuple(c for c in range(mb.nq + mb.nv) if c != drop)
    tangent = None
    if coordinates == "tangent":
        tangent = tangent_cycle(ContactDynamics(mb, tuple(motion.contact_names), schedule), cycle, lin, index)
    return CoreLinearModel(cycle=cycle, lin=lin, index=index, n_positions=mb.nq - (drop is not None),
                           dropped=drop, kept_x=kept, tangent=tangent)


def core_field(mb: Multibody, model: CoreLinearModel, settings: LocalFieldSettings) -> LocalAffineField:
    """The blended pull-back field with ``settings`` on ``model`` (module docstring)."""
    return fit_local_field(model.lin, model.index, model.n_positions, mb.torque_limit, settings,
                           tangent=model.tangent)
