r"""The improved EDA as the paper states it (Zhang, Yang & Zhou 2014, Sec. 2.3).

One generation (:meth:`PaperEDA.step`): the ``max(1, p_e N)`` elites build the interval histogram
(eq. 22), ``N`` individuals are sampled by interval, loci whose interval entropy (eq. 23) is below
``phi(t) = A log(n) exp(-B t / G)`` (eq. 24) get chaos substitution (``P_a``, ``p_c``), the
vaccine acts with ``P_i``, and the best so far is perturbed (eq. 25, ``sigma`` in box widths) in
the same batched fitness call; elitism keeps the best.  The reading of every ambiguous step is in
``docs/eda.md``.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from phjax.eda._base import Algorithm, Draws, initial_population
from phjax.eda._operators import (
    _chaos_substitution,
    _gaussian_perturbation,
    _sample_intervals,
    _vaccinate,
    diversity_threshold,
    elite_mask,
    interval_entropy,
    interval_probabilities,
)
from phjax.eda._problem import Problem, best_index, evaluate_fitness

__all__ = ["Params", "State", "PaperEDA"]


class Params(NamedTuple):
    """Numeric parameters, paper defaults (floats or arrays, so a sweep can ``vmap`` them).

    Attributes:
      p_e: elite fraction (1/3).  A, B: entropy-threshold coefficients (eq. 24; 0.8, 0.8).
      P_a: probability that an individual takes part in chaos substitution (0.6).
      p_c: chaos-substitution probability per low-diversity gene (0.5).
      P_i: vaccination probability per generation (0.5).  p_u: at initialisation (0.6).
      sigma: Gaussian perturbation scale in box widths (eq. 25; 0.1).
      mu: logistic-map control parameter (eq. 20; 3.6).
    """

    p_e: float | jax.Array = 1.0 / 3.0
    A: float | jax.Array = 0.8
    B: float | jax.Array = 0.8
    P_a: float | jax.Array = 0.6
    p_c: float | jax.Array = 0.5
    P_i: float | jax.Array = 0.5
    p_u: float | jax.Array = 0.6
    sigma: float | jax.Array = 0.1
    mu: float | jax.Array = 3.6


class State(NamedTuple):
    """State of one run.

    Attributes:
      x: ``(N, D)`` population.  f, v: ``(N,)`` its fitness and violation (zeros when the
        fitness does not grade).  best_x: ``(D,)``; best_f, best_v: ``()`` the best so far
        (``best_f = inf``: none feasible).  gen: generations run.  stall: generations since
        the best last improved.  n_evals: fitness evaluations spent.  done: stop criterion met.
    """

    x: jax.Array
    f: jax.Array
    v: jax.Array
    best_x: jax.Array
    best_f: jax.Array
    best_v: jax.Array
    gen: jax.Array
    stall: jax.Array
    n_evals: jax.Array
    done: jax.Array


@dataclasses.dataclass(frozen=True)
class PaperEDA(Algorithm):
    """The paper's EDA; ``n_local`` Gaussian perturbations of the best per generation (default 1)."""

    name: ClassVar[str] = "paper"
    Params: ClassVar[type] = Params
    State: ClassVar[type] = State

    def default_local(self) -> int:
        return 1

    @property
    def n_gauss(self) -> int:
        return self.local

    def init(self, key, problem: Problem, params=None) -> State:
        """Chaotic population (eqs 20-21), vaccinated with ``p_u``, evaluated."""
        params = self.params_of(params, problem.dtype)
        x, f, v, i = initial_population(key, problem, params, self.n_pop)
        zero = jnp.zeros((), jnp.int32)
        return State(x, f, v, x[i], f[i], v[i], zero, zero, jnp.asarray(self.n_pop, jnp.int32),
                     jnp.zeros((), bool))  # fmt: skip

    def step_drawn(self, rnd: Draws, state: State, problem: Problem, params) -> State:
        """One generation (Sec. 2.3, 9b-d) with its random numbers drawn."""
        params = self.params_of(params, problem.dtype)
        lower, upper = problem.lower, problem.upper
        x = self._sample(rnd, state, lower, upper, params)
        x = _vaccinate(rnd.vacc, x, problem.vaccine, params.P_i)
        # the perturbed best (eq. 25) is evaluated in the same fitness call as the new population
        xp = _gaussian_perturbation(rnd.gauss, state.best_x, params.sigma, lower, upper)
        f_all, v_all, graded = evaluate_fitness(problem.fitness, jnp.concatenate([x, xp]))
        x, f, v = self._select(state, x, f_all, v_all, xp, graded)
        i = best_index(f, v) if graded else jnp.argmin(f)
        best_x, best_f = x[i], f[i]
        improved = best_f < state.best_f
        stall_count = jnp.where(improved, 0, state.stall + 1).astype(jnp.int32)
        gen = state.gen + 1
        best_v = v[i] if graded else state.best_v
        return State(x, f, v, best_x, best_f, best_v, gen, stall_count,
                     state.n_evals + self.n_pop + self.local, self.stopped(gen, stall_count, best_f))  # fmt: skip

    def _sample(self, rnd: Draws, state: State, lower, upper, params):
        """Elites -> interval model (eq. 22) -> sample; low entropy (eqs 23-24) -> chaos."""
        n_pop, n_int = self.n_pop, self.n_intervals
        t = (state.gen + 1).astype(lower.dtype)
        elite = elite_mask(state.f, params.p_e)
        p = interval_probabilities(state.x, elite, lower, upper, n_int)
        x = _sample_intervals(rnd.sample, p, lower, upper)
        p_new = interval_probabilities(x, jnp.ones((n_pop,), lower.dtype), lower, upper, n_int)
        low = interval_entropy(p_new) < diversity_threshold(t, self.n_gen, n_int, params.A, params.B)
        x, _ = _chaos_substitution(rnd.chosen, rnd.gene, x, low, lower, upper, params.P_a, params.p_c,
                                   params.mu)  # fmt: skip
        return x

    def _select(self, state: State, x, f_all, v_all, xp, graded):
        """Elitism: the best so far replaces the worst new individual when nothing new beats it;
        the best perturbation replaces the worst when it beats every other individual."""
        n_pop = self.n_pop
        f, fp = f_all[:n_pop], f_all[n_pop:]
        v = v_all[:n_pop] if graded else state.v  # without grading: zeros throughout
        worst = jnp.argmax(f)
        keep = state.best_f < jnp.min(f)
        x = jnp.where(keep, x.at[worst].set(state.best_x), x)
        f = jnp.where(keep, f.at[worst].set(state.best_f), f)
        if graded:
            v = jnp.where(keep, v.at[worst].set(state.best_v), v)
        j = jnp.argmin(fp)
        better = fp[j] < jnp.min(f)
        worst = jnp.argmax(f)
        x = jnp.where(better, x.at[worst].set(xp[j]), x)
        f = jnp.where(better, f.at[worst].set(fp[j]), f)
        if graded:  # the paper's operators rank by f; a grading only picks the best while none is feasible
            v = jnp.where(better, v.at[worst].set(v_all[n_pop + j]), v)
        return x, f, v
