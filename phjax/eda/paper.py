r"""The improved EDA as the paper states it (Zhang, Yang & Zhou 2014, Sec. 2.3).

One generation (:meth:`PaperEDA.ask`, :meth:`PaperEDA.tell`): the ``max(1, p_e N)`` elites build the interval histogram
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

from phjax.eda._base import Algorithm, Ask, Draws, set_row, take_rows
from phjax.eda._operators import (
    _chaos_substitution,
    _gaussian_perturbation,
    _sample_intervals,
    diversity_threshold,
    elite_mask,
    interval_entropy,
    interval_probabilities,
)
from phjax.eda._problem import Problem, best_index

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
      aux, best_aux: the fitness's auxiliary data of the population and of the best (None when
        the fitness returns none).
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
    aux: object = None
    best_aux: object = None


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

    def tell_init(self, x, f, v, aux, problem: Problem, params) -> State:
        """The evaluated chaotic population and its best."""
        i = best_index(f, v)
        zero = jnp.zeros((), jnp.int32)
        return State(x, f, v, x[i], f[i], v[i], zero, zero, jnp.asarray(self.n_pop, jnp.int32),
                     jnp.zeros((), bool), aux, take_rows(aux, i))  # fmt: skip

    def ask(self, rnd: Draws, state: State, problem: Problem, params) -> Ask:
        """Sec. 2.3, 9b-c: the sampled population (vaccinated with ``P_i``) and, in the same
        fitness call, the perturbed best (eq. 25, not vaccinated)."""
        lower, upper = problem.lower, problem.upper
        x = self._sample(rnd, state, lower, upper, params)
        xp = _gaussian_perturbation(rnd.gauss, state.best_x, params.sigma, lower, upper)
        mask = jnp.concatenate([rnd.vacc < params.P_i, jnp.zeros((self.local, 1), bool)])
        return Ask(jnp.concatenate([x, xp]), mask)

    def tell(self, state: State, x_all, f_all, v_all, aux_all, graded: bool, problem: Problem, params) -> State:
        """Sec. 2.3, 9d: elitism (:meth:`_select`), the best, the stall count."""
        x, xp = x_all[: self.n_pop], x_all[self.n_pop :]
        x, f, v, aux = self._select(state, x, f_all, v_all, xp, aux_all, graded)
        i = best_index(f, v) if graded else jnp.argmin(f)
        best_x, best_f = x[i], f[i]
        improved = best_f < state.best_f
        stall_count = jnp.where(improved, 0, state.stall + 1).astype(jnp.int32)
        gen = state.gen + 1
        best_v = v[i] if graded else state.best_v
        return State(x, f, v, best_x, best_f, best_v, gen, stall_count,
                     state.n_evals + self.n_pop + self.local, self.stopped(gen, stall_count, best_f),
                     aux, take_rows(aux, i))  # fmt: skip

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

    def _select(self, state: State, x, f_all, v_all, xp, aux_all, graded):
        """Elitism: the best so far replaces the worst new individual when nothing new beats it;
        the best perturbation replaces the worst when it beats every other individual."""
        n_pop = self.n_pop
        f, fp = f_all[:n_pop], f_all[n_pop:]
        v = v_all[:n_pop] if graded else state.v  # without grading: zeros throughout
        aux = take_rows(aux_all, slice(0, n_pop))
        worst = jnp.argmax(f)
        keep = state.best_f < jnp.min(f)
        x = jnp.where(keep, x.at[worst].set(state.best_x), x)
        f = jnp.where(keep, f.at[worst].set(state.best_f), f)
        if graded:
            v = jnp.where(keep, v.at[worst].set(state.best_v), v)
        aux = set_row(aux, keep, worst, state.best_aux)
        j = jnp.argmin(fp)
        better = fp[j] < jnp.min(f)
        worst = jnp.argmax(f)
        x = jnp.where(better, x.at[worst].set(xp[j]), x)
        f = jnp.where(better, f.at[worst].set(fp[j]), f)
        if graded:  # the paper's operators rank by f; a grading only picks the best while none is feasible
            v = jnp.where(better, v.at[worst].set(v_all[n_pop + j]), v)
        aux = set_row(aux, better, worst, take_rows(aux_all, n_pop + j))
        return x, f, v, aux
