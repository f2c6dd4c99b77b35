"""Random perturbed starts of a core motion, consistent with its contacts, for any robot description.

A start is the motion's state at its start knot (q_k, v_k) with every coordinate moved by a
uniform draw within ± ``fraction`` of that coordinate's amplitude (half its peak-to-peak over the
cycle's knots), drawn by ``numpy.random.default_rng(seed)`` — independent coordinates, as the tap dancer's random
starts (``pipeline.sim.starts.random_starts``) — then made consistent with the contacts active
at the start knot, so that the run starts on the floor rather than in it or above it. The start
knot is a knot of the first phase (``start_knot``: 0, the first knot, by default; a fraction of
the first phase's knots, e.g. 0.5 its middle). Where it sits matters: at the tap dancer's first
knot, its touchdown, both feet are on the floor, so the tilt is fixed by the feet and a tilt draw
lifts one foot or pushes it into the floor; at the middle of the first phase one foot holds and
the draw moves the body about it (README "Robustness").

- positions: the nearest configuration to the draw (weighted least squares, the base's
  coordinates ``BASE_WEIGHT`` times cheaper to move than a joint) that puts every active contact
  point back where the motion holds it at the start knot — x and z for a ``point`` (it sticks), z
  alone for a ``roller`` or ``slide`` (they slide) — by Gauss–Newton on the exact frame Jacobians
  (each contact's kind is its description's default: a schedule that uses a point as another
  kind at the start is not read here);
- velocities: the nearest velocity in the same metric with those points' velocities zero in the
  same rows (J v = 0).

A contact point not active in the first phase may rest on the floor there (a walk's trailing heel
at the leading heel's strike): when a draw takes such a point below the floor (by more than
``RESTING_TOLERANCE_M``, the motion's own accuracy), it is held at the floor's height as well (a
resting contact, z = 0) and the projection repeated. A draw after which
an inactive point would still be more than ``FLOOR_TOLERANCE_M`` below the floor (a start inside
the floor, which no controller could be blamed for) is discarded and the next draw taken; so is
a draw whose contacts the projection cannot put back (a motion that does not itself hold its
contacts, such as a thesis method's, can leave its stance points where no nearby configuration
reaches them). With ``discard_resting`` a draw that comes to rest on a point the first phase leaves
inactive is discarded too: that point's velocity is zeroed, which can take the start far from the
orbit's state (on the tap dancer at its touchdown knot, both feet down and the base still: the tilt
velocity from its orbit value to zero, not within ± ``fraction``; at the middle of the first
phase the lifting foot is in the air and no draw rests on it). Every count is reported beside
the starts, so nothing is chosen by how the runs turn out; after ``max_draws`` draws the starts
found so far are returned, and a run that asked
for more counts the missing ones as not survived.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody

X, Z = 0, 2
"""World rows of a point's position (planar robots move in x–z)."""

FLOOR_TOLERANCE_M = 1e-4
"""How far an inactive contact point may start below the floor [m]: PyBullet's contact slop in
``pipeline.sim.multibody_bullet`` (0.1 mm)."""

RESTING_TOLERANCE_M = 1e-9
"""How far below the floor an inactive point may be left without being held resting on it [m]:
the motion's own contact accuracy (``[report] hold_tolerance_m``'s default). The tap dancer's
first knot leaves its lifting foot 8e-15 m below the floor; without it, a start that does not move
that foot (the first knot itself, or only the head moved) would have the foot's upward velocity
removed as a resting point's."""


@dataclass(frozen=True)
class PerturbedStart:
    """One start: its label, state (q₀ [m, rad], v₀ [m/s, rad/s]), the uniform draw in units of
    ``fraction`` × amplitude (each entry in [−1, 1]) and the realised offset from the start knot
    after the contact projection (q₀ − q_ref, v₀ − v_ref); ``resting``: the inactive points held
    at the floor's height (module docstring)."""

    label: str
    q0: np.ndarray
    v0: np.ndarray
    draw: np.ndarray
    dq: np.ndarray
    dv: np.ndarray
    resting: tuple[str, ...] = ()


@dataclass(frozen=True)
class PerturbedStarts:
    """The starts drawn, the settings that drew them, the draws discarded as starting inside
    the floor, the draws whose contacts could not be put back (``unprojected``), and how many
    starts were asked for (module docstring); with ``discard_resting``, the draws discarded as
    coming to rest on a point the first phase leaves inactive (``resting_discarded``); ``knot``:
    the start knot the draws are around."""

    starts: tuple[PerturbedStart, ...]
    seed: int
    fraction: float
    discarded: int
    unprojected: int = 0
    requested: int = 0
    resting_discarded: int = 0
    knot: int = 0


def start_knot(trajectory: RobotTrajectory, phase_fraction: float = 0.0) -> int:
    """The knot of the first phase at ``phase_fraction`` ∈ [0, 1) of its knots (0: the motion's
    first knot, 0.5: the middle of the first phase), rounded to the nearest knot before the
    phase's last; raises ValueError outside [0, 1)."""
    if not 0.0 <= float(phase_fraction) < 1.0:
        raise ValueError(f"start phase fraction {phase_fraction}: must be in [0, 1) (a knot of the first phase)")
    a, b = int(trajectory.phase_start[0]), int(trajectory.phase_end[0])
    return min(a + int(round(float(phase_fraction) * (b - a))), max(a, b - 1))


def _check_knot(trajectory: RobotTrajectory, knot: int) -> int:
    """``knot`` if it is a knot of the first phase before its last; else ValueError."""
    a, b = int(trajectory.phase_start[0]), int(trajectory.phase_end[0])
    if not a <= int(knot) <= max(a, b - 1):
        raise ValueError(f"start knot {knot}: the starts are drawn in the first phase, knots {a} … {max(a, b - 1)}")
    return int(knot)


def active_at_start(trajectory: RobotTrajectory) -> np.ndarray:
    """(C,) bool: the contacts carrying a normal force anywhere in the motion's first phase."""
    forces = np.asarray(trajectory.contact_forces_n)
    if forces.size == 0:
        return np.zeros(len(trajectory.contact_names), dtype=bool)
    a, b = int(trajectory.phase_start[0]), int(trajectory.phase_end[0])
    return np.abs(forces[a:b + 1, :, 1]).max(axis=0) > 0.0


def _points(mb: Multibody, data: pin.Data, q: np.ndarray, frames: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """World positions (F, 3) [m] and their Jacobians (F, 3, nv) at q."""
    pin.computeJointJacobians(mb.model, data, q)
    pin.updateFramePlacements(mb.model, data)
    p = np.array([data.oMf[f].translation for f in frames]).reshape(len(frames), 3)
    J = np.array([pin.getFrameJacobian(mb.model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3]
                  for f in frames]).reshape(len(frames), 3, mb.nv)
    return p, J


def _rows(trajectory: RobotTrajectory, mb: Multibody, active: np.ndarray,
          resting: tuple[str, ...] = ()) -> tuple[list[int], list[int]]:
    """(frame of each held row, world axis of each held row) for the active contacts, then z for
    the ``resting`` ones."""
    kinds = {c.name: c.kind for c in mb.description.contacts}
    frames, axes = [], []
    for name, on in zip(trajectory.contact_names, active):
        if not on:
            continue
        for axis in ((X, Z) if kinds[name] == "point" else (Z,)):
            frames.append(mb.contact_frame[name])
            axes.append(axis)
    for name in resting:
        frames.append(mb.contact_frame[name])
        axes.append(Z)
    return frames, axes


MAX_PROJECTION_STEPS = 100
"""Gauss–Newton steps of the projection. Its iteration converges linearly: a start of the
moonwalk (seed 20261221, ±10 %) keeps 1.7e-5 m after 30 steps, 2.6e-8 m after 60, and meets
1e-10 m before 100; a start that converges sooner stops sooner (the walk's starts are unchanged)."""

BASE_WEIGHT = 100.0
"""How much cheaper the projection moves a base coordinate than a joint (W⁻¹ on the base)."""


def project_on_contacts(mb: Multibody, trajectory: RobotTrajectory, q: np.ndarray, v: np.ndarray,
                        base_weight: float = BASE_WEIGHT, tolerance_m: float = 1e-10,
                        max_iterations: int = MAX_PROJECTION_STEPS, resting: tuple[str, ...] = (),
                        knot: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) moved the least (module docstring) to hold the first phase's active contacts where
    the motion holds them at ``knot`` (a knot of the first phase), and the ``resting`` contacts at
    the floor's height (z = 0, velocity zero along z). Raises ValueError when Gauss–Newton does not
    reach ``tolerance_m`` (a perturbation too large for the contacts to be kept)."""
    data = mb.new_data()
    active = active_at_start(trajectory)
    frames, axes = _rows(trajectory, mb, active, resting)
    if not frames:
        return np.asarray(q, float).copy(), np.asarray(v, float).copy()
    unique = sorted(set(frames))
    anchors, _ = _points(mb, data, np.asarray(trajectory.q[_check_knot(trajectory, knot)], float), unique)
    n_held = len(frames) - len(resting)
    target = np.array([anchors[unique.index(f), a] if r < n_held else 0.0
                       for r, (f, a) in enumerate(zip(frames, axes))])
    w_inv = np.ones(mb.nv)
    w_inv[list(mb.base_index)] = base_weight          # W⁻¹: the base moves base_weight × cheaper
    drawn = np.asarray(q, dtype=float)
    q = drawn.copy()
    residual, step = np.inf, np.inf
    for _ in range(max_iterations):
        p, J = _points(mb, data, q, unique)
        rows = [unique.index(f) for f in frames]
        r = np.array([p[i, a] for i, a in zip(rows, axes)]) - target
        residual = float(np.max(np.abs(r)))
        if residual <= tolerance_m and step <= 1e-9:
            break
        A = np.array([J[i, a] for i, a in zip(rows, axes)])            # (R, nv)
        # the step of min ‖W (q + dq − drawn)‖² s.t. r + A dq = 0 (Gauss–Newton on the Lagrangian)
        d = q - drawn
        dq = -d + w_inv * (A.T @ np.linalg.lstsq((A * w_inv) @ A.T, A @ d - r, rcond=1e-12)[0])
        q += dq
        step = float(np.max(np.abs(dq)))
    if residual > tolerance_m:
        raise ValueError(f"perturbed start of {mb.name}: the active contacts "
                         f"({', '.join(n for n, on in zip(trajectory.contact_names, active) if on)}) "
                         f"could not be put back within {tolerance_m:g} m ({residual:.3g} m left "
                         f"after {max_iterations} Gauss–Newton steps): the perturbation is too large")
    _, J = _points(mb, data, q, unique)
    A = np.array([J[unique.index(f), a] for f, a in zip(frames, axes)])
    v = np.asarray(v, dtype=float)
    v = v - w_inv * (A.T @ np.linalg.lstsq((A * w_inv) @ A.T, A @ v, rcond=1e-12)[0])
    return q, v


def _below_floor(mb: Multibody, trajectory: RobotTrajectory, q: np.ndarray,
                 tolerance_m: float) -> tuple[str, ...]:
    """The contact points not active at the start that are more than ``tolerance_m`` below the
    floor at q."""
    active = active_at_start(trajectory)
    data = mb.new_data()
    pin.framesForwardKinematics(mb.model, data, q)
    return tuple(n for n, on in zip(trajectory.contact_names, active)
                 if not on and data.oMf[mb.contact_frame[n]].translation[Z] < -tolerance_m)


def amplitudes(trajectory: RobotTrajectory) -> np.ndarray:
    """(nq + nv,) half the peak-to-peak of each coordinate of (q, v) over the motion's knots
    [m, rad, m/s, rad/s]: what ``fraction`` scales."""
    q_ref, v_ref = np.asarray(trajectory.q, float), np.asarray(trajectory.v, float)
    return 0.5 * np.concatenate([q_ref.max(0) - q_ref.min(0), v_ref.max(0) - v_ref.min(0)])


def floor_contacts(mb: Multibody, trajectory: RobotTrajectory, knot: int = 0) -> frozenset[str]:
    """The contact points within ``FLOOR_TOLERANCE_M`` of the floor at ``knot`` (those a start
    there may rest on the floor)."""
    data = mb.new_data()
    pin.framesForwardKinematics(mb.model, data, np.asarray(trajectory.q[_check_knot(trajectory, knot)], float))
    return frozenset(n for n in trajectory.contact_names
                     if abs(data.oMf[mb.contact_frame[n]].translation[Z]) <= FLOOR_TOLERANCE_M)


@dataclass(frozen=True)
class Placement:
    """A state put back on the stance contacts (``place_on_contacts``): ``status`` "" (placed),
    "unprojected" (the projection did not converge) or "in floor" (an inactive point left more
    than ``FLOOR_TOLERANCE_M`` below the floor); q0 [m, rad], v0 [m/s, rad/s] (None unless
    placed or in floor) and the points held resting on the floor."""

    status: str
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    resting: tuple[str, ...] = ()


def place_on_contacts(mb: Multibody, trajectory: RobotTrajectory, q: np.ndarray, v: np.ndarray,
                      on_floor: frozenset[str] | None = None, knot: int = 0) -> Placement:
    """(q, v) put back on the first phase's active contacts where the motion holds them at
    ``knot``, with the points of ``on_floor`` (default ``floor_contacts`` at that knot) that it
    takes below the floor held resting there (module docstring); what every perturbed start goes
    through."""
    on_floor = floor_contacts(mb, trajectory, knot) if on_floor is None else on_floor
    try:
        q0, v0 = project_on_contacts(mb, trajectory, q, v, knot=knot)
        resting = tuple(n for n in _below_floor(mb, trajectory, q0, RESTING_TOLERANCE_M) if n in on_floor)
        if resting:
            q0, v0 = project_on_contacts(mb, trajectory, q, v, resting=resting, knot=knot)
    except ValueError:
        return Placement("unprojected")
    if _below_floor(mb, trajectory, q0, FLOOR_TOLERANCE_M):
        return Placement("in floor", q0, v0, resting)
    return Placement("", q0, v0, resting)


def draw_perturbed_starts(mb: Multibody, trajectory: RobotTrajectory, count: int, fraction: float,
                          seed: int, max_draws: int | None = None,
                          discard_resting: bool = False, knot: int = 0) -> PerturbedStarts:
    """``count`` starts around the motion's state at ``knot`` (a knot of its first phase; module
    docstring), labelled ``perturbed-1`` …; fewer when ``max_draws`` (default 20 × count) draws do
    not give ``count`` starts outside the floor whose contacts can be put back (and, with
    ``discard_resting``, that rest on no inactive point; the counts say why)."""
    if count < 0:
        raise ValueError(f"{count} perturbed starts asked; must be ≥ 0")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"perturbation fraction {fraction}: must be in (0, 1]")
    if trajectory.robot != mb.name:
        raise ValueError(f"trajectory is for {trajectory.robot!r}, the model is {mb.name!r}")
    k = _check_knot(trajectory, knot)
    q_ref, v_ref = np.asarray(trajectory.q, float), np.asarray(trajectory.v, float)
    amp = amplitudes(trajectory)
    rng = np.random.default_rng(seed)
    on_floor = floor_contacts(mb, trajectory, k)
    limit = 20 * count if max_draws is None else max_draws
    starts, discarded, unprojected, resting = [], 0, 0, 0
    while len(starts) < count and len(starts) + discarded + unprojected + resting < limit:
        draw = rng.uniform(-1.0, 1.0, 2 * mb.nv)
        x = np.concatenate([q_ref[k], v_ref[k]]) + fraction * amp * draw
        placed = place_on_contacts(mb, trajectory, x[:mb.nq], x[mb.nq:], on_floor, k)
        if placed.status == "unprojected":
            unprojected += 1
            continue
        if placed.status == "in floor":
            discarded += 1
            continue
        if discard_resting and placed.resting:
            resting += 1
            continue
        q0, v0 = placed.q0, placed.v0
        starts.append(PerturbedStart(label=f"perturbed-{len(starts) + 1}", q0=q0, v0=v0, draw=draw,
                                     dq=q0 - q_ref[k], dv=v0 - v_ref[k], resting=placed.resting))
    return PerturbedStarts(starts=tuple(starts), seed=int(seed), fraction=float(fraction),
                           discarded=discarded, unprojected=unprojected, requested=int(count),
                           resting_discarded=resting, knot=k)
