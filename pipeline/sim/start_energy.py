"""How large a perturbed start is in energy: the change of mechanical energy (kinetic plus
gravitational, Pinocchio's CRBA and potential energy) of each start against the motion's own
state at the knot the starts were drawn at.

A box of ± a fraction of each coordinate's amplitude is not the same disturbance at every knot:
on the tap dancer at mid-stance (knot 50) the orbit's kinetic energy is 0.50 mJ and 100 draws of
±10 % change the mechanical energy by −2.5 … +2.3 mJ, while at the touchdown knot (kinetic energy
53 mJ, the draws that rest on the lifting foot redrawn) they change it by −9.9 … +18.4 mJ — against a
barrier to tipping over the stance foot of 2.7 mJ (README "Robustness"). The report writes the
spread beside the survivors, so a count is read with the size of what it survived.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.multibody import Multibody


def mechanical_energy_j(mb: Multibody, q: np.ndarray, v: np.ndarray, data: pin.Data | None = None) -> float:
    """½ vᵀ M(q) v + the gravitational potential energy at q [J]."""
    data = mb.new_data() if data is None else data
    q, v = np.asarray(q, float), np.asarray(v, float)
    M = pin.crba(mb.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return float(0.5 * v @ M @ v + pin.computePotentialEnergy(mb.model, data, q))


@dataclass(frozen=True)
class EnergySpread:
    """The starts' mechanical-energy changes against the orbit at ``knot``: ``changes_mj`` (n,)
    [mJ], and the orbit's kinetic energy there ``orbit_kinetic_mj`` [mJ]."""

    knot: int
    changes_mj: np.ndarray
    orbit_kinetic_mj: float

    def text(self) -> str:
        """"the draws change the mechanical energy by −2.5 … +2.3 mJ (mean |ΔE| 1.2 mJ; the
        orbit's kinetic energy there 0.50 mJ)"; "" for no starts."""
        d = self.changes_mj
        if not d.size:
            return ""
        return (f"the starts change the mechanical energy by {d.min():+.3g} … {d.max():+.3g} mJ (mean |ΔE| "
                f"{np.abs(d).mean():.3g} mJ; the orbit's kinetic energy there {self.orbit_kinetic_mj:.3g} mJ)")


def energy_spread(mb: Multibody, trajectory: RobotTrajectory, knot: int, states) -> EnergySpread:
    """The spread of ``states`` ((q₀, v₀) pairs [m, rad, m/s, rad/s]) against the motion's state
    at ``knot``."""
    data = mb.new_data()
    q_k, v_k = np.asarray(trajectory.q[knot], float), np.asarray(trajectory.v[knot], float)
    ref = mechanical_energy_j(mb, q_k, v_k, data)
    kinetic = ref - mechanical_energy_j(mb, q_k, np.zeros_like(v_k), data)
    changes = np.array([mechanical_energy_j(mb, q, v, data) - ref for q, v in states], dtype=float)
    return EnergySpread(knot=int(knot), changes_mj=1e3 * changes, orbit_kinetic_mj=1e3 * kinetic)
