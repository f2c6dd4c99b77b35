"""Claims about the 7-link biped ``biped7`` (pipeline/robots/biped7_urdf.py): both engines read the
same body from its file, its mass is shared by Winter's fractions, its lengths are the DeepMimic
humanoid's scaled to a 45 mm toe, it stands on its four contact points at q = 0, and PyBullet
holds it standing at 1 kHz physics."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet as p
import pybullet_data
import pytest

from pipeline.robots.anthropometry import WINTER_2009, total_fraction
from pipeline.robots.biped7_urdf import (BIPEDS, CONTACT_NAMES, MOTION_JOINTS, MOTOR_ORDER,
                                         standing_configuration)
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import description, robot_kind, urdf_path

B = BIPEDS["biped7"]
G = 9.81
LINKS = ("torso", "right_thigh", "right_shank", "right_foot", "right_toe", "right_heel",
         "left_thigh", "left_shank", "left_foot", "left_toe", "left_heel")


@pytest.fixture(scope="module")
def model() -> pin.Model:
    return load_multibody("biped7").model


@pytest.fixture(scope="module")
def bullet():
    client = p.connect(p.DIRECT)
    robot = p.loadURDF(str(urdf_path("biped7")), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                       physicsClientId=client)
    yield client, robot
    p.disconnect(client)


def _bullet_links(client, robot) -> dict[str, int]:
    return {p.getJointInfo(robot, j, physicsClientId=client)[12].decode(): j
            for j in range(p.getNumJoints(robot, physicsClientId=client))}


def _bullet_joints(client, robot) -> dict[str, int]:
    return {p.getJointInfo(robot, j, physicsClientId=client)[1].decode(): j
            for j in range(p.getNumJoints(robot, physicsClientId=client))}


def test_the_biped_is_a_generated_robot_of_kind_biped_with_nine_coordinates(model):
    assert robot_kind("biped7") == "biped"
    mb = load_multibody("biped7")
    assert (model.nq, model.nv, mb.nu) == (9, 9, 6)
    assert mb.joint_names[:3] == ("slide_x", "slide_z", "pitch") == description("biped7").base_joints
    assert description("biped7").motor_joints == MOTOR_ORDER
    assert description("biped7").motion_joints == MOTION_JOINTS
    assert mb.torque_limit.tolist() == [4.1] * 6
    assert description("biped7").friction_mu == 0.8


def test_every_named_frame_exists_in_both_engines_and_a_heel_can_lose_its_friction(model, bullet):
    client, robot = bullet
    mb = load_multibody("biped7")
    d = description("biped7")
    assert d.contact_names == CONTACT_NAMES
    assert all(c.kind == "point" for c in d.contacts)
    for c in d.contacts:
        assert model.frames[mb.contact_frame[c.name]].name == c.frame
    links = _bullet_links(client, robot)
    assert set(LINKS) <= set(links) and set(CONTACT_NAMES) <= set(links)
    assert set(MOTOR_ORDER) | {"slide_x", "slide_z", "pitch"} <= set(_bullet_joints(client, robot))
    heel = links["right_heel"]
    p.changeDynamics(robot, heel, lateralFriction=0.0, physicsClientId=client)
    p.changeDynamics(robot, links["right_toe"], lateralFriction=0.8, physicsClientId=client)
    assert p.getDynamicsInfo(robot, heel, physicsClientId=client)[1] == 0.0
    assert p.getDynamicsInfo(robot, links["right_toe"], physicsClientId=client)[1] == pytest.approx(0.8)
    joints = [p.getJointInfo(robot, j, physicsClientId=client) for j in range(p.getNumJoints(robot, physicsClientId=client))]
    assert all(i[2] != p.JOINT_SPHERICAL for i in joints)
    assert sum(i[2] == p.JOINT_FIXED for i in joints) == 4   # the toe and heel links


def test_both_engines_read_the_same_masses_centres_and_inertias(model, bullet):
    client, robot = bullet
    links = _bullet_links(client, robot)
    expected = {"torso": B.torso_mass_kg, "thigh": B.thigh_mass_kg, "shank": B.shank_mass_kg,
                "foot": B.foot_mass_kg, "toe": B.point_mass_kg, "heel": B.point_mass_kg}
    dyn = {name: p.getDynamicsInfo(robot, links[name], physicsClientId=client) for name in LINKS}
    for name in LINKS:
        assert dyn[name][0] == expected[name.split("_")[-1]], name
    for name in ("torso", "right_thigh", "right_shank", "left_thigh", "left_shank"):
        body = model.inertias[model.frames[model.getFrameId(name)].parentJoint]
        mass, _, diag, com = dyn[name][:4]
        assert mass == pytest.approx(body.mass, abs=1e-15), name
        assert diag[1] == pytest.approx(body.inertia[1, 1], rel=1e-12), name
        assert np.allclose(com, body.lever, atol=1e-15), name
    # Pinocchio merges the toe and heel (fixed joints) into the foot's body: Winter's whole foot
    for side in ("right", "left"):
        body = model.inertias[model.getJointId(f"{side}_ankle")]
        parts = [dyn[f"{side}_{k}"][0] for k in ("foot", "toe", "heel")]
        assert body.mass == pytest.approx(sum(parts), abs=1e-15) == pytest.approx(0.0145 * 3.5)
        assert np.allclose(body.lever, [B.toe_ahead_m / 2, 0.0, -B.ankle_height_m / 2], atol=1e-15)
        assert body.inertia[1, 1] == pytest.approx(body.mass * (0.475 * 0.045) ** 2, rel=1e-12)
    total = sum(p.getDynamicsInfo(robot, j, physicsClientId=client)[0]
                for j in range(-1, p.getNumJoints(robot, physicsClientId=client)))
    assert total == pytest.approx(pin.computeTotalMass(model), abs=1e-14)


def test_both_engines_put_every_link_at_the_same_place_in_random_configurations(model, bullet):
    client, robot = bullet
    data = model.createData()
    mb = load_multibody("biped7")
    joints, links = _bullet_joints(client, robot), _bullet_links(client, robot)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(np.maximum(mb.lower, -1.0), np.minimum(mb.upper, 1.0))
        q[1] += 0.3
        for i, name in enumerate(mb.joint_names):
            p.resetJointState(robot, joints[name], q[i], physicsClientId=client)
        pin.framesForwardKinematics(model, data, q)
        for name in LINKS:
            world = p.getLinkState(robot, links[name], computeForwardKinematics=True,
                                   physicsClientId=client)[4]
            assert np.allclose(world, data.oMf[model.getFrameId(name)].translation, atol=1e-9), name


def test_the_mass_is_3_5_kg_shared_by_winters_fractions():
    assert total_fraction() == pytest.approx(1.0, abs=1e-12)
    assert B.total_mass_kg == pytest.approx(3.5, abs=1e-12)
    assert pin.computeTotalMass(load_multibody("biped7").model) == pytest.approx(3.5, abs=1e-12)
    w = WINTER_2009
    assert B.torso_mass_kg == pytest.approx(0.678 * 3.5) == w["hat"].mass * 3.5
    assert (B.thigh_mass_kg, B.shank_mass_kg) == pytest.approx((0.35, 0.16275))
    foot = B.foot_mass_kg + 2 * B.point_mass_kg
    assert foot == pytest.approx(0.0145 * 3.5, abs=1e-15) and B.point_mass_kg >= 0.01
    # foot + toe + heel: Winter's CoM half-way ankle → toe and radius of gyration 0.475 l_t
    sole = -B.ankle_height_m
    pts = np.array([[B.toe_ahead_m, sole + B.point_radius_m], [-B.heel_behind_m, sole + B.point_radius_m]])
    c_link = np.array([B.foot_com_x_m, B.foot_com_z_m])
    com = (B.foot_mass_kg * c_link + B.point_mass_kg * pts.sum(axis=0)) / foot
    assert com == pytest.approx([B.toe_ahead_m / 2, sole / 2], abs=1e-15)
    inertia = (B.foot_inertia_kgm2 + B.foot_mass_kg * np.sum((c_link - com) ** 2)
               + sum(B.point_inertia_kgm2 + B.point_mass_kg * np.sum((q - com) ** 2) for q in pts))
    assert inertia == pytest.approx(foot * (0.475 * 0.045) ** 2, rel=1e-12)
    assert B.torso_com_m == pytest.approx(0.626 * B.shoulder_m)
    assert B.thigh_com_m == pytest.approx(0.433 * B.thigh_m) and B.shank_com_m == pytest.approx(0.433 * B.shank_m)


def _deepmimic_origin(root: ET.Element, joint: str) -> np.ndarray:
    element = root.find(f"joint[@name='{joint}']/origin")
    return np.array([float(v) for v in element.get("xyz").split()])


def test_lengths_are_the_deepmimic_humanoids_scaled_to_a_45_mm_toe(model):
    root = ET.fromstring(Path(pybullet_data.getDataPath(), "humanoid", "humanoid.urdf").read_bytes().rstrip(b"\x00"))  # the file ends in a NUL
    thigh = -_deepmimic_origin(root, "right_knee")[1]
    shank = -_deepmimic_origin(root, "right_ankle")[1]
    box = root.find("link[@name='right_ankle']/collision")
    centre = np.array([float(v) for v in box.find("origin").get("xyz").split()])
    size = np.array([float(v) for v in box.find("geometry/box").get("size").split()])
    toe = np.array([centre[0] + size[0] / 2, centre[1] - size[1] / 2])   # front bottom edge (x, y up)
    scale = 0.045 / np.linalg.norm(toe)
    assert scale == pytest.approx(0.078916, abs=1e-6)
    assert (B.thigh_m, B.shank_m) == pytest.approx((thigh * scale, shank * scale), rel=1e-12)
    assert (B.toe_ahead_m, B.ankle_height_m) == pytest.approx((toe[0] * scale, -toe[1] * scale), rel=1e-12)
    assert B.heel_behind_m == pytest.approx((size[0] / 2 - centre[0]) * scale, rel=1e-12)
    data = model.createData()
    pin.framesForwardKinematics(model, data, standing_configuration(B))
    for side in ("right", "left"):
        ankle = data.oMi[model.getJointId(f"{side}_ankle")].translation
        toe_m = data.oMf[model.getFrameId(f"{side}_toe")].translation
        assert np.linalg.norm(toe_m - ankle) == pytest.approx(0.045, abs=1e-15)
    assert 0.5 < B.standing_height_m + B.head_top_m < 0.52    # sub-metre: 0.511 m tall


def test_the_standing_pose_puts_toes_and_heels_on_the_floor(model):
    data = model.createData()
    for x in (0.0, 0.37):
        q = standing_configuration(B, x_m=x)
        pin.framesForwardKinematics(model, data, q)
        heights = [data.oMf[model.getFrameId(c)].translation[2] for c in CONTACT_NAMES]
        assert np.max(np.abs(heights)) <= 1e-12
        toes = [data.oMf[model.getFrameId(f"{s}_toe")].translation[0] - x for s in ("right", "left")]
        heels = [data.oMf[model.getFrameId(f"{s}_heel")].translation[0] - x for s in ("right", "left")]
        assert toes == pytest.approx([B.toe_ahead_m] * 2, abs=1e-15)
        assert heels == pytest.approx([-B.heel_behind_m] * 2, abs=1e-15)
        com = pin.centerOfMass(model, data, q)
        assert -B.heel_behind_m < com[0] - x < B.toe_ahead_m   # inside the support


def test_joint_ranges_and_motor_limits_are_the_same_in_both_engines(model, bullet):
    client, robot = bullet
    joints = _bullet_joints(client, robot)
    ranges = {"hip": B.hip_range_rad, "knee": B.knee_range_rad, "ankle": B.ankle_range_rad}
    for name in MOTOR_ORDER:
        info = p.getJointInfo(robot, joints[name], physicsClientId=client)
        jid = model.getJointId(name)
        lower, upper = ranges[name.split("_")[1]]
        assert (info[8], info[9], info[10]) == (lower, upper, 4.1)
        assert (model.lowerPositionLimit[jid - 1 + 0], model.upperPositionLimit[jid - 1]) == (lower, upper)
        assert model.effortLimit[jid - 1] == 4.1
        assert info[11] == pytest.approx(46 * 2 * math.pi / 60)
    assert (model.lowerPositionLimit[2], model.upperPositionLimit[2]) == (-math.pi / 2, math.pi / 2)


def _stand(step_s: float, duration_s: float = 6.0, drop_m: float = 0.005) -> dict:
    """Drop the biped from ``drop_m`` onto a plane, leg joints held at 0 by PyBullet's position
    servos at the motor limit, base joints free; the state after ``duration_s``."""
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -G, physicsClientId=client)
        p.setPhysicsEngineParameter(fixedTimeStep=step_s, numSolverIterations=50, physicsClientId=client)
        floor = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client),
                                  physicsClientId=client)
        robot = p.loadURDF(str(urdf_path("biped7")), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                           physicsClientId=client)
        joints, links = _bullet_joints(client, robot), _bullet_links(client, robot)
        for j in range(p.getNumJoints(robot, physicsClientId=client)):
            p.changeDynamics(robot, j, lateralFriction=B.friction_mu, physicsClientId=client)
        p.resetJointState(robot, joints["slide_z"], B.standing_height_m + drop_m, physicsClientId=client)
        for name in ("slide_x", "slide_z", "pitch"):
            p.setJointMotorControl2(robot, joints[name], p.VELOCITY_CONTROL, force=0, physicsClientId=client)
        for name in MOTOR_ORDER:
            p.setJointMotorControl2(robot, joints[name], p.POSITION_CONTROL, targetPosition=0.0,
                                    force=B.torque_limit_nm, physicsClientId=client)
        for _ in range(int(round(duration_s / step_s))):
            p.stepSimulation(physicsClientId=client)
        base = [p.getJointState(robot, joints[n], physicsClientId=client)[:2] for n in ("slide_x", "slide_z", "pitch")]
        contacts = p.getContactPoints(robot, floor, physicsClientId=client)
        names = {v: k for k, v in links.items()}
        return {"x": base[0][0], "z": base[1][0] - B.standing_height_m, "pitch": base[2][0],
                "speed": max(abs(v) for _, v in base),
                "touching": sorted({names[c[3]] for c in contacts}),
                "weight_fraction": sum(c[9] for c in contacts) / (B.total_mass_kg * G)}
    finally:
        p.disconnect(client)


def test_pybullet_holds_it_standing_on_its_four_points_at_1_khz():
    s = _stand(1e-3)
    assert s["touching"] == sorted(CONTACT_NAMES)
    assert s["weight_fraction"] == pytest.approx(1.0, abs=1e-6)
    assert abs(s["z"]) < 2e-5                # settled 10 µm into the floor (contact softness)
    assert abs(s["pitch"]) < 3e-4 and abs(s["x"]) < 1e-4
    assert s["speed"] < 1e-5


def test_it_still_stands_at_a_5_ms_step_and_tips_over_at_6_7_ms():
    standing, fallen = _stand(1 / 200), _stand(1 / 150)
    assert standing["touching"] == sorted(CONTACT_NAMES) and abs(standing["pitch"]) < 0.02
    assert standing["speed"] < 1e-3
    assert fallen["touching"] != sorted(CONTACT_NAMES) and abs(fallen["pitch"]) > 1.0
