"""Benchmark (not a test): how the solve time grows with the samples per cycle N.

For N ∈ {50, 100, 200, 400, 800} (``--samples``) builds the default conversion problem and times
our SQP (best of ``--repeat``): total solve time, SQP iterations, time per iteration, the time
spent in the QP solves (``pipeline.optimise.qp.solve_qp``, ProxQP) and ProxQP's iterations over
the solve, and the KKT size (non-zeros of H, [A; Jc] and C); fits the exponent p of time ∝ N^p
by least squares on log–log, for the total, the per-iteration and the QP time; does the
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

from crocoddyl_baseline import OUT_DIR, REPO, crocoddyl_arrays, make_problem  # noqa: E402
import crocoddyl_problem as cp  # noqa: E402
from pipeline.optimise import orbit, qp, sqp  # noqa: E402

TARGET = 1.2


def timed_sqp(problem, settings, repeat: int) -> dict:
    """Best of ``repeat`` SQP solves: wall, iterations, converged, QP time, ProxQP iterations, KKT nnz."""
    program, _ = orbit.nlp(problem)
    qp_time, kkt = [0.0], []

    def timed_qp(qp_problem, *args):
        if not kkt:
            kkt.append(qp_problem.H.nnz + qp_problem.A.nnz + qp_problem.C.nnz)
        t0 = time.perf_counter()
        try:
            return qp.solve_qp(qp_problem, *args)
        finally:
            qp_time[0] += time.perf_counter() - t0

    best = None
    sqp.solve_qp = timed_qp
    try:
        for _ in range(repeat):
            qp_time[0] = 0.0
            t0 = time.perf_counter()
            result = sqp.solve_sqp(program, settings)
            wall = time.perf_counter() - t0
            if best is None or wall < best["wall"]:
                best = {"wall": wall, "iterations": result.iterations, "converged": result.converged,
                        "qp_s": qp_time[0], "qp_iterations": int(np.sum(result.history["qp_iterations"])),
                        "kkt_nnz": kkt[0]}
    finally:
        sqp.solve_qp = qp.solve_qp
    return best


def _sqp_child(n, repeat, out):
    problem, _, _, settings = make_problem(n)
    out.put(timed_sqp(problem, settings, repeat))


def sqp_with_limit(n: int, repeat: int, limit_s: float):
    """``timed_sqp``'s figures for the SQP at N = n, or None when it did not finish within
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

    sqp_rows, sqp_qp, croc, notes = [], [], [], []
    croc_ok = True
    for n in args.samples:
        t0 = time.perf_counter()
        got = sqp_with_limit(n, args.repeat, args.sqp_time_limit)
        if got is None:
            notes.append(f"SQP at N = {n}: not finished within {args.sqp_time_limit:.0f} s "
                         f"(ended; left out of the fit)")
            print(f"SQP        N = {n:4d}: not finished within {args.sqp_time_limit:.0f} s", flush=True)
        else:
            sqp_rows.append((n, got["wall"], got["iterations"], got["converged"]))
            sqp_qp.append(got)
            print(f"SQP        N = {n:4d}: {got['wall']:7.2f} s, {got['iterations']:3d} iterations, "
                  f"{1e3 * got['wall'] / got['iterations']:8.1f} ms/iteration, QP {got['qp_s']:.2f} s, "
                  f"{got['qp_iterations']} ProxQP iterations, KKT nnz {got['kkt_nnz']}, "
                  f"converged {got['converged']} "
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
    s_lines, s_fit = table("SQP (ours), default weights", sqp_rows)
    md += s_lines
    if sqp_qp:
        ns = [r[0] for r in sqp_rows]
        p_qp = exponent(ns, [g["qp_s"] for g in sqp_qp])
        md += ["#### SQP: where the time goes", "",
               "| N | total [s] | SQP iterations | time/iteration [ms] | QP time [s] | ProxQP iterations | KKT nnz |",
               "|---|---|---|---|---|---|---|"]
        md += [f"| {n} | {g['wall']:.3f} | {g['iterations']} | {1e3 * g['wall'] / g['iterations']:.1f} | "
               f"{g['qp_s']:.3f} | {g['qp_iterations']} | {g['kkt_nnz']} |" for n, g in zip(ns, sqp_qp)]
        md += ["", f"fitted exponent of the QP time: p = {p_qp:.2f}", ""]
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
