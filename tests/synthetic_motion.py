"""A synthetic human for the solver tests: a one-harmonic rocking θ1 = 0.077 sin(ωt),
θ2 = −0.09 sin(ωt) over T = 1.27 s, with consistent markers, and the orbit problem built on it."""
from __future__ import annotations

import numpy as np

from pipeline.mocap.motion import MARKERS, HumanMotion
from pipeline.optimise import orbit
from pipeline.optimise.orbit_transcription import OrbitLimits, OrbitWeights
from pipeline.robots.model import load_robot
from pipeline.robots.tapdance_urdf import BODIES

PERIOD = 1.27
SAMPLES = 30
AMPLITUDE = np.array([0.077, -0.09])
OMEGA = 2 * np.pi / PERIOD


def sinusoid(t, derivative=0):
    """θ^(d)(t) of the synthetic human, (len(t), 2)."""
    t = np.asarray(t, dtype=float)[:, None]
    return AMPLITUDE * OMEGA ** derivative * np.sin(OMEGA * t + derivative * np.pi / 2)


def human_markers(theta):
    """Head top, belly and toes of the human two-link body for angles θ (F, 2), stance toe on the
    floor at ±w/2; world (x, y, z) with y = 0 [m]."""
    b = BODIES["human_2link"]
    w2, leg, upper = b.foot_spacing_m / 2, b.leg_length_m, 2 * b.head_com_m + 0.2
    out = np.zeros((theta.shape[0], len(MARKERS), 3))
    for f, (t1, t2) in enumerate(theta):
        side = 1.0 if t1 >= 0 else -1.0
        c, s = np.cos(t1), np.sin(t1)
        rot = lambda x, z: np.array([c * x + s * z, -s * x + c * z])
        base = np.array([side * w2, 0.0]) - rot(side * w2, 0.0)   # leg frame origin, stance toe pinned
        belly = base + rot(0.0, leg)
        head = belly + upper * np.array([np.sin(t1 + t2), np.cos(t1 + t2)])
        for m, p in zip(MARKERS, (head, belly, base + rot(w2, 0.0), base + rot(-w2, 0.0))):
            out[f, MARKERS.index(m)] = (p[0], 0.0, p[1])
    return out


def synthetic_human(samples: int = SAMPLES) -> HumanMotion:
    """The rocking human sampled ``samples`` times per cycle."""
    t = np.arange(samples) * PERIOD / samples
    frames_t = np.linspace(0.0, PERIOD, 41)
    frames_theta = sinusoid(frames_t)
    markers = human_markers(frames_theta)
    fourier_sin = np.zeros((2, 2))
    fourier_sin[1] = AMPLITUDE
    theta = sinusoid(t)
    return HumanMotion(
        source="synthetic/rocking.txt", period_s=PERIOD, t_s=t, theta_rad=theta,
        theta_dot_rad_s=sinusoid(t, 1), theta_ddot_rad_s2=sinusoid(t, 2),
        stance=np.where(theta[:, 0] >= 0, 1, -1).astype(np.int8),
        switch_times_s=np.array([0.0, PERIOD / 2]), fourier_cos=np.zeros((2, 2)),
        fourier_sin=fourier_sin, frame_t_s=frames_t, frame_theta_rad=frames_theta,
        frame_markers_m=markers, frame_toe_height_m=markers[:, 2:4, 2].copy(), stance_agreement=1.0,
        human_torque_nm=np.zeros(samples))


def orbit_problem(torque_limit_nm: float = 1.5, min_normal_force_n: float = 1.0):
    """The SQP's orbit problem for tapdance_small on the synthetic human."""
    robot = load_robot("tapdance_small")
    limits = OrbitLimits(torque_limit_nm=torque_limit_nm, min_normal_force_n=min_normal_force_n,
                         friction_mu=0.8, head_limits_rad=robot.head_limits_rad)
    return orbit.build(robot, synthetic_human(), limits, OrbitWeights())


def sampled_core_cycle(torque_limit_nm: float | None = None, min_normal_force_n: float = 1.0,
                       samples: int = SAMPLES):
    """The core's problem for tapdance_small on the synthetic human (its two stances), and its
    baseline on ``samples`` uniform samples (``pipeline.optimise.sampled_cycle``): (cycle, human)."""
    from pipeline.contact.from_stance import two_stance_schedule
    from pipeline.optimise.hybrid_orbit import MotionReference, baseline, build_problem
    from pipeline.optimise.sampled_cycle import sample_cycle
    from pipeline.optimise.transcription import TranscriptionLimits, TranscriptionWeights
    from pipeline.robots.multibody import load_multibody
    human = synthetic_human()
    robot = load_multibody("tapdance_small")
    schedule = two_stance_schedule(human.period_s, human.switch_times_s, ("right_foot",),
                                   ("left_foot",), "synthetic")
    limit = robot.torque_limit if torque_limit_nm is None else np.full(robot.nu, torque_limit_nm)
    problem, rd, rdd = build_problem(robot, schedule, MotionReference(human.evaluate, human.period_s,
                                                                      human.switch_times_s),
                                     TranscriptionWeights(tracking=(1.0, 0.05)),
                                     TranscriptionLimits(min_normal_force_n, 0.8, limit), samples)
    return sample_cycle(problem, baseline(problem, rd, rdd), samples, human.evaluate, human.period_s), human


def check_series_result(traj, seen: list, problem, method: str, iterations: int) -> None:
    """What a thesis series method's result on ``sampled_core_cycle`` must show: a checked
    trajectory of ``method`` after ``iterations`` iterations (each one passed to the callback), a
    lower cost, torques within the limit, and — holds being penalties and impacts not modelled —
    feet drifting by less than a millimetre and a velocity jump left at the switches."""
    from pipeline.optimise.trajectory import RobotTrajectory
    assert isinstance(traj, RobotTrajectory)
    assert traj.method == method
    assert traj.iterations == iterations == len(seen) - 1 == len(traj.history["cost"]) - 1
    assert traj.q.shape == (problem.grid.knots, problem.robot.nq)
    assert traj.history["cost"][-1] < traj.history["cost"][0]
    for key, value in traj.checks.items():
        assert np.all(np.isfinite(value)), key
    assert traj.checks["max_abs_torque_nm"] <= float(np.max(problem.limits.torque_limit_nm)) + 1e-12
    assert traj.checks["periodicity_error"] > 1e-4
    assert 1e-9 < traj.checks["stance_foot_drift_m"] < 1e-3
