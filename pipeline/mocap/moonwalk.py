"""A synthesised moonwalk (thesis §5.4) from a recorded walk's stride: no moonwalk recording exists.

The thesis converts a human moonwalk; the marker data here hold a forward walk only, so the
moonwalk is *constructed* on the robot's body, and what is synthesised is stated here:

- **Contacts** (the thesis' moonwalk): in the first half cycle the right foot stands on its toe
  (a pivot: ``point``, x and z held) and the left foot, heel on the floor, slides backwards on
  its heel (``roller``: z held, no friction); in the second half the sides swap. The sliding
  heel's height is the thesis' closed-loop condition y_m = 0 (eqs. 5.37–5.38).
- **Foot placements** (chosen, rest to rest as the thesis' given foot trajectories): the stance
  toe stays where it is; the sliding heel moves from ``step_m`` ahead of the stance foot's heel
  to ``step_m`` behind it by a quintic s ↦ 10s³ − 15s⁴ + 6s⁵ of the half cycle's fraction s (at
  rest at both switches, so a switch needs no impact to stop the foot). The stance heel rises to
  ``heel_lift_m`` and the sliding toe to ``toe_lift_m`` by h·sin²(πs): at every switch both feet
  are flat (all four points on the floor), in between only the two contact points touch it. The
  body travels −2·``step_m`` per cycle: backwards.
- **Joint angles**: per frame, an inverse kinematics of the robot's whole configuration with the
  four point conditions above (stance toe x and z, stance heel z, sliding heel x and z, sliding toe
  z: six rows, weighted ``HOLD_WEIGHT``) and, in least squares, the motion joints near the
  recorded walk's (retargeted) angles **played backwards in time** — reversed, a walk's stance leg
  moves forward under the hip and its swing leg backwards, as a moonwalk's legs do. The reversed
  stride's offset against the moonwalk's clock is the one of ``shifts`` candidates (fractions of
  the period) whose IK tracks the reversed angles best (fixed grid, the least squares' own cost).

The period is the walk's (the Froude-scaled stride). The result is a ``RecordedCycle`` like an
imported stride: the synthesised motion joints' Fourier series (what the optimiser tracks), the
whole configuration's (its starting guess), the contact tracks per point (what ``gait_schedule``
turns into modes), and — as "the human" in figures and the recording — the reversed walk.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.mocap.fourier import fit_fourier
from pipeline.mocap.walk_cycle import CONTACT_POINTS, RecordedCycle, contact_switches
from pipeline.robots.multibody import Multibody

HOLD_WEIGHT = 1e6
"""Weight per metre of the point conditions against σ-normalised angle deviations."""

LIMIT_MARGIN_RAD = 0.05
"""The synthesised joints stay this far inside the robot's joint limits [rad]: beyond it a
penalty of ``LIMIT_WEIGHT`` per radian (1 mrad past it costs as much as 1 σ of tracking)."""

LIMIT_WEIGHT = 1e3


@dataclass(frozen=True)
class MoonwalkSettings:
    """step_m: the sliding heel's travel either side of the stance heel [m] (cycle travel
    −2·step_m); heel_lift_m: the stance heel's height mid-phase [m]; toe_lift_m: the sliding toe's
    [m]; frames: samples of the cycle (even: each half the same); sigma_rad: (n,) the tracked
    angles' σ; shifts: candidate offsets of the reversed walk (fractions of the period)."""

    step_m: float = 0.06
    heel_lift_m: float = 0.012
    toe_lift_m: float = 0.004
    frames: int = 200
    sigma_rad: tuple = ()
    shifts: tuple = tuple(np.round(np.arange(0.0, 1.0, 0.1), 3))


@dataclass(frozen=True)
class MoonwalkFrames:
    """The synthesis over one cycle: t_s (F,), q (F, nq) [m, rad], contact (F, 4) bool
    (``CONTACT_POINTS``), reference (F, n) the reversed walk's angles tracked [rad], point_error_m
    (F,) the largest miss of a point condition [m], shift (fraction of the period), travel_m."""

    t_s: np.ndarray
    q: np.ndarray
    contact: np.ndarray
    reference: np.ndarray
    point_error_m: np.ndarray
    shift: float
    travel_m: float


def _quintic(s: np.ndarray) -> np.ndarray:
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)


def targets(t_s: np.ndarray, period_s: float, foot_m: float, st: MoonwalkSettings) -> dict:
    """Per frame: which side stands on its toe (+1 right, −1 left), the stance toe's x, the
    stance heel's and sliding toe's heights and the sliding heel's x [m]. ``foot_m``: heel → toe."""
    half = period_s / 2.0
    k = np.floor(np.asarray(t_s) / half).astype(int)          # half cycle 0 (right toe), 1 (left toe)
    s = np.asarray(t_s) / half - k
    L = st.step_m
    toe_x = -L * k                                             # stance toe: 0, then −L
    heel_x = toe_x - foot_m + L - 2.0 * L * _quintic(s)        # sliding heel: +L → −L of the stance heel
    bump = np.sin(np.pi * s) ** 2
    return {"side": np.where(k == 0, 1, -1), "toe_x": toe_x, "slide_heel_x": heel_x,
            "stance_heel_z": st.heel_lift_m * bump, "slide_toe_z": st.toe_lift_m * bump}


def _solve_frame(ev: PointEvaluator, robot: Multibody, guess: np.ndarray, tgt: dict, k: int,
                 ref: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, float]:
    """One frame's IK (module docstring); returns q and the largest point-condition miss [m]."""
    rh, rt, lh, lt = (CONTACT_POINTS.index(n) for n in ("right_heel", "right_toe", "left_heel", "left_toe"))
    st_toe, st_heel, sl_heel, sl_toe = (rt, rh, lh, lt) if tgt["side"][k] > 0 else (lt, lh, rh, rt)
    motion = list(robot.motion_index)
    want = np.array([tgt["toe_x"][k], 0.0, tgt["stance_heel_z"][k], tgt["slide_heel_x"][k], 0.0,
                     tgt["slide_toe_z"][k]])
    lo, hi = robot.lower + LIMIT_MARGIN_RAD, robot.upper - LIMIT_MARGIN_RAD
    rows = ((st_toe, 0), (st_toe, 2), (st_heel, 2), (sl_heel, 0), (sl_heel, 2), (sl_toe, 2))

    def residual(q):
        p = ev.evaluate(q[None], derivatives=False).p[0]
        holds = np.array([p[c, a] for c, a in rows]) - want
        out = LIMIT_WEIGHT * (np.minimum(0.0, q - lo) + np.maximum(0.0, q - hi))
        return np.concatenate([HOLD_WEIGHT * holds, (q[motion] - ref) / sigma, out])

    def jacobian(q):
        J = ev.evaluate(q[None], derivatives=False).J[0]
        track = np.zeros((len(motion), robot.nq))
        track[np.arange(len(motion)), motion] = 1.0 / sigma
        out = np.diag(LIMIT_WEIGHT * ((q < lo) | (q > hi)).astype(float))
        return np.vstack([HOLD_WEIGHT * np.stack([J[c, a] for c, a in rows]), track, out])

    fit = least_squares(residual, guess, jac=jacobian, method="lm", xtol=1e-14, ftol=1e-14)
    miss = float(np.max(np.abs(residual(fit.x)[:len(rows)]))) / HOLD_WEIGHT
    return fit.x, miss


def synthesise(robot: Multibody, walk: RecordedCycle, st: MoonwalkSettings) -> MoonwalkFrames:
    """The moonwalk's frames on ``robot`` from the (retargeted) walk ``walk`` (module docstring)."""
    frames = tuple(robot.contact_frame[p] for p in CONTACT_POINTS)
    ev = PointEvaluator(robot, frames)
    period = walk.period_s
    t = np.arange(st.frames) * (period / st.frames)
    q0 = walk.configuration(np.zeros(1))[0]
    foot = _foot_length(robot, ev, q0)
    tgt = targets(t, period, foot, st)
    sigma = np.asarray(st.sigma_rad, dtype=float) if len(st.sigma_rad) else np.full(len(walk.joints), np.radians(5.0))

    def run(ts, shift):
        ref = walk.evaluate(np.mod(shift * period - ts, period))
        sub = targets(ts, period, foot, st)
        q, guess, cost, miss = np.zeros((len(ts), robot.nq)), _start(robot, walk, ref[0]), 0.0, np.zeros(len(ts))
        for k in range(len(ts)):
            guess, miss[k] = _solve_frame(ev, robot, guess, sub, k, ref[k], sigma)
            q[k] = guess
            cost += float(np.sum(((guess[list(robot.motion_index)] - ref[k]) / sigma) ** 2))
        return q, ref, cost, miss

    coarse = t[:: max(1, st.frames // 20)]
    best = min(st.shifts, key=lambda sh: run(coarse, sh)[2])
    q, ref, _, miss = run(t, best)
    contact = np.zeros((st.frames, len(CONTACT_POINTS)), dtype=bool)
    right = tgt["side"] > 0
    contact[:, CONTACT_POINTS.index("right_toe")] = right
    contact[:, CONTACT_POINTS.index("left_heel")] = right
    contact[:, CONTACT_POINTS.index("left_toe")] = ~right
    contact[:, CONTACT_POINTS.index("right_heel")] = ~right
    return MoonwalkFrames(t_s=t, q=q, contact=contact, reference=ref, point_error_m=miss,
                          shift=float(best), travel_m=-2.0 * st.step_m)


def _foot_length(robot: Multibody, ev: PointEvaluator, q: np.ndarray) -> float:
    """Heel → toe distance [m] of the right foot (a rigid foot: any configuration)."""
    p = ev.evaluate(q[None], derivatives=False).p[0]
    a, b = CONTACT_POINTS.index("right_heel"), CONTACT_POINTS.index("right_toe")
    return float(np.linalg.norm(p[b] - p[a]))


def _start(robot: Multibody, walk: RecordedCycle, ref0: np.ndarray) -> np.ndarray:
    """A first guess: the walk's first configuration with the motion joints on the reference."""
    q = walk.configuration(np.zeros(1))[0].copy()
    q[list(robot.motion_index)] = ref0
    q[robot.base_index[0]] = 0.0
    return q


def moonwalk_cycle(robot: Multibody, walk: RecordedCycle, st: MoonwalkSettings,
                   harmonics: int) -> tuple[RecordedCycle, MoonwalkFrames]:
    """The synthesised moonwalk as a ``RecordedCycle`` (module docstring) and its frames."""
    mw = synthesise(robot, walk, st)
    motion = list(robot.motion_index)
    theta = mw.q[:, motion]
    fit = fit_fourier(mw.t_s, theta, walk.period_s, harmonics)
    x = robot.base_index[0]
    c = mw.q.copy()
    c[:, x] -= mw.travel_m * mw.t_s / walk.period_s
    cfit = fit_fourier(mw.t_s, c, walk.period_s, harmonics)
    # the reversed walk's frames as "the human": nearest recorded frame of (shift − t) mod T
    back = np.mod(mw.shift * walk.period_s - mw.t_s, walk.period_s)
    j = np.clip(np.searchsorted(walk.frame_t_s, back), 0, len(walk.frame_t_s) - 1)
    cycle = replace(
        walk, source=f"{walk.source} (a moonwalk synthesised from its stride; no moonwalk recording)",
        fourier_cos=fit.cos, fourier_sin=fit.sin, fit_rms_rad=fit.residual_rms,
        fit_max_rad=fit.residual_max, frame_human_rad=mw.reference, frame_theta_rad=theta,
        t_s=walk.t_s, theta_rad=fit.evaluate(walk.t_s, 0), frame_t_s=mw.t_s,
        frame_q=walk.frame_q[j], frame_points_m=walk.frame_points_m[j], frame_contact=mw.contact,
        switch_times_s=contact_switches(mw.t_s, mw.contact, walk.period_s),
        config_joints=tuple(robot.joint_names), config_cos=cfit.cos, config_sin=cfit.sin,
        travel_m=mw.travel_m)
    return cycle, mw
