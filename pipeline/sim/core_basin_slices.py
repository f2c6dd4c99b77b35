"""Basin-map slices at the start knot on the Pinocchio hybrid model, for any robot description.

A slice varies two coordinates of the state (q, v), each named ``"q:<joint>"`` (the joint's
position [m or rad]) or ``"v:<joint>"`` (its velocity [m/s or rad/s]) with a joint of the robot's
description (its base's joints included), over a ``points`` × ``points`` grid

    value = centre + fraction × amplitude × linspace(−1, 1, points),

the centre being the motion's state at the start knot (the random starts' knot: the first knot,
or a knot of the first phase, ``perturbed_starts.start_knot``) and the amplitude half the
coordinate's peak-to-peak over the cycle's knots (``perturbed_starts.amplitudes``, what the random starts' ``fraction``
scales); with ``points`` odd, the middle of the grid is the orbit's own state. Every other
coordinate stays at the start knot's value, and the state is then put back on the stance contacts
exactly as a random start is (``perturbed_starts.place_on_contacts``: the nearest configuration
and velocity keeping the first phase's active points where the motion holds them). The placement
may move the two coordinates too (a base coordinate is cheap to move; a point the start takes below
the floor is held resting there, which can undo the grid's move altogether — on the tap dancer, a
negative tilt at the first knot puts the lifting foot back down: the tilt returns to the first
knot's and, both feet held, the tilt velocity to zero): the values realised are kept beside the grid's (``CoreBasinSlice.realised``).
A grid point whose contacts cannot be put back (``"unprojected"``), that leaves an inactive point
inside the floor (``"in floor"``), or whose placement moves either of its two coordinates by more
than ``MOVED_FRACTION`` of the grid's step (``"moved"``: the start would not be that grid point) is
not run and is recorded as such: it counts as not survived.

``plan_slices`` gives the grid starts, to run with the random starts in one sweep
(``core_hybrid.run_core_hybrid_starts``); ``slice_results`` puts the outcomes back on the grids.
A grid point survived when its run completed the cycles asked for, as a random start survives in
``stages.hybrid_basin``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import ParamError
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody
from pipeline.sim.outcome import SurvivalCounts
from pipeline.sim.perturbed_starts import amplitudes, floor_contacts, place_on_contacts

KINDS = {"q": "position", "v": "velocity"}
"""A coordinate name's prefix → what of the joint it is."""

NOT_RUN = ("unprojected", "in floor", "moved")
"""The ``kinds`` of grid points that were not run (module docstring)."""

MOVED_FRACTION = 0.25
"""A placed grid point whose two coordinates moved by more than this fraction of the grid's step
(of the grid's half-width for a one-point grid) is ``"moved"``, not run."""


@dataclass(frozen=True)
class SliceCoordinate:
    """One coordinate of the state: its ``name`` (``"q:tilt"``), ``kind`` "q" or "v", ``joint``,
    ``index`` into the stacked state (q, v) (nq + nv entries) and ``unit`` ("m", "rad", "m/s",
    "rad/s")."""

    name: str
    kind: str
    joint: str
    index: int
    unit: str

    @property
    def label(self) -> str:
        """``tilt position [rad]``: an axis label."""
        return f"{self.joint} {KINDS[self.kind]} [{self.unit}]"


def coordinate(mb: Multibody, name: str, where: str = "[hybrid_basin] slices") -> SliceCoordinate:
    """The coordinate ``name`` of ``mb``'s state; a name not ``"q:<joint>"`` / ``"v:<joint>"``
    with a joint of ``mb`` raises ``ParamError`` naming ``where`` and the robot's joints."""
    kind, sep, joint = str(name).partition(":")
    if not sep or kind not in KINDS or joint not in mb.joint_names:
        raise ParamError(f"{where} names {name!r}, not a coordinate of {mb.name}: a coordinate is "
                         f"\"q:<joint>\" (position) or \"v:<joint>\" (velocity) with a joint of its "
                         f"description; its joints: {', '.join(mb.joint_names)}")
    j = mb.joint_names.index(joint)
    prismatic = mb.model.joints[mb.model.getJointId(joint)].shortname().startswith("JointModelP")
    unit = "m" if prismatic else "rad"
    return SliceCoordinate(name=str(name), kind=kind, joint=joint, index=j if kind == "q" else mb.nq + j,
                           unit=unit if kind == "q" else f"{unit}/s")


@dataclass(frozen=True)
class SliceStart:
    """One grid point of slice ``slice``: [i, j] for (values_a[i], values_b[j]); ``label``; the
    placement's ``status`` ("" placed, else one of ``NOT_RUN``); q0 [m, rad], v0 [m/s, rad/s] as
    placed (None when unprojected)."""

    slice: int
    i: int
    j: int
    label: str
    status: str
    q0: np.ndarray | None
    v0: np.ndarray | None


@dataclass(frozen=True)
class SlicePlan:
    """One slice's grid before it is run: its two ``coordinates``, grid ``values_a``,
    ``values_b`` (points,) [their units], the orbit's ``center`` (2,) and ``amplitude`` (2,) [their
    units], the ``fraction`` and the ``starts`` (points², row-major over (i, j))."""

    coordinates: tuple[SliceCoordinate, SliceCoordinate]
    values_a: np.ndarray
    values_b: np.ndarray
    center: np.ndarray
    amplitude: np.ndarray
    fraction: float
    starts: tuple[SliceStart, ...]
    knot: int = 0

    @property
    def runs(self) -> tuple[SliceStart, ...]:
        """The grid points that were placed (those to run)."""
        return tuple(s for s in self.starts if not s.status)


def plan_slices(mb: Multibody, trajectory: RobotTrajectory, pairs, points: int, fraction: float,
                where: str = "[hybrid_basin] slices", knot: int = 0) -> tuple[SlicePlan, ...]:
    """The grid starts of every slice of ``pairs`` (pairs of coordinate names; module docstring)
    around ``knot`` (a knot of the first phase), labelled ``slice-<k>-<i>-<j>`` (k from 1).
    Raises ``ParamError`` for an unknown coordinate,
    naming it as ``where[k][m]``, before any grid is placed."""
    if trajectory.robot != mb.name:
        raise ValueError(f"trajectory is for {trajectory.robot!r}, the model is {mb.name!r}")
    if points < 1 or not 0.0 < fraction <= 1.0:
        raise ValueError(f"slice of {points} points a side, fraction {fraction}: must be ≥ 1 and in (0, 1]")
    coords = [(coordinate(mb, a, f"{where}[{k}][0]"), coordinate(mb, b, f"{where}[{k}][1]"))
              for k, (a, b) in enumerate(pairs)]
    x_ref = np.concatenate([np.asarray(trajectory.q[knot], float), np.asarray(trajectory.v[knot], float)])
    amp = amplitudes(trajectory)
    on_floor = floor_contacts(mb, trajectory, knot)
    grid = np.linspace(-1.0, 1.0, points) if points > 1 else np.zeros(1)
    step = 2.0 / (points - 1) if points > 1 else 1.0       # in units of fraction × amplitude
    plans = []
    for k, (ca, cb) in enumerate(coords):
        center = x_ref[[ca.index, cb.index]]
        amplitude = amp[[ca.index, cb.index]]
        va, vb = center[0] + fraction * amplitude[0] * grid, center[1] + fraction * amplitude[1] * grid
        starts = []
        for i in range(points):
            for j in range(points):
                x = x_ref.copy()
                x[ca.index], x[cb.index] = va[i], vb[j]
                placed = place_on_contacts(mb, trajectory, x[:mb.nq], x[mb.nq:], on_floor, knot)
                status = placed.status
                if not status:
                    got = np.concatenate([placed.q0, placed.v0])[[ca.index, cb.index]]
                    tolerance = np.maximum(MOVED_FRACTION * step * fraction * amplitude, 1e-12)
                    if np.any(np.abs(got - np.array([va[i], vb[j]])) > tolerance):
                        status = "moved"
                starts.append(SliceStart(slice=k, i=i, j=j, label=f"slice-{k + 1}-{i}-{j}", status=status,
                                         q0=placed.q0, v0=placed.v0))
        plans.append(SlicePlan(coordinates=(ca, cb), values_a=va, values_b=vb, center=center, amplitude=amplitude,
                               fraction=float(fraction), starts=tuple(starts), knot=int(knot)))
    return tuple(plans)


@dataclass(frozen=True)
class CoreBasinSlice(SurvivalCounts):
    """One basin-map slice at the start knot (module docstring).

    Fields:
        coordinates: the two coordinate names (``"q:tilt"``, ``"v:tilt"``).
        units: their units ("m", "rad", "m/s", "rad/s").
        labels: their axis labels (``"tilt position [rad]"``).
        values_a, values_b: (n,) the grid values of the first and second coordinate [their units].
        center: (2,) the orbit's value of each at the start knot [their units] (the grid's middle
            for n odd).
        amplitude: (2,) half their peak-to-peak over the cycle's knots [their units].
        fraction: the grid's half-width, as a fraction of ``amplitude``.
        cycles_asked: the cycles a run had to complete.
        cycles: (n, n) int, [i, j] for (values_a[i], values_b[j]): cycles completed (0: not run).
        survived: (n, n) bool: completed ``cycles_asked``.
        kinds: (n, n) str: the fall's kind (``core_hybrid.FALL_KINDS``), "unprojected", "in
            floor" or "moved" (not run), or "" (no fall).
        knot: the start knot the grid is around.
        realised: (n, n, 2) the two coordinates of the start after the placement on the contacts
            [their units] (NaN: unprojected); for a "moved" point, where the placement took it.
    """

    coordinates: tuple[str, str]
    units: tuple[str, str]
    labels: tuple[str, str]
    values_a: np.ndarray
    values_b: np.ndarray
    center: np.ndarray
    amplitude: np.ndarray
    fraction: float
    cycles_asked: int
    cycles: np.ndarray
    survived: np.ndarray
    kinds: np.ndarray
    realised: np.ndarray
    knot: int = 0

    @property
    def title(self) -> str:
        return f"{self.coordinates[0]} × {self.coordinates[1]}"


def slice_results(plans, outcomes, cycles_asked: int) -> tuple[CoreBasinSlice, ...]:
    """Each plan's grid with the outcomes of its placed starts (``outcomes``: by label, objects
    with ``cycles``, ``fell``, ``fall_kind``, ``label``; every placed start must have one)."""
    by_label = {o.label: o for o in outcomes}
    out = []
    for plan in plans:
        n = len(plan.values_a)
        cycles = np.zeros((n, n), dtype=int)
        survived = np.zeros((n, n), dtype=bool)
        kinds = np.full((n, n), "", dtype=object)
        realised = np.full((n, n, 2), np.nan)
        idx = [c.index for c in plan.coordinates]
        for s in plan.starts:
            if s.q0 is not None:
                realised[s.i, s.j] = np.concatenate([s.q0, s.v0])[idx]
            if s.status:
                kinds[s.i, s.j] = s.status
                continue
            o = by_label[s.label]
            cycles[s.i, s.j] = int(o.cycles)
            survived[s.i, s.j] = int(o.cycles) >= int(cycles_asked)
            kinds[s.i, s.j] = o.fall_kind if o.fell else ""
        ca, cb = plan.coordinates
        out.append(CoreBasinSlice(coordinates=(ca.name, cb.name), units=(ca.unit, cb.unit), labels=(ca.label, cb.label),
                                  values_a=plan.values_a, values_b=plan.values_b, center=plan.center,
                                  amplitude=plan.amplitude, fraction=plan.fraction, cycles_asked=int(cycles_asked),
                                  cycles=cycles, survived=survived, kinds=kinds.astype(str), realised=realised,
                                  knot=int(plan.knot)))
    return tuple(out)
