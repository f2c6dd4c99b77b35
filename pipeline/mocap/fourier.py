"""Closing a recorded cycle and fitting it with a real Fourier series (thesis: "cycle closed by FFT").

The series is θ(t) = Σ_{h=0..H} a_h cos(hωt) + b_h sin(hωt), ω = 2π / period, fitted by least
squares at the (possibly non-uniform) frame times, so it is periodic by construction; root drift
does not enter because it is fitted on the projected two-link angles, which are periodic.
Derivatives are the series' own (spectral, exact for the series).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from pipeline.errors import InputError

DEFAULT_HARMONICS = 8
"""H: smooth yet within ~0.25° RMS of the DeepMimic walk's frames (38 frames per cycle)."""
DEFAULT_SAMPLES = 200
"""N samples per cycle, as in the thesis (5 ms at a 1 s cycle)."""
ROOT_GRID_PER_HARMONIC = 64
"""Sign-change search grid for the zero crossings: this many points per harmonic (at least 512)."""


def cycle_frames(frame_dt_s: np.ndarray) -> tuple[np.ndarray, int, float]:
    """Frame times of one closed ``wrap`` cycle.

    Frame k starts at t_k = Σ_{i<k} dt_i and the period is Σ dt (the last frame's duration leads
    back to frame 0). A last frame of zero duration is the closing pose, at the same instant as the
    next cycle's frame 0: it is left out of the cycle.

    Returns (t_s (F',) [s], F' frames kept (the first F' of the clip), period [s]).
    """
    dt = np.asarray(frame_dt_s, dtype=float)
    n = dt.size - 1 if dt[-1] == 0.0 else dt.size
    t = np.concatenate(([0.0], np.cumsum(dt[:n - 1])))
    return t, n, float(dt.sum())


def evaluate_series(cos: np.ndarray, sin: np.ndarray, period_s: float, t_s: np.ndarray,
                    derivative: int = 0) -> np.ndarray:
    """θ^(derivative)(t) of the series with (H+1, K) coefficients at times t [s]; returns (T, K)."""
    t = np.asarray(t_s, dtype=float).reshape(-1)
    omega = 2.0 * np.pi / period_s
    w = np.arange(cos.shape[0]) * omega
    phase = np.outer(t, w)  # (T, H+1)
    # d^n/dt^n cos(wt) = w^n cos(wt + nπ/2), likewise sin
    shift = derivative * np.pi / 2.0
    scale = w ** derivative
    return (np.cos(phase + shift) * scale) @ cos + (np.sin(phase + shift) * scale) @ sin


@dataclass(frozen=True)
class FourierFit:
    """A least-squares real Fourier series of K periodic signals.

    Fields:
        period_s: cycle duration [s].
        cos / sin: (H+1, K) coefficients a_h, b_h (b_0 = 0) in the signals' unit.
        residual_rms: (K,) RMS of series − data at the fitted times, signals' unit.
        residual_max: (K,) largest |series − data| there.
    """

    period_s: float
    cos: np.ndarray
    sin: np.ndarray
    residual_rms: np.ndarray
    residual_max: np.ndarray

    @property
    def harmonics(self) -> int:
        """H."""
        return self.cos.shape[0] - 1

    def evaluate(self, t_s: np.ndarray, derivative: int = 0) -> np.ndarray:
        """(T, K) the series or its ``derivative``-th time derivative at times ``t_s`` [s]."""
        return evaluate_series(self.cos, self.sin, self.period_s, t_s, derivative)


def fit_fourier(t_s: np.ndarray, values: np.ndarray, period_s: float,
                harmonics: int = DEFAULT_HARMONICS) -> FourierFit:
    """Least-squares fit of (F, K) ``values`` at times ``t_s`` [s] with ``harmonics`` harmonics.

    Needs F ≥ 2H + 1 samples (else the fit is underdetermined: ``ValueError``).
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    y = np.asarray(values, dtype=float)
    y2 = y.reshape(t.size, -1)
    if harmonics < 0 or 2 * harmonics + 1 > t.size:
        raise ValueError(f"{harmonics} harmonics need at least {2 * harmonics + 1} samples, got {t.size}")
    omega = 2.0 * np.pi / period_s
    phase = np.outer(t, np.arange(harmonics + 1) * omega)
    design = np.concatenate([np.cos(phase), np.sin(phase[:, 1:])], axis=1)  # (F, 2H+1)
    coef, *_ = np.linalg.lstsq(design, y2, rcond=None)
    cos = coef[:harmonics + 1]
    sin = np.vstack([np.zeros((1, y2.shape[1])), coef[harmonics + 1:]])
    residual = design @ coef - y2
    return FourierFit(period_s=float(period_s), cos=cos, sin=sin,
                      residual_rms=np.sqrt(np.mean(residual ** 2, axis=0)),
                      residual_max=np.max(np.abs(residual), axis=0))


def resample(fit: FourierFit, samples: int = DEFAULT_SAMPLES
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t_s (N,) uniform in [0, period) [s], θ, θ̇ [·/s], θ̈ [·/s²] each (N, K)) from the series."""
    t = np.arange(samples) * (fit.period_s / samples)
    return t, fit.evaluate(t, 0), fit.evaluate(t, 1), fit.evaluate(t, 2)


def zero_crossings(fit: FourierFit, signal: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """All zero crossings of signal ``signal`` over one period, by sign change then ``brentq``.

    Returns (times (Z,) in [0, period) [s] ascending, slope signs (Z,): +1 rising, −1 falling).
    """
    period = fit.period_s
    m = max(ROOT_GRID_PER_HARMONIC * max(fit.harmonics, 1), 512)
    grid = np.linspace(0.0, period, m + 1)
    f = lambda t: float(fit.evaluate(np.array([t]))[0, signal])
    v = fit.evaluate(grid)[:, signal]
    roots = []
    for i in range(m):
        if v[i] == 0.0:
            roots.append(grid[i])
        elif v[i] * v[i + 1] < 0.0:
            roots.append(brentq(f, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14))
    times = np.mod(np.array(roots, dtype=float), period)
    times.sort()
    slopes = np.sign(fit.evaluate(times, 1)[:, signal]).astype(int) if times.size else np.zeros(0, int)
    return times, slopes


def switch_times(fit: FourierFit, file: str | None = None) -> np.ndarray:
    """(2,) stance switches of θ1 (signal 0) [s]: [left→right (θ1 rises through 0), right→left].

    Raises ``InputError`` (naming ``file``) unless θ1 crosses zero exactly twice per cycle, once
    each way: otherwise the clip has no single stance alternation per cycle.
    """
    times, slopes = zero_crossings(fit, 0)
    if times.size != 2 or set(slopes.tolist()) != {1, -1}:
        found = ", ".join(f"{t:.4f} s ({'rising' if s > 0 else 'falling'})" for t, s in zip(times, slopes))
        raise InputError(f"expected exactly 2 zero crossings of theta1 per cycle (one stance alternation), "
                         f"found {times.size}" + (f": {found}" if found else ""),
                         file=file, field="theta1")
    rising = times[slopes > 0][0]
    falling = times[slopes < 0][0]
    return np.array([rising, falling])


def _cyclic_distance(a: np.ndarray, b: float, period_s: float) -> np.ndarray:
    return np.abs((a - b + period_s / 2.0) % period_s - period_s / 2.0)


def switch_times_by_feet(fit: FourierFit, right_on_s: float, left_on_s: float,
                         file: str | None = None) -> tuple[np.ndarray, int]:
    """((2,) [left→right, right→left] switches [s], number of θ1 zero crossings in the cycle).

    With exactly two crossings, one each way, they are the switches (as ``switch_times``). With
    more (a brief sway back across zero), the rising crossing nearest to the instant the right foot
    takes the weight (``right_on_s``, from the feet) and the falling one nearest to ``left_on_s``.
    Raises ``InputError`` (naming ``file``) when θ1 does not both rise and fall through zero.
    """
    times, slopes = zero_crossings(fit, 0)
    rising, falling = times[slopes > 0], times[slopes < 0]
    if rising.size == 0 or falling.size == 0:
        raise InputError(f"theta1 (the lateral lean) crosses zero {times.size} times and never "
                         f"{'rises' if rising.size == 0 else 'falls'}: the body does not sway from foot "
                         f"to foot, so the two-link model's stance (the sign of theta1) cannot follow it",
                         file=file, field="theta1")
    if times.size == 2:
        return np.array([rising[0], falling[0]]), 2
    period = fit.period_s
    r = rising[np.argmin(_cyclic_distance(rising, right_on_s, period))]
    f = falling[np.argmin(_cyclic_distance(falling, left_on_s, period))]
    return np.array([r, f]), int(times.size)


def stance_between(t_s: np.ndarray, switches_s: np.ndarray, period_s: float) -> np.ndarray:
    """(N,) int8 stance at times ``t_s``: +1 (right) from the left→right switch to the right→left one."""
    rise, fall = float(switches_s[0]), float(switches_s[1])
    phase = np.mod(np.asarray(t_s, dtype=float) - rise, period_s)
    return np.where(phase < np.mod(fall - rise, period_s), 1, -1).astype(np.int8)
