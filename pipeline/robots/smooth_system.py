"""The smooth (contact-free) bodies of thesis ch. 3.2 as Pinocchio models: dynamics, linearisation, RK4.

A smooth system is a fixed-base body with one input u and no contacts, whose state is
x = (q, v) (nq = nv). Its equations of motion are

    M(q) v̇ + h(q, v) = S u − D v − K q

with S the actuation column (the generalised force of a unit input), D the viscous damping and
K the stiffness matrices. Pinocchio's URDF model supplies M and h (gravity, Coriolis); S, D and K
come from the body's dataclass (the two-mass chain's springs and dampers couple the masses, which
no URDF element expresses) and are applied as generalised forces, as the PyBullet harness does.

The cart-poles (thesis A.1–A.5) linearised about upright and the two-mass chain (A.6–A.10)
about rest give the matrices of appendix A; ``linearise`` computes them from Pinocchio's ABA
derivatives, at any state.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from pipeline.errors import UnknownNameError
from pipeline.robots.cartpole_urdf import CartPoleBody
from pipeline.robots.registry import body, robot_kind, robot_names, urdf_path
from pipeline.robots.two_mass_urdf import TwoMassBody

SMOOTH_KINDS = ("cartpole", "two_mass")
"""Robot kinds that are smooth systems (the tap-dance bodies have contacts and are not)."""

_JOINTS = {"cartpole": ("slider", "hinge"), "two_mass": ("slide_1", "slide_2")}
_STATE = {"cartpole": (("y", "theta", "y_dot", "theta_dot"), ("m", "rad", "m/s", "rad/s")),
          "two_mass": (("y1", "y2", "y1_dot", "y2_dot"), ("m", "m", "m/s", "m/s"))}


@dataclass(frozen=True)
class SmoothSystem:
    """A fixed-base, single-input body without contacts: q (nq,), v (nv,), state x = (q, v).

    Attributes:
        name: robot name; kind: "cartpole" or "two_mass".
        model: the Pinocchio model (do not mutate); nq = nv.
        actuation: (nv,) S, the generalised force of a unit input (N per N on a slider, N·m per N
            on a hinge).
        stiffness: (nv, nv) K, the generalised force −K q [N/m on sliders].
        damping: (nv, nv) D, the generalised force −D v [N·s/m on sliders, N·m·s/rad on hinges].
        state_names: names of the 2 nv state coordinates, e.g. ("y", "theta", "y_dot", "theta_dot").
        state_units: their units, e.g. ("m", "rad", "m/s", "rad/s").
        input_limit: |u| limit [N].
        position_limits: (nq, 2) lower and upper bounds of q (the URDF's) [m or rad].

    The arrays are copied and made read-only (``load_smooth_system`` shares one instance).
    """

    name: str
    kind: str
    model: pin.Model
    actuation: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    state_names: tuple
    state_units: tuple
    input_limit: float
    position_limits: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in SMOOTH_KINDS:
            raise ValueError(f"SmoothSystem.kind = {self.kind!r}: must be one of {SMOOTH_KINDS}")
        nq, nv = self.model.nq, self.model.nv
        if nq != nv:
            raise ValueError(f"SmoothSystem {self.name!r}: nq = {nq} != nv = {nv} (x = (q, v) needs "
                             f"one coordinate per degree of freedom)")
        shapes = {"actuation": (nv,), "stiffness": (nv, nv), "damping": (nv, nv),
                  "position_limits": (nq, 2)}
        for key, shape in shapes.items():
            arr = np.array(getattr(self, key), dtype=float)
            if arr.shape != shape:
                raise ValueError(f"SmoothSystem.{key}: shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"SmoothSystem.{key} is not finite: {arr}")
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)
        for key in ("state_names", "state_units"):
            value = tuple(getattr(self, key))
            if len(value) != 2 * nv:
                raise ValueError(f"SmoothSystem.{key} = {value}: needs {2 * nv} entries (q then v)")
            object.__setattr__(self, key, value)
        if not (np.isfinite(self.input_limit) and self.input_limit > 0.0):
            raise ValueError(f"SmoothSystem.input_limit = {self.input_limit!r}: must be > 0 N")
        if not np.all(self.position_limits[:, 0] < self.position_limits[:, 1]):
            raise ValueError(f"SmoothSystem.position_limits: lower ≥ upper in {self.position_limits}")

    @property
    def n_states(self) -> int:
        """2 nv, the length of x."""
        return 2 * self.model.nv

    def new_data(self) -> pin.Data:
        """A fresh Pinocchio data (one per thread / simulation)."""
        return self.model.createData()


def smooth_names() -> tuple[str, ...]:
    """Every robot that ``load_smooth_system`` accepts."""
    return tuple(sorted(n for kind in SMOOTH_KINDS for n in robot_names(kind)))


def _matrices(params: CartPoleBody | TwoMassBody) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S, K, D of a body from its dataclass (see the generators' module docstrings)."""
    if isinstance(params, CartPoleBody):
        return (np.array([1.0, 0.0]), np.zeros((2, 2)),
                np.diag([params.cart_damping_n_s_m, params.pole_damping_n_m_s_rad]))
    k1, k2, c1, c2 = params.k1_n_m, params.k2_n_m, params.c1_n_s_m, params.c2_n_s_m
    return (np.array([0.0, 1.0]), np.array([[k1 + k2, -k2], [-k2, k2]]),
            np.array([[c1 + c2, -c2], [-c2, c2]]))


@lru_cache(maxsize=None)
def load_smooth_system(name: str) -> SmoothSystem:
    """Load smooth robot ``name`` from ``assets/robots/<name>.urdf`` (cached per process).

    Raises UnknownNameError, listing the smooth robots, for any other name (a tap-dance body too).
    """
    smooth = smooth_names()
    if name not in smooth:
        raise UnknownNameError("smooth robot", name, smooth)
    kind, params = robot_kind(name), body(name)
    path = urdf_path(name)
    model = pin.buildModelFromUrdf(str(path))
    expected = ["universe", *_JOINTS[kind]]
    if list(model.names) != expected:
        raise ValueError(f"{path.name}: joints {list(model.names)}, expected {expected}")
    actuation, stiffness, damping = _matrices(params)
    if kind == "cartpole" and not np.array_equal(model.damping, np.diag(damping)):
        raise ValueError(f"{path.name}: joint damping {model.damping} differs from the body's "
                         f"{np.diag(damping)}; regenerate the file (python -m pipeline.robots.registry)")
    names, units = _STATE[kind]
    return SmoothSystem(name=name, kind=kind, model=model, actuation=actuation, stiffness=stiffness,
                        damping=damping, state_names=names, state_units=units,
                        input_limit=float(params.force_limit_n),
                        position_limits=np.column_stack([model.lowerPositionLimit,
                                                         model.upperPositionLimit]))


def generalised_force(system: SmoothSystem, q: np.ndarray, v: np.ndarray, u: float) -> np.ndarray:
    """τ = S u − D v − K q (nv,): the input, damping and spring forces on the joints [N or N·m]."""
    return system.actuation * float(u) - system.damping @ v - system.stiffness @ q


def flow(system: SmoothSystem, data: pin.Data, x: np.ndarray, u: float) -> np.ndarray:
    """ẋ = (v, ABA(q, v, S u − D v − K q)) (2 nv,) under input u [N]."""
    x = np.asarray(x, dtype=float)
    nv = system.model.nv
    q, v = x[:nv], x[nv:]
    a = pin.aba(system.model, data, q, v, generalised_force(system, q, v, u))
    return np.concatenate([v, a])


def linearise(system: SmoothSystem, x0: np.ndarray | None = None,
              u0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A = ∂ẋ/∂x (2nv, 2nv) and B = ∂ẋ/∂u (2nv,) at (x0, u0); x0 defaults to zeros (upright / rest).

    From Pinocchio's ABA derivatives at τ0 = S u0 − D v0 − K q0, with the chain rule through τ:
    ∂a/∂q = ∂ABA/∂q − M⁻¹K, ∂a/∂v = ∂ABA/∂v − M⁻¹D, ∂a/∂u = M⁻¹S.
    """
    nv = system.model.nv
    x0 = np.zeros(2 * nv) if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (2 * nv,):
        raise ValueError(f"linearise({system.name!r}): x0 has shape {x0.shape}, expected ({2 * nv},)")
    q, v = x0[:nv], x0[nv:]
    data = system.new_data()
    ddq_dq, ddq_dv, minv = pin.computeABADerivatives(system.model, data, q, v,
                                                     generalised_force(system, q, v, u0))
    minv = np.triu(minv) + np.triu(minv, 1).T  # Pinocchio may fill only the upper triangle
    A = np.zeros((2 * nv, 2 * nv))
    A[:nv, nv:] = np.eye(nv)
    A[nv:, :nv] = ddq_dq - minv @ system.stiffness
    A[nv:, nv:] = ddq_dv - minv @ system.damping
    B = np.concatenate([np.zeros(nv), minv @ system.actuation])
    return A, B


def rk4_step(system: SmoothSystem, data: pin.Data, x: np.ndarray, u: float, h: float) -> np.ndarray:
    """x after one classical RK4 step of h [s] with u [N] held."""
    x = np.asarray(x, dtype=float)
    k1 = flow(system, data, x, u)
    k2 = flow(system, data, x + 0.5 * h * k1, u)
    k3 = flow(system, data, x + 0.5 * h * k2, u)
    k4 = flow(system, data, x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
