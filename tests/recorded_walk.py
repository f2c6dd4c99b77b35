"""The recorded walk on biped7 as the tests build it: the experiment, its imported stride, its
gait schedule and the core's problem at a chosen grid, without the engine (no cache).

The trial lives in ../shared/data/mocap; ``needs_data`` skips a test where it is absent.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.contact.from_gait import gait_schedule
from pipeline.contact.schedule import ContactSchedule
from pipeline.experiment import Experiment, load_experiment
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.optimise import hybrid_orbit
from pipeline.optimise.transcription import Layout, TranscriptionLimits, TranscriptionWeights
from pipeline.robots.multibody import load_multibody

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mocap" / "motion_capture_walk.trc"
needs_data = pytest.mark.skipif(not DATA.exists(), reason="../shared/data/mocap is not on this machine")


class Ctx:
    """The stage context a stage's run function needs, silent."""

    experiment, report_dir = "test", Path(".")

    def log(self, message):
        pass


def experiment(name: str = "biped-walk") -> Experiment:
    from stages import PIPELINES
    return load_experiment(name, PIPELINES["biped"])


def stride(e: Experiment) -> RecordedCycle:
    from stages import import_markers
    return import_markers.run(e.params["import_markers"], {}, Ctx())


def schedule(e: Experiment, cycle: RecordedCycle) -> ContactSchedule:
    s = e.params["gait_schedule"]
    return gait_schedule(cycle.frame_t_s, cycle.frame_contact, cycle.contact_points, cycle.period_s,
                         s.min_mode_s * cycle.time_scale, s.flat_stick, "test",
                         lone_kinds=dict(zip(cycle.contact_points, cycle.contact_kinds)), travel=s.travel)


def problem(e: Experiment, cycle: RecordedCycle, samples: int, subspace=None):
    """(problem, x0): the core's problem of the experiment's ``[optimise]`` at ``samples`` intervals
    per cycle, and its baseline packed (the retargeted stride as the prior)."""
    p = e.params["optimise"]
    robot = load_multibody(p.robot)
    limits = TranscriptionLimits(min_normal_force_n=p.min_normal_force_n, friction_mu=p.friction_mu,
                                 torque_limit_nm=robot.torque_limit, period_bounds=p.period_bounds)
    weights = TranscriptionWeights(tracking=tuple(p.tracking_weights), effort=p.weight_effort,
                                   torque_rate=p.weight_torque_rate, acceleration=p.weight_acceleration)
    sched = schedule(e, cycle)
    reference = hybrid_orbit.MotionReference(evaluate=cycle.evaluate, period_s=cycle.period_s,
                                             switch_times_s=sched.switch_times_s)
    prob, ref_d, ref_dd = hybrid_orbit.build_problem(robot, sched, reference, weights, limits,
                                                     samples=samples, subspace=subspace)
    t = np.mod(prob.grid.t0_s + prob.grid.t_s, cycle.period_s)
    prior = tuple(cycle.configuration(t, d) for d in (0, 1, 2))
    x0 = hybrid_orbit.pack(prob, Layout(prob), hybrid_orbit.baseline(prob, ref_d, ref_dd, prior))
    return prob, x0


def optimised_walk(root: Path, samples: int = 12):
    """The engine's run of ``biped-walk`` up to optimise at ``samples`` intervals per cycle, in an
    empty cache under ``root`` (about 5 s at 12): its ``RunResult`` (``.output(stage)``)."""
    import io
    import os

    from rich.console import Console

    from pipeline.engine import runner
    walk_file = Path(__file__).resolve().parents[1] / "assets" / "experiments" / "biped-walk.toml"
    exp = root / f"walk{samples}.toml"
    exp.write_text(f'extends = "{walk_file.as_posix()}"\npipeline = "biped"\n'
                   f'[optimise]\nsamples_per_cycle = {samples}\n')
    saved = {k: os.environ.get(k) for k in ("PIPELINE_CACHE_DIR", "PIPELINE_REPORTS_DIR")}
    try:
        os.environ["PIPELINE_CACHE_DIR"] = str(root / "cache")
        os.environ["PIPELINE_REPORTS_DIR"] = str(root / "reports")
        return runner.run(load_experiment(exp), until="optimise", console=Console(file=io.StringIO()))
    finally:
        for k, v in saved.items():
            os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
