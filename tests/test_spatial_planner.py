"""phjax.spatial.plan: plans reported feasible meet every bound on 10^4 dense samples; a planar
problem posed in 3D reaches the planar planner's J; batching, keys, errors, to_dict."""

import json

import jax
import numpy as np
import pytest

import phjax
from phjax import spatial as S

CLIMB = (-0.25, 0.3)
KAPPA = 0.01


def _problems(n, seed=0):
    rng = np.random.default_rng(seed)
    start = np.c_[rng.uniform(-50, 50, (n, 3)), rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.1, 0.1, n)]
    ang = rng.uniform(-np.pi, np.pi, n)
    dist = rng.uniform(300, 800, n)
    goal = np.c_[start[:, :2] + dist[:, None] * np.c_[np.cos(ang), np.sin(ang)], start[:, 2] + rng.uniform(-80, 80, n),
                 rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.2, 0.2, n)]  # fmt: skip
    return start, goal


@pytest.fixture(scope="module")
def planned():
    start, goal = _problems(4)
    return S.plan(start, goal, kappa_max=KAPPA, climb=CLIMB, seed=1)


def _dense_check(r, kappa_max, climb, torsion_max=None, n=10_000):
    """Every bound on n + 1 dense samples of each feasible curve."""
    t = np.linspace(0.0, 1.0, n + 1)
    k = np.asarray(S.curvature(r.curve, t))
    g = np.asarray(S.climb_angle(r.curve, t))
    feas = np.asarray(r.feasible)
    assert feas.any()
    assert np.all(k[feas].max(-1) <= kappa_max * (1 + 1e-9))
    assert np.all(g[feas].min(-1) >= climb[0] - 1e-9) and np.all(g[feas].max(-1) <= climb[1] + 1e-9)
    # the reported maxima are refined: at or just above the dense samples' maxima
    reported = np.asarray(r.max_curvature)[feas]
    assert np.all(reported >= k[feas].max(-1) * (1 - 1e-9)) and np.all(reported <= k[feas].max(-1) * (1 + 1e-4))
    if torsion_max is not None:
        tau = np.abs(np.asarray(S.torsion(r.curve, t)))
        assert np.all(tau[feas].max(-1) <= torsion_max * (1 + 1e-9))
    # J is the objective of the returned curve
    J = 0.008 * np.asarray(S.arc_length(r.curve)) + 40 * np.asarray(S.bending_energy(r.curve))
    np.testing.assert_allclose(np.asarray(r.J)[feas], J[feas], rtol=1e-9)
    pts = np.asarray(S.evaluate(r.curve, np.array([0.0, 1.0])))
    np.testing.assert_allclose(pts[:, 0], np.asarray(r.start)[:, :3], atol=1e-9)
    np.testing.assert_allclose(pts[:, 1], np.asarray(r.goal)[:, :3], atol=1e-9)


# one spatial plan compiles for about as long as a planar one (~45 s CPU on the 2-core machine):
# the plan-based checks run with -m slow
@pytest.mark.slow
def test_feasible_plan_meets_every_bound_on_dense_samples(planned):
    r = planned
    assert r.J.shape == (4,) and r.eps.shape == (4, 2) and r.phi.shape == (4, 2) and r.climb_range.shape == (4, 2)
    assert r.history_f.shape == (4, 21) and r.history_x.shape == (4, 21, 20, 4)
    _dense_check(r, KAPPA, CLIMB)
    assert np.all(np.isfinite(np.asarray(r.max_torsion)))
    # the EDA's best never gets worse
    h = np.asarray(r.history_f)
    finite = np.isfinite(h[:, :-1])
    assert np.all(h[:, 1:][finite] <= h[:, :-1][finite])


@pytest.mark.slow
def test_same_key_same_plan_and_to_dict(planned):
    start, goal = _problems(4)
    again = S.plan(start, goal, kappa_max=KAPPA, climb=CLIMB, seed=1)
    np.testing.assert_array_equal(np.asarray(again.J), np.asarray(planned.J))
    d = planned.to_dict()
    assert d["curve"]["control_points"].shape == (4, 6, 3)
    assert set(d) >= {"eps", "phi", "J", "length", "max_curvature", "max_torsion", "climb_range", "energy", "feasible"}
    json.dumps(phjax.jsonable(d))


def test_boundary_errors_name_the_field():
    s, g = np.zeros(5), np.array([100.0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="start"):
        S.plan(np.zeros(3), g, kappa_max=0.1)
    with pytest.raises(ValueError, match="kappa_max"):
        S.plan(s, g, kappa_max=-1.0)
    with pytest.raises(ValueError, match="climb"):
        S.plan(s, g, kappa_max=0.1, climb=(0.3, 0.1))
    with pytest.raises(ValueError, match="goal flight-path angle"):
        S.plan(s, np.array([100.0, 0, 0, 0, 0.5]), kappa_max=0.1, climb=(-0.2, 0.2))
    with pytest.raises(ValueError, match="torsion_max"):
        S.plan(s, g, kappa_max=0.1, torsion_max=0.0)
    with pytest.raises(ValueError, match="positions must differ"):
        S.plan(s, s, kappa_max=0.1)


@pytest.mark.slow
def test_torsion_bound_is_met():
    start, goal = _problems(4, seed=2)
    free = S.plan(start, goal, kappa_max=KAPPA, climb=CLIMB, seed=3)
    bound = 0.5 * float(np.median(np.asarray(free.max_torsion)))
    r = S.plan(start, goal, kappa_max=KAPPA, climb=CLIMB, torsion_max=bound, seed=3)
    _dense_check(r, KAPPA, CLIMB, torsion_max=bound)


@pytest.mark.slow
def test_planar_problem_in_3d_reaches_the_planar_optimum():
    """z = 0 and flight-path angles 0: the planar interpolants belong to the spatial family
    (phi in {0, pi}), so the 3D plan's J is at most the planar planner's (converged: 40 x 60)
    plus 0.1 %; it may be lower, since non-planar members can have a smaller J."""
    rng = np.random.default_rng(0)
    n = 8
    s2 = np.c_[rng.uniform(-100, 100, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    ang, dist = rng.uniform(-np.pi, np.pi, n), rng.uniform(200, 1000, n)
    g2 = np.c_[s2[:, :2] + dist[:, None] * np.c_[np.cos(ang), np.sin(ang)], rng.uniform(-np.pi, np.pi, n)]
    p2 = phjax.plan(s2, g2, kappa_max=0.02, n_pop=40, n_gen=60)
    z = np.zeros(n)
    r = S.plan(np.c_[s2[:, :2], z, s2[:, 2], z], np.c_[g2[:, :2], z, g2[:, 2], z], kappa_max=0.02)
    assert np.all(np.asarray(p2.feasible)) and np.all(np.asarray(r.feasible))
    assert np.all(np.asarray(r.J) <= np.asarray(p2.J) * (1 + 1e-3))


@pytest.mark.slow
def test_ten_thousand_problems_in_one_call():
    start, goal = _problems(10_000, seed=4)
    r = S.plan(start, goal, kappa_max=KAPPA, climb=CLIMB, n_pop=10, n_gen=5)
    assert r.J.shape == (10_000,)
    assert np.asarray(r.feasible).mean() > 0.5
    sub = jax.tree.map(lambda a: a[:50] if hasattr(a, "shape") and a.shape[:1] == (10_000,) else a, r)
    _dense_check(sub, KAPPA, CLIMB, n=2000)
