"""Initial states of the closed-loop runs: the reference start and deterministic perturbations of it.

A perturbed start moves every coordinate of the reference start x_ref[0] by the same fraction of
that coordinate's amplitude (half its peak-to-peak over the reference cycle), each in a direction
±1: the corners of a box around x_ref[0]. The sign patterns are drawn without repetition from the
16 corners by a seeded generator, so a seed always gives the same starts and no two coincide.
"""
from __future__ import annotations

import numpy as np

CORNERS = 16
"""Sign patterns in {−1, +1}⁴: the most distinct perturbed starts."""


def sign_patterns(count: int, seed: int = 0) -> np.ndarray:
    """(count, 4) distinct rows of ±1, drawn deterministically from ``seed`` (count ≤ 16)."""
    if not 0 <= count <= CORNERS:
        raise ValueError(f"{count} perturbations asked; there are only {CORNERS} distinct sign "
                         f"patterns in {{−1, +1}}⁴")
    bits = (np.arange(CORNERS)[:, None] >> np.arange(4)[None, :]) & 1       # (16, 4)
    corners = 2.0 * bits - 1.0
    order = np.random.default_rng(seed).permutation(CORNERS)[:count]
    return corners[order]


def initial_states(x_ref: np.ndarray, perturbations: int = 5, fraction: float = 0.10,
                   seed: int = 0) -> list[tuple[str, np.ndarray]]:
    """[("reference", x_ref[0]), ("perturbed-1", x1), …]: the starts of the closed-loop runs.

    Args:
        x_ref: (M, 4) reference cycle [rad, rad, rad/s, rad/s]; x_ref[0] the post-impact state at
            the start of right stance.
        perturbations: number of perturbed starts (0 … 16).
        fraction: size of each coordinate's offset, as a fraction of its amplitude.
        seed: chooses the sign patterns.

    Perturbed start i is x_ref[0] + fraction · amplitude ⊙ s_i, amplitude = half the peak-to-peak
    of each column of x_ref, s_i ∈ {−1, +1}⁴ (``sign_patterns``).
    """
    x_ref = np.asarray(x_ref, dtype=float)
    if x_ref.ndim != 2 or x_ref.shape[1] != 4 or x_ref.shape[0] < 2:
        raise ValueError(f"x_ref has shape {x_ref.shape}; expected (M ≥ 2, 4)")
    amplitude = 0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0))
    start = x_ref[0].copy()
    out = [("reference", start)]
    for i, s in enumerate(sign_patterns(perturbations, seed), start=1):
        out.append((f"perturbed-{i}", start + fraction * amplitude * s))
    return out


def amplitude(x_ref: np.ndarray) -> np.ndarray:
    """(4,) half the peak-to-peak of each coordinate over the reference cycle (x_ref (M, 4))."""
    x_ref = np.asarray(x_ref, dtype=float)
    if x_ref.ndim != 2 or x_ref.shape[1] != 4 or x_ref.shape[0] < 2:
        raise ValueError(f"x_ref has shape {x_ref.shape}; expected (M ≥ 2, 4)")
    return 0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0))


def random_starts(x_ref: np.ndarray, count: int, fraction: float, seed: int) -> list[tuple[str, np.ndarray]]:
    """[("random-1", x1), …]: ``count`` starts drawn uniformly from the box x_ref[0] ±
    fraction · amplitude (every coordinate independently), by ``numpy.random.default_rng(seed)``."""
    if count < 0:
        raise ValueError(f"{count} random starts asked; must be ≥ 0")
    amp = amplitude(x_ref)
    offsets = np.random.default_rng(seed).uniform(-1.0, 1.0, (count, 4))
    return [(f"random-{i}", x_ref[0] + fraction * amp * o) for i, o in enumerate(offsets, start=1)]


def corner_starts(x_ref: np.ndarray, fraction: float) -> list[tuple[str, np.ndarray]]:
    """[("corner-1", x1), …, ("corner-16", x16)]: every corner of the box x_ref[0] ±
    fraction · amplitude, in a fixed order (corner i has sign +1 on coordinate c when bit c of
    i − 1 is set; labels name the signs, e.g. corner-4 = (+, +, −, −))."""
    amp = amplitude(x_ref)
    bits = (np.arange(CORNERS)[:, None] >> np.arange(4)[None, :]) & 1
    return [(f"corner-{i + 1}", x_ref[0] + fraction * amp * (2.0 * b - 1.0)) for i, b in enumerate(bits)]
