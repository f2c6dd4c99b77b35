"""The held rows of a contact mode and the inelastic projection on them, for any robot description.

A mode holds, of each of its contacts, the world x and z of a sticking ``point`` and the z of a
``roller`` or ``slide`` (``pipeline.contact.kinds``). ``ModeRows`` gives, at (q, v), their
Jacobian J (R, nv) and J̇ v (R,) from Pinocchio's frame Jacobians and classical accelerations
(world-aligned), and the inelastic projection v ← v − M⁻¹Jᵀ(J M⁻¹Jᵀ)⁺ J v: what a rigid floor does
at once to a velocity that would move a held point, and the impact map of a touchdown (M(v⁺ − v⁻)
= Jᵀ Λ, J v⁺ = 0). Redundant rows (a flat foot's two points on one rigid link) are handled by the
pseudo-inverse. The field's linearisation (``pipeline.field.core_linearise.ContactDynamics``) and
the closed loop on the hybrid model (``pipeline.sim.core_hybrid``) share it.

The modes are taken as objects with ``name``, ``contacts`` and ``kinds`` (a contact schedule's
``modes``; this package sits beside ``contact``, not above it).
"""
from __future__ import annotations

from typing import Iterable

import numpy as np
import pinocchio as pin

from pipeline.robots.multibody import Multibody

X, Z = 0, 2


class ModeRows:
    """The held rows of each mode of ``modes`` for the contacts ``contact_names`` of ``mb``."""

    def __init__(self, mb: Multibody, contact_names: tuple[str, ...], modes: Iterable):
        self.mb = mb
        self.data = mb.new_data()
        self.names = tuple(contact_names)
        self.frames = [mb.contact_frame[n] for n in self.names]
        # held world axes of each contact in each mode (empty: not active in that mode)
        self.axes = []
        for mode in modes:
            kinds = dict(zip(mode.contacts, mode.kinds))
            unknown = sorted(set(kinds) - set(self.names))
            if unknown:
                raise ValueError(f"contact schedule mode {mode.name!r} names {unknown}, not contacts "
                                 f"of the motion ({', '.join(self.names)})")
            self.axes.append([((X, Z) if kinds[n] == "point" else (Z,)) if n in kinds else ()
                              for n in self.names])
        self._active = [np.array([bool(a) for a in axes]) for axes in self.axes]
        # each mode's held rows as (frame, world axes) per active contact, in the rows' order
        self._plan = [[(self.frames[c], list(axes[c])) for c in np.nonzero(act)[0]]
                      for axes, act in zip(self.axes, self._active)]
        self._zero = np.zeros(mb.nv)

    def active(self, mode: int) -> np.ndarray:
        """(C,) bool: the contacts held in ``mode`` (a copy)."""
        return self._active[mode].copy()

    def rows(self, q: np.ndarray, v: np.ndarray, mode: int, velocity_terms: bool):
        """(J (R, nv), J̇ v (R,)) of the mode's held rows at (q, v), world-aligned; the frames
        placed at q (``data.oMf``). Without ``velocity_terms`` J̇ v is zeros."""
        model, data = self.mb.model, self.data
        if velocity_terms:
            pin.forwardKinematics(model, data, q, v, self._zero)
            pin.computeJointJacobians(model, data)       # at the placements just computed
        else:
            pin.computeJointJacobians(model, data, q)
        return self.placed_rows(data, mode, velocity_terms)

    def placed_rows(self, data, mode: int, velocity_terms: bool):
        """``rows`` from a ``data`` (of ``mb.model``) whose joint placements and Jacobians — and,
        with ``velocity_terms``, velocities and accelerations at a = 0 — are already computed
        (``computeJointJacobians`` after ``forwardKinematics``, or ``computeAllTerms``)."""
        model = self.mb.model
        plan = self._plan[mode]
        pin.updateFramePlacements(model, data)
        if len(plan) == 1:
            f, axes = plan[0]
            J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[axes]
            dJv = (pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear[axes]
                   if velocity_terms else np.zeros(len(axes)))
            return J, dJv
        J = np.concatenate([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[axes] for f, axes in plan]
                           ).reshape(-1, model.nv)
        dJv = (np.concatenate([pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear[axes]
                               for f, axes in plan]) if velocity_terms else np.zeros(J.shape[0]))
        return J, dJv

    def project(self, q: np.ndarray, v: np.ndarray, mode: int) -> np.ndarray:
        """v ← v − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁺ J v: the inelastic projection on the mode's held rows."""
        if not self._active[mode].any():
            return v
        J, _ = self.rows(q, v, mode, velocity_terms=False)
        Minv = np.linalg.inv(pin.crba(self.mb.model, self.data, q))
        Minv = 0.5 * (Minv + Minv.T)
        lam = np.linalg.lstsq(J @ Minv @ J.T, J @ v, rcond=1e-10)[0]
        return v - Minv @ J.T @ lam
