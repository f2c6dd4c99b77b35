"""A robot drawn as line segments from Pinocchio's forward kinematics of its URDF, any description.

The segments of a configuration q (world frame, [m]): each joint's origin → each child joint's
origin (the links of the chain); a body with no child joint off its own origin in the sagittal
x–z plane (a torso whose hips sit at its pitch joint, beside it in y) → from its joint through
its centre of mass to twice that distance (a uniform rod's far end), unless it carries contact
points; each contact point of the description → the origin of the joint that
carries it, and contact points carried by the same joint joined to each other (a foot's sole).
The base's slide joints carry no body and are not drawn.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots.multibody import Multibody

_NEAR_M = 1e-6
SAGITTAL = [0, 2]
"""The sagittal plane's axes (x, z) of a joint frame: what the robot moves in."""


@dataclass(frozen=True)
class SegmentPlan:
    """Which points each segment joins: ``joints`` are Pinocchio joint ids, ``frames`` frame ids;
    each pair is (kind, index) with kind "joint", "frame" or "com" (the far end of a body drawn
    through its centre of mass: the joint id)."""

    pairs: tuple[tuple[tuple[str, int], tuple[str, int]], ...]
    labels: tuple[str, ...]


def segment_plan(robot: Multibody) -> SegmentPlan:
    """The segments of ``robot`` (module docstring), with one label per segment."""
    model = robot.model
    slides = {model.getJointId(robot.joint_names[i]) for i in robot.base_index[:2]}
    pairs, labels = [], []
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    carriers = {int(model.frames[robot.contact_frame[n]].parentJoint) for n in robot.description.contact_names}
    for j in range(1, model.njoints):
        if j in slides:
            continue
        for c in children[j]:
            pairs.append((("joint", j), ("joint", c)))
            labels.append(f"{model.names[j]}→{model.names[c]}")
        along = [c for c in children[j] if np.linalg.norm(model.jointPlacements[c].translation[SAGITTAL]) > _NEAR_M]
        if not along and j not in carriers and np.linalg.norm(model.inertias[j].lever[SAGITTAL]) > _NEAR_M and model.inertias[j].mass > 0:
            pairs.append((("joint", j), ("com", j)))
            labels.append(f"{model.names[j]} body")
    by_joint: dict[int, list[tuple[str, int]]] = {}
    for name in robot.description.contact_names:
        fid = robot.contact_frame[name]
        by_joint.setdefault(int(model.frames[fid].parentJoint), []).append((name, fid))
    for joint, frames in by_joint.items():
        for name, fid in frames:
            pairs.append((("joint", joint), ("frame", fid)))
            labels.append(f"{model.names[joint]}→{name}")
        for i in range(len(frames)):
            for k in range(i + 1, len(frames)):
                pairs.append((("frame", frames[i][1]), ("frame", frames[k][1])))
                labels.append(f"{frames[i][0]}–{frames[k][0]}")
    return SegmentPlan(pairs=tuple(pairs), labels=tuple(labels))


def segments(robot: Multibody, q: np.ndarray, plan: SegmentPlan | None = None) -> np.ndarray:
    """(T, S, 2, 3) world end points of the plan's S segments for configurations q (T, nq) [m]."""
    plan = plan or segment_plan(robot)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    model, data = robot.model, robot.new_data()
    out = np.zeros((q.shape[0], len(plan.pairs), 2, 3))
    for t in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[t])

        def point(kind: str, index: int) -> np.ndarray:
            if kind == "joint":
                return data.oMi[index].translation
            if kind == "frame":
                return data.oMf[index].translation
            return data.oMi[index].act(2.0 * model.inertias[index].lever)

        for s, (a, b) in enumerate(plan.pairs):
            out[t, s, 0] = point(*a)
            out[t, s, 1] = point(*b)
    return out
