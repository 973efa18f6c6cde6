"""Circular obstacles, static and moving, as data in phjax.plan: avoidance, the graded violation,
no recompilation, batches, checks.

All plans share one static configuration (float64, n_pop=6, n_gen=4, one circle, clearance 5 m),
so the obstacle planner compiles once for a single problem and once per batch size, static and
moving obstacles alike (the velocities and the speed are data too); the unconstrained reference is
one more program.  The clearance of a result is checked with the exact
phjax.obstacles.min_clearance (min_flight_clearance for a moving one) and, independently, on 2001
dense samples of phjax.evaluate (phjax.timing.state_at_time in flight time for a moving one).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compile_counter import compiles

import phjax
from phjax import objective as OBJ
from phjax import obstacles as O
from phjax import ph, timing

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
    moved = on_path + np.array([10.0, 0.0])
    res, seen = compiles(lambda: _plan(moved))
    assert seen == [], seen
    assert bool(res.feasible)
    assert float(O.min_clearance(res.curve, moved[None], [RADIUS])) >= CLEARANCE
    assert float(res.clearance) == pytest.approx(float(O.min_clearance(res.curve, moved[None], [RADIUS])), rel=1e-12)


# ---------------------------------------------------------------------------------------------
# the clearance graded in the violation v


@pytest.fixture(scope="module")
def graded_v():
    """``v(eps (n, 2), centers (m, 2)) -> (J, v) (m, n)``: the improved planner's graded fitness
    with one circle at each centre (one compiled call; the centres are data)."""
    p = OBJ.ObjectiveParams(0.008, 40.0, 0.02)

    def one(eps, center):
        obstacles = OBJ.PlanObstacles(center[None], jnp.asarray([RADIUS]), jnp.asarray(CLEARANCE))
        return OBJ.fitness_function(START, GOAL, p, graded=True, obstacles=obstacles)(eps)

    return jax.jit(jax.vmap(one, in_axes=(None, 0)))


def test_obstacle_violation_is_graded_and_falls_as_it_moves_away(free, on_path, graded_v):
    """A candidate within the curvature bound that only an obstacle makes infeasible has v > 0,
    v is the smallest over the branches of the curvature excess plus the clearance shortfall / d
    (independently: phjax.objective.all_branches and phjax.obstacles.min_clearance per branch),
    and v falls strictly as the circle moves off the path, to 0 once it is clear."""
    eps = np.asarray(free.eps)[None]
    normal = np.array([-np.sin(np.pi / 4), np.cos(np.pi / 4)])  # any direction off the path
    steps = np.linspace(0.0, 80.0, 9)
    centers = on_path + steps[:, None] * normal
    J, v = (np.asarray(a)[:, 0] for a in graded_v(eps, centers))
    ev = OBJ.all_branches(np.asarray(START), np.asarray(GOAL), eps[0], OBJ.ObjectiveParams(0.008, 40.0, 0.02))
    d = np.hypot(GOAL[0] - START[0], GOAL[1] - START[1])
    excess = np.maximum(np.asarray(ev.metrics.max_curvature) / 0.02 - 1.0, 0.0)
    ok = np.asarray(ev.metrics.valid) & np.isfinite(np.asarray(ev.raw))
    for i, c in enumerate(centers):
        cl = np.asarray(O.min_clearance(ev.curves, c[None], [RADIUS]))  # (4,) per branch
        feasible = ok & (excess == 0) & (cl >= CLEARANCE)
        want = 0.0 if feasible.any() else np.min(np.where(ok, excess + np.maximum(CLEARANCE - cl, 0.0) / d, np.inf))
        np.testing.assert_allclose(v[i], want, rtol=1e-10, atol=1e-15)
        assert np.isfinite(J[i]) == feasible.any()
    assert v[0] > 0 and not np.isfinite(J[0])  # the circle on the path: infeasible by the obstacle alone
    assert np.all(np.diff(v[v > 0]) < 0) and v[-1] == 0.0 and np.isfinite(J[-1])
    assert np.sum(v > 0) >= 3  # several graded steps before it is clear


@pytest.mark.slow  # two EDA programs over 64 keys (~2 min on 2 cores)
def test_graded_clearance_leads_the_improved_eda_out_of_the_obstacle():
    """A circle of radius 120 m across the free path leaves 5 of 4096 points of a 64 x 64 grid of
    the box feasible.  The improved EDA with 6 x 4 evaluations finds a feasible plan for 40 of 64
    keys with the clearance graded in v, for 4 of 64 without (measured: 0.625 against 0.0625)."""
    from phjax import eda

    start, goal = jnp.asarray(START), jnp.asarray(GOAL)
    p = OBJ.ObjectiveParams(0.008, 40.0, 0.02)
    obs = OBJ.PlanObstacles(jnp.asarray([[185.3, 244.6]]), jnp.asarray([120.0]), jnp.asarray(CLEARANCE))
    algorithm = eda.make("improved", n_pop=6, n_gen=4)
    keys = jax.random.split(jax.random.key(1), 64)

    def share(graded):
        problem = OBJ.planning_problem(start, goal, p, obstacles=obs, graded=graded, projection=True)
        res = jax.jit(jax.vmap(lambda k: eda.minimize(k, problem, algorithm, eda.EDAParams())))(keys)
        return float(np.mean(np.asarray(res.feasible)))

    graded, blind = share(True), share(False)
    assert graded >= 0.5 and blind <= 0.15, (graded, blind)


# ---------------------------------------------------------------------------------------------
# moving obstacles

SPEED = 20.0
VELOCITY = np.array([10.0, 0.0])


@pytest.fixture(scope="module")
def crossing(free, on_path):
    """A circle moving at VELOCITY that is at the free path's midpoint when the UAV (at SPEED) gets
    there; at time 0 it is 10 m/s x the half flight time away."""
    t_mid = float(O._s_at(free.curve, jnp.asarray(0.5))) / SPEED
    return on_path - VELOCITY * t_mid


def _dense_flight_clearance(curve, center, velocity, speed):
    """Clearance on 2001 times of the flight (phjax.timing), the obstacle where it is at each."""
    times = np.linspace(0.0, float(timing.flight_time(curve, speed)), 2001)
    uav = np.asarray(timing.state_at_time(curve, speed, times).xy)
    obs = np.asarray(center) + np.asarray(velocity) * times[:, None]
    return float(np.min(np.linalg.norm(uav - obs, axis=-1)) - RADIUS)


def test_moving_obstacle_is_avoided_in_flight_time(free, crossing):
    obs = O.obstacle(crossing, RADIUS, VELOCITY)
    # the free path meets it in flight, while its position at time 0 is far from the path
    assert float(O.min_flight_clearance(free.curve, obs, SPEED)) < 0
    assert _dense_flight_clearance(free.curve, crossing, VELOCITY, SPEED) < 0
    assert float(O.min_clearance(free.curve, crossing[None], [RADIUS])) > CLEARANCE
    res = phjax.plan(START, GOAL, obstacles=obs, clearance=CLEARANCE, speed=SPEED, **KW)
    assert bool(res.feasible)
    exact = float(O.min_flight_clearance(res.curve, O.obstacle(crossing[None], RADIUS, VELOCITY), SPEED))
    assert exact >= CLEARANCE
    assert float(res.clearance) == pytest.approx(exact, rel=1e-12)
    dense = _dense_flight_clearance(res.curve, crossing, VELOCITY, SPEED)
    assert CLEARANCE <= dense <= exact + 1e-3  # samples never undercut the exact minimum
    assert float(res.max_curvature) <= KW["kappa_max"] and float(res.J) >= float(free.J)


def test_new_velocity_position_or_speed_does_not_recompile(on_path, crossing):
    """Static and moving obstacles are one program: after a static plan (compiled by the tests
    above), a moving obstacle, a new velocity, a new position and a new speed all reuse it."""
    _plan(on_path)
    for center, velocity, speed in ((crossing, VELOCITY, SPEED), (crossing + 5.0, VELOCITY * 1.5, SPEED),
                                    (crossing, -VELOCITY, 35.0)):  # fmt: skip
        obs = O.obstacle(center, RADIUS, velocity)
        res, seen = compiles(lambda o=obs, v=speed: phjax.plan(START, GOAL, obstacles=o, clearance=CLEARANCE,
                                                                speed=v, **KW))  # fmt: skip
        assert seen == [], (velocity, speed, seen)
        want = O.min_flight_clearance(res.curve, O.obstacle(np.asarray(center)[None], RADIUS, velocity), speed)
        assert float(res.clearance) == pytest.approx(float(want), rel=1e-12)


def test_untimed_motion_is_flagged_not_measured():
    """Inside compiled code a moving obstacle without a time model (speed None or inf: what plan
    passes for traced velocities without speed=) has clearance -inf: infeasible, never NaN."""
    c = ph.from_poses(jnp.asarray(START), jnp.asarray(GOAL), 97.3, 98.2)
    far = OBJ.PlanObstacles(jnp.asarray([[1e4, 1e4]]), jnp.asarray([1.0]), jnp.asarray(0.0), jnp.asarray([[1.0, 0.0]]))
    assert np.all(np.asarray(OBJ.obstacle_clearance(c, far)) == -np.inf)
    still = far._replace(velocity=jnp.zeros((1, 2)))
    np.testing.assert_allclose(OBJ.obstacle_clearance(c, still), O.min_clearance(c, far.center, far.radius), rtol=1e-15)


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
        (dict(obstacles=_obstacle(velocity=(1.0, 0.0))), "speed is required with moving obstacles"),
        (dict(obstacles=_obstacle(velocity=(np.nan, 0.0)), speed=20.0), "obstacles.velocity"),
        (dict(obstacles=_obstacle(velocity=(np.inf, 0.0)), speed=20.0), "obstacles.velocity"),
        (dict(obstacles=_obstacle(velocity=(1.0, 2.0, 3.0)), speed=20.0), "obstacles.velocity"),
        (
            dict(obstacles=_obstacle(center=[[0.0, 1.0], [2.0, 3.0]], velocity=np.ones((3, 2))), speed=20.0),
            "obstacles.velocity",
        ),
        (dict(obstacles=_obstacle(velocity=(1.0, 0.0)), speed=0.0), "speed"),
        (dict(obstacles=_obstacle(velocity=(1.0, 0.0)), speed=-3.0), "speed"),
        (dict(obstacles=_obstacle(velocity=(1.0, 0.0)), speed=np.nan), "speed"),
        (dict(obstacles=_obstacle(velocity=(1.0, 0.0)), speed=np.inf), "speed"),
        (dict(speed=20.0), "speed"),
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
