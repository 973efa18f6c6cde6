"""Obstacles: exact clearance (static and moving), sensor model, CPA and collision cones."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from phjax import obstacles as ob
from phjax import ph, timing


def _curves(n, seed=0):
    rng = np.random.default_rng(seed)
    start = np.zeros((n, 3))
    start[:, 2] = rng.uniform(-np.pi, np.pi, n)
    goal = np.stack(
        [rng.uniform(100, 400, n), rng.uniform(-300, 300, n), rng.uniform(-np.pi, np.pi, n)], -1
    )
    eps = rng.uniform(30, 150, (2, n))
    return _make(jnp.asarray(start), jnp.asarray(goal), jnp.asarray(eps[0]), jnp.asarray(eps[1]))


@jax.jit
def _make(start, goal, eps0, eps1):
    return ph.select(ph._from_poses(start, goal, eps0, eps1))


def _bezier_np(pts, t):
    """Independent numpy evaluation of Bezier control points (6, 2) by de Casteljau."""
    b = np.broadcast_to(pts, t.shape + pts.shape).copy()
    for r in range(5, 0, -1):
        b = (1 - t)[..., None, None] * b[..., :r, :] + t[..., None, None] * b[..., 1 : r + 1, :]
    return b[..., 0, :]


def _reference_min(fun, n_dense=20001):
    """Dense sampling, then bounded Brent polishing around the best sample."""
    t = np.linspace(0.0, 1.0, n_dense)
    d = fun(t)
    i = int(np.argmin(d))
    lo, hi = t[max(i - 1, 0)], t[min(i + 1, n_dense - 1)]
    r = minimize_scalar(
        lambda x: float(fun(np.array([x]))[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return min(float(r.fun), float(d[i]))


def test_static_clearance_matches_dense_reference():
    curves = _curves(12)
    rng = np.random.default_rng(1)
    centers = rng.uniform([-50, -300], [400, 300], (12, 2))
    radii = rng.uniform(1, 40, 12)
    got = np.asarray(ob.clearance(curves, centers, radii))
    pts = np.asarray(ph.control_points(curves))
    for i in range(12):
        ref = _reference_min(
            lambda t, i=i: np.linalg.norm(_bezier_np(pts[i], t) - centers[i], axis=-1)
        )
        assert got[i] == pytest.approx(ref - radii[i], abs=1e-7 * (1 + abs(ref)))
        assert got[i] <= ref - radii[i] + 1e-9  # never optimistic


def test_clearance_broadcast_and_min_clearance():
    curves = _curves(3)
    centers = jnp.array([[100.0, 0.0], [0.0, 100.0], [200.0, 50.0], [50.0, -50.0]])
    radii = jnp.array([5.0, 10.0, 15.0, 20.0])
    c = jax.tree.map(lambda a: a[:, None], curves)
    table = ob.clearance(c, centers, radii)
    assert table.shape == (3, 4)
    np.testing.assert_allclose(ob.min_clearance(curves, centers, radii), table.min(-1))
    assert np.all(np.isinf(ob.min_clearance(curves, jnp.zeros((0, 2)), jnp.zeros((0,)))))
    # jit and vmap agree with the eager batch
    jitted = jax.jit(ob.clearance)(c, centers, radii)
    np.testing.assert_allclose(jitted, table, rtol=1e-12)


def test_clearance_float32_close_to_float64():
    curves = _curves(6, seed=3)
    centers = np.array([[150.0, 20.0]] * 6)
    c64 = ob.clearance(curves, centers, 10.0)
    c32 = jax.tree.map(lambda a: a.astype(jnp.float32) if a.dtype == jnp.float64 else a, curves)
    got = ob.clearance(c32, centers.astype(np.float32), jnp.float32(10.0))
    assert got.dtype == jnp.float32
    np.testing.assert_allclose(got, c64, atol=2e-2, rtol=1e-4)


def test_invalid_curve_has_minus_inf_clearance():
    c = ph.from_poses(jnp.array([0.0, 0.0, 0.0]), jnp.array([100.0, 0.0, 0.0]), 10.0, 10.0)
    c = c._replace(valid=jnp.zeros_like(c.valid))
    assert np.all(np.asarray(ob.clearance(c, jnp.array([50.0, 50.0]), 1.0)) == -np.inf)


def test_moving_closest_approach_matches_flight_simulation():
    curves = _curves(5, seed=4)
    rng = np.random.default_rng(5)
    V = 50.0
    pts = np.asarray(ph.control_points(curves))
    t = np.linspace(0.0, 1.0, 400001)
    for i in range(5):
        ci = jax.tree.map(lambda a, i=i: a[i], curves)
        o = ob.obstacle(
            rng.uniform([50, -100], [300, 100]), rng.uniform(5, 20), rng.uniform(-30, 30, 2)
        )
        a = ob.closest_approach(ci, o, V, time0=1.5)
        # independent flight clock: arc length of the dense polyline (trapezoid-accurate)
        xy = _bezier_np(pts[i], t)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=-1))])
        d = np.linalg.norm(
            xy - (np.asarray(o.center) + np.outer(1.5 + s / V, np.asarray(o.velocity))), axis=-1
        )
        ref = d.min()
        assert float(a.distance) == pytest.approx(ref, abs=1e-5 * (1 + ref))
        assert float(a.distance) <= ref + 1e-9
        assert float(a.clearance) == pytest.approx(ref - float(o.radius), abs=1e-5 * (1 + ref))
        assert float(a.time) == pytest.approx(1.5 + s[np.argmin(d)] / V, abs=1e-3)
        # the time is consistent with the exact constant-speed flight of phjax.timing
        st = timing.state_at_time(ci, V, jnp.asarray(float(a.time) - 1.5))
        gap = np.linalg.norm(np.asarray(st.xy) - np.asarray(ob.position_at(o, a.time)))
        assert gap == pytest.approx(float(a.distance), abs=1e-6 * (1 + ref))


def test_first_within_is_first_crossing():
    ci = jax.tree.map(lambda a: a[0], _curves(1, seed=6))
    V = 50.0
    o = ob.obstacle([250.0, 40.0], 10.0, [-20.0, 5.0])
    found, t, time = ob.first_within(ci, o, 100.0, V)
    assert bool(found)
    q = ph.evaluate(ci, t) - ob.position_at(o, time)
    assert float(jnp.linalg.norm(q)) == pytest.approx(100.0, abs=1e-6)
    tt = jnp.linspace(0, 1, 5001)
    s = ph.arc_length_at(ci, tt)
    d = np.linalg.norm(
        np.asarray(ph.evaluate(ci, tt)) - np.asarray(ob.position_at(o, s / V)), axis=-1
    )
    assert float(t) == pytest.approx(float(tt[np.argmax(d <= 100.0)]), abs=2e-4)
    far = ob.obstacle([5000.0, 5000.0], 10.0, [0.0, 0.0])
    found, t, _ = ob.first_within(ci, far, 100.0, V)
    assert not bool(found) and float(t) == 1.0


def test_cpa_and_cone():
    t, d = ob.cpa(
        jnp.array([0.0, 0.0]),
        jnp.array([10.0, 0.0]),
        jnp.array([100.0, 30.0]),
        jnp.array([0.0, 0.0]),
    )
    assert float(t) == pytest.approx(10.0) and float(d) == pytest.approx(30.0)
    t, d = ob.cpa(
        jnp.array([0.0, 0.0]), jnp.array([1.0, 0.0]), jnp.array([5.0, 0.0]), jnp.array([1.0, 0.0])
    )
    assert float(t) == 0.0 and float(d) == pytest.approx(5.0)  # no relative motion
    los, half = ob.collision_cone(jnp.array([0.0, 0.0]), jnp.array([0.0, 10.0]), 5.0)
    assert float(los) == pytest.approx(np.pi / 2) and float(half) == pytest.approx(np.pi / 6)


@pytest.mark.parametrize("seed", range(5))
def test_avoidance_turn_lands_on_cone_edge(seed):
    rng = np.random.default_rng(seed)
    V = 50.0
    p = jnp.zeros(2)
    heading = jnp.asarray(rng.uniform(-np.pi, np.pi))
    u = jnp.array([jnp.cos(heading), jnp.sin(heading)])
    # an obstacle on a collision course: it sits on the UAV's straight line at time 2
    vo = jnp.asarray(rng.uniform(-0.9, 0.9, 2) * V / np.sqrt(2))
    po = p + V * u * 2.0 - vo * 2.0
    R = 25.0
    t0, d0 = ob.cpa(p, V * u, po, vo)
    assert float(t0) > 0 and float(d0) < 1e-9
    a_ccw, a_cw, ok = ob.avoidance_turns(p, heading, jnp.asarray(V), po, vo, jnp.asarray(R))
    assert bool(ok) and float(a_ccw) > 0 and float(a_cw) < 0
    for a in (a_ccw, a_cw):
        h = heading + a
        ts, dmin = ob.cpa(p, V * jnp.array([jnp.cos(h), jnp.sin(h)]), po, vo)
        assert float(dmin) == pytest.approx(R, rel=1e-9)
        # a slightly smaller turn is still in conflict: the turn is the smallest one
        h2 = heading + 0.98 * a
        _, d2 = ob.cpa(p, V * jnp.array([jnp.cos(h2), jnp.sin(h2)]), po, vo)
        assert float(d2) < R


def test_no_turn_when_outside_cone_and_flags():
    p, vo = jnp.zeros(2), jnp.zeros(2)
    a1, a2, ok = ob.avoidance_turns(
        p, jnp.asarray(np.pi), jnp.asarray(10.0), jnp.array([100.0, 0.0]), vo, jnp.asarray(10.0)
    )
    assert float(a1) == 0.0 and float(a2) == 0.0 and bool(ok)  # flying away
    _, _, ok = ob.avoidance_turns(
        p,
        jnp.asarray(0.0),
        jnp.asarray(10.0),
        jnp.array([100.0, 0.0]),
        jnp.array([-20.0, 0.0]),
        jnp.asarray(10.0),
    )
    assert not bool(ok)  # obstacle faster than the UAV
    _, _, ok = ob.avoidance_turns(
        p, jnp.asarray(0.0), jnp.asarray(10.0), jnp.array([5.0, 0.0]), vo, jnp.asarray(10.0)
    )
    assert not bool(ok)  # already inside the enlarged disc


def test_obstacle_constructor_checks():
    with pytest.raises(ValueError, match="obstacle.radius"):
        ob.obstacle([0.0, 0.0], -1.0)
    with pytest.raises(ValueError, match="obstacle.center"):
        ob.obstacle([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="obstacle.velocity"):
        ob.obstacle([0.0, 0.0], 1.0, [np.nan, 0.0])
    o = ob.obstacle([[0.0, 0.0], [1.0, 1.0]], 2.0)
    assert o.radius.shape == (2,) and o.velocity.shape == (2, 2)
