"""``report.md`` and the key figures of a linear-map experiment, every sentence from the run's
numbers.

Key figures (``validation.json``'s ``"figures"``)::

    {"source": str, "target": str,
     "map": {"route": str, "K": [4], "T": [[4]×4], "eigenvalues": [[re, im]×4],
             "similarity_residual", "input_residual", "characteristic_polynomial_error",
             "condition_number"},
     "motion": {"period_s", "samples", "peak_input_n", "amplitudes": {state: amplitude}},
     "field": {"degree", "fit_rms_n", "n_pairs"},
     "model_check": {"max_abs_error", "max_relative_error", "cycles"},
     "runs": {"<controller>/<label>": {"body", "diverged", "reason", "cycles", "period_s",
              "orbit_rms_fraction", "final_distance", "initial_distance"}}}
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.linear.map_runs import LinearMapSimulation
from pipeline.linear.models import LinearModels
from pipeline.linear.regulated_motion import RegulatedMotion
from pipeline.mapping.linear_map import LinearMap
from pipeline.report.criteria import Criterion
from pipeline.report.markdown import failed_section, report_head
from pipeline.report.validation_files import atomic_write, format_number


def linear_map_key_figures(models: LinearModels, motion: RegulatedMotion, field: AttractorField,
                           m: LinearMap, sim: LinearMapSimulation) -> dict:
    amp = 0.5 * np.ptp(motion.x, axis=0)
    runs = {}
    for r in sim.runs:
        f = r.figures
        runs[f"{r.controller}/{r.label}"] = {
            "body": r.body, "diverged": bool(r.rollout.diverged), "reason": r.rollout.reason,
            "cycles": int(f.cycles), "period_s": f.period_s, "orbit_rms_fraction": f.orbit_rms_fraction,
            "final_distance": f.final_distance, "initial_distance": f.initial_distance}
    return {
        "source": models.source.name, "target": models.target.name,
        "map": {"route": m.route, "K": m.K.tolist(), "T": m.T.tolist(),
                "eigenvalues": [[float(e.real), float(e.imag)] for e in np.asarray(m.eigenvalues)],
                "similarity_residual": m.similarity_residual, "input_residual": m.input_residual,
                "characteristic_polynomial_error": m.characteristic_polynomial_error,
                "condition_number": m.condition_number},
        "motion": {"period_s": motion.period_s, "samples": motion.samples,
                   "peak_input_n": float(np.max(np.abs(motion.u))),
                   "amplitudes": {n: float(a) for n, a in zip(models.source.state_names, amp)}},
        "field": {"degree": int(field.degree), "fit_rms_n": float(field.fit_rms_nm), "n_pairs": int(field.n_pairs)},
        "model_check": dict(sim.model_check), "runs": runs}


def _eig(e: complex) -> str:
    e = complex(e)
    return f"{e.real:.4g}" if abs(e.imag) < 1e-12 else f"{e.real:.4g} {'+' if e.imag > 0 else '−'} {abs(e.imag):.4g}i"


def _run_line(name: str, r: dict) -> str:
    state = f"diverged ({r['reason']})" if r["diverged"] else "bounded"
    return (f"- {name} (`{r['body']}`): {state}, {r['cycles']} cycles, period "
            f"{format_number(r['period_s'], 's')}, steady orbit RMS {format_number(r['orbit_rms_fraction'])}, "
            f"distance to the orbit {format_number(r['initial_distance'])} at the start → "
            f"{format_number(r['final_distance'])} over the last period.")


def render_linear_map_report(experiment: str, created: str, criteria: Sequence[Criterion],
                             figure_list: Sequence[tuple[str, str]], figures: dict,
                             models: LinearModels, orbit_rms_max_fraction: float) -> str:
    criteria = list(criteria)
    mp, mo, runs = figures["map"], figures["motion"], figures["runs"]
    src, tgt = figures["source"], figures["target"]
    lines = report_head(f"Controller mapping report — {experiment}",
                        f"Experiment `{experiment}`, written {created}: the attractor controller of `{src}` "
                        f"carried to `{tgt}` by the linear eigenstructure map ξ = T x (thesis 3.2).",
                        criteria, figure_list)
    T = np.array(mp["T"])
    lines += ["## The map", "",
              f"- Source `{src}` open-loop eigenvalues: " + ", ".join(_eig(e) for e in models.source.eigenvalues)
              + " 1/s; target `{}`: ".format(tgt) + ", ".join(_eig(e) for e in models.target.eigenvalues) + " 1/s.",
              f"- Pole placement K = [{', '.join(f'{k:.5g}' for k in mp['K'])}] puts eig(A − B Kᵀ) on the "
              f"target's (characteristic-polynomial error {format_number(mp['characteristic_polynomial_error'])}).",
              f"- T by the {mp['route']} route; cond(T) = {format_number(mp['condition_number'])}; "
              f"max |T Ã − α T| = {format_number(mp['similarity_residual'])}, max |T B − β| = "
              f"{format_number(mp['input_residual'])}.", "", "T =", "", "```"]
    lines += ["  ".join(f"{v:+.5f}" for v in row) for row in T]
    lines += ["```", "",
              f"- On the linear models the target under the mapped controller stays the image of the "
              f"source: max |ξ − T x| = {format_number(figures['model_check']['max_abs_error'])} "
              f"({format_number(figures['model_check']['max_relative_error'])} of the orbit) over "
              f"{figures['model_check']['cycles']} periods.", "",
              "## Motions", "",
              f"- Source motion X_r (LQR-regulated, moved by the target pattern): period "
              f"{format_number(mo['period_s'], 's')}, {mo['samples']} samples, peak input "
              f"{format_number(mo['peak_input_n'], 'N')}; amplitudes "
              + ", ".join(f"{k} ±{v:.3g}" for k, v in mo["amplitudes"].items()) + ".",
              f"- Field: degree {figures['field']['degree']}, fit RMS {format_number(figures['field']['fit_rms_n'], 'N')} "
              f"over {figures['field']['n_pairs']} pairs.", ""]
    for key in sorted(runs, key=lambda k: ({"own": 0, "mapped": 1, "unchanged": 2}[k.split("/")[0]], k)):
        controller, label = key.split("/")
        who = {"own": "source, own controller", "mapped": "target, mapped controller",
               "unchanged": "target, source's controller unchanged (control)"}[controller]
        lines.append(_run_line(f"{who}, {label}", runs[key]))
    ref_mapped, ref_control = runs.get("mapped/reference"), runs.get("unchanged/reference")
    lines += ["", "## Thesis claims", ""]
    if ref_mapped and ref_control:
        same = (not ref_mapped["diverged"]) and ref_mapped["orbit_rms_fraction"] <= orbit_rms_max_fraction
        lines.append(f"- Sec. 3.2.2/3.2.3: the target moves as the image of the source's motion under the "
                     f"mapped controller — {'confirmed' if same else 'not confirmed'}: steady orbit RMS "
                     f"{format_number(ref_mapped['orbit_rms_fraction'])} of T·X_r's amplitude (at most "
                     f"{format_number(orbit_rms_max_fraction)} counts), period "
                     f"{format_number(ref_mapped['period_s'], 's')} against {format_number(mo['period_s'], 's')}.")
        lines.append("- Control: the source's controller used unchanged on the target "
                     + (f"diverges ({ref_control['reason']})" if ref_control["diverged"] else
                        f"runs {ref_control['cycles']} cycles at period {format_number(ref_control['period_s'], 's')}"
                        f" with steady orbit RMS {format_number(ref_control['orbit_rms_fraction'])} of T·X_r")
                     + ".")
        if models.target.kind == "cartpole" and models.source.kind == "cartpole":
            ratio = [abs(T[i, i]) for i in range(4)]
            lines.append("- Sec. 3.2.2 observation 2 (the Large pendulum's motion is the Small one's, "
                         "smaller): the diagonal of T is " + ", ".join(f"{r:.3f}" for r in ratio)
                         + ("; the motion is smaller in every coordinate" if max(ratio) < 1 else "") + ".")
    lines += ["", "## What did not reach its number", ""]
    lines += failed_section(criteria)
    return "\n".join(lines) + "\n"


def write_linear_map_report(path: Path, *args, **kwargs) -> Path:
    atomic_write(Path(path), render_linear_map_report(*args, **kwargs).encode())
    return Path(path)
