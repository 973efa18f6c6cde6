"""phjax.plan: result consistency, determinism, batch == loop, infeasible problems, bad input, CLI."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import phjax
from phjax import objective as O
from phjax import ph

START = [0.0, 0.0, np.pi / 6]
GOAL = [200.0, 500.0, 5 * np.pi / 4]
SMALL = dict(n_pop=6, n_gen=4)


@pytest.fixture(scope="module")
def sim1():
    return phjax.plan(START, GOAL, 0.02, jax.random.key(0), **SMALL)


def test_result_is_consistent_with_its_eps(sim1):
    r = sim1
    assert bool(r.feasible)
    J, feas, branch, m = jax.jit(O.candidate_fitness)(jnp.asarray(START), jnp.asarray(GOAL), r.eps, O.ObjectiveParams())
    np.testing.assert_allclose(float(r.J), float(J), rtol=1e-12)
    np.testing.assert_allclose(float(r.J), float(r.history_f[-1]), rtol=1e-12)
    # the reported measures belong to the reported curve (exact closed-form length)
    np.testing.assert_allclose(float(ph.arc_length(r.curve)), float(r.length), rtol=1e-12)
    np.testing.assert_allclose(float(r.J), 0.008 * float(r.length) + 40.0 * float(r.energy), rtol=1e-12)
    assert float(r.max_curvature) <= 0.02 and float(m.max_curvature) <= 0.02
    lo, hi = O.eps_bounds(jnp.asarray(START), jnp.asarray(GOAL))
    assert np.all(np.asarray(r.eps) >= np.asarray(lo)) and np.all(np.asarray(r.eps) <= np.asarray(hi))
    # the curve joins the poses
    pts = np.asarray(ph.evaluate(r.curve, jnp.array([0.0, 1.0])))
    np.testing.assert_allclose(pts, [START[:2], GOAL[:2]], atol=1e-9)
    assert r.history_f.shape == (5,) and r.history_x.shape == (5, 6, 2)
    assert np.all(np.diff(np.asarray(r.history_f)) <= 0)


def test_determinism(sim1):
    again = phjax.plan(START, GOAL, 0.02, jax.random.key(0), **SMALL)
    for a, b in zip(jax.tree.leaves(sim1), jax.tree.leaves(again)):
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_plan_under_jit_equals_eager_and_default_key(sim1):
    # the boundary checks run on the host; under jit they see tracers and the same compiled
    # core runs (the default key must not leak out of a trace)
    f = jax.jit(lambda s, g: phjax.plan(s, g, 0.02, **SMALL).J)
    J = f(jnp.asarray(START), jnp.asarray(GOAL))
    np.testing.assert_allclose(float(J), float(sim1.J), rtol=1e-12)  # default key: jax.random.key(0)
    assert float(phjax.plan(START, GOAL, 0.02, **SMALL).J) == float(sim1.J)


@pytest.mark.slow  # compiles a second batch size (~30-100 s on 2 shared cores)
def test_batch_equals_loop_and_kappa_broadcast():
    rng = np.random.default_rng(0)
    n = 3
    start = np.c_[rng.uniform(-50, 50, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    goal = np.c_[rng.uniform(300, 600, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    kmax = np.array([0.01, 0.02, 0.05])
    keys = jax.random.split(jax.random.key(3), n)
    # the paper's EDA: batched and single plans agree to 1e-12 (the improved variant's batched
    # linear algebra rounds differently, 3e-11 relative here: tests/test_eda.py)
    rb = phjax.plan(start, goal, kmax, keys, variant="paper", **SMALL)
    assert rb.eps.shape == (n, 2) and rb.history_x.shape == (n, 5, 6, 2)
    for i in range(n):
        ri = phjax.plan(start[i], goal[i], kmax[i], keys[i], variant="paper", **SMALL)
        np.testing.assert_allclose(np.asarray(rb.history_f[i]), np.asarray(ri.history_f), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(rb.eps[i]), np.asarray(ri.eps), rtol=1e-12)
        assert bool(rb.feasible[i]) == bool(ri.feasible)
    # a curve that violates kappa_max is never reported feasible
    kind = np.asarray(ph.max_curvature(rb.curve))
    feas = np.asarray(rb.feasible)
    assert np.all(kind[feas] <= kmax[feas])
    assert np.all(np.isposinf(np.asarray(rb.J)[~feas]))


def test_infeasible_problem_is_reported_infeasible():
    # a U-turn in 100 m with kappa_max = 0.001 (turn radius 1 km) is impossible
    r = phjax.plan([0.0, 0.0, 0.0], [100.0, 0.0, np.pi], 0.001, jax.random.key(1), **SMALL)
    assert not bool(r.feasible)
    assert np.isposinf(float(r.J))
    assert float(r.max_curvature) > 0.001  # the reported curve shows the violation
    assert not np.isnan(float(r.length))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"kappa_max": 0.0}, "kappa_max"),
        ({"kappa_max": -0.02}, "kappa_max"),
        ({"lam1": -1.0}, "lam1"),
        ({"lam2": -1.0}, "lam2"),
        ({"n_pop": 1}, "n_pop"),
        ({"n_gen": 0}, "n_gen"),
        ({"start": [0.0, np.nan, 0.0]}, "start"),
        ({"goal": [np.inf, 0.0, 0.0]}, "goal"),
        ({"goal": [0.0, 0.0, 1.0]}, "start and goal"),
        ({"start": [0.0, 0.0]}, "start"),
        ({"bounds": (0.5, 0.5)}, "bounds"),
        ({"params": phjax.EDAParams(P_i=2.0)}, "P_i"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    args = {"start": START, "goal": GOAL, "kappa_max": 0.02}
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        phjax.plan(args.pop("start"), args.pop("goal"), **args)


@pytest.mark.slow
def test_float32():
    r = phjax.plan(np.asarray(START, np.float32), np.asarray(GOAL, np.float32), 0.02, jax.random.key(0), **SMALL)
    assert r.eps.dtype == jnp.float32 and bool(r.feasible)
    assert float(r.max_curvature) <= 0.02


def test_cli_plan_writes_json_and_figures(tmp_path):
    from phjax.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        "seed = 1\n[problem]\nstart_deg = [0, 0, 30]\ngoal_deg = [200, 500, 225]\n"
        "kappa_max = 0.02\n[eda]\nn_pop = 6\nn_gen = 4\n"
    )
    assert main(["plan", str(cfg), "--out", str(tmp_path / "o")]) == 0
    rep = json.loads((tmp_path / "o" / "result.json").read_text())
    assert rep["result"]["feasible"] and len(rep["result"]["history_f"]) == 5
    assert rep["result"]["max_curvature"] <= 0.02
    for name in ("fig9_trajectories.png", "fig10_curvature.png", "fig11_fitness.png"):
        assert (tmp_path / "o" / name).stat().st_size > 1000
    bad = tmp_path / "bad.toml"
    bad.write_text("[problem]\nstart = [0, 0, 0]\ngoal = [1, 1, 0]\nkappa_max = -1.0\n")
    assert main(["plan", str(bad), "--out", str(tmp_path / "b")]) == 2
    typo = tmp_path / "typo.toml"
    typo.write_text("[problem]\nstart = [0, 0, 0]\ngoal = [1, 1, 0]\n[eda]\nnpop = 3\n")
    assert main(["plan", str(typo), "--no-figures"]) == 2


def test_embedded_default_is_the_shipped_config():
    from pathlib import Path

    from phjax.commands import plan as cmd

    cfg, source = cmd.load(None)
    assert "embedded" in source
    shipped = Path(__file__).parent.parent / "configs" / "paper_sim1.toml"
    assert cmd.load(str(shipped))[0] == cfg
    np.testing.assert_allclose(cfg["problem"]["goal"], [200.0, 500.0, 5 * np.pi / 4])
    assert cfg["eda"]["n_pop"] == 10 and cfg["eda"]["n_gen"] == 10


def test_host_fast_path_equals_general_path():
    # one problem of plain host values is checked on the host and sent as one vector; a JAX
    # array takes the general path: the same plan, bit for bit, and the same dtypes
    fast = phjax.plan(START, GOAL, 0.02, jax.random.key(4), **SMALL)
    slow = phjax.plan(jnp.asarray(START), jnp.asarray(GOAL), jnp.asarray(0.02), jax.random.key(4), **SMALL)
    for a, b in zip(jax.tree.leaves(fast), jax.tree.leaves(slow)):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert float(fast.objective.kappa_max) == 0.02 and np.array_equal(np.asarray(fast.start), START)
    # NumPy poses, a raw key, integer weights: still the fast path, still the same numbers
    raw = phjax.plan(np.asarray(START), np.asarray(GOAL), 0.02, jax.random.key_data(jax.random.key(4)), **SMALL)
    assert np.array_equal(np.asarray(raw.eps), np.asarray(fast.eps))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"kappa_max": float("inf")}, "kappa_max"),
        ({"lam1": float("nan")}, "lam1"),
        ({"start": (0.0, 0.0, float("nan"))}, "start"),
        ({"goal": np.array([0.0, 0.0, 1.0])}, "start and goal"),
        ({"bounds": (0.0, 0.5)}, "bounds"),
        ({"n_pop": 1}, "n_pop"),
    ],
)
def test_host_fast_path_errors_name_the_field(kwargs, field):
    # a bad plain value leaves the fast path, and the general path names it
    args = {"start": START, "goal": GOAL, "kappa_max": 0.02}
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        phjax.plan(args.pop("start"), args.pop("goal"), **args)
