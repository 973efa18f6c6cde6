"""Obstacles as data in phjax.sweep: the clearance field, feasibility including it, obstacle
positions as axes (1024 of them in one compiled chunk, no recompilation for new ones), moving
obstacles, plan sweeps, the [obstacles] table of a sweep config, and the checks.

The geometry sweeps evaluate one fixed (eps0, eps1) on the paper's simulation-1 problem with no
curvature bound, so feasibility is the clearance alone; the reference clearance is
phjax.obstacles.min_clearance (min_flight_clearance for a moving circle) of the selected branch.
"""

import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compile_counter import compiles

import phjax
from phjax import obstacles as O
from phjax import ph
from phjax.commands.sweep import config_to_kwargs

START, GOAL = [0.0, 0.0, math.pi / 6], [200.0, 500.0, 5 * math.pi / 4]
EPS = (97.3, 98.2)
RADIUS, CLEARANCE = 20.0, 5.0
XS, YS = np.linspace(-20.0, 220.0, 32), np.linspace(-20.0, 520.0, 32)


def _sweep(xs, ys, radius=RADIUS, **kw):
    return phjax.sweep(START, GOAL, eps0=EPS[0], eps1=EPS[1], obstacles=O.obstacle((0.0, 0.0), radius),
                       clearance=CLEARANCE, obstacle_x=xs, obstacle_y=ys, chunk_size=1024, **kw)  # fmt: skip


def _curve(result):
    """The swept (selected) branch: the same curve at every obstacle position."""
    branch = np.unique(result["branch"])
    assert branch.size == 1
    return ph.take_branch(ph.from_poses(jnp.asarray(START), jnp.asarray(GOAL), *EPS), jnp.asarray(int(branch[0])))


@pytest.fixture(scope="module")
def grid():
    return _sweep(XS, YS)


def test_thousand_positions_report_clearance_and_feasibility(grid):
    assert grid.axes == ("problem", "obstacle_x", "obstacle_y") and grid.shape == (1, 32, 32)
    centers = np.stack(np.meshgrid(XS, YS, indexing="ij"), axis=-1).reshape(-1, 2)
    want = np.asarray(O.clearance(_curve(grid), centers, RADIUS)).reshape(1, 32, 32)
    np.testing.assert_allclose(grid["clearance"], want, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(grid["feasible"], grid["valid"] & (want >= CLEARANCE))
    assert 0 < grid.summary["n_feasible"] < 1024  # the grid covers the path and the open field
    assert np.all(np.isinf(grid["objective"][~grid["feasible"]]))
    assert np.all(np.isfinite(grid["objective"][grid["feasible"]]))
    # the fields of the obstacle-free sweep are unchanged by the obstacles
    free = phjax.sweep(START, GOAL, eps0=EPS[0], eps1=EPS[1])
    for k in ("length", "max_curvature", "energy", "branch", "valid"):
        assert np.all(grid[k] == free[k][0]), k


def test_new_positions_and_radius_do_not_recompile(grid):
    res, seen = compiles(lambda: _sweep(XS[::-1] + 3.0, YS - 7.0, radius=35.0).data)
    assert seen == [], seen
    centers = np.stack(np.meshgrid(XS[::-1] + 3.0, YS - 7.0, indexing="ij"), axis=-1).reshape(-1, 2)
    want = np.asarray(O.clearance(_curve(grid), centers, 35.0)).reshape(1, 32, 32)
    np.testing.assert_allclose(res["clearance"], want, rtol=1e-12, atol=1e-9)


def test_moving_obstacle_in_flight_time():
    velocity, speed = np.array([-4.0, 6.0]), 25.0
    r = phjax.sweep(START, GOAL, eps0=EPS[0], eps1=EPS[1], obstacles=O.obstacle([[0.0, 0.0], [150.0, 100.0]],
                    [RADIUS, 10.0], [velocity, [0.0, 0.0]]), clearance=CLEARANCE, speed=speed,
                    obstacle_x=XS[::8], obstacle_y=YS[::8])  # fmt: skip
    curve = _curve(r)
    for i, j in np.ndindex(4, 4):
        obs = O.obstacle([[XS[8 * i], YS[8 * j]], [150.0, 100.0]], [RADIUS, 10.0], [velocity, [0.0, 0.0]])
        want = float(O.min_flight_clearance(curve, obs, speed))
        assert float(r["clearance"][0, i, j]) == pytest.approx(want, rel=1e-12, abs=1e-9)
        assert bool(r["feasible"][0, i, j]) == (want >= CLEARANCE)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(obstacle_x=[1.0, 2.0]), "obstacle_x needs obstacles="),
        (dict(clearance=5.0), "clearance needs obstacles="),
        (dict(obstacles=O.obstacle((100.0, 250.0), 20.0, (1.0, 0.0))), "speed is required"),
        (dict(obstacles=O.obstacle((100.0, 250.0), 20.0, (1.0, 0.0)), speed=-1.0), "speed"),
        (dict(obstacles=phjax.Obstacle(np.array([np.nan, 1.0]), np.array(2.0), np.zeros(2))), "obstacles.center"),
        (dict(obstacles=phjax.Obstacle(np.array([1.0, 1.0]), np.array(-2.0), np.zeros(2))), "obstacles.radius"),
        (dict(obstacles=phjax.Obstacle(np.zeros((3, 2)), np.ones(2), np.zeros(2))), "obstacles.radius"),
        (dict(obstacles=O.obstacle(np.zeros((4, 1, 2)), 1.0)), r"obstacles.center must have shape \(K, 2\)"),
        (dict(obstacles=O.obstacle((1.0, 1.0), 1.0), clearance=[1.0, 2.0]), "clearance must be a number"),
        (dict(obstacles=O.obstacle((1.0, 1.0), 1.0), clearance=-1.0), "clearance"),
        (dict(obstacles=O.obstacle(np.zeros((0, 2)), np.zeros(0)), obstacle_y=[1.0]), "obstacle_y moves the first"),
        (dict(obstacles=O.obstacle((1.0, 1.0), 1.0), obstacle_x=[np.nan]), "obstacle_x"),
        (dict(obstacles=(np.zeros(2), 1.0)), "obstacles must be a phjax.Obstacle"),
    ],
)
def test_bad_obstacles_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        phjax.sweep(START, GOAL, eps0=EPS[0], eps1=EPS[1], **kwargs)


def test_3d_sweep_has_no_obstacles():
    with pytest.raises(ValueError, match="planar poses"):
        phjax.sweep([0, 0, 0, 0, 0], [100, 100, 10, 0, 0], eps=0.3, relative=True, obstacles=O.obstacle((1, 1), 1.0))


@pytest.mark.slow  # one vmapped plan program and the single-plan reference (~1 min on 2 cores)
def test_plan_sweep_with_obstacles_equals_planner():
    """Each point of a plan sweep is phjax.plan with that obstacle position and the key
    fold_in(key(seed), index); its clearance field is the plan's."""
    from phjax.sweeps import plan_point

    xs, ys = [60.0, 140.0], [150.0, 300.0]
    kw = dict(n_pop=6, n_gen=4)
    r = phjax.sweep(START, GOAL, point_fn=plan_point(seed=2, **kw), kappa_max=0.02, lambda1=0.008, lambda2=40.0,
                    obstacles=O.obstacle((0.0, 0.0), RADIUS), clearance=CLEARANCE, obstacle_x=xs, obstacle_y=ys,
                    chunk_size=4)  # fmt: skip
    assert r.shape == (1, 2, 2) and "clearance" in r.data
    for flat, (_, i, j) in enumerate(np.ndindex(r.shape)):
        ref = phjax.plan(START, GOAL, 0.02, key=jax.random.fold_in(jax.random.key(2), flat),
                         obstacles=O.obstacle((xs[i], ys[j]), RADIUS), clearance=CLEARANCE, **kw)  # fmt: skip
        at = (0, i, j)
        assert bool(ref.feasible) == bool(r["feasible"][at])
        np.testing.assert_allclose(r["J"][at], ref.J, rtol=1e-10)
        np.testing.assert_allclose(r["clearance"][at], ref.clearance, rtol=1e-8)
        if ref.feasible:
            assert float(r["clearance"][at]) >= CLEARANCE


# ---------------------------------------------------------------------------------------------
# the [obstacles] table of a sweep config


BASE = {"problem": {"start_deg": [0, 0, 30], "goal_deg": [200, 500, 225]}, "grid": {"eps0": 97.3, "eps1": 98.2}}


def test_obstacle_config_to_kwargs():
    kw, _ = config_to_kwargs({**BASE, "grid": {**BASE["grid"], "obstacle_x_range": [0, 200, 5], "obstacle_y": 250.0},
                              "obstacles": {"centers": [[0, 0], [50, 60]], "radius": 20, "clearance": 5.0,
                                            "velocities": [[1, 0], [0, 0]], "speed": 20.0}})  # fmt: skip
    obs = kw["obstacles"]
    np.testing.assert_array_equal(obs.center, [[0, 0], [50, 60]])
    np.testing.assert_array_equal(obs.radius, [20, 20])
    np.testing.assert_array_equal(obs.velocity, [[1, 0], [0, 0]])
    assert kw["clearance"] == 5.0 and kw["speed"] == 20.0 and kw["obstacle_y"] == 250.0
    np.testing.assert_allclose(kw["obstacle_x"], [0, 50, 100, 150, 200])
    kw, _ = config_to_kwargs({**BASE, "obstacles": {"center": [100, 250], "radii": [20.0]}})
    assert kw["obstacles"].center.shape == (1, 2) and kw["clearance"] == 0.0 and "speed" not in kw


@pytest.mark.parametrize(
    "obstacles, grid, match",
    [
        (None, {"obstacle_x": [1.0]}, r"grid.obstacle_x moves the first obstacle: it needs an \[obstacles\] table"),
        ({"radius": 20}, {}, "needs obstacles.center or obstacles.centers"),
        ({"center": [1, 2], "centers": [[1, 2]], "radius": 1}, {}, "either obstacles.center or obstacles.centers"),
        ({"center": [1, 2]}, {}, "needs obstacles.radius or obstacles.radii"),
        ({"center": [1, 2, 3], "radius": 1}, {}, "obstacles.center must have 2 numbers"),
        ({"centers": [[1, 2], [3]], "radius": 1}, {}, r"obstacles.centers\[1\] must have 2 numbers"),
        ({"center": [1, 2], "radius": -1}, {}, "obstacles.radius must be >= 0, got -1"),
        ({"centers": [[1, 2], [3, 4]], "radii": [1, 2, 3]}, {}, r"obstacles.radii must have one entry"),
        ({"center": [1, 2], "radius": 1, "velocity": [1, 0]}, {}, "obstacles.speed .* is required when an obstacle"),
        ({"center": [1, 2], "radius": 1, "speed": 0}, {}, "obstacles.speed must be positive"),
        ({"center": [1, 2], "radius": 1, "clearance": -5}, {}, "obstacles.clearance must be >= 0"),
        ({"center": [1, 2], "radius": 1, "size": 3}, {}, "unknown key 'obstacles.size'"),
    ],
)
def test_bad_obstacle_configs_name_the_key(obstacles, grid, match):
    data = {**BASE, "grid": {**BASE["grid"], **grid}}
    if obstacles is not None:
        data["obstacles"] = obstacles
    with pytest.raises(ValueError, match=match):
        config_to_kwargs(data)


def test_3d_config_has_no_obstacles():
    data = {"problem": {"start": [0, 0, 0, 0, 0], "goal": [100, 100, 10, 0, 0]}, "grid": {"eps": [0.3]},
            "obstacles": {"center": [1, 2], "radius": 1}}  # fmt: skip
    with pytest.raises(ValueError, match=r"\[obstacles\] table holds circles in the plane"):
        config_to_kwargs(data)


def test_the_obstacle_config_parses():
    from phjax.config import read_toml
    from phjax.sweeps import PlanPoint

    kw, _ = config_to_kwargs(read_toml(os.path.join(os.path.dirname(__file__), "..", "configs",
                                                    "sweep_obstacle.toml")))  # fmt: skip
    assert isinstance(kw["point_fn"], PlanPoint) and len(kw["obstacle_x"]) == 9 and len(kw["obstacle_y"]) == 11
    assert kw["obstacles"].center.shape == (1, 2) and kw["clearance"] == 5.0 and "speed" not in kw


@pytest.mark.slow  # the plan sweep of configs/sweep_obstacle.toml (float32, a compile of its own)
def test_cli_obstacle_sweep(tmp_path):
    from phjax.cli import main

    cfg = os.path.join(os.path.dirname(__file__), "..", "configs", "sweep_obstacle.toml")
    assert main(["sweep", cfg, "--out", str(tmp_path), "--no-progress"]) == 0
    z = np.load(tmp_path / "sweep.npz")
    assert z["J"].ndim == 3 and "clearance" in z.files and (tmp_path / "sweep.png").exists()
    feasible = z["feasible"]
    assert feasible.any() and np.all(z["clearance"][feasible] >= 5.0)
