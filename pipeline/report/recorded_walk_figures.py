"""A recorded walk's figures (matplotlib, Agg), captioned with the thesis figures they follow.

Every panel is laid out from the robot's description (joints, contact points and motors by
name); each ``fig_*`` writes one PNG and returns ``[(filename, caption)]``:

- joint angles, robot vs human, per joint over the cycle (after fig. 5.14);
- for a clip, its motion joints' accelerations against the clip's θ̈ and the equation-of-motion
  residual per knot, optimised against the unoptimised baseline (fig. 5.2);
- floor forces per contact point, normal and tangential, with f_min and the friction cone
  (after figs. 5.16 / 6.5);
- torque per motor with its limits (after figs. 5.17 / 6.6);
- the stick figure over one cycle from Pinocchio's forward kinematics (after figs. 5.18 / 6.3);
- the PyBullet tracking yardstick's joint angles against the reference;
- the orbit in a 3-D slice of the state against the field's PyBullet run, when ``validate_field``
  ran (figs. 4.14 / 5.6, ``orbit_figure.fig_orbit``);
- the field built on the unoptimised baseline against the optimised motion's, when
  ``baseline_field`` ran (fig. 5.5, ``baseline_figure.fig_baseline_field``);
- the clock-free field's pushes per phase and direction, when they were run
  (``recorded_walk_robustness.fig_pushes``);
- the basin-map slices at the start knot on the Pinocchio hybrid model, when ``hybrid_basin`` ran
  them (``core_basin_figure.fig_core_basin``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from pipeline.contact.schedule import ContactSchedule  # noqa: E402
from pipeline.mocap.motion import HumanMotion  # noqa: E402
from pipeline.mocap.walk_cycle import RecordedCycle  # noqa: E402
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory  # noqa: E402
from pipeline.report.baseline_figure import fig_baseline_field  # noqa: E402
from pipeline.report.core_basin_figure import fig_core_basin  # noqa: E402
from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.report.knot_clock import knot_phases, reference_clock  # noqa: E402
from pipeline.report.orbit_figure import fig_orbit  # noqa: E402
from pipeline.report.recorded_walk_robustness import fig_pushes, start_text  # noqa: E402
from pipeline.report.robot_drawing import segment_plan, segments  # noqa: E402
from pipeline.robots.multibody import Multibody, load_multibody  # noqa: E402
from pipeline.sim.tracking import PhaseReference  # noqa: E402

FIG_ANGLES = "fig5_14_joint_angles.png"
FIG_ACCELERATIONS = "fig5_2_accelerations.png"
FIG_FORCES = "fig5_16_6_5_contact_forces.png"
FIG_TORQUES = "fig5_17_6_6_torques.png"
FIG_STICK = "fig5_18_6_3_stick_figure.png"
FIG_YARDSTICK = "yardstick_joint_angles.png"
FIG_STARTS = "pybullet_starts.png"

MODE_COLORS = ("#f4c7a1", "#a9c8ee", "#c9e4b4", "#e8c3e8", "#f2e6a2", "#c7e9e9")


def _grid(n: int, cols: int = 3, size: tuple[float, float] = (4.0, 2.4)):
    rows = max(1, -(-n // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows + 0.9), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _mode_bands(ax, trajectory: RobotTrajectory, t: np.ndarray) -> None:
    for p, (a, b) in enumerate(zip(trajectory.phase_start, trajectory.phase_end)):
        ax.axvspan(t[int(a)], t[int(b)], color=MODE_COLORS[p % len(MODE_COLORS)], alpha=0.35, lw=0)


def _mode_legend(fig, trajectory: RobotTrajectory) -> None:
    from matplotlib.patches import Patch
    handles = [Patch(color=MODE_COLORS[p % len(MODE_COLORS)], alpha=0.5, label=name)
               for p, name in enumerate(trajectory.mode_names)]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)


def _label(ax, title: str, unit: str, title_size: float = 9) -> None:
    """A grid panel's title, y unit and tick size."""
    ax.set_title(title, fontsize=title_size)
    ax.set_ylabel(unit, fontsize=8)
    ax.tick_params(labelsize=7)


def _finish(fig, axes, trajectory: RobotTrajectory, out_dir: Path, name: str, caption: str, xlabel: str,
            bottom_row: int) -> list[tuple[str, str]]:
    """The grid figures' common end: x labels on the ``bottom_row`` last panels, the legend, the
    caption as title, the modes' legend, the layout, the file."""
    for ax in axes[-bottom_row:]:
        ax.set_xlabel(xlabel, fontsize=8)
    axes[0].legend(fontsize=6.5, loc="best")
    caption_title(fig, caption)
    _mode_legend(fig, trajectory)
    fig.tight_layout(rect=(0, 0.05, 1, 0.93))
    return save_figure(fig, out_dir, name, caption)


def _drawn_joints(robot: Multibody) -> list[int]:
    """Velocity indices of every joint but the base's slides (the pitch and every motor joint)."""
    slides = set(robot.base_index[:2])
    return [i for i in range(robot.nv) if i not in slides]


def fig_joint_angles(cycle: RecordedCycle | None, schedule: ContactSchedule, trajectory: RobotTrajectory,
                     robot: Multibody, out_dir: Path, clip: HumanMotion | None = None) -> list[tuple[str, str]]:
    """Each joint: the robot's optimised angle at the knots, the human's (the IK, per frame) and
    the retargeted stride the optimiser tracked, on the stride's clock, the modes shaded; for a
    clip (``clip``), its θ1, θ2 (per frame and the Fourier series tracked) on the motion joints."""
    joints = _drawn_joints(robot)
    t = reference_clock(trajectory, schedule)
    fig, axes = _grid(len(joints))
    q = np.asarray(trajectory.q, dtype=float)
    for ax, i in zip(axes, joints):
        name = robot.joint_names[i]
        _mode_bands(ax, trajectory, t)
        if cycle is not None:
            tt = np.linspace(0.0, cycle.period_s, 300)
            if name in cycle.joints:
                j = cycle.joints.index(name)
                ax.plot(cycle.frame_t_s, np.degrees(cycle.frame_human_rad[:, j]), ".", ms=2.5, color="0.35",
                        label="human (IK frames)")
                ax.plot(tt, np.degrees(cycle.evaluate(tt)[:, j]), "--", color="tab:orange", lw=1.2,
                        label="human, retargeted (tracked)")
            elif cycle.config_joints and name in cycle.config_joints:
                ax.plot(tt, np.degrees(cycle.configuration(tt)[:, cycle.config_joints.index(name)]), ":",
                        color="tab:orange", lw=1.2, label="retargeting (not tracked)")
        motion = tuple(robot.description.motion_joints)
        if clip is not None and name in motion:
            k = motion.index(name)
            tt = np.linspace(0.0, clip.period_s, 300)
            ax.plot(clip.frame_t_s, np.degrees(clip.frame_theta_rad[:, k]), ".", ms=2.5, color="0.35",
                    label=f"clip θ{k + 1} (frames)")
            ax.plot(tt, np.degrees(clip.evaluate(tt)[:, k]), "--", color="tab:orange", lw=1.2,
                    label=f"clip θ{k + 1}, Fourier series (tracked)")
        ax.plot(t, np.degrees(q[:, i]), "-", color="tab:blue", lw=1.5, label="robot (optimised)")
        _label(ax, name, "deg")
    if clip is not None:
        caption = (f"Fig. 5.1 (after fig. 5.14 for every joint) — joint angles of {robot.name} over one "
                   f"cycle: the optimised motion against the clip's θ1, θ2 on the motion joints "
                   f"({', '.join(robot.description.motion_joints)}), the contact modes shaded")
    else:
        caption = (f"After fig. 5.14 — joint angles of {robot.name} over one cycle: the optimised motion "
                   + ("against the human stride (IK frames) and its retargeting the optimiser tracked, "
                      if cycle is not None else "")
                   + "the contact modes shaded")
    return _finish(fig, axes, trajectory, out_dir, FIG_ANGLES, caption, "time in the stride [s]", 3)


def _knot_residual(trajectory: RobotTrajectory) -> np.ndarray:
    """Max |equation-of-motion residual| per knot [N·m or N]."""
    r = np.asarray(trajectory.eom_residual, dtype=float).reshape(len(trajectory.t_s), -1)
    return np.max(np.abs(r), axis=1)


def fig_clip_accelerations(clip: HumanMotion, schedule: ContactSchedule, optimise_output: OptimiseOutput,
                           robot: Multibody, out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 5.2 for a clip: each motion joint's acceleration in the optimised motion (which satisfies
    the equations of motion to its residual) against the clip's θ̈ on the same clock, and below the
    residual per knot of the optimised motion and of the unoptimised baseline (the human angles)."""
    trajectory, baseline = optimise_output.optimised, optimise_output.baseline
    joints = tuple(robot.description.motion_joints)
    t = reference_clock(trajectory, schedule)
    tt = np.linspace(0.0, clip.period_s, 400)
    a_clip = clip.evaluate(tt, derivative=2)
    a = np.asarray(trajectory.a, dtype=float)
    fig, axes = plt.subplots(len(joints) + 1, 1, figsize=(7.5, 2.3 * (len(joints) + 1) + 0.9), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, joints)):
        _mode_bands(ax, trajectory, t)
        ax.plot(tt, a_clip[:, k], "--", color="k", lw=1.2, label=f"clip θ̈{k + 1} (Fourier series)")
        ax.plot(t, a[:, robot.index(name)], "-", color="tab:red", lw=1.5, label="optimised (= the model's)")
        _label(ax, name, "rad/s²")
    ax = axes[-1]
    floor = 1e-16
    r_opt = _knot_residual(trajectory)
    ax.semilogy(t, np.maximum(r_opt, floor), "-", color="tab:red", lw=1.3, label="optimised")
    r_base = _knot_residual(baseline) if len(baseline.t_s) == len(t) else None
    if r_base is not None:
        ax.semilogy(t, np.maximum(r_base, floor), "--", color="k", lw=1.2, label="unoptimised (human angles)")
    _label(ax, "equation-of-motion residual per knot", "max |r| [N·m or N]")
    ax.legend(fontsize=6.5, loc="best")
    base_text = f"{np.max(r_base):.3g}" if r_base is not None else "not drawn (another grid)"
    caption = (f"Fig. 5.2 — accelerations of {robot.name}'s motion joints ({', '.join(joints)}): the "
               f"optimised motion against the clip's θ̈1, θ̈2 ({clip.source}); below, the equation-of-motion "
               f"residual per knot, max {np.max(r_opt):.3g} optimised against {base_text} unoptimised")
    return _finish(fig, list(axes), trajectory, out_dir, FIG_ACCELERATIONS, caption, "time in the cycle [s]", 1)


def fig_contact_forces(trajectory: RobotTrajectory, robot: Multibody, out_dir: Path) -> list[tuple[str, str]]:
    """Each contact point: its normal and tangential force, f_min, and ±μ × its normal force."""
    names = tuple(trajectory.contact_names)
    forces = np.asarray(trajectory.contact_forces_n, dtype=float)
    t = np.asarray(trajectory.t_s, dtype=float)
    mu = min(float(trajectory.friction_mu), float(robot.description.friction_mu))
    f_min = float(trajectory.min_normal_force_n)
    fig, axes = _grid(len(names), cols=2, size=(5.5, 2.6))
    for c, (ax, name) in enumerate(zip(axes, names)):
        _mode_bands(ax, trajectory, t)
        fn, ft = forces[:, c, 1], forces[:, c, 0]
        ax.plot(t, fn, "-", color="tab:blue", lw=1.5, label="normal f_n")
        ax.plot(t, ft, "-", color="tab:red", lw=1.2, label="tangential f_t")
        ax.plot(t, mu * fn, ":", color="tab:red", lw=1.0, label=f"cone ±μ f_n (μ = {mu:g})")
        ax.plot(t, -mu * fn, ":", color="tab:red", lw=1.0)
        ax.axhline(f_min, color="k", ls="--", lw=0.8, label=f"f_min = {f_min:g} N")
        ax.axhline(0.0, color="0.6", lw=0.5)
        _label(ax, name, "N")
    caption = (f"After figs. 5.16 / 6.5 — floor forces on each contact point of {robot.name}: normal "
               f"(≥ f_min while active) and tangential (inside the friction cone), zero while the "
               f"point is off the floor")
    return _finish(fig, axes, trajectory, out_dir, FIG_FORCES, caption, "time [s]", 2)


def fig_torques(trajectory: RobotTrajectory, robot: Multibody, out_dir: Path) -> list[tuple[str, str]]:
    """Each motor's torque with ± its limit from the robot's description."""
    motors = robot.description.motors
    u = np.asarray(trajectory.motor_torque_nm, dtype=float)
    t = np.asarray(trajectory.t_s, dtype=float)
    fig, axes = _grid(len(motors))
    for m, (ax, motor) in enumerate(zip(axes, motors)):
        _mode_bands(ax, trajectory, t)
        ax.plot(t, u[:, m], "-", color="tab:blue", lw=1.5, label="τ")
        for sign in (1, -1):
            ax.axhline(sign * motor.torque_limit_nm, color="k", ls="--", lw=0.8,
                       label="±limit" if sign > 0 else None)
        peak = float(np.abs(u[:, m]).max()) if u.size else float("nan")
        _label(ax, f"{motor.joint} (max |τ| {peak:.2f} of {motor.torque_limit_nm:g} N·m)", "N·m", 8.5)
    caption = f"After figs. 5.17 / 6.6 — motor torques of {robot.name} with their limits (the robot's description)"
    return _finish(fig, axes, trajectory, out_dir, FIG_TORQUES, caption, "time [s]", 3)


def fig_stick(trajectory: RobotTrajectory, robot: Multibody, out_dir: Path, frames: int = 12,
              spread_m: float = 0.15) -> list[tuple[str, str]]:
    """The robot drawn from Pinocchio's forward kinematics at ``frames`` instants of the cycle in
    the sagittal x–z plane, each instant moved ``spread_m`` further along x than the one before
    (beyond its own travel) so that they do not overlap; the loaded contact points marked."""
    q = np.asarray(trajectory.q, dtype=float)
    t = np.asarray(trajectory.t_s, dtype=float)
    plan = segment_plan(robot)
    phase = knot_phases(trajectory)
    picks = [int(np.argmin(np.abs(t - x))) for x in np.linspace(t[0], t[-1], frames)]
    segs = segments(robot, q[picks], plan)
    fig, ax = plt.subplots(figsize=(15, 4.2))
    data = robot.new_data()
    cmap = plt.get_cmap("viridis")
    names = tuple(trajectory.contact_names)
    forces = np.asarray(trajectory.contact_forces_n, dtype=float)
    for n, (k, s) in enumerate(zip(picks, segs)):
        color, dx = cmap(n / max(frames - 1, 1)), n * spread_m
        for a, b in s:
            ax.plot([a[0] + dx, b[0] + dx], [a[2], b[2]], "-", color=color, lw=1.6)
        pin.framesForwardKinematics(robot.model, data, q[k])
        for c, name in enumerate(names):
            if forces[k, c, 1] > 0.0:
                p = data.oMf[robot.contact_frame[name]].translation
                ax.plot(p[0] + dx, p[2], "o", color="k", ms=3)
        ax.text(s[:, :, 0].mean() + dx, s[:, :, 2].max() + 0.012 + 0.045 * (n % 2),
                f"{t[k]:.3f} s\n{trajectory.mode_names[phase[k]]}", fontsize=6, ha="center")
    ax.axhline(0.0, color="0.4", lw=0.8)
    ax.set_aspect("equal")
    ax.set_ylim(-0.02, segs[:, :, :, 2].max() + 0.11)
    ax.set_xlabel(f"x [m] (instant n drawn n × {spread_m:g} m further on)", fontsize=8)
    ax.set_ylabel("z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    caption = (f"After figs. 5.18 / 6.3 — stick figure of {robot.name} over one cycle ({frames} "
               f"instants, {abs(trajectory.travel_m):.3f} m {'backward' if trajectory.travel_m < 0 else 'forward'} "
               f"per cycle), drawn from Pinocchio's "
               f"forward kinematics of its URDF; dots: contact points carrying a normal force")
    caption_title(fig, caption, width=130)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    return save_figure(fig, out_dir, FIG_STICK, caption)


def fig_yardstick(tracking_output: Any, trajectory: RobotTrajectory, robot: Multibody, out_dir: Path,
                  periods: float = 3.0) -> list[tuple[str, str]]:
    """The PyBullet tracking run's joints against the reference at its phase clock, over its first
    and its last ``periods`` periods (the end of the run: its fall, if it fell), side by side."""
    joints = _drawn_joints(robot)
    if tracking_output is None:
        fig, axes = _grid(len(joints), size=(4.6, 2.3))
        for ax in axes:
            ax.text(0.5, 0.5, "no track stage ran", ha="center", va="center", transform=ax.transAxes)
        caption = "PyBullet tracking yardstick: not run"
        caption_title(fig, caption)
        fig.tight_layout(rect=(0, 0, 1, 0.93))
        return save_figure(fig, out_dir, FIG_YARDSTICK, caption)
    r = tracking_output.result
    run = r.run
    t = np.asarray(run.t_s, dtype=float)
    ref = PhaseReference(trajectory, robot.base_index[0] if robot.base_index else None)
    q_ref = np.array([ref.at(float(x), phase=ref.phase_at(float(x)))[0] for x in r.clock_s]).reshape(-1, robot.nq)
    span = periods * float(trajectory.period_s)
    windows = [("first", t <= t[0] + span), ("last", t >= t[-1] - span)] if len(t) else []
    fig, axes = plt.subplots(len(joints), 2, figsize=(11, 1.55 * len(joints) + 1.0), squeeze=False, sharex="col")
    for row, i in enumerate(joints):
        for col, (label, sel) in enumerate(windows):
            ax = axes[row, col]
            ax.plot(t[sel], np.degrees(q_ref[sel, i]), "-", color="tab:orange", lw=1.0, label="reference (phase clock)")
            ax.plot(t[sel], np.degrees(run.q[sel, i]), "-", color="tab:blue", lw=1.0, label="PyBullet")
            ax.set_ylabel(f"{robot.joint_names[i]}\n[deg]", fontsize=7)
            ax.tick_params(labelsize=6.5)
            if row == 0:
                ax.set_title(f"{label} {periods:g} periods", fontsize=8.5)
    for col in range(2):
        axes[-1, col].set_xlabel("run time [s]", fontsize=8)
    axes[0, 0].legend(fontsize=6.5, loc="best")
    fell = f"fell at {run.fall_time_s:.2f} s ({run.fall_reason})" if run.fell else "no fall"
    caption = (f"PyBullet tracking yardstick — joint angles of {robot.name} against the reference at the "
               f"phase clock, the run's first and last {periods:g} periods: {r.cycles} cycles in "
               f"{tracking_output.cycles_asked} periods, {fell}")
    caption_title(fig, caption)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(fig, out_dir, FIG_YARDSTICK, caption)


def fig_starts(validation: Any, tracking_output: Any, robot: Multibody, out_dir: Path,
               min_cycles: int) -> list[tuple[str, str]]:
    """Cycles walked from each start in PyBullet — the first knot and every random start — by the
    clock-free field, its pieces on a clock and the tracking yardstick, with the gating threshold:
    the basin as a controls engineer reads it first (none: no such runs)."""
    rows = []
    if validation is not None:
        names = {"field": "clock-free field", "clocked": "its pieces on a clock"}
        for c, runs in validation.runs.items():
            rows.append((names.get(c, c), [int(r.cycles) for r in runs], int(validation.cycles_asked)))
    if tracking_output is not None:
        perturbed = tuple(getattr(tracking_output, "perturbed", ()) or ())
        rows.append(("tracking yardstick", [int(tracking_output.result.cycles)]
                     + [int(p.result.cycles) for p in perturbed], int(tracking_output.cycles_asked)))
    if not rows:
        return []
    n = max(len(c) for _, c, _ in rows)
    fig, ax = plt.subplots(figsize=(8.5, 3.8))
    width = 0.8 / len(rows)
    for k, (label, cycles, _) in enumerate(rows):
        ax.bar(np.arange(len(cycles)) + (k - (len(rows) - 1) / 2) * width, cycles, width, label=label)
    ax.axhline(min_cycles, color="k", ls="--", lw=0.8, label=f"gating: {min_cycles} cycles")
    ax.set_xticks(np.arange(n), ["first knot"] + [f"random {i}" for i in range(1, n)], fontsize=7)
    ax.set_ylabel("cycles walked", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_ylim(0, 1.08 * max(max(c) for _, c, _ in rows + [("", [min_cycles], 0)]))
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=len(rows) + 1, frameon=False)
    seed = getattr(validation, "perturbation_seed", getattr(tracking_output, "perturbation_seed", None))
    fraction = getattr(validation, "perturbation_fraction", getattr(tracking_output, "perturbation_fraction", 0.0))
    asked = max(a for _, _, a in rows)
    knot = getattr(validation, "perturbation_knot", getattr(tracking_output, "perturbation_knot", 0))
    caption = (f"PyBullet, {robot.name}: whole cycles walked in {asked} periods from the first knot and from "
               f"random starts (seed {seed}, every coordinate of the state at {start_text(knot)} within "
               f"±{fraction:g} of its amplitude, kept on the stance contacts), per controller")
    caption_title(fig, caption)
    fig.tight_layout(rect=(0, 0, 1, 0.86))
    return save_figure(fig, out_dir, FIG_STARTS, caption)


def recorded_walk_figures(cycle: RecordedCycle | None, schedule: ContactSchedule,
                          optimise_output: OptimiseOutput, tracking_output: Any,
                          out_dir: Path, validation: Any = None, min_cycles: int = 10,
                          min_push_ns: float = 0.2, clip: HumanMotion | None = None,
                          hybrid: Any = None, baseline: Any = None) -> list[tuple[str, str]]:
    """Every figure of a recorded walk's report, in report order (``validation``: the
    ``validate_field`` artefact, or None; ``clip``: a clip chain's imported clip; ``hybrid``: the
    ``hybrid_basin`` artefact, or None; ``baseline``: the ``baseline_field`` artefact, or None)."""
    trajectory = optimise_output.optimised
    robot = load_multibody(trajectory.robot)
    out = fig_joint_angles(cycle, schedule, trajectory, robot, Path(out_dir), clip=clip)
    if clip is not None:
        out += fig_clip_accelerations(clip, schedule, optimise_output, robot, Path(out_dir))
    out += fig_contact_forces(trajectory, robot, Path(out_dir))
    out += fig_torques(trajectory, robot, Path(out_dir))
    out += fig_stick(trajectory, robot, Path(out_dir))
    out += fig_starts(validation, tracking_output, robot, Path(out_dir), min_cycles)
    out += fig_orbit(trajectory, validation, robot, Path(out_dir))
    out += fig_baseline_field(baseline, validation, robot, Path(out_dir))
    out += fig_pushes(validation, robot.name, Path(out_dir), min_push_ns)
    out += fig_core_basin(hybrid, robot.name, Path(out_dir))
    out += fig_yardstick(tracking_output, trajectory, robot, Path(out_dir))
    return out
