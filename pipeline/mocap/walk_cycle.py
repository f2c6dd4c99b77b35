"""One stride of a recorded walk as a closed cycle of a robot's motion joints, and its contact tracks.

From the sagittal inverse kinematics of a marker file (``sagittal_ik``) and the per-point gait
contacts (``gait_events`` run on each heel and toe marker alone):

1. the stride: from one right heel strike to the next (array frames [i0, i1)), its period the
   time between them in the file's clock;
2. the human → robot scale: lengths by the leg (hip → ankle, thigh + shank), time by Froude
   similarity, t_robot = t_human · sqrt(L_robot / L_human), so the walk keeps its Froude number
   v² / (g L) (angles are unchanged by the scale);
3. the motion joints (names of ``planar_chain.JOINTS``) over the stride's frames — the human's, or
   their retargeting onto the robot's body (``pipeline.dynamics.retarget``) — closed by a real
   Fourier series of the robot's period (``fourier.fit_fourier``): periodic by construction, the
   derivatives the series' own;
4. each contact point's track over the stride's frames (True where that heel or toe is down).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import InputError
from pipeline.mocap.fourier import evaluate_series, fit_fourier
from pipeline.mocap.gait_events import GaitEvents
from pipeline.mocap.planar_chain import JOINTS
from pipeline.mocap.planar_chain import points as chain_points
from pipeline.mocap.sagittal_ik import SagittalIK

CONTACT_POINTS = ("right_heel", "right_toe", "left_heel", "left_toe")
"""The contact tracks' order."""


@dataclass(frozen=True)
class RecordedCycle:
    """One closed stride of a recorded walk in a robot's motion joints, on the robot's clock.

    Fields (F = frames of the stride, N = uniform samples, n = motion joints, H = harmonics):
        source: the marker file.
        joints: (n,) motion joint names (``planar_chain.JOINTS`` names).
        period_s: the robot's cycle [s] (the human's × ``time_scale``).
        human_period_s: the stride in the file's clock [s]; human_t0_s: its first frame's time [s].
        time_scale: robot time / human time; length_scale: robot leg / human leg (Froude: time_scale
            = sqrt(length_scale)); human_leg_m, robot_leg_m: the two legs (thigh + shank) [m].
        fourier_cos, fourier_sin: (H+1, n) coefficients [rad]; q(t) = Σ a_h cos(hωt) + b_h sin(hωt).
        fit_rms_rad, fit_max_rad: (n,) series against the frames it fits.
        frame_human_rad: (F, n) the human's motion joints (IK); frame_theta_rad: (F, n) what the
            series fits (the retargeted angles, or the human's).
        t_s: (N,) uniform samples in [0, period) [s]; theta_rad: (N, n) the series there.
        frame_t_s: (F,) stride frames on the robot clock, from 0 [s]; frame_q: (F, 9) the IK's
            coordinates (``planar_chain.JOINTS``; hip x, z scaled to the robot [m]).
        frame_points_m: (F, 10, 2) the fitted landmarks (``planar_chain.POINTS``), scaled [m].
        contact_points: (4,) ``CONTACT_POINTS``; frame_contact: (F, 4) bool, that point down.
        switch_times_s: the instants [s] (robot clock, in [0, period)) at which a contact track
            changes: a strike at its first frame down, a lift-off at its last frame down.
        ik_residual_rms_m, ik_residual_max_m: the IK's landmark distance over the stride [m] (human scale).
        config_joints: (nq,) names of the robot's coordinates; config_cos, config_sin: (H+1, nq)
            the series of the robot's whole configuration over the stride (the retargeting; the
            base's x less its travel); travel_m: the base's x travel over the stride [m] (empty
            and 0 without a retargeting).
        contact_kinds: (4,) the import robot's default kind of each ``contact_points`` entry (its
            description's; empty: every point a ``point``) — what a point down alone on its foot is.
    """

    source: str
    joints: tuple
    period_s: float
    human_period_s: float
    human_t0_s: float
    time_scale: float
    length_scale: float
    human_leg_m: float
    robot_leg_m: float
    fourier_cos: np.ndarray
    fourier_sin: np.ndarray
    fit_rms_rad: np.ndarray
    fit_max_rad: np.ndarray
    frame_human_rad: np.ndarray
    frame_theta_rad: np.ndarray
    t_s: np.ndarray
    theta_rad: np.ndarray
    frame_t_s: np.ndarray
    frame_q: np.ndarray
    frame_points_m: np.ndarray
    contact_points: tuple
    frame_contact: np.ndarray
    switch_times_s: np.ndarray
    ik_residual_rms_m: float
    ik_residual_max_m: float
    config_joints: tuple = ()
    config_cos: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    config_sin: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    travel_m: float = 0.0
    contact_kinds: tuple = ()

    def evaluate(self, t_s: np.ndarray, derivative: int = 0) -> np.ndarray:
        """(T, n) the motion joints' ``derivative``-th time derivative at robot times ``t_s`` [s]."""
        return evaluate_series(self.fourier_cos, self.fourier_sin, self.period_s, t_s, derivative)

    def configuration(self, t_s: np.ndarray, derivative: int = 0) -> np.ndarray:
        """(T, nq) the retargeted whole configuration's ``derivative`` at robot times ``t_s`` [s]
        (x with its travel d·t/T), in ``config_joints`` order."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        out = evaluate_series(self.config_cos, self.config_sin, self.period_s, t, derivative)
        x = self.config_joints.index("slide_x")
        if derivative == 0:
            out[:, x] += self.travel_m * t / self.period_s
        elif derivative == 1:
            out[:, x] += self.travel_m / self.period_s
        return out


def stride_scale(ik: SagittalIK, robot_leg_m: float) -> tuple[float, float]:
    """(length scale robot / human leg, Froude time scale its square root)."""
    length = robot_leg_m / (ik.geometry.thigh_m + ik.geometry.shank_m)
    return float(length), float(np.sqrt(length))


def stride_frames(events: GaitEvents, stride: int = 0, source: str = "") -> tuple[int, int]:
    """Array frames [i0, i1) of stride ``stride``: right heel strike number ``stride`` to the next."""
    strikes = [e.index for e in events.events if e.side == "right" and e.kind == "heel_strike"]
    if len(strikes) < stride + 2:
        raise InputError(f"stride {stride} needs {stride + 2} right heel strikes, the clip has "
                         f"{len(strikes)}", file=source, field="stride")
    return strikes[stride], strikes[stride + 1]


def contact_switches(frame_t_s: np.ndarray, contact: np.ndarray, period_s: float) -> np.ndarray:
    """Sorted instants in [0, period) where any of the (F, C) cyclic tracks changes (module docstring)."""
    out = set()
    F = contact.shape[0]
    for c in range(contact.shape[1]):
        for i in range(F):
            before, now = contact[i - 1, c], contact[i, c]
            if now and not before:
                out.add(float(frame_t_s[i]))
            elif before and not now:
                out.add(float(frame_t_s[i - 1]) % period_s)
    return np.array(sorted(out))


def recorded_cycle(ik: SagittalIK, tracks: np.ndarray, i0: int, i1: int, joints: tuple,
                   robot_leg_m: float, harmonics: int, samples: int,
                   fitted: np.ndarray | None = None, configuration: np.ndarray | None = None,
                   config_joints: tuple = (), time_scale: float | None = None) -> RecordedCycle:
    """The cycle of frames [i0, i1) of ``ik`` (``tracks``: (T, 4) contacts in ``CONTACT_POINTS``
    order over the whole clip); ``robot_leg_m`` the robot's thigh + shank [m]; ``fitted``: (F, n)
    the values the series fits (default: the human's motion joints); ``configuration``: (F, nq)
    the robot's whole retargeted configuration (``config_joints`` order), fitted likewise, x
    detrended by its travel (extrapolated one frame past the stride's last); ``time_scale``:
    robot / human time (default: Froude's)."""
    missing = [j for j in joints if j not in JOINTS]
    if missing:
        raise InputError(f"motion joints {missing} are not coordinates of the sagittal chain "
                         f"({', '.join(JOINTS)})", file=ik.source, field="joints")
    human_leg = ik.geometry.thigh_m + ik.geometry.shank_m
    length_scale, froude = stride_scale(ik, robot_leg_m)
    time_scale = froude if time_scale is None else float(time_scale)
    t_h = ik.times_s[i0:i1] - ik.times_s[i0]
    human_period = float(ik.times_s[i1] - ik.times_s[i0])
    period = human_period * time_scale
    frame_t = t_h * time_scale
    cols = [JOINTS.index(j) for j in joints]
    q = ik.q[i0:i1].copy()
    if 2 * harmonics + 1 > q.shape[0]:
        raise InputError(f"{harmonics} harmonics need {2 * harmonics + 1} frames; the stride has "
                         f"{q.shape[0]}", file=ik.source, field="harmonics")
    human = q[:, cols].copy()
    values = human if fitted is None else np.asarray(fitted, dtype=float)
    fit = fit_fourier(frame_t, values, period, harmonics)
    t = np.arange(samples) * (period / samples)
    extra = {}
    if configuration is not None:
        c = np.asarray(configuration, dtype=float).copy()
        x = config_joints.index("slide_x")
        travel = float(2 * c[-1, x] - c[-2, x] - c[0, x])
        c[:, x] -= travel * frame_t / period
        cfit = fit_fourier(frame_t, c, period, harmonics)
        extra = {"config_joints": tuple(config_joints), "config_cos": cfit.cos, "config_sin": cfit.sin,
                 "travel_m": travel}
    q[:, :2] *= length_scale
    points = chain_points(ik.q[i0:i1], ik.geometry) * length_scale
    contact = np.asarray(tracks[i0:i1], dtype=bool)
    return RecordedCycle(
        source=ik.source, joints=tuple(joints), period_s=period, human_period_s=human_period,
        human_t0_s=float(ik.times_s[i0]), time_scale=time_scale, length_scale=float(length_scale),
        human_leg_m=float(human_leg), robot_leg_m=float(robot_leg_m), fourier_cos=fit.cos,
        fourier_sin=fit.sin, fit_rms_rad=fit.residual_rms, fit_max_rad=fit.residual_max,
        frame_human_rad=human, frame_theta_rad=values.copy(), t_s=t,
        theta_rad=fit.evaluate(t, 0), frame_t_s=frame_t, frame_q=q, frame_points_m=points,
        contact_points=CONTACT_POINTS, frame_contact=contact,
        switch_times_s=contact_switches(frame_t, contact, period),
        ik_residual_rms_m=float(np.sqrt(np.mean(ik.residual_m[i0:i1] ** 2))),
        ik_residual_max_m=float(np.max(ik.residual_m[i0:i1])), **extra)
