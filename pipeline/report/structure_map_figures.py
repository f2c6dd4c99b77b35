"""Figures of a nonlinear-map experiment, captioned with the thesis figure they reproduce.

- fig. 3.8: the source robot's motion: its reference orbit X_r and its PyBullet run in
  (θ1, θ2, θ̇1), with θ1, θ2 over time;
- fig. 3.9: the target's motion under the mapped controller beside T(X_r), and under the source's
  controller unchanged;
- the step periods of the three (the thesis' comparison);
- the Levenberg–Marquardt history of the map's residual.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.mapping.structure_map_output import StructureMapOutput  # noqa: E402
from pipeline.mapping.structure_runs import StructureMapSimulation  # noqa: E402
from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.sim.rollout import Rollout  # noqa: E402

FIG_SOURCE = "fig3_8_source_motion.png"
FIG_TARGET = "fig3_9_target_motion.png"
FIG_PERIODS = "sec3_3_2_periods.png"
FIG_SOLVE = "sec3_3_1_map_residual.png"


def _reference(runs) -> Rollout | None:
    return next((r for r in runs if r.label == "reference"), None)


def _steady(r: Rollout, period_s: float, cycles: int = 3) -> slice:
    return slice(int(np.searchsorted(r.t_s, r.t_s[-1] - cycles * period_s)), None)


def _orbit_and_series(fig, ref: np.ndarray, runs: list[tuple[Rollout, str, str]], period_s: float) -> None:
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    closed = np.vstack([ref, ref[:1]])
    ax.plot(closed[:, 0], closed[:, 1], closed[:, 2], "k-", lw=2, label="reference")
    for r, color, name in runs:
        x = r.x[_steady(r, period_s)]
        ax.plot(x[:, 0], x[:, 1], x[:, 2], color=color, lw=0.8, label=name)
    ax.set_xlabel("θ1 [rad]", fontsize=8)
    ax.set_ylabel("θ2 [rad]", fontsize=8)
    ax.set_zlabel("θ̇1 [rad/s]", fontsize=8)
    ax.legend(fontsize=7, loc="upper left")
    for k, name in ((0, "θ1"), (1, "θ2")):
        a = fig.add_subplot(2, 2, 2 + 2 * k)
        for r, color, label in runs:
            keep = r.t_s <= 3 * period_s
            a.plot(r.t_s[keep], r.x[keep, k], color=color, lw=0.8, label=label)
        t = np.linspace(0, 3 * period_s, 3 * ref.shape[0], endpoint=False)
        a.plot(t, np.tile(ref[:, k], 3), "k--", lw=1.0, label="reference (clocked)")
        a.set_ylabel(f"{name} [rad]")
        a.grid(alpha=0.3)
    a.set_xlabel("t [s]")


def fig_source(x_ref: np.ndarray, sim: StructureMapSimulation, out: Path):
    caption = (f"Fig. 3.8 — motion of {sim.source} under its attractor controller: reference orbit X_r and "
               "the PyBullet run (3-D: last 3 cycles; right: the first 3 cycles)")
    fig = plt.figure(figsize=(11, 5))
    own = _reference(sim.own)
    _orbit_and_series(fig, x_ref, [(own, "tab:green", "PyBullet, own controller")] if own else [],
                      sim.reference_period_s)
    caption_title(fig, caption)
    return save_figure(fig, out, FIG_SOURCE, caption)


def fig_target(sim: StructureMapSimulation, out: Path):
    caption = (f"Fig. 3.9 — motion of {sim.target} under the mapped controller μ = h(T⁻¹(ξ)) (eq. 3.33) "
               f"beside T(X_r), and under {sim.source}'s controller unchanged; PyBullet")
    fig = plt.figure(figsize=(11, 5))
    runs = [(r, c, n) for r, c, n in ((_reference(sim.mapped), "tab:blue", "mapped controller"),
                                      (_reference(sim.unchanged), "tab:red", "unchanged controller"))
            if r is not None]
    _orbit_and_series(fig, sim.mapped_reference, runs, sim.reference_period_s)
    caption_title(fig, caption)
    return save_figure(fig, out, FIG_TARGET, caption)


def fig_periods(sim: StructureMapSimulation, out: Path):
    caption = (f"Sec. 3.3.2 — step periods in PyBullet: {sim.source} under its own controller, {sim.target} "
               f"under the mapped controller, {sim.target} under {sim.source}'s controller unchanged; "
               "the reference motion's period dashed")
    fig, ax = plt.subplots(figsize=(7, 3.8))
    rows = [(f"{sim.source}\nown", sim.own, "tab:green"), (f"{sim.target}\nmapped", sim.mapped, "tab:blue"),
            (f"{sim.target}\nunchanged", sim.unchanged, "tab:red")]
    for i, (name, runs, color) in enumerate(rows):
        periods = [r.period_s for r in runs if np.isfinite(r.period_s)]
        ax.scatter(np.full(len(periods), i), periods, color=color, s=30, zorder=3)
        for r in runs:
            if not np.isfinite(r.period_s):
                ax.annotate("fell" if r.fell else "no period", (i, sim.reference_period_s), fontsize=7, color=color)
    ax.axhline(sim.reference_period_s, color="k", ls="--", lw=1)
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels([r[0] for r in rows], fontsize=8)
    ax.set_ylabel("period [s]")
    ax.grid(alpha=0.3)
    caption_title(fig, caption)
    fig.tight_layout()
    return save_figure(fig, out, FIG_PERIODS, caption)


def fig_solve(out_map: StructureMapOutput, out: Path):
    m = out_map.map
    caption = (f"Sec. 3.3.1 — scaled RMS residual of eqs. 3.30–3.31 at the representative points per "
               f"Levenberg–Marquardt iteration, from the identity map ({len(m.points)} points, degree "
               f"{m.settings.degree})")
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(np.arange(len(m.history)), np.maximum(m.history, 1e-16), "o-", ms=3)
    ax.axhline(m.settings.tolerance, color="k", ls="--", lw=1, label="tolerance")
    ax.axhline(m.held_out_drift_rms, color="tab:orange", ls=":", lw=1, label="held-out points, eq. 3.30")
    ax.set_xlabel("iteration")
    ax.set_ylabel("scaled residual RMS")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    caption_title(fig, caption)
    fig.tight_layout()
    return save_figure(fig, out, FIG_SOLVE, caption)


def structure_map_figures(x_ref: np.ndarray, out_map: StructureMapOutput, sim: StructureMapSimulation,
                          out: Path) -> list[tuple[str, str]]:
    return fig_source(x_ref, sim, out) + fig_target(sim, out) + fig_periods(sim, out) + fig_solve(out_map, out)
