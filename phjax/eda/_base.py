"""What every EDA algorithm shares: its static configuration, the checks of its parameters and
the one-draw-per-generation random numbers."""

from __future__ import annotations

import dataclasses
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax.eda._operators import _chaotic_sequence
from phjax.eda._problem import Problem, evaluate_with_aux

__all__ = ["Algorithm", "Ask", "Draws", "draw", "check_params", "vaccinated", "take_rows", "set_row"]


def take_rows(tree, idx):
    """Rows ``idx`` of every leaf of a population pytree (e.g. the fitness's ``aux``)."""
    return jax.tree.map(lambda a: a[idx], tree)


def set_row(tree, where, i, value):
    """Every leaf with row ``i`` set to ``value``'s leaf where the scalar ``where`` holds."""
    return jax.tree.map(lambda a, b: jnp.where(where, a.at[i].set(b), a), tree, value)


class Ask(NamedTuple):
    """The candidates one generation evaluates, before the problem's vaccine, and which of them
    the vaccine acts on (one vaccine call and one fitness call per generation)."""

    x: jax.Array  # (n, D)
    vaccinate: jax.Array  # (n, 1) bool


def vaccinated(ask: Ask, problem: Problem):
    """``ask.x`` with the problem's vaccine applied where ``ask.vaccinate`` (Sec. 2.3, 6))."""
    if problem.vaccine is None:
        return ask.x
    return jnp.where(ask.vaccinate, problem.vaccine(ask.x), ask.x)


class Draws(NamedTuple):
    """The random numbers one generation uses (:func:`draw`), drawn before the generation runs."""

    sample: jax.Array  # (2, n_pop, D) uniforms of the interval sampling
    chosen: jax.Array  # (n_pop, 1) uniforms: individual chosen for chaos substitution
    gene: jax.Array  # (n_pop, D) uniforms: gene substituted
    vacc: jax.Array  # (n_pop, 1) uniforms of the vaccination
    gauss: jax.Array  # (n_gauss, D) normals of the local candidates


def normal_from_uniform(u):
    """Standard normals from uniforms in ``[0, 1)`` by the inverse CDF (as ``jax.random.normal``)."""
    lo = jnp.nextafter(jnp.asarray(-1.0, u.dtype), jnp.asarray(0.0, u.dtype))
    return jnp.sqrt(jnp.asarray(2.0, u.dtype)) * jax.scipy.special.erfinv(jnp.maximum(2.0 * u - 1.0, lo))


def draw(key, n_pop: int, d: int, dtype, n_gauss: int) -> Draws:
    """All random numbers of one generation from its ``key``, in ONE draw.

    One ``jax.random.uniform`` call, cut into the fields of :class:`Draws` (the Gaussian ones by
    the inverse normal CDF); :func:`phjax.eda.minimize` draws every generation's numbers in one
    batched call before its loop.  On a CPU each separate draw is a small loop of its own (the
    threefry rounds), so one draw per generation instead of seven is what keeps a single plan cheap.
    """
    sizes = (2 * n_pop * d, n_pop, n_pop * d, n_pop, n_gauss * d)
    u = jax.random.uniform(key, (sum(sizes),), dtype)
    parts = jnp.split(u, np.cumsum(sizes)[:-1])
    return Draws(
        parts[0].reshape(2, n_pop, d),
        parts[1].reshape(n_pop, 1),
        parts[2].reshape(n_pop, d),
        parts[3].reshape(n_pop, 1),
        normal_from_uniform(parts[4]).reshape(n_gauss, d),
    )


_UNIT = ("p_e", "P_a", "p_c", "P_i", "p_u")
_RULES = {
    "A": (lambda a: (a > 0) & (a < 1), "in (0, 1)"),
    "B": (lambda a: a > 0, "> 0"),
    "sigma": (lambda a: (a >= 0) & np.isfinite(a), ">= 0 and finite"),
    "mu": (lambda a: (a > 0) & (a <= 4), "in (0, 4]"),
    "shrink": (lambda a: (a > 0) & (a <= 1), "in (0, 1]"),
}


def check_params(params, fields) -> None:
    """ValueError naming the field for a parameter out of its range (concrete values only)."""
    for name in fields:
        if not hasattr(params, name):
            raise ValueError(f"params must have a field {name!r}, got {type(params).__name__}")
    for name in fields:
        v = getattr(params, name)
        if not V.is_concrete(v):
            continue
        if name in _UNIT:
            if np.any(~((np.asarray(v) >= 0) & (np.asarray(v) <= 1))):
                raise ValueError(f"{name} must be a probability in [0, 1], got {np.asarray(v)}")
        elif name in _RULES:
            ok, why = _RULES[name]
            if not np.all(ok(np.asarray(v, float))):
                raise ValueError(f"{name} must be {why}, got {np.asarray(v)}")


def _is_int(v, lo) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= lo


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """Static configuration of an EDA run (hashable: a jit static argument), built once.

    Subclasses (:class:`phjax.eda.paper.PaperEDA`, :class:`phjax.eda.improved.ImprovedEDA`) add
    their ``tell_init``, ``ask`` and ``tell``; this class composes them into
    ``init(key, problem, params)`` and ``step(key, state, problem, params)``, and
    :func:`phjax.eda.minimize` into one loop with one fitness call.

    Attributes:
      n_pop, n_gen, n_intervals: the population size ``N``, the generations ``G`` and the
        intervals ``n`` of the histogram model (static sizes).
      n_local: local candidates per generation (None: the algorithm's default).
      stall: stop when the best is unchanged for this many generations (``g``); None: never.
    """

    n_pop: int = 10
    n_gen: int = 10
    n_intervals: int = 10
    n_local: int | None = None
    stall: int | None = None

    name: ClassVar[str] = ""
    Params: ClassVar[type] = tuple
    State: ClassVar[type] = tuple

    def __post_init__(self):
        for name, lo in (("n_pop", 2), ("n_gen", 1), ("n_intervals", 2)):
            v = getattr(self, name)
            if not _is_int(v, lo):
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
        if self.stall is not None and not _is_int(self.stall, 1):
            raise ValueError(f"stall must be None or an integer >= 1, got {self.stall!r}")
        if self.n_local is not None and not _is_int(self.n_local, 1):
            raise ValueError(f"n_local must be None or an integer >= 1, got {self.n_local!r}")

    # -- sizes
    @property
    def local(self) -> int:
        """Local candidates evaluated per generation."""
        return int(self.n_local) if self.n_local is not None else self.default_local()

    def default_local(self) -> int:
        raise NotImplementedError

    @property
    def n_gauss(self) -> int:
        """Normals drawn per generation (rows of :attr:`Draws.gauss`)."""
        raise NotImplementedError

    @property
    def evals_per_run(self) -> int:
        """Fitness evaluations of a run that is not stopped early."""
        return self.n_pop + self.n_gen * (self.n_pop + self.local)

    # -- parameters and random numbers
    def default_params(self):
        return self.Params()

    def check_params(self, params) -> None:
        check_params(self.default_params() if params is None else params, self.Params._fields)

    def params_of(self, params, dtype):
        """``params`` (any object with this algorithm's fields, None: defaults) as arrays of ``dtype``."""
        params = self.default_params() if params is None else params
        return self.Params(*(jnp.asarray(getattr(params, f), dtype) for f in self.Params._fields))

    def draw(self, key, d: int, dtype) -> Draws:
        """One generation's random numbers (:func:`draw`)."""
        return draw(key, self.n_pop, d, dtype, self.n_gauss)

    # -- the generation: ask (candidates), the problem (vaccine, fitness), tell (new state)
    @property
    def n_ask(self) -> int:
        """Candidates evaluated per generation."""
        return self.n_pop + self.local

    def init_uniforms(self, key, problem: Problem):
        """The initialisation's one draw: the chaotic seeds and the vaccination uniforms."""
        return jax.random.uniform(key, (problem.dim + self.n_pop,), problem.dtype)

    def ask_init(self, u, problem: Problem, params) -> Ask:
        """The chaotic initial population (eqs 20-21) from :meth:`init_uniforms` ``u``, to be
        vaccinated with ``p_u``."""
        lower, upper, d = problem.lower, problem.upper, problem.dim
        x = lower + (upper - lower) * _chaotic_sequence(u[:d], self.n_pop, params.mu)
        return Ask(x, u[d:, None] < params.p_u)

    def tell_init(self, x, f, v, aux, problem: Problem, params):
        """The first state from the evaluated initial population (``aux``: the fitness's
        auxiliary data, or None)."""
        raise NotImplementedError

    def ask(self, draws: Draws, state, problem: Problem, params) -> Ask:
        """The :attr:`n_ask` candidates of one generation."""
        raise NotImplementedError

    def tell(self, state, x, f, v, aux, graded: bool, problem: Problem, params):
        """The next state from the evaluated candidates ``x (n_ask, D)``, ``f``, ``v``, ``aux``."""
        raise NotImplementedError

    def evaluate(self, ask: Ask, problem: Problem):
        """``(x, f, v, aux, graded)``: the candidates vaccinated and evaluated."""
        x = vaccinated(ask, problem)
        return (x, *evaluate_with_aux(problem.fitness, x))

    def init(self, key, problem: Problem, params=None):
        """The first state: chaotic population, vaccinated with ``p_u``, evaluated."""
        params = self.params_of(params, problem.dtype)
        x, f, v, aux, _ = self.evaluate(self.ask_init(self.init_uniforms(key, problem), problem, params), problem)
        return self.tell_init(x, f, v, aux, problem, params)

    def step_drawn(self, draws: Draws, state, problem: Problem, params):
        """One generation with its random numbers drawn: ask, evaluate, tell."""
        params = self.params_of(params, problem.dtype)
        x, f, v, aux, graded = self.evaluate(self.ask(draws, state, problem, params), problem)
        return self.tell(state, x, f, v, aux, graded, problem, params)

    def step(self, key, state, problem: Problem, params=None):
        """One generation from its ``key``; a state with ``done`` set is returned unchanged."""
        rnd = self.draw(key, problem.dim, problem.dtype)
        new = self.step_drawn(rnd, state, problem, params)
        return jax.tree.map(lambda a, b: jnp.where(state.done, a, b), state, new)

    def stopped(self, gen, stall_count, best_f):
        """The stop criterion: ``G`` generations, or a stall once a feasible best exists (a run
        with no feasible best yet is searching, not stalled)."""
        done = gen >= self.n_gen
        if self.stall is not None:
            done = done | ((stall_count >= self.stall) & jnp.isfinite(best_f))
        return done
