"""The hybrid discrete dynamics of any robot description, linearised along a core motion (thesis
eqs. 2.10–2.13 for robots with a floating base and several contacts).

The state is x = (q, v) (nq + nv), the input u the motor torques (nu). Reference point i is knot i
of the motion without the duplicated pre-impact knots (M = the motion's intervals); step i holds
u_r,i over the interval Δt_i and integrates the contact-constrained dynamics of the interval's
mode, then, when the interval ends at a switch, applies the switch:

    M(q) a + h(q, v) + D v = Sᵀ u + J_cᵀ λ,      J_c a + J̇_c v = 0,

with J_c the rows of the mode's active contacts (x and z of a sticking ``point``, z of a
``roller`` or ``slide``, as the contact schedule's mode names them: a flat foot is a sticking heel
and a toe roller), by semi-implicit Euler over ``substeps`` substeps. A contact's rows are held
where the step finds it: a perturbed stance foot stays where it starts, and a velocity that moves
it is first removed by the inelastic projection v ← v − M⁻¹J_cᵀ (J_c M⁻¹ J_cᵀ)⁺ J_c v (what a
rigid floor does at once). At a touchdown (a
contact active after the switch and not before) the same projection with the rows of every
contact active after it is the impact map (M(v⁺ − v⁻) = J_cᵀ Λ, J_c v⁺ = 0); at a lift-off the
velocity carries on. Redundant rows, if a schedule has them, are handled by the pseudo-inverse.

The input held over step i is the interval's mean torque u_r,i = (u_k + u_k+1)/2 (the optimiser's
torque is linear over the interval; held at its knot value instead, the light feet's velocities
end up to 1.9 rad/s off the next knot, against 0.3 rad/s).

Then x_{i+1} ≈ A_i x_i + B_i u_i + C_i, C_i = F_i(x_r,i, u_r,i) − A_i x_r,i − B_i u_r,i, with A_i
and B_i by central differences of F_i (step ``fd_step``): the step map is a chain of KKT solves,
and its differences agree with the exact Jacobians to about 1e-8 of their size. ``defect`` is
|F_i(x_r,i, u_r,i) − x_r,i+1|∞ — how far the motion, integrated this way with u held over each
interval, departs from its own next knot (the optimiser integrates with accelerations linear over
the interval and holds contacts at position level, so it is not zero).

Touchdowns (``touchdown``). "fixed": the switch happens at the reference instant whatever the
state, so a perturbed swing foot that is δh above (or below) the floor then is held there for the
whole next mode — a state no floor allows, and one the linear model carries on. "event": the
switch happens when the landing contact reaches the floor, g(q) = 0 with g the floor-normal rows
of the contacts the switch adds, and the step is linearised across that event with the saltation
matrix of the impact (the two-link model's ``flow.impact_reset``, in any coordinates):

    δx⁺ = Δ' δx⁻ + (f⁺ − Δ' f⁻) (G δx⁻) / (G f⁻),      G = ∂g/∂x,

with δx⁻ = Φ' δx the perturbation the interval's flow Φ brings to the nominal instant, Δ the
impact (the projection above), f⁻ and f⁺ the vector fields (v, a) of the old and the new mode
before and after it (several added contacts: the event time shift −(G f⁻)⁺ G δx⁻ in least
squares). A perturbed landing foot is then on the floor after the step. It needs the landing
contact to approach the floor, G f⁻ < 0 (``landing_speed_m_s``); a touchdown that does not is
refused. Measured on tapdance_small's core motion (N = 200; the feet land at 0.047 m/s): the
open-loop monodromy's two unstable multipliers are 7.45e5 and 3.85e3 with "fixed", and 1.924e5
and 1.854e3 with "event" — the two-link model's (``linearise``, event-timed in minimal
coordinates) are 1.919e5 and 1.854e3. On biped7's walk (N = 40) the right toe comes down at
+0.004 m/s (moving up) and the right heel at −0.0007 m/s: "event" is refused there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.contact.schedule import ContactSchedule
from pipeline.dynamics.mode_rows import ModeRows
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody

Z = 2


@dataclass(frozen=True)
class CoreLinearisedCycle:
    """Shapes (M reference points, n = nq + nv, m = nu): x_ref (M, n), u_ref (M, m), A (M, n, n),
    B (M, n, m), C (M, n), dt_s (M,), mode (M,) the phase index of each step, switch_after (M,)
    bool, touchdown_after (M,) bool (the switch adds a contact), defect (M,) [m, rad, m/s, rad/s];
    touchdown: "fixed" or "event" (module docstring); landing_speed_m_s (M,): at a touchdown the
    floor-normal velocity of the landing contact just before it (the largest, if several; < 0:
    approaching), NaN elsewhere."""

    x_ref: np.ndarray
    u_ref: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt_s: np.ndarray
    mode: np.ndarray
    switch_after: np.ndarray
    touchdown_after: np.ndarray
    defect: np.ndarray
    touchdown: str = "fixed"
    landing_speed_m_s: np.ndarray | None = None

    @property
    def size(self) -> int:
        return int(self.x_ref.shape[0])


class ContactDynamics(ModeRows):
    """The constrained step F(x, u) of one robot under a contact schedule (module docstring): the
    schedule's held rows and projection (``pipeline.dynamics.mode_rows``), the constrained
    acceleration, the touchdown guard and the step."""

    def __init__(self, mb: Multibody, contact_names: tuple[str, ...], schedule: ContactSchedule):
        super().__init__(mb, contact_names, schedule.modes)

    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, mode: int) -> np.ndarray:
        """a of the constrained dynamics (module docstring) [m/s², rad/s²]."""
        mb = self.mb
        model, data = mb.model, self.data
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(model, data, q, v, np.zeros(model.nv)) + mb.damping * v
        rhs = mb.S @ u - h
        if not self.active(mode).any():
            return np.linalg.solve(M, rhs)
        J, dJv = self.rows(q, v, mode, velocity_terms=True)
        Minv = np.linalg.inv(M)
        free = Minv @ rhs
        lam = np.linalg.lstsq(J @ Minv @ J.T, -dJv - J @ free, rcond=1e-10)[0]
        return free + Minv @ J.T @ lam

    def landing_rows(self, q: np.ndarray, mode: int, after: int) -> np.ndarray:
        """(k, nq) ∂z/∂q of the floor-normal rows of the contacts active in ``after`` and not in
        ``mode`` (the guard of a touchdown), at q."""
        model, data = self.mb.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        new = self.active(after) & ~self.active(mode)
        rows = [pin.getFrameJacobian(model, data, self.frames[c], pin.LOCAL_WORLD_ALIGNED)[Z]
                for c in np.nonzero(new)[0]]
        return np.array(rows).reshape(-1, model.nv)

    def step(self, x: np.ndarray, u: np.ndarray, dt: float, substeps: int, mode: int,
             after: int | None, touchdown: bool) -> np.ndarray:
        """x after Δt [s] of ``mode`` under u held, then the switch into mode ``after`` (None: no
        switch) — an impact when ``touchdown``."""
        nq = self.mb.nq
        q, v = np.array(x[:nq], dtype=float), np.array(x[nq:], dtype=float)
        v = self.project(q, v, mode)
        h = dt / substeps
        for _ in range(substeps):
            a = self.acceleration(q, v, u, mode)
            v = v + h * a
            q = q + h * v
        if after is not None and touchdown:
            v = self.project(q, v, after)
        return np.concatenate([q, v])


def reference_steps(trajectory: RobotTrajectory) -> list[tuple[int, int, int, bool]]:
    """(knot, next knot after the switch or the interval, phase, ends in a switch) per step."""
    tr = trajectory
    P = len(tr.phase_start)
    steps = []
    for p in range(P):
        s, e = int(tr.phase_start[p]), int(tr.phase_end[p])
        for k in range(s, e):
            last = k + 1 == e
            nxt = int(tr.phase_start[(p + 1) % P]) if last else k + 1
            steps.append((k, nxt, p, last))
    return steps


def _jacobians(F, x0: np.ndarray, u0: np.ndarray, fd_step: float) -> tuple[np.ndarray, np.ndarray]:
    """(∂F/∂x, ∂F/∂u) at (x0, u0) by central differences."""
    n, m = x0.shape[0], u0.shape[0]
    A, B = np.zeros((n, n)), np.zeros((n, m))
    for j in range(n):
        e = np.zeros(n)
        e[j] = fd_step
        A[:, j] = (F(x0 + e, u0) - F(x0 - e, u0)) / (2.0 * fd_step)
    for j in range(m):
        e = np.zeros(m)
        e[j] = fd_step
        B[:, j] = (F(x0, u0 + e) - F(x0, u0 - e)) / (2.0 * fd_step)
    return A, B


def _landing(dyn: ContactDynamics, x_minus: np.ndarray, u: np.ndarray, mode: int,
             after: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(G (k, n), G f⁻ (k,), f⁻ (n,)) of a touchdown at the pre-impact state x⁻ (module docstring)."""
    nq = dyn.mb.nq
    q, v = x_minus[:nq], x_minus[nq:]
    f_minus = np.concatenate([v, dyn.acceleration(q, v, u, mode)])
    Jz = dyn.landing_rows(q, mode, after)
    G = np.hstack([Jz, np.zeros_like(Jz)])
    return G, G @ f_minus, f_minus


def _event_correction(dyn: ContactDynamics, x0: np.ndarray, u0: np.ndarray, h: float, substeps: int,
                      mode: int, after: int, fd_step: float, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ΔA, ΔB, G f⁻): what the saltation adds to the fixed-time step's Jacobians at a touchdown,
    A_event = A_fixed + ΔA (module docstring; A_fixed = Δ' Φ')."""
    nq = dyn.mb.nq
    flow = lambda x_, u_: dyn.step(x_, u_, h, substeps, mode, None, False)  # noqa: E731

    def impact(x_):
        return np.concatenate([x_[:nq], dyn.project(x_[:nq], x_[nq:], after)])

    x_minus = flow(x0, u0)
    G, rate, f_minus = _landing(dyn, x_minus, u0, mode, after)
    if not np.all(rate < 0.0):
        raise ValueError(f"touchdown = 'event': at step {step} the landing contact moves at "
                         f"{np.array2string(rate, precision=4)} m/s along the floor's normal, not towards "
                         f"the floor, so its touchdown has no event to linearise across (use 'fixed')")
    A_flow, B_flow = _jacobians(flow, x0, u0, fd_step)
    x_plus = impact(x_minus)
    f_plus = np.concatenate([x_plus[nq:], dyn.acceleration(x_plus[:nq], x_plus[nq:], u0, after)])
    impact_f = (impact(x_minus + fd_step * f_minus) - impact(x_minus - fd_step * f_minus)) / (2.0 * fd_step)
    shift = -np.linalg.pinv(rate[:, None]) @ G               # (1, n): δt = shift δx⁻
    jump = (impact_f - f_plus)[:, None] @ shift               # (n, n)
    return jump @ A_flow, jump @ B_flow, rate


def linearise_core_cycle(mb: Multibody, trajectory: RobotTrajectory, schedule: ContactSchedule,
                         substeps: int = 16, fd_step: float = 1e-6,
                         touchdown: str = "fixed") -> CoreLinearisedCycle:
    """A_i, B_i, C_i along the motion (module docstring); phase p of the motion is mode p of the
    schedule it was optimised on; ``touchdown`` "fixed" or "event" (module docstring)."""
    tr = trajectory
    if touchdown not in ("fixed", "event"):
        raise ValueError(f"touchdown = {touchdown!r}: 'fixed' or 'event'")
    if tr.robot != mb.name:
        raise ValueError(f"trajectory is for {tr.robot!r}, the model is {mb.name!r}")
    if substeps < 1 or not fd_step > 0.0:
        raise ValueError(f"substeps = {substeps} (≥ 1), fd_step = {fd_step} (> 0)")
    P = len(tr.phase_start)
    names = tuple(m.name for m in schedule.modes)
    if tr.mode_names and tuple(tr.mode_names) != names:
        raise ValueError(f"the motion's modes {tuple(tr.mode_names)} are not the schedule's {names}")
    if len(names) != P:
        raise ValueError(f"the motion has {P} phases, the schedule {len(names)} modes")
    dyn = ContactDynamics(mb, tuple(tr.contact_names), schedule)
    steps = reference_steps(tr)
    q, v, u = np.asarray(tr.q, float), np.asarray(tr.v, float), np.asarray(tr.motor_torque_nm, float)
    x_knot = np.hstack([q, v])
    M, n, m = len(steps), mb.nq + mb.nv, mb.nu
    x_ref = np.array([x_knot[k] for k, *_ in steps])
    u_ref = np.array([0.5 * (u[k] + u[k + 1]) for k, *_ in steps])
    A, B, C = np.zeros((M, n, n)), np.zeros((M, n, m)), np.zeros((M, n))
    dt, mode = np.zeros(M), np.zeros(M, dtype=int)
    switch, touch, defect = np.zeros(M, dtype=bool), np.zeros(M, dtype=bool), np.zeros(M)
    landing = np.full(M, np.nan)
    for i, (k, nxt, p, last) in enumerate(steps):
        after = (p + 1) % P if last else None
        td = bool(last and (dyn.active((p + 1) % P) & ~dyn.active(p)).any())
        h = float(tr.t_s[k + 1] - tr.t_s[k])
        F = lambda x_, u_: dyn.step(x_, u_, h, substeps, p, after, td)  # noqa: E731
        x0, u0 = x_ref[i], u_ref[i]
        f0 = F(x0, u0)
        A[i], B[i] = _jacobians(F, x0, u0, fd_step)
        if td and touchdown == "event":
            dA, dB, rate = _event_correction(dyn, x0, u0, h, substeps, p, after, fd_step, i)
            A[i] += dA
            B[i] += dB
            landing[i] = float(rate.max())
        elif td:
            x_minus = dyn.step(x0, u0, h, substeps, p, None, False)
            landing[i] = float(_landing(dyn, x_minus, u0, p, after)[1].max())
        C[i] = f0 - A[i] @ x0 - B[i] @ u0
        target = x_knot[nxt].copy()
        if last and p == P - 1 and mb.base_index:
            target[mb.base_index[0]] += tr.travel_m      # the next cycle's first knot, one travel on
        defect[i] = float(np.max(np.abs(f0 - target)))
        dt[i], mode[i], switch[i], touch[i] = h, p, last, td
    return CoreLinearisedCycle(x_ref=x_ref, u_ref=u_ref, A=A, B=B, C=C, dt_s=dt, mode=mode,
                               switch_after=switch, touchdown_after=touch, defect=defect,
                               touchdown=touchdown, landing_speed_m_s=landing)


def without(lin: CoreLinearisedCycle, index: int, tolerance: float = 1e-6) -> CoreLinearisedCycle:
    """The cycle without state coordinate ``index`` — one the dynamics do not depend on (a walker's
    forward position on a flat floor): refused when any other coordinate's step depends on it by
    more than ``tolerance`` (|∂x_{i+1}/∂x_index| off its own row)."""
    n = lin.x_ref.shape[1]
    keep = [c for c in range(n) if c != index]
    coupling = float(np.max(np.abs(lin.A[:, keep, index]))) if lin.size else 0.0
    if coupling > tolerance:
        raise ValueError(f"state coordinate {index} drives the others (|∂x⁺/∂x| up to {coupling:.3g} > "
                         f"{tolerance:g}): it cannot be dropped from the field's state")
    return CoreLinearisedCycle(
        x_ref=lin.x_ref[:, keep], u_ref=lin.u_ref, A=lin.A[:, keep][:, :, keep], B=lin.B[:, keep],
        C=lin.C[:, keep], dt_s=lin.dt_s, mode=lin.mode, switch_after=lin.switch_after,
        touchdown_after=lin.touchdown_after, defect=lin.defect, touchdown=lin.touchdown,
        landing_speed_m_s=lin.landing_speed_m_s)
