"""Diagnostic (not a test): the basin of a core motion's clock-free field on the Pinocchio hybrid
model (``pipeline.sim.core_hybrid``) — how many random starts complete ``--cycles`` cycles.

Brings the experiment up to its optimised motion (cached). The field is the candidate
``validate_field`` chose when the experiment's chain has that stage, ``fit_core_field``'s first
when it has only that one, otherwise one built here
the way that stage builds it: the event-timed linearisation in tangent coordinates at j = 100
(the tap dancer's attracting law, ``stages/fit_core_field.py``). Starts are
``draw_perturbed_starts``' (±``--fraction`` of each coordinate's amplitude, from ``--seed``;
defaults: the experiment's ``[validate_field]`` seed and fraction). Each run
lasts up to 2 × ``--cycles`` periods and stops once it has completed ``--cycles`` cycles
(clock-free: passes through the schedule's modes); the field is sampled at the motion's mean
interval. Runs go to the sweep backend (``PIPELINE_SWEEP_BACKEND``, ``PIPELINE_SWEEP_WORKERS``).
Prints the count completing the cycles, the falls by kind and the run time; with ``--loop-cost S``
also the hybrid loop's cost: S simulated seconds from the first knot in this process, in seconds
of one core per simulated second (process time; ``pipeline.sim.core_hybrid`` "Cost").

    .venv/bin/python benchmarks/core_hybrid_basin.py [--experiment tapdance-small] [--starts 100]
        [--seed S] [--fraction F] [--cycles 10] [--loop-cost 20]
"""
from __future__ import annotations

import argparse
import io
import time
from collections import Counter
from dataclasses import replace

import numpy as np
from rich.console import Console

from pipeline.engine.runner import run
from pipeline.experiment import load_experiment
from pipeline.robots.multibody import load_multibody
from pipeline.sim.core_hybrid import CoreHybridSettings, FallLimits, run_core_hybrid_starts, simulate_core_hybrid
from pipeline.sim.perturbed_starts import draw_perturbed_starts
from pipeline.sim.sweep import backend_from_environment


def _own_field(mb, motion, schedule, j: int):
    """The event-timed tangent law at horizon ``j`` (``fit_core_field``'s method, its defaults)."""
    from pipeline.field.contact_tangent import tangent_cycle
    from pipeline.field.core_linearise import ContactDynamics, linearise_core_cycle, without
    from pipeline.field.local_affine import LocalFieldSettings, fit_local_field
    keep = tuple(c for c in range(mb.nq + mb.nv) if c != mb.base_index[0])
    cycle = linearise_core_cycle(mb, motion, schedule, touchdown="event")
    lin = without(cycle, mb.base_index[0])
    tangent = tangent_cycle(ContactDynamics(mb, tuple(motion.contact_names), schedule), cycle, lin, keep)
    return fit_local_field(lin, keep, mb.nq - 1, mb.torque_limit, LocalFieldSettings(j=j), tangent=tangent)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="tapdance-small")
    ap.add_argument("--starts", type=int, default=100)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--fraction", type=float, default=None)
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--j", type=int, default=100, help="horizon of the field built here (no fit_core_field)")
    ap.add_argument("--loop-cost", type=float, default=0.0,
                    help="simulated seconds from the first knot, timed in this process (0: not measured)")
    args = ap.parse_args()
    experiment = load_experiment(args.experiment)
    names = [s.name for s in experiment.stages]
    table = experiment.params["validate_field"]
    seed = args.seed if args.seed is not None else int(table.perturbation_seed)
    fraction = args.fraction if args.fraction is not None else float(table.perturbation_fraction)
    has_field, chosen = "fit_core_field" in names, "validate_field" in names
    t0 = time.perf_counter()
    until = "validate_field" if chosen else "fit_core_field" if has_field else "optimise"
    result = run(experiment, until=until, console=Console(file=io.StringIO()))
    motion = result.output("optimise").optimised
    schedule = result.output("optimise").schedule      # the schedule the motion was optimised under
    mb = load_multibody(motion.robot)
    if chosen:
        fitted, k = result.output("fit_core_field"), result.output("validate_field").chosen
        field = (tuple(fitted.candidates) or (fitted.field,))[k]
        origin = f"validate_field's choice (j {field.settings.j}, σ {field.blend_width:g}, ε {field.settings.input_ridge:g})"
    elif has_field:
        field, origin = result.output("fit_core_field").field, "fit_core_field's field"
    else:
        field, origin = _own_field(mb, motion, schedule, args.j), f"event-timed tangent field, j = {args.j}"
    t1 = time.perf_counter()
    drawn = draw_perturbed_starts(mb, motion, args.starts, fraction, seed)
    settings = CoreHybridSettings(duration_s=2.0 * args.cycles * float(motion.period_s),
                                  control_period_s=float(np.mean(np.diff(motion.t_s))), log_every=1000,
                                  limits=FallLimits(friction_mu=float(mb.description.friction_mu)),
                                  max_cycles=args.cycles)
    outcomes = run_core_hybrid_starts(mb.name, tuple(motion.contact_names), schedule, field, drawn.starts,
                                      settings, backend_from_environment())
    t2 = time.perf_counter()
    reference = simulate_core_hybrid(mb, tuple(motion.contact_names), schedule, field, motion.q[0],
                                     motion.v[0], settings, label="first knot")
    n = len(drawn.starts)
    done = sum(o.cycles >= args.cycles for o in outcomes)
    simulated = sum(o.duration_s for o in outcomes)
    print(f"{args.experiment} ({mb.name}), {origin}; {n} starts of seed {seed} (±{fraction:g} of the amplitudes, "
          f"{drawn.discarded} draws discarded inside the floor, {drawn.unprojected} not put back on the contacts)")
    print(f"  first knot: {reference.cycles} cycles" + (f", fell ({reference.fall_kind}: {reference.fall_reason})"
                                                        if reference.fell else ""))
    print(f"  {done} of {n} starts completed {args.cycles} cycles on the hybrid model")
    print(f"  cycles per start: {[o.cycles for o in outcomes]}")
    print(f"  falls by kind: {dict(Counter(o.fall_kind for o in outcomes if o.fell))}")
    print(f"  drift before correction ≤ {max(o.max_drift_m for o in outcomes):.2g} m")
    print(f"  pipeline + field {t1 - t0:.1f} s; runs {t2 - t1:.1f} s for {simulated:.1f} simulated s")
    if args.loop_cost > 0:
        timed = replace(settings, duration_s=args.loop_cost, max_cycles=0)
        c0 = time.process_time()
        run_ = simulate_core_hybrid(mb, tuple(motion.contact_names), schedule, field, motion.q[0], motion.v[0],
                                    timed, label="loop cost")
        cost = (time.process_time() - c0) / max(run_.duration_s, 1e-9)
        print(f"  hybrid loop: {run_.duration_s:.1f} simulated s from the first knot ({len(run_.switches)} switches"
              + (f", fell at {run_.fall_time_s:.2f} s" if run_.fell else "")
              + f") at {cost:.3f} s of one core per simulated second")


if __name__ == "__main__":
    main()
