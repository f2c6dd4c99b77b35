"""A recorded walk's ``report.md`` and the ``"figures"`` object of its ``validation.json``.

The report opens as every report does (``markdown.report_head``: verdict, criteria table,
figures with captions), then the key figures (optimiser, equations of motion, forces, torques,
tracking, the PyBullet yardstick) and what did not reach its number; every sentence is built
from the run's numbers.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pipeline.contact.schedule import ContactSchedule
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.reduce.basis import MotionBasis
from pipeline.report.claims import ClaimVerdict
from pipeline.report.criteria import Criterion
from pipeline.report.markdown import FIGURES_DIR, claims_section, report_head
from pipeline.report.validation_files import (atomic_write, format_number, format_threshold, json_value,
                                              wall_time_s)
from pipeline.robots.multibody import load_multibody


def _last(history: dict, key: str) -> float:
    v = np.asarray(history.get(key, []) if isinstance(history, dict) else [], dtype=float).reshape(-1)
    return float(v[-1]) if v.size else float("nan")


def _value(criteria: Sequence[Criterion], cid: str) -> Any:
    return next((c.value for c in criteria if c.id == cid), None)


def recorded_walk_key_figures(cycle: RecordedCycle | None, basis: MotionBasis | None,
                              schedule: ContactSchedule, optimise_output: OptimiseOutput,
                              tracking_output: Any, criteria: Sequence[Criterion],
                              optimise_seconds: float | None = None, validation: Any = None) -> dict:
    """The key numbers (JSON-safe): robot, method, stride, optimiser, the recomputed motion figures
    of the criteria, per-motor peak torques, tracking RMS per joint [deg], the field's and the
    yardstick's runs in PyBullet."""
    tr = optimise_output.optimised
    robot = load_multibody(tr.robot)
    u = np.asarray(tr.motor_torque_nm, dtype=float)
    forces = np.asarray(tr.contact_forces_n, dtype=float)
    active = forces[:, :, 1] > 0.0
    sticking = active & (np.abs(forces[:, :, 0]) > 0.0)
    ratio = float(np.max(np.abs(forces[:, :, 0])[sticking] / forces[:, :, 1][sticking])) if sticking.any() else 0.0
    figures: dict[str, Any] = {
        "robot": tr.robot, "method": tr.method,
        "source": Path(cycle.source).name if cycle is not None else None,
        "period_s": tr.period_s, "human_period_s": cycle.human_period_s if cycle is not None else None,
        "travel_m": tr.travel_m, "knots": int(len(tr.t_s)),
        "modes": [{"name": m.name, "duration_s": float(d), "contacts": list(m.contacts), "kinds": list(m.kinds)}
                  for m, d in zip(schedule.modes, schedule.durations_s)],
        "optimiser": {"iterations": int(tr.iterations), "converged": bool(tr.converged),
                      "wall_time_s": (float(optimise_seconds) if optimise_seconds is not None
                                      else wall_time_s(tr.history)),
                      "final_cost": _last(tr.history, "cost"),
                      "final_constraint_violation": _last(tr.history, "constraint_violation")},
        "optimised": {
            "eom_residual_max": _value(criteria, "motion.eom_residual_max"),
            "eom_residual_base": _value(criteria, "motion.eom_residual_base"),
            "periodicity_error": _value(criteria, "motion.periodicity"),
            "min_normal_force_n": _value(criteria, "motion.min_normal_force"),
            "max_friction_ratio": ratio,
            "min_normal_force_bound_n": tr.min_normal_force_n, "friction_mu": tr.friction_mu,
            "max_abs_torque_nm": {m.joint: float(np.abs(u[:, i]).max()) for i, m in enumerate(robot.description.motors)},
            "torque_limit_nm": {m.joint: m.torque_limit_nm for m in robot.description.motors},
        },
        "baseline": {"eom_residual_max": optimise_output.baseline.checks.get("eom_residual_max")
                     if isinstance(optimise_output.baseline.checks, dict) else None},
        "tracking_rms_deg": {c.id.split(".", 2)[2]: c.value for c in criteria if c.id.startswith("tracking.rms.")},
        "svd": None if basis is None else {"rank": int(basis.rank), "energy_threshold": basis.energy_threshold,
                                            "singular_values": basis.singular_values},
        "yardstick": None,
        "field": None,
    }
    if tracking_output is not None:
        r = tracking_output.result
        perturbed = tuple(getattr(tracking_output, "perturbed", ()) or ())
        figures["yardstick"] = {
            "cycles": int(r.cycles), "cycles_asked": int(tracking_output.cycles_asked),
            "fell": bool(r.run.fell), "fall_time_s": r.run.fall_time_s, "fall_reason": r.run.fall_reason,
            "kp_nm_per_rad": tracking_output.kp_nm_per_rad, "kd_nm_s_per_rad": tracking_output.kd_nm_s_per_rad,
            "motor_gains": tracking_output.motor_gains,
            "motor_rms_max_rad": float(np.max(r.motor_rms_rad)) if len(r.motor_rms_rad) else None,
            "perturbed_cycles": [int(p.result.cycles) for p in perturbed],
            "seed": getattr(tracking_output, "perturbation_seed", None)}
    if validation is not None:
        figures["field"] = {
            controller: {"reference_cycles": int(runs[0].cycles), "reference_fell": bool(runs[0].run.fell),
                         "reference_speed_ratio": float(runs[0].speed_ratio),
                         "perturbed_cycles": [int(r.cycles) for r in runs[1:]]}
            for controller, runs in validation.runs.items()}
        figures["field"].update(cycles_asked=int(validation.cycles_asked), seed=int(validation.perturbation_seed),
                                fraction=float(validation.perturbation_fraction),
                                selection=list(getattr(validation, "selection", ()) or ()),
                                chosen=int(getattr(validation, "chosen", 0)))
    gating = [c for c in criteria if c.gating]
    info = [c for c in criteria if not c.gating]
    figures["criteria"] = {"gating": len(gating), "gating_passed": sum(c.passed for c in gating),
                           "informational": len(info), "informational_passed": sum(c.passed for c in info)}
    return json_value(figures)


def _abs(value: Any) -> Any:
    return abs(value) if isinstance(value, (int, float)) else value


def _n(value: Any, unit: str = "") -> str:
    return format_number(value, unit)


def _fine(value: Any, unit: str = "") -> str:
    """A figure that sits on its bound, with the digits that show how far off it is."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return f"{value:.12g}" + (f" {unit}" if unit else "")
    return _n(value, unit)


def key_figures_lines(figures: dict) -> list[str]:
    """Bullet lines of the key figures."""
    opt, m = figures.get("optimiser") or {}, figures.get("optimised") or {}
    clip = figures.get("clip") or {}
    source = (f"stride of `{figures.get('source')}`: {_n(figures.get('human_period_s'), 's')} → "
              f"{_n(figures.get('period_s'), 's')} on the robot" if figures.get("source") is not None
              else f"clip `{clip.get('source')}` (stance agreement {_n(clip.get('stance_agreement'))}): "
              f"{_n(clip.get('period_s'), 's')} → {_n(figures.get('period_s'), 's')} on the robot" if clip
              else f"cycle {_n(figures.get('period_s'), 's')}")
    out = [f"- Robot `{figures.get('robot')}`, method `{figures.get('method')}`, {figures.get('knots')} "
           f"knots; {source}, {_n(_abs(figures.get('travel_m')), 'm')} "
           f"{'backward' if (figures.get('travel_m') or 0.0) < 0 else 'forward'} per cycle.",
           "- Modes: " + "; ".join(f"{md['name']} {_n(md['duration_s'], 's')}" for md in figures.get("modes") or [])
           + "."]
    line = f"- Optimiser: {opt.get('iterations')} iterations, " + ("converged" if opt.get("converged") else
                                                                   "**not converged**")
    for key, label, unit in (("wall_time_s", "wall time", "s"), ("final_cost", "final cost", ""),
                             ("final_constraint_violation", "final constraint violation", "")):
        v = opt.get(key)
        if isinstance(v, (int, float)) and math.isfinite(v):
            line += f", {label} {_n(v, unit)}"
    out.append(line + ".")
    out.append(f"- Equations of motion: residual {_n(m.get('eom_residual_max'), 'N·m')} (base rows "
               f"{_n(m.get('eom_residual_base'), 'N·m')}); the unoptimised retargeting's "
               f"{_n((figures.get('baseline') or {}).get('eom_residual_max'), 'N·m')}. Periodicity "
               f"{_n(m.get('periodicity_error'))}.")
    out.append(f"- Floor forces: min λn {_fine(m.get('min_normal_force_n'), 'N')} (f_min "
               f"{_n(m.get('min_normal_force_bound_n'), 'N')}), friction ratio max "
               f"{_fine(m.get('max_friction_ratio'))} (μ {_n(m.get('friction_mu'))}).")
    torques, limits = m.get("max_abs_torque_nm") or {}, m.get("torque_limit_nm") or {}
    out.append("- Max |τ| per motor: " + ", ".join(
        f"{k} {_n(v, 'N·m')} of {_n(limits.get(k), 'N·m')}" for k, v in torques.items()) + ".")
    rms = figures.get("tracking_rms_deg") or {}
    if rms:
        out.append("- Tracking RMS against the human: " + ", ".join(f"{k} {_n(v, 'deg')}" for k, v in rms.items()) + ".")
    f = figures.get("field")
    if f:
        names = {"field": "the clock-free field", "clocked": "its pieces on a clock"}
        parts = [f"{names.get(c, c)} {v['reference_cycles']} cycles"
                 + (" (fell)" if v["reference_fell"] else "") + f", perturbed {', '.join(map(str, v['perturbed_cycles']))}"
                 for c, v in f.items() if isinstance(v, dict)]
        out.append(f"- PyBullet, {f['cycles_asked']} periods from the reference start and from random starts "
                   f"(seed {f['seed']}, ±{f['fraction']:g} of the amplitudes): " + "; ".join(parts) + ".")
        if f.get("selection"):
            def name(r):
                return (f"j {r['j']}, " if "j" in r else "") + f"σ {r['blend_width']:g} / ε {r['input_ridge']:g}"
            rows = ", ".join(f"{name(r)}: {r['kept']}" for r in f["selection"])
            pick = f["selection"][f["chosen"]]
            out.append(f"- The field chosen among {len(f['selection'])} candidates on starts of its own "
                       f"(runs keeping the gait — no fall, at most one cycle short of the selection "
                       f"periods — of {len(pick['cycles'])}: {rows}): {name(pick)}.")
    else:
        out.append("- Clock-free field in PyBullet: not run.")
    y = figures.get("yardstick")
    if y:
        own = "".join(f", {k} {v[0]:g} / {v[1]:g}" for k, v in (y.get("motor_gains") or {}).items())
        text = (f"- PyBullet tracking yardstick (kp {y['kp_nm_per_rad']:g} N·m/rad, kd {y['kd_nm_s_per_rad']:g} "
                f"N·m·s/rad{own}): **{y['cycles']} phase-clock cycles in {y['cycles_asked']} periods**, "
                + (f"fell at {_n(y.get('fall_time_s'), 's')} ({y.get('fall_reason')})" if y.get("fell") else "no fall"))
        if y.get("motor_rms_max_rad") is not None:
            text += f"; motor RMS error ≤ {_n(1e3 * y['motor_rms_max_rad'], 'mrad')} per cycle"
        if y.get("perturbed_cycles"):
            text += f"; perturbed starts (seed {y.get('seed')}): {', '.join(map(str, y['perturbed_cycles']))} cycles"
        out.append(text + ".")
    else:
        out.append("- PyBullet tracking yardstick: not run.")
    return out


def failed_lines(criteria: Sequence[Criterion]) -> list[str]:
    failed = sorted((c for c in criteria if not c.passed), key=lambda c: (not c.gating, criteria.index(c)))
    if not failed:
        return ["Every criterion reached its number."]
    return [f"- `{c.id}` ({c.group}, {'gating' if c.gating else 'informational'}): {_n(c.value, c.unit)}, "
            f"required {format_threshold(c)} — {c.description}." for c in failed]


def render_recorded_walk_report(experiment: str, created: str, criteria: Sequence[Criterion],
                                figure_list: Sequence[tuple[str, str]], figures: dict,
                                claims: Sequence[ClaimVerdict] | None = None) -> str:
    """The whole ``report.md`` text; ``claims``: the thesis' claims a clip's motion is judged on
    (None: no section)."""
    criteria = list(criteria)
    if figures.get("source") is not None:
        title, intro = f"Recorded walk report — {experiment}", (
            f"Experiment `{experiment}`, written {created}: a recorded stride converted to the legged "
            f"robot `{figures.get('robot')}` on its gait schedule; every figure of the table is "
            f"recomputed from the artefacts against the robot's description. The recording "
            f"`run.rrd` shows the human's landmarks, the optimised robot and its PyBullet run side by side.")
    else:                       # a clip's motion on the core (``recorded_walk_part.CLIP_PART``)
        title, intro = f"Core report — {experiment}", (
            f"Experiment `{experiment}`, written {created}: a clip's motion converted to the legged robot "
            f"`{figures.get('robot')}` on its contact schedule, entirely on the core; every figure of the "
            f"table is recomputed from the artefacts against the robot's description. The recording "
            f"`run.rrd` shows the optimised robot and its PyBullet run side by side.")
    lines = report_head(title, intro, criteria, figure_list)
    lines += ["## Key figures", ""] + key_figures_lines(figures)
    if claims is not None:
        lines += ["", "## Thesis claims", ""] + claims_section(claims)
    lines += ["", "## What did not reach its number", ""] + failed_lines(criteria)
    return "\n".join(lines) + "\n"


def write_recorded_walk_report(path: Path, experiment: str, created: str, criteria: Sequence[Criterion],
                               figure_list: Sequence[tuple[str, str]], figures: dict,
                               claims: Sequence[ClaimVerdict] | None = None) -> Path:
    """Write ``report.md``; returns the path."""
    atomic_write(Path(path), render_recorded_walk_report(experiment, created, criteria, figure_list,
                                                         figures, claims).encode())
    return Path(path)


__all__ = ["FIGURES_DIR", "recorded_walk_key_figures", "render_recorded_walk_report", "write_recorded_walk_report"]
