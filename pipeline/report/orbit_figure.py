"""Figs. 4.14 / 5.6 on the core: the optimised orbit in a 3-D slice of the state, against the
clock-free field's PyBullet run from the first knot (``stages.validate_field``'s reference run).

The axes are two joints' positions and the first one's velocity — the thesis' (θ1, θ2, θ̇1) —
taken from the robot's description: its ``motion_joints`` (the joints the retargeting defines,
the tap dancer's tilt and head) when it names two, else the first two joints that are not base
slides (the base's pitch and the first motor). The run is drawn whole (faint) and over its last
``STEADY_PERIODS`` periods (bold); ``orbit_distance`` measures how far those last periods stay from
the orbit: the RMS over the run's samples of the distance to the nearest knot of the orbit, each
axis in units of its amplitude over the orbit (half its peak-to-peak), written in the caption.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.optimise.trajectory import RobotTrajectory  # noqa: E402
from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.robots.multibody import Multibody  # noqa: E402

FIG_ORBIT = "fig4_14_5_6_orbit.png"
STEADY_PERIODS = 3
"""The run's last periods drawn bold and measured against the orbit."""


def orbit_axes(robot: Multibody) -> tuple[tuple[str, int], tuple[str, int], tuple[str, int]]:
    """((label, index into the stacked state (q, v)) × 3): joint a's position, joint b's, joint
    a's velocity (module docstring)."""
    named = [j for j in tuple(robot.description.motion_joints or ()) if j in robot.joint_names]
    if len(named) >= 2:
        a, b = (robot.joint_names.index(j) for j in named[:2])
    else:
        slides = set(robot.base_index[:2])
        a, b = [i for i in range(robot.nv) if i not in slides][:2]
    unit = {i: ("m" if robot.model.joints[robot.model.getJointId(robot.joint_names[i])].shortname()
                .startswith("JointModelP") else "rad") for i in (a, b)}
    return ((f"{robot.joint_names[a]} [{unit[a]}]", a), (f"{robot.joint_names[b]} [{unit[b]}]", b),
            (f"{robot.joint_names[a]} velocity [{unit[a]}/s]", robot.nq + a))


def orbit_distance(orbit: np.ndarray, samples: np.ndarray, amplitude: np.ndarray) -> float:
    """RMS over ``samples`` (T, 3) of the distance to the nearest point of ``orbit`` (K, 3), each
    axis divided by ``amplitude`` (3,) [fractions of the amplitude]; NaN without samples."""
    if not len(samples):
        return float("nan")
    scale = np.where(amplitude > 0, amplitude, 1.0)
    d = (samples[:, None, :] - orbit[None, :, :]) / scale
    return float(np.sqrt(np.mean(np.min(np.sum(d ** 2, axis=2), axis=1))))


def fig_orbit(trajectory: RobotTrajectory, validation: Any, robot: Multibody, out_dir: Path) -> list[tuple[str, str]]:
    """The figure (module docstring); [] without ``validate_field``'s runs."""
    runs = getattr(validation, "runs", None) if validation is not None else None
    if not runs or not runs.get("field"):
        return []
    axes = orbit_axes(robot)
    idx = [i for _, i in axes]
    orbit = np.concatenate([np.asarray(trajectory.q, float), np.asarray(trajectory.v, float)], axis=1)[:, idx]
    amplitude = 0.5 * (orbit.max(axis=0) - orbit.min(axis=0))
    ref = runs["field"][0]
    run = ref.run
    x = np.concatenate([np.asarray(run.q, float), np.asarray(run.v, float)], axis=1)[:, idx]
    t = np.asarray(run.t_s, float)
    steady = t >= t[-1] - STEADY_PERIODS * float(trajectory.period_s) if len(t) else np.zeros(0, bool)
    rms = orbit_distance(orbit, x[steady], amplitude)
    fig = plt.figure(figsize=(6.8, 5.8))
    ax = fig.add_subplot(projection="3d")
    ax.plot(orbit[:, 0], orbit[:, 1], orbit[:, 2], "k", lw=2.0, label="optimised orbit")
    ax.plot(x[:, 0], x[:, 1], x[:, 2], "C0", lw=0.5, alpha=0.35, label="PyBullet, the whole run")
    ax.plot(x[steady, 0], x[steady, 1], x[steady, 2], "C3", lw=1.2, label=f"PyBullet, last {STEADY_PERIODS} periods")
    ax.plot([x[0, 0]], [x[0, 1]], [x[0, 2]], "o", color="C2", ms=5, label="first knot")
    for setter, (label, _) in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), axes):
        setter(label, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7, loc="upper left")
    fell = f"fell at {run.fall_time_s:.2f} s" if run.fell else "no fall"
    caption = (f"Figs. 4.14 / 5.6 — the orbit of {robot.name} in ({axes[0][0]}, {axes[1][0]}, {axes[2][0]}): "
               f"the optimised motion against the clock-free field's PyBullet run from the first knot "
               f"({ref.cycles} cycles in {validation.cycles_asked} periods, {fell}); the last {STEADY_PERIODS} "
               f"periods {rms:.3g} of the amplitudes from the orbit (RMS of the distance to its nearest knot)")
    caption_title(fig, caption, width=80)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    return save_figure(fig, out_dir, FIG_ORBIT, caption)
