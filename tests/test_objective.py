"""Objective (eq. 19): J against an independent recomputation, feasibility, vaccine direction."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from phjax import objective as O
from phjax import ph

START = jnp.array([0.0, 0.0, np.pi / 6])
GOAL = jnp.array([200.0, 500.0, 5 * np.pi / 4])
_cf = jax.jit(O.candidate_fitness, static_argnames="constraint")


def _reference(start, goal, eps, lam1, lam2, kmax):
    """J per branch from the public geometry functions, one branch at a time (numpy loop)."""
    c = ph.from_poses(start, goal, eps[0], eps[1])
    out = []
    for b in range(4):
        cb = ph.take_branch(c, jnp.asarray(b))
        s = float(ph.arc_length(cb))
        e = float(ph.bending_energy(cb))
        k = float(ph.max_curvature(cb))
        out.append((lam1 * s + lam2 * e, k <= kmax))
    return out


@pytest.mark.parametrize("eps", [(97.3, 98.2), (200.0, 300.0)])
def test_fitness_is_best_feasible_branch(eps):
    eps = jnp.asarray(eps)
    J, feas, branch, m = _cf(START, GOAL, eps, O.ObjectiveParams())
    ref = _reference(START, GOAL, eps, 0.008, 40.0, 0.02)
    feasible = [j for j, ok in ref if ok]
    assert bool(feas) == bool(feasible)
    if feasible:
        np.testing.assert_allclose(float(J), min(feasible), rtol=1e-12)
        np.testing.assert_allclose(float(J), 0.008 * m.length + 40.0 * m.energy, rtol=1e-12)
        assert float(m.max_curvature) <= 0.02
    else:
        assert np.isposinf(float(J))


def test_infeasible_is_inf_and_ranks_last():
    eps = jnp.array([[97.3, 98.2], [60.0, 120.0], [36.0, 36.0]])
    J, feas, _, m = _cf(START, GOAL, eps, O.ObjectiveParams())
    assert not np.any(np.isnan(np.asarray(J)))
    assert np.all(np.isposinf(np.asarray(J)[~np.asarray(feas)]))
    assert np.all(np.isfinite(np.asarray(J)[np.asarray(feas)]))
    # the reported metrics of an infeasible candidate show the violation
    assert np.all(np.asarray(m.max_curvature)[~np.asarray(feas)] > 0.02)


def test_population_times_branches_in_one_jitted_call_matches_loop():
    rng = np.random.default_rng(0)
    eps = jnp.asarray(rng.uniform(36, 359, (16, 2)))
    f = jax.jit(O.fitness_function(START, GOAL, O.ObjectiveParams()))
    batched = np.asarray(f(eps))
    loop = [float(_cf(START, GOAL, e, O.ObjectiveParams())[0]) for e in eps]
    np.testing.assert_allclose(batched, loop, rtol=1e-13)


def test_constraint_is_anded():
    eps = jnp.array([200.0, 300.0])
    J0, f0, b0, _ = _cf(START, GOAL, eps, O.ObjectiveParams())
    assert bool(f0)
    # forbid the chosen branch: the fitness becomes the next best feasible branch (or inf)
    ban = lambda c: jnp.arange(4) != b0  # noqa: E731
    J1, f1, b1, _ = _cf(START, GOAL, eps, O.ObjectiveParams(), ban)
    assert int(b1) != int(b0) or not bool(f1)
    assert float(J1) >= float(J0)
    none = lambda c: jnp.zeros(c.batch_shape, bool)  # noqa: E731
    J2, f2, _, _ = _cf(START, GOAL, eps, O.ObjectiveParams(), none)
    assert not bool(f2) and np.isposinf(float(J2))


def test_float32():
    eps = jnp.array([200.0, 300.0], jnp.float32)
    J, feas, _, _ = _cf(START.astype(jnp.float32), GOAL.astype(jnp.float32), eps, O.ObjectiveParams())
    J64, _, _, _ = _cf(START, GOAL, eps.astype(jnp.float64), O.ObjectiveParams())
    assert J.dtype == jnp.float32 and bool(feas)
    np.testing.assert_allclose(float(J), float(J64), rtol=1e-4)


def test_bounds():
    lo, hi = O.eps_bounds(START, GOAL)
    d = np.hypot(200.0, 500.0)
    np.testing.assert_allclose(np.asarray(lo), [d / 15] * 2)
    np.testing.assert_allclose(np.asarray(hi), [2 * d / 3] * 2)


def test_vaccine_raises_violating_end_only():
    lo, hi = O.eps_bounds(START, GOAL)
    vac = O.boundary_vaccine(START, GOAL, O.ObjectiveParams(), lo, hi)
    eps = jnp.array([[36.0, 36.0], [97.3, 98.2], [200.0, 300.0], [40.0, 250.0]])
    new = np.asarray(vac(eps))
    assert np.all(new >= np.asarray(eps))
    c = ph.from_poses(START, GOAL, eps[:, 0], eps[:, 1])
    k_end = np.min(np.abs(np.asarray(ph.curvature(c, jnp.array([0.0, 1.0])))), axis=-2)
    violating = k_end > 0.02
    assert np.any(violating)
    np.testing.assert_array_equal(new > np.asarray(eps), violating & (np.asarray(eps) < np.asarray(hi)))
    # the vaccinated end has a lower boundary curvature on the most lenient branch
    c2 = ph.from_poses(START, GOAL, jnp.asarray(new[:, 0]), jnp.asarray(new[:, 1]))
    k2 = np.min(np.abs(np.asarray(ph.curvature(c2, jnp.array([0.0, 1.0])))), axis=-2)
    assert np.all(k2[violating] < k_end[violating])


def _end_curvatures(start, goal, eps, b):
    """kappa(0), kappa(1) of branch b from the public curvature function (not the closed form)."""
    c = ph.take_branch(ph.from_poses(start, goal, eps[0], eps[1]), jnp.asarray(b))
    return float(ph.curvature(c, 0.0)), float(ph.curvature(c, 1.0))


def test_end_curvature_projection_lands_on_the_violated_bounds():
    """project() moves a step that violates an end bound onto |kappa| = kappa_max (only that bound),
    leaves a step that violates none exactly where it is."""
    p = O.ObjectiveParams(0.008, 40.0, 0.02)
    lo, hi = O.eps_bounds(START, GOAL)
    def onto(xb, x):  # one model step projected, the anchor (best's branch) evaluated from xb
        pj = O.end_curvature_projection(START, GOAL, p, lo, hi)
        return pj.project(pj.anchor_of(xb), x[None], jnp.zeros((1,), bool))[0]

    proj = jax.jit(onto)
    xb = jnp.array([150.0, 110.0])
    b = int(O.candidate_fitness(START, GOAL, xb, p)[2])
    moved = 0
    for x in ([40.0, 110.0], [150.0, 40.0], [40.0, 40.0], [150.0, 110.0]):
        x = jnp.asarray(x)
        before = np.abs(_end_curvatures(START, GOAL, x, b)) > 0.02
        y = proj(xb, x)
        after = np.abs(_end_curvatures(START, GOAL, y, b))
        if not before.any():
            np.testing.assert_array_equal(np.asarray(y), np.asarray(x))
            continue
        moved += 1
        np.testing.assert_allclose(after[before], 0.02, rtol=1e-9)
        assert np.all(np.asarray(y) >= np.asarray(lo)) and np.all(np.asarray(y) <= np.asarray(hi))
    assert moved >= 2


def test_end_curvatures_of_one_branch_equal_the_four_branch_form():
    """end_curvature_branches(..., branch=b) is column b of the four-branch closed form."""
    eps = jnp.array([[40.0, 110.0], [150.0, 40.0], [97.3, 98.2]])
    k0, k1 = O.end_curvature_branches(START, GOAL, eps)
    for b in range(4):
        o0, o1 = O.end_curvature_branches(START, GOAL, eps, branch=jnp.asarray(b))
        assert o0.shape == o1.shape == (3, 1)
        np.testing.assert_allclose(np.asarray(o0[:, 0]), np.asarray(k0[:, b]), rtol=1e-13)
        np.testing.assert_allclose(np.asarray(o1[:, 0]), np.asarray(k1[:, b]), rtol=1e-13)


def test_end_curvature_projection_moves_rows_independently():
    """Rows projected together (one vmapped Newton loop) land where each lands alone, a vertex
    row included."""
    p = O.ObjectiveParams(0.008, 40.0, 0.02)
    lo, hi = O.eps_bounds(START, GOAL)
    pj = O.end_curvature_projection(START, GOAL, p, lo, hi)
    b = pj.anchor_of(jnp.array([150.0, 110.0]))
    rows = jnp.array([[40.0, 110.0], [150.0, 40.0], [40.0, 40.0], [150.0, 110.0]])
    vertex = jnp.array([False, False, False, True])
    project = jax.jit(pj.project)
    together = np.asarray(project(b, rows, vertex))
    alone = np.stack([np.asarray(project(b, rows[i : i + 1], vertex[i : i + 1]))[0] for i in range(4)])
    np.testing.assert_allclose(together, alone, rtol=1e-12)
    assert not np.allclose(together, np.asarray(rows))  # the violating rows moved


def test_improved_planner_reaches_a_vertex_optimum():
    """A problem whose optimum is the vertex where both end curvatures bind (seed-1 problem 25 of
    benchmarks/baselines.py): with the projection every key lands on it; without the system
    information (vaccine=False) the same budget stays 0.3-1.2 % above."""
    from phjax import planner

    start, goal = np.array([0.0, 0.0, 1.3658]), np.array([525.5595, -576.1294, -2.7745])
    kw = dict(n_pop=2, n_gen=12, n_local=6, variant="improved")
    with_p = [planner.plan(start, goal, 0.02, jax.random.key(k), **kw) for k in range(3)]
    without = [planner.plan(start, goal, 0.02, jax.random.key(k), vaccine=False, **kw) for k in range(3)]
    J = np.array([float(r.J) for r in with_p])
    np.testing.assert_allclose(J, J[0], rtol=1e-9)
    ends = np.abs([float(ph.curvature(with_p[0].curve, t)) for t in (0.0, 1.0)])
    np.testing.assert_allclose(ends, 0.02, rtol=1e-8)
    assert float(with_p[0].max_curvature) <= 0.02
    assert all(float(r.J) > J[0] * (1 + 1e-4) for r in without)
    # a vertex row from a point 5 % away meets both bounds on the optimum's branch
    p = O.ObjectiveParams(0.008, 40.0, 0.02)
    lo, hi = O.eps_bounds(jnp.asarray(start), jnp.asarray(goal))
    xb = with_p[0].eps * jnp.array([1.05, 0.95])
    def vertex(xb):  # the vertex row, started at the best
        pj = O.end_curvature_projection(start, goal, p, lo, hi)
        return pj.project(pj.anchor_of(xb), xb[None], jnp.ones((1,), bool))[0]

    v = jax.jit(vertex)(xb)
    b = int(with_p[0].branch)
    np.testing.assert_allclose(np.abs(_end_curvatures(start, goal, v, b)), 0.02, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(v), np.asarray(with_p[0].eps), rtol=1e-7)


def test_bad_objective_params():
    with pytest.raises(ValueError, match="lam1"):
        O.check_objective_params(O.ObjectiveParams(lam1=-1.0))
    with pytest.raises(ValueError, match="lam2"):
        O.check_objective_params(O.ObjectiveParams(lam2=-0.5))
    with pytest.raises(ValueError, match="kappa_max"):
        O.check_objective_params(O.ObjectiveParams(kappa_max=0.0))


@pytest.mark.parametrize("kmax", [0.02, 0.004])
def test_curvature_violation_against_the_reference_branches(kmax):
    """The graded fitness's violation is the smallest relative curvature excess over the four
    branches (public geometry functions, one branch at a time); 0 for a feasible candidate."""
    eps = jnp.array([[97.3, 98.2], [200.0, 300.0], [40.0, 350.0]])
    p = O.ObjectiveParams(0.008, 40.0, kmax)
    J, v = jax.jit(lambda e: O.fitness_function(START, GOAL, p, graded=True)(e))(eps)
    np.testing.assert_allclose(np.asarray(J), np.asarray(_cf(START, GOAL, eps, p)[0]), rtol=1e-14)  # (fusion)
    for i in range(eps.shape[0]):
        c = ph.from_poses(START, GOAL, eps[i, 0], eps[i, 1])
        ks = [float(ph.max_curvature(ph.take_branch(c, jnp.asarray(b)))) for b in range(4)]
        want = 0.0 if np.isfinite(float(J[i])) else min(max(k / kmax - 1.0, 0.0) for k in ks)
        np.testing.assert_allclose(float(v[i]), want, rtol=1e-7, atol=1e-12)
    if kmax == 0.004:  # a bound below every branch's curvature: all infeasible, all graded > 0
        assert not np.any(np.isfinite(np.asarray(J))) and np.all(np.asarray(v) > 0)


@pytest.mark.parametrize("with_obstacles", [False, True])
def test_screened_objective_equals_the_full_evaluation(with_obstacles):
    """The planner's fitness (root chain only where it decides) gives the full evaluation's J,
    violation, branch and measures bit for bit, over feasible and infeasible candidates."""
    rng = np.random.default_rng(4)
    n, m = 24, 15
    S = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)]
    d = rng.uniform(200, 1000, n)
    b = rng.uniform(-np.pi, np.pi, n)
    G = np.c_[d * np.cos(b), d * np.sin(b), rng.uniform(-np.pi, np.pi, n)]
    K = np.array([0.005, 0.01, 0.02, 0.05])[np.arange(n) % 4]
    E = d[:, None, None] * rng.uniform(1 / 15, 2 / 3, (n, m, 2))
    ob = O.PlanObstacles(jnp.asarray([[100.0, 150.0], [-200.0, 50.0]]), jnp.asarray([40.0, 60.0]),
                         jnp.asarray(5.0)) if with_obstacles else None  # fmt: skip

    def full(s, g, k, e):
        p = O.ObjectiveParams(0.008, 40.0, k)
        ev = O.branch_objective(s, g, e, p, None, False, ob)
        J, _, br, met, _ = O.best_branch(ev)
        return J, O.constraint_violation(ev, p), br, met

    def screened(s, g, k, e):
        return O.screened_objective(s, g, e, O.ObjectiveParams(0.008, 40.0, k), None, ob)[:4]

    args = tuple(jnp.asarray(x) for x in (S, G, K, E))
    a, b_ = jax.jit(jax.vmap(full))(*args), jax.jit(jax.vmap(screened))(*args)
    feasible = np.isfinite(np.asarray(a[0]))
    assert 0.1 < feasible.mean() < 0.9  # both kinds of candidate are exercised
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b_)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
