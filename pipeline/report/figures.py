"""The report's figures (matplotlib, Agg), each titled and captioned with its thesis figure number.

Every ``fig_*`` function takes artefacts and an output directory, writes one PNG there and
returns ``[(filename, caption)]`` (filename relative to the directory); ``all_figures`` makes
them all. A figure whose data is missing is still written, saying what is missing, so the report
always has the same set of files.
"""
from __future__ import annotations

import math
import os
import tempfile
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.mocap.motion import HumanMotion  # noqa: E402
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory  # noqa: E402
from pipeline.reduce.basis import MotionBasis  # noqa: E402
from pipeline.report.criteria import reference_rollout  # noqa: E402
from pipeline.sim.rollout import Rollout, SimulationOutput  # noqa: E402

FIG_ANGLES = "fig5_1_angles.png"
FIG_ACCELERATIONS = "fig5_2_accelerations.png"
FIG_NORMAL_FORCE = "fig5_3_normal_force.png"
FIG_TORQUE = "fig5_4_torque.png"
FIG_CONVERGENCE = "fig4_6_convergence.png"
FIG_ORBIT = "fig4_14_5_6_orbit.png"
FIG_BASELINE = "fig5_5_baseline_vs_optimised.png"
FIG_SVD = "sec4_2_2_svd.png"

CAPTIONS = {
    FIG_ANGLES: "Fig. 5.1 — human vs robot angles θ1, θ2 with stance bands",
    FIG_ACCELERATIONS: "Fig. 5.2 — data vs model accelerations",
    FIG_NORMAL_FORCE: "Fig. 5.3 — floor normal force",
    FIG_TORQUE: "Fig. 5.4 — head torque with ±limit lines",
    FIG_CONVERGENCE: "Fig. 4.6 — optimiser convergence",
    FIG_ORBIT: "Figs. 4.14/5.6 — 3-D state-space orbit (θ1, θ2, θ̇1), reference vs PyBullet simulation",
    FIG_BASELINE: "Fig. 5.5 — baseline (unoptimised human data) controller vs optimised controller in PyBullet",
    FIG_SVD: "Sec. 4.2.2 — SVD of the motion: singular values and cumulative energy",
}
"""Filename → caption; every caption starts with the thesis figure (or section) number."""

RIGHT_COLOR, LEFT_COLOR = "#f4c7a1", "#a9c8ee"
DPI = 110


def _save(fig: plt.Figure, out_dir: Path, name: str, detail: str = "") -> list[tuple[str, str]]:
    return save_figure(fig, out_dir, name, CAPTIONS[name] + (f" ({detail})" if detail else ""))


def caption_title(fig: plt.Figure, caption: str, width: int = 95) -> None:
    """The caption as the figure's title, wrapped to ``width`` characters."""
    fig.suptitle(textwrap.fill(caption, width), fontsize=8.5)


def save_figure(fig: plt.Figure, out_dir: Path, name: str, caption: str) -> list[tuple[str, str]]:
    """Write ``fig`` as ``out_dir/name`` atomically (readable by all), close it; [(name, caption)]."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=DPI, format="png")
        os.chmod(tmp, 0o644)  # mkstemp makes it owner-only; reports are for everyone to read
        os.replace(tmp, out_dir / name)
    finally:
        plt.close(fig)
        Path(tmp).unlink(missing_ok=True)
    return [(name, caption)]


def _title(fig: plt.Figure, name: str) -> None:
    fig.suptitle(CAPTIONS[name], fontsize=10)


def _missing(ax: plt.Axes, what: str) -> None:
    ax.text(0.5, 0.5, what, ha="center", va="center", transform=ax.transAxes, fontsize=9, color="gray")
    ax.set_xticks([])
    ax.set_yticks([])


def stance_intervals(t_s: np.ndarray, phase: np.ndarray) -> list[tuple[float, float, int]]:
    """Contiguous (start, end, stance) intervals of a knot sequence (+1 right, −1 left)."""
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(phase).astype(int)
    out: list[tuple[float, float, int]] = []
    if t.size == 0:
        return out
    start = 0
    for i in range(1, t.size + 1):
        if i == t.size or p[i] != p[start]:
            out.append((float(t[start]), float(t[i - 1]), int(p[start])))
            start = i
    return out


def _stance_bands(ax: plt.Axes, trajectory: RobotTrajectory, labels: bool = False) -> None:
    seen = set()
    for a, b, s in stance_intervals(trajectory.t_s, trajectory.phase):
        label = None
        if labels and s not in seen:
            label = "right stance" if s > 0 else "left stance"
            seen.add(s)
        ax.axvspan(a, b, color=RIGHT_COLOR if s > 0 else LEFT_COLOR, alpha=0.5, lw=0, label=label)


def _knot_residual(trajectory: RobotTrajectory) -> np.ndarray:
    r = np.asarray(trajectory.eom_residual, dtype=float).reshape(len(trajectory.t_s), -1)
    return np.max(np.abs(r), axis=1)


def human_over_robot_cycle(human: HumanMotion, trajectory: RobotTrajectory, derivative: int = 0,
                           samples: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """(t (S,) [s], θ^(derivative) (S, 2)) of the human over the robot's window of knot times.

    The robot's cycle runs from the left→right switch (t_s[0]) one period on; the human's series
    is periodic, so it is evaluated on the same window and the two curves line up in time.
    """
    t = np.linspace(float(trajectory.t_s[0]), float(trajectory.t_s[-1]), samples)
    return t, human.evaluate(t, derivative)


def switch_lines_s(trajectory: RobotTrajectory) -> np.ndarray:
    """The switch instants inside the robot's window [t_s[0], t_s[-1]] [s]."""
    t0 = float(trajectory.t_s[0])
    period = float(trajectory.period_s)
    sw = t0 + np.mod(np.asarray(trajectory.switch_times_s, dtype=float) - t0, period)
    return np.sort(np.concatenate([sw, [t0 + period]]))


def fig_angles(human: HumanMotion | None, optimise_output: OptimiseOutput, out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 5.1: human and robot θ1, θ2 over the cycle, right/left stance shaded, switch instants marked."""
    tr = optimise_output.optimised
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, ax in enumerate(axes):
        _stance_bands(ax, tr, labels=(j == 0))
        if human is not None:
            t_h, th_h = human_over_robot_cycle(human, tr)
            ax.plot(t_h, th_h[:, j], "k--", lw=1.2, label="human")
        else:
            ax.plot(tr.t_s, np.asarray(tr.human_theta_rad)[:, j], "k--", lw=1.2, label="human")
        ax.plot(tr.t_s, np.asarray(tr.theta_rad)[:, j], "C3", lw=1.6, label=f"robot ({tr.method})")
        for ts in switch_lines_s(tr):
            ax.axvline(ts, color="gray", lw=0.8, ls=":")
        ax.set_ylabel(f"θ{j + 1} [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right", ncol=2)
    axes[-1].set_xlabel("t [s]")
    _title(fig, FIG_ANGLES)
    fig.tight_layout()
    err = tr.checks.get("switch_time_error_s") if isinstance(tr.checks, dict) else None
    detail = f"switch-time error {err:.3g} s" if isinstance(err, (int, float)) else ""
    return _save(fig, out_dir, FIG_ANGLES, detail)


def fig_accelerations(human: HumanMotion | None, optimise_output: OptimiseOutput,
                      out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 5.2: θ̈ of the human data vs the optimised motion (which satisfies the model up to its
    equation-of-motion residual), and that residual per knot for both the optimised motion and
    the unoptimised human data."""
    tr, base = optimise_output.optimised, optimise_output.baseline
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    for j in range(2):
        ax = axes[j]
        _stance_bands(ax, tr)
        if human is not None:
            t_h, a_h = human_over_robot_cycle(human, tr, derivative=2)
            ax.plot(t_h, a_h[:, j], "k--", lw=1.2, label="human data θ̈")
        else:
            ax.plot(base.t_s, np.asarray(base.theta_ddot_rad_s2)[:, j], "k--", lw=1.2,
                    label="human data θ̈")
        ax.plot(tr.t_s, np.asarray(tr.theta_ddot_rad_s2)[:, j], "C3", lw=1.6,
                label="optimised θ̈ (= model's)")
        ax.set_ylabel(f"θ̈{j + 1} [rad/s²]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    ax = axes[2]
    floor = 1e-16
    ax.semilogy(tr.t_s, np.maximum(_knot_residual(tr), floor), "C3", label="optimised")
    ax.semilogy(base.t_s, np.maximum(_knot_residual(base), floor), "k--", label="unoptimised human data")
    ax.set_ylabel("max |EoM residual|\n[N·m or N]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3, which="both")
    _title(fig, FIG_ACCELERATIONS)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_ACCELERATIONS,
                 f"max residual {np.max(_knot_residual(tr)):.3g} optimised vs "
                 f"{np.max(_knot_residual(base)):.3g} unoptimised")


def fig_normal_force(optimise_output: OptimiseOutput, out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 5.3: stance-foot floor normal force with the f_min line; tangential force within ±μ F_n."""
    tr, base = optimise_output.optimised, optimise_output.baseline
    f = np.asarray(tr.contact_force_n, dtype=float)
    fb = np.asarray(base.contact_force_n, dtype=float)
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax = axes[0]
    _stance_bands(ax, tr)
    ax.plot(tr.t_s, f[:, 1], "C3", lw=1.6, label="optimised")
    ax.plot(base.t_s, fb[:, 1], "k--", lw=1.0, label="unoptimised human data")
    ax.axhline(tr.min_normal_force_n, color="C0", lw=1.0, ls="-.", label=f"f_min = {tr.min_normal_force_n:g} N")
    ax.axhline(0.0, color="gray", lw=0.6)
    ax.set_ylabel("normal force [N]")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    ax = axes[1]
    _stance_bands(ax, tr)
    ax.plot(tr.t_s, f[:, 0], "C3", lw=1.4, label="tangential (optimised)")
    ax.plot(tr.t_s, tr.friction_mu * f[:, 1], "C0", lw=0.8, ls="-.", label=f"±μ F_n (μ = {tr.friction_mu:g})")
    ax.plot(tr.t_s, -tr.friction_mu * f[:, 1], "C0", lw=0.8, ls="-.")
    ax.set_ylabel("tangential force [N]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    _title(fig, FIG_NORMAL_FORCE)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_NORMAL_FORCE,
                 f"min {np.min(f[:, 1]):.3g} N vs f_min {tr.min_normal_force_n:g} N")


def fig_torque(optimise_output: OptimiseOutput, out_dir: Path, torque_limit_nm: float) -> list[tuple[str, str]]:
    """Fig. 5.4: head motor torque of the optimised motion and the baseline, with ±limit lines."""
    tr, base = optimise_output.optimised, optimise_output.baseline
    fig, ax = plt.subplots(figsize=(7, 3.4))
    _stance_bands(ax, tr)
    ax.plot(tr.t_s, tr.tau_nm, "C3", lw=1.6, label="optimised")
    ax.plot(base.t_s, base.tau_nm, "k--", lw=1.0, label="unoptimised human data")
    for s in (1, -1):
        ax.axhline(s * torque_limit_nm, color="C0", ls="-.", lw=1.0,
                   label=f"±{torque_limit_nm:g} N·m limit" if s > 0 else None)
    ax.set_ylabel("τ [N·m]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    _title(fig, FIG_TORQUE)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_TORQUE, f"max |τ| {np.max(np.abs(tr.tau_nm)):.3g} N·m")


def fig_convergence(optimise_output: OptimiseOutput, out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 4.6: cost and constraint violation per optimiser iteration, log scale."""
    tr = optimise_output.optimised
    h = tr.history if isinstance(tr.history, dict) else {}
    fig, ax = plt.subplots(figsize=(7, 3.6))
    cost = np.asarray(h.get("cost", []), dtype=float).reshape(-1)
    viol = np.asarray(h.get("constraint_violation", []), dtype=float).reshape(-1)
    if cost.size == 0 and viol.size == 0:
        _missing(ax, f"no iteration history ({tr.method})")
        detail = "no iterations recorded"
    else:
        floor = 1e-300
        if cost.size:
            ax.semilogy(np.arange(cost.size), np.maximum(np.abs(cost), floor), "C3", label="|cost|")
        if viol.size:
            ax.semilogy(np.arange(viol.size), np.maximum(viol, floor), "C0", label="constraint violation")
        ax.set_xlabel("iteration")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        detail = f"{tr.iterations} iterations, {'converged' if tr.converged else 'not converged'}"
    _title(fig, FIG_CONVERGENCE)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_CONVERGENCE, detail)


def _steady(rollout: Rollout, period_s: float, n_cycles: int = 3) -> slice:
    t = np.asarray(rollout.t_s, dtype=float)
    if t.size == 0 or not (period_s > 0):
        return slice(0, t.size)
    start = np.searchsorted(t, t[-1] - n_cycles * period_s)
    return slice(int(start), t.size)


def fig_orbit(optimise_output: OptimiseOutput, simulation_output: SimulationOutput | None,
              out_dir: Path) -> list[tuple[str, str]]:
    """Figs. 4.14/5.6: the reference orbit in (θ1, θ2, θ̇1) and the PyBullet run from the reference start."""
    tr = optimise_output.optimised
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    th, thd = np.asarray(tr.theta_rad, dtype=float), np.asarray(tr.theta_dot_rad_s, dtype=float)
    ax.plot(th[:, 0], th[:, 1], thd[:, 0], "k", lw=2.0, label="reference (optimised)")
    detail = ""
    ref = reference_rollout(simulation_output.optimised) if simulation_output is not None else None
    if ref is not None and len(ref.t_s):
        x = np.asarray(ref.x, dtype=float)
        ax.plot(x[:, 0], x[:, 1], x[:, 2], "C0", lw=0.5, alpha=0.35, label="PyBullet, whole run")
        s = _steady(ref, tr.period_s)
        ax.plot(x[s, 0], x[s, 1], x[s, 2], "C3", lw=1.2, label="PyBullet, last 3 cycles")
        detail = f"steady RMS {ref.orbit_rms_fraction:.3g} of amplitude"
    ax.set_xlabel("θ1 [rad]")
    ax.set_ylabel("θ2 [rad]")
    ax.set_zlabel("θ̇1 [rad/s]")
    ax.legend(fontsize=8, loc="upper left")
    _title(fig, FIG_ORBIT)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_ORBIT, detail)


def fig_baseline(simulation_output: SimulationOutput | None, out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 5.5: θ1 over time in PyBullet from the reference start, baseline vs optimised controller."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 4.6), sharex=True)
    details = []
    runs = (("optimised controller", simulation_output.optimised if simulation_output else (), "C3"),
            ("baseline (unoptimised human data) controller",
             simulation_output.baseline if simulation_output else (), "k"))
    for ax, (name, rollouts, color) in zip(axes, runs):
        r = reference_rollout(rollouts)
        if r is None:
            _missing(ax, f"no run of the {name}")
            continue
        ax.plot(r.t_s, np.asarray(r.x)[:, 0], color=color, lw=0.9)
        if r.fell and math.isfinite(r.fall_time_s):
            ax.axvline(r.fall_time_s, color="C1", ls="--", lw=1.2, label=f"fall at {r.fall_time_s:.3g} s")
            ax.legend(fontsize=8, loc="upper right")
        ax.set_title(f"{name}: {r.cycles} cycles{', fell' if r.fell else ''}", fontsize=9)
        ax.set_ylabel("θ1 [rad]")
        ax.grid(alpha=0.3)
        details.append(f"{name.split(' ')[0]} {r.cycles} cycles")
    axes[-1].set_xlabel("t [s]")
    _title(fig, FIG_BASELINE)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_BASELINE, ", ".join(details))


def fig_svd(basis: MotionBasis | None, out_dir: Path) -> list[tuple[str, str]]:
    """Thesis 4.2.2: singular values of the motion's samples and their cumulative energy, chosen rank marked."""
    fig, axes = plt.subplots(1, 2, figsize=(7, 3.2))
    if basis is None:
        for ax in axes:
            _missing(ax, "no SVD basis")
        detail = ""
    else:
        sv = np.asarray(basis.singular_values, dtype=float)
        idx = np.arange(1, sv.size + 1)
        axes[0].bar(idx, sv, color=["C3" if i <= basis.rank else "C7" for i in idx])
        axes[0].set_xlabel("index")
        axes[0].set_ylabel("singular value σ")
        axes[0].set_xticks(idx)
        axes[0].set_title(", ".join(str(v) for v in basis.variables), fontsize=7)
        axes[1].plot(idx, basis.energy, "o-", color="C0")
        axes[1].axhline(basis.energy_threshold, color="gray", ls="--", lw=0.9,
                        label=f"threshold {basis.energy_threshold:g}")
        axes[1].axvline(basis.rank, color="C3", ls=":", lw=1.0, label=f"rank {basis.rank}")
        axes[1].set_xlabel("rank")
        axes[1].set_ylabel("cumulative energy Σσ²≤i / Σσ²")
        axes[1].set_xticks(idx)
        axes[1].set_ylim(0, 1.05)
        axes[1].legend(fontsize=8, loc="lower right")
        for ax in axes:
            ax.grid(alpha=0.3)
        detail = f"rank {basis.rank} of {sv.size} at energy ≥ {basis.energy_threshold:g}"
    _title(fig, FIG_SVD)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_SVD, detail)


def all_figures(human: HumanMotion | None, basis: MotionBasis | None, optimise_output: OptimiseOutput,
                simulation_output: SimulationOutput | None, out_dir: Path,
                torque_limit_nm: float) -> list[tuple[str, str]]:
    """Every figure, in report order; returns [(filename, caption)]."""
    out: list[tuple[str, str]] = []
    out += fig_angles(human, optimise_output, out_dir)
    out += fig_accelerations(human, optimise_output, out_dir)
    out += fig_normal_force(optimise_output, out_dir)
    out += fig_torque(optimise_output, out_dir, torque_limit_nm)
    out += fig_convergence(optimise_output, out_dir)
    out += fig_orbit(optimise_output, simulation_output, out_dir)
    out += fig_baseline(simulation_output, out_dir)
    out += fig_svd(basis, out_dir)
    from pipeline.report.basin_figure import fig_basin_map  # it imports this module's helpers
    out += fig_basin_map(simulation_output, out_dir)
    return out


FIGURES_FOR_CRITERION = {
    "eom_residual_max": (FIG_ACCELERATIONS,),
    "min_normal_force": (FIG_NORMAL_FORCE,),
    "min_normal_force_bound": (FIG_NORMAL_FORCE,),
    "max_friction_ratio": (FIG_NORMAL_FORCE,),
    "max_abs_torque": (FIG_TORQUE,),
    "switch_time_error": (FIG_ANGLES,),
    "period_matches_human": (FIG_ANGLES,),
    "periodicity_error": (FIG_ORBIT,),
    "stance_foot_drift": (FIG_ANGLES,),
    "swing_clearance_min": (FIG_ANGLES,),
    "joint_limit_violation": (FIG_ANGLES,),
    "converged": (FIG_CONVERGENCE,),
    "reference_cycles": (FIG_BASELINE,),
    "perturbed_survivors": (FIG_BASELINE,),
    "orbit_rms_fraction": (FIG_ORBIT,),
    "step_period": (FIG_BASELINE,),
    "cycles": (),
    "random_survival": ("basin_map.png",),
    "corner_survival": ("basin_map.png",),
    "0_2": ("basin_map.png",),
    "1_3": ("basin_map.png",),
}
"""Last dotted part of a criterion id → the figures that show it."""


def figures_for(criterion_id: str) -> tuple[str, ...]:
    """The figure files that show a criterion (by the last part of its id); none for the
    Pinocchio hybrid check, which no figure draws."""
    if criterion_id.startswith("hybrid."):
        return ()
    return FIGURES_FOR_CRITERION.get(criterion_id.rsplit(".", 1)[-1], ())
