"""Figures of a closed-loop run of a smooth (contact-free) body around a periodic reference:
cycles, period, distance to the orbit, convergence. Clock-free: states are compared with the
nearest point of the orbit, never with the reference at the same time.

The phase signal is the state's projection on the reference's first principal direction in
amplitude-normalised coordinates (centred on the reference's mean); a cycle is a rising zero
crossing of it. This works for any state, whatever its units (a cart's metres, a spring chain's
displacements, a mapped state ξ = T x).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.metrics import cycles_and_period, dense_reference


@dataclass(frozen=True)
class OscillationFigures:
    """What a run did relative to its reference orbit.

    Attributes:
        cycles: complete cycles (rising crossings of the phase signal, after the first).
        period_s: mean period over the second half of the cycles [s] (NaN when < 2 cycles).
        orbit_rms_fraction: RMS distance to the orbit over the steady part (last half of the
            run), per coordinate divided by the reference's amplitude, averaged over coordinates.
        initial_distance: normalised distance to the orbit of the first state.
        final_distance: mean normalised distance to the orbit over the last reference period.
        amplitude_ratio: (n,) half peak-to-peak of the steady part / the reference's, per coordinate.
        crossings_s: (C,) times of the rising crossings [s].
    """

    cycles: int
    period_s: float
    orbit_rms_fraction: float
    initial_distance: float
    final_distance: float
    amplitude_ratio: np.ndarray
    crossings_s: np.ndarray


def _amplitude(x: np.ndarray) -> np.ndarray:
    return np.maximum(0.5 * (x.max(axis=0) - x.min(axis=0)), 1e-12)


def phase_signal(x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """(T,) projection of x on the reference's first principal direction (normalised coords)."""
    amp, mean = _amplitude(x_ref), x_ref.mean(axis=0)
    z = (x_ref - mean) / amp
    direction = np.linalg.svd(z, full_matrices=False)[2][0]
    return ((x - mean) / amp) @ direction


def rising_zero_crossings(t: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Times [s] where s rises through 0, linearly interpolated."""
    idx = np.nonzero((s[:-1] < 0) & (s[1:] >= 0))[0]
    frac = -s[idx] / (s[idx + 1] - s[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx])


def orbit_distances(x: np.ndarray, x_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance (T,), nearest orbit point (T, n)) in amplitude-normalised coordinates."""
    ref = dense_reference(x_ref)
    amp = _amplitude(x_ref)
    zr, zx = ref / amp, x / amp
    best = np.empty(x.shape[0], dtype=np.int64)
    dist = np.empty(x.shape[0])
    for start in range(0, x.shape[0], 2048):
        d = ((zx[start:start + 2048, None, :] - zr[None, :, :]) ** 2).sum(-1)
        best[start:start + 2048] = np.argmin(d, axis=1)
        dist[start:start + 2048] = np.sqrt(d[np.arange(d.shape[0]), best[start:start + 2048]])
    return dist, ref[best]


def oscillation_figures(t_s: np.ndarray, x: np.ndarray, x_ref: np.ndarray,
                        reference_period_s: float) -> OscillationFigures:
    """The figures of one run (T samples of an n-state body) against the cycle x_ref (M, n)."""
    n = x_ref.shape[1]
    if x.shape[0] < 2:
        nan = float("nan")
        return OscillationFigures(0, nan, nan, nan, nan, np.full(n, nan), np.zeros(0))
    crossings = rising_zero_crossings(t_s, phase_signal(x, x_ref))
    cycles, period = cycles_and_period(crossings)
    dist, nearest = orbit_distances(x, x_ref)
    amp = _amplitude(x_ref)
    steady = slice(x.shape[0] // 2, None)
    rms = float(np.mean(np.sqrt(np.mean(((x[steady] - nearest[steady]) / amp) ** 2, axis=0))))
    last = t_s >= t_s[-1] - reference_period_s
    ratio = _amplitude(x[steady]) / amp
    return OscillationFigures(cycles=int(cycles), period_s=float(period), orbit_rms_fraction=rms,
                              initial_distance=float(dist[0]), final_distance=float(np.mean(dist[last])),
                              amplitude_ratio=ratio, crossings_s=crossings)
