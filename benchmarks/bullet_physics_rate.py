"""The physics step at which PyBullet stands the 7-link biped: the figures behind
``pipeline.sim.multibody_bullet.PHYSICS_STEP_S``.

biped7 starts at rest in its rest configuration (every joint at 0, inside its limits: straight
legs, both feet flat, the four toe and heel points on the floor), either placed on the floor or
dropped from a height (a touchdown at √(2 g h): 0.63 m/s from 20 mm), and joint PD on the six
motors holds that pose. For each contact slop (PyBullet's ``contactSlop``), drop, gain pair and
physics step it prints whether the body is standing after 3 s (no fall, no contact point drifted
1 mm or more, joints settled below 1 rad/s over the last 0.5 s), the largest horizontal drift of a
contact point from where it first touched [mm] and the largest lift of a contact point after
touching [mm], the solver's deepest floor penetration [mm], the largest motor-joint speed over the
last 0.5 s [rad/s] (0 when settled) and the wall time [s].

The damping gain has a ceiling set by the step: a PD torque applied explicitly over one step of
dt is stable on a joint of inertia I only for kd·dt/I ≲ 2; the feet (I ≈ 4.9e-5 kg·m² about the
ankle, the smallest diagonal entry of the mass matrix on a motor joint) make it 2·I/dt, printed
per step.

    .venv/bin/python benchmarks/bullet_physics_rate.py [--seconds 3] [--gains 20,0.05 20,0.1]
        [--slops-mm 0 0.1] [--drops-mm 0 20]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from pipeline.sim.multibody_bullet import BulletWorld, WorldSettings, simulate
from pipeline.sim.tracking import PDGains, hold

ROBOT = "biped7"
STEPS_S = (1 / 240, 1 / 500, 1 / 1000, 1 / 2000)
DRIFT_LIMIT_M = 1e-3
SETTLED_RAD_S = 1.0


def stand(step_s: float, gains: PDGains, seconds: float, slop_m: float, drop_m: float) -> dict:
    """One standing run; its figures (lengths in m, speeds in rad/s, times in s)."""
    with BulletWorld(ROBOT, WorldSettings(physics_step_s=step_s, contact_slop_m=slop_m)) as world:
        mb = world.multibody
        q0 = world.rest_configuration()
        start_q = q0.copy()
        start_q[mb.base_index[1]] += drop_m
        start = time.perf_counter()
        run = simulate(world, hold(q0, mb.motor_index, gains), start_q, np.zeros(mb.nv), seconds)
        wall = time.perf_counter() - start
    data = mb.new_data()
    points = []
    for q in run.q:
        pin.framesForwardKinematics(mb.model, data, q)
        points.append([data.oMf[f].translation.copy() for f in mb.contact_frame.values()])
    points = np.array(points)
    touched = np.nonzero(run.normal_force_n.sum(axis=1) > 0.0)[0]
    first = int(touched[0]) if len(touched) else 0
    after = points[first:]
    drift = float(np.abs(after[:, :, 0] - after[0, :, 0]).max())
    last = run.t_s >= run.t_s[-1] - 0.5
    settle = float(np.abs(run.v[last][:, list(mb.motor_index)]).max())
    return {"standing": not run.fell and drift < DRIFT_LIMIT_M and settle < SETTLED_RAD_S,
            "fell": run.fell, "fall_time_s": run.fall_time_s, "drift_m": drift,
            "lift_m": float(after[:, :, 2].max()), "penetration_m": run.max_penetration_m,
            "settle_rad_s": settle, "wall_s": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--gains", nargs="+", default=["20,0.05", "20,0.1"],
                        help="kp [N·m/rad],kd [N·m·s/rad] pairs")
    parser.add_argument("--slops-mm", type=float, nargs="+", default=[0.0, 0.1])
    parser.add_argument("--drops-mm", type=float, nargs="+", default=[0.0, 20.0])
    args = parser.parse_args()
    with BulletWorld(ROBOT) as world:
        mb = world.multibody
        inertia = pin.crba(mb.model, mb.new_data(), world.rest_configuration())
        smallest = float(np.diag(inertia)[list(mb.motor_index)].min())
    print(f"{ROBOT}: standing {args.seconds:g} s at its rest configuration, joint PD on "
          f"{len(mb.motor_index)} motors; smallest motor-joint inertia {smallest:.2e} kg·m²")
    print(f"{'slop mm':>7} {'drop mm':>7} {'kp':>4} {'kd':>5} {'step':>7} {'kd ceil':>7} "
          f"{'standing':>10} {'drift mm':>9} {'lift mm':>8} {'pen. mm':>8} {'settle':>9} {'wall s':>6}")
    for slop_mm in args.slops_mm:
        for drop_mm in args.drops_mm:
            for pair in args.gains:
                kp, kd = (float(x) for x in pair.split(","))
                for step in STEPS_S:
                    r = stand(step, PDGains(kp, kd), args.seconds, slop_mm * 1e-3, drop_mm * 1e-3)
                    up = ("yes" if r["standing"] else
                          f"fell {r['fall_time_s']:.2f}" if r["fell"] else "no")
                    print(f"{slop_mm:7g} {drop_mm:7g} {kp:4g} {kd:5g} {'1/' + str(round(1 / step)):>7} "
                          f"{2 * smallest / step:7.3f} {up:>10} {r['drift_m'] * 1e3:9.4f} "
                          f"{r['lift_m'] * 1e3:8.4f} {r['penetration_m'] * 1e3:8.4f} "
                          f"{r['settle_rad_s']:9.2e} {r['wall_s']:6.2f}")


if __name__ == "__main__":
    main()
