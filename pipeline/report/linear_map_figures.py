"""Figures of a linear-map experiment, captioned with the thesis figure they reproduce.

- fig. 3.3: the source's motion in a 3-D projection of its state space (for a cart–pendulum
  (θ, θ̇, y), as the thesis draws it): X_r and the PyBullet run's steady cycles;
- fig. 3.4 (cart–pendulum target) or fig. 3.6 (two-mass target): the target's motion under the
  mapped controller beside T·X_r, and the control case;
- phase portraits of every (position, rate) pair of the target, clock-free;
- the inputs over the first two periods;
- the distance to the orbit over time of every run (convergence).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.linear.map_runs import LinearMapSimulation, MappedRun  # noqa: E402
from pipeline.linear.models import LinearBody, LinearModels  # noqa: E402
from pipeline.linear.regulated_motion import RegulatedMotion  # noqa: E402
from pipeline.mapping.linear_map import LinearMap  # noqa: E402
from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.sim.oscillation import orbit_distances  # noqa: E402

THESIS_AXES = {"cartpole": (1, 3, 0), "two_mass": (0, 2, 1)}
"""The three coordinates of each kind's 3-D plot: (θ, θ̇, y) for a cart–pendulum as in fig. 3.3,
(y1, ẏ1, y2) for the two-mass chain as in fig. 3.6."""

FIG_SOURCE = "fig3_3_source_motion.png"
FIG_PHASE = "fig3_target_phase_portraits.png"
FIG_INPUTS = "fig3_inputs.png"
FIG_CONVERGENCE = "fig3_convergence.png"


def target_figure_name(kind: str) -> tuple[str, str]:
    """(filename, thesis figure) of the target's motion figure."""
    return ("fig3_6_target_motion.png", "Fig. 3.6") if kind == "two_mass" else ("fig3_4_target_motion.png", "Fig. 3.4")


def _steady(run: MappedRun, period_s: float, cycles: int = 3) -> slice:
    t = run.rollout.t_s
    return slice(int(np.searchsorted(t, t[-1] - cycles * period_s)), None)


def _label(body: LinearBody, i: int) -> str:
    return f"{body.state_names[i]} [{body.state_units[i]}]"


def _orbit3d(ax, body: LinearBody, ref: np.ndarray, runs: list[tuple[MappedRun, str, str]], period_s: float) -> None:
    a, b, c = THESIS_AXES[body.kind]
    closed = np.vstack([ref, ref[:1]])
    ax.plot(closed[:, a], closed[:, b], closed[:, c], "k-", lw=2.0, label="reference")
    for run, color, name in runs:
        x = run.rollout.x[_steady(run, period_s)]
        ax.plot(x[:, a], x[:, b], x[:, c], color=color, lw=0.9, label=name)
    ax.set_xlabel(_label(body, a), fontsize=8)
    ax.set_ylabel(_label(body, b), fontsize=8)
    ax.set_zlabel(_label(body, c), fontsize=8)
    ax.legend(fontsize=7, loc="upper left")


def _reference_run(sim: LinearMapSimulation, controller: str) -> MappedRun | None:
    return next((r for r in sim.runs if r.controller == controller and r.label == "reference"), None)


def fig_source(models: LinearModels, motion: RegulatedMotion, sim: LinearMapSimulation, out: Path):
    caption = (f"Fig. 3.3 — motion of the source {models.source.name}: regulated reference X_r and "
               "the PyBullet run of its attractor controller (last 3 cycles)")
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    own = _reference_run(sim, "own")
    _orbit3d(ax, models.source, motion.x, [(own, "tab:green", "PyBullet, own controller")] if own else [],
             motion.period_s)
    caption_title(fig, caption)
    return save_figure(fig, out, FIG_SOURCE, caption)


def fig_target(models: LinearModels, motion: RegulatedMotion, m: LinearMap, sim: LinearMapSimulation, out: Path):
    name, number = target_figure_name(models.target.kind)
    caption = (f"{number} — motion of the target {models.target.name} under the mapped controller "
               "(eq. 3.13) beside T·X_r, and under the source's controller unchanged (control); "
               "PyBullet, last 3 cycles")
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    runs = [(r, color, label) for r, color, label in
            ((_reference_run(sim, "mapped"), "tab:blue", "mapped controller"),
             (_reference_run(sim, "unchanged"), "tab:red", "source's controller unchanged")) if r is not None]
    _orbit3d(ax, models.target, m.map_state(motion.x), runs, motion.period_s)
    caption_title(fig, caption)
    return save_figure(fig, out, name, caption)


def fig_phase(models: LinearModels, motion: RegulatedMotion, m: LinearMap, sim: LinearMapSimulation, out: Path):
    caption = (f"Fig. 3.4/3.6 (phase portraits) — {models.target.name}: each position against its rate, "
               "mapped controller vs T·X_r vs the unchanged controller (PyBullet, last 3 cycles)")
    body = models.target
    ref = np.vstack([m.map_state(motion.x), m.map_state(motion.x[:1])])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for k, ax in enumerate(axes):
        ax.plot(ref[:, k], ref[:, k + 2], "k-", lw=2.0, label="T·X_r")
        for controller, color in (("mapped", "tab:blue"), ("unchanged", "tab:red")):
            run = _reference_run(sim, controller)
            if run is not None:
                x = run.rollout.x[_steady(run, motion.period_s)]
                ax.plot(x[:, k], x[:, k + 2], color=color, lw=0.8, label=f"{controller} controller")
        ax.set_xlabel(_label(body, k))
        ax.set_ylabel(_label(body, k + 2))
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    caption_title(fig, caption)
    fig.tight_layout()
    return save_figure(fig, out, FIG_PHASE, caption)


def fig_inputs(models: LinearModels, motion: RegulatedMotion, sim: LinearMapSimulation, out: Path):
    caption = ("Sec. 3.2.2 — inputs over the first two periods: the source's u, the target's μ under "
               "the mapped controller, and the target's input under the unchanged controller [N]")
    fig, ax = plt.subplots(figsize=(8, 3.5))
    t_ref = np.concatenate([motion.t_s, motion.t_s + motion.period_s])
    ax.plot(t_ref, np.concatenate([motion.u, motion.u]), "k-", lw=2.0, label="reference u (X_r)")
    for controller, color, who in (("own", "tab:green", models.source.name),
                                   ("mapped", "tab:blue", models.target.name),
                                   ("unchanged", "tab:red", models.target.name)):
        run = _reference_run(sim, controller)
        if run is None:
            continue
        keep = run.rollout.t_s <= 2 * motion.period_s
        ax.plot(run.rollout.t_s[keep], run.rollout.u[keep], color=color, lw=0.8, label=f"{who}, {controller}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("input [N]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    caption_title(fig, caption)
    fig.tight_layout()
    return save_figure(fig, out, FIG_INPUTS, caption)


def fig_convergence(motion: RegulatedMotion, sim: LinearMapSimulation, out: Path):
    caption = ("Sec. 2 — clock-free distance of every PyBullet run to its orbit (X_r for the source, "
               "T·X_r for the target), amplitude-normalised: the attractor")
    fig, ax = plt.subplots(figsize=(8, 3.8))
    colors = {"own": "tab:green", "mapped": "tab:blue", "unchanged": "tab:red"}
    for run in sim.runs:
        d, _ = orbit_distances(run.rollout.x, run.reference)
        ax.semilogy(run.rollout.t_s, np.maximum(d, 1e-6), color=colors[run.controller], lw=0.7,
                    alpha=1.0 if run.label == "reference" else 0.5,
                    label=f"{run.body} {run.controller}" if run.label == "reference" else None)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to the orbit")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    caption_title(fig, caption)
    fig.tight_layout()
    return save_figure(fig, out, FIG_CONVERGENCE, caption)


def linear_map_figures(models: LinearModels, motion: RegulatedMotion, m: LinearMap,
                       sim: LinearMapSimulation, out: Path) -> list[tuple[str, str]]:
    """Every figure, [(filename, caption)]."""
    return (fig_source(models, motion, sim, out) + fig_target(models, motion, m, sim, out)
            + fig_phase(models, motion, m, sim, out) + fig_inputs(models, motion, sim, out)
            + fig_convergence(motion, sim, out))
