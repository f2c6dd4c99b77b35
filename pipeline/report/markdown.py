"""``report.md``: the human-readable report, every sentence built from the run's numbers.

Sections: title and experiment, summary line (PASS/FAIL with counts), validation table, figures
with captions, key numbers, baseline vs optimised, and what did not reach its number.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from pipeline.report.claims import ClaimVerdict
from pipeline.report.criteria import Criterion, all_gating_passed
from pipeline.report.figures import figures_for
from pipeline.report.robustness_markdown import robustness_section
from pipeline.report.validation_files import atomic_write, format_number, format_threshold

FIGURES_DIR = "figures"


def _num(value: Any, unit: str = "") -> str:
    return format_number(value, unit)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def summary_line(criteria: Sequence[Criterion]) -> str:
    """"**PASS** — 15/15 gating criteria met; informational: 4/12 met"."""
    gating = [c for c in criteria if c.gating]
    info = [c for c in criteria if not c.gating]
    verdict = "PASS" if all_gating_passed(criteria) else "FAIL"
    text = f"**{verdict}** — {sum(c.passed for c in gating)}/{len(gating)} gating criteria met"
    if info:
        text += f"; informational: {sum(c.passed for c in info)}/{len(info)} met"
    return text


def validation_table(criteria: Sequence[Criterion]) -> list[str]:
    """The Markdown table of every criterion."""
    lines = ["| group | criterion | value | threshold | result |", "|---|---|---|---|---|"]
    for c in criteria:
        result = ("pass" if c.passed else "**FAIL**") if c.gating else ("pass" if c.passed else "fail")
        if not c.gating:
            result += " (info)"
        lines.append(f"| {_cell(c.group)} | `{c.id}` — {_cell(c.description)} | "
                     f"{_cell(_num(c.value, c.unit))} | {_cell(format_threshold(c))} | {result} |")
    return lines


def key_numbers(figures: dict) -> list[str]:
    """Bullet lines of the key numbers (from ``validation_files.key_figures``)."""
    out = []
    opt = figures.get("optimiser") or {}
    out.append(f"- Robot `{figures.get('robot')}`, method `{figures.get('method')}`, "
               f"{figures.get('knots')} knots per cycle; human clip `{figures.get('source')}`.")
    line = f"- Optimiser: {opt.get('iterations')} iterations, " + \
        ("converged" if opt.get("converged") else "not converged")
    if _finite(opt.get("wall_time_s")):
        line += f", wall time {_num(opt['wall_time_s'], 's')}"
    if _finite(opt.get("final_cost")):
        line += f", final cost {_num(opt['final_cost'])}"
    if _finite(opt.get("final_constraint_violation")):
        line += f", final constraint violation {_num(opt['final_constraint_violation'])}"
    out.append(line + ".")
    for name, label in (("optimised", "Optimised motion"), ("baseline", "Unoptimised human data")):
        m = figures.get(name) or {}
        out.append(f"- {label}: EoM residual max {_num(m.get('eom_residual_max'), 'N·m')}, "
                   f"RMS {_num(m.get('eom_residual_rms'), 'N·m')}; max |τ| "
                   f"{_num(m.get('max_abs_torque_nm'), 'N·m')}; min normal force "
                   f"{_num(m.get('min_normal_force_n'), 'N')}; periodicity error "
                   f"{_num(m.get('periodicity_error'))}.")
    out.append(f"- Periods: human {_num(figures.get('human_period_s'), 's')}, "
               f"reference for the simulations {_num(figures.get('reference_period_s'), 's')}.")
    svd = figures.get("svd")
    if svd:
        out.append(f"- SVD: rank {svd.get('rank')} of {len(svd.get('singular_values') or [])} at "
                   f"energy threshold {_num(svd.get('energy_threshold'))}.")
    field = figures.get("field")
    if field:
        for name, f in field.items():
            out.append(f"- Field ({name}): degree {f.get('degree')}, fit RMS "
                       f"{_num(f.get('fit_rms_nm'), 'N·m')} over {f.get('n_pairs')} pairs.")
    for controller, runs in (figures.get("pybullet") or {}).items():
        if not runs:
            continue
        parts = []
        for label, r in runs.items():
            text = f"{label} {r.get('cycles')} cycles"
            if r.get("fell"):
                text += f" (fell at {_num(r.get('fall_time_s'), 's')})"
            if _finite(r.get("period_s")):
                text += f", period {_num(r.get('period_s'), 's')}"
            parts.append(text)
        out.append(f"- PyBullet, {controller} controller: " + "; ".join(parts) + ".")
    hybrid = figures.get("hybrid") or {}
    if hybrid:
        out.append("- Pinocchio hybrid check: " + "; ".join(
            f"{k} {r.get('cycles')} cycles" + (" (fell)" if r.get("fell") else "")
            for k, r in hybrid.items()) + ".")
    return out


def _ratio_text(a: Any, b: Any) -> str:
    if _finite(a) and _finite(b) and a > 0:
        return f", {_num(b / a)} times the optimised motion's"
    return ""


def baseline_paragraph(criteria: Sequence[Criterion], figures: dict) -> str:
    """The baseline-vs-optimised comparison; each sentence states measured values only."""
    opt, base = figures.get("optimised") or {}, figures.get("baseline") or {}
    sentences = []
    a, b = opt.get("eom_residual_max"), base.get("eom_residual_max")
    if a is not None or b is not None:
        sentences.append(f"The equation-of-motion residual is {_num(a, 'N·m')} for the optimised motion "
                         f"and {_num(b, 'N·m')} for the unoptimised human data{_ratio_text(a, b)}.")
    ta, tb = opt.get("max_abs_torque_nm"), base.get("max_abs_torque_nm")
    if ta is not None or tb is not None:
        sentences.append(f"Max |τ| is {_num(ta, 'N·m')} optimised against {_num(tb, 'N·m')} unoptimised.")
    fa, fb = opt.get("min_normal_force_n"), base.get("min_normal_force_n")
    if fa is not None or fb is not None:
        sentences.append(f"The minimum floor normal force is {_num(fa, 'N')} optimised against "
                         f"{_num(fb, 'N')} unoptimised.")
    pyb = figures.get("pybullet") or {}
    for controller, runs in (("optimised", pyb.get("optimised") or {}), ("baseline", pyb.get("baseline") or {})):
        if not runs:
            continue
        ref = runs.get("reference") or next(iter(runs.values()))
        name = "optimised" if controller == "optimised" else "unoptimised-human-data"
        text = f"In PyBullet the {name} controller completed {ref.get('cycles')} cycles from the reference start"
        if ref.get("fell"):
            text += f" and fell at {_num(ref.get('fall_time_s'), 's')}"
            if ref.get("fall_reason"):
                text += f" ({ref.get('fall_reason')})"
        else:
            text += f" in {_num(ref.get('duration_s'), 's')} without falling"
        if _finite(ref.get("orbit_rms_fraction")):
            text += f", steady orbit RMS {_num(ref.get('orbit_rms_fraction'))} of the amplitude"
        sentences.append(text + ".")
        others = [r for k, r in runs.items() if k != "reference"]
        if others:
            need = next((c.threshold for c in criteria
                         if c.id.endswith("pybullet.reference_cycles")), None)
            if _finite(need):
                n = sum(1 for r in others if (r.get("cycles") or 0) >= need)
                sentences.append(f"{n} of its {len(others)} perturbed starts completed ≥ {_num(need)} cycles.")
    return " ".join(sentences) if sentences else "No baseline figures are available."


def failed_section(criteria: Sequence[Criterion], figure_names: set[str]) -> list[str]:
    """Lines listing every failed criterion (gating first) with the figures that show it."""
    failed = sorted((c for c in criteria if not c.passed), key=lambda c: (not c.gating, criteria.index(c)))
    if not failed:
        return ["Every criterion reached its number."]
    out = []
    for c in failed:
        kind = "gating" if c.gating else "informational"
        line = (f"- `{c.id}` ({c.group}, {kind}): {_num(c.value, c.unit)}, required "
                f"{format_threshold(c)} — {c.description}.")
        figs = [f for f in figures_for(c.id) if f in figure_names]
        if figs:
            line += " See " + ", ".join(f"[{f}]({FIGURES_DIR}/{f})" for f in figs) + "."
        out.append(line)
    return out


def claims_section(verdicts: Sequence[ClaimVerdict]) -> list[str]:
    """The thesis-claims table: claim, our figure, confirmed or not."""
    if not verdicts:
        return ["No thesis claim concerns this robot."]
    lines = ["| thesis fig. | claim | our numbers | confirmed |", "|---|---|---|---|"]
    for v in verdicts:
        lines.append(f"| {v.figure} | {_cell(v.claim)} | {_cell(v.measured)} | {'yes' if v.confirmed else 'no'} |")
    lines += ["", "Claims comparing Small with Large (heavy head), figs. 5.8–5.9, are judged across "
                  "experiments by `benchmarks/thesis_claims.py`."]
    return lines


def report_head(title: str, intro: str, criteria: Sequence[Criterion],
                figure_list: Sequence[tuple[str, str]]) -> list[str]:
    """Title, one intro paragraph, the PASS/FAIL line, the validation table and the figures with
    their captions: how every report opens."""
    lines = [f"# {title}", "", intro, "", summary_line(criteria), "", "## Validation", ""]
    lines += validation_table(criteria)
    lines += ["", "## Figures", ""]
    for name, caption in figure_list:
        lines += [f"![{caption}]({FIGURES_DIR}/{name})", "", f"*{caption}*", ""]
    return lines


def render_report(experiment: str, created: str, criteria: Sequence[Criterion],
                  figure_list: Sequence[tuple[str, str]], figures: dict,
                  claims: Sequence[ClaimVerdict] = ()) -> str:
    """The whole ``report.md`` text."""
    criteria = list(criteria)
    lines = report_head(f"Motion conversion report — {experiment}",
                        f"Experiment `{experiment}`, written {created}.", criteria, figure_list)
    lines += ["## Key numbers", ""] + key_numbers(figures)
    lines += ["", "## Baseline vs optimised", "", baseline_paragraph(criteria, figures)]
    lines += ["", "## Robustness", ""] + robustness_section(criteria, {n for n, _ in figure_list},
                                                           FIGURES_DIR)
    lines += ["", "## Thesis claims", ""] + claims_section(claims)
    lines += ["", "## What did not reach its number", ""]
    lines += failed_section(criteria, {n for n, _ in figure_list})
    return "\n".join(lines) + "\n"


def write_report(path: Path, experiment: str, created: str, criteria: Sequence[Criterion],
                 figure_list: Sequence[tuple[str, str]], figures: dict,
                 claims: Sequence[ClaimVerdict] = ()) -> Path:
    """Write ``report.md``; returns the path."""
    atomic_write(Path(path), render_report(experiment, created, criteria, figure_list, figures,
                                           claims).encode())
    return Path(path)
