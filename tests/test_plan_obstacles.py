"""Static circular obstacles as data in phjax.plan: avoidance, no recompilation, batches, checks.

All plans share one static configuration (float64, n_pop=6, n_gen=4, one circle, clearance 5 m),
so the obstacle planner compiles once for a single problem and once per batch size; the
unconstrained reference is one more program.  The clearance of a result is checked with the exact
phjax.obstacles.min_clearance and, independently, on 2001 dense samples of phjax.evaluate.
"""

import jax
import numpy as np
import pytest

import phjax
from phjax import obstacles as O

START, GOAL = [0.0, 0.0, 0.5236], [200.0, 500.0, 3.927]
KW = dict(kappa_max=0.02, n_pop=6, n_gen=4)
RADIUS, CLEARANCE = 20.0, 5.0


@pytest.fixture(scope="module")
def free():
    return phjax.plan(START, GOAL, **KW)


@pytest.fixture(scope="module")
def on_path(free):
    """A centre on the unconstrained optimum's path (its midpoint)."""
    return np.asarray(phjax.evaluate(free.curve, 0.5)).reshape(2)


def _plan(center, key=None, **kw):
    return phjax.plan(START, GOAL, key=key, obstacles=O.obstacle(center, RADIUS), clearance=CLEARANCE, **KW, **kw)


def _dense_clearance(curve, center):
    pts = np.asarray(phjax.evaluate(curve, np.linspace(0.0, 1.0, 2001)))
    return float(np.min(np.linalg.norm(pts - np.asarray(center), axis=-1)) - RADIUS)


def test_obstacle_on_the_free_path_is_avoided(free, on_path):
    assert bool(free.feasible)
    assert float(O.min_clearance(free.curve, on_path[None], [RADIUS])) < 0  # the free path hits it
    res = _plan(on_path)
    assert bool(res.feasible)
    exact = float(O.min_clearance(res.curve, on_path[None], [RADIUS]))
    assert exact >= CLEARANCE
    assert _dense_clearance(res.curve, on_path) >= CLEARANCE  # samples never undercut the minimum
    assert _dense_clearance(res.curve, on_path) <= exact + 1e-3
    assert float(res.J) >= float(free.J)
    assert float(res.max_curvature) <= KW["kappa_max"]


def test_moving_the_obstacle_does_not_recompile(on_path):
    _plan(on_path)  # warm (compiled by the previous test when run together)
    events = []

    def listen(event, duration, **kwargs):
        if event in ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/backend_compile_duration"):
            events.append(event)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        moved = on_path + np.array([10.0, 0.0])
        res = _plan(moved)
        res.J.block_until_ready()
        seen = list(events)
        jax.jit(lambda x: x + 1.0)(np.float64(2.0))  # the listener is live: a new function traces
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert seen == [], seen
    assert "/jax/core/compile/jaxpr_trace_duration" in events[len(seen):]
    assert bool(res.feasible)
    assert float(O.min_clearance(res.curve, moved[None], [RADIUS])) >= CLEARANCE


def _batch_equals_loop(on_path, n, exact, variant):
    rng = np.random.default_rng(n)
    centers = on_path + rng.uniform(-60.0, 60.0, (n, 2))
    keys = jax.random.split(jax.random.key(1), n)
    batch = phjax.plan(START, GOAL, key=keys, obstacles=O.obstacle(centers[:, None, :], RADIUS),
                       clearance=CLEARANCE, variant=variant, **KW)  # fmt: skip
    assert batch.J.shape == (n,) and batch.eps.shape == (n, 2)
    loop = [_plan(centers[i], key=keys[i], variant=variant) for i in range(n)]
    check = np.testing.assert_array_equal if exact else (lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-12))
    for field in ("eps", "J", "length", "max_curvature", "energy"):
        check(np.asarray(getattr(batch, field)), np.stack([np.asarray(getattr(r, field)) for r in loop]))
    np.testing.assert_array_equal(np.asarray(batch.feasible), [bool(r.feasible) for r in loop])
    np.testing.assert_array_equal(np.asarray(batch.branch), [int(r.branch) for r in loop])
    ok = np.asarray(batch.feasible)
    assert ok.any() and len(np.unique(np.asarray(batch.J))) > n // 2  # each problem sees its own circle
    clear = np.asarray(O.min_clearance(batch.curve, centers[:, None, :], np.full((n, 1), RADIUS)))
    assert np.all(clear[ok] >= CLEARANCE)


@pytest.mark.slow  # two programs to compile (~1 min on 2 cores); the no-recompile test stays default
def test_batch_of_obstacle_positions_is_the_loop(on_path):
    """64 positions for one start and goal in one call: the 64 single calls to rtol 1e-12 (not bit
    for bit: the J differ in the last bits), with
    the paper's EDA (the improved variant's batched linear algebra rounds differently, and its
    local steps carry that to ~3e-8 relative in eps here; as in tests/test_planner.py)."""
    _batch_equals_loop(on_path, 64, exact=False, variant="paper")


@pytest.mark.slow
def test_thousand_obstacle_positions_one_call(on_path):
    """1000 positions in one call against the loop: allclose (rtol 1e-12), as the batch uses the
    rolled curve-measure loops and a single problem the unrolled ones."""
    _batch_equals_loop(on_path, 1000, exact=False, variant="paper")


def _obstacle(center=(100.0, 250.0), radius=30.0, velocity=(0.0, 0.0)):
    return phjax.Obstacle(np.asarray(center, float), np.asarray(radius, float), np.asarray(velocity, float))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(obstacles=_obstacle(center=(1.0, 2.0, 3.0))), "obstacles.center"),
        (dict(obstacles=_obstacle(center=(np.nan, 2.0))), "obstacles.center"),
        (dict(obstacles=_obstacle(center=(np.inf, 2.0))), "obstacles.center"),
        (dict(obstacles=_obstacle(center=[[0.0, 1.0], [2.0, 3.0]], radius=[1.0, 2.0, 3.0])), "obstacles.radius"),
        (dict(obstacles=_obstacle(radius=[1.0, 2.0])), "obstacles.radius"),
        (dict(obstacles=_obstacle(radius=-1.0)), "obstacles.radius"),
        (dict(obstacles=_obstacle(radius=np.nan)), "obstacles.radius"),
        (dict(obstacles=_obstacle(radius=np.inf)), "obstacles.radius"),
        (dict(obstacles=_obstacle(velocity=(1.0, 0.0))), "obstacles.velocity"),
        (dict(obstacles=_obstacle(), clearance=-1.0), "clearance"),
        (dict(obstacles=_obstacle(), clearance=np.inf), "clearance"),
        (dict(obstacles=_obstacle(), clearance=np.nan), "clearance"),
        (dict(obstacles=([[0.0, 0.0]], [1.0])), "obstacles"),
        (dict(obstacles="rock"), "obstacles"),
    ],
)
def test_bad_obstacles_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        phjax.plan(START, GOAL, **KW, **kwargs)
