"""The ``import`` stage: a motion-capture clip → one closed cycle of the human two-link model.

clip file → ``MotionClip`` (format importer) → virtual markers by forward kinematics (PyBullet) →
frontal-plane θ1, θ2 per frame → Fourier series over the closed cycle → N uniform samples with
spectral θ̇, θ̈, stance and switch times → the human model's waist torque by inverse dynamics.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import InputError, ParamError
from pipeline.mocap.fourier import (cycle_frames, fit_fourier, resample, switch_times)
from pipeline.mocap.importer import IMPORTERS, get_importer
from pipeline.mocap.markers import frame_markers
from pipeline.mocap.motion import HumanMotion
from pipeline.mocap.two_link import stance_agreement, stance_from_theta, two_link_angles
from pipeline.robots.human import human_waist_torque
from pipeline.robots.registry import urdf_path

REPO_ROOT = Path(__file__).resolve().parents[1]
"""Clip paths in params are relative to the repository root."""
MIN_SAMPLES = 20
"""Fewest samples per cycle accepted."""


def _bad(key: str, value: Any, why: str) -> ParamError:
    return ParamError(f"[import] {key} = {value!r}: {why}")


@dataclass(frozen=True)
class ImportParams:
    """Parameters of the ``[import]`` table.

    Fields:
        format: motion file format, a key of ``pipeline.mocap.importer.IMPORTERS``.
        clip: a bundled clip name (``humanoid3d_walk``, found in ``pybullet_data``) or a file path
            relative to the repository root.
        samples_per_cycle: N uniform samples of the closed cycle (≥ 20).
        harmonics: H harmonics of the Fourier series (1 ≤ H < N / 2).
        human_robot: the human model whose inverse dynamics gives ``human_torque_nm``.
    """

    format: str = "deepmimic"
    clip: str = "humanoid3d_walk"
    samples_per_cycle: int = 200
    harmonics: int = 8
    human_robot: str = "human_2link"

    def __post_init__(self) -> None:
        if self.format not in IMPORTERS:
            raise _bad("format", self.format, f"valid choices: {', '.join(sorted(IMPORTERS))}")
        if not isinstance(self.clip, str) or not self.clip.strip():
            raise _bad("clip", self.clip, "must be a clip name or a path relative to the repository")
        n = self.samples_per_cycle
        if isinstance(n, bool) or not isinstance(n, int) or n < MIN_SAMPLES:
            raise _bad("samples_per_cycle", n, f"must be an integer ≥ {MIN_SAMPLES}")
        h = self.harmonics
        if isinstance(h, bool) or not isinstance(h, int) or h < 1:
            raise _bad("harmonics", h, "must be an integer ≥ 1")
        if 2 * h >= n:
            raise _bad("harmonics", h, f"must be < samples_per_cycle / 2 = {n / 2:g}")
        if not isinstance(self.human_robot, str) or not self.human_robot.strip():
            raise _bad("human_robot", self.human_robot, "must name a human model")


def _clip_path(params: ImportParams, importer) -> tuple[Path, str | None]:
    """(file to read, source name to record or None to keep the importer's).

    A path (absolute, with a directory part, or an existing file at the repository root) is read
    as given, relative to the repository root; anything else is a bundled clip name.
    """
    path = Path(params.clip)
    if path.is_absolute() or len(path.parts) > 1 or (REPO_ROOT / path).is_file():
        return (path if path.is_absolute() else REPO_ROOT / path), params.clip
    return importer.locate(params.clip), None


def import_motion(params: ImportParams) -> tuple[HumanMotion, dict]:
    """The stage's computation; returns the motion and a summary dict (closure gap, fit residual…)."""
    importer = get_importer(params.format)
    path, source = _clip_path(params, importer)
    clip = importer.read(path)
    file = str(path)
    if source is not None:
        clip = replace(clip, source=source)
    if clip.loop != "wrap":
        raise InputError(f"the clip is not a cycle (Loop = {clip.loop!r}); the two-link import needs "
                         f"'wrap'", file=file, field="Loop")

    markers = frame_markers(clip)
    theta_all = two_link_angles(markers.positions_m)  # (F, 2)
    t_frames, n, period = cycle_frames(clip.frame_dt_s)
    if 2 * params.harmonics + 1 > n:
        raise InputError(f"{params.harmonics} harmonics need at least {2 * params.harmonics + 1} frames "
                         f"per cycle, the clip has {n}", file=file, field="Frames")
    theta = theta_all[:n]
    fit = fit_fourier(t_frames, theta, period, params.harmonics)
    t_s, th, thd, thdd = resample(fit, params.samples_per_cycle)
    switches = switch_times(fit, file=file)
    agreement = stance_agreement(theta, markers.toe_height_m[:n])

    motion = HumanMotion(
        source=clip.source, period_s=period, t_s=t_s,
        theta_rad=th, theta_dot_rad_s=thd, theta_ddot_rad_s2=thdd,
        stance=stance_from_theta(th[:, 0]), switch_times_s=switches,
        fourier_cos=fit.cos, fourier_sin=fit.sin,
        frame_t_s=t_frames, frame_theta_rad=theta,
        frame_markers_m=markers.positions_m[:n], frame_toe_height_m=markers.toe_height_m[:n],
        stance_agreement=agreement,
        human_torque_nm=np.zeros(params.samples_per_cycle),
    )
    torque = np.asarray(human_waist_torque(params.human_robot, motion), dtype=float).reshape(-1)
    motion = replace(motion, human_torque_nm=torque)

    summary = {
        "frames": n,
        "closing_gap_rad": (theta_all[n] - theta_all[0]) if n < clip.n_frames else np.zeros(2),
        "fit_rms_rad": fit.residual_rms,
        "fit_max_rad": fit.residual_max,
    }
    return motion, summary


def run(params: ImportParams, inputs: Mapping[str, Any], ctx: StageContext) -> HumanMotion:
    """Import ``params.clip``; logs a one-line summary."""
    motion, s = import_motion(params)
    amp = np.degrees(0.5 * (motion.theta_rad.max(axis=0) - motion.theta_rad.min(axis=0)))
    rms = np.degrees(s["fit_rms_rad"])
    ctx.log(f"import {motion.source}: period {motion.period_s:.3f} s, {s['frames']} frames, "
            f"θ1 ±{amp[0]:.2f}°, θ2 ±{amp[1]:.2f}°, switches L→R {motion.switch_times_s[0]:.3f} s "
            f"R→L {motion.switch_times_s[1]:.3f} s, stance agreement {motion.stance_agreement:.3f}, "
            f"fit RMS {rms[0]:.2f}°/{rms[1]:.2f}°, human torque ±{np.abs(motion.human_torque_nm).max():.1f} N·m")
    return motion


def data_files(params: ImportParams) -> dict:
    """The motion file and the human model's URDF: editing either reruns the stage."""
    path, _ = _clip_path(params, get_importer(params.format))
    return {"motion": path, f"human model {params.human_robot}": urdf_path(params.human_robot)}


STAGE = Stage(name="import", version=1, params=ImportParams, inputs=(), output=HumanMotion, run=run,
              files=data_files)
