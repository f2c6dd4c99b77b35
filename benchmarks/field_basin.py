"""Diagnostic (not a test): the clock-free field of a recorded-walk experiment from many random
starts of a seed of your own — the basin figure the README quotes beside the report's five.

Brings the experiment up to ``fit_core_field`` (cached), takes the candidate ``validate_field``
chose (its selection is rerun exactly as the stage runs it, on the experiment's
``selection_seed``), draws ``--starts`` perturbed starts from ``--seed`` (which must differ from
the experiment's ``selection_seed``) and runs the field and its clocked pieces from each for the
experiment's ``[validate_field] cycles``, on the sweep backend. Prints the cycles per start and
the counts that walked ``--min-cycles``.

    .venv/bin/python benchmarks/field_basin.py [--experiment biped-walk] [--starts 20] [--seed 424242]
        [--min-cycles 10]
"""
from __future__ import annotations

import argparse
import contextlib
import io
from types import SimpleNamespace

from rich.console import Console

from pipeline.engine.runner import run
from pipeline.experiment import load_experiment
from pipeline.robots.multibody import load_multibody
from pipeline.sim.perturbed_starts import draw_perturbed_starts
from pipeline.sim.sweep import backend_from_environment, run_tasks
from stages import validate_field


class _Context:
    def log(self, message: str) -> None:
        print(message)

    def progress(self, *args, **kwargs):
        return contextlib.nullcontext(SimpleNamespace(advance=lambda *a, **k: None))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="biped-walk")
    ap.add_argument("--starts", type=int, default=20)
    ap.add_argument("--seed", type=int, default=424242)
    ap.add_argument("--min-cycles", type=int, default=10)
    args = ap.parse_args()
    experiment = load_experiment(args.experiment)
    params = experiment.params["validate_field"]
    if args.seed == params.selection_seed:
        raise SystemExit(f"--seed {args.seed} is the experiment's selection_seed: the field was chosen on it")
    result = run(experiment, until="fit_core_field", console=Console(file=io.StringIO()))
    motion = result.output("optimise").optimised
    fitted = result.output("fit_core_field")
    candidates = tuple(fitted.candidates) or (fitted.field,)
    chosen, _ = validate_field._choose(params, motion, candidates, fitted.cycle.dt_s, _Context())
    field = candidates[chosen]
    drawn = draw_perturbed_starts(load_multibody(motion.robot), motion, args.starts,
                                  params.perturbation_fraction, args.seed)
    tasks = [validate_field._Task(motion.robot, field, fitted.cycle.dt_s, c, s.label, s.q0, s.v0,
                                  float(params.cycles), float(motion.period_s), float(motion.travel_m), 1000)
             for c in validate_field.CONTROLLERS for s in drawn.starts]
    runs = run_tasks(validate_field._run, tasks, backend_from_environment())
    n = len(drawn.starts)
    print(f"{args.experiment}: j {field.settings.j}, σ {field.blend_width:g}, ε {field.settings.input_ridge:g}; {n} starts of seed "
          f"{args.seed} (±{params.perturbation_fraction:g} of the amplitudes, {drawn.discarded} draws discarded "
          f"inside the floor), {params.cycles} periods each")
    for k, controller in enumerate(validate_field.CONTROLLERS):
        cycles = [r.cycles for r in runs[k * n:(k + 1) * n]]
        print(f"  {controller}: cycles {cycles}; {sum(c >= args.min_cycles for c in cycles)} of {n} walked "
              f"≥ {args.min_cycles}")


if __name__ == "__main__":
    main()
