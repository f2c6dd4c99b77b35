"""The closed loop of any robot description on the Pinocchio hybrid model, clock-free.

The robot is a ``Multibody`` (URDF + description), the motion's contact points and its
``ContactSchedule`` give the cyclic sequence of contact modes, and the controller is any state
feedback u = h(q, v) (a ``LocalAffineField``), sampled every ``control_period_s`` and held
(zero-order hold). Nothing in the loop reads a clock: the schedule's instants are not used, only
its order of modes.

Flow. In a mode the state (q, v) follows the constrained dynamics of its active contacts
(``pipeline.dynamics.mode_rows.ModeRows``, shared with the field's linearisation: x and z of a
sticking ``point``, z of a ``roller`` or ``slide``),

    M a + h + D v = S u + J_cᵀ λ,      J_c a + J̇_c v = 0,

solved as its KKT system for (a, λ) (λ: the floor force of each held row [N]; Pinocchio's contact
forward dynamics, ABA without contacts, a pseudo-inverse for dependent rows) and integrated by
classical RK4 on (q, v) with u held over the step (``step_s``; "euler": semi-implicit Euler
instead). After each step the active contacts are put back where they are held (post-stabilisation):
one Gauss–Newton step in the mass metric, q ← q − M⁻¹J_cᵀ(J_c M⁻¹J_cᵀ)⁺ r with r the held rows'
error (z against the floor, x of a point against where it landed), then the inelastic projection
of v on J_c v = 0 (``ModeRows.project``). The error r before that correction is the
integration's drift, reported per run (``max_drift_m``).

Events, not times. With the modes in the schedule's cyclic order, the next switch is one of:

- a touchdown (the next mode adds contacts): it happens when one of the added contacts' height
  reaches the floor while descending — at or below it at the end of a step (a contact released
  at the floor's height and moving up does not land again; one moving down does, at once: a start
  with the free foot resting on the floor and moving down is a touchdown, as the two-link model's
  guard θ1 = 0 makes it). The crossing is located by
  bisection on the step's length to ``event_tolerance_s``; the state there goes through the
  impact map (the inelastic projection with the rows of every contact active in the next mode:
  M(v⁺ − v⁻) = J_cᵀΛ, J_c v⁺ = 0; a contact the next mode drops is released), and the rest of
  the step is integrated in the next mode;
- a lift-off (the next mode only removes contacts, e.g. the biped's heel-off): it happens at the
  first step start where the normal force of a contact it removes is at or below
  ``lift_off_force_n`` (default 0 N: the floor lets go when it stops pushing), located to one step.

Falls (the run stops; ``fall_kind`` and a readable ``fall_reason`` are kept), checked at every
step: "unloaded" — an active contact's normal force below 0 N that is not a scheduled lift-off's;
"slip" — a sticking point whose |λ_x| exceeds μ λ_z (μ ``friction_mu``; a flat foot's roller
carries no tangential force, so its heel point carries it all; in a mode whose rows are dependent,
two sticking points of one rigid body, the split of λ_x between them is not determined, and the
sum is judged: |Σλ_x| > μ Σλ_z); "tilt" — the base pitch beyond
``tilt_limit_rad``; "joint" — a joint outside its URDF limits (by more than 1e-6 rad); "floor" — an
inactive contact more than ``floor_tolerance_m`` below the floor (a scuff by a contact the next
switch does not add — one it adds lands instead); "not finite"; and "chatter" — ``CHATTER_SWITCHES`` touchdowns at
consecutive steps: the body rests on the contacts of two modes at once, a double support the
schedule does not have (the tap dancer from a start with both feet on the floor and too little
rocking), which the mode sequence can only approximate by an impact at every step.

Cycles, clock-free: a cycle is one completed pass through the schedule's P modes (every P-th
switch from the start) — counted from the events the run made, not from its duration — that lasted
at least ``min_cycle_fraction`` of the schedule's period (a body bouncing ever faster between its
feet, as the tap dancer does under its motion's torques without feedback, makes passes of a few
milliseconds: they are not cycles).

Many starts (``run_core_hybrid_starts``) go to ``pipeline.sim.sweep``'s backend in chunks, one
``CoreHybridModel`` per chunk; each start's ``CoreHybridOutcome`` comes back in start order and
does not depend on the backend or the chunking (each run is deterministic and independent).

Measured (``tests/test_core_hybrid.py``; tapdance_small's core motion at N = 200 and its
event-timed tangent field at j = 20; 1 ms steps, control every 6 ms): over 1.5 s (both
touchdowns of a cycle) the core model (base x–z–pitch + head, two point feet) and the two-link
model (``hybrid.simulate_hybrid``, minimal coordinates θ1, θ2, the field called on the pinned
state) agree to 3.3e-10 rad in the angles, 1.7e-8 rad/s in the rates, 4e-9 N·m in the torque and
7e-9 s in the touchdown instants — the same physics in two sets of coordinates. Uncorrected, the
stance foot drifts 4e-13 m over a period with RK4 and 1.2e-5 m with semi-implicit Euler at the
same step; a touchdown is located to 1e-10 s inside its step (it moves by < 1e-8 s when the step
is 4× shorter) and leaves |J v⁺| < 1e-12 m/s.

Cost: a simulated second of the tap dancer (1 ms RK4 steps, 4 dynamics evaluations and one
correction each) costs 0.21–0.23 s of one core (over 4 s runs on a quiet machine). On
these 4 × 4 matrices the cost is the count of calls, not the arithmetic — about 2 µs per numpy call
here — so the loop uses Pinocchio's contact forward dynamics (one call for M, h and the KKT
solve; it was 0.6–0.9 s with the KKT matrix assembled and solved by numpy), ``computeMinverse``
and one LAPACK solve for the correction, and the fall checks on Python floats.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from pipeline.contact.schedule import ContactSchedule
from pipeline.dynamics.mode_rows import X, Z, ModeRows
from pipeline.robots.multibody import Multibody

CHATTER_SWITCHES = 50
"""Touchdowns at consecutive steps after which a run stops as "chatter" (module docstring)."""

METHODS = ("rk4", "euler")
FALL_KINDS = ("unloaded", "slip", "tilt", "joint", "floor", "not finite", "chatter")


@dataclass(frozen=True)
class FallLimits:
    """What ends a run as a fall (module docstring): tilt_limit_rad [rad] on |base pitch|;
    friction_mu of the sticking points; floor_tolerance_m [m] an inactive contact may sink below
    the floor; joint_tolerance_rad [rad] past the URDF's limits."""

    tilt_limit_rad: float = 0.35
    friction_mu: float = 0.8
    floor_tolerance_m: float = 1e-3
    joint_tolerance_rad: float = 1e-6


@dataclass(frozen=True)
class CoreHybridSettings:
    """duration_s [s]; step_s: integration step [s]; control_period_s: the controller's sampling
    period [s] (a whole number of steps, rounded); log_every: steps between logged samples;
    limits: ``FallLimits``; lift_off_force_n: a lift-off switch's normal force [N] (≥ 0);
    event_tolerance_s: touchdown bisection width [s]; method: "rk4" or "euler";
    max_cycles: stop after this many cycles (0: run the whole duration); stabilise: put the held
    rows back after each step (False: only measure their drift); min_cycle_fraction: the
    shortest pass through the modes that counts as a cycle, in periods of the schedule."""

    duration_s: float = 10.0
    step_s: float = 0.001
    control_period_s: float = 0.00633
    log_every: int = 5
    limits: FallLimits = field(default_factory=FallLimits)
    lift_off_force_n: float = 0.0
    event_tolerance_s: float = 1e-10
    method: str = "rk4"
    max_cycles: int = 0
    stabilise: bool = True
    min_cycle_fraction: float = 0.5

    def __post_init__(self) -> None:
        if not (self.duration_s >= 0.0 and self.step_s > 0.0 and self.control_period_s > 0.0
                and self.log_every >= 1 and self.lift_off_force_n >= 0.0 and self.event_tolerance_s > 0.0
                and self.max_cycles >= 0):
            raise ValueError(f"CoreHybridSettings: duration_s = {self.duration_s} (≥ 0), step_s = {self.step_s} "
                             f"(> 0), control_period_s = {self.control_period_s} (> 0), log_every = "
                             f"{self.log_every} (≥ 1), lift_off_force_n = {self.lift_off_force_n} (≥ 0), "
                             f"event_tolerance_s = {self.event_tolerance_s} (> 0), max_cycles = "
                             f"{self.max_cycles} (≥ 0)")
        if self.method not in METHODS:
            raise ValueError(f"CoreHybridSettings: method {self.method!r}; valid choices: {', '.join(METHODS)}")


@dataclass(frozen=True)
class Switch:
    """One mode switch: time [s], the mode entered, "touchdown" or "lift-off", |J_c v⁺|∞ of the
    new mode's rows after it [m/s], and the state at it: q (nq,) and v before and after (the
    impact map's v⁻ → v⁺; equal at a lift-off unless a contact changes kind)."""

    t_s: float
    mode: int
    kind: str
    residual_m_s: float
    q: np.ndarray
    v_minus: np.ndarray
    v_plus: np.ndarray


@dataclass(frozen=True)
class CoreHybridRun:
    """One run. Logged every ``log_every`` steps and at the end (T samples): t_s (T,) [s], q (T, nq)
    [m, rad], v (T, nv) [m/s, rad/s], u_nm (T, nu) [N·m], forces_n (T, C, 2) the floor force on
    each contact (world x, z) [N] (zero when inactive), mode (T,). switches: the ``Switch``es;
    cycles: completed passes through the schedule's modes; fell, fall_kind (one of
    ``FALL_KINDS`` or ""), fall_reason, fall_time_s (NaN if none); duration_s: simulated time [s];
    max_drift_m: the largest held-row error before each step's correction [m]."""

    label: str
    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u_nm: np.ndarray
    forces_n: np.ndarray
    mode: np.ndarray
    switches: tuple[Switch, ...]
    cycles: int
    fell: bool
    fall_kind: str
    fall_reason: str
    fall_time_s: float
    duration_s: float
    max_drift_m: float


class CoreHybridModel:
    """The constrained dynamics, events and checks of one robot under one schedule (module
    docstring); build once, run many starts (``simulate``)."""

    def __init__(self, mb: Multibody, contact_names: tuple[str, ...], schedule: ContactSchedule):
        self.mb = mb
        self.dyn = ModeRows(mb, tuple(contact_names), schedule.modes)
        self.names = self.dyn.names
        self.P = len(schedule.modes)
        self.period_s = float(schedule.period_s)
        self.data = mb.new_data()
        self._lower = np.tril_indices(mb.nv, -1)
        self._redundant: dict[int, bool] = {}
        self._bounds_tol, self._bounds = None, ([], [])
        self._active = [self.dyn.active(p) for p in range(self.P)]
        nxt = [(p + 1) % self.P for p in range(self.P)]
        self.added = [self._active[nxt[p]] & ~self._active[p] for p in range(self.P)]
        self.removed = [self._active[p] & ~self._active[nxt[p]] for p in range(self.P)]
        # rows of each mode: (contact, axis) in ModeRows.rows' order
        self.row_map = [[(c, a) for c in np.nonzero(self._active[p])[0] for a in self.dyn.axes[p][c]]
                        for p in range(self.P)]
        # the same as index arrays: contact, world axis, and the (C, 2) force slot of each row
        self._row_contact = [np.array([c for c, _ in rows], dtype=int) for rows in self.row_map]
        self._row_axis = [np.array([a for _, a in rows], dtype=int) for rows in self.row_map]
        self._row_slot = [np.array([0 if a == X else 1 for _, a in rows], dtype=int) for rows in self.row_map]
        self._anchor_mask = [(axes == X).astype(float) for axes in self._row_axis]
        self._row_frame_axis = [[(self.dyn.frames[c], a) for c, a in rows] for rows in self.row_map]
        # per mode: the active contacts, those a scheduled lift-off may unload, the sticking points
        self._active_idx = [np.nonzero(a)[0] for a in self._active]
        self._held = [bool(a.any()) for a in self._active]
        # a mode's possible lift-off: it adds nothing and drops these contacts
        self._lift_off = [np.nonzero(self.removed[p])[0] if self.removed[p].any() and not self.added[p].any()
                          else None for p in range(self.P)]
        self._landing_idx = [np.nonzero(a)[0].tolist() for a in self.added]
        self._inactive_idx = [np.nonzero(~a)[0].tolist() for a in self._active]
        # the active contacts that must push (not those a scheduled lift-off lets go of)
        lifting = [self.removed[p] if not self.added[p].any() else np.zeros_like(self.removed[p])
                   for p in range(self.P)]
        self._loaded_idx = [[int(c) for c in self._active_idx[p] if not lifting[p][c]] for p in range(self.P)]
        self._sticking = [[int(c) for c in self._active_idx[p] if len(self.dyn.axes[p][c]) == 2]
                          for p in range(self.P)]

    # --- dynamics ------------------------------------------------------------------------------
    def kkt(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, mode: int) -> tuple[np.ndarray, np.ndarray]:
        """(a (nv,) [m/s², rad/s²], λ (R,) [N] per held row of ``mode``) at (q, v) under u: the KKT
        system [[M, −Jᵀ], [J, 0]] (a, λ) = (S u − h − D v, −J̇ v), by Pinocchio's contact forward
        dynamics (``computeAllTerms`` then ``forwardDynamics``: Cholesky factors of M and of
        J M⁻¹ Jᵀ) and, in a mode without contacts, ABA; a mode whose rows are dependent (found at
        its first state) by ``ContactDynamics``' pseudo-inverse, the minimum-norm λ."""
        mb = self.mb
        model, data = mb.model, self.data
        tau = mb.S @ u - mb.damping * v
        if not self._held[mode]:
            return pin.aba(model, data, q, v, tau).copy(), np.zeros(0)
        pin.computeAllTerms(model, data, q, v)        # M (upper), h, placements, Jacobians, a at a = 0
        J, dJv = self.dyn.placed_rows(data, mode, velocity_terms=True)
        if mode not in self._redundant:        # rows dependent (two points of one rigid foot)?
            sv = np.linalg.svd(J, compute_uv=False)
            self._redundant[mode] = bool(J.shape[0] > mb.nv or sv[-1] <= 1e-9 * sv[0])
        if not self._redundant[mode]:
            a = pin.forwardDynamics(model, data, tau, J, dJv).copy()
            return a, data.lambda_c.copy()
        M = data.M.copy()
        M[self._lower] = M.T[self._lower]
        Minv = np.linalg.inv(M)
        free = Minv @ (tau - data.nle)
        lam = np.linalg.lstsq(J @ Minv @ J.T, -dJv - J @ free, rcond=1e-10)[0]
        return free + Minv @ J.T @ lam, lam

    def forces(self, lam: np.ndarray, mode: int) -> np.ndarray:
        """(C, 2) world (x, z) floor force on each contact [N] from the rows' λ."""
        out = np.zeros((len(self.names), 2))
        out[self._row_contact[mode], self._row_slot[mode]] = lam
        return out

    def heights(self, q: np.ndarray) -> np.ndarray:
        """(C,) floor-normal height of each contact point [m]."""
        pin.framesForwardKinematics(self.mb.model, self.data, q)
        oMf = self.data.oMf
        return np.array([oMf[f].translation[Z] for f in self.dyn.frames])

    def positions(self, q: np.ndarray) -> np.ndarray:
        """(C, 3) world position of each contact point [m]."""
        pin.framesForwardKinematics(self.mb.model, self.data, q)
        return np.array([self.data.oMf[f].translation for f in self.dyn.frames]).reshape(-1, 3)

    def step(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, mode: int, h: float,
             method: str, a1: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) after h [s] of ``mode`` under u held (no correction, no event); ``a1``: the
        acceleration at (q, v), when already known."""
        if a1 is None:
            a1 = self.kkt(q, v, u, mode)[0]
        if method == "euler":
            v1 = v + h * a1
            return q + h * v1, v1
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = self.kkt(q2, v2, u, mode)[0]
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = self.kkt(q3, v3, u, mode)[0]
        q4, v4 = q + h * v3, v + h * a3
        a4 = self.kkt(q4, v4, u, mode)[0]
        return (q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
                v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))

    def correct(self, q: np.ndarray, v: np.ndarray, mode: int, anchors: np.ndarray, apply: bool = True
                ) -> tuple[np.ndarray, np.ndarray, float]:
        """(q, v) put back on the held rows (module docstring; unchanged if not ``apply``) and the
        error before [m]."""
        if not self._held[mode]:
            return q, v, 0.0
        model, data = self.mb.model, self.data
        pin.computeJointJacobians(model, data, q)
        J, _ = self.dyn.placed_rows(data, mode, velocity_terms=False)
        oMf = data.oMf
        r = np.array([oMf[f].translation[a] for f, a in self._row_frame_axis[mode]]) \
            - self._anchor_mask[mode] * anchors[self._row_contact[mode]]
        err = float(np.abs(r).max())
        if not apply:
            return q, v, err
        MJ = pin.computeMinverse(model, data, q) @ J.T   # both triangles (tests/test_core_hybrid.py)
        G = J @ MJ
        # the position correction and the inelastic projection of v on J v = 0 (ModeRows.project),
        # with the rows and mass at the step's end before its correction (it moves q by the drift)
        rhs = np.empty((len(r), 2))
        rhs[:, 0], rhs[:, 1] = r, J @ v
        if self._redundant.get(mode, False):
            dq, dv = (MJ @ np.linalg.lstsq(G, rhs, rcond=1e-10)[0]).T
        else:
            dq, dv = (MJ @ lapack.dgesv(G, rhs)[2]).T
        return q - dq, v - dv, err

    def residual(self, q: np.ndarray, v: np.ndarray, mode: int) -> float:
        """|J_c v|∞ of ``mode``'s held rows at (q, v) [m/s]."""
        if not self._held[mode]:
            return 0.0
        J, _ = self.dyn.rows(q, v, mode, velocity_terms=False)
        return float(np.max(np.abs(J @ v)))

    def cycles(self, switches: list[Switch], shortest_s: float) -> int:
        """Completed passes through the modes (every P-th switch from the start) that lasted at
        least ``shortest_s`` [s] — a body bouncing ever faster between its feet does not count."""
        ends = [0.0] + [w.t_s for w in switches[self.P - 1::self.P]]
        return int(sum(b - a >= shortest_s for a, b in zip(ends, ends[1:])))

    # --- checks --------------------------------------------------------------------------------
    def fall(self, q: np.ndarray, f: np.ndarray, mode: int, limits: FallLimits,
             heights: np.ndarray) -> tuple[str, str]:
        """(kind, reason) of a fall at this state, or ("", ""). (On Python floats: the arrays are a
        few numbers long, and this runs at every step.)"""
        mb = self.mb
        qs, fs = q.tolist(), f.tolist()
        if not math.isfinite(math.fsum(qs) + sum(fx + fz for fx, fz in fs)):     # a NaN or an inf
            return "not finite", "state or floor force not finite"
        for c in self._loaded_idx[mode]:
            if fs[c][1] < 0.0:
                return "unloaded", f"{self.names[c]} unloaded (normal force {fs[c][1]:.3g} N)"
        sticking = self._sticking[mode]
        groups = [sticking] if sticking and self._redundant.get(mode, False) else [[c] for c in sticking]
        for g in groups:
            ft, fn = abs(sum(fs[c][0] for c in g)), sum(fs[c][1] for c in g)
            if ft > limits.friction_mu * max(fn, 0.0):
                return "slip", (f"{' + '.join(self.names[c] for c in g)} slips: |tangential| {ft:.3g} N > "
                                f"μ {limits.friction_mu:g} × normal {fn:.3g} N")
        if mb.base_index:
            pitch = qs[mb.base_index[2]]
            if abs(pitch) > limits.tilt_limit_rad:
                return "tilt", f"base pitch {pitch:.3f} rad past ±{limits.tilt_limit_rad:g} rad"
        lower, upper = self._joint_bounds(limits.joint_tolerance_rad)
        for j, (x, lo, hi) in enumerate(zip(qs, lower, upper)):
            if x < lo or x > hi:
                return "joint", (f"{mb.joint_names[j]} at {x:.3f} outside its limits "
                                 f"[{mb.lower[j]:g}, {mb.upper[j]:g}]")
        zs = heights.tolist()
        for c in self._inactive_idx[mode]:
            if zs[c] < -limits.floor_tolerance_m:
                return "floor", (f"{self.names[c]} {-zs[c] * 1e3:.2f} mm below the floor while not in "
                                 f"contact (tolerance {limits.floor_tolerance_m * 1e3:g} mm)")
        return "", ""

    def _joint_bounds(self, tolerance_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """The URDF's joint limits widened by ``tolerance_rad`` (cached per tolerance)."""
        if self._bounds_tol != tolerance_rad:
            self._bounds = ((self.mb.lower - tolerance_rad).tolist(), (self.mb.upper + tolerance_rad).tolist())
            self._bounds_tol = tolerance_rad
        return self._bounds

    # --- the loop ------------------------------------------------------------------------------
    def simulate(self, controller: Callable[[np.ndarray, np.ndarray], np.ndarray], q0: np.ndarray,
                 v0: np.ndarray, settings: CoreHybridSettings, start_mode: int = 0,
                 label: str = "") -> CoreHybridRun:
        """Run u = controller(q, v) from (q₀, v₀) in ``start_mode`` (module docstring)."""
        mb, s = self.mb, settings
        h = float(s.step_s)
        n_steps = int(round(s.duration_s / h))
        ctrl_every = max(1, int(round(s.control_period_s / h)))
        mode = int(start_mode) % self.P
        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        anchors = self.positions(q)[:, X].copy()
        q, v, _ = self.correct(q, v, mode, anchors)
        heights = self.heights(q)
        u = np.zeros(mb.nu)
        log: dict[str, list] = {k: [] for k in ("t", "q", "v", "u", "f", "mode")}
        switches: list[Switch] = []
        drift = 0.0
        kind, reason, t_fall = "", "", float("nan")
        t = 0.0

        def record(t_, f_):
            log["t"].append(t_), log["q"].append(q.copy()), log["v"].append(v.copy())
            log["u"].append(u.copy()), log["f"].append(f_), log["mode"].append(mode)

        n, rapid, last_switch, counted = 0, 0, -10, -1
        f = np.zeros((len(self.names), 2))
        while n < n_steps:
            if n % ctrl_every == 0:
                u = np.asarray(controller(q, v), dtype=float).reshape(mb.nu)
            a, lam = self.kkt(q, v, u, mode)
            f = self.forces(lam, mode)
            # a lift-off: the contacts the next mode drops stop pushing (no touchdown pending)
            for _ in range(self.P):
                if self._lift_off[mode] is None or not np.any(f[self._lift_off[mode], 1] <= s.lift_off_force_n):
                    break
                old, v_minus = mode, v
                mode = (mode + 1) % self.P
                v = self.dyn.project(q, v, mode)
                anchors = self._new_anchors(q, anchors, self._changed(old, mode))
                switches.append(Switch(t, mode, "lift-off", self.residual(q, v, mode), q.copy(), v_minus, v.copy()))
                a, lam = self.kkt(q, v, u, mode)
                f = self.forces(lam, mode)
            if n % s.log_every == 0:
                record(t, f)
            kind, reason = self.fall(q, f, mode, s.limits, heights)
            if kind:
                t_fall = t
                break
            if s.max_cycles and len(switches) != counted:       # cycles change only at a switch
                counted = len(switches)
                if counted % self.P == 0 and self.cycles(switches, s.min_cycle_fraction * self.period_s) >= s.max_cycles:
                    break
            q1, v1 = self.step(q, v, u, mode, h, s.method, a)
            if self._lands(self._landing_idx[mode], self.heights(q1), heights):
                q, v, mode, anchors = self._touchdown(q, v, u, mode, h, s, anchors, t, switches, heights)
                rapid = rapid + 1 if n - last_switch <= 2 else 0
                last_switch = n
                if rapid >= CHATTER_SWITCHES:
                    kind, t_fall = "chatter", t + h
                    reason = (f"{rapid} touchdowns at consecutive steps: the body rests on the contacts of "
                              f"two modes at once (a double support the schedule does not have)")
                    n += 1
                    t = n * h
                    break
            else:
                q, v = q1, v1
            q, v, err = self.correct(q, v, mode, anchors, s.stabilise)
            drift = max(drift, err)
            heights = self.heights(q)
            n += 1
            t = n * h
        else:
            f = self.forces(self.kkt(q, v, u, mode)[1], mode)
            kind, reason = self.fall(q, f, mode, s.limits, heights)
            t_fall = t if kind else float("nan")
        if not log["t"] or log["t"][-1] != t:
            record(t, f)
        cycles = self.cycles(switches, s.min_cycle_fraction * self.period_s)
        return CoreHybridRun(label=label, t_s=np.array(log["t"]), q=np.array(log["q"]), v=np.array(log["v"]),
                             u_nm=np.array(log["u"]), forces_n=np.array(log["f"]), mode=np.array(log["mode"]),
                             switches=tuple(switches), cycles=cycles, fell=bool(kind),
                             fall_kind=kind, fall_reason=reason, fall_time_s=t_fall, duration_s=t,
                             max_drift_m=drift)

    def _changed(self, old: int, new: int) -> np.ndarray:
        """(C,) contacts active in ``new`` whose held axes differ from ``old``'s (a roller becoming
        a point, say): re-anchored at the switch."""
        return np.array([bool(self._active[new][c]) and self.dyn.axes[new][c] != self.dyn.axes[old][c]
                         for c in range(len(self.names))])

    def _new_anchors(self, q: np.ndarray, anchors: np.ndarray, fresh: np.ndarray) -> np.ndarray:
        """Anchors (C,) [m] with the contacts in ``fresh`` re-anchored where they are at q."""
        out = anchors.copy()
        out[fresh] = self.positions(q)[fresh, X]
        return out

    @staticmethod
    def _lands(landing: list[int], z: np.ndarray, z_before: np.ndarray) -> bool:
        """Whether one of the ``landing`` contacts is at or below the floor and lower than before
        (the touchdown guard, module docstring)."""
        if not landing:
            return False
        zs, zb = z.tolist(), z_before.tolist()
        return any(zs[c] <= 0.0 and zs[c] < zb[c] for c in landing)

    def _touchdown(self, q, v, u, mode, h, s: CoreHybridSettings, anchors, t, switches, heights):
        """Locate the touchdown inside the step by bisection, apply the impact, finish the step."""
        landing = self._landing_idx[mode]
        lo, hi = 0.0, h
        while hi - lo > s.event_tolerance_s:
            mid = 0.5 * (lo + hi)
            qm, _ = self.step(q, v, u, mode, mid, s.method)
            if self._lands(landing, self.heights(qm), heights):
                hi = mid
            else:
                lo = mid
        qm, vm = self.step(q, v, u, mode, hi, s.method)
        old = mode
        mode = (mode + 1) % self.P
        anchors = self._new_anchors(qm, anchors, self.added[old] | self._changed(old, mode))
        vp = self.dyn.project(qm, vm, mode)
        switches.append(Switch(t + hi, mode, "touchdown", self.residual(qm, vp, mode), qm.copy(), vm.copy(), vp.copy()))
        rest = h - hi
        if rest > 1e-12:
            qm, vp = self.step(qm, vp, u, mode, rest, s.method)
        return qm, vp, mode, anchors


def simulate_core_hybrid(mb: Multibody, contact_names: tuple[str, ...], schedule: ContactSchedule,
                         controller: Callable[[np.ndarray, np.ndarray], np.ndarray], q0: np.ndarray,
                         v0: np.ndarray, settings: CoreHybridSettings, start_mode: int = 0,
                         label: str = "") -> CoreHybridRun:
    """One closed-loop run of ``mb`` under ``schedule`` from (q₀, v₀) in ``start_mode`` (module
    docstring)."""
    return CoreHybridModel(mb, contact_names, schedule).simulate(controller, q0, v0, settings, start_mode, label)


@dataclass(frozen=True)
class CoreHybridOutcome:
    """What a run of many keeps: label, cycles, fell, fall_kind, fall_reason, fall_time_s [s],
    duration_s [s], switches (count), max_drift_m [m], q_end (nq,) and v_end (nv,) the last state."""

    label: str
    cycles: int
    fell: bool
    fall_kind: str
    fall_reason: str
    fall_time_s: float
    duration_s: float
    switches: int
    max_drift_m: float
    q_end: np.ndarray
    v_end: np.ndarray

    @staticmethod
    def of(run: CoreHybridRun) -> "CoreHybridOutcome":
        return CoreHybridOutcome(label=run.label, cycles=run.cycles, fell=run.fell, fall_kind=run.fall_kind,
                                 fall_reason=run.fall_reason, fall_time_s=run.fall_time_s,
                                 duration_s=run.duration_s, switches=len(run.switches),
                                 max_drift_m=run.max_drift_m, q_end=run.q[-1].copy(), v_end=run.v[-1].copy())


@dataclass(frozen=True)
class CoreHybridTask:
    """One chunk of starts for a worker: the robot's name (``load_multibody``), the contact names,
    the schedule, the controller (picklable: a ``LocalAffineField``), the starts as
    (label, q₀, v₀) and the settings."""

    robot: str
    contact_names: tuple[str, ...]
    schedule: ContactSchedule
    controller: Callable[[np.ndarray, np.ndarray], np.ndarray]
    starts: tuple[tuple[str, np.ndarray, np.ndarray], ...]
    settings: CoreHybridSettings
    start_mode: int = 0


def run_task(task: CoreHybridTask) -> list[CoreHybridOutcome]:
    """The outcomes of one chunk, in its order (a sweep worker's function)."""
    from pipeline.robots.multibody import load_multibody
    model = CoreHybridModel(load_multibody(task.robot), task.contact_names, task.schedule)
    return [CoreHybridOutcome.of(model.simulate(task.controller, q0, v0, task.settings, task.start_mode, label))
            for label, q0, v0 in task.starts]


def hybrid_tasks(robot: str, contact_names: tuple[str, ...], schedule: ContactSchedule,
                 controller: Callable[[np.ndarray, np.ndarray], np.ndarray], starts,
                 settings: CoreHybridSettings, workers: int, start_mode: int = 0,
                 chunks_per_worker: int = 2) -> list[CoreHybridTask]:
    """The starts (objects with ``label``, ``q0``, ``v0``) as ``chunks_per_worker`` chunks per
    worker, for ``sweep.run_tasks(run_task, …)``: their outcomes, concatenated, are in start order."""
    from pipeline.sim.sweep import chunks
    items = [(s.label, np.asarray(s.q0, float), np.asarray(s.v0, float)) for s in starts]
    return [CoreHybridTask(robot, tuple(contact_names), schedule, controller, tuple(c), settings, start_mode)
            for c in chunks(items, max(1, workers * chunks_per_worker))]


def run_core_hybrid_starts(robot: str, contact_names: tuple[str, ...], schedule: ContactSchedule,
                           controller: Callable[[np.ndarray, np.ndarray], np.ndarray], starts,
                           settings: CoreHybridSettings, backend=None, start_mode: int = 0,
                           chunks_per_worker: int = 2) -> list[CoreHybridOutcome]:
    """One run per start (objects with ``label``, ``q0``, ``v0``, as ``draw_perturbed_starts``
    gives them), on ``backend`` (a ``sweep.SweepBackend``; None: the environment's), in
    ``chunks_per_worker`` chunks per worker process; outcomes in start order."""
    from pipeline.sim.sweep import backend_from_environment, run_tasks
    backend = backend_from_environment() if backend is None else backend
    workers = 1 if backend.kind == "serial" else backend.processes
    tasks = hybrid_tasks(robot, contact_names, schedule, controller, starts, settings, workers, start_mode,
                         chunks_per_worker)
    return [o for part in run_tasks(run_task, tasks, backend) for o in part]
