"""A real-world check of the dynamics: the vertical floor force a walk's kinematics imply, against
the force plates that recorded it (issue 9, item 7).

Model: the sagittal 7-link chain fitted by ``sagittal_ik`` carries Winter's segments
(``pipeline.robots.anthropometry``, Winter 2009 table 4.1) for the subject's mass: HAT at 0.626 of
hip → shoulder, each thigh at 0.433 of hip → knee, shank at 0.433 of knee → ankle, foot at 0.5 of
ankle → toe. Newton's law for the whole body gives the total vertical floor force

    F_z(t) = m (g + z̈_com(t))

from the centre of mass height z_com alone. z_com is low-pass filtered — a 4th-order zero-lag
Butterworth (2nd order run forward and backward) at ``cutoff_hz``, 6 Hz by default (Winter's usual
cut-off for walking markers) — and differentiated twice by central differences. The plates'
vertical forces get the same filter at their own rate and are then sampled at the marker times,
so both curves have the same bandwidth.

Per foot: a foot carries force while the markers put it on the floor (``gait_events``); in single
support it carries F_z, in double support F_z is shared by the lever rule about the centre of mass,
F_right = F_z (x_left − x_com) / (x_left − x_right) clipped to [0, F_z], with x_foot the forward
position of that foot's lower landmark (its heel just after heel strike, its toe before toe off).
Only kinematics enter: the plates are the ground truth, never an input.

The comparison is over the frames where every foot the markers put on the floor stands on a plate
(a contact phase counts as on a plate when the plate reads > ``contact_n`` over at least half of
it); elsewhere a foot on the bare floor would make the plates read short.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, filtfilt

from pipeline.mocap.force_plates import ForcePlates
from pipeline.mocap.gait_events import SIDES, GaitEvents
from pipeline.mocap.planar_chain import POINTS, points
from pipeline.mocap.sagittal_ik import SagittalIK
from pipeline.robots.anthropometry import WINTER_2009

G = 9.81
"""Gravity [m/s²]."""
DEFAULT_CUTOFF_HZ = 6.0
DEFAULT_CONTACT_N = 20.0


@dataclass(frozen=True)
class GrfComparison:
    """Vertical floor forces of a trial, model against plates, at the marker times (T frames).

    Fields:
        times_s: (T,); body_weight_n: m g [N].
        model_n, plate_n: (T, 3) vertical force, columns total, right, left [N].
        window: (T,) bool, the frames compared (every foot on the floor stands on a plate).
        contact: (T, 2) bool, the right and left foot on the floor (from the markers).
        cutoff_hz: the low-pass filter's cut-off.
    """

    times_s: np.ndarray
    body_weight_n: float
    model_n: np.ndarray
    plate_n: np.ndarray
    window: np.ndarray
    contact: np.ndarray
    cutoff_hz: float

    def rms_fraction(self) -> dict[str, float]:
        """RMS of model − plate over the window, as a fraction of body weight: total, right, left."""
        err = (self.model_n - self.plate_n)[self.window]
        rms = np.sqrt(np.mean(err ** 2, axis=0)) / self.body_weight_n
        return dict(zip(("total", "right", "left"), (float(v) for v in rms)))

    def mean_fraction(self) -> dict[str, float]:
        """Mean total vertical force / body weight: the model over the whole trial, the model and
        the plates over the window."""
        return {"model_trial": float(np.mean(self.model_n[:, 0]) / self.body_weight_n),
                "model_window": float(np.mean(self.model_n[self.window, 0]) / self.body_weight_n),
                "plate_window": float(np.mean(self.plate_n[self.window, 0]) / self.body_weight_n)}


def lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """4th-order zero-lag Butterworth low-pass of (T, …) samples along axis 0."""
    b, a = butter(2, cutoff_hz / (0.5 * rate_hz))
    return filtfilt(b, a, x, axis=0)


def segment_coms(ik: SagittalIK) -> tuple[np.ndarray, np.ndarray]:
    """((T, 7, 2) centres of mass [m] of HAT, right thigh, shank, foot, left thigh, shank, foot;
    (7,) their mass fractions)."""
    p = points(ik.q, ik.geometry)
    i = {n: k for k, n in enumerate(POINTS)}
    w = WINTER_2009

    def along(a: str, b: str, f: float) -> np.ndarray:
        return p[:, i[a]] + f * (p[:, i[b]] - p[:, i[a]])

    coms = [along("hip", "shoulder", w["hat"].com_from_proximal)]
    fractions = [w["hat"].mass]
    for side in SIDES:
        coms += [along("hip", f"{side}_knee", w["thigh"].com_from_proximal),
                 along(f"{side}_knee", f"{side}_ankle", w["leg"].com_from_proximal),
                 along(f"{side}_ankle", f"{side}_toe", w["foot"].com_from_proximal)]
        fractions += [w["thigh"].mass, w["leg"].mass, w["foot"].mass]
    return np.stack(coms, axis=1), np.array(fractions)


def body_com(ik: SagittalIK) -> np.ndarray:
    """(T, 2) whole-body centre of mass (forward, up) [m]."""
    coms, fractions = segment_coms(ik)
    return np.einsum("tkd,k->td", coms, fractions) / fractions.sum()


def model_vertical_force(ik: SagittalIK, events: GaitEvents, mass_kg: float,
                         cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """(T, 3) total, right and left vertical floor force [N] from the kinematics (module docstring)."""
    rate = 1.0 / float(np.median(np.diff(ik.times_s)))
    com = lowpass(body_com(ik), rate, cutoff_hz)
    z_dd = np.gradient(np.gradient(com[:, 1], ik.times_s), ik.times_s)
    total = mass_kg * (G + z_dd)
    p = points(ik.q, ik.geometry)
    i = {n: k for k, n in enumerate(POINTS)}
    support = []
    for side in SIDES:
        heel, toe = p[:, i[f"{side}_heel"]], p[:, i[f"{side}_toe"]]
        support.append(np.where(heel[:, 1] <= toe[:, 1], heel[:, 0], toe[:, 0]))
    right_on, left_on = events.contact[:, 0], events.contact[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        lever = np.clip((support[1] - com[:, 0]) / (support[1] - support[0]), 0.0, 1.0)
    share = np.where(right_on & left_on, lever, np.where(right_on, 1.0, 0.0))
    share = np.where(~right_on & ~left_on, 0.5, share)     # flight: no foot down (none in walking)
    return np.stack([total, share * total, (1.0 - share) * total], axis=1)


def plate_vertical_force(plates: ForcePlates, times_s: np.ndarray, axis: str,
                         cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """(T, 3) the plates' total, right and left vertical force [N], filtered as the model's and
    sampled at ``times_s``; ``axis`` is the plates' vertical axis."""
    feet = np.stack([plates.force_n(side, axis) for side in SIDES], axis=1)
    feet = lowpass(feet, plates.rate_hz, cutoff_hz)
    at = np.stack([np.interp(times_s, plates.times_s, feet[:, k]) for k in range(2)], axis=1)
    return np.column_stack([at.sum(axis=1), at])


def plate_window(events: GaitEvents, plates: ForcePlates, axis: str,
                 contact_n: float = DEFAULT_CONTACT_N) -> np.ndarray:
    """(T,) bool: frames where every foot the markers put on the floor stands on a plate."""
    t = events.times_s
    ok = np.ones(t.shape, dtype=bool)
    for k, side in enumerate(SIDES):
        on_plate = np.interp(t, plates.times_s, (plates.force_n(side, axis) > contact_n).astype(float)) > 0.5
        on = events.contact[:, k]
        edges = np.diff(np.concatenate(([False], on, [False])).astype(int))
        for start, stop in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]):
            if np.mean(on_plate[start:stop]) < 0.5:
                ok[start:stop] = False
    return ok


def compare_vertical_grf(ik: SagittalIK, events: GaitEvents, plates: ForcePlates, mass_kg: float,
                         vertical_axis: str = "y", cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                         contact_n: float = DEFAULT_CONTACT_N) -> GrfComparison:
    """The model's vertical floor forces against the plates' (module docstring)."""
    return GrfComparison(times_s=ik.times_s.copy(), body_weight_n=mass_kg * G,
                         model_n=model_vertical_force(ik, events, mass_kg, cutoff_hz),
                         plate_n=plate_vertical_force(plates, ik.times_s, vertical_axis, cutoff_hz),
                         window=plate_window(events, plates, vertical_axis, contact_n),
                         contact=events.contact.copy(), cutoff_hz=cutoff_hz)
