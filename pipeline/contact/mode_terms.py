"""What one contact mode imposes on the equations of motion, as index lists the transcription reads.

For a robot and a ``ContactMode`` (plus the robot's closed loops, active in every mode):

- holds: position-level constraints, one per (point, world axis): ``stick`` (the coordinate stays
  where it touched down: p_k − p_{k−1} = 0 along a phase), ``floor`` (p = 0), ``loop`` (p_a − p_b = 0
  between two frames). Each hold is also held at velocity level (J v = 0) and carries one
  touchdown impulse and one velocity-correction multiplier γ (``pipeline.optimise.transcription``).
- forces: the generalised force Σ J_fᵀ (c_f · λ) of the mode's force variables λ, each entry a
  (point, axis, coefficient row over λ).
- force limits: rows G λ ∈ [lo, hi] (normal force ≥ f_min, friction cone).
- impulse limits: rows over the holds' impulses Λ (normal impulse ≥ 0, impulse in the cone).
- slide rows: (point, direction) with d·ẋ ≥ 0.

Points are indices into ``frames``, the one list of frames every mode of a problem refers to.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.contact.kinds import X, Z, kind
from pipeline.contact.schedule import ContactMode
from pipeline.robots.multibody import Multibody


@dataclass(frozen=True)
class Hold:
    """A held coordinate: world ``axis`` of point ``a`` (minus point ``b``'s when b ≥ 0)."""

    a: int
    b: int
    axis: int
    rule: str          # "stick" | "floor" | "loop"
    contact: str       # contact or loop name (for labels)


@dataclass(frozen=True)
class ForceTerm:
    """Force of the mode's λ on point ``point`` along world ``axis``: (coef · λ) [N]."""

    point: int
    axis: int
    coef: np.ndarray   # (n_lambda,)


@dataclass(frozen=True)
class ModeTerms:
    """See the module docstring. ``lambda_labels`` name each λ ("right_foot.x" …)."""

    mode: ContactMode
    holds: tuple[Hold, ...]
    forces: tuple[ForceTerm, ...]
    n_lambda: int
    lambda_labels: tuple[str, ...]
    lambda_rows: np.ndarray      # (r, n_lambda)
    lambda_lo: np.ndarray
    lambda_hi: np.ndarray
    lambda_row_labels: tuple[str, ...]
    impulse_rows: np.ndarray     # (s, n_holds)
    impulse_lo: np.ndarray
    impulse_hi: np.ndarray
    impulse_row_labels: tuple[str, ...]
    slides: tuple[tuple[int, int, str], ...]   # (point, direction, contact)
    active_points: tuple[int, ...]
    lambda_owner: tuple[tuple[str, int], ...]  # per λ: (contact, axis) it pushes along (loops: "")


def problem_frames(robot: Multibody) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """Names and frame ids of every point a problem on ``robot`` refers to: the contact points in
    description order, then loop frames that are not contact frames."""
    names = list(robot.description.contact_names)
    ids = [robot.contact_frame[n] for n in names]
    for loop in robot.description.loops:
        for f in (loop.frame, loop.to):
            if f != "floor" and f not in names:
                names.append(f)
                ids.append(robot.frame(f))
    return tuple(names), tuple(ids)


def mode_terms(robot: Multibody, mode: ContactMode, frame_names: tuple[str, ...], mu: float,
               f_min: float) -> ModeTerms:
    """The terms of ``mode`` on ``robot`` (see the module docstring); μ is the floor friction,
    f_min [N] the smallest normal force."""
    holds, forces, labels, owner = [], [], [], []
    lam_rows, lam_lo, lam_hi, lam_labels = [], [], [], []
    slides = []
    active = []
    counts = {"n": 0}

    def new_lambda(label: str, contact: str, axis: int) -> int:
        labels.append(label)
        owner.append((contact, axis))
        counts["n"] += 1
        return counts["n"] - 1

    pending = []  # (point, axis, {λ index: coefficient})
    for name, kname, direction in zip(mode.contacts, mode.kinds, mode.slide_direction):
        robot.description.contact(name)
        k = kind(kname)
        pt = frame_names.index(name)
        active.append(pt)
        for axis in k.stick_axes:
            holds.append(Hold(pt, -1, axis, "stick", name))
        for axis in k.floor_axes:
            holds.append(Hold(pt, -1, axis, "floor", name))
        index = {axis: new_lambda(f"{name}.{'xyz'[axis]}", name, axis) for axis in k.force_axes}
        for axis, i in index.items():
            pending.append((pt, axis, {i: 1.0}))
        n = index[Z]
        lam_rows.append({n: 1.0}), lam_lo.append(f_min), lam_hi.append(np.inf)
        lam_labels.append(f"{name}.normal_force")
        if X in index:
            t = index[X]
            lam_rows.append({t: 1.0, n: -mu}), lam_lo.append(-np.inf), lam_hi.append(0.0)
            lam_labels.append(f"{name}.friction+")
            lam_rows.append({t: -1.0, n: -mu}), lam_lo.append(-np.inf), lam_hi.append(0.0)
            lam_labels.append(f"{name}.friction-")
        if k.tangential_from_normal:
            pending.append((pt, X, {n: -float(direction) * mu}))
            slides.append((pt, int(direction), name))
    for loop in robot.description.loops:
        a = frame_names.index(loop.frame)
        b = -1 if loop.to == "floor" else frame_names.index(loop.to)
        for ax_name in loop.axes:
            axis = "xyz".index(ax_name)
            holds.append(Hold(a, b, axis, "floor" if b < 0 else "loop", loop.name))
            i = new_lambda(f"{loop.name}.{ax_name}", "", axis)
            pending.append((a, axis, {i: 1.0}))
            if b >= 0:
                pending.append((b, axis, {i: -1.0}))
    n_lambda = counts["n"]
    for pt, axis, coefs in pending:
        c = np.zeros(n_lambda)
        for i, v in coefs.items():
            c[i] += v
        forces.append(ForceTerm(pt, axis, c))

    def dense(rows: list[dict], width: int) -> np.ndarray:
        out = np.zeros((len(rows), width))
        for r, row in enumerate(rows):
            for i, v in row.items():
                out[r, i] = v
        return out

    # touchdown impulses, one per hold: normal ≥ 0 and inside the cone for stick contacts
    imp_rows, imp_lo, imp_hi, imp_labels = [], [], [], []
    for h_index, h in enumerate(holds):
        if h.rule == "floor" and h.b < 0 and h.axis == Z and h.contact in mode.contacts:
            imp_rows.append({h_index: 1.0}), imp_lo.append(0.0), imp_hi.append(np.inf)
            imp_labels.append(f"{h.contact}.normal_impulse")
            for t_index, t in enumerate(holds):
                if t.contact == h.contact and t.rule == "stick" and t.axis == X:
                    imp_rows.append({t_index: 1.0, h_index: -mu}), imp_lo.append(-np.inf), imp_hi.append(0.0)
                    imp_rows.append({t_index: -1.0, h_index: -mu}), imp_lo.append(-np.inf), imp_hi.append(0.0)
                    imp_labels += [f"{h.contact}.impulse_friction+", f"{h.contact}.impulse_friction-"]
    return ModeTerms(mode=mode, holds=tuple(holds), forces=tuple(forces), n_lambda=n_lambda,
                     lambda_labels=tuple(labels), lambda_rows=dense(lam_rows, n_lambda),
                     lambda_lo=np.array(lam_lo), lambda_hi=np.array(lam_hi),
                     lambda_row_labels=tuple(lam_labels),
                     impulse_rows=dense(imp_rows, len(holds)), impulse_lo=np.array(imp_lo),
                     impulse_hi=np.array(imp_hi), impulse_row_labels=tuple(imp_labels),
                     slides=tuple(slides), active_points=tuple(active), lambda_owner=tuple(owner))
