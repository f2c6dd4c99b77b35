"""The report's "Robustness" section: every robustness criterion as a sentence with its number,
and the basin map."""
from __future__ import annotations

from typing import Sequence

from pipeline.report.criteria import GROUP_ROBUSTNESS, Criterion
from pipeline.report.validation_files import format_number, format_threshold

BASIN_FIGURE = "basin_map.png"


def robustness_section(criteria: Sequence[Criterion], figure_names: set[str],
                       figures_dir: str = "figures") -> list[str]:
    """Lines of the section (a note when nothing was measured)."""
    rows = [c for c in criteria if c.group == GROUP_ROBUSTNESS]
    if not rows:
        return ["No robustness trials were run for this experiment."]
    lines = []
    for c in rows:
        verdict = ("met" if c.passed else "**not met**") if c.gating else (
            "met" if c.passed else "not met") + " (informational)"
        lines.append(f"- {c.description}: {format_number(c.value, c.unit)} against "
                     f"{format_threshold(c)} — {verdict}.")
    if BASIN_FIGURE in figure_names:
        lines += ["", f"See [{BASIN_FIGURE}]({figures_dir}/{BASIN_FIGURE}) for the basin slices."]
    return lines
