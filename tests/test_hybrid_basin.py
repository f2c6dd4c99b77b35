"""Stage ``hybrid_basin`` and its report rows: the chosen field's random starts on the Pinocchio
hybrid model of any robot description, counted and judged against the project's target fraction."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.report.recorded_walk_robustness import hybrid_criteria
from stages import BIPED, PIPELINES, hybrid_basin
from stage_context import Context
from test_core_hybrid import Tap


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    return Tap(tmp_path_factory.mktemp("tap"))


def _outcome(label, cycles, fell=False, kind=""):
    return SimpleNamespace(label=label, cycles=cycles, fell=fell, fall_kind=kind, fall_reason=kind,
                           fall_time_s=1.0 if fell else float("nan"), duration_s=2.0)


def _basin(cycles, requested=None, reference=10):
    outcomes = tuple(_outcome(f"s{i}", c, fell=c < 10, kind="slip" if c < 10 else "") for i, c in enumerate(cycles))
    return hybrid_basin.HybridBasin(robot="tapdance_small", reference=_outcome("first knot", reference),
                                    outcomes=outcomes, requested=len(cycles) if requested is None else requested,
                                    seed=7, fraction=0.1, discarded=0, unprojected=0, cycles_asked=10,
                                    blend_width=0.1, input_ridge=0.3)


def test_the_survivor_row_asks_for_the_target_fraction_of_the_starts_asked_for():
    params = SimpleNamespace(min_hybrid_fraction=0.95)
    rows = {c.id: c for c in hybrid_criteria(params, _basin([10] * 19 + [3]))}
    assert rows["hybrid.field.survivors"].value == 19 and rows["hybrid.field.survivors"].threshold == 19
    assert rows["hybrid.field.survivors"].passed and rows["hybrid.field.cycles"].passed
    rows = {c.id: c for c in hybrid_criteria(params, _basin([10] * 94 + [2] * 6))}
    assert rows["hybrid.field.survivors"].threshold == 95 and not rows["hybrid.field.survivors"].passed
    assert "'slip': 6" in rows["hybrid.field.survivors"].description
    assert "; 0 ran 20 periods without a fall" in rows["hybrid.field.survivors"].description
    # starts that could not be drawn count as fallen: 18 drawn of 20 asked, all surviving, fails
    short = {c.id: c for c in hybrid_criteria(params, _basin([10] * 18, requested=20))}
    assert short["hybrid.field.survivors"].value == 18 and short["hybrid.field.survivors"].threshold == 19
    assert not short["hybrid.field.survivors"].passed and "count as fallen" in short["hybrid.field.survivors"].description
    # the first knot that falls short fails its own row
    assert not {c.id: c for c in hybrid_criteria(params, _basin([10], reference=4))}["hybrid.field.cycles"].passed


def test_no_starts_no_rows():
    params = SimpleNamespace(min_hybrid_fraction=0.95)
    assert hybrid_criteria(params, None) == []
    empty = hybrid_basin.HybridBasin(robot="r", reference=None, outcomes=(), requested=0, seed=0, fraction=0.1,
                                     discarded=0, unprojected=0, cycles_asked=10, blend_width=0.0, input_ridge=1.0)
    assert hybrid_criteria(params, empty) == []


def test_the_stage_runs_the_chosen_candidate_from_the_first_knot_and_the_seeded_starts(tap, tmp_path):
    other = SimpleNamespace(blend_width=9.0, settings=SimpleNamespace(input_ridge=9.0))  # never run
    fitted = SimpleNamespace(candidates=(other, tap.field), field=other)
    params = hybrid_basin.HybridBasinParams(starts=2, cycles=1, perturbation_seed=3)
    ctx = Context(tmp_path)
    out = hybrid_basin.run(params, ctx, optimise=SimpleNamespace(optimised=tap.motion, schedule=tap.schedule),
                           fit_core_field=fitted, validate_field=SimpleNamespace(chosen=1))
    assert (out.blend_width, out.input_ridge) == (tap.field.blend_width, tap.field.settings.input_ridge)
    assert out.requested == 2 and len(out.outcomes) == 2 and out.reference.cycles == 1
    again = hybrid_basin.run(params, Context(tmp_path), optimise=SimpleNamespace(optimised=tap.motion, schedule=tap.schedule),
                             fit_core_field=fitted, validate_field=SimpleNamespace(chosen=1))
    assert [o.cycles for o in again.outcomes] == [o.cycles for o in out.outcomes]
    assert np.array_equal(again.outcomes[0].q_end, out.outcomes[0].q_end)      # seeded: the same draws
    assert any("hybrid_basin: first knot 1 cycles" in line for line in ctx.lines)


def test_a_sticking_point_slips_against_the_floors_mu_not_the_motions(tap, tmp_path, monkeypatch):
    """A motion optimised inside a smaller cone than the floor's (a friction margin) is run on a
    floor of the description's μ: the hybrid loop's slip limit is the floor's."""
    from dataclasses import replace

    from pipeline.robots.multibody import load_multibody
    floor_mu = float(load_multibody(tap.motion.robot).description.friction_mu)
    motion = replace(tap.motion, friction_mu=0.5 * floor_mu)
    seen = []

    def fake_task(task):
        seen.append(task.settings)
        return [_outcome("first knot", 1)]

    def fake_starts(robot, names, schedule, field, starts, settings, backend):
        seen.append(settings)
        return [_outcome(f"s{i}", 1) for i in range(len(starts))]

    monkeypatch.setattr(hybrid_basin, "run_task", fake_task)
    monkeypatch.setattr(hybrid_basin, "run_core_hybrid_starts", fake_starts)
    fitted = SimpleNamespace(candidates=(tap.field,), field=tap.field)
    hybrid_basin.run(hybrid_basin.HybridBasinParams(starts=2, cycles=1, perturbation_seed=3), Context(tmp_path),
                     optimise=SimpleNamespace(optimised=motion, schedule=tap.schedule), fit_core_field=fitted,
                     validate_field=SimpleNamespace(chosen=0))
    assert len(seen) == 2
    assert all(s.limits.friction_mu == floor_mu != motion.friction_mu for s in seen)


def test_the_core_chains_run_it_after_the_pybullet_validation_and_report_it():
    for chain in (BIPED, PIPELINES["tapdance"]):
        names = [s.name for s in chain]
        assert names.index("validate_field") < names.index("hybrid_basin") < names.index("report")
        assert "hybrid_basin" in chain[-1].inputs
    off = hybrid_basin.HybridBasinParams()
    assert off.starts == 0
