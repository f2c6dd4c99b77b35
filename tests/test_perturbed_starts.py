"""Random perturbed starts of a core motion (``pipeline.sim.perturbed_starts``) and the track
stage's runs from them.

The motion is the recorded walk on biped7 at N = 12 (``biped-walk`` with ``samples_per_cycle``
12), built by the engine in a temporary cache (about 5 s).
"""
from __future__ import annotations


import numpy as np
import pinocchio as pin
import pytest

import recorded_walk
from pipeline.robots.multibody import load_multibody
from pipeline.sim.perturbed_starts import (BASE_WEIGHT, FLOOR_TOLERANCE_M, active_at_start, draw_perturbed_starts,
                                           project_on_contacts)

pytestmark = recorded_walk.needs_data
SEED = 20261221


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """(the optimised walk at N = 12, biped7's model)."""
    motion = recorded_walk.optimised_walk(tmp_path_factory.mktemp("walk")).output("optimise").optimised
    assert motion.converged
    return motion, load_multibody(motion.robot)


def _points(mb, q, names):
    data = mb.new_data()
    pin.computeJointJacobians(mb.model, data, q)
    pin.updateFramePlacements(mb.model, data)
    p = np.array([data.oMf[mb.contact_frame[n]].translation for n in names])
    J = np.array([pin.getFrameJacobian(mb.model, data, mb.contact_frame[n], pin.LOCAL_WORLD_ALIGNED)[:3]
                  for n in names])
    return p, J


def test_the_walk_starts_on_the_right_heel_and_left_toe_with_the_left_heel_resting(walk):
    motion, mb = walk
    assert dict(zip(motion.contact_names, active_at_start(motion))) == {
        "left_toe": True, "left_heel": False, "right_toe": False, "right_heel": True}
    p, _ = _points(mb, motion.q[0], ["left_heel"])
    assert abs(p[0, 2]) <= 1e-9          # unloaded, but on the floor: what the resting rule is for


def test_a_seed_gives_the_same_starts_and_another_seed_others(walk):
    motion, mb = walk
    a = draw_perturbed_starts(mb, motion, 5, 0.1, SEED)
    b = draw_perturbed_starts(mb, motion, 5, 0.1, SEED)
    c = draw_perturbed_starts(mb, motion, 5, 0.1, SEED + 1)
    assert [s.label for s in a.starts] == [f"perturbed-{i}" for i in range(1, 6)]
    assert all(np.array_equal(x.q0, y.q0) and np.array_equal(x.v0, y.v0) for x, y in zip(a.starts, b.starts))
    assert all(np.abs(x.q0 - y.q0).max() > 1e-4 for x, y in zip(a.starts, c.starts))


def test_the_stance_contacts_stay_where_the_motion_holds_them_and_do_not_move(walk):
    motion, mb = walk
    held = ["left_toe", "right_heel"]
    p_ref, _ = _points(mb, motion.q[0], held)
    for start in draw_perturbed_starts(mb, motion, 5, 0.1, SEED).starts:
        p, J = _points(mb, start.q0, held)
        assert np.abs(p[:, [0, 2]] - p_ref[:, [0, 2]]).max() <= 1e-10           # x and z [m]
        assert np.abs(np.einsum("fri,i->fr", J, start.v0)[:, [0, 2]]).max() <= 1e-9  # [m/s]


def test_no_start_puts_a_contact_point_into_the_floor(walk):
    motion, mb = walk
    names = list(motion.contact_names)
    for start in draw_perturbed_starts(mb, motion, 5, 0.1, SEED).starts:
        p, _ = _points(mb, start.q0, names)
        assert p[:, 2].min() >= -FLOOR_TOLERANCE_M


def test_each_start_is_the_nearest_one_that_keeps_the_contacts(walk):
    """Lagrange's condition of min ‖W (q − q_drawn)‖² s.t. the held rows: W²(q₀ − q_drawn) lies in
    the row space of the held rows' Jacobian at q₀ (W² = 1 on a joint, 1/BASE_WEIGHT on the base)."""
    motion, mb = walk
    q, v = np.asarray(motion.q), np.asarray(motion.v)
    amp = 0.5 * np.concatenate([q.max(0) - q.min(0), v.max(0) - v.min(0)])
    w2 = np.ones(mb.nv)
    w2[list(mb.base_index)] = 1.0 / BASE_WEIGHT
    for start in draw_perturbed_starts(mb, motion, 5, 0.1, SEED).starts:
        assert np.abs(start.draw).max() <= 1.0
        drawn = q[0] + 0.1 * amp[:mb.nq] * start.draw[:mb.nq]
        p, J = _points(mb, start.q0, ["left_toe", "right_heel", *start.resting])
        A = np.vstack([J[0, [0, 2]], J[1, [0, 2]]] + [J[2 + i, [2]] for i in range(len(start.resting))])
        g = w2 * (start.q0 - drawn)
        coef = np.linalg.lstsq(A.T, g, rcond=None)[0]
        assert np.linalg.norm(A.T @ coef - g) <= 1e-8 * max(np.linalg.norm(g), 1e-12)
        assert np.abs(start.dq[list(mb.motor_index)]).max() >= 0.02 * amp[list(mb.motor_index)].max()


def test_a_projection_that_does_not_converge_is_refused_naming_the_contacts(walk):
    motion, mb = walk
    q = np.asarray(motion.q[0]).copy()
    q[list(mb.motor_index)] += 3.0          # a leg folded past anything the stance can keep
    with pytest.raises(ValueError, match=r"left_toe, right_heel.*could not be put back"):
        project_on_contacts(mb, motion, q, np.zeros(mb.nv), max_iterations=2)


def test_draws_whose_contacts_cannot_be_put_back_are_counted_and_skipped(walk, monkeypatch):
    """A motion that does not hold its own contacts (a thesis method's) can leave stance points
    no nearby configuration reaches: such draws are skipped and counted, and when too few starts
    are found the draw says so instead of stopping the stage."""
    import pipeline.sim.perturbed_starts as ps
    motion, mb = walk
    unfailing = draw_perturbed_starts(mb, motion, 4, 0.1, SEED)
    real, calls = ps.project_on_contacts, []

    def first_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise ValueError("could not be put back")
        return real(*args, **kwargs)

    monkeypatch.setattr(ps, "project_on_contacts", first_fails)
    drawn = draw_perturbed_starts(mb, motion, 3, 0.1, SEED)
    assert (len(drawn.starts), drawn.unprojected, drawn.requested) == (3, 1, 3)
    # the skipped draw consumed its random numbers: the starts are the seed's 2nd, 3rd, 4th draws
    for start, expected in zip(drawn.starts, unfailing.starts[1:]):
        np.testing.assert_array_equal(start.draw, expected.draw)

    def always_fails(*args, **kwargs):
        raise ValueError("could not be put back")

    monkeypatch.setattr(ps, "project_on_contacts", always_fails)
    drawn = draw_perturbed_starts(mb, motion, 3, 0.1, SEED, max_draws=7)
    assert (len(drawn.starts), drawn.unprojected, drawn.discarded, drawn.requested) == (0, 7, 0, 3)


@pytest.mark.parametrize("count, fraction, match", [(-1, 0.1, "must be ≥ 0"), (3, 0.0, "in \\(0, 1\\]"),
                                                    (3, 1.5, "in \\(0, 1\\]")])
def test_bad_settings_are_refused(walk, count, fraction, match):
    motion, mb = walk
    with pytest.raises(ValueError, match=match):
        draw_perturbed_starts(mb, motion, count, fraction, SEED)


def test_the_track_stage_runs_every_start_and_counts_its_survivors(walk):
    from stages.track import TrackParams, run
    motion, _ = walk

    class Out:
        optimised = motion

    class Ctx:
        logs: list = []

        def log(self, m):
            self.logs.append(m)

        def progress(self, *a, **k):
            import contextlib

            class Bar:
                def advance(self, *a, **k):
                    pass
            return contextlib.nullcontext(Bar())

    params = TrackParams(kp_nm_per_rad=50.0, kd_nm_s_per_rad=0.18, cycles=1, perturbed_starts=2,
                         perturbation_seed=SEED, log_every=20,
                         motor_gains={"left_ankle": (5.0, 0.02), "right_ankle": (5.0, 0.02)})
    ctx = Ctx()
    out = run(params, {"optimise": Out()}, ctx)
    assert [p.start.label for p in out.perturbed] == ["perturbed-1", "perturbed-2"]
    assert out.perturbation_seed == SEED and out.perturbation_fraction == 0.1
    drawn = draw_perturbed_starts(load_multibody(motion.robot), motion, 2, 0.1, SEED)
    for run_, start in zip(out.perturbed, drawn.starts):
        assert np.array_equal(run_.start.q0, start.q0)
        assert np.abs(run_.result.run.q[0] - start.q0).max() <= 1e-9    # the run began there
    survivors = out.perturbed_survivors(1)
    assert survivors == sum(p.result.cycles >= 1 for p in out.perturbed)
    assert any("perturbed starts (seed 20261221" in m for m in ctx.logs)


def test_discard_resting_redraws_the_starts_that_come_to_rest_and_counts_them(walk):
    """With ``discard_resting`` the starts are the same seed's draws that rest on no inactive point,
    in draw order, and the draws skipped for resting are counted."""
    motion, mb = walk
    every = draw_perturbed_starts(mb, motion, 20, 0.1, SEED)
    kept = [s for s in every.starts if not s.resting]
    assert 0 < len(kept) < 20                          # the walk's left heel rests on some draws
    last = every.starts.index(kept[-1])
    only = draw_perturbed_starts(mb, motion, len(kept), 0.1, SEED, discard_resting=True)
    assert all(s.resting == () for s in only.starts)
    assert all(np.array_equal(a.q0, b.q0) and np.array_equal(a.v0, b.v0) for a, b in zip(only.starts, kept))
    assert only.resting_discarded == sum(1 for s in every.starts[:last + 1] if s.resting)
    assert every.resting_discarded == 0
