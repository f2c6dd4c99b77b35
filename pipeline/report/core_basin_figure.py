"""The core report's basin-map figure: ``stages.hybrid_basin``'s slices at the start knot on the
Pinocchio hybrid model (``pipeline.sim.core_basin_slices``), one panel per slice.

Each grid start is a cell coloured by its outcome — green: completed the cycles asked for; red:
fell (the fall's kind written in the cell); amber: ran them out without a fall but without
completing the cycles; grey: not run ("unprojected": its contacts could not be put back; "in
floor"; "moved": putting it back on the contacts moved it off its grid point) — with the cycles it
completed written in it, and the orbit's own state (at the start knot) marked by a star. Axes:
the two coordinates in their units.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.report.recorded_walk_robustness import start_text  # noqa: E402
from pipeline.sim.core_basin_slices import NOT_RUN  # noqa: E402

FIG_CORE_BASIN = "hybrid_basin_slices.png"
CAPTION = "Basin-map slices on the Pinocchio hybrid model"
COLORS = ("#9e9e9e", "#d9534f", "#f0ad4e", "#5cb85c")
"""Not run, fell, no fall but short of the cycles, survived."""

SHORT = {"unloaded": "unl", "slip": "slip", "tilt": "tilt", "joint": "jnt", "floor": "flr",
         "not finite": "nan", "chatter": "chat", "unprojected": "unpr", "in floor": "in fl", "moved": "mvd"}
"""Each kind as written in a cell."""


def outcome_codes(sl: Any) -> np.ndarray:
    """(n, n) int per grid point: 0 not run, 1 fell, 2 no fall but short of the cycles, 3
    survived (the colours' indices in ``COLORS``)."""
    kinds = np.asarray(sl.kinds).astype(str)
    codes = np.where(np.asarray(sl.survived), 3, np.where(kinds == "", 2, 1))
    return np.where(np.isin(kinds, NOT_RUN), 0, codes)


def _step(values: np.ndarray) -> float:
    return float(values[1] - values[0]) if len(values) > 1 else 1.0


def fig_core_basin(basin: Any, robot_name: str, out_dir: Path) -> list[tuple[str, str]]:
    """One panel per slice of ``basin`` (a ``stages.hybrid_basin.HybridBasin``); [] when it has
    none (module docstring)."""
    slices = tuple(getattr(basin, "slices", ()) or ()) if basin is not None else ()
    if not slices:
        return []
    width = max(8.0, 4.6 * len(slices))
    fig, axes = plt.subplots(1, len(slices), figsize=(width, 5.0), squeeze=False)
    cmap = ListedColormap(COLORS)
    details = []
    for ax, sl in zip(axes[0], slices):
        codes = outcome_codes(sl)
        va, vb = np.asarray(sl.values_a, float), np.asarray(sl.values_b, float)
        ax.pcolormesh(va, vb, codes.T, cmap=cmap, vmin=-0.5, vmax=3.5, shading="nearest",
                      edgecolors="w", linewidth=0.5)
        n = len(va)
        size = 7 if n <= 7 else 5
        for i in range(n):
            for j in range(len(vb)):
                kind = str(sl.kinds[i, j])
                text = f"{int(sl.cycles[i, j])}" + (f" {SHORT.get(kind, kind)}" if kind else "")
                ax.text(va[i], vb[j] + 0.28 * _step(vb), text, ha="center", va="center", fontsize=size, color="k")
        ax.plot(sl.center[0], sl.center[1], "*", ms=9, color="k")
        ax.set_xlim(va[0] - _step(va) / 2, va[-1] + _step(va) / 2)
        ax.set_ylim(vb[0] - _step(vb) / 2, vb[-1] + _step(vb) / 2)
        ax.set_xlabel(sl.labels[0], fontsize=8)
        ax.set_ylabel(sl.labels[1], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_title(f"{sl.title}: {sl.survivors} of {sl.points} complete {sl.cycles_asked} cycles",
                     fontsize=8.5)
        details.append(f"{sl.title} ±{sl.fraction:g} of the amplitudes, {sl.survivors} of {sl.points}")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in COLORS[::-1]]
    handles.append(plt.Line2D([], [], ls="", marker="*", ms=9, color="k"))
    fig.legend(handles, ["survived", "no fall, short of the cycles", "fell (kind in the cell)",
                         "not run (unprojected, in floor, moved)", "the orbit's state"], fontsize=7,
               loc="lower center", ncol=5, frameon=False)
    caption = (f"{CAPTION}, {robot_name}: the clock-free field from a grid of starts, two coordinates of "
               f"the orbit's state at {start_text(getattr(slices[0], 'knot', 0))} moved and put back on the "
               f"stance contacts, each cell coloured by whether it "
               f"completed {slices[0].cycles_asked} cycles (the cycles completed written in it); "
               + "; ".join(details))
    caption_title(fig, caption, width=int(11 * width))
    fig.tight_layout(rect=(0, 0.05, 1, 0.88))
    return save_figure(fig, out_dir, FIG_CORE_BASIN, caption)
