"""The clock-free field of any robot description: the linearised hybrid cycle
(``pipeline.field.core_linearise``), the pull-back law in n states and m inputs
(``pipeline.field.pullback``), the blended local field (``pipeline.field.local_affine``) and what
a PyBullet walk run counts (``pipeline.sim.field_runs``).

The motion is the recorded walk on biped7 at N = 12, built by the engine in a temporary cache.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import recorded_walk
from pipeline.field.core_linearise import ContactDynamics, linearise_core_cycle, without
from pipeline.field.local_affine import LocalFieldSettings, fit_local_field
from pipeline.field.pullback import pullback_law, stack
from pipeline.robots.multibody import load_multibody
from pipeline.sim.field_runs import ClockedLaw, FieldLaw, walked_cycles

pytestmark = recorded_walk.needs_data


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory):
    """The engine's run of the walk at N = 12, up to optimise."""
    return recorded_walk.optimised_walk(tmp_path_factory.mktemp("walk"))


@pytest.fixture(scope="module")
def walk(walk_run):
    """(motion, schedule, model, linearised cycle) of the walk at N = 12."""
    result = walk_run
    motion, schedule = result.output("optimise").optimised, result.output("gait_schedule")
    mb = load_multibody(motion.robot)
    return motion, schedule, mb, linearise_core_cycle(mb, motion, schedule)


def test_the_cycle_has_one_point_per_interval_and_its_defect_is_the_steps_own(walk):
    motion, schedule, mb, lin = walk
    assert lin.size == len(motion.t_s) - len(motion.phase_start) == 12
    assert lin.A.shape == (12, 18, 18) and lin.B.shape == (12, 18, 6)
    assert lin.switch_after.sum() == len(motion.phase_start)
    # the switches that add a contact: the heel strikes and the toe-downs of the schedule
    assert lin.touchdown_after.sum() >= 2
    # the defect is the step from the knot against the next knot, recomputed here for one step
    # (at N = 12 it is large, 14 rad/s on the light feet: the held torque over 53 ms; at the
    # experiment's N = 40, 0.31 rad/s)
    dyn = ContactDynamics(mb, tuple(motion.contact_names), schedule)
    i = int(np.nonzero(~lin.switch_after)[0][0])
    f = dyn.step(lin.x_ref[i], lin.u_ref[i], lin.dt_s[i], 16, int(lin.mode[i]), None, False)
    assert abs(np.abs(f - lin.x_ref[i + 1]).max() - lin.defect[i]) <= 1e-12
    assert np.allclose(lin.C[i], f - lin.A[i] @ lin.x_ref[i] - lin.B[i] @ lin.u_ref[i], atol=1e-9)


def test_the_linear_step_predicts_a_small_perturbation_to_second_order(walk):
    motion, schedule, mb, lin = walk
    dyn = ContactDynamics(mb, tuple(motion.contact_names), schedule)
    i = int(np.nonzero(~lin.switch_after)[0][0])    # inside a phase (no switch)
    rng = np.random.default_rng(5)
    direction = rng.standard_normal(18)
    direction[mb.nq:] *= 10.0
    F = lambda x: dyn.step(x, lin.u_ref[i], lin.dt_s[i], 16, int(lin.mode[i]), None, False)  # noqa: E731
    errors = []
    for size in (1e-3, 1e-4):
        dx = size * direction
        errors.append(np.abs(F(lin.x_ref[i] + dx) - (F(lin.x_ref[i]) + lin.A[i] @ dx)).max())
    assert errors[1] <= errors[0] / 50.0    # quadratic: ×0.1 in size, ×0.01 in error


def test_an_impact_leaves_the_new_contacts_at_rest(walk):
    motion, schedule, mb, lin = walk
    dyn = ContactDynamics(mb, tuple(motion.contact_names), schedule)
    i = int(np.nonzero(lin.touchdown_after)[0][0])
    after = (int(lin.mode[i]) + 1) % len(schedule.modes)
    x = dyn.step(lin.x_ref[i], lin.u_ref[i], lin.dt_s[i], 16, int(lin.mode[i]), after, True)
    J, _ = dyn.rows(x[:mb.nq], x[mb.nq:], after, velocity_terms=False)
    assert np.abs(J @ x[mb.nq:]).max() <= 1e-10


def test_the_forward_position_drops_out_and_a_coordinate_that_matters_is_refused(walk):
    _, _, mb, lin = walk
    red = without(lin, mb.base_index[0])
    assert red.A.shape == (12, 17, 17) and red.B.shape == (12, 17, 6)
    with pytest.raises(ValueError, match="drives the others"):
        without(lin, mb.base_index[2])                  # the pitch does matter


def test_a_mismatched_schedule_is_refused(walk):
    from dataclasses import replace
    motion, schedule, mb, _ = walk
    with pytest.raises(ValueError, match="not the schedule's"):
        linearise_core_cycle(mb, motion, replace(schedule, modes=schedule.modes[::-1]))


def test_the_first_gain_of_a_many_input_law_is_the_derivative_of_its_first_inputs(walk):
    _, _, mb, lin = walk
    red = without(lin, mb.base_index[0])
    weight = 1.0 / np.maximum(0.5 * (red.x_ref.max(0) - red.x_ref.min(0)), 1e-6)
    law = pullback_law(stack(red, 2, 6), weight, 1.0)
    K = law.first_gain
    assert K.shape == (6, 17)
    x0, h = red.x_ref[2], 1e-6
    fd = np.stack([(law.inputs(x0 + h * e)[:6] - law.inputs(x0 - h * e)[:6]) / (2 * h)
                   for e in np.eye(17)], axis=1)
    assert np.abs(K - fd).max() <= 1e-6 * max(1.0, np.abs(fd).max())


def test_the_field_is_its_pieces_at_the_reference_and_attracts_on_the_linear_model(walk):
    _, _, mb, lin = walk
    red = without(lin, mb.base_index[0])
    index = tuple(c for c in range(18) if c != mb.base_index[0])
    field = fit_local_field(red, index, mb.nq - 1, np.full(mb.nu, 1e3),
                            LocalFieldSettings(j=6, blend_width=0.0))
    assert field.closed_loop_multiplier < 1.0
    for i in (0, 5, 11):
        x = np.zeros(18)
        x[list(index)] = red.x_ref[i]
        assert np.abs(field(x[:mb.nq], x[mb.nq:]) - field.reference_u_nm[i]).max() <= 1e-12
        # nearest piece: the gradient is K_i (a small step keeps the same nearest point)
        e = np.zeros(18)
        e[list(index)[4]] = 1e-7
        du = (field((x + e)[:mb.nq], (x + e)[mb.nq:]) - field(x[:mb.nq], x[mb.nq:])) / 1e-7
        assert np.abs(du - field.gains[i][:, 4]).max() <= 1e-5 * max(1.0, np.abs(field.gains[i]).max())


def test_the_field_clips_at_the_motors_limits_and_reads_no_clock(walk):
    _, _, mb, lin = walk
    red = without(lin, mb.base_index[0])
    index = tuple(c for c in range(18) if c != mb.base_index[0])
    field = fit_local_field(red, index, mb.nq - 1, mb.torque_limit, LocalFieldSettings(j=6))
    x = np.zeros(18)
    x[list(index)] = red.x_ref[4] + 5.0 / field.weight        # far off the cycle
    u = field(x[:mb.nq], x[mb.nq:])
    assert np.all(np.abs(u) <= mb.torque_limit)
    law = FieldLaw(field, 0.01)
    assert np.array_equal(law(0.0, x[:mb.nq], x[mb.nq:]), law(0.005, x[:mb.nq] + 1.0, x[mb.nq:]))  # held
    assert np.array_equal(FieldLaw(field, 0.01)(3.7, x[:mb.nq], x[mb.nq:]), u)   # any time, the same u
    clocked = ClockedLaw(field, red.dt_s)
    x_ref = np.zeros(18)
    x_ref[list(index)] = red.x_ref[0]
    assert np.allclose(clocked(0.0, x_ref[:mb.nq], x_ref[mb.nq:]),
                       np.clip(field.reference_u_nm[0], -mb.torque_limit, mb.torque_limit))


def _run(duration, x_start, x_end, fell=False):
    q = np.zeros((3, 9))
    q[:, 0] = [x_start, 0.5 * (x_start + x_end), x_end]
    return SimpleNamespace(duration_s=duration, q=q, fell=fell)


def test_a_walk_counts_the_periods_it_walked_not_the_time_it_stood():
    period, travel = 0.6, 0.3
    assert walked_cycles(_run(6.0, 0.0, 3.0), 0, period, travel)[0] == 10      # walked 10
    assert walked_cycles(_run(6.0, 0.0, 0.01), 0, period, travel)[0] == 0      # stood 10 periods
    n, moved, speed = walked_cycles(_run(6.0, 0.0, 1.5), 0, period, travel)   # half the pace
    assert (n, moved, round(speed, 6)) == (5, 1.5, 0.5)
    assert walked_cycles(_run(1.3, 0.0, 0.65, fell=True), 0, period, travel)[0] == 2
    assert walked_cycles(_run(6.0, 0.0, 0.0), None, period, 0.0)[0] == 10      # a motion in place
    assert walked_cycles(_run(6.0 - 2.5e-4, 0.0, 0.0), 0, period, 1e-21)[0] == 10   # half a step short


def test_a_motion_in_place_counts_the_oscillations_it_made_not_the_time_it_stood():
    """The tap dancer's rocking travels nowhere: 10 periods of run time count only the rising
    crossings of its phase signal, so a robot that stands still counts none."""
    period = 0.6
    t = np.linspace(0.0, 6.0, 601)
    cycle_t = np.linspace(0.0, period, 60, endpoint=False)
    reference = np.zeros((60, 4))
    reference[:, 2] = 0.08 * np.sin(2 * np.pi * cycle_t / period)       # the tilt rocks
    reference[:, 3] = -0.1 * np.sin(2 * np.pi * cycle_t / period)       # the head against it
    reference[:, 0] = 1e-9                                              # the base's x does not move

    def run(q):
        return SimpleNamespace(duration_s=6.0, t_s=t, q=q, fell=False)

    rocking = np.zeros((t.size, 4))
    rocking[:, 2] = 0.07 * np.sin(2 * np.pi * t / period - 0.3)
    rocking[:, 3] = -0.09 * np.sin(2 * np.pi * t / period - 0.3)
    assert walked_cycles(run(rocking), 0, period, 0.0, reference)[0] == 10   # 10 crossings in 6 s
    standing = np.zeros((t.size, 4))
    standing[:, 2] = 0.01                                                # leaning, not rocking
    assert walked_cycles(run(standing), 0, period, 0.0, reference)[0] == 0
    half = rocking.copy()
    half[t > 3.0] = rocking[t <= 3.0][-1]                                # stopped rocking after 3 s
    assert walked_cycles(run(half), 0, period, 0.0, reference)[0] == 5
    slower = np.zeros((t.size, 4))                                       # rocking at half the pace
    slower[:, 2] = 0.07 * np.sin(np.pi * t / period - 0.3)
    slower[:, 3] = -0.09 * np.sin(np.pi * t / period - 0.3)
    assert walked_cycles(run(slower), 0, period, 0.0, reference)[0] == 5
    assert walked_cycles(run(slower), 0, period, 0.0, reference)[2] == pytest.approx(0.5)   # its pace
    assert walked_cycles(run(rocking), 0, period, 0.0, reference)[2] == pytest.approx(1.0)
    assert walked_cycles(run(standing), 0, period, 0.0)[0] == 10          # without the cycle: time alone


def test_the_field_is_chosen_on_starts_of_its_own_and_validated_on_others(walk, monkeypatch):
    import contextlib

    import stages.validate_field as vf
    from pipeline.field.local_affine import LocalFieldSettings
    from pipeline.sim.perturbed_starts import draw_perturbed_starts
    motion, _, mb, lin = walk
    red = without(lin, mb.base_index[0])
    index = tuple(c for c in range(18) if c != mb.base_index[0])
    base = fit_local_field(red, index, mb.nq - 1, mb.torque_limit, LocalFieldSettings(j=6))
    from dataclasses import replace
    candidates = tuple(replace(base, blend_width=w) for w in (0.1, 0.3, 1.0))
    # (cycles, fell) per start, per σ: 0.3 is a cycle slow from every start, 1.0 faster but fragile
    walked = {0.1: [(10, False), (3, True), (10, False)], 0.3: [(9, False), (9, False), (9, False)],
              1.0: [(11, False), (2, True), (2, True)]}
    seen = []

    def fake_run_tasks(fn, tasks, backend, on_result=None):
        seen.append(tasks)
        per_label = {}
        out = []
        for t in tasks:
            k = per_label.setdefault(t.field.blend_width, 0)
            per_label[t.field.blend_width] = k + 1
            cycles, fell = walked[t.field.blend_width][k]
            out.append(SimpleNamespace(cycles=cycles, run=SimpleNamespace(fell=fell)))
        return out
    monkeypatch.setattr(vf, "run_tasks", fake_run_tasks)

    class Ctx:
        def log(self, m):
            pass

        def progress(self, *a, **k):
            return contextlib.nullcontext(SimpleNamespace(advance=lambda *a, **k: None))
    params = vf.ValidateFieldParams(selection_starts=2, selection_seed=3, perturbation_seed=4)
    chosen, table = vf._choose(params, motion, candidates, red.dt_s, Ctx())
    # σ 0.3 keeps the gait from all 3 starts, a cycle behind in 10 periods; σ 0.1 from 2 (one fell)
    # and σ 1.0 from 1, though it walked the most cycles of all from the first knot
    assert [r["kept"] for r in table] == [2, 3, 1] and chosen == 1
    assert [r["cycles"] for r in table] == [[10, 3, 10], [9, 9, 9], [11, 2, 2]]
    assert [r["fell"] for r in table] == [[False, True, False], [False] * 3, [False, True, True]]
    selection_q0 = [t.q0 for t in seen[0][1:3]]
    validation = draw_perturbed_starts(mb, motion, 2, params.perturbation_fraction, params.perturbation_seed)
    assert all(np.abs(a - s.q0).max() > 1e-6 for a in selection_q0 for s in validation.starts)
    with pytest.raises(Exception, match="chosen on the very starts"):
        vf.ValidateFieldParams(selection_starts=2, selection_seed=4, perturbation_seed=4)


def test_the_optimised_walk_carries_the_schedule_it_was_optimised_under(walk, walk_run):
    motion, schedule, _, _ = walk
    out = walk_run.output("optimise")
    assert out.schedule is not None and out.schedule.source == schedule.source
    assert np.array_equal(out.schedule.start_s, schedule.start_s)
    assert tuple(m.name for m in out.schedule.modes) == tuple(motion.mode_names)


def test_fit_core_field_refuses_a_motion_without_a_contact_schedule():
    from pipeline.errors import ParamError
    from stages import fit_core_field
    unscheduled = SimpleNamespace(optimised=SimpleNamespace(method="thesis-ch4"), schedule=None)
    with pytest.raises(ParamError, match=r"'thesis-ch4' carries no contact schedule.*sqp, thesis-ch4"):
        fit_core_field.run(fit_core_field.CoreFieldParams(), None, optimise=unscheduled)


def test_fit_core_field_builds_one_law_per_horizon_and_ridge_and_a_candidate_per_spread(walk, walk_run, tmp_path):
    from stage_context import Context
    from stages import fit_core_field
    params = fit_core_field.CoreFieldParams(j=20, js=(10, 20), blend_widths=(0.1,))
    out = fit_core_field.run(params, Context(tmp_path), optimise=walk_run.output("optimise"))
    got = [(f.settings.j, f.settings.input_ridge, f.blend_width) for f in out.candidates]
    assert got == [(20, 1.0, 0.3), (20, 1.0, 0.1), (10, 1.0, 0.3), (10, 1.0, 0.1)]   # the first is (j, ε, σ)
    assert out.field is out.candidates[0]
    assert np.array_equal(out.candidates[0].gains, out.candidates[1].gains)    # σ only blends
    assert not np.allclose(out.candidates[0].gains, out.candidates[2].gains)   # j changes the law
    assert out.candidates[2].closed_loop_multiplier != out.candidates[0].closed_loop_multiplier
