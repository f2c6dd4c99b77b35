"""The hybrid part of the structure-matching map ξ = T(x): the guard and the impact map.

Eqs. 3.30–3.31 (``pipeline.mapping.nonlinear_map``) match the two bodies' stance flows only. A
tap-dance cycle also switches stance: on the guard θ1 = 0 the swinging foot touches down and the
impact map Δ (``pipeline.robots.impact``) sets the post-impact state, in the new stance's
coordinates. For Large, driven through T, to move as the image of Small across a switch, T must
also carry Small's guard onto Large's and commute with the impacts:

    (guard)   T1(x⁻) = 0                   for x⁻ on Small's guard (θ1 = 0),
    (impact)  T(Δ_S(x⁻)) = Δ_L(T(x⁻))      old stance → new stance, both sides in its coordinates.

With one map per stance (``pipeline.mapping.stance_maps``: T_R, and T_L(x) = −T_R(−x) by the
bodies' symmetry, every point folded into the right stance) the post-impact state is in the new
stance and is mapped by that stance's map, so for a right-stance x⁻

    (guard)   T_R,1(x⁻) = 0,
    (impact)  T_L(Δ_S(x⁻)) = −T_R(−Δ_S(x⁻)) = Δ_L(T_R(x⁻)).

Both cases are one formula, σ T(σ Δ_S(x⁻)) = Δ_L(T(x⁻)), with σ = +1 for a single shared map and
σ = −1 for the mirrored new-stance map (``GuardPointSet.new_map_sign``).

Δ does not depend on the head torque u (the impact is impulsive: a finite torque gives no impulse;
only the saltation matrix of ``flow.impact_reset`` sees u, through the flows on either side), so
the points x⁻ need no input. Positions do not jump (θ⁺ = θ⁻), so the θ rows of the impact
equation ask T's angles to be the same before and after the impact at the same angles.

Build the points, then evaluate:

* ``pre_impact_states`` estimates, from a reference orbit sampled at knots (without its pre-impact
  knots), the state at each switch: the last chord of each stance extended to θ1 = 0 (the knots
  after a switch are post-impact, so the chord never spans the impact). Pass the exact pre-impact
  states instead when they are known (a ``RobotTrajectory``'s knots ``phase_end``).
* ``guard_points`` draws points on the guard near those states: the states themselves first, then
  states displaced within the guard surface (θ2, θ̇1, θ̇2; θ1 stays 0) by ``spread`` times each
  coordinate's amplitude (normal draws). The orbit crosses the guard transversally (θ̇1 ≠ 0), so
  every displacement within the guard is transverse to the orbit.
* ``guard_point_set`` evaluates what does not change during the solve: Small's post-impact states
  Δ_S(x⁻) and the features φ at both.
* ``hybrid_residuals`` evaluates the rows and their Jacobian with respect to the coefficients Θ_T.

Scaling. Both equations compare states, so each row is divided by the amplitude of its coordinate
along the reference (half peak-to-peak, the map's ``x_scale``): the guard row by amplitude(θ1), the
impact rows by the amplitude of θ1, θ2, θ̇1, θ̇2. Every row is thus dimensionless, a fraction of the
reference's amplitude, as the rows of eqs. 3.30–3.31 are fractions of the reference's ẋ amplitude.

Jacobian. With T(x) = Θ_Tᵀ φ(x), ∂T_a(x)/∂Θ_T[p, b] = φ_p(x) δ_ab, so the impact rows' Jacobian is
σ φ(σ x⁺)ᵀ ⊗ I − φ(x⁻)ᵀ ⊗ DΔ_L(T(x⁻)) with DΔ_L Large's exact impact Jacobian (``impact(...,
derivatives=True)``: ∂θ̇⁺/∂θ and ∂θ̇⁺/∂θ̇⁻ by implicit differentiation of the impact's KKT system),
and the guard row's is φ(x⁻)ᵀ ⊗ e1ᵀ. No finite differences are used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.errors import MappingError
from pipeline.mapping.polynomial_map import PolynomialMap
from pipeline.robots import impact as impact_map
from pipeline.robots.model import RobotModel

STATE_DIM = 4
"""x = (θ1, θ2, θ̇1, θ̇2) [rad, rad, rad/s, rad/s]; the guard is θ1 = 0 (coordinate 0)."""


def impact_state(robot: RobotModel, data: pin.Data, old: int, x_minus: np.ndarray,
                 derivatives: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """(x⁺ (4,), DΔ (4, 4) or None): ``robot``'s impact from stance ``old`` at x⁻ (4,).

    x⁺ = (θ⁻, θ̇⁺) is in the new stance's (−old) coordinates; DΔ = ∂x⁺/∂x⁻ [1, per rad or per
    rad/s] is exact. Δ is defined (and smooth) off the guard too, which the solve needs while
    T1(x⁻) is not yet 0.
    """
    x_minus = np.asarray(x_minus, dtype=float)
    imp = impact_map.impact(robot, data, old, x_minus[:2], x_minus[2:], derivatives=derivatives)
    x_plus = np.concatenate([x_minus[:2], imp.theta_dot_plus])
    if not derivatives:
        return x_plus, None
    D = np.zeros((STATE_DIM, STATE_DIM))
    D[0:2, 0:2] = np.eye(2)
    D[2:4, 0:2] = imp.d_theta
    D[2:4, 2:4] = imp.d_theta_dot
    return x_plus, D


def pre_impact_states(x_ref: np.ndarray, side: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X⁻ (n, 4), old stances (n,)): the orbit's state at each of its n switches (module docstring).

    A switch is a knot i whose successor (cyclically) is in the other stance; X⁻ extends the chord
    x_ref[i−1] → x_ref[i] to θ1 = 0, and θ1 is then set to 0 exactly. MappingError when the orbit
    never switches, or when a chord does not head for the guard.
    """
    x_ref = np.asarray(x_ref, dtype=float)
    side = np.asarray(side)
    M = x_ref.shape[0]
    switches = np.nonzero(side != np.roll(side, -1))[0]
    if switches.size == 0:
        raise MappingError("the reference never switches stance: it has no pre-impact states to "
                           "match the impact map at", {"sides": np.unique(side).tolist()})
    X = np.empty((switches.size, STATE_DIM))
    for n, i in enumerate(switches):
        a, b = x_ref[(i - 1) % M], x_ref[i]
        step = b[0] - a[0]
        if side[(i - 1) % M] != side[i] or side[i] * step >= 0.0:
            raise MappingError(f"the reference's knots {(i - 1) % M}, {i} before the switch at knot "
                               f"{i} do not head for the guard θ1 = 0 within stance {int(side[i]):+d}",
                               {"knot": int(i), "theta1": [float(a[0]), float(b[0])]})
        X[n] = b + (b - a) * (-b[0] / step)
        X[n, 0] = 0.0
    return X, side[switches].astype(np.int64)


def guard_points(x_minus: np.ndarray, sides: np.ndarray, x_scale: np.ndarray, count: int,
                 spread: float, seed: int, include_states: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(X (count, 4), old stances (count,)): points on the guard θ1 = 0 near the pre-impact states.

    Point k is drawn near state k mod n. With ``include_states`` the first min(count, n) points are
    the states themselves; the others are displaced in (θ2, θ̇1, θ̇2) by ``spread`` · x_scale times
    a standard normal draw (seeded by ``seed``); θ1 is 0 for all.
    """
    x_minus = np.asarray(x_minus, dtype=float)
    sides = np.asarray(sides, dtype=np.int64)
    if count < 1:
        raise MappingError(f"asked for {count} guard points: need at least 1", {"count": count})
    n = x_minus.shape[0]
    rng = np.random.default_rng(seed)
    idx = np.arange(count) % n
    X = x_minus[idx].copy()
    X[:, 0] = 0.0
    draw = rng.standard_normal((count, STATE_DIM - 1))
    if include_states:
        draw[:min(count, n)] = 0.0
    X[:, 1:] += spread * np.asarray(x_scale, dtype=float)[1:] * draw
    return X, sides[idx].copy()


@dataclass(frozen=True)
class GuardPointSet:
    """Source-side quantities at K guard points, fixed during the solve.

    x_minus (K, 4) the pre-impact points on Small's guard; sides (K,) their old stances; x_plus
    (K, 4) Small's post-impact states Δ_S(x⁻) (new stance's coordinates) [rad, rad, rad/s, rad/s];
    new_map_sign σ: +1 when one map T serves both stances (the impact row compares T(x⁺)), −1
    when the new stance's map is the mirror of the old one's (σ T(σ x⁺) = −T_R(−x⁺) = T_L(x⁺),
    per-stance maps, module docstring); phi_minus (K, P) the features of T at x⁻ and phi_plus
    (K, P) at σ x⁺.
    """

    x_minus: np.ndarray
    sides: np.ndarray
    x_plus: np.ndarray
    phi_minus: np.ndarray
    phi_plus: np.ndarray
    new_map_sign: int = 1

    @property
    def size(self) -> int:
        return int(self.x_minus.shape[0])


def guard_point_set(source: RobotModel, template: PolynomialMap, X: np.ndarray,
                    sides: np.ndarray, new_map_sign: int = 1) -> GuardPointSet:
    """Small's impacts and T's features at the guard points X (K, 4) with old stances ``sides``;
    ``new_map_sign`` σ as in ``GuardPointSet`` (−1: per-stance maps, the points all in the right
    stance)."""
    if new_map_sign not in (1, -1):
        raise MappingError(f"new_map_sign = {new_map_sign!r}: must be +1 (one map) or −1 (per-stance "
                           "maps, mirrored)", {"new_map_sign": new_map_sign})
    data = source.new_data()
    X = np.asarray(X, dtype=float)
    Xp = np.array([impact_state(source, data, int(s), x)[0] for x, s in zip(X, sides)])
    return GuardPointSet(x_minus=X, sides=np.asarray(sides, dtype=np.int64), x_plus=Xp,
                         phi_minus=template.features(X), phi_plus=template.features(new_map_sign * Xp),
                         new_map_sign=int(new_map_sign))


@dataclass(frozen=True)
class HybridResiduals:
    """Scaled residuals at a guard point set (dimensionless, module docstring): guard (K,) the
    image's θ1 over amplitude(θ1); impact (K, 4) σ T(σ Δ_S(x⁻)) − Δ_L(T(x⁻)) over each coordinate's
    amplitude; and, when asked, their Jacobian (5 K, 4 P) with respect to Θ_T (P, 4) flattened
    row-major, rows point by point: the guard row, then the four impact rows."""

    guard: np.ndarray
    impact: np.ndarray
    jacobian: np.ndarray | None = None

    @property
    def vector(self) -> np.ndarray:
        """All rows (5 K,) in the Jacobian's order."""
        return np.concatenate([self.guard[:, None], self.impact], axis=1).reshape(-1)


def hybrid_residuals(target: RobotModel, coefficients: np.ndarray, points: GuardPointSet,
                     x_scale: np.ndarray, jacobian: bool = False) -> HybridResiduals:
    """The guard and impact residuals of T = Θ_Tᵀ φ (Θ_T = ``coefficients`` (P, 4)) at ``points``,
    Large = ``target``, rows divided by ``x_scale`` (4,) [rad, rad, rad/s, rad/s].

    MappingError when Large's impact at some T(x⁻) is not finite.
    """
    C = np.asarray(coefficients, dtype=float)
    inv = 1.0 / np.asarray(x_scale, dtype=float)
    data = target.new_data()
    xi_minus = points.phi_minus @ C                          # T(x⁻)
    sigma = float(points.new_map_sign)
    xi_plus = sigma * (points.phi_plus @ C)                  # σ T(σ Δ_S(x⁻)): the new stance's map
    K, P = points.phi_minus.shape
    impact = np.empty((K, STATE_DIM))
    J = np.empty((K, 1 + STATE_DIM, P * STATE_DIM)) if jacobian else None
    eye = np.eye(STATE_DIM)
    for i in range(K):
        landed, D = impact_state(target, data, int(points.sides[i]), xi_minus[i], derivatives=jacobian)
        impact[i] = (xi_plus[i] - landed) * inv
        if jacobian:
            # ∂/∂C[p, a] of σ T_r(σ x⁺) − Δ_L,r(T(x⁻)) = σ φ_p(σ x⁺) δ_ra − ∂Δ_L,r/∂ξ_a φ_p(x⁻),
            # column p·4 + a
            J[i, 0] = np.kron(points.phi_minus[i], eye[0]) * inv[0]
            J[i, 1:] = (sigma * np.kron(points.phi_plus[i][None, :], eye)
                        - np.kron(points.phi_minus[i][None, :], D)) * inv[:, None]
    if not np.all(np.isfinite(impact)):
        bad = int(np.nonzero(~np.all(np.isfinite(impact), axis=1))[0][0])
        raise MappingError(f"Large's impact map is not finite at T(x⁻) of guard point {bad}",
                           {"x_minus": points.x_minus[bad].tolist(), "T_x": xi_minus[bad].tolist()})
    return HybridResiduals(guard=xi_minus[:, 0] * inv[0], impact=impact,
                           jacobian=None if J is None else J.reshape(K * (1 + STATE_DIM), P * STATE_DIM))
