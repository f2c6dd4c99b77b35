"""Figures measured on a closed-loop run: cycles, step period, distance to the reference orbit."""
from __future__ import annotations

import numpy as np


def rising_crossings(t: np.ndarray, theta1: np.ndarray) -> np.ndarray:
    """Times [s] where θ1 rises through 0 (left → right stance switches), linearly interpolated."""
    s = np.sign(theta1)
    idx = np.nonzero((s[:-1] < 0) & (s[1:] >= 0))[0]
    frac = -theta1[idx] / (theta1[idx + 1] - theta1[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx])


def cycles_and_period(switches: np.ndarray, steady_fraction: float = 0.5) -> tuple[int, float]:
    """(complete cycles, mean period over the last ``steady_fraction`` of them [s], NaN if < 2)."""
    cycles = max(0, len(switches) - 1)
    if cycles < 2:
        return cycles, float("nan")
    d = np.diff(switches)
    tail = d[int(len(d) * (1.0 - steady_fraction)):]
    return cycles, float(np.mean(tail if tail.size else d))


def dense_reference(x_ref: np.ndarray, samples_per_point: int = 10) -> np.ndarray:
    """The closed reference cycle (M, 4) linearly refined to M·samples_per_point points."""
    nxt = np.roll(x_ref, -1, axis=0)
    s = np.linspace(0.0, 1.0, samples_per_point, endpoint=False)
    return (x_ref[:, None, :] * (1 - s)[None, :, None] + nxt[:, None, :] * s[None, :, None]).reshape(-1, 4)


def orbit_rms_fraction(x: np.ndarray, x_ref: np.ndarray) -> float:
    """RMS distance of states x (T, 4) to the reference orbit, clock-free.

    Each state is matched to the nearest reference point in the amplitude-normalised state space;
    the θ1 and θ2 errors are then RMS-averaged and divided by each angle's amplitude; the result is
    the mean of the two fractions. NaN for an empty x.
    """
    if x.shape[0] == 0:
        return float("nan")
    ref = dense_reference(x_ref)
    amp = np.maximum(0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0)), 1e-9)
    zr, zx = ref / amp, x / amp
    best = np.empty(x.shape[0], dtype=np.int64)
    for start in range(0, x.shape[0], 2048):
        chunk = zx[start:start + 2048]
        d = ((chunk[:, None, :] - zr[None, :, :]) ** 2).sum(-1)
        best[start:start + 2048] = np.argmin(d, axis=1)
    err = x[:, :2] - ref[best, :2]
    rms = np.sqrt(np.mean(err ** 2, axis=0)) / amp[:2]
    return float(np.mean(rms))
