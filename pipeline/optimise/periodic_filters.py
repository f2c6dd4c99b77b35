"""Periodic filters as circulant matrices: the thesis' differential relations (eqs. 5.3–5.15).

A periodic series of n uniform samples over one period T, stored time-major as an (n, m) array x,
is filtered by a matrix from the left: y = F @ x. (The thesis stores series as rows, Θ = [θ_1 … θ_n]
of shape (m, n), and multiplies from the right, Θ F; its matrices are the transposes of these —
``PeriodicFilters.thesis_form`` gives them.)

Discretisation (exact, one period): a first-order filter G(s) driven by a periodic signal settles
on its periodic steady state. The sampled series is taken as its trigonometric (band-limited)
interpolant, so the filter's steady-state output sampled at the same instants is, on DFT bin m
(angular frequency ω_m = 2π m / T, |m| < n/2), the input's coefficient times G(jω_m). F is therefore
the circulant matrix whose eigenvalue on bin m is G(jω_m); its first column g is the sampled
periodic steady-state response to the interpolant of a unit sampled impulse — the thesis'
impulse-response sequence (5.5), wrapped on the period. For even n the Nyquist bin holds
cos(π k): the response to cos(ω_N t) sampled there is Re G(jω_N) (−1)^k, so that bin's
eigenvalue is Re G(jω_N). No time-stepping error enters: a sampled sinusoid of harmonic |m| < n/2
comes out with exactly the continuous filter's gain and phase.

Filters (f the cut-off [rad/s]):
    pseudo-derivative G_sf(s) = s f / (s + f)  (5.3)  → F_sf, causal: ẋ delayed;
    low-pass          G_f(s)  = f / (s + f)    (5.9)  → F_f;
    time reversal R: (R x)_k = x_{n−1−k}       (5.13); R F R = Fᵀ runs F backwards in time.
Zero-phase combinations (5.14, 5.15), in this column convention
    D1 = R F_f R F_sf,     response  G_sf(jω) G_f(−jω)  = jω · f²/(f² + ω²),
    D2 = −R F_sf R F_sf,   response −G_sf(jω) G_sf(−jω) = −ω² · f²/(f² + ω²),
so ẋ ≈ D1 x and ẍ ≈ D2 x with exactly the derivative's phase (+90°, +180°) and the gain
f²/(f² + ω²) ≤ 1 of the zero-phase low-pass pair on top of the derivative's ω, ω². The minus in D2
is needed: running the pseudo-derivative backwards differentiates with the sign flipped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def bin_frequencies(n: int, period_s: float) -> np.ndarray:
    """(n,) angular frequency [rad/s] of each DFT bin in numpy's order (Nyquist, if any, as −ω_N)."""
    return 2.0 * np.pi * np.fft.fftfreq(n, d=period_s / n)


def pseudo_derivative_response(omega_rad_s: np.ndarray, cutoff_rad_s: float) -> np.ndarray:
    """G_sf(jω) = jω f / (jω + f) (thesis 5.3)."""
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    return s * cutoff_rad_s / (s + cutoff_rad_s)


def low_pass_response(omega_rad_s: np.ndarray, cutoff_rad_s: float) -> np.ndarray:
    """G_f(jω) = f / (jω + f) (thesis 5.9)."""
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    return cutoff_rad_s / (s + cutoff_rad_s)


def zero_phase_derivative_gain(omega_rad_s, cutoff_rad_s: float):
    """|D1| on a sinusoid of angular frequency ω: ω f² / (f² + ω²) [1/s] (phase exactly +90°)."""
    w = np.asarray(omega_rad_s, dtype=float)
    return w * cutoff_rad_s ** 2 / (cutoff_rad_s ** 2 + w ** 2)


def zero_phase_second_derivative_gain(omega_rad_s, cutoff_rad_s: float):
    """|D2| on a sinusoid of angular frequency ω: ω² f² / (f² + ω²) [1/s²] (phase exactly 180°)."""
    w = np.asarray(omega_rad_s, dtype=float)
    return w ** 2 * cutoff_rad_s ** 2 / (cutoff_rad_s ** 2 + w ** 2)


def circulant_from_response(response: np.ndarray) -> np.ndarray:
    """The real (n, n) circulant F with F @ x = IDFT(response · DFT(x)).

    ``response`` (n,) is the filter's value on each bin (numpy order) of a real filter
    (response[−m] = conj(response[m])); an even n's Nyquist bin is replaced by its real part (see
    the module docstring). F[k, j] = g[(k − j) mod n] with g the wrapped impulse response.
    """
    h = np.array(response, dtype=complex)
    n = h.shape[0]
    if n % 2 == 0:
        h[n // 2] = h[n // 2].real
    g = np.fft.ifft(h).real
    idx = (np.arange(n)[:, None] - np.arange(n)[None, :]) % n
    return g[idx]


def time_reversal(n: int) -> np.ndarray:
    """R (5.13): (R x)_k = x_{n−1−k}."""
    return np.eye(n)[::-1].copy()


@dataclass(frozen=True)
class PeriodicFilters:
    """The thesis' filter matrices on n samples of one period (column convention, y = F @ x).

    Attributes:
        period_s: period T [s]; n = samples per period (dt = T / n).
        cutoff_rad_s: f [rad/s] of G_sf and G_f.
        f_sf, f_f: (n, n) circulants of the pseudo-derivative and the low-pass.
        reverse: (n, n) time reversal R.
        d1: (n, n) zero-phase derivative R F_f R F_sf [1/s].
        d2: (n, n) zero-phase second derivative −R F_sf R F_sf [1/s²].
    """

    period_s: float
    cutoff_rad_s: float
    f_sf: np.ndarray
    f_f: np.ndarray
    reverse: np.ndarray
    d1: np.ndarray
    d2: np.ndarray

    @property
    def n(self) -> int:
        return int(self.d1.shape[0])

    def thesis_form(self) -> dict:
        """The same matrices as the thesis writes them, for series stored as rows (Θ F):
        F_sf (5.6, first row g), F_f, R, D1 = F_sf R F_f R (5.14), D2 = −F_sf R F_sf R (5.15)."""
        fsf, ff, r = self.f_sf.T, self.f_f.T, self.reverse
        return {"F_sf": fsf, "F_f": ff, "R": r, "D1": fsf @ r @ ff @ r, "D2": -fsf @ r @ fsf @ r}


def periodic_filters(n: int, period_s: float, cutoff_rad_s: float) -> PeriodicFilters:
    """F_sf, F_f, R, D1, D2 for n samples of a period ``period_s`` [s] and cut-off f [rad/s]."""
    if n < 3:
        raise ValueError(f"periodic filters need n ≥ 3 samples, got {n}")
    if not (period_s > 0.0 and cutoff_rad_s > 0.0):
        raise ValueError(f"period and cut-off must be > 0 (got T = {period_s} s, f = {cutoff_rad_s} rad/s)")
    omega = bin_frequencies(n, period_s)
    f_sf = circulant_from_response(pseudo_derivative_response(omega, cutoff_rad_s))
    f_f = circulant_from_response(low_pass_response(omega, cutoff_rad_s))
    r = time_reversal(n)
    return PeriodicFilters(period_s=float(period_s), cutoff_rad_s=float(cutoff_rad_s), f_sf=f_sf,
                           f_f=f_f, reverse=r, d1=r @ f_f @ r @ f_sf, d2=-(r @ f_sf @ r @ f_sf))


def periodic_interpolation(n: int, period_s: float, t_s: np.ndarray) -> np.ndarray:
    """(len(t), n) matrix E with E @ x = the trigonometric interpolant of the n samples x_k (at
    t_k = k T / n) evaluated at ``t_s`` [s] (any real times; periodic). Same band-limited model as the
    filters: E @ (D1 @ x) is the zero-phase filter's continuous output at those instants. The Nyquist
    bin, if any, is the cosine cos(π t / dt)."""
    t = np.asarray(t_s, dtype=float).reshape(-1)
    m = np.fft.fftfreq(n, d=1.0 / n)                       # integer harmonic of each bin
    basis = np.exp(2j * np.pi * np.outer(t, m) / period_s)  # (T, n)
    if n % 2 == 0:
        basis[:, n // 2] = np.cos(np.pi * t * n / period_s)
    dft = np.exp(-2j * np.pi * np.outer(m, np.arange(n)) / n) / n  # (n, n) forward DFT / n
    return (basis @ dft).real
