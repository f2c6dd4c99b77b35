"""How large a perturbed start is in energy (``pipeline.sim.start_energy``): the tap dancer's
±10 % box at mid-stance against the same box at its touchdown knot, on the quick core motion."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.sim.perturbed_starts import draw_perturbed_starts
from pipeline.sim.start_energy import energy_spread, mechanical_energy_j
from test_core_hybrid import Tap

SEED = 20261215


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    return Tap(tmp_path_factory.mktemp("tap"))


def test_the_energy_is_kinetic_plus_gravitational(tap):
    mb, q, v = tap.mb, np.asarray(tap.motion.q[10], float), np.asarray(tap.motion.v[10], float)
    data = mb.new_data()
    M = pin.crba(mb.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert mechanical_energy_j(mb, q, v) == pytest.approx(
        0.5 * v @ M @ v + pin.computePotentialEnergy(mb.model, data, q), rel=0, abs=1e-12)
    lifted = q.copy()
    lifted[mb.base_index[1]] += 0.1                      # 0.1 m higher: m g × 0.1 m more
    mass = sum(inertia.mass for inertia in mb.model.inertias)
    assert mechanical_energy_j(mb, lifted, v) - mechanical_energy_j(mb, q, v) == pytest.approx(
        mass * 9.81 * 0.1, rel=1e-9)


def test_the_box_at_mid_stance_is_a_smaller_disturbance_than_at_the_touchdown(tap):
    """The same ±10 % box: at mid-stance (kinetic energy 0.5 mJ) the draws move the energy by
    ±2.5 mJ at most; at the touchdown (53 mJ, draws resting on the lifting foot redrawn) by up to
    18 mJ — the tipping barrier is 2.7 mJ."""
    mid = energy_spread(tap.mb, tap.motion, 50, [(s.q0, s.v0) for s in
                                                  draw_perturbed_starts(tap.mb, tap.motion, 100, 0.1, SEED,
                                                                        knot=50).starts])
    touchdown = energy_spread(tap.mb, tap.motion, 0, [(s.q0, s.v0) for s in draw_perturbed_starts(
        tap.mb, tap.motion, 100, 0.1, SEED, discard_resting=True).starts])
    assert mid.orbit_kinetic_mj == pytest.approx(0.50, abs=0.01)
    assert touchdown.orbit_kinetic_mj == pytest.approx(53.0, abs=0.5)
    assert np.abs(mid.changes_mj).max() < 2.6 and np.abs(touchdown.changes_mj).max() > 18.0
    assert np.abs(touchdown.changes_mj).mean() > 5 * np.abs(mid.changes_mj).mean()
    assert mid.text().startswith("the starts change the mechanical energy by -2.")
    assert energy_spread(tap.mb, tap.motion, 50, []).text() == ""


def test_the_pybullet_survivor_row_says_how_large_its_starts_were(tap):
    from types import SimpleNamespace

    from pipeline.report.recorded_walk_criteria import _energy_text, field_criteria
    starts = draw_perturbed_starts(tap.mb, tap.motion, 3, 0.1, SEED, knot=50).starts

    def walk(label, q0, v0, cycles):
        return SimpleNamespace(label=label, cycles=cycles, speed_ratio=1.0, travel_m=0.0,
                               run=SimpleNamespace(q=np.array([q0]), v=np.array([v0]), fell=False,
                                                   fall_time_s=float("nan"), fall_reason=""))
    runs = (walk("reference", tap.motion.q[0], tap.motion.v[0], 30),) + tuple(
        walk(s.label, s.q0, s.v0, 30) for s in starts)
    validation = SimpleNamespace(runs={"field": runs, "clocked": runs}, cycles_asked=34, perturbation_seed=SEED,
                                 perturbation_fraction=0.1, perturbation_discarded=0, perturbation_requested=3,
                                 perturbation_knot=50, survivors=lambda c, n: 3)
    text = _energy_text(tap.mb, tap.motion, validation)
    assert text == energy_spread(tap.mb, tap.motion, 50, [(s.q0, s.v0) for s in starts]).text() != ""
    params = SimpleNamespace(field_min_cycles=30, min_perturbed_survivors=19, robustness_gating=True)
    row = {c.id: c for c in field_criteria(params, validation, "none", None, 1.267, text)}[
        "pybullet.field.perturbed_survivors"]
    assert "every coordinate of the state at knot 50 (in the first phase) within ±0.1" in row.description
    assert "; the starts change the mechanical energy by " in row.description
    assert row.value == 3 and row.threshold == 3 and row.passed
