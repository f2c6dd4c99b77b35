"""Recorded markers → the sagittal 7-link chain's angles by least-squares inverse kinematics.

1. Landmarks: the experiment's mapping names, for each landmark of the chain, the file's marker
   (or markers, averaged) that stands for it — e.g. for OpenSim's gait marker set::

       {"right_asis": "R.ASIS", "left_asis": "L.ASIS", "right_psis": "R.PSIS", "left_psis": "L.PSIS",
        "shoulder": ["R.Shoulder", "L.Shoulder"],
        "right_knee": "R.Knee", "right_ankle": "R.Ankle", "right_heel": "R.Heel", "right_toe": "R.Toe",
        "left_knee": "L.Knee", ...}

   The hip joint centre is either mapped directly (``"hip"``) or placed from the four pelvis
   markers by Bell, Pedersen & Brand (1990): 19 % of the inter-ASIS width behind and 30 % below
   the ASIS midpoint, in the pelvis' own axes (forward = PSIS midpoint → ASIS midpoint).
2. Sagittal plane: vertical = the file's up axis; forward = the principal direction of the hip's
   horizontal travel over the clip, signed along the travel. Coordinates are the file's own
   (x = position · forward, z = height), so force-plate positions compare directly.
3. Geometry (``ChainGeometry``), from the clip: each segment's length is the median over frames
   of its projected landmark distance; each foot's heel and toe offsets from the ankle are their
   median over the frames where the foot lies flat (heel and toe both slower than
   ``flat_speed_m_s``: mid-stance), which defines ankle = 0 as that flat foot under a vertical
   shank.
4. Per frame, q (``planar_chain.JOINTS``) minimises Σ |landmark(q) − marker|² over the ten
   landmarks (Gauss–Newton with the chain's exact Jacobian, from the previous frame's q).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from pipeline.errors import InputError
from pipeline.mocap.marker_set import AXES, MarkerTrajectories
from pipeline.mocap.planar_chain import JOINTS, POINTS, SIDES, ChainGeometry, points, points_jacobian

PELVIS = ("right_asis", "left_asis", "right_psis", "left_psis")
BELL_POSTERIOR, BELL_INFERIOR = 0.19, 0.30
"""Bell et al. (1990) hip joint centre behind / below the ASIS midpoint, × inter-ASIS width."""
DEFAULT_FLAT_SPEED_M_S = 0.1
"""A foot whose heel and toe both move slower than this [m/s] lies flat on the floor."""

LandmarkMap = Mapping[str, "str | Sequence[str]"]


@dataclass(frozen=True)
class SagittalPlane:
    """The sagittal frame found in a clip: ``forward`` and ``up`` are (3,) unit vectors in the
    file's axes; ``lateral_rms_m`` is the RMS of the hip's distance from the mean plane [m]."""

    forward: np.ndarray
    up: np.ndarray
    lateral_rms_m: float

    def project(self, p: np.ndarray) -> np.ndarray:
        """(…, 2) (forward, up) coordinates [m] of (…, 3) positions."""
        return np.stack([p @ self.forward, p @ self.up], axis=-1)


@dataclass(frozen=True)
class SagittalIK:
    """The chain's motion fitted to a clip (T frames).

    Fields:
        times_s: (T,) frame times [s]; frame_numbers: (T,) the file's frame numbers.
        q: (T, 9) coordinates in ``planar_chain.JOINTS`` order [m, rad].
        geometry: the chain's lengths and foot offsets.
        plane: the sagittal frame.
        targets_m: (T, 10, 2) the landmarks as measured (``planar_chain.POINTS`` order) [m].
        residual_m: (T, 10) distance of each fitted landmark from its measurement [m].
        source: the marker file.
    """

    times_s: np.ndarray
    frame_numbers: np.ndarray
    q: np.ndarray
    geometry: ChainGeometry
    plane: SagittalPlane
    targets_m: np.ndarray
    residual_m: np.ndarray
    source: str

    @property
    def residual_rms_m(self) -> float:
        """RMS over frames and landmarks of the fit's distance [m]."""
        return float(np.sqrt(np.mean(self.residual_m ** 2)))

    def coordinate(self, joint: str) -> np.ndarray:
        """(T,) one coordinate by its joint name."""
        return self.q[:, JOINTS.index(joint)]


def _landmark(markers: MarkerTrajectories, mapping: LandmarkMap, name: str) -> np.ndarray:
    if name not in mapping:
        raise InputError(f"the marker mapping has no landmark {name!r} (it maps: "
                         f"{', '.join(sorted(mapping))})", file=markers.source, field=name)
    names = [mapping[name]] if isinstance(mapping[name], str) else list(mapping[name])
    if not names:
        raise InputError(f"landmark {name!r} maps to no marker", file=markers.source, field=name)
    p = np.mean([markers.marker(n) for n in names], axis=0)
    if np.isnan(p).any():
        k = int(np.nonzero(np.isnan(p).any(axis=1))[0][0])
        raise InputError(f"landmark {name!r} ({', '.join(names)}) is missing: fill the gaps first",
                         file=markers.source, frame=int(markers.frame_numbers[k]), field=name)
    return p


def _up_vector(markers: MarkerTrajectories) -> np.ndarray:
    up = np.zeros(3)
    up[AXES.index(markers.up_axis)] = 1.0
    return up


def hip_centre(markers: MarkerTrajectories, mapping: LandmarkMap) -> np.ndarray:
    """(T, 3) hip joint centre [m]: the ``"hip"`` landmark, or Bell et al.'s from the pelvis."""
    if "hip" in mapping:
        return _landmark(markers, mapping, "hip")
    ra, la, rp, lp = (_landmark(markers, mapping, n) for n in PELVIS)
    up = _up_vector(markers)
    asis = 0.5 * (ra + la)
    width = np.linalg.norm(ra - la, axis=1, keepdims=True)
    lateral = (la - ra) / width
    forward = asis - 0.5 * (rp + lp)
    forward -= lateral * np.sum(forward * lateral, axis=1, keepdims=True)
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    pelvis_up = np.cross(forward, lateral)
    if np.mean(pelvis_up @ up) < 0:
        pelvis_up = -pelvis_up
    return asis - width * (BELL_POSTERIOR * forward + BELL_INFERIOR * pelvis_up)


def sagittal_plane(markers: MarkerTrajectories, hip: np.ndarray) -> SagittalPlane:
    """The plane of the walk: up = the file's up axis, forward = the principal direction of the
    hip's horizontal travel (signed along it). A clip travelling < 0.2 m has no direction."""
    up = _up_vector(markers)
    horizontal = hip - np.outer(hip @ up, up)
    travel = horizontal[-1] - horizontal[0]
    if np.linalg.norm(travel) < 0.2:
        raise InputError(f"the hip travels {np.linalg.norm(travel):.3f} m over the clip: too little "
                         f"to find the walking direction", file=markers.source, field="hip")
    centred = horizontal - horizontal.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    forward = vt[0] - up * (vt[0] @ up)
    forward /= np.linalg.norm(forward)
    if forward @ travel < 0:
        forward = -forward
    lateral = np.cross(up, forward)
    lateral_rms = float(np.sqrt(np.mean((centred @ lateral) ** 2)))
    return SagittalPlane(forward=forward, up=up, lateral_rms_m=lateral_rms)


def landmarks(markers: MarkerTrajectories, mapping: LandmarkMap) -> tuple[np.ndarray, SagittalPlane]:
    """((T, 10, 2) the ``POINTS`` landmarks in the sagittal plane [m], the plane)."""
    hip = hip_centre(markers, mapping)
    plane = sagittal_plane(markers, hip)
    three = [hip, _landmark(markers, mapping, "shoulder")]
    for side in SIDES:
        three += [_landmark(markers, mapping, f"{side}_{part}") for part in ("knee", "ankle", "heel", "toe")]
    return plane.project(np.stack(three, axis=1)), plane


def calibrate(targets: np.ndarray, times_s: np.ndarray, flat_speed_m_s: float = DEFAULT_FLAT_SPEED_M_S,
              source: str = "") -> ChainGeometry:
    """The chain's geometry from (T, 10, 2) landmarks at (T,) times (module docstring, step 3)."""
    i = {n: k for k, n in enumerate(POINTS)}

    def length(a: str, b: str) -> float:
        return float(np.median(np.linalg.norm(targets[:, i[a]] - targets[:, i[b]], axis=1)))

    heel, toe = {}, {}
    for side in SIDES:
        h, t, ankle = targets[:, i[f"{side}_heel"]], targets[:, i[f"{side}_toe"]], targets[:, i[f"{side}_ankle"]]
        speed = [np.linalg.norm(np.gradient(x, times_s, axis=0), axis=1) for x in (h, t)]
        flat = (speed[0] < flat_speed_m_s) & (speed[1] < flat_speed_m_s)
        if not flat.any():
            raise InputError(f"the {side} foot never lies flat (heel and toe both slower than "
                             f"{flat_speed_m_s} m/s): cannot place its heel and toe", file=source,
                             field=f"{side}_heel")
        heel[side] = np.median(h[flat] - ankle[flat], axis=0)
        toe[side] = np.median(t[flat] - ankle[flat], axis=0)
    return ChainGeometry(torso_m=length("hip", "shoulder"),
                         thigh_m=0.5 * (length("hip", "right_knee") + length("hip", "left_knee")),
                         shank_m=0.5 * (length("right_knee", "right_ankle") + length("left_knee", "left_ankle")),
                         heel_m=heel, toe_m=toe)


def _first_guess(target: np.ndarray, geom: ChainGeometry) -> np.ndarray:
    """q from the landmarks' segment directions (exact when the landmarks fit the chain)."""
    i = {n: k for k, n in enumerate(POINTS)}

    def angle_down(a, b):  # angle a of the segment a → b pointing along (−sin a, −cos a)
        d = target[i[b]] - target[i[a]]
        return np.arctan2(-d[0], -d[1])

    q = np.zeros(9)
    q[:2] = target[i["hip"]]
    d = target[i["shoulder"]] - target[i["hip"]]
    q[2] = np.arctan2(d[0], d[1])
    for k, side in enumerate(SIDES):
        thigh = angle_down("hip", f"{side}_knee")
        shank = angle_down(f"{side}_knee", f"{side}_ankle")
        measured = target[i[f"{side}_toe"]] - target[i[f"{side}_heel"]]
        flat = geom.toe_m[side] - geom.heel_m[side]
        foot = np.arctan2(flat[1], flat[0]) - np.arctan2(measured[1], measured[0])
        q[3 + 3 * k: 6 + 3 * k] = (thigh - q[2], shank - thigh, foot - shank)
    return q


def fit_frames(targets: np.ndarray, geom: ChainGeometry, frame_numbers: np.ndarray | None = None,
               source: str = "") -> np.ndarray:
    """(T, 9) q fitting (T, 10, 2) landmarks with ``geom``, frame by frame from the previous fit."""
    q = np.zeros((targets.shape[0], 9))
    guess = _first_guess(targets[0], geom)
    for k in range(targets.shape[0]):
        target = targets[k].reshape(-1)
        fit = least_squares(lambda x: points(x, geom).reshape(-1) - target, guess,
                            jac=lambda x: points_jacobian(x, geom), method="lm", xtol=1e-12, ftol=1e-12)
        if not fit.success:
            raise InputError(f"inverse kinematics did not converge: {fit.message}", file=source,
                             frame=int(frame_numbers[k]) if frame_numbers is not None else k)
        q[k] = guess = fit.x
    return q


def solve_sagittal_ik(markers: MarkerTrajectories, mapping: LandmarkMap,
                      flat_speed_m_s: float = DEFAULT_FLAT_SPEED_M_S) -> SagittalIK:
    """Fit the chain to every frame of ``markers`` (gaps filled beforehand) by the ``mapping``."""
    targets, plane = landmarks(markers, mapping)
    geom = calibrate(targets, markers.times_s, flat_speed_m_s, markers.source)
    q = fit_frames(targets, geom, markers.frame_numbers, markers.source)
    residual = np.linalg.norm(points(q, geom) - targets, axis=2)
    return SagittalIK(times_s=markers.times_s.copy(), frame_numbers=markers.frame_numbers.copy(), q=q,
                      geometry=geom, plane=plane, targets_m=targets, residual_m=residual,
                      source=markers.source)
