"""Stage ``import_markers``: a recorded marker file → one closed stride of a robot's motion joints.

Markers (OpenSim TRC) → gaps filled → sagittal
least-squares IK of the 7-link chain from the experiment's marker → landmark mapping
(``pipeline.mocap.sagittal_ik``) → gait events and each heel's and toe's contact track
(``pipeline.mocap.gait_events``) → the stride between two consecutive right heel strikes → the
human scaled to the robot by the leg (lengths) and Froude similarity (time, t_robot = t_human ·
sqrt(L_robot / L_human)) → optionally retargeted onto the robot's body with the feet that are down
held on the floor (``pipeline.dynamics.retarget``) → a Fourier series over the stride
(``pipeline.mocap.walk_cycle.RecordedCycle``).

``synthesis = "moonwalk"``: no moonwalk recording exists, so the stride above (retargeted) is the
raw material of a synthesised moonwalk (thesis §5.4; ``pipeline.mocap.moonwalk``): the stance
toe fixed, the other foot sliding backwards on its heel, the joint angles by a per-frame IK that
tracks the walk's angles played backwards in time; its contact tracks and configuration replace
the walk's.
"""
from __future__ import annotations

from dataclasses import field, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from pipeline.dynamics.retarget import retarget_frames
from pipeline.engine.stage import Stage, StageContext
from pipeline.mocap.gait_events import detect_gait_events
from pipeline.mocap.moonwalk import MoonwalkSettings, moonwalk_cycle
from pipeline.mocap.gaps import DEFAULT_MAX_GAP_S, fill_gaps
from pipeline.mocap.trc import read_trc
from pipeline.mocap.planar_chain import JOINTS
from pipeline.mocap.sagittal_ik import solve_sagittal_ik
from pipeline.mocap.walk_cycle import CONTACT_POINTS, RecordedCycle, recorded_cycle, stride_frames
from pipeline.errors import ParamError
from pipeline.params import Check, Count, Positive, stage_params
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import description_path, family_names, urdf_path

REPO_ROOT = Path(__file__).resolve().parents[1]
TIME_SCALINGS = ("froude", "none")
SYNTHESES = ("none", "moonwalk")


@stage_params("import_markers")
class ImportMarkersParams:
    """The ``[import_markers]`` table.

    Fields:
        clip: marker file, relative to the repository root; format: ``trc`` (OpenSim).
        robot: the robot the motion is for (its ``[motion] joints`` are what is imported; its
            thigh + shank set the length scale).
        markers: landmark → the file's marker name (or a list, averaged): ``sagittal_ik``'s
            landmarks (pelvis markers or ``hip``, ``shoulder``, each side's knee, ankle, heel, toe).
        stride: which stride (0: from the first right heel strike to the second).
        time_scaling: "froude" (t · sqrt(L_robot / L_human)) or "none" (the human's clock).
        retarget: put the angles on the robot's body with the down points held (else the
            human's angles as they are).
        sigma_motion_deg, sigma_ankle_deg: the retargeting's σ of the motion joints and ankles [deg].
        harmonics: Fourier harmonics H; samples: uniform samples N kept in the artefact.
        max_gap_s: longest marker gap filled [s]; height_tol_m, speed_tol_m_s, min_phase_s: the
            gait events' thresholds (``pipeline.mocap.gait_events``).
        synthesis: "none" (the recorded stride) or "moonwalk" (a moonwalk synthesised from it,
            ``pipeline.mocap.moonwalk``; needs ``retarget``).
        moonwalk_step_m: the sliding heel's travel either side of the stance heel [m] (the cycle
            travels −2× it); moonwalk_heel_lift_m, moonwalk_toe_lift_m: the stance heel's and the
            sliding toe's height mid-phase [m]; moonwalk_sigma_deg: σ of the tracked reversed angles.
    """

    clip: str = "../shared/data/mocap/motion_capture_walk.trc"
    format: Literal["trc"] = "trc"
    robot: Annotated[str, Check(lambda: f"a legged robot: one of {', '.join(family_names('legged'))}",
                                lambda name: name in family_names("legged"))] = "biped7"
    markers: Annotated[dict, Field(min_length=1, validate_default=True)] = field(default_factory=dict)
    stride: Count = 0
    time_scaling: Literal[TIME_SCALINGS] = "froude"
    retarget: bool = True
    sigma_motion_deg: Positive = 1.0
    sigma_ankle_deg: Positive = 3.0
    harmonics: Annotated[int, Field(ge=1)] = 8
    samples: Annotated[int, Field(ge=10)] = 200
    max_gap_s: Positive = DEFAULT_MAX_GAP_S
    height_tol_m: Positive = 0.03
    speed_tol_m_s: Positive = 1.0
    min_phase_s: Positive = 0.05
    synthesis: Literal[SYNTHESES] = "none"
    moonwalk_step_m: Positive = 0.06
    moonwalk_heel_lift_m: Positive = 0.012
    moonwalk_toe_lift_m: Positive = 0.004
    moonwalk_sigma_deg: Positive = 5.0


def _path(params: ImportMarkersParams) -> Path:
    p = Path(params.clip)
    return p if p.is_absolute() else REPO_ROOT / p


def _tracks(markers, mapping: dict, params: ImportMarkersParams) -> np.ndarray:
    """(T, 4) each heel's and toe's own contact (the gait events of that marker alone)."""
    out = np.zeros((markers.n_frames, len(CONTACT_POINTS)), dtype=bool)
    for j, name in enumerate(CONTACT_POINTS):
        side = name.split("_")[0]
        alone = {f"{s}_{part}": mapping[name] for s in ("right", "left") for part in ("heel", "toe")}
        ev = detect_gait_events(markers, alone, params.height_tol_m, params.speed_tol_m_s, params.min_phase_s)
        out[:, j] = ev.contact[:, 0 if side == "right" else 1]
    return out


def run(params: ImportMarkersParams, inputs, ctx: StageContext) -> RecordedCycle:
    markers, _ = fill_gaps(read_trc(_path(params)), params.max_gap_s)
    mapping = dict(params.markers)
    ik = solve_sagittal_ik(markers, mapping)
    events = detect_gait_events(markers, mapping, params.height_tol_m, params.speed_tol_m_s, params.min_phase_s)
    i0, i1 = stride_frames(events, params.stride, markers.source)
    robot = load_multibody(params.robot)
    body = robot.description
    joints = tuple(body.motion_joints)
    leg = _robot_leg_m(robot)
    tracks = _tracks(markers, mapping, params)
    human_leg = ik.geometry.thigh_m + ik.geometry.shank_m
    fitted = config = None
    if params.retarget:
        scale = leg / human_leg
        src = np.zeros((i1 - i0, robot.nq))
        for j, name in enumerate(JOINTS):
            src[:, robot.index(name)] = ik.q[i0:i1, j] * (scale if j < 2 else 1.0)
        sigma = np.full(robot.nq, np.radians(params.sigma_ankle_deg))
        sigma[list(robot.base_index[:2])] = 1.0
        sigma[list(robot.motion_index)] = np.radians(params.sigma_motion_deg)
        config, err = retarget_frames(robot, src, sigma, tracks[i0:i1], CONTACT_POINTS)
        fitted = config[:, list(robot.motion_index)]
        dev = np.degrees(np.sqrt(np.mean((fitted - src[:, list(robot.motion_index)]) ** 2, axis=0)))
        ctx.log(f"import_markers: retargeted onto {robot.name}: held points within {err.max():.1e} m, "
                f"angles moved by RMS " + ", ".join(f"{j} {d:.2f}°" for j, d in zip(joints, dev)))
    cycle = recorded_cycle(ik, tracks, i0, i1, joints, leg, params.harmonics, params.samples,
                           fitted=fitted, configuration=config, config_joints=robot.joint_names,
                           time_scale=1.0 if params.time_scaling == "none" else None)
    cycle = replace(cycle, contact_kinds=tuple(body.contact(c).kind for c in CONTACT_POINTS))
    ctx.log(f"import_markers: {markers.source} frames {int(markers.frame_numbers[i0])}–"
            f"{int(markers.frame_numbers[i1])}: stride {cycle.human_period_s:.3f} s → {cycle.period_s:.3f} s "
            f"(legs {human_leg:.3f} → {leg:.4f} m, time × {cycle.time_scale:.4f}); IK residual RMS "
            f"{cycle.ik_residual_rms_m * 1e3:.1f} mm; Fourier fit RMS "
            + ", ".join(f"{j} {np.degrees(r):.2f}°" for j, r in zip(joints, cycle.fit_rms_rad)))
    if params.synthesis == "moonwalk":
        cycle = _moonwalk(params, robot, cycle, ctx)
    return cycle


def _moonwalk(params: ImportMarkersParams, robot, walk: RecordedCycle, ctx: StageContext) -> RecordedCycle:
    if not params.retarget:
        raise ParamError("[import_markers] synthesis = \"moonwalk\" needs retarget = true (it plays "
                         "the retargeted walk backwards)")
    settings = MoonwalkSettings(step_m=params.moonwalk_step_m, heel_lift_m=params.moonwalk_heel_lift_m,
                                toe_lift_m=params.moonwalk_toe_lift_m, frames=params.samples,
                                sigma_rad=(np.radians(params.moonwalk_sigma_deg),) * len(walk.joints))
    cycle, mw = moonwalk_cycle(robot, walk, settings, params.harmonics)
    dev = np.degrees(np.sqrt(np.mean((mw.reference - cycle.frame_theta_rad) ** 2, axis=0)))
    ctx.log(f"import_markers: synthesised moonwalk (no recording: the walk played backwards, "
            f"offset {mw.shift:.2f} of the period): travel {mw.travel_m:+.3f} m per cycle, point "
            f"conditions within {mw.point_error_m.max():.1e} m, angles off the reversed walk by RMS "
            + ", ".join(f"{j} {d:.1f}°" for j, d in zip(walk.joints, dev)) + "; Fourier fit RMS "
            + ", ".join(f"{j} {np.degrees(r):.2f}°" for j, r in zip(walk.joints, cycle.fit_rms_rad)))
    return replace(cycle, contact_kinds=walk.contact_kinds)


def _robot_leg_m(robot) -> float:
    """The robot's thigh + shank [m]: hip → knee → ankle joint origins (right leg)."""
    model = robot.model
    lengths = [float(np.linalg.norm(model.jointPlacements[model.getJointId(j)].translation))
               for j in ("right_knee", "right_ankle")]
    return float(sum(lengths))


def data_files(params: ImportMarkersParams) -> dict:
    return {"markers": _path(params), f"robot {params.robot}": urdf_path(params.robot),
            f"robot {params.robot} description": description_path(params.robot)}


STAGE = Stage(name="import_markers", version=2, params=ImportMarkersParams, inputs=(),
              output=RecordedCycle, run=run, files=data_files)
