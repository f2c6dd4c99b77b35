"""The corners of the perturbation box on chosen joints, as starts of a core motion.

For k joints of the robot's description (its base's joints included), the 2^(2k) states at the
start knot with each of those joints' position and velocity at ± ``fraction`` × its amplitude
(``perturbed_starts.amplitudes``: the random starts' box) and every other coordinate at the start
knot's value, each put back on the stance contacts as a random start is
(``perturbed_starts.place_on_contacts``). A random start lies inside that box (on those
coordinates); its corners are the extreme combinations a uniform draw rarely comes near, which is
why a controls engineer runs them beside the draws (the two-link validation ran the 16 corners of
its (θ1, θ2, θ̇1, θ̇2) box).

A corner is recorded and not run (it counts as not survived) when its contacts cannot be put back
(``"unprojected"``), it leaves an inactive point inside the floor (``"in floor"``), it comes to rest
on a point the first phase leaves inactive (``"resting"``: that point's velocity is zeroed, so the
start is not that corner), or the placement moves one of its 2k coordinates by more than
``MOVED_FRACTION`` of the box's half-width (``"moved"``). ``plan_corners`` gives the starts, to run
with the random starts in one sweep; ``corner_results`` puts the outcomes back on the corners.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from pipeline.errors import ParamError
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody
from pipeline.sim.outcome import SurvivalCounts
from pipeline.sim.core_basin_slices import coordinate
from pipeline.sim.perturbed_starts import amplitudes, floor_contacts, place_on_contacts

MAX_JOINTS = 4
"""Joints a box may span: 2^(2·4) = 256 corners, as many runs as 2.5 × the 100 random starts."""

MOVED_FRACTION = 0.25
"""A placed corner whose coordinates moved by more than this fraction of the box's half-width
(``fraction`` × amplitude) is ``"moved"``, not run."""

NOT_RUN = ("unprojected", "in floor", "resting", "moved")
"""The statuses of corners that were not run (module docstring)."""


@dataclass(frozen=True)
class CornerStart:
    """One corner: ``label`` (``corner-3``), ``signs`` (2k,) ±1 on the box's coordinates (the
    joints' positions, then their velocities), the placement's ``status`` ("" placed, else one of
    ``NOT_RUN``), q0 [m, rad], v0 [m/s, rad/s] as placed (None when unprojected)."""

    label: str
    signs: tuple[int, ...]
    status: str
    q0: np.ndarray | None
    v0: np.ndarray | None


@dataclass(frozen=True)
class CornerPlan:
    """The corners before they are run: the box's ``coordinates`` (``"q:tilt"``, …, ``"v:tilt"``,
    …), ``center`` (2k,) the start knot's values and ``amplitude`` (2k,) [their units], the
    ``fraction``, the start ``knot`` and the ``starts`` in sign order."""

    coordinates: tuple[str, ...]
    indices: tuple[int, ...]
    center: np.ndarray
    amplitude: np.ndarray
    fraction: float
    knot: int
    starts: tuple[CornerStart, ...]

    @property
    def runs(self) -> tuple[CornerStart, ...]:
        """The corners that were placed (those to run)."""
        return tuple(s for s in self.starts if not s.status)


def plan_corners(mb: Multibody, trajectory: RobotTrajectory, joints, fraction: float, knot: int = 0,
                 where: str = "[hybrid_basin] corners") -> CornerPlan | None:
    """The corners of the box on ``joints`` at ``knot`` (module docstring); None for no joints.
    Raises ``ParamError`` naming ``where[i]`` for a joint ``mb`` does not have, a repeated joint
    or more than ``MAX_JOINTS``, before any corner is placed."""
    joints = tuple(joints)
    if not joints:
        return None
    if len(joints) > MAX_JOINTS:
        raise ParamError(f"{where} names {len(joints)} joints ({', '.join(joints)}): at most {MAX_JOINTS} "
                         f"(2^(2·{MAX_JOINTS}) = {4 ** MAX_JOINTS} corners)")
    if len(set(joints)) < len(joints):
        raise ParamError(f"{where} names a joint twice: {', '.join(joints)}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"box fraction {fraction}: must be in (0, 1]")
    coords = ([coordinate(mb, f"q:{j}", f"{where}[{i}]") for i, j in enumerate(joints)]
              + [coordinate(mb, f"v:{j}", f"{where}[{i}]") for i, j in enumerate(joints)])
    idx = np.array([c.index for c in coords])
    x_ref = np.concatenate([np.asarray(trajectory.q[knot], float), np.asarray(trajectory.v[knot], float)])
    amp = amplitudes(trajectory)[idx]
    on_floor = floor_contacts(mb, trajectory, knot)
    tolerance = np.maximum(MOVED_FRACTION * fraction * amp, 1e-12)
    starts = []
    for n, signs in enumerate(product((-1, 1), repeat=len(idx))):
        x = x_ref.copy()
        x[idx] = x_ref[idx] + fraction * amp * np.array(signs, float)
        placed = place_on_contacts(mb, trajectory, x[:mb.nq], x[mb.nq:], on_floor, knot)
        status = placed.status
        if not status and placed.resting:
            status = "resting"
        if not status and np.any(np.abs(np.concatenate([placed.q0, placed.v0])[idx] - x[idx]) > tolerance):
            status = "moved"
        starts.append(CornerStart(label=f"corner-{n + 1}", signs=tuple(int(s) for s in signs), status=status,
                                  q0=placed.q0, v0=placed.v0))
    return CornerPlan(coordinates=tuple(c.name for c in coords), indices=tuple(int(i) for i in idx),
                      center=x_ref[idx], amplitude=amp, fraction=float(fraction), knot=int(knot),
                      starts=tuple(starts))


@dataclass(frozen=True)
class BoxCorners(SurvivalCounts):
    """The corners run (module docstring).

    Fields:
        coordinates: the box's 2k coordinate names (positions, then velocities).
        center, amplitude: (2k,) the start knot's values and the amplitudes [their units].
        fraction: the box's half-width, a fraction of ``amplitude``; knot: the start knot.
        cycles_asked: the cycles a run had to complete.
        signs: (n, 2k) ±1, each corner's side of the box.
        status: (n,) "" (run) or one of ``NOT_RUN``.
        cycles: (n,) cycles completed (0: not run); survived: (n,) completed ``cycles_asked``.
        kinds: (n,) the fall's kind (``core_hybrid.FALL_KINDS``), "" (no fall) or the status.
    """

    coordinates: tuple[str, ...]
    center: np.ndarray
    amplitude: np.ndarray
    fraction: float
    knot: int
    cycles_asked: int
    signs: np.ndarray
    status: np.ndarray
    cycles: np.ndarray
    survived: np.ndarray
    kinds: np.ndarray


def corner_results(plan: CornerPlan, outcomes, cycles_asked: int) -> BoxCorners:
    """The plan's corners with the outcomes of its placed starts (``outcomes``: objects with
    ``label``, ``cycles``, ``fell``, ``fall_kind``; every placed corner must have one)."""
    by_label = {o.label: o for o in outcomes}
    n = len(plan.starts)
    cycles = np.zeros(n, dtype=int)
    kinds = np.full(n, "", dtype=object)
    for i, s in enumerate(plan.starts):
        if s.status:
            kinds[i] = s.status
            continue
        o = by_label[s.label]
        cycles[i] = int(o.cycles)
        kinds[i] = o.fall_kind if o.fell else ""
    return BoxCorners(coordinates=plan.coordinates, center=plan.center, amplitude=plan.amplitude,
                      fraction=plan.fraction, knot=plan.knot, cycles_asked=int(cycles_asked),
                      signs=np.array([s.signs for s in plan.starts], dtype=int),
                      status=np.array([s.status for s in plan.starts], dtype=str),
                      cycles=cycles, survived=cycles >= int(cycles_asked), kinds=kinds.astype(str))
