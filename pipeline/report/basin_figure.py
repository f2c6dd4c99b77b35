"""The basin-map figure: slices of the state through the orbit at a switch, each grid start coloured
by whether the controller survived it on the hybrid model, with the box of random starts drawn."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.sim.basin_map import STATE_NAMES, STATE_UNITS  # noqa: E402

FIG_BASIN = "basin_map.png"
CAPTION = ("Basin map — θ1 × θ̇1 and θ2 × θ̇2 slices through the reference start (post-impact, "
           "left → right switch), Pinocchio hybrid model: green survived, red fell")


def fig_basin_map(simulation_output, out_dir: Path) -> list[tuple[str, str]]:
    """One panel per ``BasinMap`` of ``simulation_output.robustness``; the ± box of the random
    starts dashed, the orbit's projection in grey, the reference start marked."""
    rb = getattr(simulation_output, "robustness", None) if simulation_output is not None else None
    maps = tuple(rb.basin_maps) if rb is not None else ()
    fig, axes = plt.subplots(1, max(1, len(maps)), figsize=(4.2 * max(1, len(maps)), 3.8), squeeze=False)
    details = []
    if not maps:
        axes[0, 0].text(0.5, 0.5, "no basin map measured", ha="center", va="center",
                        transform=axes[0, 0].transAxes)
        axes[0, 0].set_axis_off()
    cmap = ListedColormap(["#d9534f", "#5cb85c"])
    for ax, m in zip(axes[0], maps):
        a, b = (int(k) for k in m.axes)
        ax.pcolormesh(m.values_a, m.values_b, m.survived.T.astype(float), cmap=cmap, vmin=0, vmax=1,
                      shading="nearest")
        box = float(rb.plan["fraction"])
        half_a = box / m.fraction * (m.values_a[-1] - m.values_a[0]) / 2
        half_b = box / m.fraction * (m.values_b[-1] - m.values_b[0]) / 2
        ax.add_patch(plt.Rectangle((m.center[a] - half_a, m.center[b] - half_b), 2 * half_a, 2 * half_b,
                                   fill=False, ls="--", lw=1.2, ec="k",
                                   label=f"±{100 * box:g} % box of the random starts"))
        ax.plot(m.center[a], m.center[b], "k*", ms=9, label="reference start")
        ax.set_xlim(m.values_a[0], m.values_a[-1])
        ax.set_ylim(m.values_b[0], m.values_b[-1])
        ax.set_xlabel(f"{STATE_NAMES[a]} [{STATE_UNITS[a]}]")
        ax.set_ylabel(f"{STATE_NAMES[b]} [{STATE_UNITS[b]}]")
        share = 100 * float(np.mean(m.survived))
        ax.set_title(f"{m.title}: {share:.0f} % of {m.survived.size} survive {m.cycles} cycles",
                     fontsize=8.5)
        ax.legend(fontsize=7, loc="lower left")
        details.append(f"{m.title} {share:.0f} % survive")
    caption = CAPTION + (f" ({'; '.join(details)})" if details else "")
    caption_title(fig, caption)
    fig.tight_layout()
    return save_figure(fig, out_dir, FIG_BASIN, caption)
