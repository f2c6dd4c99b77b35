"""The phase a run is at in its own cycle, read off its state rather than its clock.

A clock-free field settles on its own pace: ``tapdance-small``'s rocks at 0.97 of the motion's, so
after 3 periods of run time the body is 0.09 of a cycle behind the motion's clock, and a push timed
"at phase 0.1" by the clock lands just after the touchdown, at the body's phase 0.01. A
disturbance meant for a phase of the gait (mid-stance, say) is therefore timed by the body's state.

``BodyClock`` holds the motion's cycle: its knots' states x_k (q, v) and times t_k, the last knot
the first one again (a periodic motion, ``t_K − t_0`` = the period); two knots may share a time
(an impact's states before and after it: the segment between them has one phase). A state's phase is that of its
nearest point on the closed polygon through the knots, in amplitude-normalised coordinates (each
coordinate divided by half its peak-to-peak over the cycle, floored at 1e-6), with the coordinates
in ``drop`` left out — the base's forward position, which a walk carries away from the cycle:
on the segment k → k + 1 the nearest point is x_k + w (x_{k+1} − x_k), w clipped to [0, 1], and
its phase (t_k + w (t_{k+1} − t_k) − t_0) / period. ``crossing_time`` is the first logged instant,
at or after a given run time, at which that phase passes a given φ going forward — the logged
samples' spacing is the timing's resolution.

Measured (``tests/test_body_phase.py``): on the motion's own states, resampled between its knots,
the phase is the time's to 1e-9 of a cycle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AMPLITUDE_FLOOR = 1e-6
CHUNK = 1024
"""States matched to the polygon at once (memory: CHUNK × knots × coordinates floats)."""


@dataclass(frozen=True)
class BodyClock:
    """The motion's cycle to read a state's phase off: ``x_ref`` (K, n) the knots' states, the
    last the first again, ``t_ref_s`` (K,) their times [s]; ``drop``: coordinates left out."""

    x_ref: np.ndarray
    t_ref_s: np.ndarray
    drop: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        x, t = np.asarray(self.x_ref, float), np.asarray(self.t_ref_s, float)
        if x.ndim != 2 or x.shape[0] < 3 or t.shape != (x.shape[0],):
            raise ValueError(f"BodyClock: x_ref {x.shape} and t_ref_s {t.shape}: need (K, n) and (K,), K ≥ 3")
        if not (np.all(np.diff(t) >= 0.0) and t[-1] > t[0]):
            raise ValueError("BodyClock: t_ref_s must not decrease, and must span a period")
        if any(not 0 <= d < x.shape[1] for d in self.drop) or len(set(self.drop)) >= x.shape[1]:
            raise ValueError(f"BodyClock: drop {self.drop} for {x.shape[1]} coordinates")

    @property
    def period_s(self) -> float:
        return float(self.t_ref_s[-1] - self.t_ref_s[0])

    def phase(self, x: np.ndarray) -> np.ndarray:
        """(T,) the phase in [0, 1) of each state of ``x`` (T, n) (module docstring)."""
        ref = np.asarray(self.x_ref, float)
        keep = [i for i in range(ref.shape[1]) if i not in self.drop]
        ref = ref[:, keep]
        amp = np.maximum(0.5 * (ref.max(axis=0) - ref.min(axis=0)), AMPLITUDE_FLOOR)
        start = ref[:-1] / amp                              # the closed polygon's K − 1 segments
        seg = ref[1:] / amp - start
        seg_sq = np.maximum((seg ** 2).sum(axis=1), 1e-300)
        t = np.asarray(self.t_ref_s, float)
        z = np.atleast_2d(np.asarray(x, float))[:, keep] / amp
        out = np.empty(z.shape[0])
        for a in range(0, z.shape[0], CHUNK):
            d = z[a:a + CHUNK, None, :] - start[None]
            w = np.clip((d * seg[None]).sum(-1) / seg_sq, 0.0, 1.0)
            dist = ((d - w[..., None] * seg[None]) ** 2).sum(-1)
            best = np.argmin(dist, axis=1)
            wb = w[np.arange(best.size), best]
            out[a:a + CHUNK] = (t[best] + wb * (t[best + 1] - t[best]) - t[0]) / self.period_s
        return np.mod(out, 1.0)

    def crossing_time(self, t_s: np.ndarray, x: np.ndarray, after_s: float, phase: float) -> float:
        """The first logged time [s] at or after ``after_s`` at which the phase of the logged
        states ``x`` (T, n) at ``t_s`` (T,) passes ``phase`` going forward: the sample before it
        less than half a cycle short of ``phase``, this one at or past it by less than half a
        cycle. NaN when it never does."""
        t = np.asarray(t_s, float)
        ok = np.isfinite(np.asarray(x, float)).all(axis=1)
        t, xs = t[ok], np.asarray(x, float)[ok]
        if t.size < 2:
            return float("nan")
        ahead = np.mod(self.phase(xs) - phase, 1.0)         # how far past φ, in cycles
        passed = (ahead[1:] < 0.5) & (ahead[:-1] >= 0.5) & (t[1:] >= after_s)
        i = np.nonzero(passed)[0]
        return float(t[i[0] + 1]) if i.size else float("nan")
