"""Tests of phjax.fleet: certified separation, simultaneous arrival, curvature, infeasibility.

Every plan_fleet call here shares ONE static configuration (M = 3, one obstacle, simultaneous mode,
same sizes), so the planner compiles once; the other checks go through evaluate_fleet directly.
Separation is verified against an independent dense check: positions from a dense table of
(arc length, point) pairs by linear interpolation (not phjax.timing's Newton inverse), at 20001
common times, all pairs.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from phjax import fleet, ph
from phjax.commands import fleet as fleet_cmd

# -------------------------------------------------------------------------------------------------
# independent dense reference


def _curve(c, i):
    return jax.tree.map(lambda a: a[i], c)


def dense_positions(curves, speeds, times):
    """(M, len(times), 2) positions at constant speeds, holding the goal after arrival."""
    tt = np.linspace(0.0, 1.0, 40001)
    out = []
    for i in range(curves.valid.shape[0]):
        ci = _curve(curves, i)
        pts = np.asarray(ph.evaluate(ci, tt))
        s = np.asarray(ph.arc_length_at(ci, tt))
        target = np.minimum(float(speeds[i]) * times, s[-1])
        out.append(np.stack([np.interp(target, s, pts[:, 0]), np.interp(target, s, pts[:, 1])], -1))
    return np.stack(out)


def dense_min_pairwise(curves, speeds, arrival, n=20001):
    times = np.linspace(0.0, float(np.max(arrival)), n)
    xy = dense_positions(curves, speeds, times)
    m = xy.shape[0]
    best = np.inf
    for i in range(m):
        for j in range(i + 1, m):
            best = min(best, float(np.min(np.linalg.norm(xy[i] - xy[j], axis=-1))))
    return best


# -------------------------------------------------------------------------------------------------
# shared problems

CONVERGE_STARTS = [
    [-500.0, 0.0, math.radians(20)],
    [-300.0, -300.0, math.radians(80)],
    [0.0, -600.0, math.radians(110)],
]
r45 = 40.0 / math.sqrt(2.0)
CONVERGE_GOALS = [[-40.0, 0.0, 0.0], [-r45, -r45, math.radians(45)], [0.0, -40.0, math.radians(90)]]
OBSTACLES = ([[-260.0, -40.0]], [25.0])
SIZES = dict(mode="simultaneous", n_pop=16, n_gen=12, n_samples=32, n_check=256)
KW = dict(kappa_max=0.02, safety_radius=5.0, v_min=10.0, v_max=20.0, obstacles=OBSTACLES, **SIZES)


def swap_problem(m=8, rc=100.0, delta_deg=30.0):
    phi = 2 * np.pi * np.arange(m) / m
    dl = math.radians(delta_deg)
    start = np.stack([rc * np.cos(phi), rc * np.sin(phi), phi + np.pi - dl], -1)
    goal = np.stack([-rc * np.cos(phi), -rc * np.sin(phi), phi + np.pi + dl], -1)
    return jnp.asarray(start), jnp.asarray(goal)


NO_OBS = (jnp.zeros((0, 2)), jnp.zeros((0,)))


@pytest.fixture(scope="module")
def planned():
    return fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, key=jax.random.PRNGKey(0), **KW)


# -------------------------------------------------------------------------------------------------
# closest approach


def test_segment_closest_approach_against_dense():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(200, 2)) * 10
    q = rng.normal(size=(200, 2)) * 10
    got = np.asarray(fleet.segment_closest_approach(jnp.asarray(p), jnp.asarray(q)))
    s = np.linspace(0, 1, 100001)[:, None, None]
    dense = np.min(np.linalg.norm(p + s * (q - p), axis=-1), axis=0)
    assert np.all(got <= dense + 1e-12)
    np.testing.assert_allclose(got, dense, atol=1e-6)
    # degenerate segment: a point
    assert (
        float(fleet.segment_closest_approach(jnp.asarray([3.0, 4.0]), jnp.asarray([3.0, 4.0])))
        == 5.0
    )


def test_crossing_straight_paths_exact_cpa():
    """Two straight paths crossing at right angles: the exact miss distance is delta / sqrt(2).

    Linear motion, so the chord CPA is exact even with 8 time steps between samples.
    """
    delta = 6.0
    start = jnp.asarray([[-100.0, 0.0, 0.0], [0.0, -100.0 - delta, math.pi / 2]])
    goal = jnp.asarray([[100.0, 0.0, 0.0], [0.0, 100.0 - delta, math.pi / 2]])
    eps = jnp.full((2, 2), 60.0)
    ev_fn = jax.jit(
        lambda e, rs: fleet.evaluate_fleet(
            start, goal, e, fleet.FleetParams(safety_radius=rs), *NO_OBS, mode="free", n_samples=8
        )
    )
    ev = ev_fn(eps, 2.0)
    exact = delta / math.sqrt(2.0)
    assert float(ev.pair_separation[0]) == pytest.approx(exact, abs=1e-9)
    assert float(ev.pair_separation_bound[0]) == pytest.approx(exact, abs=1e-9)
    assert bool(ev.feasible)  # 2 R_s = 4 < 4.243
    ev = ev_fn(eps, 2.2)  # 2 R_s = 4.4 > 4.243: intrusion between samples -> infeasible
    assert not bool(ev.feasible) and not bool(ev.separation_ok)
    assert float(ev.fitness) >= 1.0


def test_float32_matches_float64():
    """The same crossing fleet in float32 gives the float64 separation to float32 accuracy."""
    start = np.array([[-100.0, 0.0, 0.0], [0.0, -106.0, math.pi / 2]])
    goal = np.array([[100.0, 30.0, 0.3], [0.0, 94.0, math.pi / 2]])
    out = {}
    for dt in (jnp.float32, jnp.float64):
        ev = jax.jit(
            lambda s, g, e: fleet.evaluate_fleet(
                s, g, e, fleet.FleetParams(safety_radius=2.0), jnp.zeros((0, 2), s.dtype),
                jnp.zeros((0,), s.dtype), mode="simultaneous", n_samples=16,
            )
        )(jnp.asarray(start, dt), jnp.asarray(goal, dt), jnp.full((2, 2), 60.0, dt))
        assert ev.pair_separation_bound.dtype == dt
        out[dt] = ev
    a, b = out[jnp.float32], out[jnp.float64]
    np.testing.assert_allclose(
        np.asarray(a.pair_separation_bound, np.float64), np.asarray(b.pair_separation_bound),
        rtol=1e-4,
    )
    np.testing.assert_allclose(
        np.asarray(a.arrival_time, np.float64), np.asarray(b.arrival_time), rtol=1e-5
    )
    assert bool(a.feasible) == bool(b.feasible)


# -------------------------------------------------------------------------------------------------
# certified separation never overstates safety (swap through a common centre, random eps)


@pytest.fixture(scope="module")
def swap_population():
    start, goal = swap_problem()
    d = 200.0
    key = jax.random.PRNGKey(3)
    eps = jax.random.uniform(key, (12, 8, 2), minval=d / 15, maxval=2 * d / 3)
    eps = eps.at[0].set(d / 3)  # the symmetric (safe) fleet
    params = fleet.FleetParams(safety_radius=10.0)
    ev = jax.jit(
        jax.vmap(
            lambda e: fleet.evaluate_fleet(
                start, goal, e, params, *NO_OBS, mode="free", n_samples=64
            )
        )
    )(eps)
    return start, goal, eps, ev


def test_certified_bound_is_a_lower_bound(swap_population):
    start, goal, eps, ev = swap_population
    n_feasible = n_unsafe = 0
    for k in range(eps.shape[0]):
        curves = ph.take_branch(
            ph.from_poses(start, goal, eps[k, :, 0], eps[k, :, 1]), ev.branch[k]
        )
        dense = dense_min_pairwise(curves, np.asarray(ev.speed[k]), np.asarray(ev.arrival_time[k]))
        bound = float(jnp.min(ev.pair_separation_bound[k]))
        sampled = float(jnp.min(ev.pair_separation[k]))
        assert dense >= bound - 1e-6, (k, dense, bound)
        assert abs(dense - sampled) < 0.05, (k, dense, sampled)  # chord error ~0.03 m here
        if bool(ev.feasible[k]):
            n_feasible += 1
            assert dense >= 20.0  # 2 R_s
        if dense < 20.0:
            n_unsafe += 1
            assert not bool(ev.feasible[k]) and float(ev.fitness[k]) >= 1.0
    assert n_feasible >= 1 and n_unsafe >= 1  # the sample exercises both outcomes
    # every unsafe fleet ranks below every safe one
    f = np.asarray(ev.fitness)
    ok = np.asarray(ev.feasible)
    assert f[ok].max() < f[~ok].min()


def test_free_mode_timing(swap_population):
    _, _, _, ev = swap_population
    np.testing.assert_allclose(np.asarray(ev.speed), 20.0)
    np.testing.assert_allclose(
        np.asarray(ev.arrival_time), np.asarray(ev.length) / 20.0, rtol=1e-12
    )


# -------------------------------------------------------------------------------------------------
# planned fleet (one compile)


def test_planned_fleet_is_separated(planned):
    r = planned
    assert bool(r.feasible)
    ev = r.evaluation
    dense = dense_min_pairwise(r.curves, np.asarray(ev.speed), np.asarray(ev.arrival_time))
    assert dense >= 2 * 5.0
    assert dense >= float(r.min_separation_bound) - 1e-6
    assert float(r.min_separation_bound) >= 10.0


def test_simultaneous_arrival_and_speed_bounds(planned):
    ev = planned.evaluation
    arr = np.asarray(ev.arrival_time)
    assert arr.max() / arr.min() - 1.0 < 0.01
    # independent: T = S_i / V_i from the exact arc length
    lengths = np.asarray(ph.arc_length(planned.curves))
    np.testing.assert_allclose(lengths / np.asarray(ev.speed), arr, rtol=1e-9)
    assert np.all(np.asarray(ev.speed) >= 10.0 - 1e-9) and np.all(
        np.asarray(ev.speed) <= 20.0 + 1e-9
    )
    assert bool(ev.timing_ok)


def test_planned_curvature_and_obstacle(planned):
    t = np.linspace(0.0, 1.0, 20001)
    kappa = np.abs(np.asarray(ph.curvature(planned.curves, t)))
    assert kappa.max() <= 0.02 * (1 + 1e-9)
    # obstacle: dense distance from the centre minus radius >= R_s
    pts = np.asarray(ph.evaluate(planned.curves, t))
    clear = np.linalg.norm(pts - np.array([-260.0, -40.0]), axis=-1).min() - 25.0
    assert clear >= 5.0
    np.testing.assert_allclose(
        np.min(np.asarray(planned.evaluation.obstacle_clearance)), clear, atol=1e-3
    )


def test_cost_is_sum_of_J(planned):
    ev = planned.evaluation
    m = jax.jit(ph.metrics)(planned.curves)
    J = 0.008 * np.asarray(m.length) + 40.0 * np.asarray(m.energy)
    np.testing.assert_allclose(np.asarray(ev.J), J, rtol=1e-9)
    assert float(planned.cost) == pytest.approx(J.sum(), rel=1e-9)


def test_unseparable_fleet_is_reported_infeasible():
    """Two UAVs start 4 m apart with R_s = 5: no tangent lengths can separate them."""
    starts = [list(s) for s in CONVERGE_STARTS]
    starts[1] = [-500.0, 4.0, math.radians(20)]
    goals = [list(g) for g in CONVERGE_GOALS]
    r = fleet.plan_fleet(starts, goals, key=jax.random.PRNGKey(1), **KW)
    assert not bool(r.feasible)
    assert not bool(r.evaluation.separation_ok)
    assert float(r.min_separation_bound) < 10.0
    assert sorted(np.asarray(r.closest_pair).tolist()) == [0, 1]
    ev = r.evaluation
    assert dense_min_pairwise(r.curves, np.asarray(ev.speed), np.asarray(ev.arrival_time)) < 10.0


def test_unmatchable_arrival_is_reported_infeasible():
    """v_min = v_max forces equal path lengths, which no tangent lengths reach exactly here."""
    kw = dict(KW, v_min=20.0, v_max=20.0)
    r = fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, key=jax.random.PRNGKey(2), **kw)
    assert not bool(r.feasible)
    assert not bool(r.evaluation.timing_ok)


# -------------------------------------------------------------------------------------------------
# bad inputs


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mode="together"), "mode"),
        (dict(kappa_max=0.0), "kappa_max"),
        (dict(safety_radius=-1.0), "safety_radius"),
        (dict(v_min=30.0), "v_min"),
        (dict(v_min=-1.0), "v_min"),
        (dict(lam1=float("nan")), "lam1"),
        (dict(n_pop=0), "n_pop"),
        (dict(obstacles=([[0.0, 0.0]], [1.0, 2.0])), "obstacles.radii"),
        (dict(obstacles=([[0.0, 0.0, 1.0]], [1.0])), "obstacles.centers"),
        (dict(obstacles="rock"), "obstacles"),
        (dict(variant="fast"), "variant"),
    ],
)
def test_bad_inputs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, **kwargs)


def test_bad_poses():
    with pytest.raises(ValueError, match="starts and goals"):
        fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS[:2])
    with pytest.raises(ValueError, match="starts"):
        fleet.plan_fleet([[0.0, 0.0]], [[1.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="must differ"):
        fleet.plan_fleet([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="goals"):
        fleet.plan_fleet([[0.0, 0.0, 0.0]], [[np.inf, 0.0, 1.0]])


def test_batch_obstacle_same_as_pair(planned):
    """One Obstacle holding K circles (center (K, 2), radius (K,)) plans as the (centers, radii)
    pair does: the same static configuration (no new compile) and the same result bit for bit."""
    from phjax.obstacles import Obstacle, obstacle

    kw = dict(KW, obstacles=obstacle(*OBSTACLES))
    res = fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, key=jax.random.PRNGKey(0), **kw)
    np.testing.assert_array_equal(np.asarray(res.eps), np.asarray(planned.eps))
    assert bool(res.feasible) == bool(planned.feasible)
    with pytest.raises(ValueError, match="obstacles.center"):
        fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, obstacles=obstacle(np.zeros((2, 1, 2)), 1.0))
    with pytest.raises(ValueError, match="obstacles.velocity"):
        bad = Obstacle(np.zeros((1, 2)), np.full(1, 5.0), np.array([[np.nan, 0.0]]))  # moving is fine, NaN is not
        fleet.plan_fleet(CONVERGE_STARTS, CONVERGE_GOALS, obstacles=bad)


# -------------------------------------------------------------------------------------------------
# command line (same static sizes as the planner fixture, so no new compile)


def _write_config(path, extra=""):
    s = CONVERGE_STARTS
    g = CONVERGE_GOALS
    path.write_text(f"""
[fleet]
mode = "simultaneous"
kappa_max = 0.02
safety_radius = 5.0
v_min = 10.0
v_max = 20.0
starts = {json.dumps(s)}
goals = {json.dumps(g)}
[obstacles]
centers = [[-260.0, -40.0]]
radii = [25.0]
[optimizer]
n_pop = 16
n_gen = 12
n_samples = 32
n_check = 256
[output]
n_times = 11
frames = 5
{extra}
""")


def test_cli_writes_outputs(tmp_path, planned):
    from phjax.cli import main

    cfg = tmp_path / "f.toml"
    _write_config(cfg)
    out = tmp_path / "out"
    assert main(["fleet", str(cfg), "--out", str(out)]) == 0
    data = json.loads((out / "fleet.json").read_text())
    assert data["feasible"] and data["n_uavs"] == 3
    assert (out / "fleet.png").stat().st_size > 0
    assert 0 < (out / "fleet.gif").stat().st_size < 2_000_000
    assert data["min_separation_bound_m"] >= 10.0
    arr = [u["arrival_time_s"] for u in data["uavs"]]
    assert max(arr) / min(arr) - 1 < 0.01
    u = data["uavs"][0]
    assert len(u["samples"]["t_s"]) == 11 and u["samples"]["t_s"][-1] == pytest.approx(arr[0])
    # samples end at the goal
    assert u["samples"]["x_m"][-1] == pytest.approx(-40.0, abs=1e-6)


def test_cli_config_errors(tmp_path, capsys):
    from phjax.cli import main

    cfg = tmp_path / "bad.toml"
    _write_config(cfg, "[extra]\nfoo = 1\n")
    assert main(["fleet", str(cfg), "--out", str(tmp_path)]) == 2
    assert "extra" in capsys.readouterr().err
    cfg.write_text("[fleet]\nstarts = [[0, 0, 0]]\ngoals = [[1, 1, 0], [2, 2, 0]]\n")
    with pytest.raises(ValueError, match="same number"):
        fleet_cmd.load(cfg)
    cfg.write_text('[fleet]\nmode = "x"\nstarts = [[0, 0, 0]]\ngoals = [[1, 1, 0]]\n')
    with pytest.raises(ValueError, match="fleet.mode"):
        fleet_cmd.load(cfg)


def test_shipped_configs_load():
    for name in ("fleet_converge3", "fleet_swap8"):
        cfg = fleet_cmd.load(f"configs/{name}.toml")
        assert len(cfg["fleet"]["starts"]) == {"fleet_converge3": 3, "fleet_swap8": 8}[name]
