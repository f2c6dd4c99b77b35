"""A phase-indexed tracking controller: a motion's feed-forward torques at a phase clock plus joint PD.

The yardstick a clock-free controller is judged against: given a core ``RobotTrajectory``
(q, v, motor_torque_nm over one cycle, its phases and period), the command is

    u = u_ff(r) + Kp (q_ref(r) − q) + Kd (v_ref(r) − v)      on the motor joints,

at the reference time r [s] of the phase clock (r = 0 at the trajectory's first knot; the cycle
loops, so r = c·period + s is knot time t_s[0] + s of cycle c). Within a phase the reference is
interpolated between its knots: u_ff and v_ref linearly, q_ref by the cubic Hermite polynomial of
the knots' q and v. A switch instant belongs to the phase it starts (the post-impact knot). Over
cycles the base's x advances by the trajectory's travel per cycle (for the logs: the PD acts on
the motor joints only).

The clock. With ``resync_at_touchdown=False`` it is plain time, r = t. With it (the default) each
phase that ends in a touchdown (a contact with a normal force in the next phase and none in this
one) ends when that touchdown happens early (in the phase's second half): the next phase starts
at once. A late touchdown is waited for at the pre-impact knot for up to ``max_wait_fraction`` of
the phase's duration (default 0: not waited for; waiting made the tap dancer stop rocking more
often, figures below). Between touchdowns the clock runs at the rate of time. The touchdown test
is kinematic, from the measured q alone (Pinocchio's kinematics): a touching-down contact frame
that has been ``liftoff_height_m`` or more above the lowest contact frame in this phase and is
back within ``touchdown_height_m`` of it (a body standing still on all its contacts does not
count as touching down).

Why the default: the plain clock cannot hold the tap dancer's unactuated tilt in phase with the
head. Measured on tapdance-small-quick's motion (tilt amplitude 0.106 rad), 10 cycles in the
default ``BulletWorld`` (0.5 ms step), 15 gain pairs kp ∈ {1, 2, 5, 10, 20} N·m/rad ×
kd ∈ {0.05, 0.1, 0.2} N·m·s/rad; "rocking" means no fall and a tilt amplitude above 0.08 rad in
every cycle:

    clock                               rocking   stopped rocking   fell (leg on the floor)
    plain (r = t)                       5         4                 6, at 2.6–8.3 s
    touchdown, not waiting (default)    15        0                 0
    touchdown, waiting ≤ 25 %           14        1                 0

With the default the tilt amplitude is 0.098–0.106 rad, the head's RMS error ≤ 13 mrad per cycle,
and PyBullet's touchdowns come 0–70 ms before the reference's (of 633 ms half-cycles).

``track`` runs it in a ``BulletWorld`` from the trajectory's first knot and measures the phase
clock's whole cycles completed before a fall, and per cycle the RMS error of the motor joints and
of the base pitch and the pitch's amplitude.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody
from pipeline.sim.multibody_bullet import BulletRun, BulletWorld, Controller, simulate


@dataclass(frozen=True)
class PDGains:
    """Joint PD gains on every motor joint: kp [N·m/rad] (N/m on a slider), kd [N·m·s/rad]
    (N·s/m on a slider); ``per_motor`` overrides them for named motors, as (kp, kd) pairs (the
    biped's ankles drive 0.1 kg feet, about a thousandth of a thigh's inertia)."""

    kp: float
    kd: float
    per_motor: tuple[tuple[str, float, float], ...] = ()

    def __post_init__(self) -> None:
        pairs = [(self.kp, self.kd)] + [(kp, kd) for _, kp, kd in self.per_motor]
        for kp, kd in pairs:
            if not (math.isfinite(kp) and kp >= 0.0 and math.isfinite(kd) and kd >= 0.0):
                raise ValueError(f"PDGains: kp = {kp}, kd = {kd}: both must be finite and ≥ 0")

    def vectors(self, motors: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) per motor, in ``motors`` order; a ``per_motor`` name not among them raises."""
        kp, kd = np.full(len(motors), float(self.kp)), np.full(len(motors), float(self.kd))
        for name, p_, d_ in self.per_motor:
            if name not in motors:
                raise ValueError(f"PDGains: no motor {name!r}; the motors: {', '.join(motors)}")
            kp[motors.index(name)], kd[motors.index(name)] = p_, d_
        return kp, kd


class PhaseReference:
    """A trajectory's cycle as functions of the reference time r [s] (module docstring).

    Attributes:
        trajectory: the motion; period_s: its cycle [s]; t0_s: its first knot's time [s].
        phases: (first knot, last knot) of each phase.
        x_index: the base's x coordinate, advanced by the travel each cycle (None: not advanced).
    """

    def __init__(self, trajectory: RobotTrajectory, x_index: int | None = None):
        tr = trajectory
        k = len(tr.t_s)
        torque = np.asarray(tr.motor_torque_nm)
        if torque.ndim != 2 or torque.shape[0] != k or torque.shape[1] == 0:
            raise ValueError(f"trajectory of {tr.robot!r} ({tr.method}) has motor_torque_nm of shape "
                             f"{torque.shape}: a core trajectory has (K = {k}, nu)")
        if not tr.period_s > 0.0:
            raise ValueError(f"trajectory period {tr.period_s} s: must be > 0")
        self.trajectory = tr
        self.period_s = float(tr.period_s)
        self.t0_s = float(tr.t_s[0])
        self.x_index = x_index
        self.phases = tuple((int(a), int(b)) for a, b in zip(tr.phase_start, tr.phase_end))
        self._starts = np.array([tr.t_s[a] - self.t0_s for a, _ in self.phases])

    @property
    def n_phases(self) -> int:
        return len(self.phases)

    def phase_offset_s(self, p: int) -> float:
        """Start of phase p within the cycle [s] (0 for the first)."""
        return float(self._starts[p])

    def phase_duration_s(self, p: int) -> float:
        """Duration of phase p [s]."""
        a, b = self.phases[p]
        return float(self.trajectory.t_s[b] - self.trajectory.t_s[a])

    def phase_at(self, r: float) -> int:
        """The phase the reference time r [s] falls in (a switch instant: the phase it starts)."""
        s = r - math.floor(r / self.period_s + 1e-12) * self.period_s
        return max(int(np.searchsorted(self._starts, s, side="right")) - 1, 0)

    def at(self, r: float, phase: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_ref [m, rad], v_ref [m/s, rad/s], u_ff [N·m]) at reference time r [s]; ``phase``
        forces the phase (its last knot for r at or past its end: the pre-impact state)."""
        tr = self.trajectory
        cycles = math.floor(r / self.period_s + 1e-12)
        tau = self.t0_s + max(r - cycles * self.period_s, 0.0)
        p = self.phase_at(r) if phase is None else phase
        a, b = self.phases[p]
        times = tr.t_s[a:b + 1]
        j = min(max(int(np.searchsorted(times, tau, side="right")) - 1, 0), len(times) - 2)
        i0, i1 = a + j, a + j + 1
        h = float(tr.t_s[i1] - tr.t_s[i0])
        s = min(max((tau - tr.t_s[i0]) / h, 0.0), 1.0) if h > 0.0 else 0.0
        v = (1.0 - s) * tr.v[i0] + s * tr.v[i1]
        u = (1.0 - s) * tr.motor_torque_nm[i0] + s * tr.motor_torque_nm[i1]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        q = h00 * tr.q[i0] + h10 * h * tr.v[i0] + h01 * tr.q[i1] + h11 * h * tr.v[i1]
        if self.x_index is not None and tr.travel_m and cycles:
            q[self.x_index] += cycles * tr.travel_m
        return q, v, u


class TrackingController:
    """u = u_ff(r) + Kp (q_ref(r) − q) + Kd (v_ref(r) − v) on the motor joints, r the phase
    clock (module docstring). It keeps state (the clock): one controller per run.

    Attributes:
        log_t_s, log_r_s, log_phase: each call's run time [s], reference time [s] and phase.
        touchdowns: [(run time [s], clock lead [s])] of every phase ended by a touchdown; the
            lead is how far the touchdown came before (> 0) or after (< 0) the reference's.
    """

    def __init__(self, reference: PhaseReference, multibody: Multibody, gains: PDGains, *,
                 feedforward: bool = True, resync_at_touchdown: bool = True,
                 touchdown_height_m: float = 1e-4, liftoff_height_m: float = 1e-3,
                 max_wait_fraction: float = 0.0, clock_start_s: float = 0.0):
        self.reference, self.multibody, self.gains = reference, multibody, gains
        self.feedforward, self.resync = feedforward, resync_at_touchdown
        self.touchdown_height_m, self.liftoff_height_m = touchdown_height_m, liftoff_height_m
        self.max_wait_fraction = max_wait_fraction
        self.motor_index = np.asarray(multibody.motor_index, dtype=int)
        self.kp, self.kd = gains.vectors(tuple(multibody.joint_names[i] for i in multibody.motor_index))
        self.log_t_s: list[float] = []
        self.log_r_s: list[float] = []
        self.log_phase: list[int] = []
        self.touchdowns: list[tuple[float, float]] = []
        if not 0.0 <= clock_start_s < reference.phase_duration_s(0):
            raise ValueError(f"clock start {clock_start_s} s: must be in the first phase, [0, "
                             f"{reference.phase_duration_s(0):g}) s")
        self.clock_start_s = float(clock_start_s)
        # phases started so far − 1, and when the current began (before 0 for a later start)
        self._k, self._start_t = 0, -self.clock_start_s
        self._lifted = False              # the touching-down contacts left the floor in this phase
        self._data = multibody.new_data()
        tr = reference.trajectory
        self._frames = [multibody.contact_frame[name] for name in tr.contact_names]
        active = [np.abs(np.asarray(tr.contact_forces_n)[a:b + 1, :, 1]).max(axis=0) > 0.0
                  for a, b in reference.phases] if self._frames else []
        n = len(active)
        self._touching_down = [[self._frames[c] for c in np.nonzero(active[(p + 1) % n] & ~active[p])[0]]
                               for p in range(n)]

    def _touched(self, p: int, q: np.ndarray) -> bool:
        """Whether phase p's touching-down contacts are down, having been up in this phase."""
        frames = self._touching_down[p] if self._touching_down else []
        if not frames:
            return False
        pin.framesForwardKinematics(self.multibody.model, self._data, q)
        heights = {f: self._data.oMf[f].translation[2] for f in self._frames}
        above = min(heights[f] for f in frames) - min(heights.values())
        self._lifted = self._lifted or above >= self.liftoff_height_m
        return self._lifted and above <= self.touchdown_height_m

    def _clock(self, t: float, q: np.ndarray) -> tuple[float, int]:
        """(reference time r [s], phase) at run time t, advancing the event clock."""
        ref = self.reference
        if not self.resync:
            return t + self.clock_start_s, ref.phase_at(t + self.clock_start_s)
        while True:
            p = self._k % ref.n_phases
            duration = ref.phase_duration_s(p)
            elapsed = t - self._start_t
            event = bool(self._touching_down and self._touching_down[p])
            down = event and self._touched(p, q)
            if down and elapsed >= 0.5 * duration:
                self.touchdowns.append((t, duration - elapsed))
                self._k, self._start_t, self._lifted = self._k + 1, t, False
            elif elapsed >= duration and not event:
                self._k, self._start_t, self._lifted = self._k + 1, self._start_t + duration, False
            elif elapsed >= duration * (1.0 + self.max_wait_fraction):
                self._k, self._start_t, self._lifted = self._k + 1, t, False
            else:
                break
        cycle = self._k // ref.n_phases
        return cycle * ref.period_s + ref.phase_offset_s(p) + min(elapsed, duration), p

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r, p = self._clock(t, q)
        self.log_t_s.append(t)
        self.log_r_s.append(r)
        self.log_phase.append(p)
        q_ref, v_ref, u_ff = self.reference.at(r, phase=p)
        m = self.motor_index
        u = self.kp * (q_ref[m] - q[m]) + self.kd * (v_ref[m] - v[m])
        return u + u_ff if self.feedforward else u


def hold(q_ref: np.ndarray, motor_index: tuple[int, ...], gains: PDGains) -> Controller:
    """The PD law holding the motor joints at q_ref (zero velocity, no feed-forward), with the
    uniform gains (``per_motor`` needs the motors' names: ``TrackingController``)."""
    if gains.per_motor:
        raise ValueError("hold: per-motor gains need the motors' names; use uniform gains")
    m = np.asarray(motor_index, dtype=int)
    target = np.asarray(q_ref, dtype=float)[m]

    def controller(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return gains.kp * (target - q[m]) - gains.kd * v[m]
    return controller


@dataclass(frozen=True)
class TrackingRun:
    """A run of a controller against a trajectory's reference.

    Attributes:
        run: the logged PyBullet run.
        period_s: the reference's cycle [s].
        cycles: whole cycles of the phase clock completed before the end or the fall.
        clock_s: (n,) the phase clock's reference time at each logged sample [s].
        motor_rms_rad: (cycles,) per completed cycle, RMS over samples and motor joints of
            q − q_ref [rad].
        pitch_rms_rad: (cycles,) per completed cycle, RMS of the base pitch − its reference [rad]
            (empty for a fixed base).
        pitch_amplitude_rad: (cycles,) per completed cycle, (max − min) / 2 of the base pitch [rad].
        touchdown_leads_s: (m,) how early (> 0) or late (< 0) each touchdown came against the
            reference [s] (empty on the plain clock).
    """

    run: BulletRun
    period_s: float
    cycles: int
    clock_s: np.ndarray
    motor_rms_rad: np.ndarray
    pitch_rms_rad: np.ndarray
    pitch_amplitude_rad: np.ndarray
    touchdown_leads_s: np.ndarray


def measure(world: BulletWorld, run: BulletRun, reference: PhaseReference,
            controller: TrackingController | None = None) -> TrackingRun:
    """The cycles and per-cycle errors of ``run`` against ``reference``, on the clock of the
    ``controller`` that ran it (None: plain time)."""
    mb = world.multibody
    t = np.asarray(run.t_s, dtype=float)
    if controller is not None and controller.log_t_s:
        lt, lr = np.array(controller.log_t_s), np.array(controller.log_r_s)
        lp = np.array(controller.log_phase)
        i = np.clip(np.searchsorted(lt, t + 1e-12, side="right") - 1, 0, len(lt) - 1)
        clock = lr[i] + (t - lt[i])          # the last sample follows its last call by a step
        phases = lp[i]
        leads = np.array([lead for _, lead in controller.touchdowns])
    else:
        clock, phases, leads = t, np.array([reference.phase_at(x) for x in t], dtype=int), np.zeros(0)
    half_step = 0.5 * run.physics_step_s
    n_cycles = math.floor((clock[-1] + half_step) / reference.period_s) if len(clock) else 0
    ref = np.array([reference.at(float(r), phase=int(p))[0] for r, p in zip(clock, phases)])
    ref = ref.reshape(len(clock), mb.nq)
    cycle_of = np.floor((clock + half_step) / reference.period_s).astype(int)
    m = list(mb.motor_index)
    motor, pitch, amp = [], [], []
    for c in range(n_cycles):
        sel = cycle_of == c
        if not sel.any():
            continue
        err = run.q[sel] - ref[sel]
        motor.append(float(np.sqrt(np.mean(err[:, m] ** 2))))
        if mb.base_index:
            k = mb.base_index[2]
            pitch.append(float(np.sqrt(np.mean(err[:, k] ** 2))))
            amp.append(float(0.5 * (run.q[sel, k].max() - run.q[sel, k].min())))
    return TrackingRun(run=run, period_s=reference.period_s, cycles=n_cycles, clock_s=clock,
                       motor_rms_rad=np.array(motor), pitch_rms_rad=np.array(pitch),
                       pitch_amplitude_rad=np.array(amp), touchdown_leads_s=leads)


def track(world: BulletWorld, trajectory: RobotTrajectory, gains: PDGains, cycles: float, *,
          resync_at_touchdown: bool = True, controller: Controller | None = None,
          log_every: int = 1, start: tuple[np.ndarray, np.ndarray] | None = None,
          clock_start_s: float = 0.0) -> TrackingRun:
    """Run ``cycles`` periods of run time [×period s] from the trajectory's first knot (q, v), or
    from ``start`` = (q₀, v₀) (a perturbed start, ``pipeline.sim.perturbed_starts``), with a fresh
    ``TrackingController`` (or ``controller`` instead, e.g. a deliberately wrong one, measured on
    the plain clock) whose phase clock starts at ``clock_start_s`` [s] after the first knot (a
    start drawn at a later knot of the first phase: that knot's time), and measure the run."""
    mb = world.multibody
    if trajectory.robot != mb.name:
        raise ValueError(f"trajectory is for {trajectory.robot!r}, the world holds {mb.name!r}")
    reference = PhaseReference(trajectory, mb.base_index[0] if mb.base_index else None)
    law = controller or TrackingController(reference, mb, gains, resync_at_touchdown=resync_at_touchdown,
                                           clock_start_s=clock_start_s)
    q0, v0 = (trajectory.q[0], trajectory.v[0]) if start is None else start
    run = simulate(world, law, q0, v0, cycles * reference.period_s, log_every=log_every)
    return measure(world, run, reference, law if isinstance(law, TrackingController) else None)
