"""The one loop every EDA algorithm runs in: the initialisation and ``n_gen`` generations over PRNG
keys, in one ``lax.scan`` (or a ``while_loop`` with a stall stop) inside one compiled call, each
iteration an ask, one vaccine and fitness call, and a tell."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from phjax.eda._base import Algorithm, Ask, take_rows
from phjax.eda._problem import Problem, check_problem, evaluate_with_aux
from phjax.eda.improved import ImprovedEDA
from phjax.eda.paper import PaperEDA

__all__ = ["EDAResult", "ALGORITHMS", "VARIANTS", "DEFAULT_VARIANT", "make", "minimize", "evals_per_run"]

#: The algorithms by name.
ALGORITHMS: dict[str, type[Algorithm]] = {"paper": PaperEDA, "improved": ImprovedEDA}
VARIANTS = tuple(ALGORITHMS)
#: The variant that measures best (``docs/eda.md``): the default of every planner.
DEFAULT_VARIANT = "improved"


class EDAResult(NamedTuple):
    """Result of :func:`minimize`.

    Attributes:
      x: ``(D,)`` best individual.  f: ``()`` its fitness.
      history_f: ``(n_gen + 1,)`` best fitness after initialisation and after each generation.
      history_x: ``(n_gen + 1, n_pop, D)`` population after initialisation and each generation.
      n_evals: ``()`` fitness evaluations spent.  feasible: ``()`` ``f`` is finite.
      n_gen: ``()`` generations actually run (fewer than ``n_gen`` after a stall stop; the
        history then repeats the final state).
      aux: the fitness's auxiliary data of ``x`` as evaluated (None when it returns none).
    """

    x: jax.Array
    f: jax.Array
    history_f: jax.Array
    history_x: jax.Array
    n_evals: jax.Array
    feasible: jax.Array
    n_gen: jax.Array
    aux: object = None


def make(variant: str = DEFAULT_VARIANT, **config) -> Algorithm:
    """The algorithm named ``variant`` (``"paper"`` or ``"improved"``) with its static ``config``
    (``n_pop``, ``n_gen``, ``n_intervals``, ``n_local``, ``stall``).

    Example:
      >>> make("paper", n_pop=10, n_gen=10).evals_per_run
      120
    """
    if variant not in ALGORITHMS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    return ALGORITHMS[variant](**config)


def evals_per_run(n_pop: int, n_gen: int, variant: str = DEFAULT_VARIANT, n_local: int | None = None) -> int:
    """Fitness evaluations of a run that is not stopped early."""
    return make(variant, n_pop=n_pop, n_gen=n_gen, n_local=n_local).evals_per_run


def minimize(key, problem: Problem, algorithm: Algorithm | None = None, params=None, *,
             predraw: bool = True) -> EDAResult:  # fmt: skip
    """Minimise ``problem`` with ``algorithm`` (default ``make()``, the improved variant).

    The run is the initialisation (key ``split(key, n_gen + 1)[0]``) and one generation for each
    of the other ``n_gen`` keys, the same as ``algorithm.init`` followed by ``algorithm.step``,
    in one ``lax.scan`` whose body asks, evaluates and tells (the problem's vaccine and fitness
    appear once in the compiled program); it is traceable, so ``jit`` makes it one compiled call
    and ``vmap`` over problems, keys or ``params`` works.  The same key gives the same result bit
    for bit.

    Args:
      key: PRNG key.
      problem: :class:`phjax.eda.Problem`.
      algorithm: :class:`phjax.eda.paper.PaperEDA` or :class:`phjax.eda.improved.ImprovedEDA`
        (static sizes and the stall stop; :func:`make`).
      params: the algorithm's numeric parameters (``algorithm.Params``; None: defaults).
      predraw: draw every generation's random numbers before the loop (best for a few
        problems, where each draw's fixed cost counts) or inside each generation (best for large
        ``vmap`` batches).  The same numbers either way, so the same result bit for bit.

    Returns:
      :class:`EDAResult`.

    Example:
      >>> import jax, jax.numpy as jnp
      >>> p = Problem(jnp.zeros(2), jnp.ones(2), lambda x: jnp.sum((x - 0.3) ** 2, axis=-1))
      >>> r = minimize(jax.random.key(0), p, make("paper", n_gen=20))
      >>> bool(r.f < 1e-2)
      True
    """
    algorithm = make() if algorithm is None else algorithm
    if not isinstance(algorithm, Algorithm):
        raise ValueError(f"algorithm must be an eda algorithm (eda.make(...)), got {algorithm!r}")
    problem = check_problem(problem)
    algorithm.check_params(params)
    # one jit of the fitness: _empty_state's shapes and the loop body's call at the same shapes
    # share one trace of it (JAX's trace cache), the costliest part of tracing a run
    problem = problem.replace(fitness=jax.jit(problem.fitness))
    n_gen = algorithm.n_gen
    keys = jax.random.split(key, n_gen + 1)  # initialisation, then one key per generation
    generation = _generation(algorithm, problem, algorithm.params_of(params, problem.dtype), keys[0], predraw)
    if predraw:  # every generation's numbers in one batched draw; slot 0 (the initialisation) unused
        rnd = jax.vmap(lambda k: algorithm.draw(k, problem.dim, problem.dtype))(keys[1:])
        rnd = jax.tree.map(lambda a: jnp.concatenate([jnp.zeros_like(a[:1]), a]), rnd)
    else:
        rnd = keys
    state = _empty_state(algorithm, problem, params)
    steps = jnp.arange(n_gen + 1, dtype=jnp.int32)
    if algorithm.stall is None:  # exactly n_gen generations after the initialisation

        def body(s, ir):
            s = generation(ir[0], s, ir[1])
            return s, (s.best_f, s.x)

        final, (hist_f, hist_x) = jax.lax.scan(body, state, (steps, rnd))
    else:
        final, hist_f, hist_x = _run_until_stall(generation, state, rnd, n_gen)
    return EDAResult(final.best_x, final.best_f, hist_f, hist_x, final.n_evals, jnp.isfinite(final.best_f),
                     final.gen, final.best_aux)  # fmt: skip


def _generation(algorithm: Algorithm, problem: Problem, params, init_key, predraw: bool):
    """``(i, state, r) -> state``: the initialisation at ``i = 0``, else one generation with its
    predrawn numbers or key ``r``.  Both ask their candidates (a ``lax.cond``), then ONE vaccine
    and ONE fitness call serve both, so the problem's functions are compiled once per run; the
    initialisation's ``n_pop`` candidates are padded to the generation's ``n_ask`` (the padding
    is evaluated and dropped)."""
    u0 = algorithm.init_uniforms(init_key, problem)
    n_pop, pad = algorithm.n_pop, algorithm.n_ask - algorithm.n_pop

    def ask_init():
        a = algorithm.ask_init(u0, problem, params)
        x = jnp.concatenate([a.x, jnp.broadcast_to(a.x[:1], (pad, problem.dim))])
        return Ask(x, jnp.concatenate([a.vaccinate, jnp.zeros((pad, 1), bool)]))

    def generation(i, s, r):
        def ask_step():
            rnd = r if predraw else algorithm.draw(r, problem.dim, problem.dtype)
            return algorithm.ask(rnd, s, problem, params)

        x, f, v, aux, graded = algorithm.evaluate(jax.lax.cond(i == 0, ask_init, ask_step), problem)
        return jax.lax.cond(
            i == 0,
            lambda: algorithm.tell_init(*_initial_rows(n_pop, x, f, v, aux), problem, params),
            lambda: algorithm.tell(s, x, f, v, aux, graded, problem, params),
        )

    return generation


def _empty_state(algorithm: Algorithm, problem: Problem, params):
    """A state of the right structure (zeros) that the initialisation replaces: the loop's
    carry before generation 0.  The fitness is called at the generation's size ``n_ask``, as in
    the loop, so that a jitted fitness is traced once for both."""
    p = algorithm.params_of(params, problem.dtype)
    x = jax.ShapeDtypeStruct((algorithm.n_ask, problem.dim), problem.dtype)
    n_pop = algorithm.n_pop

    def first(x):
        f, v, aux, _ = evaluate_with_aux(problem.fitness, x)
        return algorithm.tell_init(*_initial_rows(n_pop, x, f, v, aux), problem, p)

    return jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(first, x))


def _initial_rows(n_pop: int, x, f, v, aux):
    """The initial population among a generation-sized evaluation (the rest is padding)."""
    return x[:n_pop], f[:n_pop], v[:n_pop], take_rows(aux, slice(0, n_pop))


def _run_until_stall(generation, state, rnd, n_gen: int):
    """A stall stop ends the loop (a ``while_loop``; under ``vmap`` it runs until every run
    stopped, a stopped run's state held); the history after the stop repeats the final state."""

    def cond(c):
        return (c[1] <= n_gen) & ~c[0].done

    def body(c):
        s, i, hf, hx = c
        s = generation(i, s, jax.tree.map(lambda a: a[i], rnd))
        return s, i + 1, hf.at[i].set(s.best_f), hx.at[i].set(s.x)

    hf0 = jnp.zeros((n_gen + 1,), state.best_f.dtype)
    hx0 = jnp.zeros((n_gen + 1,) + state.x.shape, state.x.dtype)
    final, n_run, hist_f, hist_x = jax.lax.while_loop(cond, body, (state, jnp.zeros((), jnp.int32), hf0, hx0))
    ran = jnp.arange(n_gen + 1, dtype=jnp.int32) < n_run
    hist_f = jnp.where(ran, hist_f, final.best_f)
    hist_x = jnp.where(ran[:, None, None], hist_x, final.x)
    return final, hist_f, hist_x
