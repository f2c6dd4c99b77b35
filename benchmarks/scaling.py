"""Benchmark (not a test): how the solve time grows with the samples per cycle N.

For N ∈ {50, 100, 200, 400, 800} (``--samples``) builds the default conversion problem and times
our SQP (best of ``--repeat``): total solve time, iterations, time per iteration; fits the exponent
p of time ∝ N^p by least squares on log–log, for the total and the per-iteration time; does the
same for Crocoddyl's box-FDDP when an interpreter for it is available (``--crocoddyl-python`` or
CROCODDYL_PYTHON; see benchmarks/README.md). Target: time linear in N (p ≤ 1.2).
Writes reports/benchmarks/scaling.md and scaling.png (log–log, Agg backend).

    .venv/bin/python benchmarks/scaling.py [--samples 50 100 200 400 800] [--repeat 1]
        [--crocoddyl-python PATH] [--crocoddyl-iterations 200]
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import queue
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from crocoddyl_baseline import OUT_DIR, REPO, crocoddyl_arrays, make_problem, run_sqp  # noqa: E402
from pipeline.optimise import crocoddyl_problem as cp  # noqa: E402

TARGET = 1.2


def _sqp_child(n, repeat, out):
    problem, _, _, settings = make_problem(n)
    m = run_sqp(problem, settings, repeat, trace=False)
    out.put((m["wall_s"], m["iterations"], m["converged"]))


def sqp_with_limit(n: int, repeat: int, limit_s: float):
    """(wall, iterations, converged) of the SQP at N = n, or None when it did not finish within
    ``limit_s`` (the solve runs in a child process that is then ended: a ProxSuite QP cannot be
    interrupted from Python)."""
    ctx = multiprocessing.get_context("fork")
    out = ctx.Queue()
    child = ctx.Process(target=_sqp_child, args=(n, repeat, out))
    child.start()
    try:
        return out.get(timeout=limit_s)
    except queue.Empty:
        return None
    finally:
        if child.is_alive():
            child.terminate()
        child.join()


def exponent(n, t) -> float:
    """Least-squares slope of log t against log n."""
    n, t = np.asarray(n, float), np.asarray(t, float)
    ok = np.isfinite(t) & (t > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(n[ok]), np.log(t[ok]), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, nargs="+", default=[50, 100, 200, 400, 800])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--crocoddyl-python", default=os.environ.get("CROCODDYL_PYTHON", ""))
    ap.add_argument("--crocoddyl-iterations", type=int, default=cp.CrocoddylSettings.max_iterations)
    ap.add_argument("--sqp-time-limit", type=float, default=600.0,
                    help="seconds one N's SQP solves may take before that N is reported as unfinished")
    args = ap.parse_args()

    sqp, croc, notes = [], [], []
    croc_ok = True
    for n in args.samples:
        t0 = time.perf_counter()
        got = sqp_with_limit(n, args.repeat, args.sqp_time_limit)
        if got is None:
            notes.append(f"SQP at N = {n}: not finished within {args.sqp_time_limit:.0f} s "
                         f"(ended; left out of the fit)")
            print(f"SQP        N = {n:4d}: not finished within {args.sqp_time_limit:.0f} s", flush=True)
        else:
            wall, its, conv = got
            sqp.append((n, wall, its, conv))
            print(f"SQP        N = {n:4d}: {wall:7.2f} s, {its:3d} iterations, "
                  f"{1e3 * wall / its:8.1f} ms/iteration, converged {conv} "
                  f"({time.perf_counter() - t0:.1f} s incl. problem building)", flush=True)
        if not croc_ok:
            continue
        try:
            problem0, _, _, _ = make_problem(n, torque_rate=0.0)
            cs = cp.CrocoddylSettings(max_iterations=args.crocoddyl_iterations)
            out = crocoddyl_arrays(problem0, cs, args.repeat, args.crocoddyl_python, trace=False)
            wall, its = float(np.min(out["walls"])), int(out["iterations"])
            croc.append((n, wall, its, bool(out["converged"])))
            print(f"Crocoddyl  N = {n:4d}: {wall:7.2f} s, {its:3d} iterations, "
                  f"{1e3 * wall / its:8.1f} ms/iteration, converged {bool(out['converged'])}", flush=True)
        except cp.CrocoddylUnavailable as err:
            croc_ok = False
            notes.append(f"Crocoddyl: not available — {err}")

    def table(name, rows):
        n = [r[0] for r in rows]
        tot = [r[1] for r in rows]
        per = [r[1] / r[2] for r in rows]
        p_tot, p_per = exponent(n, tot), exponent(n, per)
        lines = [f"### {name}", "", "| N | total [s] | iterations | time/iteration [ms] |", "|---|---|---|---|"]
        lines += [f"| {r[0]} | {r[1]:.3f} | {r[2]}{'' if r[3] else ' (not conv.)'} | {1e3 * r[1] / r[2]:.1f} |"
                  for r in rows]
        verdict = lambda p: "meets" if p <= TARGET else "misses"  # noqa: E731
        lines += ["", f"fitted exponent (time ∝ N^p): total p = {p_tot:.2f} ({verdict(p_tot)} p ≤ {TARGET}), "
                      f"per iteration p = {p_per:.2f} ({verdict(p_per)} p ≤ {TARGET})", ""]
        return lines, (n, tot, per, p_tot, p_per)

    md = ["# Solve time against samples per cycle N (tap-dance robot Small, default weights)", "",
          f"Target: time linear in N, exponent ≤ {TARGET}. Best of {args.repeat} solve(s) per N; "
          "time = solver only (problem building excluded).", ""]
    s_lines, s_fit = table("SQP (ours), default weights", sqp)
    md += s_lines
    fits = [("SQP (ours)", s_fit, "C0")]
    if croc:
        c_lines, c_fit = table("Crocoddyl BoxFDDP (human guess, torque-rate weight 0)", croc)
        md += c_lines + ["Crocoddyl's total time is the iteration cap's whenever it does not converge: "
                         "compare its per-iteration time.", ""]
        fits.append(("Crocoddyl BoxFDDP", c_fit, "C1"))
    md += [f"- {n}" for n in notes]

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    caption = []
    for name, (n, tot, per, p_tot, p_per), colour in fits:
        ax.loglog(n, tot, "o-", color=colour, label=f"{name}: total (p = {p_tot:.2f})")
        ax.loglog(n, per, "s--", color=colour, label=f"{name}: per iteration (p = {p_per:.2f})")
        caption.append(f"{name}: total p = {p_tot:.2f}, per iteration p = {p_per:.2f}")
    ref = np.array([min(args.samples), max(args.samples)], float)
    t_ref = fits[0][1][1][0]
    ax.loglog(ref, t_ref * ref / ref[0], ":", color="grey", label="∝ N (reference)")
    ax.set_xlabel("samples per cycle N")
    ax.set_ylabel("time [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.text(0.5, 0.005, "; ".join(caption), ha="center", va="bottom", fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT_DIR / "scaling.png", dpi=130)
    md += ["", "![time against N](scaling.png)", "", "*" + "; ".join(caption) + "*"]
    text = "\n".join(md) + "\n"
    (OUT_DIR / "scaling.md").write_text(text, encoding="utf-8")
    print()
    print(text)
    print(f"written: {(OUT_DIR / 'scaling.md').relative_to(REPO)}, {(OUT_DIR / 'scaling.png').relative_to(REPO)}")


if __name__ == "__main__":
    main()
