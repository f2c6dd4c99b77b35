"""Claims about the robot files in assets/robots: they are their generators' output, both physics
engines read the same masses and lengths from them, and the tap-dance bodies carry the thesis'
tables. Each robot has a kind ("tapdance", "cartpole", "two_mass", "biped") and each kind one generator."""
from __future__ import annotations


import numpy as np
import pinocchio as pin
import pybullet as p
import pytest

from pipeline.errors import UnknownNameError
from pipeline.robots.biped7_urdf import BIPEDS, DESCRIPTION_VARIANTS, Biped7Body
from pipeline.robots.cartpole_urdf import CART_POLES, CartPoleBody
from pipeline.robots.registry import (ASSETS_DIR, body, description, family_names, generated_names,
                                      generated_urdf, robot_kind, robot_kinds, robot_names, urdf_path,
                                      variant_names, write_assets)
from pipeline.robots.tapdance_urdf import BODIES, TapDanceBody
from pipeline.robots.two_mass_urdf import TWO_MASSES, TwoMassBody

URDFS = sorted(ASSETS_DIR.glob("*.urdf"))
TAPDANCE_URDFS = [path for path in URDFS if path.stem in BODIES]

# (leg mass kg, head mass kg, l1 m, l2 m, l3 m)
THESIS_TABLES = {
    "tapdance_small": (2.8, 0.5, 0.21, 0.15, 0.11),        # table 3.1 / 5.1, Small
    "tapdance_large": (2.9, 0.5, 0.26, 0.19, 0.11),        # Large
    "tapdance_large_heavy": (2.9, 0.7, 0.26, 0.19, 0.12),  # Large-heavy
    "human_2link": (31.8, 41.8, 0.83, 0.50, 0.21),         # table 4.1
}

PYBULLET_JOINTS = ("slide_x", "slide_z", "tilt", "head_joint", "right_foot_fixed", "left_foot_fixed")
PYBULLET_LINKS = ("base_x", "base_z", "leg", "head", "right_foot", "left_foot")


def _params(paths=None) -> list:
    generated = [p for p in URDFS if p.stem in generated_names()]
    return [pytest.param(path, id=path.stem) for path in (generated if paths is None else paths)]


@pytest.fixture(scope="module")
def bullet():
    client = p.connect(p.DIRECT)
    yield client
    p.disconnect(client)


def test_every_urdf_has_a_description_and_the_registry_finds_each_robot_by_it():
    descriptions = sorted(ASSETS_DIR.glob("*.toml"))
    variants = set(variant_names())
    assert [p.stem for p in descriptions if p.stem not in variants] == [p.stem for p in URDFS]
    assert [p.stem for p in descriptions] == list(robot_names())
    for name in robot_names():
        own = DESCRIPTION_VARIANTS[name][0] if name in variants else name
        assert description(name).urdf == urdf_path(name) == ASSETS_DIR / f"{own}.urdf"


def test_the_moonwalk_description_shares_biped7s_urdf_with_its_heels_as_rollers():
    walk, moon = description("biped7"), description("biped7_moonwalk")
    assert moon.urdf == walk.urdf == ASSETS_DIR / "biped7.urdf"
    assert {c.name: c.kind for c in walk.contacts} == dict.fromkeys(walk.contact_names, "point")
    assert {c.name: c.kind for c in moon.contacts} == {"left_toe": "point", "left_heel": "roller",
                                                       "right_toe": "point", "right_heel": "roller"}
    assert (moon.motors, moon.motion_joints, moon.friction_mu) == (walk.motors, walk.motion_joints,
                                                                    walk.friction_mu)


def test_each_generated_robot_has_its_kind_and_its_kinds_parameters():
    assert robot_kinds() == ("tapdance", "cartpole", "two_mass", "biped")
    assert robot_names("tapdance") == tuple(sorted(BODIES))
    assert robot_names("cartpole") == ("cartpole_large", "cartpole_small") == tuple(sorted(CART_POLES))
    assert robot_names("two_mass") == ("two_mass_spring",) == tuple(TWO_MASSES)
    assert robot_names("biped") == ("biped7",) == tuple(BIPEDS)
    classes = {"tapdance": TapDanceBody, "cartpole": CartPoleBody, "two_mass": TwoMassBody,
               "biped": Biped7Body}
    for name in generated_names():
        kind = robot_kind(name)
        assert isinstance(body(name), classes[kind]) and body(name).name == name
    assert family_names("legged") == tuple(sorted([*BODIES, "biped7", "biped7_moonwalk"]))
    valid = ", ".join(robot_names())
    for lookup in (urdf_path, description):
        with pytest.raises(UnknownNameError, match=f"unknown robot 'nope'; valid choices: {valid}$"):
            lookup("nope")
    with pytest.raises(UnknownNameError, match="unknown robot kind 'hexapod'; valid choices: "
                                               "biped, cartpole, tapdance, two_mass$"):
        robot_names("hexapod")


def test_write_assets_writes_every_generators_output(tmp_path):
    written = write_assets(tmp_path)
    assert sorted(path.name for path in written) == sorted(
        [f"{n}{suffix}" for n in generated_names() for suffix in (".urdf", ".toml")]
        + [f"{n}.toml" for n in variant_names()])
    for path in written:
        assert path.read_bytes() == (ASSETS_DIR / path.name).read_bytes(), \
            f"{path.name} is stale: regenerate with python -m pipeline.robots.registry"


@pytest.mark.parametrize("path", _params())
def test_the_urdf_file_is_exactly_the_generators_output(path):
    expected = generated_urdf(path.stem)
    text = path.read_text(encoding="utf-8")
    if text != expected:
        diff = [f"line {i + 1}: file {a!r} != generated {b!r}"
                for i, (a, b) in enumerate(zip(text.splitlines(), expected.splitlines())) if a != b]
        pytest.fail(f"{path.name} is stale or hand-edited ({len(text.splitlines())} vs "
                    f"{len(expected.splitlines())} lines); first differences: {diff[:3]}; "
                    f"regenerate with python -m pipeline.robots.registry")


@pytest.mark.parametrize("path", _params(TAPDANCE_URDFS))
def test_pinocchio_reads_a_four_dof_planar_body_with_the_bodys_mass_and_lengths(path):
    b: TapDanceBody = BODIES[path.stem]
    model = pin.buildModelFromUrdf(str(path))
    assert (model.nq, model.nv) == (4, 4)
    assert list(model.names) == ["universe", "slide_x", "slide_z", "tilt", "head_joint"]
    assert pin.computeTotalMass(model) == pytest.approx(b.leg_mass_kg + b.head_mass_kg, abs=1e-9)
    leg, head = model.inertias[3], model.inertias[4]
    assert (leg.mass, head.mass) == pytest.approx((b.leg_mass_kg, b.head_mass_kg), abs=1e-9)
    # the file stores 6 significant digits
    assert leg.lever[2] == pytest.approx(b.leg_com_m, rel=1e-6)
    assert head.lever[2] == pytest.approx(b.head_com_m, rel=1e-6)
    assert model.jointPlacements[4].translation[2] == pytest.approx(b.leg_length_m, rel=1e-6)
    assert leg.inertia[1, 1] == pytest.approx(b.leg_inertia_kgm2, rel=1e-5)
    assert head.inertia[1, 1] == pytest.approx(b.head_inertia_kgm2, rel=1e-5)
    feet = [model.frames[model.getFrameId(f"{side}_foot")].placement.translation[0] for side in ("right", "left")]
    assert feet == pytest.approx([b.foot_spacing_m / 2, -b.foot_spacing_m / 2], abs=1e-9)
    assert model.effortLimit[3] == pytest.approx(b.torque_limit_nm)
    assert (model.lowerPositionLimit[3], model.upperPositionLimit[3]) == pytest.approx(
        (-b.head_limit_rad, b.head_limit_rad))
    assert model.damping[3] == pytest.approx(b.head_damping_nms)


@pytest.mark.parametrize("path", _params(TAPDANCE_URDFS))
def test_pybullet_reads_six_joints_and_the_files_masses_and_inertias(path, bullet):
    b: TapDanceBody = BODIES[path.stem]
    body = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                      physicsClientId=bullet)
    try:
        n = p.getNumJoints(body, physicsClientId=bullet)
        assert n == 6
        info = [p.getJointInfo(body, j, physicsClientId=bullet) for j in range(n)]
        assert tuple(i[1].decode() for i in info) == PYBULLET_JOINTS
        assert tuple(i[12].decode() for i in info) == PYBULLET_LINKS
        masses = [p.getDynamicsInfo(body, j, physicsClientId=bullet)[0] for j in range(n)]
        # massless base slides and feet (no default 1 kg), the leg and head from the file
        assert masses == pytest.approx([0.0, 0.0, b.leg_mass_kg, b.head_mass_kg, 0.0, 0.0], abs=1e-9)
        assert sum(masses) == pytest.approx(b.leg_mass_kg + b.head_mass_kg, abs=1e-9)
        iyy = [p.getDynamicsInfo(body, j, physicsClientId=bullet)[2][1] for j in (2, 3)]
        assert iyy == pytest.approx([b.leg_inertia_kgm2, b.head_inertia_kgm2], rel=1e-5)
    finally:
        p.removeBody(body, physicsClientId=bullet)


@pytest.mark.parametrize("name", sorted(THESIS_TABLES))
def test_the_bodies_carry_the_thesis_table_numbers(name):
    b = BODIES[name]
    assert (b.leg_mass_kg, b.head_mass_kg, b.leg_length_m, b.leg_com_m, b.head_com_m) == THESIS_TABLES[name]
    assert b.name == name


FOOT_SPACING_M = {"tapdance_small": 0.05, "tapdance_large": 0.065, "tapdance_large_heavy": 0.065}


def test_the_tap_dance_robots_share_the_thesis_torque_limit_and_carry_their_foot_spacing():
    for name, spacing in FOOT_SPACING_M.items():
        b = BODIES[name]
        assert (b.torque_limit_nm, b.foot_spacing_m) == (1.5, spacing)
        assert b.leg_inertia_kgm2 == pytest.approx(b.leg_mass_kg * ((spacing + 0.03) ** 2 + b.leg_length_m ** 2) / 12)
        assert b.head_inertia_kgm2 == pytest.approx(b.head_mass_kg * 2 * 0.07 ** 2 / 12)
    assert np.isclose(BODIES["human_2link"].foot_spacing_m, 0.20)


@pytest.mark.parametrize("name", sorted(CART_POLES))
def test_both_engines_read_the_cart_poles_masses_pole_centre_and_inertia(name, bullet):
    b: CartPoleBody = CART_POLES[name]
    model = pin.buildModelFromUrdf(str(urdf_path(name)))
    assert list(model.names) == ["universe", "slider", "hinge"] and (model.nq, model.nv) == (2, 2)
    cart, pole = model.inertias[1], model.inertias[2]
    assert (cart.mass, pole.mass) == (b.cart_mass_kg, b.pole_mass_kg)  # exact: full-precision file
    assert pole.lever.tolist() == [0.0, 0.0, b.com_length_m]
    assert pole.inertia[1, 1] == b.pole_inertia_kgm2
    assert model.damping.tolist() == [b.cart_damping_n_s_m, b.pole_damping_n_m_s_rad]
    assert (model.lowerPositionLimit[0], model.upperPositionLimit[0]) == (-b.rail_limit_m, b.rail_limit_m)
    robot = p.loadURDF(str(urdf_path(name)), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                       physicsClientId=bullet)
    try:
        info = [p.getJointInfo(robot, j, physicsClientId=bullet) for j in range(2)]
        assert [(i[1].decode(), i[2], i[12].decode()) for i in info] == [
            ("slider", p.JOINT_PRISMATIC, "cart"), ("hinge", p.JOINT_REVOLUTE, "pole")]
        dyn = [p.getDynamicsInfo(robot, j, physicsClientId=bullet) for j in range(2)]
        assert [d[0] for d in dyn] == [b.cart_mass_kg, b.pole_mass_kg]
        assert dyn[1][2][1] == pytest.approx(b.pole_inertia_kgm2, rel=1e-15)
        assert dyn[1][3] == pytest.approx((0.0, 0.0, b.com_length_m), abs=1e-15)  # pole CoM
        # no collision shapes: nothing can touch
        assert all(p.getCollisionShapeData(robot, j, physicsClientId=bullet) == () for j in (-1, 0, 1))
    finally:
        p.removeBody(robot, physicsClientId=bullet)


def test_both_engines_read_the_two_mass_chain_as_two_sliders_from_the_world(bullet):
    b: TwoMassBody = TWO_MASSES["two_mass_spring"]
    model = pin.buildModelFromUrdf(str(urdf_path(b.name)))
    assert list(model.names) == ["universe", "slide_1", "slide_2"] and list(model.parents) == [0, 0, 0]
    assert [model.inertias[i].mass for i in (1, 2)] == [b.m1_kg, b.m2_kg]
    assert model.damping.tolist() == [0.0, 0.0]  # springs and dampers are not in the file
    assert model.effortLimit.tolist() == [0.0, b.force_limit_n]
    robot = p.loadURDF(str(urdf_path(b.name)), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                       physicsClientId=bullet)
    try:
        info = [p.getJointInfo(robot, j, physicsClientId=bullet) for j in range(2)]
        assert [(i[1].decode(), i[2], i[16]) for i in info] == [
            ("slide_1", p.JOINT_PRISMATIC, -1), ("slide_2", p.JOINT_PRISMATIC, -1)]
        assert [p.getDynamicsInfo(robot, j, physicsClientId=bullet)[0] for j in range(2)] == [b.m1_kg, b.m2_kg]
    finally:
        p.removeBody(robot, physicsClientId=bullet)
