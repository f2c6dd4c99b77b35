"""URDF text for the two-mass spring–damper chain (thesis ch. 3.2, appendix A.6–A.10).

    wall ─k1, c1─ mass 1 ─k2, c2─ mass 2 ← u

Two independent sliders from the world, so both joint coordinates are absolute displacements:

    world ─slide_1 (prismatic x)→ mass_1        world ─slide_2 (prismatic x)→ mass_2

q = (y1, y2) [m]: each mass's displacement from its rest position (q = 0 is the equilibrium; the
springs are relaxed there). The equations of motion are

    m1 ÿ1 = −k1 y1 − k2 (y1 − y2) − c1 ẏ1 − c2 (ẏ1 − ẏ2)          (A.6)
    m2 ÿ2 = −k2 (y2 − y1) − c2 (ẏ2 − ẏ1) + u                      (A.7)

The URDF carries only the masses and the sliders: the springs and dampers are not in it (URDF has
no element for a spring between two links, and PyBullet would treat ``<dynamics damping>`` its
own way). Both engines apply them as the generalised forces −K q − D v (see
``pipeline.robots.smooth_system``). The links have no collision shapes: no contacts.

The generator is the single place where these masses become a URDF: the files in
``assets/robots/`` are its output (a test checks they are up to date).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from pipeline.robots.cartpole_urdf import exact_number as _num

REST_X_M = (0.5, 1.0)
"""Where masses 1 and 2 sit at rest, along world x from the wall [m] (drawing only: the springs'
natural lengths are these spacings, so the dynamics do not depend on them)."""
BLOCK_SIZE_M = 0.1
"""Edge of each mass' cube [m] (visual and inertia; the inertia is irrelevant to a slider)."""


@dataclass(frozen=True)
class TwoMassBody:
    """Physical parameters of the two-mass chain. Masses [kg], stiffnesses [N/m], dampings [N·s/m].

    The thesis gives no numbers; ours are two 1 kg carts, a wall spring k1 = 20 N/m and a coupling
    spring k2 = 10 N/m (undamped natural frequencies 2.42 and 5.84 rad/s), light dampers
    c1 = c2 = 0.2 N·s/m (damping ratios of a few per cent), ±0.2 m of travel and a ±20 N motor
    on mass 2.

    Attributes:
        name: robot name (file stem).
        m1_kg, m2_kg: the masses.
        k1_n_m: wall–mass 1 spring; k2_n_m: mass 1–mass 2 spring [N/m].
        c1_n_s_m: wall–mass 1 damper; c2_n_s_m: mass 1–mass 2 damper [N·s/m].
        travel_limit_m: each slider's range ±travel_limit_m about rest [m].
        force_limit_n: |u| limit of the force on mass 2 [N].
    """

    name: str
    m1_kg: float
    m2_kg: float
    k1_n_m: float
    k2_n_m: float
    c1_n_s_m: float
    c2_n_s_m: float
    travel_limit_m: float
    force_limit_n: float

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("TwoMassBody.name is empty")
        positive = {"m1_kg": "kg", "m2_kg": "kg", "travel_limit_m": "m", "force_limit_n": "N"}
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"TwoMassBody.{f.name} = {value!r}: must be a finite number")
            if f.name in positive and not value > 0.0:
                raise ValueError(f"TwoMassBody.{f.name} = {value!r}: must be > 0 {positive[f.name]}")
            if f.name not in positive and value < 0.0:
                raise ValueError(f"TwoMassBody.{f.name} = {value!r}: must be ≥ 0")
        if self.travel_limit_m >= (REST_X_M[1] - REST_X_M[0]) / 2.0:
            raise ValueError(f"TwoMassBody.travel_limit_m = {self.travel_limit_m!r}: must be below half "
                             f"the rest spacing, {(REST_X_M[1] - REST_X_M[0]) / 2.0} m, so the masses "
                             f"cannot pass each other")


TWO_MASSES: dict[str, TwoMassBody] = {
    "two_mass_spring": TwoMassBody(name="two_mass_spring", m1_kg=1.0, m2_kg=1.0, k1_n_m=20.0,
                                   k2_n_m=10.0, c1_n_s_m=0.2, c2_n_s_m=0.2, travel_limit_m=0.2,
                                   force_limit_n=20.0),
}


def urdf_text(b: TwoMassBody) -> str:
    """The URDF of chain ``b`` (see the module docstring for frames and conventions)."""
    a = BLOCK_SIZE_M

    def block(i: int, mass: float, effort: float, colour: str) -> str:
        inertia = _num(mass * 2.0 * a * a / 12.0)
        return f'''  <joint name="slide_{i}" type="prismatic">
    <parent link="world"/>
    <child link="mass_{i}"/>
    <origin xyz="{_num(REST_X_M[i - 1])} 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="{_num(effort)}" lower="{_num(-b.travel_limit_m)}" upper="{_num(b.travel_limit_m)}" velocity="100"/>
  </joint>
  <link name="mass_{i}">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="{_num(mass)}"/>
      <inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="{_num(a)} {_num(a)} {_num(a)}"/></geometry>
      <material name="{colour}"/>
    </visual>
  </link>
'''

    return f'''<?xml version="1.0"?>
<!-- Generated by pipeline/robots/two_mass_urdf.py for "{b.name}"; edit the generator, not this file.
     Springs k1 = {_num(b.k1_n_m)} N/m, k2 = {_num(b.k2_n_m)} N/m and dampers c1 = {_num(b.c1_n_s_m)} N s/m, c2 = {_num(b.c2_n_s_m)} N s/m
     are applied as generalised forces by the simulators, not by this file. -->
<robot name="{b.name}">
  <material name="grey"><color rgba="0.7 0.7 0.7 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.9 1"/></material>
  <link name="world"/>
{block(1, b.m1_kg, 0.0, "grey")}{block(2, b.m2_kg, b.force_limit_n, "blue")}</robot>
'''


def description_text(b: TwoMassBody) -> str:
    """The robot description beside body ``b``'s URDF: a fixed base, the force on mass 2 as the
    one input, no contacts (a smooth body of thesis 3.2)."""
    return f'''# Generated by pipeline/robots/two_mass_urdf.py for "{b.name}"; edit the generator, not this file.
urdf = "{b.name}.urdf"
family = "smooth"
summary = "two masses on sliders joined by springs and dampers, the force on mass 2"

[base]
kind = "fixed"

[motors.slide_2]
torque_limit_nm = {b.force_limit_n!r}   # a force [N] on mass 2

[motion]
joints = ["slide_1", "slide_2"]
'''
