"""URDF text and description for the thesis' planar 7-link biped (thesis §5.4, ch. 6, fig. 5.10).

One file is loaded by both Pinocchio and PyBullet. The body moves in the sagittal plane (world
x forward, z up; every joint turns about y) on a planar base of three joints:

    world ─slide_x→ base_x ─slide_z→ base_z ─pitch (revolute y)→ torso
    torso ─{side}_hip→ {side}_thigh ─{side}_knee→ {side}_shank ─{side}_ankle→ {side}_foot
    {side}_foot ─fixed→ {side}_toe, {side}_heel            (side = right, left)

Links 0 … 6 of the thesis are right foot, right shank, right thigh, torso, left thigh, left
shank, left foot; the six motors τ1 … τ6 sit between link i−1 and i (right ankle, right knee,
right hip, left hip, left knee, left ankle), in that order in the description. The torso frame's
origin is the hip axis; at q = 0 the body stands upright, legs straight, feet flat, with its toe
and heel points on the floor when the base height is ``standing_height_m`` (thigh + shank + ankle
height). A positive angle turns +z toward +x: pitch > 0 leans the torso forward, hip > 0 swings
the thigh backward (extension), knee > 0 flexes, ankle > 0 points the toe down (plantar flexion).

The thesis gives no masses or lengths; every number here is chosen and says where it comes from:

- Lengths: the DeepMimic humanoid of ``pybullet_data`` (``humanoid/humanoid.urdf``, y up, in its
  own units): hip → knee 1.686184, knee → ankle 1.639480, its foot a box 0.708 long from 0.174
  behind to 0.534 ahead of the ankle with the sole 0.2 below it, shoulder 1.918604 above the hip
  (0.0962 behind it: our shoulder sits straight above the hip), head top 2.950180 above the hip.
  All are scaled by one factor, chosen so that the ankle → toe distance is 45 mm — the toe-to-
  ankle length l_t of thesis ch. 6 (there shortened from 70 mm). The factor is 0.078916: thigh
  133.1 mm, shank 129.4 mm, ankle 15.8 mm above the sole, toe 42.1 mm ahead and heel 13.7 mm
  behind the ankle, 0.511 m tall. l_t is the straight distance ankle axis → toe point.
- Mass: 3.5 kg in all, the ROBOTIS OP3 (a 0.51 m humanoid of 3.5 kg, the same height) —
  shared out by Winter's anthropometric fractions (``pipeline.robots.anthropometry``, Winter 2009
  table 4.1): torso = HAT (head, arms, trunk) 67.8 % with its centre of mass 0.626 of the way
  hip → shoulder, each thigh 10 % (CoM 0.433 from the hip), shank 4.65 % (0.433 from the knee),
  foot 1.45 % (0.5 of the way ankle → toe); sagittal inertias from Winter's radii of gyration
  (0.496, 0.323, 0.302, 0.475 of the segment length).
- Contact points: each toe and heel is a link on a fixed joint (so PyBullet can give a heel zero
  friction), a 4 mm sphere whose lowest point is the frame, of 0.01 kg (PyBullet needs light
  links ≥ 0.01 kg). Those 0.02 kg per foot come out of the foot's Winter mass, and the foot
  link's CoM and inertia are set so that foot + toe + heel have Winter's mass, CoM and inertia.
- Motors: ROBOTIS Dynamixel XM430-W350 (the OP3's servo; ROBOTIS e-Manual): stall torque
  4.1 N·m at 12 V → |τ| ≤ 4.1 N·m; no-load speed 46 rev/min at 12 V → 4.82 rad/s (URDF velocity
  attribute; not enforced by the optimiser). No viscous friction is modelled (damping 0).
- Joint ranges (rad; human ranges with margin): hip −1.92 … 0.70 (110° flexion, 40°
  extension), knee −0.10 … 2.30, ankle −0.60 … 0.90 (35° dorsi-, 52° plantar flexion); the base
  pitch ±π/2.
- Floor friction μ = 0.8 (a rubber sole on a hard floor), as the tap-dance bodies.
- Collision shapes: torso, thighs and shanks carry boxes that stop 10 mm short of their joints
  (a fall is such a link on the floor); the foot itself has none — only its toe and heel spheres
  touch the floor.

PyBullet stand test (``tests/test_biped7.py``): dropped from 5 mm onto its feet, the leg joints
held at 0 by PyBullet's position servos at the 4.1 N·m limit, the base joints free. At 1/1000 s it
settles on its four points, the floor carries its weight to 1e-9 and the torso sags 2.2e-4 rad.
Measured largest stable physics step (6 s runs): 1/175 s — it still stands, the servos' sag
growing with the step (9e-4 rad at 1/500 s, 0.012 rad at 1/200 s, 0.027 rad at 1/175 s) — and at
1/170 s it tips over backwards. (Measured with position servos; the torque-controlled runs of the
validation need their own check.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.robots.anthropometry import WINTER_2009
from pipeline.robots.cartpole_urdf import exact_number as _num

# The DeepMimic humanoid's geometry (pybullet_data humanoid/humanoid.urdf, its units, y up).
DEEPMIMIC_THIGH = 1.686184
DEEPMIMIC_SHANK = 1.639480
DEEPMIMIC_TOE_AHEAD = 0.18 + 0.708 / 2
DEEPMIMIC_HEEL_BEHIND = 0.708 / 2 - 0.18
DEEPMIMIC_ANKLE_HEIGHT = 0.09 + 0.22 / 2
DEEPMIMIC_SHOULDER = 0.944604 + 0.974
DEEPMIMIC_HEAD_TOP = 0.944604 + 0.895576 + 0.70 + 0.41
DEEPMIMIC_HIP_HALF_WIDTH = 0.339548

SIDES = ("right", "left")
MOTOR_ORDER = ("right_ankle", "right_knee", "right_hip", "left_hip", "left_knee", "left_ankle")
"""τ1 … τ6 of the thesis: the joints between link i−1 and i, from the right foot (link 0)."""
MOTION_JOINTS = ("right_knee", "right_hip", "pitch", "left_hip", "left_knee")
"""The joints that set the link angles θ1 … θ5 (right shank, right thigh, torso, left thigh, left
shank; each link's angle is the sum of the joint angles from the torso down to it). The feet's
angles θ0, θ6 are given by the contact modes (thesis §5.4), so the ankles are not motion joints."""
CONTACT_NAMES = ("left_toe", "left_heel", "right_toe", "right_heel")


@dataclass(frozen=True)
class Biped7Body:
    """Physical parameters of the planar 7-link biped. Lengths [m], masses [kg], inertias
    [kg·m²] about each link's CoM around y, angles [rad].

    Attributes:
        name: robot name (file stem).
        torso_mass_kg, thigh_mass_kg, shank_mass_kg, foot_mass_kg: link masses (the foot link
            without its toe and heel points); point_mass_kg: each toe / heel link.
        torso_com_m: hip axis → torso CoM, straight up; shoulder_m: hip → shoulder; head_top_m:
            hip → top of the head (visual and collision only).
        thigh_m, shank_m: hip → knee, knee → ankle; thigh_com_m, shank_com_m: from the proximal
            joint along the segment.
        ankle_height_m: ankle axis above the sole; toe_ahead_m, heel_behind_m: toe and heel
            points ahead of / behind the ankle on the sole.
        foot_com_x_m, foot_com_z_m: the foot link's CoM in the ankle frame.
        *_inertia_kgm2: I_yy about the link's CoM.
        hip_half_width_m: lateral offset of each hip (visual only: it does not enter the planar
            dynamics).
        torque_limit_nm, velocity_limit_rad_s: every motor's |τ| and URDF velocity.
        hip_range_rad, knee_range_rad, ankle_range_rad: (lower, upper) joint ranges.
        point_radius_m: radius of the toe and heel spheres.
        friction_mu: floor friction coefficient.
    """

    name: str
    torso_mass_kg: float
    thigh_mass_kg: float
    shank_mass_kg: float
    foot_mass_kg: float
    point_mass_kg: float
    torso_com_m: float
    shoulder_m: float
    head_top_m: float
    thigh_m: float
    shank_m: float
    thigh_com_m: float
    shank_com_m: float
    ankle_height_m: float
    toe_ahead_m: float
    heel_behind_m: float
    foot_com_x_m: float
    foot_com_z_m: float
    torso_inertia_kgm2: float
    thigh_inertia_kgm2: float
    shank_inertia_kgm2: float
    foot_inertia_kgm2: float
    point_inertia_kgm2: float
    hip_half_width_m: float
    torque_limit_nm: float
    velocity_limit_rad_s: float
    hip_range_rad: tuple[float, float]
    knee_range_rad: tuple[float, float]
    ankle_range_rad: tuple[float, float]
    point_radius_m: float
    friction_mu: float

    @property
    def total_mass_kg(self) -> float:
        """Σ link masses [kg]."""
        return self.torso_mass_kg + 2.0 * (self.thigh_mass_kg + self.shank_mass_kg + self.foot_mass_kg
                                           + 2.0 * self.point_mass_kg)

    @property
    def standing_height_m(self) -> float:
        """Base (hip axis) height [m] at which q = 0 puts toes and heels on the floor."""
        return self.thigh_m + self.shank_m + self.ankle_height_m

    @property
    def toe_ankle_m(self) -> float:
        """Straight distance ankle axis → toe point, l_t [m]."""
        return math.hypot(self.toe_ahead_m, self.ankle_height_m)


def biped7(name: str = "biped7", total_mass_kg: float = 3.5, toe_ankle_m: float = 0.045,
           point_mass_kg: float = 0.01, point_radius_m: float = 0.004) -> Biped7Body:
    """The biped of the module docstring: DeepMimic lengths scaled to l_t = ``toe_ankle_m``,
    Winter's mass fractions of ``total_mass_kg``."""
    s = toe_ankle_m / math.hypot(DEEPMIMIC_TOE_AHEAD, DEEPMIMIC_ANKLE_HEIGHT)
    w = WINTER_2009
    shoulder, thigh, shank = DEEPMIMIC_SHOULDER * s, DEEPMIMIC_THIGH * s, DEEPMIMIC_SHANK * s
    ankle_h, toe, heel = DEEPMIMIC_ANKLE_HEIGHT * s, DEEPMIMIC_TOE_AHEAD * s, DEEPMIMIC_HEEL_BEHIND * s

    # foot + toe + heel together: Winter's mass, CoM half-way ankle → toe, radius of gyration
    m_foot = w["foot"].mass * total_mass_kg
    c = np.array([toe, -ankle_h]) * w["foot"].com_from_proximal
    points = np.array([[toe, -ankle_h + point_radius_m], [-heel, -ankle_h + point_radius_m]])  # sphere centres
    m_link = m_foot - 2.0 * point_mass_kg
    c_link = (m_foot * c - point_mass_kg * points.sum(axis=0)) / m_link
    i_point = 0.4 * point_mass_kg * point_radius_m ** 2
    i_total = m_foot * (w["foot"].gyration * toe_ankle_m) ** 2
    i_link = (i_total - m_link * float(np.sum((c_link - c) ** 2))
              - sum(point_mass_kg * float(np.sum((p - c) ** 2)) + i_point for p in points))
    if not (m_link > 0 and i_link > 0):
        raise ValueError(f"toe/heel points of {point_mass_kg} kg leave the foot link mass {m_link:.4g} kg "
                         f"and inertia {i_link:.3g} kg·m²: both must be positive")
    return Biped7Body(
        name=name,
        torso_mass_kg=w["hat"].mass * total_mass_kg, thigh_mass_kg=w["thigh"].mass * total_mass_kg,
        shank_mass_kg=w["leg"].mass * total_mass_kg, foot_mass_kg=m_link, point_mass_kg=point_mass_kg,
        torso_com_m=w["hat"].com_from_proximal * shoulder, shoulder_m=shoulder,
        head_top_m=DEEPMIMIC_HEAD_TOP * s, thigh_m=thigh, shank_m=shank,
        thigh_com_m=w["thigh"].com_from_proximal * thigh, shank_com_m=w["leg"].com_from_proximal * shank,
        ankle_height_m=ankle_h, toe_ahead_m=toe, heel_behind_m=heel,
        foot_com_x_m=float(c_link[0]), foot_com_z_m=float(c_link[1]),
        torso_inertia_kgm2=w["hat"].mass * total_mass_kg * (w["hat"].gyration * shoulder) ** 2,
        thigh_inertia_kgm2=w["thigh"].mass * total_mass_kg * (w["thigh"].gyration * thigh) ** 2,
        shank_inertia_kgm2=w["leg"].mass * total_mass_kg * (w["leg"].gyration * shank) ** 2,
        foot_inertia_kgm2=i_link, point_inertia_kgm2=i_point,
        hip_half_width_m=DEEPMIMIC_HIP_HALF_WIDTH * s,
        torque_limit_nm=4.1, velocity_limit_rad_s=46.0 * 2.0 * math.pi / 60.0,
        hip_range_rad=(-1.92, 0.70), knee_range_rad=(-0.10, 2.30), ankle_range_rad=(-0.60, 0.90),
        point_radius_m=point_radius_m, friction_mu=0.8)


BIPEDS: dict[str, Biped7Body] = {"biped7": biped7()}

DESCRIPTION_VARIANTS: dict[str, tuple[str, dict[str, str]]] = {
    "biped7_moonwalk": ("biped7", {"left_heel": "roller", "right_heel": "roller"}),
}
"""Further descriptions of a body's URDF: name → (the body, contact → default kind). The
moonwalk's heels are rollers (thesis §5.4: the sliding foot on a heel roller), and a contact's
default kind is what PyBullet gives its link's friction (a roller's is 0); the body, its URDF
and its other contacts are the body's own."""


def _inertial(mass: float, x: float, z: float, iyy: float) -> str:
    # planar motion about y: ixx, izz only need to be positive (and keep the triangle inequality)
    return (f'    <inertial>\n      <origin xyz="{_num(x)} 0 {_num(z)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_num(mass)}"/>\n'
            f'      <inertia ixx="{_num(iyy)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" izz="{_num(iyy)}"/>\n'
            f'    </inertial>\n')


_MASSLESS = ('    <inertial>\n      <mass value="0"/>\n'
             '      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>\n    </inertial>\n')


def _box(x: float, z: float, size: tuple[float, float, float], material: str, collide: bool) -> str:
    geometry = f'<geometry><box size="{size[0]:.6g} {size[1]:.6g} {size[2]:.6g}"/></geometry>'
    out = (f'    <visual>\n      <origin xyz="{x:.6g} 0 {z:.6g}" rpy="0 0 0"/>\n      {geometry}\n'
           f'      <material name="{material}"/>\n    </visual>\n')
    if collide:
        out += (f'    <collision>\n      <origin xyz="{x:.6g} 0 {z:.6g}" rpy="0 0 0"/>\n      {geometry}\n'
                f'    </collision>\n')
    return out


def _joint(name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
           limit: str = "") -> str:
    axis = '    <axis xyz="0 1 0"/>\n' if kind == "revolute" else ""
    return (f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
            f'    <child link="{child}"/>\n'
            f'    <origin xyz="{_num(xyz[0])} {_num(xyz[1])} {_num(xyz[2])}" rpy="0 0 0"/>\n'
            f'{axis}{limit}  </joint>\n')


def _motor_limit(b: Biped7Body, rng: tuple[float, float]) -> str:
    return (f'    <limit effort="{_num(b.torque_limit_nm)}" lower="{_num(rng[0])}" upper="{_num(rng[1])}" '
            f'velocity="{_num(b.velocity_limit_rad_s)}"/>\n    <dynamics damping="0" friction="0"/>\n')


def _leg(b: Biped7Body, side: str) -> str:
    y = -b.hip_half_width_m if side == "right" else b.hip_half_width_m
    r = b.point_radius_m
    margin = 0.01
    out = _joint(f"{side}_hip", "revolute", "torso", f"{side}_thigh", (0.0, y, 0.0), _motor_limit(b, b.hip_range_rad))
    out += (f'  <link name="{side}_thigh">\n'
            + _inertial(b.thigh_mass_kg, 0.0, -b.thigh_com_m, b.thigh_inertia_kgm2)
            + _box(0.0, -b.thigh_m / 2, (0.03, 0.025, b.thigh_m - 2 * margin), "grey", True) + '  </link>\n')
    out += _joint(f"{side}_knee", "revolute", f"{side}_thigh", f"{side}_shank", (0.0, 0.0, -b.thigh_m),
                  _motor_limit(b, b.knee_range_rad))
    out += (f'  <link name="{side}_shank">\n'
            + _inertial(b.shank_mass_kg, 0.0, -b.shank_com_m, b.shank_inertia_kgm2)
            + _box(0.0, -b.shank_m / 2, (0.025, 0.02, b.shank_m - 2 * margin), "grey", True) + '  </link>\n')
    out += _joint(f"{side}_ankle", "revolute", f"{side}_shank", f"{side}_foot", (0.0, 0.0, -b.shank_m),
                  _motor_limit(b, b.ankle_range_rad))
    foot_len = b.toe_ahead_m + b.heel_behind_m
    out += (f'  <link name="{side}_foot">\n'
            + _inertial(b.foot_mass_kg, b.foot_com_x_m, b.foot_com_z_m, b.foot_inertia_kgm2)
            + _box((b.toe_ahead_m - b.heel_behind_m) / 2, -b.ankle_height_m / 2,
                   (foot_len, 0.03, b.ankle_height_m), "blue", False) + '  </link>\n')
    for point, x in (("toe", b.toe_ahead_m), ("heel", -b.heel_behind_m)):
        sphere = f'<geometry><sphere radius="{_num(r)}"/></geometry>'
        out += (f'  <link name="{side}_{point}">\n'
                + _inertial(b.point_mass_kg, 0.0, r, b.point_inertia_kgm2)
                + f'    <collision>\n      <origin xyz="0 0 {_num(r)}" rpy="0 0 0"/>\n      {sphere}\n'
                  f'    </collision>\n'
                + f'    <visual>\n      <origin xyz="0 0 {_num(r)}" rpy="0 0 0"/>\n      {sphere}\n'
                  f'      <material name="black"/>\n    </visual>\n  </link>\n')
        out += _joint(f"{side}_{point}_fixed", "fixed", f"{side}_foot", f"{side}_{point}",
                      (x, 0.0, -b.ankle_height_m))
    return out


def urdf_text(b: Biped7Body) -> str:
    """The URDF of biped ``b`` (see the module docstring for frames and conventions)."""
    base_limit = '    <limit effort="0" lower="-10" upper="10" velocity="100"/>\n'
    pitch_limit = f'    <limit effort="0" lower="{_num(-math.pi / 2)}" upper="{_num(math.pi / 2)}" velocity="100"/>\n'
    slide_x = _joint("slide_x", "prismatic", "world", "base_x", (0.0, 0.0, 0.0), base_limit)
    slide_z = _joint("slide_z", "prismatic", "base_x", "base_z", (0.0, 0.0, 0.0), base_limit)
    slide_x = slide_x.replace('    <limit', '    <axis xyz="1 0 0"/>\n    <limit')
    slide_z = slide_z.replace('    <limit', '    <axis xyz="0 0 1"/>\n    <limit')
    torso_h = b.head_top_m - 0.01
    return (f'<?xml version="1.0"?>\n'
            f'<!-- Generated by pipeline/robots/biped7_urdf.py for "{b.name}"; edit the generator, not this file. -->\n'
            f'<robot name="{b.name}">\n'
            '  <material name="grey"><color rgba="0.7 0.7 0.7 1"/></material>\n'
            '  <material name="blue"><color rgba="0.2 0.4 0.9 1"/></material>\n'
            '  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>\n'
            '  <link name="world"/>\n'
            f'  <link name="base_x">\n{_MASSLESS}  </link>\n'
            f'  <link name="base_z">\n{_MASSLESS}  </link>\n'
            + slide_x + slide_z
            + _joint("pitch", "revolute", "base_z", "torso", (0.0, 0.0, 0.0), pitch_limit)
            + '  <link name="torso">\n'
            + _inertial(b.torso_mass_kg, 0.0, b.torso_com_m, b.torso_inertia_kgm2)
            + _box(0.0, 0.01 + torso_h / 2, (0.06, 2 * b.hip_half_width_m + 0.03, torso_h), "grey", True)
            + '  </link>\n'
            + _leg(b, "right") + _leg(b, "left")
            + '</robot>\n')


def description_text(b: Biped7Body, name: str | None = None, kinds: dict[str, str] | None = None) -> str:
    """The robot description beside ``b``'s URDF: planar base (slide_x, slide_z, pitch), the six
    motors τ1 … τ6, toe and heel point contacts per foot, the five link-angle joints as motion.
    ``name``, ``kinds``: a variant's name and its contacts' default kinds (``DESCRIPTION_VARIANTS``;
    the others ``point``)."""
    kinds = kinds or {}
    motors = "".join(f"[motors.{j}]\ntorque_limit_nm = {b.torque_limit_nm!r}\n\n" for j in MOTOR_ORDER)
    contacts = "".join(f'[contacts.{c}]\nframe = "{c}"\nkind = "{kinds.get(c, "point")}"\n\n'
                       for c in CONTACT_NAMES)
    rollers = [c for c in CONTACT_NAMES if kinds.get(c) == "roller"]
    note = f", {' and '.join(rollers)} rollers (no friction)" if rollers else ""
    joints = ", ".join(f'"{j}"' for j in MOTION_JOINTS)
    return (f'# Generated by pipeline/robots/biped7_urdf.py for "{name or b.name}"; edit the generator, not this file.\n'
            f'urdf = "{b.name}.urdf"\n'
            'family = "legged"\n'
            f'summary = "planar 7-link biped (thesis 5.4): {b.total_mass_kg:g} kg, '
            f'{b.standing_height_m + b.head_top_m:.3g} m tall, six {b.torque_limit_nm:g} N·m motors, '
            f'toe and heel points {b.toe_ankle_m * 1000:.0f} mm / {b.heel_behind_m * 1000:.1f} mm from the ankle{note}"\n\n'
            '[base]\nkind = "planar"\njoints = ["slide_x", "slide_z", "pitch"]\n\n'
            + motors + contacts
            + f'[floor]\nfriction_mu = {b.friction_mu!r}\n\n'
            f'[motion]\njoints = [{joints}]\n')


def standing_configuration(b: Biped7Body, x_m: float = 0.0) -> np.ndarray:
    """(9,) q at which ``b`` stands upright at x = ``x_m``, feet flat, toes and heels at z = 0: the
    base (slide_x, slide_z, pitch) first as Pinocchio orders it, every leg joint 0 (Pinocchio puts
    the left leg before the right, by name; PyBullet keeps the file's order, right first)."""
    q = np.zeros(9)
    q[0], q[1] = x_m, b.standing_height_m
    return q
