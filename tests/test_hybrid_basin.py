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
    from pipeline.robots.multibody import load_multibody
    from pipeline.sim.perturbed_starts import draw_perturbed_starts
    drawn = draw_perturbed_starts(load_multibody(tap.motion.robot), tap.motion, 2, 0.1, 3)
    assert out.resting == tuple(s.label for s in drawn.starts if s.resting)   # recorded as the draws rest


def test_the_survivor_rows_split_the_starts_put_back_resting_from_the_others():
    from pipeline.report.recorded_walk_robustness import resting_split
    runs = [SimpleNamespace(label=f"perturbed-{i}", cycles=c) for i, c in enumerate((10, 3, 10, 10, 0), start=1)]
    assert resting_split(runs, (), 10, "walk") == ""
    text = resting_split(runs, ("perturbed-1", "perturbed-4"), 10, "walk")
    assert text == ("; 2 of them put back resting on a point the first phase leaves inactive (its velocity "
                    "zeroed), 2 of those walk, 1 of the other 3")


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

    def fake_sweep(fn, tasks, backend):
        seen.extend(t.settings for t in tasks)
        return [[_outcome(label, 1) for label, _, _ in t.starts] for t in tasks]

    monkeypatch.setattr(hybrid_basin, "run_task", fake_task)
    monkeypatch.setattr(hybrid_basin, "run_tasks", fake_sweep)
    fitted = SimpleNamespace(candidates=(tap.field,), field=tap.field)
    hybrid_basin.run(hybrid_basin.HybridBasinParams(starts=2, cycles=1, perturbation_seed=3), Context(tmp_path),
                     optimise=SimpleNamespace(optimised=motion, schedule=tap.schedule), fit_core_field=fitted,
                     validate_field=SimpleNamespace(chosen=0))
    assert len(seen) >= 2                   # the first knot's run and the starts' chunks
    assert all(s.limits.friction_mu == floor_mu != motion.friction_mu for s in seen)


def test_the_core_chains_run_it_after_the_pybullet_validation_and_report_it():
    for chain in (BIPED, PIPELINES["tapdance"]):
        names = [s.name for s in chain]
        assert names.index("validate_field") < names.index("hybrid_basin") < names.index("report")
        assert "hybrid_basin" in chain[-1].inputs
    off = hybrid_basin.HybridBasinParams()
    assert off.starts == 0


# --- basin-map slices at the first knot -------------------------------------------------------

def _run_stage(tap, tmp_path, params, ctx=None):
    fitted = SimpleNamespace(candidates=(tap.field,), field=tap.field)
    return hybrid_basin.run(params, ctx or Context(tmp_path), optimise=SimpleNamespace(optimised=tap.motion,
                                                                                     schedule=tap.schedule),
                            fit_core_field=fitted, validate_field=SimpleNamespace(chosen=0))


@pytest.fixture(scope="module")
def sliced(tap, tmp_path_factory):
    """A 3 × 3 slice tilt × tilt velocity of the tap dancer at ±0.1 of the amplitudes, 1 cycle."""
    ctx = Context(tmp_path_factory.mktemp("sliced"))
    params = hybrid_basin.HybridBasinParams(cycles=1, slices=(("q:tilt", "v:tilt"),), slice_points=3,
                                            slice_fraction=0.1)
    return _run_stage(tap, None, params, ctx), ctx


def test_a_slice_names_state_coordinates_of_the_robots_joints(tap, tmp_path, monkeypatch):
    from pipeline.errors import InvalidParams, ParamError
    with pytest.raises(InvalidParams, match=r"\[hybrid_basin\] slices\[0\]\[0\] = 'tilt': must be \"q:<joint>\""):
        hybrid_basin.HybridBasinParams(slices=(("tilt", "v:tilt"),))
    with pytest.raises(InvalidParams, match=r"slices\[0\] = \['q:tilt', 'q:tilt'\]: must name two different"):
        hybrid_basin.HybridBasinParams(slices=(("q:tilt", "q:tilt"),))
    with pytest.raises(InvalidParams, match=r"slice_points = 4: must be an odd integer"):
        hybrid_basin.HybridBasinParams(slices=(("q:tilt", "v:tilt"),), slice_points=4)
    # the joint is the robot's: refused before anything runs, the joints listed
    monkeypatch.setattr(hybrid_basin, "run_task", lambda task: pytest.fail("ran with a bad coordinate"))
    params = hybrid_basin.HybridBasinParams(slices=(("q:tilt", "v:tilt"), ("q:head_joint", "v:knee")))
    with pytest.raises(ParamError, match=r"\[hybrid_basin\] slices\[1\]\[1\] names 'v:knee', not a coordinate of "
                                         r"tapdance_small.*its joints: slide_x, slide_z, tilt, head_joint"):
        _run_stage(tap, tmp_path, params)


def test_a_3x3_slice_is_the_first_knot_with_two_coordinates_moved_by_the_fraction_of_their_amplitudes(tap, sliced):
    out, ctx = sliced
    assert out.reference.cycles == 1 and out.outcomes == () and out.requested == 0
    (sl,) = out.slices
    tilt = tap.mb.joint_names.index("tilt")
    q, v = np.asarray(tap.motion.q), np.asarray(tap.motion.v)
    amp = 0.5 * np.array([np.ptp(q[:, tilt]), np.ptp(v[:, tilt])])
    assert sl.coordinates == ("q:tilt", "v:tilt") and sl.units == ("rad", "rad/s")
    assert sl.labels == ("tilt position [rad]", "tilt velocity [rad/s]")
    assert sl.points == 9 and sl.cycles.shape == sl.survived.shape == sl.kinds.shape == (3, 3)
    assert np.array_equal(sl.center, [q[0, tilt], v[0, tilt]])
    assert np.allclose(sl.amplitude, amp, rtol=0, atol=1e-15) and amp.min() > 0
    assert np.allclose(sl.values_a, q[0, tilt] + 0.1 * amp[0] * np.array([-1, 0, 1]), rtol=0, atol=1e-15)
    assert np.allclose(sl.values_b, v[0, tilt] + 0.1 * amp[1] * np.array([-1, 0, 1]), rtol=0, atol=1e-15)
    # the middle of the grid is the first knot itself, already on its contacts (its lifting foot, 8e-15 m
    # below the floor, keeps its upward velocity): run as the reference is
    assert np.allclose(sl.realised[1, 1], sl.center, rtol=0, atol=1e-9)
    assert sl.cycles[1, 1] == out.reference.cycles == 1 and sl.survived[1, 1] and sl.kinds[1, 1] == ""
    # a point survived iff it completed the cycle; one that did not either fell (its kind kept) or ran out
    assert sl.survivors == int(np.sum(sl.cycles >= 1))
    assert all(k == "" or k in ("unloaded", "slip", "tilt", "joint", "floor", "not finite", "chatter",
                                "unprojected", "in floor", "moved") for k in sl.kinds.ravel())
    # a negative tilt would take the lifting foot below the floor: put back, it rests there, the tilt
    # returns to the first knot's and, both feet held, the tilt velocity to zero — those grid points
    # are not run as if they were theirs
    assert list(sl.kinds[0]) == ["moved"] * 3 and not sl.survived[0].any() and (sl.cycles[0] == 0).all()
    assert np.allclose(sl.realised[0], [sl.center[0], 0.0], rtol=0, atol=1e-9)
    assert np.allclose(sl.realised[2, :, 0], sl.values_a[2], rtol=0, atol=0.25 * (sl.values_a[2] - sl.values_a[1]))
    assert any(f"slice q:tilt × v:tilt (±0.1 of the amplitudes, 3 × 3): {sl.survivors} of 9 grid points completed"
               in line for line in ctx.lines)


def test_the_grid_runs_in_the_random_starts_sweep_and_unplaced_points_are_kept_as_such(tap, tmp_path, monkeypatch):
    import pipeline.sim.core_basin_slices as cbs
    from pipeline.sim.perturbed_starts import Placement, place_on_contacts
    calls, cycles = [], {}

    def fake_sweep(fn, tasks, backend):
        calls.append([label for t in tasks for label, _, _ in t.starts])
        cycles.update({label: t.settings.max_cycles for t in tasks for label, _, _ in t.starts})
        return [[_outcome(label, 3 if label.startswith("slice-1") else 0, fell=not label.startswith("slice-1"),
                          kind="tilt") for label, _, _ in t.starts] for t in tasks]

    def place(mb, trajectory, q, v, on_floor=None, knot=0):
        if q[mb.joint_names.index("head_joint")] > trajectory.q[0][mb.joint_names.index("head_joint")] + 1e-12:
            return Placement("unprojected")
        return place_on_contacts(mb, trajectory, q, v, on_floor, knot)

    monkeypatch.setattr(hybrid_basin, "run_task", lambda task: [_outcome("first knot", 2)])
    monkeypatch.setattr(hybrid_basin, "run_tasks", fake_sweep)
    monkeypatch.setattr(cbs, "place_on_contacts", place)
    params = hybrid_basin.HybridBasinParams(starts=2, cycles=2, slice_cycles=3, perturbation_seed=3,
                                            perturbation_fraction=0.05,
                                            slices=(("q:tilt", "v:tilt"), ("q:head_joint", "v:head_joint")),
                                            slice_points=3)
    out = _run_stage(tap, tmp_path, params)
    # one sweep: the 2 random starts, then the 6 points of slice 1 left on their grid points (the
    # negative tilts are moved back to the first knot's) and the 6 placed of slice 2; the starts
    # run their 2 cycles, the grid points the slices' 3
    assert len(calls) == 1 and calls[0][:2] == ["perturbed-1", "perturbed-2"] and len(calls[0]) == 2 + 6 + 6
    assert [cycles[label] for label in calls[0]] == [2, 2] + [3] * 12
    assert out.slices[0].cycles_asked == 3 and out.cycles_asked == 2
    assert [o.label for o in out.outcomes] == ["perturbed-1", "perturbed-2"]
    first, second = out.slices
    assert first.survivors == 6 and first.fraction == second.fraction == 0.05        # the random starts' fraction
    assert first.kind_counts() == {"moved": 3}
    assert list(second.kinds[2]) == ["unprojected"] * 3 and not second.survived[2].any()     # q:head_joint above
    assert (second.cycles[2] == 0).all() and np.isnan(second.realised[2]).all()
    assert second.kind_counts() == {"unprojected": 3, "tilt": 6} and second.survivors == 0


def test_the_report_has_a_survivor_row_per_slice_and_the_basin_figure(sliced, tmp_path):
    from pipeline.report.core_basin_figure import FIG_CORE_BASIN, fig_core_basin
    from pipeline.report.recorded_walk_robustness import hybrid_slice_criteria
    out, _ = sliced
    (row,) = hybrid_slice_criteria(out)
    assert row.id == "hybrid.field.slice.q_tilt.v_tilt" and not row.gating
    assert row.value == out.slices[0].survivors and row.threshold == 9
    assert "survivors / grid points" in row.description
    assert hybrid_slice_criteria(_basin([10])) == [] and fig_core_basin(_basin([10]), "r", tmp_path) == []
    ((name, caption),) = fig_core_basin(out, "tapdance_small", tmp_path)
    assert name == FIG_CORE_BASIN and (tmp_path / name).stat().st_size > 10_000
    assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert caption.lower().startswith("basin-map slices on the pinocchio hybrid model")
    assert "the orbit's state at the first knot moved" in caption
