"""Conveniences at the entry points: ``seed=`` as an alternative to ``key=`` (and a clear error for
``key=<int>``)."""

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
    def stand_in(start, goal, params, centers, radii, key, *args, **kwargs):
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
