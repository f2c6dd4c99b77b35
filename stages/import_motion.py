"""The ``import`` stage: a motion file → one closed cycle of the human two-link model.

DeepMimic clip → ``MotionClip`` → virtual markers by forward kinematics (PyBullet); or a marker
file (TRC, C3D, BVH) → ``MarkerTrajectories`` → the experiment's marker-name mapping → gaps filled
→ the walk frame. Then, on the markers alone: the stance foot per frame from the feet → one stride
(or the whole loop) → checks that the body walks straight and upright → frontal-plane θ1, θ2 per
frame → Fourier series over the cycle → N uniform samples with spectral θ̇, θ̈, the switches and
stance → the human model's waist torque by inverse dynamics.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping

import numpy as np
from pydantic import Field, model_validator

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import InputError
from pipeline.mocap.deepmimic import DEFAULT_QUAT_NORM_TOL
from pipeline.mocap.fourier import fit_fourier, resample, stance_between, switch_times_by_feet
from pipeline.mocap.gaps import DEFAULT_MAX_GAP_S, fill_gaps
from pipeline.mocap.importer import IMPORTERS, get_importer
from pipeline.mocap.marker_readers import MARKER_READERS, read_markers
from pipeline.mocap.marker_set import MarkerTrajectories
from pipeline.mocap.markers import VIRTUAL_MARKERS, virtual_marker_set
from pipeline.mocap.motion import MARKERS, HumanMotion
from pipeline.mocap.strides import (DEFAULT_MIN_PHASE_S, STRIDE_CHOICES, choose_stride,
                                    closing_gap_m, find_strides, heading_yaw_rad)
from pipeline.mocap.two_link import stance_agreement, two_link_angles
from pipeline.mocap.walk_frame import to_walk_frame
from pipeline.mocap.human_torque import human_waist_torque
from pipeline.params import Check, Count, Fraction, Positive, Refusal, stage_params
from pipeline.robots.registry import urdf_path

REPO_ROOT = Path(__file__).resolve().parents[1]
"""Clip paths in params are relative to the repository root."""
MIN_SAMPLES = 20
"""Fewest samples per cycle accepted."""
FORMATS = tuple(sorted(set(IMPORTERS) | set(MARKER_READERS)))
"""Every motion file format the stage reads."""
REQUIRED_ROLES = MARKERS + ("right_heel", "left_heel")
"""Markers a marker file's mapping must name (``right_hip`` / ``left_hip`` optional)."""
OPTIONAL_ROLES = ("right_hip", "left_hip")


@stage_params("import")
class ImportParams:
    """Parameters of the ``[import]`` table.

    Fields:
        format: motion file format: ``deepmimic`` (joint rotations) or a marker format (``trc``,
            ``c3d``, ``bvh``).
        clip: a bundled clip name (``humanoid3d_walk``, found in ``pybullet_data``) or a file path
            relative to the repository root.
        samples_per_cycle: N uniform samples of the closed cycle (≥ 20).
        harmonics: H harmonics of the Fourier series (1 ≤ H < N / 2).
        human_robot: the human model whose inverse dynamics gives ``human_torque_nm``.
        quat_norm_tolerance: largest accepted |‖q‖ − 1| of a DeepMimic quaternion; within it they
            are renormalised (a warning gives how many and the worst frame).
        stride: which cycle: ``auto`` (a loop holding one stride whole, else the best-closing
            stride), ``whole``, ``first``, ``best`` or a stride's index (0 = first).
        min_phase_s: shortest stance phase of the stride detection [s]; shorter ones merge.
        max_turn_deg: largest turn of the body's heading within the cycle [deg]; beyond it the
            clip is refused as turning (the frontal plane would turn with it).
        max_lean_deg: largest |θ1| within the cycle [deg]; beyond it the body is not upright on
            its feet and the two-link model does not describe it.
        min_stance_agreement: smallest accepted fraction of the cycle's frames where θ1's sign
            names the foot that bears the weight (the lower, slower one; the model's stance rule,
            thesis §7 (a)).
        markers: marker files only: the two-link model's marker → the file's marker name, or a
            list of names whose mean is used (e.g. ``belly = ["R.ASIS", "L.ASIS"]``); needs
            head_top, belly, right_toe, left_toe, right_heel, left_heel; right_hip / left_hip
            optional (the heading of an in-place clip and the turning check).
        up_axis: marker files only: the file's vertical axis (``""``: the format's convention).
        max_gap_s: marker files only: longest gap in a mapped marker that is filled [s].
        units: BVH only (it states no unit): the length unit of its offsets and channels (``""``:
            centimetres, the common convention); TRC and C3D say theirs.
    """

    format: Literal[FORMATS] = "deepmimic"
    clip: Annotated[str, Check("a clip name or a path relative to the repository", lambda s: bool(s.strip()))] = \
        "humanoid3d_walk"
    samples_per_cycle: Annotated[int, Field(ge=MIN_SAMPLES)] = 200
    harmonics: Annotated[int, Field(ge=1)] = 8
    human_robot: Annotated[str, Check("the name of a human model", lambda s: bool(s.strip()))] = "human_2link"
    quat_norm_tolerance: Positive = DEFAULT_QUAT_NORM_TOL
    stride: Literal[STRIDE_CHOICES] | Count = "auto"
    min_phase_s: Positive = DEFAULT_MIN_PHASE_S
    max_turn_deg: Positive = 45.0
    max_lean_deg: Positive = 30.0
    min_stance_agreement: Fraction = 0.7
    markers: dict[str, str | Annotated[list[str], Field(min_length=1)]] = field(default_factory=dict)
    up_axis: Literal["", "x", "y", "z"] = ""
    max_gap_s: Positive = DEFAULT_MAX_GAP_S
    units: str = ""

    @model_validator(mode="after")
    def _rules(self) -> ImportParams:
        n, h = self.samples_per_cycle, self.harmonics
        if 2 * h >= n:
            raise Refusal("harmonics", f"must be < samples_per_cycle / 2 = {n / 2:g}", h)
        if self.units and self.format != "bvh":
            raise Refusal("units", f"must be empty: a {self.format} file states its own unit; units is for BVH",
                          self.units)
        if self.format in MARKER_READERS:
            missing = [r for r in REQUIRED_ROLES if r not in self.markers]
            if missing:
                raise Refusal("markers", f"must map {', '.join(missing)} (a {self.format} file needs an "
                              "[import.markers] mapping)", self.markers)
            for role, names in self.markers.items():
                if role not in REQUIRED_ROLES + OPTIONAL_ROLES:
                    raise Refusal(f"markers.{role}", f"is not a marker role; valid: "
                                  f"{', '.join(REQUIRED_ROLES + OPTIONAL_ROLES)}", names)
        elif self.markers:
            raise Refusal("markers", f"must be empty: only marker files ({', '.join(MARKER_READERS)}) take a "
                          f"marker mapping; a {self.format} clip has its virtual markers", self.markers)
        return self


def _clip_path(params: ImportParams) -> tuple[Path, str | None]:
    """(file to read, source name to record or None to keep the reader's).

    A path (absolute, with a directory part, or an existing file at the repository root) is read
    as given, relative to the repository root; anything else is a bundled clip name.
    """
    path = Path(params.clip)
    if path.is_absolute() or len(path.parts) > 1 or (REPO_ROOT / path).is_file():
        return (path if path.is_absolute() else REPO_ROOT / path), params.clip
    if params.format in MARKER_READERS:
        raise InputError(f"no such {params.format} file (paths are relative to the repository root)",
                         file=params.clip)
    return get_importer(params.format).locate(params.clip), None


def _mapped(markers: MarkerTrajectories, mapping: Mapping[str, Any]) -> MarkerTrajectories:
    """The two-link roles from a file's markers: one name each, or the mean of a list of names."""
    roles = [r for r in REQUIRED_ROLES + OPTIONAL_ROLES if r in mapping]
    positions = np.empty((markers.n_frames, len(roles), 3))
    for k, role in enumerate(roles):
        names = mapping[role]
        names = [names] if isinstance(names, str) else list(names)
        positions[:, k] = np.mean([markers.marker(n) for n in names], axis=0)  # NaN if any is missing
    return MarkerTrajectories(names=tuple(roles), positions_m=positions, times_s=markers.times_s,
                              frame_numbers=markers.frame_numbers, source=markers.source,
                              units=markers.units, up_axis=markers.up_axis)


@dataclass(frozen=True)
class _Source:
    """Markers in the walk frame (z up, floor z = 0) and how to read them as a cycle."""

    markers: MarkerTrajectories
    loop: bool
    period_s: float        # a loop's duration (frame n follows frame n − 1 after this) [s]
    warnings: tuple[str, ...]
    closing_frame: np.ndarray | None  # a loop's closing pose (F = n + 1 in the file), positions [m]


def _read_source(params: ImportParams, path: Path, source: str | None) -> _Source:
    if params.format in IMPORTERS:
        clip = get_importer(params.format, quat_norm_tolerance=params.quat_norm_tolerance).read(path)
        if source is not None:
            clip = replace(clip, source=source)
        markers = virtual_marker_set(clip, VIRTUAL_MARKERS)
        loop = clip.loop == "wrap"
        closing = None
        if loop and clip.frame_dt_s[-1] == 0.0:  # the closing pose: not a frame of the cycle
            closing = markers.positions_m[-1]
            markers = markers.frames(0, markers.n_frames - 1)
        return _Source(markers, loop, clip.duration_s, clip.warnings, closing)
    raw = read_markers(params.format, path, params.up_axis or None, params.units)
    if source is not None:
        raw = replace(raw, source=source)
    filled, gaps = fill_gaps(_mapped(raw, params.markers), params.max_gap_s)
    notes = (f"{len(gaps)} gaps filled (longest {max(g.unseen_s for g in gaps):.3f} s)",) if gaps else ()
    return _Source(to_walk_frame(filled), False, float("nan"), notes, None)


def _cycle(src: _Source, start: int, stop: int) -> tuple[MarkerTrajectories, float, float]:
    """(the cycle's frames with times from 0, period [s], closing gap [m]) for frames start:stop."""
    m, n = src.markers, src.markers.n_frames
    if src.loop and start == 0 and stop == n:
        gap = (closing_gap_m(replace(m, positions_m=np.stack([src.closing_frame, m.positions_m[0]]),
                                     times_s=np.arange(2.0), frame_numbers=np.arange(2)), 0, 1)
               if src.closing_frame is not None else 0.0)
        return m, src.period_s, gap
    idx = np.arange(start, stop)
    laps = idx // n
    t = m.times_s[idx % n] + laps * src.period_s if src.loop else m.times_s[idx]
    t_stop = (m.times_s[stop % n] + (stop // n) * src.period_s) if src.loop else m.times_s[stop]
    cycle = MarkerTrajectories(names=m.names, positions_m=m.positions_m[idx % n], times_s=t - t[0],
                               frame_numbers=m.frame_numbers[idx % n], source=m.source, units=m.units,
                               up_axis=m.up_axis)
    return cycle, float(t_stop - t[0]), closing_gap_m(m, start, stop)


def _check_straight_and_upright(params: ImportParams, cycle: MarkerTrajectories, stance: np.ndarray,
                                theta: np.ndarray) -> tuple[float, float]:
    """(heading turn [deg], max |θ1| [deg]) over the cycle; ``InputError`` beyond the bounds."""
    yaw = np.degrees(heading_yaw_rad(cycle, stance))
    turn = float(np.ptp(yaw))
    lean = np.degrees(np.abs(theta[:, 0]))
    k = int(np.argmax(lean))
    if turn > params.max_turn_deg:
        j = int(np.argmax(np.abs(yaw - yaw[0])))
        raise InputError(f"the body turns: its heading swings through {turn:.0f}° within the cycle "
                         f"({yaw[j] - yaw[0]:+.0f}° at this frame), more than max_turn_deg = "
                         f"{params.max_turn_deg:g}°; the two-link model's frontal plane is fixed, so a "
                         f"turning or spinning body does not fit it", file=cycle.source,
                         frame=int(cycle.frame_numbers[j]), field="heading")
    if lean[k] > params.max_lean_deg:
        raise InputError(f"the body is not upright on its feet: theta1 reaches {np.degrees(theta[k, 0]):+.0f}° "
                         f"(more than max_lean_deg = {params.max_lean_deg:g}°), and the two-link model "
                         f"stands on its feet", file=cycle.source, frame=int(cycle.frame_numbers[k]),
                         field="theta1")
    return turn, float(lean[k])


def import_motion(params: ImportParams) -> tuple[HumanMotion, dict]:
    """The stage's computation; returns the motion and a summary dict (stride, checks, fit…)."""
    path, source = _clip_path(params)
    src = _read_source(params, path, source)
    found = find_strides(src.markers, cyclic=src.loop, period_s=src.period_s if src.loop else None,
                         min_phase_s=params.min_phase_s)
    start, stop, how = choose_stride(found, src.markers, params.stride, src.loop)
    cycle, period, gap = _cycle(src, start, stop)
    theta = two_link_angles(cycle.positions_m[:, :len(MARKERS)])  # (F, 2)
    stance_feet = found.stance[np.arange(start, stop) % src.markers.n_frames]
    turn, lean = _check_straight_and_upright(params, cycle, stance_feet, theta)
    n = cycle.n_frames
    if 2 * params.harmonics + 1 > n:
        raise InputError(f"{params.harmonics} harmonics need at least {2 * params.harmonics + 1} frames "
                         f"per cycle, the cycle has {n}", file=cycle.source, field="Frames")
    fit = fit_fourier(cycle.times_s, theta, period, params.harmonics)
    t_s, th, thd, thdd = resample(fit, params.samples_per_cycle)
    left_on = np.nonzero(np.diff(stance_feet) < 0)[0]
    left_on_s = cycle.times_s[left_on[0] + 1] if left_on.size else period / 2.0
    switches, crossings = switch_times_by_feet(fit, _right_on_s(cycle, stance_feet), left_on_s,
                                               cycle.source)
    toe = cycle.up_m()[:, [cycle.index("right_toe"), cycle.index("left_toe")]]
    agreement = stance_agreement(theta, stance_feet)
    if agreement < params.min_stance_agreement:
        raise InputError(f"theta1's sign names the feet's stance foot (the lower, slower one) on only "
                         f"{100 * agreement:.1f} % of the cycle's {n} frames (min_stance_agreement = "
                         f"{params.min_stance_agreement:g}): the body does not lean over the foot it "
                         f"stands on, so the two-link model's stance rule (right foot when theta1 > 0) "
                         f"does not fit this clip", file=cycle.source, field="stance_agreement")

    motion = HumanMotion(
        source=cycle.source, period_s=period, t_s=t_s,
        theta_rad=th, theta_dot_rad_s=thd, theta_ddot_rad_s2=thdd,
        stance=stance_between(t_s, switches, period), switch_times_s=switches,
        fourier_cos=fit.cos, fourier_sin=fit.sin,
        frame_t_s=cycle.times_s, frame_theta_rad=theta,
        frame_markers_m=cycle.positions_m[:, :len(MARKERS)].copy(), frame_toe_height_m=toe,
        stance_agreement=agreement,
        human_torque_nm=np.zeros(params.samples_per_cycle),
    )
    torque = np.asarray(human_waist_torque(params.human_robot, motion), dtype=float).reshape(-1)
    motion = replace(motion, human_torque_nm=torque)

    summary = {
        "frames": n,
        "cycle": how,
        "first_frame": int(cycle.frame_numbers[0]),
        "strides_found": int(found.strides.shape[0]),
        "closing_gap_m": gap,
        "theta1_crossings": crossings,
        "heading_turn_deg": turn,
        "max_lean_deg": lean,
        "warnings": src.warnings,
        "fit_rms_rad": fit.residual_rms,
        "fit_max_rad": fit.residual_max,
    }
    return motion, summary


def _right_on_s(cycle: MarkerTrajectories, stance: np.ndarray) -> float:
    """When the right foot takes the weight in the cycle [s] (0 for a stride, which starts so)."""
    on = np.nonzero((stance > 0) & (np.roll(stance, 1) < 0))[0]
    return float(cycle.times_s[on[0]]) if on.size else 0.0


def run(params: ImportParams, inputs: Mapping[str, Any], ctx: StageContext) -> HumanMotion:
    """Import ``params.clip``; logs a one-line summary."""
    motion, s = import_motion(params)
    for warning in s["warnings"]:
        ctx.log(f"import {motion.source}: warning: {warning}")
    amp = np.degrees(0.5 * (motion.theta_rad.max(axis=0) - motion.theta_rad.min(axis=0)))
    rms = np.degrees(s["fit_rms_rad"])
    if s["theta1_crossings"] != 2:
        ctx.log(f"import {motion.source}: warning: theta1 crosses zero {s['theta1_crossings']} times in "
                f"the cycle; the switches are the crossings nearest to the feet's stance changes")
    ctx.log(f"import {motion.source}: cycle {s['cycle']} from frame {s['first_frame']} "
            f"({s['strides_found']} strides found, closing gap {1000 * s['closing_gap_m']:.1f} mm, "
            f"heading turn {s['heading_turn_deg']:.0f}°)")
    ctx.log(f"import {motion.source}: period {motion.period_s:.3f} s, {s['frames']} frames, "
            f"θ1 ±{amp[0]:.2f}°, θ2 ±{amp[1]:.2f}°, switches L→R {motion.switch_times_s[0]:.3f} s "
            f"R→L {motion.switch_times_s[1]:.3f} s, stance agreement {motion.stance_agreement:.3f}, "
            f"fit RMS {rms[0]:.2f}°/{rms[1]:.2f}°, human torque ±{np.abs(motion.human_torque_nm).max():.1f} N·m")
    return motion


def data_files(params: ImportParams) -> dict:
    """The motion file and the human model's URDF: editing either reruns the stage."""
    path, _ = _clip_path(params)
    return {"motion": path, f"human model {params.human_robot}": urdf_path(params.human_robot)}


STAGE = Stage(name="import", version=2, params=ImportParams, inputs=(), output=HumanMotion, run=run,
              files=data_files)
