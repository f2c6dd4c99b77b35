"""URDF text for the cart–inverted-pendulum bodies "Small" and "Large" (thesis ch. 3.2, appendix A.1–A.5).

One file is loaded by both Pinocchio and PyBullet. The layout follows
``pybullet_data/cartpole.urdf``:

    world ─slider (prismatic x)→ cart ─hinge (revolute y)→ pole

q = (y, θ) [m, rad]: the cart's displacement along world x and the pole's angle from upright.
At q = 0 the pole points up along +z. A positive rotation about +y turns +z toward +x, so θ > 0
moves the pole top toward +x, which is the thesis' sign convention: with ℓ the hinge → pole CoM
distance and I the pole's inertia about its CoM, the equations linearised about upright are

    (m_c + m) ÿ + m ℓ θ̈        = −d_c ẏ + u              (A.1)
    m ℓ ÿ + (I + m ℓ²) θ̈       = m g ℓ θ − d_ℓ θ̇         (A.2)

The viscous dampings d_c, d_ℓ are written as the joints' ``<dynamics damping>`` (Pinocchio reads
them into ``model.damping``), but both engines apply them explicitly as generalised forces −D v;
PyBullet's own joint damping is zeroed. The links have no collision shapes: these bodies have no
contacts.

The generator is the single place where masses and lengths become a URDF: the files in
``assets/robots/`` are its output (a test checks they are up to date).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

POLE_RADIUS_M = 0.01
"""Radius of the pole (a thin uniform cylinder): only its inertia about its own axis depends on it."""
CART_SIZE_M = (0.30, 0.20, 0.10)
"""Cart box (x, y, z) [m], for the visual and its (irrelevant, it only translates) inertia."""
HINGE_LIMIT_RAD = math.pi
"""The hinge's URDF range ±π [rad]: a revolute joint (one coordinate, nq = nv) that never binds
before a run counts as diverged."""


def exact_number(x: float) -> str:
    """A float as the shortest text that reads back to the same double, so Pinocchio and PyBullet
    see exactly the dataclass' numbers (the linearisation tests compare them to 1e-10). The
    two-mass generator writes its numbers with it too."""
    return repr(float(x))


_num = exact_number


@dataclass(frozen=True)
class CartPoleBody:
    """Physical parameters of a cart–inverted pendulum. Masses [kg], lengths [m].

    The thesis gives no numbers for these bodies; ours are a table-top cart-pole. The cart weighs
    1.0 kg and carries a 0.1 kg uniform rod; Small and Large differ only in the rod's length
    (0.5 m and 1.0 m), so the Large pole falls more slowly (its unstable eigenvalue scales about as
    sqrt(g / ℓ_eff)). The cart's viscous friction on its rail is d_c = 0.1 N·s/m and the hinge's
    d_ℓ = 0.001 N·m·s/rad (a ball-bearing pivot); the rail is ±3 m and the motor force ±20 N.

    Attributes:
        name: robot name (file stem).
        cart_mass_kg: m_c; pole_mass_kg: m (a uniform rod).
        pole_length_m: L, hinge → pole tip; the CoM is at ℓ = L/2.
        cart_damping_n_s_m: d_c, viscous friction of the slider [N·s/m].
        pole_damping_n_m_s_rad: d_ℓ, viscous friction of the hinge [N·m·s/rad].
        rail_limit_m: slider range ±rail_limit_m [m].
        force_limit_n: |u| limit of the force on the cart [N].
    """

    name: str
    cart_mass_kg: float
    pole_mass_kg: float
    pole_length_m: float
    cart_damping_n_s_m: float
    pole_damping_n_m_s_rad: float
    rail_limit_m: float
    force_limit_n: float

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("CartPoleBody.name is empty")
        rules = {"cart_mass_kg": "> 0 kg", "pole_mass_kg": "> 0 kg", "pole_length_m": "> 0 m",
                 "rail_limit_m": "> 0 m", "force_limit_n": "> 0 N"}
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"CartPoleBody.{f.name} = {value!r}: must be a finite number")
            if f.name in rules and not value > 0.0:
                raise ValueError(f"CartPoleBody.{f.name} = {value!r}: must be {rules[f.name]}")
            if f.name not in rules and value < 0.0:
                raise ValueError(f"CartPoleBody.{f.name} = {value!r}: must be ≥ 0")

    @property
    def com_length_m(self) -> float:
        """ℓ, hinge → pole centre of mass [m] (half the rod's length)."""
        return self.pole_length_m / 2.0

    @property
    def pole_inertia_kgm2(self) -> float:
        """I, the rod's inertia about its CoM around the hinge axis, m L² / 12 [kg·m²]."""
        return self.pole_mass_kg * self.pole_length_m ** 2 / 12.0


def cart_pole(name: str, pole_length_m: float) -> CartPoleBody:
    """One of our cart-poles (see ``CartPoleBody`` for the shared numbers)."""
    return CartPoleBody(name=name, cart_mass_kg=1.0, pole_mass_kg=0.1, pole_length_m=pole_length_m,
                        cart_damping_n_s_m=0.1, pole_damping_n_m_s_rad=0.001, rail_limit_m=3.0,
                        force_limit_n=20.0)


CART_POLES: dict[str, CartPoleBody] = {
    "cartpole_small": cart_pole("cartpole_small", 0.5),
    "cartpole_large": cart_pole("cartpole_large", 1.0),
}


def urdf_text(b: CartPoleBody) -> str:
    """The URDF of cart-pole ``b`` (see the module docstring for frames and conventions)."""
    cx, cy, cz = CART_SIZE_M
    mc = b.cart_mass_kg
    cart_i = (mc * (cy * cy + cz * cz) / 12.0, mc * (cx * cx + cz * cz) / 12.0,
              mc * (cx * cx + cy * cy) / 12.0)
    i_across = b.pole_inertia_kgm2  # thin rod: the same about x and y through the CoM
    i_axial = b.pole_mass_kg * POLE_RADIUS_M ** 2 / 2.0
    ell = b.com_length_m
    return f'''<?xml version="1.0"?>
<!-- Generated by pipeline/robots/cartpole_urdf.py for "{b.name}"; edit the generator, not this file. -->
<robot name="{b.name}">
  <material name="grey"><color rgba="0.7 0.7 0.7 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.9 1"/></material>
  <link name="world"/>
  <joint name="slider" type="prismatic">
    <parent link="world"/>
    <child link="cart"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="{_num(b.force_limit_n)}" lower="{_num(-b.rail_limit_m)}" upper="{_num(b.rail_limit_m)}" velocity="100"/>
    <dynamics damping="{_num(b.cart_damping_n_s_m)}" friction="0"/>
  </joint>
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="{_num(mc)}"/>
      <inertia ixx="{_num(cart_i[0])}" ixy="0" ixz="0" iyy="{_num(cart_i[1])}" iyz="0" izz="{_num(cart_i[2])}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="{_num(cx)} {_num(cy)} {_num(cz)}"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="cart"/>
    <child link="pole"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="{_num(-HINGE_LIMIT_RAD)}" upper="{_num(HINGE_LIMIT_RAD)}" velocity="100"/>
    <dynamics damping="{_num(b.pole_damping_n_m_s_rad)}" friction="0"/>
  </joint>
  <link name="pole">
    <inertial>
      <origin xyz="0 0 {_num(ell)}" rpy="0 0 0"/>
      <mass value="{_num(b.pole_mass_kg)}"/>
      <inertia ixx="{_num(i_across)}" ixy="0" ixz="0" iyy="{_num(i_across)}" iyz="0" izz="{_num(i_axial)}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 {_num(ell)}" rpy="0 0 0"/>
      <geometry><cylinder radius="{_num(POLE_RADIUS_M)}" length="{_num(b.pole_length_m)}"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
</robot>
'''


def description_text(b: CartPoleBody) -> str:
    """The robot description beside body ``b``'s URDF: a fixed base, the force on the cart as the
    one input, no contacts (a smooth body of thesis 3.2)."""
    return f'''# Generated by pipeline/robots/cartpole_urdf.py for "{b.name}"; edit the generator, not this file.
urdf = "{b.name}.urdf"
family = "smooth"
summary = "cart {b.cart_mass_kg:g} kg with an inverted uniform pole {b.pole_mass_kg:g} kg, {b.pole_length_m:g} m"

[base]
kind = "fixed"

[motors.slider]
torque_limit_nm = {b.force_limit_n!r}   # a force [N] on the cart

[motion]
joints = ["slider", "hinge"]
'''
