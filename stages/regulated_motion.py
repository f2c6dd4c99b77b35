"""Stage ``regulated_motion``: the source body's reference motion X_r as the thesis made it
(3.2.2): an optimal regulator (discrete LQR on the zero-order-hold model) holds it at its
equilibrium while an external target pattern moves its first coordinate (the cart)."""
from __future__ import annotations

from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import Field, model_validator

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import StageFailure
from pipeline.linear.discretise import zero_order_hold
from pipeline.linear.lqr import discrete_lqr
from pipeline.linear.regulated_motion import RegulatedMotion, TargetPattern, regulated_motion
from pipeline.params import Check, NonNegative, Positive, PositiveFinite, Refusal, stage_params


@stage_params("regulated_motion")
class RegulatedMotionParams:
    """``[regulated_motion]``.

    Attributes:
        period_s: period P of the target pattern and of the motion [s].
        amplitudes: target pattern harmonics a_1, a_2, … of the first coordinate [m].
        phases_rad: their phases [rad].
        samples_per_cycle: N; the discrete model's step is P / N [s] (the field's step too).
        lqr_state_weights: diagonal of Q, in the state's units (y, θ, ẏ, θ̇ for a cart–pole).
        lqr_input_weight: r [1/N²].
    Defaults: a 2 s sway of ±0.1 m; the pole then swings about ±0.12 rad, where sin θ differs from
    θ by 0.2 %, so the linear model is what the PyBullet body does.
    """

    period_s: PositiveFinite = 2.0
    amplitudes: Annotated[tuple[Annotated[float, Field(allow_inf_nan=False)], ...],
                          Check("a non-empty array of finite numbers, one of them non-zero",
                                lambda a: any(x != 0 for x in a))] = (0.1,)
    phases_rad: tuple[float, ...] = ()
    samples_per_cycle: Annotated[int, Field(ge=8, le=5000)] = 200
    lqr_state_weights: tuple[NonNegative, NonNegative, NonNegative, NonNegative] = (10.0, 10.0, 1.0, 1.0)
    lqr_input_weight: Positive = 0.1

    @model_validator(mode="after")
    def _a_phase_per_harmonic_at_most(self) -> RegulatedMotionParams:
        if len(self.phases_rad) > len(self.amplitudes):
            raise Refusal("phases_rad", f"must have at most one phase per amplitude ({len(self.amplitudes)})",
                          self.phases_rad)
        return self


def run(params: RegulatedMotionParams, inputs: Mapping[str, Any], ctx: StageContext) -> RegulatedMotion:
    source = inputs["linear_models"].source
    dt = params.period_s / params.samples_per_cycle
    A_d, B_d = zero_order_hold(source.A, source.B, dt)
    gain = discrete_lqr(A_d, B_d, np.array(params.lqr_state_weights), params.lqr_input_weight)
    pattern = TargetPattern(period_s=params.period_s, amplitudes=tuple(params.amplitudes),
                            phases_rad=tuple(params.phases_rad))
    motion = regulated_motion(A_d, B_d, gain, pattern, params.samples_per_cycle, source.name)
    peak_u = float(np.max(np.abs(motion.u)))
    if peak_u > source.input_limit_n:
        raise StageFailure(f"the regulated motion needs |u| = {peak_u:.3g} N, beyond {source.name}'s "
                           f"limit {source.input_limit_n} N: lower [regulated_motion] amplitudes",
                           {"peak_input_n": peak_u, "input_limit_n": source.input_limit_n})
    amp = 0.5 * np.ptp(motion.x, axis=0)
    ctx.log(f"regulated_motion {source.name}: LQR gain {np.round(gain, 3).tolist()}, amplitudes "
            + ", ".join(f"{n} ±{a:.3g} {u}" for n, a, u in zip(source.state_names, amp, source.state_units))
            + f", peak |u| {peak_u:.3g} N, periodicity defect {motion.defect:.1e}")
    return motion


STAGE = Stage(name="regulated_motion", version=1, params=RegulatedMotionParams,
              inputs=("linear_models",), output=RegulatedMotion, run=run)
