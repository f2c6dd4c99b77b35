"""The core field in the tangent space of the contacts (``pipeline.field.contact_tangent``), the
event-timed touchdown of the core's linearisation (``core_linearise``, ``touchdown = "event"``) and
the pull-back law over states whose dimension changes (``pullback``).

The tap dancer's motion is ``tapdance-small-quick``'s optimised core motion (N = 200), the walk
biped7's recorded walk at N = 12, each built by the engine in a temporary cache.
"""
from __future__ import annotations


import numpy as np
import pytest

import recorded_walk
from pipeline.field.contact_tangent import hold_rows, tangent_basis, tangent_cycle
from pipeline.field.core_linearise import ContactDynamics, linearise_core_cycle, without
from pipeline.field.local_affine import LocalFieldSettings, amplitude, fit_local_field
from pipeline.field.pullback import pullback_law, stack
from pipeline.robots.multibody import load_multibody
from isolated_run import run_until


def _engine(root, experiment: str, chain: str):
    return run_until(root, experiment, "optimise", chain)


class Model:
    """A motion, its schedule and model, its cycles (fixed and event touchdowns) in full and field
    coordinates and their tangent models."""

    def __init__(self, motion, schedule, touchdowns=("fixed", "event")):
        self.motion, self.schedule = motion, schedule
        self.mb = mb = load_multibody(motion.robot)
        self.dyn = ContactDynamics(mb, tuple(motion.contact_names), schedule)
        self.keep = tuple(c for c in range(mb.nq + mb.nv) if c != mb.base_index[0])
        self.cycle, self.lin, self.tangent = {}, {}, {}
        for td in touchdowns:
            self.cycle[td] = linearise_core_cycle(mb, motion, schedule, touchdown=td)
            self.lin[td] = without(self.cycle[td], mb.base_index[0])
            self.tangent[td] = tangent_cycle(self.dyn, self.cycle[td], self.lin[td], self.keep)


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    r = _engine(tmp_path_factory.mktemp("tap"), "tapdance-small-quick", "tapdance")
    return Model(r.output("optimise").optimised, r.output("contact_schedule"))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    if not recorded_walk.DATA.exists():
        pytest.skip("../shared/data/mocap is not on this machine")
    r = recorded_walk.optimised_walk(tmp_path_factory.mktemp("walk"))
    return Model(r.output("optimise").optimised, r.output("gait_schedule"), touchdowns=("fixed",))


def _rows_on(model: Model, i: int, mode: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    x = model.cycle["fixed"].x_ref[i]
    mb = model.mb
    G = hold_rows(model.dyn, x[:mb.nq], x[mb.nq:], int(model.cycle["fixed"].mode[i]) if mode is None else mode)
    return G, x


def test_the_hold_rows_are_the_derivatives_of_the_held_points_height_and_velocity(tap):
    # central differences of the held foot's z and of its velocity J v, against the rows
    mb, dyn = tap.mb, tap.dyn
    G, x = _rows_on(tap, 37)
    q, v = x[:mb.nq], x[mb.nq:]

    def held(q_, v_):
        import pinocchio as pin
        pin.framesForwardKinematics(mb.model, dyn.data, q_)
        J, _ = dyn.rows(q_, v_, 0, velocity_terms=False)
        foot = dyn.data.oMf[dyn.frames[0]].translation[2]
        return np.concatenate([[foot], J @ v_])
    h = 1e-6
    fd = np.stack([(held(q + h * e[:mb.nq], v + h * e[mb.nq:]) - held(q - h * e[:mb.nq], v - h * e[mb.nq:])) / (2 * h)
                   for e in np.eye(mb.nq + mb.nv)], axis=1)
    assert G.shape == (3, 8)            # the right foot's height, its x and z velocities
    assert np.abs(G - fd).max() <= 1e-8


def test_the_tap_dancers_tangent_space_is_its_two_angles_and_their_rates(tap):
    # single stance on a point foot: of the 7 field coordinates (z, tilt, head, ẋ, ż, tilt', head'),
    # the foot's height and its two velocities fix 3, leaving 4 — the two-link model's state. In
    # full coordinates (base x kept) 5: the base's x is then free too (where the foot stands on the
    # floor is a state), and its hold rows do not involve it
    tangent = tap.tangent["fixed"]
    assert set(tangent.dims) == {4} and tangent.size == 200
    full = tangent_basis(tap.dyn, tap.cycle["fixed"].x_ref[150], 1, tuple(range(8)))
    assert full.shape == (8, 5)
    for i in (0, 99, 100, 150, 199):
        G, _ = _rows_on(tap, i)
        T = tangent.basis[i]
        assert np.abs(G[:, list(tap.keep)] @ T).max() <= 1e-13 * np.abs(G).max()
        assert np.abs(T.T @ T - np.eye(4)).max() <= 1e-13


def test_the_walks_tangent_dimension_follows_its_supports(walk):
    # biped7 (17 field coordinates): double support on two points 11, a heel 14, a flat foot
    # (heel point + toe roller) 12; every basis satisfies its rows to round-off
    tangent = walk.tangent["fixed"]
    cycle = walk.cycle["fixed"]
    by_mode = {}
    for i in range(cycle.size):
        by_mode.setdefault(walk.schedule.modes[int(cycle.mode[i])].name, set()).add(tangent.dims[i])
        G, _ = _rows_on(walk, i)
        assert np.abs(G[:, list(walk.keep)] @ tangent.basis[i]).max() <= 1e-12 * np.abs(G).max()
    assert by_mode == {"right heel + left toe": {11}, "right heel": {14}, "right flat": {12},
                       "right toe + left heel": {11}, "left flat": {12}}


def test_the_reduced_model_reproduces_the_full_one_on_consistent_perturbations(tap):
    # T_{i+1} Ã_i T_iᵀ δx = A_i δx for δx in span T_i: inside a mode to 5.1e-6 of |A_i T_i| (the
    # integration's drift off the holds), across a touchdown timed by the event to 6.6e-8; a
    # touchdown at the reference instant instead leaves the landing foot off the floor, 2.7e-2
    for td, at_switch in (("fixed", (1e-2, 5e-2)), ("event", (0.0, 1e-6))):
        leak, sw = tap.tangent[td].leak, tap.cycle[td].switch_after
        assert leak[~sw].max() <= 2e-5
        assert at_switch[0] <= leak[sw].min() and leak[sw].max() <= at_switch[1]
    lin, tangent = tap.lin["event"], tap.tangent["event"]
    rng = np.random.default_rng(3)
    for i in (10, 99, 199):
        dx = tangent.basis[i] @ rng.standard_normal(4)
        T1 = tangent.basis[(i + 1) % 200]
        assert np.abs(T1 @ tangent.A[i] @ (tangent.basis[i].T @ dx) - lin.A[i] @ dx).max() \
            <= 1e-5 * np.abs(lin.A[i] @ dx).max()


def test_an_event_timed_touchdown_puts_a_perturbed_landing_foot_on_the_floor(tap):
    # a tilt of 1 mrad at the last knot before a touchdown: the fixed-time step holds the landing
    # foot where it is at the reference instant (25 µm off the floor), the event-timed step
    # lands it (height 0 to first order: < 1e-3 of that)
    mb, dyn, cycle = tap.mb, tap.dyn, tap.cycle["event"]
    i = int(np.nonzero(cycle.touchdown_after)[0][0])
    after = (int(cycle.mode[i]) + 1) % 2
    Jz = dyn.landing_rows(cycle.x_ref[(i + 1) % cycle.size][:mb.nq], int(cycle.mode[i]), after)
    assert Jz.shape == (1, mb.nv)
    G = np.hstack([Jz, np.zeros_like(Jz)])
    direction = np.zeros(mb.nq + mb.nv)
    direction[2] = 1e-3                                      # the tilt [rad]
    held = abs((G @ tap.cycle["fixed"].A[i] @ direction).item())
    landed = abs((G @ cycle.A[i] @ direction).item())
    assert 2e-5 <= held <= 1e-4 and landed <= 1e-3 * held
    assert -0.06 <= cycle.landing_speed_m_s[i] <= -0.04      # the foot lands at 0.047 m/s
    assert np.array_equal(np.isnan(cycle.landing_speed_m_s), ~cycle.touchdown_after)


def test_the_event_timed_core_cycle_has_the_two_link_models_multipliers(tap):
    # the same physics in two sets of coordinates: the two-link model (minimal coordinates, RK4,
    # event-timed impacts) has open-loop multipliers 1.919e5 and 1.854e3; the core's event-timed
    # cycle in its tangent space 1.924e5 and 1.853e3, the fixed-time one 7.45e5 and 3.85e3
    from pipeline.field.linearise import linearise_cycle
    from pipeline.robots.model import load_robot
    two = linearise_cycle(load_robot(tap.motion.robot), tap.motion)

    def multipliers(A, n):
        phi = np.eye(n)
        for a in A:
            phi = a @ phi
        return np.sort(np.abs(np.linalg.eigvals(phi)))[::-1][:2]
    ref = multipliers(two.A, 4)
    event = multipliers(tap.tangent["event"].A, 4)
    fixed = multipliers(tap.tangent["fixed"].A, 4)
    assert np.all(np.abs(event / ref - 1.0) <= 0.01)
    assert fixed[0] >= 3.0 * ref[0] and fixed[1] >= 1.8 * ref[1]


def test_the_pullback_on_the_reduced_tap_dancer_attracts_at_a_long_horizon(tap):
    # ε 1, velocity weight 0.3 (the [fit_core_field] defaults) on the event-timed tangent model:
    # j = 100 (0.63 s, half a cycle) attracts, multiplier 0.0024 with |K| ≤ 376 N·m per unit;
    # the full-coordinate law has the same multiplier with |K| up to 1.5e4 (gain on the off-floor
    # directions); j = 20 does not attract (13.7)
    settings = LocalFieldSettings(j=100)
    field = fit_local_field(tap.lin["event"], tap.keep, tap.mb.nq - 1, tap.mb.torque_limit, settings,
                            tangent=tap.tangent["event"])
    assert field.closed_loop_multiplier <= 0.01
    assert field.gains.shape == (200, 1, 7) and np.abs(field.gains).max() <= 500.0
    # the gains read only the tangent space: zero on the foot's height and velocities' directions
    G, _ = _rows_on(tap, 40)
    off = np.linalg.pinv(G[:, list(tap.keep)])                 # (7, 3): directions off the manifold
    assert np.abs(field.gains[40] @ off).max() <= 1e-9 * np.abs(field.gains[40]).max()
    short = fit_local_field(tap.lin["event"], tap.keep, tap.mb.nq - 1, tap.mb.torque_limit,
                            LocalFieldSettings(j=20), tangent=tap.tangent["event"])
    assert short.closed_loop_multiplier >= 5.0


def test_the_law_over_changing_dimensions_has_the_derivative_of_its_first_inputs(walk):
    # a stack across the walk's supports (dimensions 11, 14, 12, …): the first gain is the
    # derivative of the law's first inputs, and the stack's blocks have the points' dimensions
    tangent, lin = walk.tangent["fixed"], walk.lin["fixed"]
    w = 1.0 / amplitude(lin.x_ref)
    st = stack(tangent, 0, 8)
    assert st.sizes == tangent.dims[1:9] and len(set(st.sizes)) > 1
    law = pullback_law(st, [w[:, None] * tangent.basis[k] for k in range(1, 9)], 1.0)
    K = law.first_gain
    r0 = tangent.dims[0]
    assert K.shape == (6, r0)
    h = 1e-6
    fd = np.stack([(law.inputs(h * e)[:6] - law.inputs(-h * e)[:6]) / (2 * h) for e in np.eye(r0)], axis=1)
    assert np.abs(K - fd).max() <= 1e-6 * max(1.0, np.abs(fd).max())
    with pytest.raises(ValueError, match="change dimension"):
        law.predicted(np.zeros(r0), law.inputs(np.zeros(r0)))


def test_an_event_touchdown_is_refused_where_the_landing_contact_does_not_approach(walk):
    # biped7's walk: the right toe comes down on a flat foot moving up, +0.79 m/s at N = 12
    # (+0.0039 m/s at the experiment's N = 40), the heels and the left toe at −0.21 to −0.28 m/s;
    # a touchdown whose landing contact moves away from the floor has no event to linearise across
    speeds = walk.cycle["fixed"].landing_speed_m_s
    touch = walk.cycle["fixed"].touchdown_after
    assert np.all(np.isfinite(speeds[touch])) and np.all(np.isnan(speeds[~touch]))
    assert touch.sum() == 4 and speeds[touch].max() > 0.5 and np.sort(speeds[touch])[-2] < -0.1
    with pytest.raises(ValueError, match="not towards the floor"):
        linearise_core_cycle(walk.mb, walk.motion, walk.schedule, touchdown="event")
