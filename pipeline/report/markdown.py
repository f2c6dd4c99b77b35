"""The sections every ``report.md`` is built from, each sentence from the run's numbers: the
opening (``report_head``: title, intro, PASS/FAIL summary line, validation table, figures with
captions), the thesis claims and what did not reach its number.
"""
from __future__ import annotations

from typing import Any, Sequence

from pipeline.report.claims import ClaimVerdict
from pipeline.report.criteria import Criterion, all_gating_passed
from pipeline.report.validation_files import format_number, format_threshold

FIGURES_DIR = "figures"


def _num(value: Any, unit: str = "") -> str:
    return format_number(value, unit)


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


def failed_section(criteria: Sequence[Criterion]) -> list[str]:
    """Lines listing every failed criterion, gating first."""
    failed = sorted((c for c in criteria if not c.passed), key=lambda c: (not c.gating, criteria.index(c)))
    if not failed:
        return ["Every criterion reached its number."]
    out = []
    for c in failed:
        kind = "gating" if c.gating else "informational"
        out.append(f"- `{c.id}` ({c.group}, {kind}): {_num(c.value, c.unit)}, required "
                   f"{format_threshold(c)} — {c.description}.")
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
