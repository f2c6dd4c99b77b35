"""The nonlinear structure-matching map ξ = T(x) of thesis ch. 3.3 (eqs. 3.30–3.33).

Source (Small) ẋ = F(x) + G(x) u and target (Large) ξ̇ = f(ξ) + g(ξ) μ, per stance side
(``pipeline.mapping.vector_fields``). A map T that carries one onto the other satisfies, at each
point x,

    (3.30)  ∂T/∂x(x) F(x) = f(T(x))          (3.31)  ∂T/∂x(x) G(x) = g(T(x))

so that Large, driven by μ = h(T⁻¹(ξ)) (eq. 3.33), moves as the image of Small driven by u = h(x).
T is a polynomial, T(x) = Θ_Tᵀ φ(x) (eq. 3.32, ``PolynomialMap``: normalised monomials of
degree d, normalised by the reference orbit's mean and amplitude), and the equations are imposed
at K representative points x_i near Small's reference orbit, each in the stance of the orbit point
it was drawn near (both bodies use that stance).

Build a problem, then solve it:

* ``representative_points`` draws the points: evenly spaced along the orbit (a random position in
  each of K equal stretches, linearly interpolated between knots of the same stance, never across
  an impact), then displaced *transversally* to the orbit by ``spread`` times each coordinate's
  amplitude (a normal draw in amplitude-normalised coordinates projected on the hyperplane normal
  to the orbit's tangent, as the attractor field's training states are). A point closer than
  max(spread, 0.01)·amplitude(θ1) to the guard θ1 = 0 is pushed back to that distance inside its
  stance, so that the flows are evaluated where the stance is meant.
* ``build_structure_problem`` evaluates what does not change during the solve (Small's F, G, the
  features φ and ∂φ/∂x at the points) and the row scaling.
* ``solve_structure_problem`` runs Gauss–Newton with Levenberg–Marquardt damping (Marquardt's
  diagonal scaling, Nielsen's damping update) from the identity T(x) = x, then fits T⁻¹.

Residual scaling. Each row of (3.30) is divided by the amplitude of that component of Small's
drift along the reference, s_c = max_i |F_c(x_ref,i)| (c = θ̇1, θ̇2 [rad/s], θ̈1, θ̈2 [rad/s²]);
each row of (3.31) is first multiplied by Small's torque limit u_max [N·m] (G is per N·m, so
G u_max is the largest velocity change the input can make) and then divided by the same s_c. Every
scaled residual is thus dimensionless, a fraction of the reference's ẋ amplitude; the rows of
(3.31) for the angles (where G and g are zero but ∂T/∂x G need not be) get a finite scale. The
solve stops as *solved* when the RMS of all scaled rows at the points is ≤ ``tolerance``.

The Jacobian of the residual with respect to Θ_T is analytic: the left sides are linear in Θ_T
(∂T/∂x(x_i) F(x_i) = Θ_Tᵀ ∂φ/∂x(x_i) F(x_i)), and ∂f(T(x_i))/∂Θ_T = ∂f/∂ξ φ(x_i)ᵀ with ∂f/∂ξ and
∂g/∂ξ exact (``stance_vector_field_jacobians``).

With more equations (8 K) than coefficients (4 P) there is in general no exact solution (the
thesis' remark): the solver then stops at a least-squares point and returns ``solved=False`` with
the residuals, on the points and on held-out points near the orbit that were not used; the caller
decides. T⁻¹ is fitted afterwards by ridge least squares on pairs (T(x), x) over
``inverse_points`` further points near the orbit; its round-trip error is measured on the
held-out points.

The hybrid part (``pipeline.mapping.impact_matching``). Eqs. 3.30–3.31 say nothing about the switch
of stance, so with ``match_impacts`` the same least-squares problem gets, at ``impact_points``
points x⁻ on Small's guard θ1 = 0 (the reference's pre-impact states and displacements of them
within the guard), a guard row T1(x⁻) = 0 and four impact rows T(Δ_S(x⁻)) = Δ_L(T(x⁻)). These rows
compare states, so each is divided by its coordinate's amplitude along the reference (a fraction of
the reference's amplitude, dimensionless like the flow rows), then multiplied by ``impact_weight``;
their Jacobian is analytic too (Large's exact impact Jacobian). ``history`` and the tolerance are on
the RMS of all rows (flow and, when matched, weighted hybrid rows). The hybrid residuals are
reported unweighted, on the fitting guard points and on held-out guard points, matched or not.

One map per stance (``per_stance``, ``pipeline.mapping.stance_maps``). Instead of one T for both
stances, T_R for the right stance and, by the bodies' left–right symmetry, T_L(x) = −T_R(−x) for
the left: the unknowns are T_R's coefficients. Every point (representative, held-out, inverse,
pre-impact) is drawn as above in its own stance and then folded into the right stance (x ↦ −x for
the left-stance ones, whose rows are then exactly the right-stance rows at −x); the impact rows
compare the new stance's map at the post-impact state, T_L(Δ_S(x⁻)) = Δ_L(T_R(x⁻)). T⁻¹ is T_R⁻¹
fitted on the folded pairs, T_L⁻¹ its mirror. ``StructureMap.forward`` and ``.inverse`` are then
``StanceMaps``, which choose the stance's map per point (by the sign of θ1, on the guard by θ̇1's).
The template's normalisation and every row scale are those of the unfolded reference, as for a
single map, so the residuals of the two are comparable.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import comb
from typing import Callable

import numpy as np
import scipy.linalg

from pipeline.errors import MappingError
from pipeline.field.build import amplitude, transverse_projectors
from pipeline.mapping.impact_matching import (GuardPointSet, HybridResiduals, guard_point_set,
                                              guard_points, hybrid_residuals, pre_impact_states)
from pipeline.mapping.polynomial_map import PolynomialMap, fit_polynomial_map
from pipeline.mapping.stance_maps import StanceMaps, fold_to_right
from pipeline.mapping.vector_fields import stance_vector_field_jacobians, stance_vector_fields
from pipeline.robots.model import RobotModel

STATE_DIM = 4
"""x = (θ1, θ2, θ̇1, θ̇2) [rad, rad, rad/s, rad/s]."""

STATIONARY = 1e-10
"""The Levenberg–Marquardt iterations stop at a least-squares point (not solved) once an accepted
step lowers the cost |r|² by less than this fraction of it, or the undamped linearisation predicts
less than that."""


@dataclass(frozen=True)
class StructureMapSettings:
    """How the map is built and solved.

    Fields:
        degree: polynomial degree d of T (≥ 1); P = C(4 + d, d) monomials, 4 P coefficients.
        points: K representative points where eqs. 3.30–3.31 are imposed (8 K scalar equations).
        spread: transverse displacement of the points from the orbit, as a fraction of each
            coordinate's amplitude (half peak-to-peak along the reference); 0 puts them on it.
        held_out_points: points drawn the same way (another seed) to test the map where it was
            not fitted; they also measure T⁻¹'s round trip.
        seed: seed of the representative points; the held-out and inverse points use seed + 1
            and seed + 2, the guard points seed + 3 and the held-out guard points seed + 4.
        max_iterations: Levenberg–Marquardt iterations (trial steps, accepted or not).
        tolerance: solved when the RMS of the scaled residual rows (dimensionless, see the module
            docstring) at the points — with the weighted guard and impact rows when matched — is
            at most this.
        initial_damping: λ₀ of (JᵀJ + λ diag(JᵀJ)) δ = −Jᵀ r, relative to the diagonal.
        inverse_degree: polynomial degree of T⁻¹.
        inverse_points: points whose pairs (T(x), x) fit T⁻¹ (at least its monomial count).
        inverse_ridge: Tikhonov weight of that fit (``pipeline.polynomials.ridge_fit``).
        match_impacts: whether the guard and impact rows (module docstring) join eqs. 3.30–3.31 in
            the solve; either way their residuals are reported.
        impact_weight: the factor on every guard and impact row (each already a dimensionless
            fraction of the reference's amplitude) relative to the flow rows (1: a 1 % state
            mismatch at an impact counts as a 1 % ẋ mismatch along the flow); ≥ 0.
        impact_points: guard points x⁻ (5 rows each): the reference's pre-impact states, then
            displacements of them within the guard by ``spread`` of each coordinate's amplitude;
            as many held-out guard points (all displaced) test the match off them.
        per_stance: one map per stance, T_R and its mirror T_L(x) = −T_R(−x) (module docstring),
            instead of one map shared by both stances.
    """

    degree: int = 3
    points: int = 40
    spread: float = 0.05
    held_out_points: int = 40
    seed: int = 0
    max_iterations: int = 100
    tolerance: float = 1e-8
    initial_damping: float = 1e-3
    inverse_degree: int = 3
    inverse_points: int = 400
    inverse_ridge: float = 1e-10
    match_impacts: bool = False
    impact_weight: float = 1.0
    impact_points: int = 20
    per_stance: bool = False

    def __post_init__(self) -> None:
        def integer(name: str, low: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"StructureMapSettings.{name} = {v!r}: must be an integer ≥ {low}")

        def positive(name: str, allow_zero: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
            if not ok or v < 0.0 or (v == 0.0 and not allow_zero):
                rule = "≥ 0" if allow_zero else "> 0"
                raise ValueError(f"StructureMapSettings.{name} = {v!r}: must be a finite number {rule}")

        for name in ("degree", "points", "held_out_points", "inverse_degree", "inverse_points",
                     "impact_points"):
            integer(name, 1)
        for name in ("seed", "max_iterations"):
            integer(name, 0)
        positive("spread", allow_zero=True)
        positive("tolerance")
        positive("initial_damping")
        positive("inverse_ridge", allow_zero=True)
        positive("impact_weight", allow_zero=True)
        for name in ("match_impacts", "per_stance"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"StructureMapSettings.{name} = {getattr(self, name)!r}: must be "
                                 "True or False")
        if self.spread >= 1.0:
            raise ValueError(f"StructureMapSettings.spread = {self.spread!r}: must be < 1 "
                             "(a fraction of the orbit's amplitude)")
        needed = comb(STATE_DIM + self.inverse_degree, self.inverse_degree)
        if self.inverse_points < needed:
            raise ValueError(f"StructureMapSettings.inverse_points = {self.inverse_points}: T⁻¹ of "
                             f"degree {self.inverse_degree} has {needed} monomials per coordinate; "
                             f"give at least that many points")


def _check_reference(x_ref, side) -> tuple[np.ndarray, np.ndarray]:
    """x_ref (M, 4) finite and side (M,) of ±1, or MappingError saying what is wrong."""
    x = np.asarray(x_ref, dtype=float)
    s = np.asarray(side)
    if x.ndim != 2 or x.shape[1] != STATE_DIM or x.shape[0] < 3:
        raise MappingError(f"reference states have shape {x.shape}: expected (M, 4) with M ≥ 3 "
                           "states (θ1, θ2, θ̇1, θ̇2) of the orbit", {"x_ref_shape": x.shape})
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))
        raise MappingError(f"reference states have {len(bad)} non-finite entries (first at "
                           f"row {bad[0][0]}, column {bad[0][1]})", {"first_bad": tuple(bad[0])})
    if s.shape != (x.shape[0],):
        raise MappingError(f"stance sides have shape {s.shape}: expected ({x.shape[0]},), one per "
                           "reference state", {"side_shape": s.shape, "x_ref_shape": x.shape})
    bad = np.nonzero((s != 1) & (s != -1))[0]
    if bad.size:
        raise MappingError(f"stance sides must be +1 (right) or −1 (left); {bad.size} are not "
                           f"(first: side[{bad[0]}] = {s[bad[0]].item()!r})",
                           {"bad_indices": bad[:10].tolist(), "values": s[bad[:10]].tolist()})
    return x, s.astype(np.int64)


def _check_pre_impact(x_minus, sides) -> tuple[np.ndarray, np.ndarray]:
    """X⁻ (n, 4) finite with θ1 set to 0 and old stances (n,) of ±1, or MappingError."""
    X = np.array(np.atleast_2d(np.asarray(x_minus, dtype=float)))
    s = np.atleast_1d(np.asarray(sides))
    if X.ndim != 2 or X.shape[1] != STATE_DIM or X.shape[0] < 1 or not np.all(np.isfinite(X)):
        raise MappingError(f"pre-impact states have shape {X.shape} or non-finite entries: expected "
                           "(n, 4) finite states (θ1, θ2, θ̇1, θ̇2) at the switches", {"shape": X.shape})
    if s.shape != (X.shape[0],) or np.any((s != 1) & (s != -1)):
        raise MappingError(f"pre-impact stances {s.tolist()}: expected {X.shape[0]} values of +1 "
                           "(right) or −1 (left), the stance before each impact", {"sides": s.tolist()})
    X[:, 0] = 0.0
    return X, s.astype(np.int64)


def representative_points(x_ref: np.ndarray, side: np.ndarray, count: int, spread: float,
                          seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(X (count, 4), sides (count,)): points near the orbit x_ref (M, 4) with stances side (M,).

    See the module docstring: evenly spaced along the orbit, displaced transversally by ``spread``
    of each coordinate's amplitude, kept inside their stance.
    """
    x_ref, side = _check_reference(x_ref, side)
    if count < 1:
        raise MappingError(f"asked for {count} points: need at least 1", {"count": count})
    M = x_ref.shape[0]
    rng = np.random.default_rng(seed)
    amp = amplitude(x_ref)
    proj = transverse_projectors(x_ref, amp)
    position = (np.arange(count) + rng.uniform(0.0, 1.0, count)) * (M / count)
    idx = np.minimum(position.astype(np.int64), M - 1)
    frac = position - idx
    nxt = (idx + 1) % M
    same = side[idx] == side[nxt]
    frac = np.where(same, frac, 0.0)   # never interpolate across an impact
    base = (1.0 - frac)[:, None] * x_ref[idx] + frac[:, None] * x_ref[nxt]
    normal = np.einsum("kab,kb->ka", proj[idx], rng.standard_normal((count, STATE_DIM)))
    X = base + spread * amp * normal
    sides = side[idx].copy()
    margin = max(spread, 0.01) * amp[0]
    X[:, 0] = sides * np.maximum(sides * X[:, 0], margin)
    return X, sides


@dataclass(frozen=True)
class PointSet:
    """Source-side quantities at K points, fixed during the solve.

    x (K, 4) [rad, rad, rad/s, rad/s]; sides (K,); F (K, 4), G (K, 4) Small's drift and input
    fields (units in ``vector_fields``); phi (K, P) the features; w_drift (K, P) = ∂φ/∂x F and
    w_input (K, P) = ∂φ/∂x G, so that ∂T/∂x F = w_drift Θ_T.
    """

    x: np.ndarray
    sides: np.ndarray
    F: np.ndarray
    G: np.ndarray
    phi: np.ndarray
    w_drift: np.ndarray
    w_input: np.ndarray

    @property
    def size(self) -> int:
        return int(self.x.shape[0])


def _point_set(source: RobotModel, template: PolynomialMap, X: np.ndarray, sides: np.ndarray) -> PointSet:
    data = source.new_data()
    FG = [stance_vector_fields(source, data, int(s), x) for x, s in zip(X, sides)]
    F = np.array([a for a, _ in FG])
    G = np.array([b for _, b in FG])
    dphi = template.feature_jacobian(X)                    # (K, P, 4)
    return PointSet(x=X, sides=sides, F=F, G=G, phi=template.features(X),
                    w_drift=np.einsum("kpj,kj->kp", dphi, F), w_input=np.einsum("kpj,kj->kp", dphi, G))


@dataclass(frozen=True)
class Residuals:
    """Scaled residuals at a point set (dimensionless, see the module docstring): drift (K, 4) of
    eq. 3.30, input (K, 4) of eq. 3.31, and, when asked, their Jacobian (8 K, 4 P) with respect
    to the coefficients Θ_T (P, 4) flattened row-major; rows ordered point by point, the four drift
    rows then the four input rows."""

    drift: np.ndarray
    input: np.ndarray
    jacobian: np.ndarray | None = None

    @property
    def vector(self) -> np.ndarray:
        """All rows (8 K,) in the Jacobian's order."""
        return np.concatenate([self.drift, self.input], axis=1).reshape(-1)

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.vector ** 2)))


@dataclass(frozen=True)
class StackedResiduals:
    """All rows of the solve at the fitting points: the flow rows (``Residuals.vector``), then, when
    impacts are matched, the hybrid rows (``HybridResiduals.vector``) times ``impact_weight``;
    vector (R,) and, when asked, jacobian (R, 4 P)."""

    vector: np.ndarray
    jacobian: np.ndarray | None = None

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.vector ** 2)))


@dataclass(frozen=True)
class StructureProblem:
    """Eqs. 3.30–3.31 for Small → Large, ready to solve.

    Fields:
        source, target: the two bodies (Small, Large).
        template: the identity map of the chosen degree, normalised by the reference's mean and
            amplitude (the starting point; its features are T's).
        points: the representative points; held_out: the held-out points.
        guard, held_out_guard: the guard points x⁻ with Small's impacts there (fitting, held out).
        inverse_x: the points whose pairs (T(x), x) fit T⁻¹.
        drift_scale: s_c (4,) [rad/s, rad/s, rad/s², rad/s²], the row scale of eq. 3.30.
        input_torque_nm: u_max [N·m], the torque at which eq. 3.31's rows are compared.
        settings: as given.
    """

    source: RobotModel
    target: RobotModel
    template: PolynomialMap
    points: PointSet
    held_out: PointSet
    guard: GuardPointSet
    held_out_guard: GuardPointSet
    inverse_x: np.ndarray
    drift_scale: np.ndarray
    input_torque_nm: float
    settings: StructureMapSettings

    def stance_violations(self, coefficients: np.ndarray, points: PointSet) -> np.ndarray:
        """Indices of the points that T = Θ_Tᵀ φ sends across the guard, out of their stance."""
        xi0 = points.phi @ np.asarray(coefficients, dtype=float)[:, 0]
        return np.nonzero(points.sides * xi0 < 0.0)[0]

    def residuals(self, coefficients: np.ndarray, points: PointSet, jacobian: bool = False) -> Residuals:
        """The scaled residuals of T = Θ_Tᵀ φ with Θ_T = ``coefficients`` (P, 4) at ``points``.

        Raises MappingError when T sends a point out of the stance it started in (T(x)'s θ1 on the
        other side of the guard), or when Large's fields there are not finite.
        """
        C = np.asarray(coefficients, dtype=float)
        data = self.target.new_data()
        xi = points.phi @ C                                 # (K, 4) T(x_i)
        crossed = self.stance_violations(C, points)
        if crossed.size:
            k = int(crossed[0])
            raise MappingError(
                f"T sends {crossed.size} of {points.size} points out of their stance (first: point "
                f"{k}, side {int(points.sides[k]):+d}, θ1 = {points.x[k, 0]:.4g} rad ↦ "
                f"{xi[k, 0]:.4g} rad)",
                {"indices": crossed[:10].tolist(), "x": points.x[k].tolist(), "T_x": xi[k].tolist(),
                 "side": int(points.sides[k])})
        lhs_f = points.w_drift @ C
        lhs_g = points.w_input @ C
        inv_s = 1.0 / self.drift_scale
        w_in = self.input_torque_nm * inv_s
        K, P = points.phi.shape
        drift = np.empty((K, STATE_DIM))
        inp = np.empty((K, STATE_DIM))
        J = np.empty((K, 2 * STATE_DIM, P * STATE_DIM)) if jacobian else None
        eye = np.eye(STATE_DIM)
        for i in range(K):
            s = int(points.sides[i])
            if jacobian:
                f, g, df, dg = stance_vector_field_jacobians(self.target, data, s, xi[i])
            else:
                f, g = stance_vector_fields(self.target, data, s, xi[i])
            drift[i] = (lhs_f[i] - f) * inv_s
            inp[i] = (lhs_g[i] - g) * w_in
            if jacobian:
                # ∂/∂C[p, a] of (C ᵀw)_r − f_r(Cᵀφ) = δ_ra w_p − ∂f_r/∂ξ_a φ_p, column p·4 + a
                J[i, :4] = (np.kron(points.w_drift[i][None, :], eye)
                            - np.kron(points.phi[i][None, :], df)) * inv_s[:, None]
                J[i, 4:] = (np.kron(points.w_input[i][None, :], eye)
                            - np.kron(points.phi[i][None, :], dg)) * w_in[:, None]
        if not (np.all(np.isfinite(drift)) and np.all(np.isfinite(inp))):
            bad = int(np.nonzero(~np.all(np.isfinite(np.hstack([drift, inp])), axis=1))[0][0])
            raise MappingError(f"Large's vector fields are not finite at T(x) of point {bad}",
                               {"x": points.x[bad].tolist(), "T_x": xi[bad].tolist()})
        return Residuals(drift=drift, input=inp,
                         jacobian=None if J is None else J.reshape(K * 2 * STATE_DIM, P * STATE_DIM))

    def hybrid_residuals(self, coefficients: np.ndarray, guard: GuardPointSet,
                         jacobian: bool = False) -> HybridResiduals:
        """The guard and impact residuals (unweighted, ``impact_matching``) of T = Θ_Tᵀ φ at ``guard``."""
        return hybrid_residuals(self.target, coefficients, guard, self.template.x_scale, jacobian)

    def stacked(self, coefficients: np.ndarray, jacobian: bool = False) -> StackedResiduals:
        """Every row the solve minimises at the fitting points (``StackedResiduals``)."""
        flow_rows = self.residuals(coefficients, self.points, jacobian)
        if not self.settings.match_impacts:
            return StackedResiduals(vector=flow_rows.vector, jacobian=flow_rows.jacobian)
        w = self.settings.impact_weight
        hyb = self.hybrid_residuals(coefficients, self.guard, jacobian)
        return StackedResiduals(
            vector=np.concatenate([flow_rows.vector, w * hyb.vector]),
            jacobian=None if not jacobian else np.vstack([flow_rows.jacobian, w * hyb.jacobian]))


def build_structure_problem(source: RobotModel, target: RobotModel, x_ref: np.ndarray,
                            side: np.ndarray, settings: StructureMapSettings,
                            pre_impact: tuple[np.ndarray, np.ndarray] | None = None) -> StructureProblem:
    """Points, Small's fields at them, the identity start and the row scales (module docstring).

    ``pre_impact`` = (X⁻ (n, 4), old stances (n,)): Small's states at the reference's switches,
    around which the guard points are drawn; by default estimated from x_ref
    (``impact_matching.pre_impact_states``). Their θ1 is taken as 0 (on the guard). With
    ``settings.per_stance`` every point is folded into the right stance after it is drawn.
    """
    x_ref, side = _check_reference(x_ref, side)
    mean, amp = x_ref.mean(axis=0), amplitude(x_ref)
    template = PolynomialMap.identity(settings.degree, mean, amp)
    X, S = representative_points(x_ref, side, settings.points, settings.spread, settings.seed)
    Xh, Sh = representative_points(x_ref, side, settings.held_out_points, settings.spread,
                                   settings.seed + 1)
    Xi, Si = representative_points(x_ref, side, settings.inverse_points, settings.spread,
                                   settings.seed + 2)
    Xm, Sm = pre_impact_states(x_ref, side) if pre_impact is None else _check_pre_impact(*pre_impact)
    new_map_sign = 1
    if settings.per_stance:
        (X, S), (Xh, Sh), (Xi, Si), (Xm, Sm) = (
            (fold_to_right(P, Q), np.ones_like(Q)) for P, Q in ((X, S), (Xh, Sh), (Xi, Si), (Xm, Sm)))
        new_map_sign = -1                      # the post-impact state is mapped by T_L = −T_R(−·)
    Xg, Sg = guard_points(Xm, Sm, amp, settings.impact_points, settings.spread, settings.seed + 3)
    Xgh, Sgh = guard_points(Xm, Sm, amp, settings.impact_points, settings.spread, settings.seed + 4,
                            include_states=False)
    data = source.new_data()
    F_ref = np.array([stance_vector_fields(source, data, int(s), x)[0] for x, s in zip(x_ref, side)])
    drift_scale = np.maximum(np.abs(F_ref).max(axis=0), 1e-6)
    return StructureProblem(source=source, target=target, template=template,
                            points=_point_set(source, template, X, S),
                            held_out=_point_set(source, template, Xh, Sh),
                            guard=guard_point_set(source, template, Xg, Sg, new_map_sign),
                            held_out_guard=guard_point_set(source, template, Xgh, Sgh, new_map_sign),
                            inverse_x=Xi,
                            drift_scale=drift_scale, input_torque_nm=source.torque_limit_nm,
                            settings=settings)


@dataclass(frozen=True)
class StructureMap:
    """The solved map T, its fitted inverse, and how well eqs. 3.30–3.31 hold.

    All residual figures are of the scaled residual (dimensionless: a fraction of the reference's
    ẋ amplitude per component, eq. 3.31's rows at Small's torque limit — module docstring);
    multiply by ``drift_scale`` to get rad/s (angle rows) and rad/s² (rate rows).

    Fields:
        forward: T, Small's state → Large's state; inverse: T⁻¹ fitted on (T(x), x). Both are
            callables (..., 4) → (..., 4): a ``PolynomialMap`` for one map shared by both stances,
            ``StanceMaps`` (the stance's map chosen per point) with ``settings.per_stance``.
        points: (K, 4) the representative points; sides: (K,) their stances (with per_stance,
            folded into the right stance: all +1; likewise guard_points and held_out).
        solved: whether the scaled residual RMS of all rows reached ``settings.tolerance``.
        iterations: Levenberg–Marquardt iterations run; history: (iterations + 1,) the scaled
            RMS of all rows at the fitting points (flow rows, and the weighted guard and impact
            rows when matched) after each, history[0] at the identity.
        stop_reason: why the iterations stopped.
        residual_drift_rms/max, residual_input_rms/max: eq. 3.30 / 3.31 at the points.
        held_out_drift_rms/max, held_out_input_rms/max: the same at the held-out points.
        identity_drift_rms, identity_input_rms: the same at the points for T = identity (how far
            Small and Large are from each other to start with).
        round_trip_max, round_trip_rms: T⁻¹(T(x)) − x at the held-out points, each coordinate
            divided by its amplitude along the reference (dimensionless).
        round_trip_max_per_coordinate: (4,) max |T⁻¹(T(x)) − x| [rad, rad, rad/s, rad/s].
        impact_residual_rms/max: T(Δ_S(x⁻)) − Δ_L(T(x⁻)) at the guard points, each coordinate over
            its amplitude (dimensionless, unweighted; ``impact_matching``), whether matched or not;
            guard_residual_rms/max: T1(x⁻) over amplitude(θ1) there.
        held_out_impact_residual_rms/max, held_out_guard_residual_rms/max: the same at the
            held-out guard points.
        identity_impact_residual_rms, identity_guard_residual_max: the same at the guard points
            for T = identity (how far Small's and Large's impacts differ to start with).
        impact_residual_max_per_coordinate: (4,) max |T(Δ_S(x⁻)) − Δ_L(T(x⁻))| at the guard and
            held-out guard points [rad, rad, rad/s, rad/s].
        guard_points: (Kg, 4) the guard points x⁻; guard_sides: (Kg,) their old stances.
        held_out: (H, 4) the held-out points; drift_scale: (4,) [rad/s, rad/s, rad/s², rad/s²];
        input_torque_nm: the torque of eq. 3.31's scaling [N·m]; settings: as used.
    """

    forward: PolynomialMap | StanceMaps
    inverse: PolynomialMap | StanceMaps
    points: np.ndarray
    sides: np.ndarray
    solved: bool
    iterations: int
    history: np.ndarray
    stop_reason: str
    residual_drift_rms: float
    residual_drift_max: float
    residual_input_rms: float
    residual_input_max: float
    held_out_drift_rms: float
    held_out_drift_max: float
    held_out_input_rms: float
    held_out_input_max: float
    identity_drift_rms: float
    identity_input_rms: float
    round_trip_max: float
    round_trip_rms: float
    round_trip_max_per_coordinate: np.ndarray
    impact_residual_rms: float
    impact_residual_max: float
    guard_residual_rms: float
    guard_residual_max: float
    held_out_impact_residual_rms: float
    held_out_impact_residual_max: float
    held_out_guard_residual_rms: float
    held_out_guard_residual_max: float
    identity_impact_residual_rms: float
    identity_guard_residual_max: float
    impact_residual_max_per_coordinate: np.ndarray
    guard_points: np.ndarray
    guard_sides: np.ndarray
    held_out: np.ndarray
    drift_scale: np.ndarray
    input_torque_nm: float
    settings: StructureMapSettings


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(a) ** 2)))


def _least_squares(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """argmin |A δ − b| by LAPACK's QR with column pivoting (gelsy: rank-revealing, and much faster
    than numpy's SVD-based lstsq on these tall matrices)."""
    return scipy.linalg.lstsq(A, b, lapack_driver="gelsy", check_finite=False)[0]


def _levenberg_marquardt(problem: StructureProblem, progress: Callable[[int], None] | None):
    """(coefficients, iterations, history, solved, stop_reason) — module docstring for the method."""
    st = problem.settings
    C = problem.template.coefficients.copy()
    shape = C.shape
    res = problem.stacked(C, jacobian=True)
    r, J = res.vector, res.jacobian
    history = [res.rms]
    lam, nu = st.initial_damping, 2.0
    solved = history[0] <= st.tolerance
    reason = ("tolerance reached at the identity" if solved
              else f"max_iterations ({st.max_iterations}) reached above the tolerance")
    it = 0
    while not solved and it < st.max_iterations:
        it += 1
        d = np.maximum(np.einsum("ij,ij->j", J, J), 1e-12 * max(float(np.max(J * J)), 1e-300))
        aug = np.vstack([J, np.diag(np.sqrt(lam * d))])
        step = _least_squares(aug, np.concatenate([-r, np.zeros(d.size)]))
        if not np.all(np.isfinite(step)):
            raise MappingError(f"the Levenberg–Marquardt step is not finite at iteration {it}",
                               {"iteration": it, "damping": lam, "residual_rms": history[-1]})
        cost = float(r @ r)
        predicted = float(cost - np.sum((r + J @ step) ** 2))
        if predicted <= STATIONARY * cost:
            gauss_newton = _least_squares(J, -r)
            if cost - np.sum((r + J @ gauss_newton) ** 2) <= STATIONARY * cost:
                reason = (f"stationary: even the undamped linearisation predicts a decrease below "
                          f"{STATIONARY:g} of the cost")
                history.append(history[-1])
                break
        trial_C = C + step.reshape(shape)
        if problem.stance_violations(trial_C, problem.points).size:
            trial, actual = None, -np.inf       # a step too long for the stance: damp harder
        else:
            trial = problem.stacked(trial_C, jacobian=True)
            actual = float(r @ r - trial.vector @ trial.vector)
        if trial is not None and actual > 0.0 and predicted > 0.0:
            rho = actual / predicted
            C, r, J = trial_C, trial.vector, trial.jacobian
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            history.append(trial.rms)
            if history[-1] <= st.tolerance:
                solved, reason = True, f"tolerance {st.tolerance:g} reached"
            elif actual <= STATIONARY * cost:
                reason = f"stationary: the cost fell by less than {STATIONARY:g} of itself"
                break
        else:
            lam *= nu
            nu *= 2.0
            history.append(history[-1])
            if lam > 1e16:
                reason = "stationary: no step decreases the residual (damping above 1e16)"
                break
        if progress:
            progress(it)
    return C, it, np.array(history), solved, reason


def solve_structure_problem(problem: StructureProblem,
                            progress: Callable[[int], None] | None = None) -> StructureMap:
    """Solve eqs. 3.30–3.31 from the identity, fit T⁻¹, and report the residuals (never raises
    because the equations cannot be met: ``solved`` says whether they were, to tolerance)."""
    st = problem.settings
    ident = problem.residuals(problem.template.coefficients, problem.points)
    ident_h = problem.hybrid_residuals(problem.template.coefficients, problem.guard)
    C, its, history, solved, reason = _levenberg_marquardt(problem, progress)
    T = problem.template.with_coefficients(C)
    on = problem.residuals(C, problem.points)
    off = problem.residuals(C, problem.held_out)
    on_h = problem.hybrid_residuals(C, problem.guard)
    off_h = problem.hybrid_residuals(C, problem.held_out_guard)
    inverse_pairs = problem.inverse_x
    inverse = fit_polynomial_map(T(inverse_pairs), inverse_pairs, st.inverse_degree, st.inverse_ridge)
    if st.per_stance:                # T_R and T_R⁻¹, fitted on right-stance points, and their mirrors
        T, inverse = StanceMaps(right=T), StanceMaps(right=inverse)
    xh = problem.held_out.x
    err = inverse(T(xh)) - xh
    amp = problem.template.x_scale
    rel = err / amp
    return StructureMap(
        forward=T, inverse=inverse, points=problem.points.x, sides=problem.points.sides,
        solved=bool(solved), iterations=int(its), history=history, stop_reason=reason,
        residual_drift_rms=_rms(on.drift), residual_drift_max=float(np.abs(on.drift).max()),
        residual_input_rms=_rms(on.input), residual_input_max=float(np.abs(on.input).max()),
        held_out_drift_rms=_rms(off.drift), held_out_drift_max=float(np.abs(off.drift).max()),
        held_out_input_rms=_rms(off.input), held_out_input_max=float(np.abs(off.input).max()),
        identity_drift_rms=_rms(ident.drift), identity_input_rms=_rms(ident.input),
        round_trip_max=float(np.abs(rel).max()), round_trip_rms=_rms(rel),
        round_trip_max_per_coordinate=np.abs(err).max(axis=0),
        impact_residual_rms=_rms(on_h.impact), impact_residual_max=float(np.abs(on_h.impact).max()),
        guard_residual_rms=_rms(on_h.guard), guard_residual_max=float(np.abs(on_h.guard).max()),
        held_out_impact_residual_rms=_rms(off_h.impact),
        held_out_impact_residual_max=float(np.abs(off_h.impact).max()),
        held_out_guard_residual_rms=_rms(off_h.guard),
        held_out_guard_residual_max=float(np.abs(off_h.guard).max()),
        identity_impact_residual_rms=_rms(ident_h.impact),
        identity_guard_residual_max=float(np.abs(ident_h.guard).max()),
        impact_residual_max_per_coordinate=np.abs(np.vstack([on_h.impact, off_h.impact])).max(axis=0) * amp,
        guard_points=problem.guard.x_minus, guard_sides=problem.guard.sides, held_out=xh,
        drift_scale=problem.drift_scale, input_torque_nm=problem.input_torque_nm, settings=st)


def solve_structure_map(source: RobotModel, target: RobotModel, x_ref: np.ndarray, side: np.ndarray,
                        settings: StructureMapSettings = StructureMapSettings(),
                        progress: Callable[[int], None] | None = None,
                        pre_impact: tuple[np.ndarray, np.ndarray] | None = None) -> StructureMap:
    """Build the problem for Small = ``source``, Large = ``target`` around Small's reference orbit
    x_ref (M, 4) with stances side (M,) (and, if given, its pre-impact states and their stances,
    ``build_structure_problem``), then solve it (``solve_structure_problem``)."""
    return solve_structure_problem(
        build_structure_problem(source, target, x_ref, side, settings, pre_impact), progress)
