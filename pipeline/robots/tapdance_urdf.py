"""URDF text for planar two-link "tap-dance" bodies (thesis fig. 3.7, tables 3.1, 4.1, 5.1).

One file is loaded by both Pinocchio and PyBullet. The body moves in the world x–z plane
(x lateral, positive toward the body's right; z up) through a planar base of three joints,
as ``pybullet_data/biped/biped2d_pybullet.urdf`` does:

    world ─slide_x (prismatic x)→ base_x ─slide_z (prismatic z)→ base_z ─tilt (revolute y)→ leg
    leg ─head_joint (revolute y, motor)→ head
    leg ─fixed→ right_foot (at +w/2 on the leg's x axis), left_foot (at −w/2)

The leg frame's origin is the midpoint between the feet contact points on the floor, so the
configuration q = (x, z, θ1, θ2) = 0 stands upright with both feet on the floor. A positive
rotation about +y moves +x points down: θ1 > 0 leans right and puts the weight on the right foot.
The foot frames sit at the contact points; PyBullet sees each foot as a small sphere whose
lowest point is that frame. The intermediate base links are massless.

The generator is the single place where masses, lengths and inertias become a URDF: the files in
``assets/robots/`` are its output (a test checks they are up to date).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TapDanceBody:
    """Physical parameters of a two-link pivot body. Lengths [m], masses [kg], inertias [kg·m²].

    Attributes:
        name: robot name (file stem).
        leg_mass_kg, head_mass_kg: link masses.
        leg_length_m: l1, floor (feet midpoint) → head joint.
        leg_com_m: l2, floor → leg centre of mass along the leg axis.
        head_com_m: l3, head joint → head centre of mass.
        foot_spacing_m: w, distance between the two feet contact points.
        leg_inertia_kgm2, head_inertia_kgm2: inertia about each link's CoM around the y axis.
        head_damping_nms: viscous friction of the head joint [N·m·s/rad].
        torque_limit_nm: motor torque limit |τ| [N·m].
        head_limit_rad: head joint range ±head_limit_rad [rad].
        head_velocity_limit_rad_s: [rad/s] (URDF attribute; not enforced by the optimiser).
        foot_radius_m: radius of the contact spheres PyBullet sees.
        leg_width_m: visual/collision width of the leg body (falls are detected on it).
    """

    name: str
    leg_mass_kg: float
    head_mass_kg: float
    leg_length_m: float
    leg_com_m: float
    head_com_m: float
    foot_spacing_m: float
    leg_inertia_kgm2: float
    head_inertia_kgm2: float
    head_damping_nms: float
    torque_limit_nm: float
    head_limit_rad: float
    head_velocity_limit_rad_s: float
    foot_radius_m: float
    leg_width_m: float


def _box_inertia(mass: float, a: float, b: float) -> float:
    return mass * (a * a + b * b) / 12.0


def tapdance_robot(name: str, leg_mass: float, head_mass: float, l1: float, l2: float, l3: float,
                   foot_spacing: float = 0.05) -> TapDanceBody:
    """A tap-dance robot with the thesis' masses and lengths and our documented choices.

    Choices not given by the thesis: the leg is a frame of width ``foot_spacing + 0.03`` m and
    height l1 (inertia of a uniform box of that size about its CoM); the head is a 0.07 m cube-like
    mass (uniform box inertia); head joint damping 0.005 N·m·s/rad (a small geared hobby servo);
    feet 0.05 m apart, a compromise measured on the human walk: narrower feet track the human's
    ±4.4° sway better (θ1 tracking RMS 0.010 rad at 0.03 m against 0.030 rad at 0.05 m, where
    gravity about the stance foot makes the body rock faster than the human), but put the orbit's
    peak tilt within 0.011 rad of tipping over the stance foot (atan((w/2)/CoM height) = 0.085 rad
    at 0.03 m, 0.141 rad at 0.05 m), and the closed loop then falls over after a few cycles;
    the ±1.5 N·m torque limit is the thesis'.
    """
    width = foot_spacing + 0.03
    return TapDanceBody(
        name=name, leg_mass_kg=leg_mass, head_mass_kg=head_mass, leg_length_m=l1, leg_com_m=l2,
        head_com_m=l3, foot_spacing_m=foot_spacing,
        leg_inertia_kgm2=_box_inertia(leg_mass, width, l1),
        head_inertia_kgm2=_box_inertia(head_mass, 0.07, 0.07),
        head_damping_nms=0.005, torque_limit_nm=1.5, head_limit_rad=1.4,
        head_velocity_limit_rad_s=30.0, foot_radius_m=0.002, leg_width_m=width)


def human_two_link() -> TapDanceBody:
    """The human two-link model of the thesis (table 4.1: leg 31.8 kg, upper body 41.8 kg,
    l1 0.83 m, l2 0.50 m, l3 0.21 m). Inertias from radii of gyration of about 0.3 of the segment
    length about the CoM (after Herron et al. 1976's proportions); feet 0.20 m apart."""
    return TapDanceBody(
        name="human_2link", leg_mass_kg=31.8, head_mass_kg=41.8, leg_length_m=0.83, leg_com_m=0.50,
        head_com_m=0.21, foot_spacing_m=0.20,
        leg_inertia_kgm2=31.8 * (0.3 * 0.83) ** 2, head_inertia_kgm2=41.8 * (0.3 * 0.62) ** 2,
        head_damping_nms=0.0, torque_limit_nm=500.0, head_limit_rad=1.4,
        head_velocity_limit_rad_s=30.0, foot_radius_m=0.01, leg_width_m=0.30)


BODIES: dict[str, TapDanceBody] = {
    # table 3.1 / 5.1. The Large bodies stand on feet 0.065 m apart: their centre of mass is
    # higher (0.23 m against 0.18 m for Small), and on 0.05 m feet their orbit came within
    # 0.01 rad of tipping and four of five perturbed PyBullet starts fell.
    "tapdance_small": tapdance_robot("tapdance_small", 2.8, 0.5, 0.21, 0.15, 0.11),
    "tapdance_large": tapdance_robot("tapdance_large", 2.9, 0.5, 0.26, 0.19, 0.11, foot_spacing=0.065),
    "tapdance_large_heavy": tapdance_robot("tapdance_large_heavy", 2.9, 0.7, 0.26, 0.19, 0.12,
                                           foot_spacing=0.065),
    # table 4.1
    "human_2link": human_two_link(),
}


def urdf_text(b: TapDanceBody) -> str:
    """The URDF of body ``b`` (see the module docstring for frames and conventions)."""
    w2 = b.foot_spacing_m / 2.0
    r = b.foot_radius_m
    body_h = b.leg_length_m - 2.5 * r
    head_size = 0.07 if b.head_mass_kg < 5 else 0.35

    def inertial(mass: float, z: float, iyy: float) -> str:
        # planar motion about y: ixx/izz only need to be positive; give them iyy too
        return (f'    <inertial>\n      <origin xyz="0 0 {z:.6g}" rpy="0 0 0"/>\n'
                f'      <mass value="{mass:.6g}"/>\n'
                f'      <inertia ixx="{iyy:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{iyy:.6g}"/>\n'
                f'    </inertial>\n')

    # Explicitly massless: without an <inertial>, PyBullet would give these links 1 kg.
    massless = ('    <inertial>\n      <mass value="0"/>\n'
                '      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>\n    </inertial>\n')

    def foot(side: str, x: float) -> str:
        return f'''  <link name="{side}_foot">
{massless}    <collision>
      <origin xyz="0 0 {r:.6g}" rpy="0 0 0"/>
      <geometry><sphere radius="{r:.6g}"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 {r:.6g}" rpy="0 0 0"/>
      <geometry><sphere radius="{max(r, 0.006):.6g}"/></geometry>
      <material name="black"/>
    </visual>
  </link>
  <joint name="{side}_foot_fixed" type="fixed">
    <parent link="leg"/>
    <child link="{side}_foot"/>
    <origin xyz="{x:.6g} 0 0" rpy="0 0 0"/>
  </joint>
'''

    return f'''<?xml version="1.0"?>
<!-- Generated by pipeline/robots/tapdance_urdf.py for "{b.name}"; edit the generator, not this file. -->
<robot name="{b.name}">
  <material name="grey"><color rgba="0.7 0.7 0.7 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.9 1"/></material>
  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="world"/>
  <link name="base_x">
{massless}  </link>
  <link name="base_z">
{massless}  </link>
  <joint name="slide_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x"/>
    <axis xyz="1 0 0"/>
    <limit effort="0" lower="-10" upper="10" velocity="100"/>
  </joint>
  <joint name="slide_z" type="prismatic">
    <parent link="base_x"/>
    <child link="base_z"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-10" upper="10" velocity="100"/>
  </joint>
  <joint name="tilt" type="revolute">
    <parent link="base_z"/>
    <child link="leg"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-1.5708" upper="1.5708" velocity="100"/>
  </joint>
  <link name="leg">
{inertial(b.leg_mass_kg, b.leg_com_m, b.leg_inertia_kgm2)}    <visual>
      <origin xyz="0 0 {2 * r + body_h / 2:.6g}" rpy="0 0 0"/>
      <geometry><box size="{b.leg_width_m:.6g} 0.03 {body_h:.6g}"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 {2.5 * r + body_h / 2:.6g}" rpy="0 0 0"/>
      <geometry><box size="{b.leg_width_m:.6g} 0.03 {body_h:.6g}"/></geometry>
    </collision>
  </link>
  <joint name="head_joint" type="revolute">
    <parent link="leg"/>
    <child link="head"/>
    <origin xyz="0 0 {b.leg_length_m:.6g}" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="{b.torque_limit_nm:.6g}" lower="{-b.head_limit_rad:.6g}" upper="{b.head_limit_rad:.6g}" velocity="{b.head_velocity_limit_rad_s:.6g}"/>
    <dynamics damping="{b.head_damping_nms:.6g}" friction="0"/>
  </joint>
  <link name="head">
{inertial(b.head_mass_kg, b.head_com_m, b.head_inertia_kgm2)}    <visual>
      <origin xyz="0 0 {b.head_com_m:.6g}" rpy="0 0 0"/>
      <geometry><box size="{head_size:.6g} 0.05 {head_size:.6g}"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 {b.head_com_m:.6g}" rpy="0 0 0"/>
      <geometry><box size="{head_size:.6g} 0.05 {head_size:.6g}"/></geometry>
    </collision>
  </link>
{foot("right", w2)}{foot("left", -w2)}</robot>
'''


def description_text(b: TapDanceBody) -> str:
    """The robot description (``pipeline.robots.description``) beside body ``b``'s URDF: a planar
    base, one motor at the head joint, the two feet as point contacts, θ1 = tilt and θ2 = head
    angle as the coordinates the retargeted two-link motion drives."""
    return f'''# Generated by pipeline/robots/tapdance_urdf.py for "{b.name}"; edit the generator, not this file.
urdf = "{b.name}.urdf"
family = "legged"
summary = "planar two-link tap-dance body: leg {b.leg_mass_kg:g} kg with two point feet {b.foot_spacing_m:g} m apart, head {b.head_mass_kg:g} kg on one motor"

[base]
kind = "planar"
joints = ["slide_x", "slide_z", "tilt"]

[motors.head_joint]
torque_limit_nm = {b.torque_limit_nm!r}

[contacts.right_foot]
frame = "right_foot"
kind = "point"

[contacts.left_foot]
frame = "left_foot"
kind = "point"

[floor]
friction_mu = 0.8

[motion]
joints = ["tilt", "head_joint"]
'''
