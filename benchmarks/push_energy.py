"""Diagnostic (not a test): what horizontal pushes give a core motion's body at the middle of each
phase that stands on one point, against the barrier to tipping over that point
(``pipeline.sim.push_energy``). Brings the experiment up to its optimised motion (cached) and
prints, per phase, the orbit's kinetic energy, the barrier, and the kinetic energy an outward and
an inward push of each ``--impulses`` adds, with the smallest outward push that leaves more than
the barrier.

    .venv/bin/python benchmarks/push_energy.py [--experiment tapdance-small] [--impulses 0.05 0.1 0.133 0.2 0.3]
"""
from __future__ import annotations

import argparse
import io
import math

from rich.console import Console

from pipeline.engine.runner import run
from pipeline.experiment import load_experiment
from pipeline.robots.multibody import load_multibody
from pipeline.sim.push_energy import push_energy, standing_contact


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="tapdance-small")
    ap.add_argument("--impulses", type=float, nargs="+", default=[0.05, 0.1, 0.133, 0.2, 0.3])
    args = ap.parse_args()
    result = run(load_experiment(args.experiment), until="optimise", console=Console(file=io.StringIO()))
    out = result.output("optimise")
    motion, schedule = out.optimised, out.schedule
    mb = load_multibody(motion.robot)
    print(f"{args.experiment} ({mb.name}): pushes along world x on the base body's centre of mass, the stance "
          f"point held")
    for p, (a, b) in enumerate(zip(motion.phase_start, motion.phase_end)):
        knot = int(a) + (int(b) - int(a)) // 2
        contacts = schedule.modes[p % len(schedule.modes)].contacts
        contact = standing_contact(mb, contacts)
        if contact is None:
            print(f"  phase {p} ({motion.mode_names[p]}): on {', '.join(contacts) or 'nothing'}, not one "
                  f"sticking point: no barrier")
            continue
        e = push_energy(mb, contact, motion.q[knot], motion.v[knot], args.impulses, knot=knot)
        reach = e.outward_reach_ns()
        print(f"  phase {p} ({motion.mode_names[p]}), knot {knot} on {e.contact}: kinetic energy {e.kinetic_mj:.3g} mJ, "
              f"barrier to tipping over it {e.barrier_mj:.3g} mJ; outward is {'+' if e.outward > 0 else '−'}x")
        for imp, o, i in zip(e.impulses_ns, e.added_outward_mj, e.added_inward_mj):
            print(f"    {imp:.3g} N·s: outward adds {o:+.3g} mJ (kinetic {e.kinetic_mj + o:.3g} mJ), inward {i:+.3g} mJ")
        print("    " + ("no outward push of those leaves more than the barrier" if math.isnan(reach) else
                        f"outward from {reach:.3g} N·s the body holds more kinetic energy than the barrier"))


if __name__ == "__main__":
    main()
