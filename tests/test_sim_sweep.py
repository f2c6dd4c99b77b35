"""The sweep machinery: the batched stance flow and hybrid closed loop against the per-state
reference, seeded starts, backends that agree, pushes and scaled masses and friction in PyBullet.

Controllers here are simple laws written for the test (zero torque, a PD law on the head), so the
claims do not depend on a fitted field.
"""
from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pipeline.field.attractor import AttractorField
from pipeline.polynomials import monomial_exponents
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.sim import flow
from pipeline.sim.batch_flow import BatchFlow
from pipeline.sim.batch_hybrid import simulate_batch
from pipeline.sim.bullet import HEAD_LINK, LEG_LINK, BulletSettings, _build_world
from pipeline.sim.disturbances import ModelScale, Push
from pipeline.sim.hybrid import HybridSimSettings, simulate_hybrid
from pipeline.sim.starts import amplitude, corner_starts, random_starts
from pipeline.sim.sweep import SweepBackend, chunks, run_tasks
from pipeline.sim.trials import hybrid_sweep

ROBOT = "tapdance_small"
CONTROL_PERIOD_S = 1.2666 / 200


def head_pd(x: np.ndarray) -> np.ndarray:
    """Hold the head at θ2 = 0 (2 N·m/rad, 0.1 N·m·s/rad), for one (4,) or many (n, 4) states."""
    x = np.asarray(x)
    return -2.0 * x[..., 1] - 0.1 * x[..., 3]


def zero_torque(x: np.ndarray) -> np.ndarray:
    return np.zeros(np.asarray(x).shape[:-1])


def head_pd_biased(x: np.ndarray) -> np.ndarray:
    """The head PD law with a constant 0.05 N·m added."""
    return head_pd(x) + 0.05


def cycle(samples: int = 200) -> np.ndarray:
    """(samples, 4) a rocking cycle of ±0.07 rad tilt and ±0.1 rad head, θ1(0) = 0."""
    w = 2 * np.pi / 1.2666
    t = np.arange(samples) * 1.2666 / samples
    return np.column_stack([0.07 * np.sin(w * t), -0.1 * np.sin(w * t),
                            0.07 * w * np.cos(w * t), -0.1 * w * np.cos(w * t)])


def rocking_starts(count: int, seed: int) -> np.ndarray:
    """Seeded starts at the guard rocking from foot to foot (some fast enough to tip over)."""
    rng = np.random.default_rng(seed)
    return np.column_stack([np.zeros(count), rng.uniform(-0.2, 0.2, count),
                            rng.uniform(0.3, 0.9, count), rng.uniform(-1.0, 1.0, count)])


@pytest.mark.parametrize("name", ["tapdance_small", "tapdance_large_heavy"])
def test_the_batched_stance_flow_equals_the_pinocchio_flow_on_seeded_states(name):
    robot = load_robot(name)
    bf = BatchFlow(robot)
    rng = np.random.default_rng(3)
    data = robot.new_data()
    worst = 0.0
    for side in (RIGHT, LEFT):
        x = np.column_stack([side * rng.uniform(0, 0.4, 50), rng.uniform(-1.4, 1.4, 50),
                             rng.uniform(-3, 3, 50), rng.uniform(-10, 10, 50)])
        u = rng.uniform(-1.5, 1.5, 50)
        got = bf.evaluate(np.full(50, side), x, u)
        for i in range(50):
            ref = flow.flow(robot, data, side, x[i], float(u[i]))
            worst = max(worst, np.abs(got.f[i] - ref.f).max(), np.abs(got.lam[i] - ref.lam).max())
        step = bf.rk4(np.full(50, side), x, u, 0.002)
        for i in range(0, 50, 7):
            ref = flow.rk4_step(robot, data, side, x[i], float(u[i]), 0.002).x
            worst = max(worst, np.abs(step[i] - ref).max())
    assert worst <= 1e-9


def test_a_body_the_two_body_form_does_not_describe_is_refused_with_the_error_measured(monkeypatch):
    robot = load_robot(ROBOT)
    real = flow.flow
    monkeypatch.setattr(flow, "flow", lambda r, d, s, x, u, derivatives=False:
                        flow.FlowEval(f=real(r, d, s, x, u).f * 1.01, lam=real(r, d, s, x, u).lam))
    with pytest.raises(ValueError, match=r"tapdance_small: the batched two-body stance flow differs"):
        BatchFlow(robot)


@pytest.mark.parametrize("controller", [head_pd, head_pd_biased], ids=["head PD", "biased head PD"])
def test_the_lockstep_batch_reproduces_the_one_start_hybrid_loop(controller):
    """Same falls, fall times, cycles and switch instants as ``simulate_hybrid`` run one by one."""
    robot = load_robot(ROBOT)
    x0 = rocking_starts(6, seed=4)
    settings = HybridSimSettings(duration_s=0.5, step_s=CONTROL_PERIOD_S / 3,
                                 control_period_s=CONTROL_PERIOD_S, log_every=1)
    batch = simulate_batch(robot, controller, x0, settings, cycle())
    impacts = 0
    for i, o in enumerate(batch):
        r = simulate_hybrid(robot, lambda x: float(controller(x)), x0[i], settings, label="one",
                            controller_name="test", x_ref=cycle())
        assert o.fell == r.fell
        if r.fell:
            assert abs(o.fall_time_s - r.fall_time_s) <= settings.step_s + 1e-12
        # the one-start loop's log ends at the start of its last step: a switch inside that step
        # is the batch's alone
        sw = o.switch_times_s[o.switch_times_s <= r.t_s[-1]]
        assert len(sw) == len(r.switch_times_s) and len(o.switch_times_s) - len(sw) <= 1
        # the one-start loop reads its switches off the logged θ1 by linear interpolation inside a
        # step (the post-impact end of the step lies on the new foot's path); the batch locates
        # the guard itself: they agree to a tenth of a step
        assert np.abs(sw - r.switch_times_s).max(initial=0) <= settings.step_s / 10
        impacts += len(o.switch_times_s)
    assert impacts >= 6


def test_random_starts_are_seeded_inside_the_box_and_corners_are_its_16_vertices():
    x_ref = cycle()
    amp = amplitude(x_ref)
    a = random_starts(x_ref, 100, 0.1, seed=7)
    b = random_starts(x_ref, 100, 0.1, seed=7)
    c = random_starts(x_ref, 100, 0.1, seed=8)
    xa = np.array([x for _, x in a])
    assert np.array_equal(xa, np.array([x for _, x in b]))
    assert not np.allclose(xa, np.array([x for _, x in c]))
    off = (xa - x_ref[0]) / (0.1 * amp)
    assert np.abs(off).max() <= 1.0 and np.abs(off).max() > 0.95
    # every coordinate is spread over the box, both signs about equally (uniform: mean ≈ 0)
    assert np.all(np.abs(off.mean(axis=0)) < 0.2) and np.all(off.std(axis=0) > 0.5)
    corners = np.array([x for _, x in corner_starts(x_ref, 0.1)])
    signs = np.round((corners - x_ref[0]) / (0.1 * amp))
    assert len({tuple(s) for s in signs}) == 16 and set(np.unique(signs)) == {-1.0, 1.0}


def test_chunks_keep_order_and_split_evenly():
    parts = chunks(list(range(10)), 3)
    assert parts == [[0, 1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert chunks([1, 2], 5) == [[1], [2]]


def _square(v: int) -> int:
    return v * v


def test_the_process_pool_returns_results_in_task_order():
    got = run_tasks(_square, list(range(7)), SweepBackend("process", workers=2))
    assert got == [v * v for v in range(7)]


def test_a_hybrid_sweep_gives_identical_outcomes_serially_and_on_a_process_pool():
    starts = [(f"s{i}", x) for i, x in enumerate(rocking_starts(40, seed=9))]
    settings = HybridSimSettings(duration_s=1.5, step_s=CONTROL_PERIOD_S / 2,
                                 control_period_s=CONTROL_PERIOD_S)
    serial = hybrid_sweep(ROBOT, head_pd, starts, settings, cycle(), SweepBackend("serial"))
    pool = hybrid_sweep(ROBOT, head_pd, starts, settings, cycle(), SweepBackend("process", workers=2))
    assert [o.label for o in pool] == [s for s, _ in starts]
    for a, b in zip(serial, pool):
        assert (a.fell, a.cycles, a.fall_reason) == (b.fell, b.cycles, b.fall_reason)
        assert np.array_equal(a.x_end, b.x_end) and np.array_equal(a.switch_times_s, b.switch_times_s)
    assert 0 < sum(o.fell for o in serial) < len(serial)   # the starts discriminate


def pd_field() -> AttractorField:
    """The head PD law written as a degree-1 field (a package type, so any worker can load it)."""
    exps = monomial_exponents(4, 1)
    coef = np.zeros(len(exps))
    coef[[i for i, e in enumerate(exps) if e[1] == 1][0]] = -2.0
    coef[[i for i, e in enumerate(exps) if e[3] == 1][0]] = -0.1
    return AttractorField(degree=1, exponents=exps, x_mean=np.zeros(4), x_scale=np.ones(4),
                          coefficients=coef, ridge=0.0, fit_rms_nm=0.0, n_pairs=0,
                          reference_x=cycle(), reference_u_nm=np.zeros(200), source_method="test",
                          settings={})


def test_a_sweep_on_a_local_ray_instance_gives_the_serial_results():
    """Ray 2.60 has no local mode any more: a one-CPU local instance is started and shut down."""
    ray = pytest.importorskip("ray")
    head_pd = pd_field()
    assert np.allclose(head_pd(rocking_starts(3, 1)), globals()["head_pd"](rocking_starts(3, 1)))
    starts = [(f"s{i}", x) for i, x in enumerate(rocking_starts(34, seed=9))]
    settings = HybridSimSettings(duration_s=1.0, step_s=CONTROL_PERIOD_S / 2,
                                 control_period_s=CONTROL_PERIOD_S)
    serial = hybrid_sweep(ROBOT, head_pd, starts, settings, cycle(), SweepBackend("serial"))
    on_ray = hybrid_sweep(ROBOT, head_pd, starts, settings, cycle(), SweepBackend("ray", workers=1))
    assert not ray.is_initialized()   # the sweep shut down the instance it started
    for a, b in zip(serial, on_ray):
        assert (a.label, a.fell, a.cycles) == (b.label, b.fell, b.cycles)
        assert np.array_equal(a.x_end, b.x_end)


def test_model_scales_change_pybullet_masses_inertias_and_friction():
    settings = BulletSettings(duration_s=0.1, control_period_s=CONTROL_PERIOD_S)
    client = p.connect(p.DIRECT)
    try:
        nominal, plane = _build_world(client, ROBOT, settings)
        m_leg, _, i_leg = p.getDynamicsInfo(nominal, LEG_LINK, physicsClientId=client)[:3]
        m_head = p.getDynamicsInfo(nominal, HEAD_LINK, physicsClientId=client)[0]
        body, plane = _build_world(client, ROBOT, settings, ModelScale(1.1, 0.9, 0.7))
        leg = p.getDynamicsInfo(body, LEG_LINK, physicsClientId=client)
        head = p.getDynamicsInfo(body, HEAD_LINK, physicsClientId=client)
        floor = p.getDynamicsInfo(plane, -1, physicsClientId=client)
    finally:
        p.disconnect(client)
    assert leg[0] == pytest.approx(1.1 * m_leg) and head[0] == pytest.approx(0.9 * m_head)
    assert np.allclose(leg[2], 1.1 * np.array(i_leg))
    # PyBullet multiplies the two coefficients: the plane holds 1, the links μ × the scale
    assert floor[1] == 1.0 and leg[1] == pytest.approx(0.7 * settings.friction_mu)


def test_a_push_comes_at_its_phase_after_the_switch_and_changes_only_what_follows():
    from pipeline.sim.bullet import simulate_pybullet
    x0 = np.array([0.0, 0.0, 0.9, 0.0])
    settings = BulletSettings(duration_s=2.0, control_period_s=CONTROL_PERIOD_S, log_every=1)
    events: dict = {}
    ref = simulate_pybullet(ROBOT, head_pd, x0, settings, label="a", controller_name="t",
                            x_ref=cycle())
    push = Push(impulse_ns=0.05, after_switch=1, phase=0.1, period_s=0.5)
    pushed = simulate_pybullet(ROBOT, head_pd, x0, settings, label="b", controller_name="t",
                               x_ref=cycle(), push=push, events=events)
    assert ref.switch_times_s.size >= 1
    # timed from the step where θ1 passes +deadband after the first left → right crossing
    banded = ref.t_s[(ref.t_s > ref.switch_times_s[0]) & (ref.x[:, 0] > settings.switch_deadband_rad)][0]
    due = banded + push.phase * push.period_s
    assert due <= events["push_time_s"] <= due + settings.physics_step_s + 1e-12
    k = int(np.searchsorted(pushed.t_s, events["push_time_s"]))
    assert np.array_equal(ref.x[:k + 1], pushed.x[:k + 1])
    # 0.05 N·s on 3.3 kg: a body Δv of about 0.015 m/s, seen in the tilt rate at once
    assert np.abs(ref.x[k + 2:k + 4, 2] - pushed.x[k + 2:k + 4, 2]).max() > 0.05


POOL_SCRIPT = """
import os, sys, time
from pipeline.sim.sweep import SweepBackend, run_tasks
from test_sim_sweep import _sleep_and_report
run_tasks(_sleep_and_report, [sys.argv[1]] * 2, SweepBackend("process", workers=2))
"""


def _sleep_and_report(path: str) -> None:
    """A pool task: write this worker's pid into ``path``'s folder, then sleep a minute."""
    import os
    import time
    from pathlib import Path
    (Path(path) / f"{os.getpid()}.pid").write_text("")
    time.sleep(60)


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_pools_workers_end_when_the_run_that_started_them_is_killed(tmp_path):
    """Killing a run (SIGKILL: no clean-up) ends its pool's workers too, instead of leaving them
    computing their tasks."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), str(Path(__file__).parents[1])])}
    proc = subprocess.Popen([sys.executable, "-c", POOL_SCRIPT, str(tmp_path)], env=env)
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    workers = [int(f.stem) for f in tmp_path.glob("*.pid")]
    assert len(workers) == 2, "the pool's workers did not start"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        with open(f"/proc/{pid}/stat") as f:          # a zombie awaiting its reaper has ended
            return f.read().split(")")[-1].split()[0] != "Z"

    deadline = time.monotonic() + 10
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(w) for w in workers)
