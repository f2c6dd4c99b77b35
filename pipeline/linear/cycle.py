"""The linearised cycle of a linear discrete model along a reference motion: the input of the
field construction (``pipeline.field.build.fit_field_on_cycle``), which is system-agnostic.

For x_{k+1} = A_d x_k + B_d u_k every step has A_i = A_d, B_i = B_d and
C_i = x_r,i+1 − A_d x_r,i − B_d u_r,i (zero up to round-off for a motion made on the model).
There are no stance sides and no impacts.
"""
from __future__ import annotations

import numpy as np

from pipeline.field.linearise import LinearisedCycle
from pipeline.linear.regulated_motion import RegulatedMotion


def linear_cycle(motion: RegulatedMotion) -> LinearisedCycle:
    """The LinearisedCycle of ``motion`` on its own discrete model."""
    M = motion.samples
    x, u = motion.x, motion.u
    nxt = np.roll(x, -1, axis=0)
    C = nxt - x @ motion.A_d.T - np.outer(u, motion.B_d)
    return LinearisedCycle(x_ref=x.copy(), u_ref=u.copy(), A=np.repeat(motion.A_d[None], M, axis=0),
                           B=np.repeat(motion.B_d[None], M, axis=0), C=C,
                           dt_s=np.full(M, motion.dt_s), side=np.zeros(M, dtype=int),
                           switch_after=np.zeros(M, dtype=bool), defect=np.abs(C).max(axis=1))
