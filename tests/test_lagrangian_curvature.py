"""Claims about the hold and impact rows' curvature (``pipeline.optimise.lagrangian_curvature``)
and the SQP's Lagrangian Hessian (``SqpSettings.hessian``), on small problems:

- on the recorded walk on biped7 at N = 12, Σ μ_i ∇²c_i + Σ ν_j ∇²d_j over the hold, impact,
  clearance, lift-off and slide rows equals central differences of those rows' exact Jacobians
  (relative error ≤ 1e-6; 7e-10 measured), and is zero outside its knot blocks;
- its blocks are one knot wide but for the touchdowns (two knots and the impulses);
- the projected Hessian is PSD block by block (eigenvalues ≥ the floor) and equals the cost's
  Hessian outside the blocks;
- the sign convention of the multipliers: on a parabola solved by hand, the SQP's QP multiplier
  is the ν of the Lagrangian f + ν c, and with the exact Hessian H + ν ∇²c the SQP converges in
  fewer iterations to the same point;
- the biped walk at N = 12 with ``hessian = "lagrangian"`` converges to the cost-Hessian solve's
  solution (cost within 1e-9 relative, 1.3e-12 measured; x within 1e-3 in scaled units, the
  cost-Hessian solve's own accuracy at its step test) in fewer iterations (11 against 19 measured);
- ``[optimise] sqp_hessian`` reaches the SQP's settings, "cost" by default, and a wrong name is
  refused with the choices.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

import recorded_walk
from pipeline.optimise.lagrangian_curvature import block_min_eigenvalues
from pipeline.optimise.nlp import NonlinearProgram
from pipeline.optimise.qp import QpSettings
from pipeline.optimise.sqp import HESSIANS, SqpSettings, solve_sqp
from pipeline.optimise.transcription import build_transcription


@pytest.fixture(scope="module")
def walk():
    if not recorded_walk.DATA.exists():
        pytest.skip("../shared/data/mocap is not on this machine")
    experiment = recorded_walk.experiment()
    problem, x0 = recorded_walk.problem(experiment, recorded_walk.stride(experiment), samples=12)
    nlp, layout = build_transcription(problem, x0)
    return problem, nlp, layout, x0, experiment.params["optimise"]


def _multipliers(nlp, curvature, x, seed=0):
    rng = np.random.default_rng(seed)
    c, _ = nlp.constraints(x)
    d, _ = nlp.inequalities(x)
    mu, nu = np.zeros(c.size), np.zeros(d.size)
    mu[curvature.rows] = 10.0 * rng.normal(size=curvature.rows.size)
    nu[curvature.inequality_rows] = 10.0 * rng.normal(size=curvature.inequality_rows.size)
    return mu, nu


def test_the_curvature_equals_central_differences_of_the_rows_exact_jacobians(walk):
    problem, nlp, layout, x0, _ = walk
    curvature = nlp.lagrangian_hessian.curvature
    # the impulses of the touchdowns are not zero at the baseline only by chance: set them
    x = x0.copy()
    for s in range(layout.P):
        nh = len(problem.terms[(s + 1) % layout.P].holds)
        x[layout.Lam[s]:layout.Lam[s] + nh] += 0.1 * np.arange(1, nh + 1)
    mu, nu = _multipliers(nlp, curvature, x)
    H = curvature.curvature(x, mu, nu).toarray()
    cols = np.unique(np.concatenate(curvature.blocks))
    # central differences of the rows' gradient Jᵀμ + Jdᵀν; each block's entries of that gradient
    # depend on the block's own variables only (the rows are knot-local, a stick row separable),
    # so entry i of every block is perturbed at once: 49 gradient pairs instead of 365
    h = 1e-6
    fd = np.zeros_like(H)
    for i in range(max(b.size for b in curvature.blocks)):
        pick = np.array([b[i] for b in curvature.blocks if b.size > i])
        xp, xm = x.copy(), x.copy()
        xp[pick] += h
        xm[pick] -= h
        g = ((nlp.constraints(xp)[1].T @ mu - nlp.constraints(xm)[1].T @ mu)
             + (nlp.inequalities(xp)[1].T @ nu - nlp.inequalities(xm)[1].T @ nu)) / (2 * h)
        for b in curvature.blocks:
            if b.size > i:
                fd[b, b[i]] = g[b]
    fd = fd[:, cols]
    scale = np.abs(fd).max()
    assert scale > 100.0                                   # a curvature worth adding (440 measured)
    assert np.abs(H[:, cols] - fd).max() <= 1e-6 * scale
    assert np.abs(np.delete(H, cols, axis=1)).max() == 0.0
    # every hold, impact, clearance, lift-off and slide row is covered
    labels = [nlp.nl_labels[i] for i in curvature.rows]
    assert sum(label.startswith("impact[") for label in labels) == 4 * layout.nv   # four touchdowns
    assert all(label.split("[")[0] in ("hold", "hold_velocity", "hold_acceleration", "impact")
               for label in labels)
    assert curvature.inequality_rows.size == len(nlp.nl_ineq_labels)


def test_the_blocks_are_one_knot_wide_but_at_the_touchdowns(walk):
    problem, nlp, layout, x0, _ = walk
    curvature = nlp.lagrangian_hessian.curvature
    nq, nv = layout.nq, layout.nv
    knot_of = np.full(layout.n, -1)
    for k in range(layout.K):
        knot_of[layout.q[k]:layout.a[k] + nv] = k
    knots = [set(knot_of[b][knot_of[b] >= 0].tolist()) for b in curvature.blocks]
    assert sorted(len(k) for k in knots).count(2) == 4     # the four touchdowns
    assert max(len(k) for k in knots) == 2
    assert sorted({b.size for b in curvature.blocks}) == [nq + nv, nq + 2 * nv, 2 * nq + 3 * nv + 3,
                                                         2 * nq + 3 * nv + 4]


def test_the_projected_hessian_is_psd_in_every_block_and_the_cost_elsewhere(walk):
    problem, nlp, layout, x0, _ = walk
    curvature = nlp.lagrangian_hessian.curvature
    mu, nu = _multipliers(nlp, curvature, x0, seed=1)
    floor = 1e-8
    exact = nlp.lagrangian_hessian(x0, mu, nu, None)
    projected = nlp.lagrangian_hessian(x0, mu, nu, floor)
    assert block_min_eigenvalues(exact, curvature.blocks).min() < -10.0    # indefinite as it is
    # the floor, to the round-off of blocks with entries of 400
    assert block_min_eigenvalues(projected, curvature.blocks).min() >= 0.99 * floor
    inside = np.zeros(layout.n, dtype=bool)
    inside[np.concatenate(curvature.blocks)] = True
    diff = (projected - nlp.H).tocsr()
    assert abs(diff[~inside]).max() == 0.0 and abs(diff[:, ~inside]).max() == 0.0
    # the exact Hessian is the cost's plus the curvature
    assert abs(exact - nlp.H - curvature.curvature(x0, mu, nu)).max() <= 1e-12


def _parabola(lagrangian: bool) -> NonlinearProgram:
    """min ½|x|² s.t. x0² + x1 − 1 = 0 from (1, 1): the KKT point x = (1/√2, ½) with ν = −½ in
    ∇f + ν ∇c = 0 (x0 (1 + 2ν) = 0, x1 + ν = 0); ∇²c = diag(2, 0)."""
    def constraints(x):
        return np.array([x[0] ** 2 + x[1] - 1.0]), sp.csc_matrix(np.array([[2 * x[0], 1.0]]))

    def hessian(x, mu, nu, floor):
        return sp.csc_matrix(np.eye(2) + mu[0] * np.diag([2.0, 0.0]))

    return NonlinearProgram(
        x0=np.array([1.0, 1.0]), H=sp.identity(2, format="csc"), g=np.zeros(2), A=sp.csc_matrix((0, 2)),
        b=np.zeros(0), eq_labels=(), C=sp.identity(2, format="csc"), l=-10 * np.ones(2), u=10 * np.ones(2),
        ineq_labels=("box0", "box1"), constraints=constraints, nl_labels=("parabola",),
        variable_scale=np.ones(2), lagrangian_hessian=hessian if lagrangian else None)


def test_the_qp_multiplier_is_the_lagrangians_and_the_exact_hessian_converges_faster():
    tight = SqpSettings(max_iterations=100, constraint_tolerance=1e-12, step_tolerance=1e-10,
                        qp=QpSettings(eps_abs=1e-13))
    cost = solve_sqp(_parabola(False), tight)
    exact = solve_sqp(_parabola(True), replace(tight, hessian="lagrangian", hessian_local_violation=np.inf,
                                               hessian_settled_step=0.0))
    for r in (cost, exact):
        assert r.converged
        np.testing.assert_allclose(r.x, [2 ** -0.5, 0.5], atol=1e-9)
        assert r.equality_duals[-1] == pytest.approx(-0.5, abs=1e-9)   # ν of f + ν c
    assert exact.iterations < cost.iterations
    assert exact.iterations <= 7
    assert np.all(exact.history["hessian"][2:] == HESSIANS.index("lagrangian"))
    with pytest.raises(ValueError, match="no lagrangian_hessian"):
        solve_sqp(_parabola(False), replace(tight, hessian="lagrangian"))


def test_the_biped_walk_converges_to_the_same_orbit_in_fewer_iterations(walk):
    problem, nlp, layout, x0, params = walk
    settings = replace(params.sqp_settings(), max_iterations=40, hessian="cost")
    cost = solve_sqp(nlp, settings)
    exact = solve_sqp(nlp, replace(settings, hessian="lagrangian"))
    assert cost.converged and exact.converged
    assert exact.iterations < cost.iterations
    assert exact.iterations <= 13 and cost.iterations >= 17          # 11 and 19 measured
    assert nlp.cost(exact.x) == pytest.approx(nlp.cost(cost.x), rel=1e-9)
    # x to the cost-Hessian solve's own accuracy: it stops at a step of 1e-4 (scaled) while
    # contracting linearly, so its x is a few steps' worth off (1.2e-4 measured, an ankle's a)
    assert np.max(np.abs(exact.x - cost.x) / nlp.variable_scale) <= 1e-3
    assert nlp.max_violation(exact.x) <= settings.constraint_tolerance
    assert np.any(exact.history["hessian"] == HESSIANS.index("lagrangian"))


def test_the_optimise_stage_passes_sqp_hessian_and_names_the_choices_otherwise():
    from pipeline.errors import ParamError
    from stages.optimise import OptimiseParams
    assert OptimiseParams().sqp_settings().hessian == "cost"          # the default changes nothing
    assert OptimiseParams(sqp_hessian="lagrangian").sqp_settings().hessian == "lagrangian"
    with pytest.raises(ParamError) as info:
        OptimiseParams(sqp_hessian="newton")
    assert str(info.value) == ("[optimise] sqp_hessian = 'newton': must be one of 'cost', 'lagrangian', "
                               "'projected'")
