"""Fig. 5.5 on the core: the clock-free field built on the unoptimised baseline against the one
built on the optimised motion, in PyBullet (``stages.baseline_field``, ``stages.validate_field``).

One panel per run — the optimised motion's field from its first knot, then the baseline's field
from each of its starts — showing the first orbit axis (``orbit_figure.orbit_axes``: the tap
dancer's tilt θ1) over the run, with the fall marked.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.report.figures import caption_title, save_figure  # noqa: E402
from pipeline.report.orbit_figure import orbit_axes  # noqa: E402
from pipeline.robots.multibody import Multibody  # noqa: E402

FIG_BASELINE = "fig5_5_baseline_field.png"


def fig_baseline_field(baseline: Any, validation: Any, robot: Multibody, out_dir: Path) -> list[tuple[str, str]]:
    """The figure (module docstring); [] without both artefacts."""
    if baseline is None or validation is None or not baseline.runs:
        return []
    (label, index), _, _ = orbit_axes(robot)
    panels = [("the optimised motion's field, from its first knot", validation.runs["field"][0], "C3")]
    panels += [(f"the baseline's field, from the {r.label}", r, "k") for r in baseline.runs]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 1.9 * len(panels) + 0.9), sharex=True, squeeze=False)
    for ax, (title, r, color) in zip(axes[:, 0], panels):
        t, q = np.asarray(r.run.t_s, float), np.asarray(r.run.q, float)
        ax.plot(t, q[:, index], color=color, lw=0.8)
        if r.run.fell:
            ax.axvline(r.run.fall_time_s, color="C1", ls="--", lw=1.1, label=f"fall at {r.run.fall_time_s:.2f} s")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_title(f"{title}: {r.cycles} cycles", fontsize=8)
        ax.set_ylabel(label, fontsize=7)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("time [s]", fontsize=8)
    caption = (f"Fig. 5.5 — PyBullet, {robot.name}: the clock-free field built on the unoptimised human data "
               f"(j {baseline.horizon}, σ {baseline.blend_width:g}, ε {baseline.input_ridge:g}; the data's EoM "
               f"residual {baseline.eom_residual_max_nm:.3g} N·m, linearisation defect {baseline.defect_max:.3g} "
               f"against the optimised motion's {baseline.optimised_defect_max:.3g}) against the one built on the "
               f"optimised motion, {label.split(' [')[0]} over each run")
    caption_title(fig, caption)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return save_figure(fig, out_dir, FIG_BASELINE, caption)
