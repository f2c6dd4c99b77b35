"""``report.md`` and the key figures of a nonlinear-map experiment.

Key figures (``validation.json``'s ``"figures"``)::

    {"source": str, "target": str,
     "map": {"degree", "points", "iterations", "stop_reason", "solved", "wall_time_s",
             "identity_residual_rms", "residual_rms", "residual_drift_rms", "residual_input_rms",
             "held_out_drift_rms", "held_out_input_rms", "round_trip_max", "round_trip_rms",
             "inverse_degree"},
     "reference_period_s": number,
     "runs": {"<controller>/<label>": {"robot", "cycles", "fell", "fall_reason", "period_s",
              "orbit_rms_fraction"}}}
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from pipeline.mapping.structure_map_output import StructureMapOutput
from pipeline.mapping.structure_runs import StructureMapSimulation
from pipeline.report.criteria import Criterion
from pipeline.report.markdown import failed_section, report_head
from pipeline.report.validation_files import atomic_write, format_number


def structure_map_key_figures(out: StructureMapOutput, sim: StructureMapSimulation) -> dict:
    m = out.map
    runs = {}
    for controller, rs, robot in (("own", sim.own, sim.source), ("mapped", sim.mapped, sim.target),
                                  ("unchanged", sim.unchanged, sim.target)):
        for r in rs:
            runs[f"{controller}/{r.label}"] = {"robot": robot, "cycles": int(r.cycles), "fell": bool(r.fell),
                                               "fall_reason": r.fall_reason, "period_s": r.period_s,
                                               "orbit_rms_fraction": r.orbit_rms_fraction}
    return {"source": out.source, "target": out.target,
            "map": {"degree": m.settings.degree, "points": int(len(m.points)), "iterations": int(m.iterations),
                    "stop_reason": m.stop_reason, "solved": bool(m.solved), "wall_time_s": out.wall_time_s,
                    "identity_residual_rms": float(m.history[0]), "residual_rms": float(m.history[-1]),
                    "residual_drift_rms": m.residual_drift_rms, "residual_input_rms": m.residual_input_rms,
                    "held_out_drift_rms": m.held_out_drift_rms, "held_out_input_rms": m.held_out_input_rms,
                    "round_trip_max": m.round_trip_max, "round_trip_rms": m.round_trip_rms,
                    "inverse_degree": m.settings.inverse_degree, "per_stance": bool(m.settings.per_stance),
                    "match_impacts": bool(m.settings.match_impacts),
                    "impact_residual_rms": m.impact_residual_rms, "guard_residual_max": m.guard_residual_max,
                    "identity_impact_residual_rms": m.identity_impact_residual_rms},
            "reference_period_s": sim.reference_period_s, "runs": runs}


def _run_text(r: dict) -> str:
    end = f"fell ({r['fall_reason']})" if r["fell"] else "no fall"
    return (f"{r['cycles']} cycles, {end}, period {format_number(r['period_s'], 's')}, steady orbit RMS "
            f"{format_number(r['orbit_rms_fraction'])}")


def render_structure_map_report(experiment: str, created: str, criteria: Sequence[Criterion],
                                figure_list: Sequence[tuple[str, str]], figures: dict,
                                claim_period_tolerance: float) -> str:
    criteria = list(criteria)
    mp, runs = figures["map"], figures["runs"]
    src, tgt = figures["source"], figures["target"]
    lines = report_head(f"Controller mapping report — {experiment}",
                        f"Experiment `{experiment}`, written {created}: the attractor controller of `{src}` "
                        f"carried to `{tgt}` by the nonlinear structure-matching map ξ = T(x) (thesis 3.3).",
                        criteria, figure_list)
    lines += ["## The map", "",
              f"- T(x) = Θ_T φ(x), degree {mp['degree']}, solved by Levenberg–Marquardt at {mp['points']} "
              f"representative points near `{src}`'s orbit: {mp['iterations']} iterations in "
              f"{format_number(mp['wall_time_s'], 's')} ({mp['stop_reason']}).",
              f"- Scaled residual RMS of eqs. 3.30–3.31 (fraction of the reference's ẋ amplitude): "
              f"{format_number(mp['identity_residual_rms'])} for T = identity → {format_number(mp['residual_rms'])} "
              f"(3.30: {format_number(mp['residual_drift_rms'])}, 3.31: {format_number(mp['residual_input_rms'])}).",
              f"- Off the points (held out): 3.30 {format_number(mp['held_out_drift_rms'])}, 3.31 "
              f"{format_number(mp['held_out_input_rms'])} — the map holds near the orbit only, as the thesis says.",
              f"- T⁻¹: a degree-{mp['inverse_degree']} polynomial fitted afterwards; round trip "
              f"|T⁻¹(T(x)) − x| / amplitude: max {format_number(mp['round_trip_max'])}, RMS "
              f"{format_number(mp['round_trip_rms'])} at the held-out points.",
              f"- The hybrid part, not in eqs. 3.30–3.31 ({'matched by extra rows' if mp['match_impacts'] else 'not matched'}; "
              f"{'one map per stance' if mp['per_stance'] else 'one map for both stances'}): at the pre-impact states "
              f"|T(Δ_S(x⁻)) − Δ_L(T(x⁻))| / amplitude RMS {format_number(mp['impact_residual_rms'])} (identity map "
              f"{format_number(mp['identity_impact_residual_rms'])}), and T moves the guard θ1 = 0 by up to "
              f"{format_number(mp['guard_residual_max'])} of θ1's amplitude.", "",
              "## Runs (PyBullet)", ""]
    names = {"own": f"`{src}`, own controller", "mapped": f"`{tgt}`, mapped controller μ = h(T⁻¹(ξ))",
             "unchanged": f"`{tgt}`, `{src}`'s controller unchanged"}
    for key in sorted(runs, key=lambda k: ({"own": 0, "mapped": 1, "unchanged": 2}[k.split("/")[0]], k)):
        controller, label = key.split("/")
        lines.append(f"- {names[controller]}, {label}: {_run_text(runs[key])}.")
    own, mapped, unchanged = runs.get("own/reference"), runs.get("mapped/reference"), runs.get("unchanged/reference")
    lines += ["", "## Thesis claims", ""]
    if own and mapped and unchanged:
        p0 = own["period_s"]

        def rel(r):
            return abs(r["period_s"] / p0 - 1.0) if np.isfinite(r["period_s"]) and np.isfinite(p0) else float("nan")

        em, eu = rel(mapped), rel(unchanged)
        confirmed = (np.isfinite(em) and em <= claim_period_tolerance and not mapped["fell"]
                     and (not np.isfinite(eu) or eu > em))
        lines.append(f"- Sec. 3.3.2: with the mapped controller `{tgt}` steps at nearly `{src}`'s period, "
                     f"with `{src}`'s controller unchanged the period differs — "
                     f"{'confirmed' if confirmed else 'not confirmed'}: `{src}` {format_number(p0, 's')}, "
                     f"`{tgt}` mapped {format_number(mapped['period_s'], 's')} ({format_number(em)} off), "
                     f"unchanged {format_number(unchanged['period_s'], 's')} ({format_number(eu)} off"
                     + (", and it fell" if unchanged["fell"] else "") + f"); 'nearly' taken as within "
                     f"{format_number(claim_period_tolerance)}.")
        other = runs.get("unchanged/source-start")
        line = (f"- Sec. 3.3.2: `{src}`'s controller used unchanged on `{tgt}` was stable in the thesis — "
                + ("confirmed" if not unchanged["fell"] else "not confirmed: it fell") + f" (from T(x0): {_run_text(unchanged)}")
        if other:
            line += f"; from `{src}`'s own start: {_run_text(other)}"
        lines.append(line + ").")
    lines += ["", "## What did not reach its number", ""]
    lines += failed_section(criteria)
    return "\n".join(lines) + "\n"


def write_structure_map_report(path: Path, *args, **kwargs) -> Path:
    atomic_write(Path(path), render_structure_map_report(*args, **kwargs).encode())
    return Path(path)
