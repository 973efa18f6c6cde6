"""benchmarks/evosax_cmaes.py: another optimiser's ask/tell loop on a phjax Problem.

evosax is not in the ``test`` extra (it is in ``bench``): without it these tests are skipped.
"""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

from phjax import eda

pytest.importorskip("evosax")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import evosax_cmaes  # noqa: E402


def _toy():
    # minimum 0 at (0.3, 0.3); infeasible (f = inf, graded by v) where x0 + x1 > 1.2
    def fitness(x):
        f = jnp.sum((x - 0.3) ** 2, axis=-1)
        v = jnp.maximum(jnp.sum(x, axis=-1) - 1.2, 0.0)
        return jnp.where(v > 0, jnp.inf, f), v

    return eda.Problem(jnp.zeros(2), jnp.full(2, 2.0), fitness)


def test_cmaes_adapter_runs_a_few_generations_and_improves():
    x, f = jax.jit(lambda k: evosax_cmaes.cmaes_minimize(k, _toy(), 6, 8))(jax.random.key(0))
    assert jnp.isfinite(f) and f < 0.05
    fo, _ = _toy().evaluate(x[None])
    assert float(fo[0]) == float(f)  # the reported best is a point with that fitness


def test_cmaes_adapter_is_vmappable_and_reproducible():
    run = jax.jit(jax.vmap(lambda k: evosax_cmaes.cmaes_minimize(k, _toy(), 4, 3)[1]))
    keys = jax.random.split(jax.random.key(1), 3)
    a, b = run(keys), run(keys)
    assert a.shape == (3,) and bool(jnp.all(a == b))
