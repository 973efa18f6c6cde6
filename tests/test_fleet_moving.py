"""Moving obstacles in phjax.plan_fleet: each UAV's clearance at its own flight time, static
obstacles unchanged bit for bit, the obstacles as data (no recompilation), avoidance, checks, CLI.

Every plan here has the static configuration of tests/test_fleet.py (M = 3 converging UAVs, one
circle, simultaneous mode, the same EDA sizes), so the planner compiled there (or by the fixture
below) serves static and moving obstacles alike; the direct checks share one compiled
evaluate_fleet over a small population.  A moving obstacle's clearance is checked against
phjax.obstacles.min_flight_clearance at each UAV's speed and, independently, on dense flight
samples (tests/test_fleet.py's arc-length table, linear interpolation) against the obstacle's
position c + v tau at the same times.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compile_counter import compiles
from test_fleet import CONVERGE_GOALS, CONVERGE_STARTS, KW, OBSTACLES, dense_positions

from phjax import fleet, timing
from phjax import obstacles as O
from phjax.commands import fleet as fleet_cmd

RADIUS, RS = 25.0, 5.0
#: crosses UAV 0's statically planned path at mid-flight, northbound at 8 m/s; at time 0 it is
#: over 60 m clear of every statically planned path
CROSSING, VELOCITY = np.array([-270.0, -98.0]), np.array([0.0, 8.0])


@pytest.fixture(scope="module")
def planned():
    """The fleet of tests/test_fleet.py around its static circle (the shared compiled planner)."""
    return fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, key=jax.random.PRNGKey(0), **KW)


@pytest.fixture(scope="module")
def population(planned):
    """The planned tangent lengths and 7 random ones ``(8, 3, 2)``."""
    d = np.hypot(*(np.asarray(CONVERGE_GOALS)[:, :2] - np.asarray(CONVERGE_STARTS)[:, :2]).T)
    u = np.random.default_rng(0).uniform(size=(7, 3, 2))
    return np.concatenate([np.asarray(planned.eps)[None], d[:, None] * (1 / 15 + u * (2 / 3 - 1 / 15))])


@pytest.fixture(scope="module")
def program(planned):
    """``(eps (n, 3, 2), centers (1, 2), radii (1,), velocities (1, 2)) -> (FleetEval, static)``
    of the planned fleet's problem at its check resolution, ``static`` the static formula's
    clearance (phjax.obstacles.min_clearance) of the same curves: one compiled program, the
    obstacles data."""
    s, g = jnp.asarray(CONVERGE_STARTS), jnp.asarray(CONVERGE_GOALS)

    def one(e, c, r, v):
        ev = fleet.evaluate_fleet(s, g, e, planned.params, c, r, v, mode="simultaneous", n_samples=KW["n_check"])
        return ev, O.min_clearance(fleet._planar_paths(s, g, e, planned.params)[1], c, r)

    return jax.jit(jax.vmap(one, in_axes=(0, None, None, None)))


@pytest.fixture(scope="module")
def evaluate(program):
    return lambda *args: program(*args)[0]


def _moving(center, velocity=VELOCITY):
    return O.obstacle(np.asarray(center, float)[None], [RADIUS], np.asarray(velocity, float)[None])


def _uav(curves, i):
    return jax.tree.map(lambda a: a[i], curves)


def _dense_flight_clearance(result, center, velocity, n=20001):
    """Per UAV: min over ``n`` times of its flight ``[0, T_i]`` of ``|x_i(tau) - c - v tau| - R``
    (positions from the dense arc-length table of tests/test_fleet.py)."""
    ev = result.evaluation
    out = []
    for i, t_i in enumerate(np.asarray(ev.arrival_time)):
        tau = np.linspace(0.0, t_i, n)
        one = jax.tree.map(lambda a, i=i: a[i : i + 1], result.curves)
        xy = dense_positions(one, np.asarray(ev.speed)[i : i + 1], tau)[0]
        obs = np.asarray(center) + np.asarray(velocity) * tau[:, None]
        out.append(np.min(np.linalg.norm(xy - obs, axis=-1)) - RADIUS)
    return np.asarray(out)


# -------------------------------------------------------------------------------------------------
# static obstacles: unchanged


def test_zero_velocity_is_the_static_clearance_bit_for_bit(planned, population, program):
    """With velocity zero the clearance of every UAV is phjax.obstacles.min_clearance of its path
    (the static formula, no speed in it) bit for bit, though each UAV is measured at its own
    speed (simultaneous mode: three different speeds per candidate)."""
    c, r = (jnp.asarray(a) for a in OBSTACLES)
    ev, static = program(jnp.asarray(population), c, r, jnp.zeros((1, 2)))
    np.testing.assert_array_equal(np.asarray(ev.obstacle_clearance), np.asarray(static))
    assert np.all(np.isfinite(np.asarray(ev.obstacle_clearance)))
    assert bool(ev.feasible[0]) and np.asarray(planned.velocities).tolist() == [[0.0, 0.0]]


# -------------------------------------------------------------------------------------------------
# each UAV at its own flight time


def test_clearance_is_at_each_uavs_own_flight_time(planned, population, evaluate):
    """A circle that crosses UAV 0's path when UAV 0 gets there: the static position is clear,
    the moving one is hit, and each UAV's clearance is min_flight_clearance at its own speed
    (different speeds here: simultaneous arrival), not at a common one."""
    c, r, v = jnp.asarray(CROSSING[None]), jnp.asarray([RADIUS]), jnp.asarray(VELOCITY[None])
    still = evaluate(jnp.asarray(population), c, r, jnp.zeros((1, 2)))
    moving = evaluate(jnp.asarray(population), c, r, v)
    speed = np.asarray(moving.speed[0])
    assert speed.max() - speed.min() > 5.0  # the UAVs fly at different speeds
    assert float(jnp.min(still.obstacle_clearance[0])) > 60.0 and bool(still.feasible[0])
    assert float(moving.obstacle_clearance[0, 0]) < 0.0  # hit in flight
    assert not bool(moving.obstacle_ok[0]) and not bool(moving.feasible[0]) and float(moving.violation[0]) > 0
    assert not np.isfinite(float(moving.fitness[0]))
    obs = _moving(CROSSING)
    for i in range(3):
        want = O.min_flight_clearance(_uav(planned.curves, i), obs, speed[i])
        assert float(moving.obstacle_clearance[0, i]) == pytest.approx(float(want), rel=1e-12, abs=1e-9)
    at_vmax = float(O.min_flight_clearance(_uav(planned.curves, 0), obs, 20.0))
    assert at_vmax - float(moving.obstacle_clearance[0, 0]) > 5.0  # UAV 0 (16.4 m/s) at v_max: another answer
    # the whole population: the moving clearance is the flight clearance of every candidate
    assert np.any(np.asarray(moving.obstacle_clearance) != np.asarray(still.obstacle_clearance))


def test_an_obstacle_on_the_path_that_moves_away_is_no_longer_hit(planned, population, evaluate):
    """The other way round: a circle on UAV 0's path at time 0 (the static one is hit) that moves
    off at 8 m/s before UAV 0 arrives there leaves the fleet feasible."""
    p = np.asarray(timing.state_at_time(_uav(planned.curves, 0), planned.speed[0], 0.5 * planned.arrival_time[0]).xy)
    c, r = jnp.asarray(p[None]), jnp.asarray([RADIUS])
    eps = jnp.asarray(population)  # row 0: the planned fleet
    still, moving = evaluate(eps, c, r, jnp.zeros((1, 2))), evaluate(eps, c, r, jnp.asarray(VELOCITY[None]))
    assert float(still.obstacle_clearance[0, 0]) == pytest.approx(-RADIUS, abs=1e-6) and not bool(still.feasible[0])
    assert float(jnp.min(moving.obstacle_clearance[0])) >= RS and bool(moving.feasible[0])


# -------------------------------------------------------------------------------------------------
# planning around a moving obstacle


@pytest.fixture(scope="module")
def avoided():
    return fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, key=jax.random.PRNGKey(0),
                            **dict(KW, obstacles=_moving(CROSSING)))  # fmt: skip


def test_moving_obstacle_crossing_the_paths_is_avoided(planned, avoided):
    """The statically planned fleet would be hit; the fleet planned around the moving circle keeps
    R_s from it at every instant of every UAV's flight: exactly (min_flight_clearance at the
    UAV's speed) and on 20001 dense flight samples against the circle's position c + v tau."""
    obs = _moving(CROSSING)
    assert float(jnp.min(O.min_flight_clearance(planned.curves, obs, planned.speed))) < 0
    assert float(jnp.min(O.min_clearance(planned.curves, obs.center, obs.radius))) > 60.0  # as if static: clear
    r = avoided
    assert bool(r.feasible) and bool(r.evaluation.obstacle_ok)
    np.testing.assert_array_equal(np.asarray(r.velocities), VELOCITY[None])
    clear = np.asarray(r.evaluation.obstacle_clearance)
    assert np.all(clear >= RS)
    for i in range(3):
        want = float(O.min_flight_clearance(_uav(r.curves, i), obs, r.speed[i]))
        assert clear[i] == pytest.approx(want, rel=1e-12, abs=1e-9)
    dense = _dense_flight_clearance(r, CROSSING, VELOCITY)
    assert np.all(dense >= RS - 1e-6), dense
    assert np.all(dense <= clear + 1e-2), (dense, clear)  # samples never undercut the exact minimum
    assert float(r.min_separation_bound) >= 2 * RS and bool(r.evaluation.timing_ok)


def test_moving_the_obstacle_does_not_recompile(planned):
    """Static -> moving, a new velocity, a new position: the planner compiled for the static
    circle (the fixture) runs them all with no tracing and no compilation."""
    cases = [(CROSSING, VELOCITY), (CROSSING, 1.5 * VELOCITY), (CROSSING + np.array([-40.0, 10.0]), -VELOCITY)]
    obstacles = [_moving(c, v) for c, v in cases]  # built before counting: obstacle() runs array ops
    results, seen = compiles(lambda: [fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, key=jax.random.PRNGKey(0),
                                                       **dict(KW, obstacles=o)) for o in obstacles])  # fmt: skip
    assert seen == [], seen
    for (c, v), res in zip(cases, results, strict=True):
        want = O.min_flight_clearance(res.curves, _moving(c, v), res.speed)
        np.testing.assert_allclose(np.asarray(res.evaluation.obstacle_clearance), np.asarray(want), rtol=1e-12)
    assert len({float(r.cost) for r in results}) == 3  # each plan saw its own obstacle


# -------------------------------------------------------------------------------------------------
# inputs


def test_obstacle_forms_agree_and_bad_velocities_name_the_field():
    """An Obstacle batch, a list of Obstacles and a (centers, radii, velocities) triple give the
    same checked arrays; NaN, infinite or misshapen velocities are refused by name."""
    C, R, Vel = [[-270.0, -98.0], [10.0, 20.0]], [25.0, 3.0], [[0.0, 8.0], [1.0, -2.0]]
    dt = np.float64
    want = [np.asarray(a, dt) for a in (C, R, Vel)]
    for form in (O.obstacle(C, R, Vel), [O.obstacle(c, r, v) for c, r, v in zip(C, R, Vel, strict=True)],
                 (C, R, Vel)):  # fmt: skip
        got = fleet._check_obstacles(form, dt)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(np.asarray(a), b)
    zeros = fleet._check_obstacles((C, R), dt)[2]
    np.testing.assert_array_equal(zeros, np.zeros((2, 2)))
    bad = [
        (
            O.Obstacle(np.asarray(C), np.asarray(R), np.asarray([[np.nan, 0.0], [0.0, 0.0]])),
            r"obstacles\.velocity.*nan",
        ),
        (O.Obstacle(np.asarray(C), np.asarray(R), np.ones((3, 2))), r"obstacles\.velocity must have shape"),
        ([O.Obstacle(np.asarray(C[0]), np.asarray(R[0]), np.asarray([np.inf, 0.0]))], r"obstacles\.velocities.*inf"),
        ([O.Obstacle(np.asarray(C[0]), np.asarray(R[0]), np.ones(3))], r"obstacles\[0\] must be one circle"),
        ((C, R, [[0.0, 1.0]]), r"obstacles\.velocities must have shape \(2, 2\).*\(1, 2\)"),
        ((C, R, [[0.0, np.nan], [0.0, 0.0]]), r"obstacles\.velocities must be finite.*nan"),
    ]
    for obstacles, match in bad:
        with pytest.raises(ValueError, match=match):
            fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, obstacles=obstacles)


def test_3d_fleet_still_refuses_moving_obstacles():
    with pytest.raises(ValueError, match="obstacles must be None for a 3D fleet"):
        fleet.plan_fleet([[0, 0, 0, 0, 0]], [[100, 0, 0, 0, 0]], obstacles=O.obstacle([50.0, 5.0], 1.0, [1.0, 0.0]))


# -------------------------------------------------------------------------------------------------
# command line


def _config(path, obstacles, output="[output]\nn_times = 11\ngif = false\n"):
    path.write_text(f"""
[fleet]
mode = "simultaneous"
kappa_max = 0.02
safety_radius = {RS}
v_min = 10.0
v_max = 20.0
starts = {json.dumps(CONVERGE_STARTS)}
goals = {json.dumps(CONVERGE_GOALS)}
[obstacles]
{obstacles}
[optimizer]
n_pop = {KW["n_pop"]}
n_gen = {KW["n_gen"]}
n_samples = {KW["n_samples"]}
n_check = {KW["n_check"]}
{output}""")
    return path


@pytest.mark.parametrize(
    "table, velocities",
    [
        ("centers = [[-260.0, -40.0]]\nradii = [25.0]", [[0.0, 0.0]]),
        ("center = [-270.0, -98.0]\nradius = 25.0\nvelocity = [0.0, 8.0]", [[0.0, 8.0]]),
        (
            "centers = [[-270.0, -98.0], [0, 0]]\nradius = 25.0\nvelocities = [[0.0, 8.0], [1, 2]]",
            [[0.0, 8.0], [1.0, 2.0]],
        ),
    ],
)
def test_cli_obstacle_table_parses(tmp_path, table, velocities):
    cfg = fleet_cmd.load(_config(tmp_path / "f.toml", table))
    np.testing.assert_array_equal(cfg["obstacles"].velocity, velocities)


@pytest.mark.parametrize(
    "table, match",
    [
        ("centers = [[0, 0]]", r"needs obstacles\.radius or obstacles\.radii"),
        ("radii = [1.0]", r"needs obstacles\.center or obstacles\.centers"),
        ("centers = [[0, 0], [1]]\nradii = [1, 2]", r"obstacles\.centers\[1\] must have 2 numbers"),
        ("centers = [[0, 0]]\nradii = [-1]", r"obstacles\.radii must all be >= 0"),
        (
            "centers = [[0, 0]]\nradii = [1]\nvelocities = [[1, 0], [2, 0]]",
            r"obstacles\.velocities must have one entry per centre \(1\), got 2",
        ),
        ("centers = [[0, 0]]\nradii = [1]\nvelocities = [[nan, 0]]", r"obstacles\.velocities\[0\] must be finite"),
        ("centers = [[0, 0]]\nradii = [1]\nspeed = 20.0", r"unknown key 'obstacles\.speed'"),
        ("centers = [[0, 0]]\nradii = [1]\nclearance = 5.0", r"unknown key 'obstacles\.clearance'"),
    ],
)
def test_cli_bad_obstacle_table_names_the_key(tmp_path, table, match):
    with pytest.raises(ValueError, match=match):
        fleet_cmd.load(_config(tmp_path / "f.toml", table))


def test_cli_plans_around_a_moving_obstacle(tmp_path, avoided):
    """``phjax fleet`` with ``velocity`` in ``[obstacles]``: the planner of the library call (the
    same result), fleet.json records the obstacle and clearances >= R_s."""
    from phjax.cli import main

    cfg = _config(tmp_path / "f.toml", "center = [-270.0, -98.0]\nradius = 25.0\nvelocity = [0.0, 8.0]")
    out = tmp_path / "out"
    assert main(["fleet", str(cfg), "--out", str(out)]) == 0
    data = json.loads((out / "fleet.json").read_text())
    assert data["feasible"] and data["constraints"]["obstacle_ok"]
    assert data["obstacles"] == {"centers": [[-270.0, -98.0]], "radii": [25.0], "velocities": [[0.0, 8.0]]}
    clear = [u["obstacle_clearance_m"] for u in data["uavs"]]
    np.testing.assert_allclose(clear, np.asarray(avoided.evaluation.obstacle_clearance), rtol=1e-12)
    assert min(clear) >= RS and (out / "fleet.png").stat().st_size > 0
