"""Conveniences users of PythonRobotics, pyclothoids or evosax expect: ``seed=`` as an alternative to
``key=`` (and a clear error for ``key=<int>``), results as plain values (``to_dict``, ``jsonable``)
and tables (``to_pandas``), poses in and samples out (``path_samples``), a one-path plot."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import phjax
from phjax import fleet, ph, replanning

START, GOAL = [0.0, 0.0, np.pi / 6], [200.0, 500.0, 5 * np.pi / 4]
OBSTACLE = phjax.Obstacle(jnp.array([150.0, 60.0]), jnp.array(20.0), jnp.array([-30.0, 0.0]))


def _same_key(a, b) -> bool:
    return bool(np.array_equal(jax.random.key_data(a), jax.random.key_data(b)))


class _Stop(Exception):
    """Raised by a stand-in for the first random or compiled step, carrying the key it got."""

    def __init__(self, key):
        self.key = key


def test_plan_seed_is_key_of_that_seed():
    kw = dict(kappa_max=0.02, n_pop=6, n_gen=3)
    a = phjax.plan(START, GOAL, seed=3, **kw)
    b = phjax.plan(START, GOAL, key=jax.random.key(3), **kw)
    c = phjax.plan(START, GOAL, seed=np.int64(4), **kw)
    np.testing.assert_array_equal(np.asarray(a.eps), np.asarray(b.eps))
    np.testing.assert_array_equal(np.asarray(a.history_f), np.asarray(b.history_f))
    assert not np.array_equal(np.asarray(a.history_x), np.asarray(c.history_x))  # the seed is used


def _replan(monkeypatch, **kw):
    def split(key, *args, **kwargs):
        raise _Stop(key)

    monkeypatch.setattr(jax.random, "split", split)
    nominal = ph.take_branch(ph.from_poses(jnp.array(START), jnp.array(GOAL), 97.3, 98.2), 2)
    with pytest.raises(_Stop) as stop:
        replanning.replan(START, GOAL, OBSTACLE, nominal=nominal, **kw)
    return stop.value.key


def _fleet(monkeypatch, **kw):
    def stand_in(start, goal, params, centers, radii, velocities, climb, key, *args, **kwargs):
        raise _Stop(key)

    monkeypatch.setattr(fleet, "_plan", stand_in)
    with pytest.raises(_Stop) as stop:
        phjax.plan_fleet([[0, 0, 0], [0, 50, 0]], [[300, 0, 0], [300, 50, 0]], **kw)
    return stop.value.key


@pytest.mark.parametrize("run", [_replan, _fleet], ids=["replan", "plan_fleet"])
def test_replan_and_fleet_seed_is_key_of_that_seed(run, monkeypatch):
    assert _same_key(run(monkeypatch, seed=5), jax.random.key(5))
    assert _same_key(run(monkeypatch, key=jax.random.key(5)), jax.random.key(5))


CALLS = {
    "plan": lambda **kw: phjax.plan(START, GOAL, **kw),
    "replan": lambda **kw: phjax.replan(START, GOAL, OBSTACLE, **kw),
    "plan_fleet": lambda **kw: phjax.plan_fleet([[0, 0, 0]], [[300, 0, 0]], **kw),
}


@pytest.mark.parametrize("name", sorted(CALLS))
@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(key=0), r"key must be a JAX PRNG key.*jax\.random\.key\(0\).*seed=0"),
        (dict(key=np.int32(7)), r"key must be .*seed=7"),
        (dict(key=jnp.asarray(7)), r"key must be .*seed=7"),
        (dict(key="abc"), r"key must be a JAX PRNG key"),
        (dict(key=jax.random.key(1), seed=1), r"key= or seed=, not both"),
        (dict(seed=1.5), r"seed must be an integer"),
        (dict(seed=True), r"seed must be an integer"),
    ],
)
def test_bad_key_or_seed_is_a_value_error_naming_it(name, kw, match):
    with pytest.raises(ValueError, match=match):
        CALLS[name](**kw)


# ---------------------------------------------------------------------------------------------
# poses in, samples out


PLAN_KW = dict(kappa_max=0.02, n_pop=6, n_gen=3)  # the settings of the seed test: one compile


@pytest.fixture(scope="module")
def planned():
    return phjax.plan(START, GOAL, seed=3, **PLAN_KW)


def _branch_curve(start=START, goal=GOAL, eps=(97.3, 98.2), branch=2):
    return ph.take_branch(ph.from_poses(jnp.asarray(start), jnp.asarray(goal), *eps), branch)


def test_path_samples_from_poses_follow_the_curve():
    n = 2001
    p = phjax.path_samples(START, GOAL, eps=(97.3, 98.2), branch=2, n=n)
    assert isinstance(p, phjax.PathSamples) and all(np.shape(a) == (n,) for a in p)
    c = _branch_curve()
    L = float(ph.arc_length(c))
    np.testing.assert_allclose(p.s, np.linspace(0.0, L, n), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose([p.x[0], p.y[0], p.x[-1], p.y[-1]], [0.0, 0.0, 200.0, 500.0], atol=1e-9)
    assert p.heading[0] == pytest.approx(np.pi / 6) and p.heading[-1] == pytest.approx(5 * np.pi / 4 - 2 * np.pi)
    # independent checks: the polyline's length is L, and d(heading)/ds is the curvature
    assert np.hypot(np.diff(p.x), np.diff(p.y)).sum() == pytest.approx(L, rel=1e-6)
    dtheta = np.gradient(np.unwrap(p.heading), p.s)
    np.testing.assert_allclose(dtheta[5:-5], p.curvature[5:-5], atol=2e-3 * np.abs(p.curvature).max())


def test_path_samples_branch_choice_and_batches():
    energies = np.asarray(ph.bending_energy(ph.from_poses(jnp.asarray(START), jnp.asarray(GOAL), 97.3, 98.2)))
    best = phjax.path_samples(START, GOAL, eps=(97.3, 98.2), branch=int(np.nanargmin(energies)), n=50)
    by_energy = phjax.path_samples(START, GOAL, eps=(97.3, 98.2), n=50)  # default: min energy
    np.testing.assert_array_equal(best.x, by_energy.x)
    starts = np.array([START, [10.0, 0.0, 0.0]])
    batch = phjax.path_samples(starts, GOAL, eps=(97.3, 98.2), branch=1, n=50)
    assert batch.x.shape == (2, 50)
    one = phjax.path_samples(starts[1], GOAL, eps=(97.3, 98.2), branch=1, n=50)
    np.testing.assert_allclose(batch.y[1], one.y, atol=1e-9)
    curve = phjax.path_samples(_branch_curve(), n=50)
    np.testing.assert_array_equal(curve.x, phjax.path_samples(START, GOAL, eps=(97.3, 98.2), branch=2, n=50).x)


def test_path_samples_from_a_plan(planned):
    p = phjax.path_samples(planned, n=64)
    np.testing.assert_array_equal(p.x, phjax.path_samples(planned.curve, n=64).x)
    q = phjax.path_samples(START, GOAL, n=64, seed=3, **PLAN_KW)  # planned on the spot
    np.testing.assert_array_equal(p.y, q.y)
    assert p.s[-1] == pytest.approx(float(planned.length))
    assert np.abs(p.curvature).max() <= float(planned.max_curvature) * (1 + 1e-6)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: phjax.path_samples(START, GOAL, eps=(90.0, 90.0), n=1), "n must be an integer >= 2"),
        (lambda: phjax.path_samples(START, GOAL, eps=(90.0, 90.0), branch=4), "branch must be"),
        (lambda: phjax.path_samples(START, GOAL, eps=(90.0, 90.0), branch="shortest"), "branch must be"),
        (lambda: phjax.path_samples(START, GOAL, eps=(90.0,)), "eps must be"),
        (lambda: phjax.path_samples(START), "goal is required"),
        (lambda: phjax.path_samples(_branch_curve(), GOAL), "alone"),
        (lambda: phjax.path_samples(START, GOAL, eps=(90.0, 90.0), seed=1), "no use with eps"),
    ],
)
def test_path_samples_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ---------------------------------------------------------------------------------------------
# one-path plot


def test_plot_path_draws_the_path_and_the_pose_arrows(planned):
    from matplotlib.figure import Figure
    from matplotlib.quiver import Quiver

    ax = phjax.plot.path(planned, n=80, label="plan")
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)" and ax.get_aspect() == 1.0
    p = phjax.path_samples(planned, n=80)
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), p.x)
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), p.y)
    assert ax.lines[0].get_label() == "plan"
    (q,) = [c for c in ax.collections if isinstance(c, Quiver)]
    np.testing.assert_allclose(np.c_[q.X, q.Y], [START[:2], GOAL[:2]], atol=1e-9)
    np.testing.assert_allclose(np.arctan2(q.V, q.U), np.angle(np.exp(1j * np.array([START[2], GOAL[2]]))))
    ax0 = Figure().add_subplot(1, 1, 1)
    assert phjax.plot.path(_branch_curve(), ax=ax0, poses=False, color="r") is ax0
    assert len(ax0.lines) == 1 and not ax0.collections and ax0.lines[0].get_color() == "r"
    with pytest.raises(ValueError, match="path draws"):
        phjax.plot.path([1, 2, 3])


def _replan_result():
    """A re-plan result assembled by hand (the methods under test do not care how it was made)."""
    starts = jnp.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [200.0, 0.0, 0.0]])
    segments = ph.take_branch(ph.from_poses(starts, starts + jnp.array([100.0, 0.0, 0.0]), 40.0, 40.0),
                              jnp.zeros(3, int))  # fmt: skip
    return replanning.ReplanResult(
        status=jnp.asarray(replanning.AVOIDED), segments=segments, durations=jnp.array([2.0, 2.0, 2.0]),
        detect_time=jnp.asarray(2.0), detect_point=jnp.array([100.0, 0.0]), detect_heading=jnp.asarray(0.0),
        turn_angle=jnp.asarray(0.3), flown_turn=jnp.asarray(0.3), interrupt_point=jnp.array([200.0, 0.0]),
        needed=jnp.asarray(True), cpa_conflict=jnp.asarray(True), path_conflict=jnp.asarray(False),
        feasible=jnp.asarray(True), curvature_continuous=jnp.array([True, False]),
        join_curvature_gap=jnp.array([0.0, 1e-3]), min_clearance=jnp.asarray(5.5),
        max_curvature=jnp.asarray(0.0), eps=jnp.array([[40.0, 41.0], [42.0, 43.0]]),
    )  # fmt: skip


def test_plot_path_of_a_replan_draws_its_segments():
    r = _replan_result()
    ax = phjax.plot.path(r, n=20)
    assert len(ax.lines) == 3 + 1  # three segments and the pose markers
    assert len({line.get_color() for line in ax.lines[:3]}) == 1


# ---------------------------------------------------------------------------------------------
# results as plain values and tables


@pytest.fixture(scope="module")
def fleet_result():
    return phjax.plan_fleet([[0, 0, 0], [0, 50, 0]], [[300, 0, 0], [300, 50, 0]], n_pop=10, n_gen=5)


@pytest.fixture(scope="module")
def sweep_result():
    return phjax.sweep([0.0, 0.0, 0.0], [600.0, 800.0, 2 * np.pi / 3], theta_s=np.radians([0.0, 60.0, 150.0]),
                       eps=np.array([1 / 15, 1 / 5, 2 / 3]), relative=True, kappa_max=0.02)  # fmt: skip


def _round_trip(d):
    import json

    text = json.dumps(phjax.jsonable(d))
    return json.loads(text)


def test_plan_result_to_dict(planned):
    d = planned.to_dict()
    assert set(d) == set(phjax.PlanResult._fields)
    assert isinstance(d["eps"], np.ndarray) and isinstance(d["J"], float) and isinstance(d["feasible"], bool)
    assert d["curve"]["control_points"].shape == (6, 2) and d["curve"]["valid"] is True
    assert set(d["objective"]) == {"lam1", "lam2", "kappa_max"} and d["objective"]["kappa_max"] == 0.02
    back = _round_trip(d)
    assert back["eps"] == np.asarray(planned.eps).tolist() and back["branch"] == int(planned.branch)
    assert back["history_x"] == np.asarray(planned.history_x).tolist()


def test_jsonable_non_finite_and_scalars():
    import json

    d = {"J": np.float32(np.inf), "k": np.int64(3), "a": np.array([1.0, np.nan]), "t": (1, 2)}
    loose = phjax.jsonable(d)
    assert loose["J"] == float("inf") and loose["a"][0] == 1.0 and np.isnan(loose["a"][1]) and loose["t"] == [1, 2]
    assert type(loose["k"]) is int and type(loose["J"]) is float
    assert json.dumps(loose) == '{"J": Infinity, "k": 3, "a": [1.0, NaN], "t": [1, 2]}'
    strict = phjax.jsonable(d, strict=True)
    assert strict == {"J": None, "k": 3, "a": [1.0, None], "t": [1, 2]}
    json.dumps(strict, allow_nan=False)


@pytest.mark.slow  # a fleet and a sweep to compile (~50 s on 2 cores); PlanResult's are default
def test_replan_and_fleet_and_sweep_to_dict(fleet_result, sweep_result):
    r = _replan_result().to_dict()
    assert r["status_text"] == "avoided" and r["segments"]["control_points"].shape == (3, 6, 2)
    assert r["curvature_continuous"].tolist() == [True, False]
    _round_trip(r)
    f = fleet_result.to_dict()
    assert f["mode"] == "free" and set(f["evaluation"]) == set(fleet.FleetEval._fields)
    assert f["curves"]["control_points"].shape == (2, 6, 2) and set(f["params"]) == set(fleet.FleetParams._fields)
    _round_trip(f)
    s = sweep_result.to_dict()
    assert s["axes"] == ["problem", "theta_s", "eps"] and s["shape"] == [1, 3, 3]
    np.testing.assert_array_equal(s["data"]["max_curvature"], sweep_result["max_curvature"])
    assert _round_trip(s)["summary"]["n_points"] == 9



@pytest.mark.slow  # shares the fleet and sweep fixtures above
def test_to_pandas_one_row_per_problem_uav_replan_point(planned, fleet_result, sweep_result, tmp_path):
    pd = pytest.importorskip("pandas")
    df = planned.to_pandas()
    assert len(df) == 1 and df.index.name == "problem"
    row = df.iloc[0]
    assert row["eps0"] == float(planned.eps[0]) and row["J"] == float(planned.J) and row["start_heading"] == START[2]
    assert bool(row["feasible"]) == bool(planned.feasible) and row["kappa_max"] == 0.02
    f = fleet_result.to_pandas()
    assert len(f) == 2 and f.index.name == "uav"
    np.testing.assert_array_equal(f["speed"], np.asarray(fleet_result.speed))
    np.testing.assert_array_equal(f["goal_x"], [300.0, 300.0])
    r = _replan_result().to_pandas()
    assert len(r) == 1 and r["status_text"][0] == "avoided" and r["detect_point_x"][0] == 100.0
    assert r["eps_segment2_eps1"][0] == 43.0 and r["durations_segment1"][0] == 2.0
    assert not bool(r["curvature_continuous_interrupt"][0])
    s = sweep_result.to_pandas()
    csv = pd.read_csv(sweep_result.to_csv(tmp_path / "s.csv"))
    assert list(s.columns) == list(csv.columns) and len(s) == 9
    np.testing.assert_allclose(s.to_numpy(float), csv.to_numpy(float), rtol=1e-12)
    samples = phjax.path_samples(START, GOAL, eps=(97.3, 98.2), n=7).to_pandas()
    assert list(samples.columns) == ["x", "y", "heading", "curvature", "s"] and len(samples) == 7


def test_columns_flatten_batches_and_trailing_axes():
    from phjax import _results

    cols = _results.columns({"a": np.zeros((2, 3)), "p": np.arange(2 * 3 * 2).reshape(2, 3, 2)}, 2, {"p": ("x", "y")})
    assert list(cols) == ["a", "p_x", "p_y"] and cols["p_y"].tolist() == [1, 3, 5, 7, 9, 11]


def test_to_pandas_without_pandas_says_how_to_get_it(planned, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    for result in (planned, _replan_result()):  # every result type shares one helper (phjax/_results.py)
        with pytest.raises(ImportError, match="to_pandas\\(\\) needs pandas.*pip install pandas"):
            result.to_pandas()
