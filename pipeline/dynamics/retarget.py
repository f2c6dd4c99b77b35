"""Kinematic retargeting: a source motion's joint angles onto a robot's body with its feet held.

A human's angles put on a robot with other proportions (shorter feet, a lower ankle) do not keep
the feet that are down on the floor: in double support both feet cannot reach it. Frame by frame
(warm-started from the previous one), every coordinate q of the robot [m, rad] minimises

    Σ_j ((q_j − r_j) / σ_j)²                       (each coordinate near the source; σ per joint)
  + w² Σ_{held points} (z² + (x − x_touchdown)²)    (down points on the floor, not sliding)
  + w² Σ_{other points} min(0, z)²                  (the others above it)

where x_touchdown is the point's x at the first frame of its contact (a point down at the first
frame is anchored there). The result keeps the source's angles where the robot's body allows
and changes them as little as needed where it does not; its distance from the source is reported.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.robots.multibody import Multibody

HOLD_WEIGHT = 1e4
"""w: held points' weight per metre, against σ-normalised angle deviations (1 mm ≈ σ of 10)."""


def retarget_frames(robot: Multibody, source_q: np.ndarray, sigma: np.ndarray, down: np.ndarray,
                    points: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(q (F, nq) retargeted, held-point error (F,) [m]) for the (F, nq) source coordinates in the
    robot's order, the (nq,) σ [m or rad], and the (F, C) contact tracks of ``points``."""
    frames = tuple(robot.contact_frame[p] for p in points)
    ev = PointEvaluator(robot, frames)
    F = source_q.shape[0]
    out = np.zeros_like(source_q)
    err = np.zeros(F)
    anchor: dict[int, float] = {}
    guess = source_q[0].copy()
    for k in range(F):
        held = [c for c in range(len(points)) if down[k, c]]
        for c in list(anchor):
            if c not in held:
                del anchor[c]
        free = [c for c in range(len(points)) if c not in held]
        new = [c for c in held if c not in anchor]

        def residual(q):
            kin = ev.evaluate(q[None], derivatives=False)
            p = kin.p[0]
            r = [(q - source_q[k]) / sigma]
            for c in held:
                r.append(HOLD_WEIGHT * np.array([p[c, 2], p[c, 0] - anchor.get(c, p[c, 0])]))
            r.append(HOLD_WEIGHT * np.minimum(0.0, p[free, 2]))
            return np.concatenate([np.ravel(x) for x in r])

        def jacobian(q):
            kin = ev.evaluate(q[None], derivatives=False)
            p, J = kin.p[0], kin.J[0]
            rows = [np.diag(1.0 / sigma)]
            for c in held:
                jx = J[c, 0] if c in anchor else np.zeros(robot.nv)
                rows.append(HOLD_WEIGHT * np.stack([J[c, 2], jx]))
            rows.append(HOLD_WEIGHT * J[free, 2] * (p[free, 2] < 0.0)[:, None])
            return np.vstack(rows)

        fit = least_squares(residual, guess, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12)
        q = fit.x
        p = ev.evaluate(q[None], derivatives=False).p[0]
        for c in new:
            anchor[c] = float(p[c, 0])
        err[k] = max([abs(p[c, 2]) for c in held] + [abs(p[c, 0] - anchor[c]) for c in held] + [0.0])
        out[k] = guess = q
    return out, err
