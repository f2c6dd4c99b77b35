"""The thesis' claims (figs. 5.1, 5.8, 5.9) across methods and robots, judged from our numbers.

For each method (sqp, thesis-ch4, thesis-ch5, thesis-ch6) it runs, through the pipeline and its
cache, the experiments `tapdance-small[-thesis-chN]` and `tapdance-large-heavy[-thesis-chN]`,
measures each optimised motion (`pipeline.report.claims.motion_figures`) and judges the claims;
with `--with-simulation` it runs them end to end and adds which motions hold in PyBullet.
Then the same side by side on the 7-link biped (every thesis method runs on the core's sampled
problem, but ch. 4's map of the periodic human state refuses a schedule that travels): sqp, thesis-ch5 and thesis-ch6 on `biped-walk[-…]`
and `biped-moonwalk[-…]`, each motion's figures as the report checks them, and with
`--with-simulation` the clock-free field's PyBullet cycles. Writes `reports/benchmarks/claims.md`
and prints it.

    .venv/bin/python benchmarks/thesis_claims.py [--with-simulation]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pipeline.engine.runner import reports_root, run
from pipeline.experiment import load_experiment
from pipeline.report.claims import compare_small_and_large, motion_figures, single_robot_claims

METHODS = ("sqp", "thesis-ch4", "thesis-ch5", "thesis-ch6")
BIPED_METHODS = ("sqp", "thesis-ch5", "thesis-ch6")
BIPED_EXPERIMENTS = ("biped-walk", "biped-moonwalk")


def experiment(robot: str, method: str) -> str:
    return f"tapdance-{robot}" + ("" if method == "sqp" else f"-{method}")


def pybullet_summary(result) -> str:
    """The clock-free field's PyBullet runs (``validate_field``): from the first knot and from the
    experiment's random starts."""
    v = result.output("validate_field")
    runs = v.runs["field"]
    ref = runs[0]
    survived = sum(1 for r in runs[1:] if not r.run.fell and r.cycles >= 30)
    return (f"{ref.cycles} cycles from the first knot{' (fell)' if ref.run.fell else ''}, "
            f"{survived}/{max(len(runs) - 1, v.perturbation_requested)} perturbed starts ≥ 30 cycles, "
            f"pace {ref.speed_ratio:.2f} of the motion's")


def biped_rows(with_simulation: bool) -> list[str]:
    """The biped's table: per experiment and method, the optimised motion's figures (its checks)
    and, with the simulation, the field's PyBullet runs (``validate_field``)."""
    rows = ["| experiment | method | converged (iterations) | EoM residual N·m | periodicity | hold drift m "
            "(y_m for the moonwalk) | min λn N | max \\|τ\\| N·m | tracking RMS ° (mean) | PyBullet field |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for base in BIPED_EXPERIMENTS:
        for method in BIPED_METHODS:
            name = base + ("" if method == "sqp" else f"-{method}")
            result = run(load_experiment(name), until=None if with_simulation else "optimise")
            traj = result.output("optimise").optimised
            c = traj.checks
            sim = "not run"
            if with_simulation:
                v = result.output("validate_field")
                runs = v.runs["field"]
                sim = (f"{runs[0].cycles} cycles from the first knot; perturbed "
                       f"{[r.cycles for r in runs[1:]]} of {max(len(runs) - 1, v.perturbation_requested)}")
            rows.append(f"| {base} | {method} | {'yes' if traj.converged else 'no'} ({traj.iterations}) | "
                        f"{c['eom_residual_max']:.2g} | {c['periodicity_error']:.2g} | "
                        f"{c['stance_foot_drift_m']:.2g} | {c['min_normal_force_n']:.3g} | "
                        f"{c['max_abs_torque_nm']:.3g} | {np.degrees(np.mean(c['tracking_rms_rad'])):.1f} | {sim} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--with-simulation", action="store_true",
                    help="run every experiment end to end (the field, its PyBullet validation, report) too")
    args = ap.parse_args()
    until = None if args.with_simulation else "optimise"
    lines = ["# Thesis claims against our numbers", "",
             "Every verdict below is computed from the figures beside it "
             "(`pipeline/report/claims.py`).", ""]
    table = ["| method | robot | peak \\|θ̈2\\| rad/s² | time at 1.5 N·m per cycle s | max \\|τ\\| N·m | "
             "switch offset ms | EoM residual | PyBullet |", "|---|---|---|---|---|---|---|---|"]
    verdicts = []
    for method in METHODS:
        trajs = {}
        for robot in ("small", "large-heavy"):
            result = run(load_experiment(experiment(robot, method)), until=until)
            traj = result.output("optimise").optimised
            trajs[robot] = traj
            f = motion_figures(traj)
            sim = pybullet_summary(result) if args.with_simulation else "not run"
            table.append(f"| {method} | {traj.robot} | {f.peak_head_acceleration_rad_s2:.1f} | "
                         f"{f.time_at_torque_limit_s:.3f} | {f.max_abs_torque_nm:.3f} | "
                         f"{f.switch_offset_s * 1e3:.2f} | {traj.checks['eom_residual_max']:.2e} | {sim} |")
            verdicts += [(method, traj.robot, v) for v in single_robot_claims(traj, 1e-3)]
        verdicts += [(method, "Small vs Large-heavy", v)
                     for v in compare_small_and_large(trajs["small"], trajs["large-heavy"])]
    lines += table + ["", "| method | robots | thesis fig. | claim | our numbers | confirmed |",
                      "|---|---|---|---|---|---|"]
    for method, robots, v in verdicts:
        measured = v.measured.replace("|", "\\|")
        lines.append(f"| {method} | {robots} | {v.figure} | {v.claim} | {measured} | "
                     f"{'yes' if v.confirmed else 'no'} |")
    confirmed = sum(v.confirmed for _, _, v in verdicts)
    lines += ["", f"{confirmed} of {len(verdicts)} claim checks confirmed by our numbers."]
    lines += ["", "## The 7-link biped", ""] + biped_rows(args.with_simulation)
    text = "\n".join(lines) + "\n"
    out = reports_root() / "benchmarks" / "claims.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    print(f"written to {out.relative_to(Path.cwd()) if out.is_relative_to(Path.cwd()) else out}")


if __name__ == "__main__":
    main()
