r"""The improved variant: the paper's EDA with a local model (phjax's default optimiser).

It keeps the paper's operators (chaotic initialisation, the interval histogram of the elites with
entropy-driven chaos substitution, vaccination, elitism) and adds a local model, because the
planner's search is low-dimensional, smooth inside a branch and usually has its optimum on the
curvature constraint, where a fixed ``sigma = 0.1`` perturbation cannot refine it.  One generation
evaluates, in one batched fitness call:

1. ``n_pop`` individuals of the interval model (eq. 22) on the elites' bounding box widened by one
   interval (:func:`~phjax.eda.model_box`; uniform on the box while nothing feasible is known),
   then chaos substitution (eqs 23-24) and vaccination with ``P_i``;
2. ``n_local - 2`` mirrored samples of a Gaussian model around the best (eq. 25 with an elite
   shape stretched along the best's last step, :func:`~phjax.eda.elite_shape`,
   :func:`~phjax.eda.rank_one_update`), its step size following the one-fifth success rule;
3. one trust-region step on a quadratic surrogate of the archive (:func:`~phjax.eda.surrogate_step`),
   backtracking to the midpoint after an infeasible one;
4. one pattern move ``x_b + 2 p`` (Hooke-Jeeves).

A :class:`~phjax.eda.Projection` moves steps 3-4 onto the constraints they violate and proposes
the vertex where they all bind.  Selection is elitist ``(mu + lambda)``; with a graded fitness
``(f, v)`` it follows Deb's feasibility rules (feasible by ``f``, then infeasible by ``v``).
``docs/eda.md`` has the derivation, the constants' provenance and the benchmark against CMA-ES,
differential evolution, grid and random search.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from phjax.eda._base import Algorithm, Ask, Draws, take_rows
from phjax.eda._local_model import (
    _gaussian_model_sample,
    archive_size,
    elite_shape,
    model_box,
    rank_one_update,
    success_rule,
    surrogate_step,
)
from phjax.eda._operators import (
    _chaos_substitution,
    _sample_intervals,
    diversity_threshold,
    elite_mask,
    interval_entropy,
    interval_probabilities,
)
from phjax.eda._problem import Problem, best_index

__all__ = ["Params", "State", "ImprovedEDA"]

SURROGATE_RADIUS = 2.0  # trust-region radius of the surrogate step / the model's step size
PATTERN = 2.0  # pattern move: x_b + PATTERN * path
RANK_ONE = 0.5  # weight of the path direction in the model's shape
RIDGE = 0.2  # weight of the identity in the model's shape
BACKTRACK = 0.5  # after an infeasible surrogate step: x_b + BACKTRACK * (step - x_b) next


class Params(NamedTuple):
    """Numeric parameters (floats or arrays, so a sweep can ``vmap`` them): the paper's
    (:class:`phjax.eda.paper.Params`, same defaults) and the success rule's factor.

    Attributes:
      p_e, A, B, P_a, p_c, P_i, p_u, mu: as in the paper.
      sigma: the initial step size of the Gaussian model, in box widths (0.1).
      shrink: the success rule's factor ``beta``: the step size is multiplied by ``beta`` after a
        generation without success, by ``beta^-4`` when every local candidate succeeds (0.7).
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
    shrink: float | jax.Array = 0.7


class State(NamedTuple):
    """State of one run: the paper's fields (:class:`phjax.eda.paper.State`) and the local model's.

    Attributes:
      cov: ``(D, D)`` shape (trace ``D``) of the Gaussian model, in box widths.
      scale: ``()`` its step size in box widths, adapted by the success rule.
      archive_x: ``(K, D)``, archive_f: ``(K,)`` the ``K`` best points evaluated so far
        (:func:`~phjax.eda.archive_size`; ``inf`` marks an empty slot), fitted by the surrogate.
      path: ``(D,)`` the best's last improving step in box widths, halved after each generation
        without improvement (the pattern move).
      probe: ``(D,)`` the last surrogate candidate when it was infeasible (NaN otherwise).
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
    cov: jax.Array
    scale: jax.Array
    archive_x: jax.Array
    archive_f: jax.Array
    path: jax.Array
    probe: jax.Array
    aux: object = None
    best_aux: object = None


class _Local(NamedTuple):
    """How the ``n_local`` local candidates split (static)."""

    gauss: int  # Gaussian-model samples
    surrogate: int  # 0 or 1
    pattern: int  # 0 or 1


@dataclasses.dataclass(frozen=True)
class ImprovedEDA(Algorithm):
    """The improved variant; ``n_local`` local candidates per generation (default
    ``max(1, n_pop // 2)``): Gaussian-model samples, the surrogate step (``n_local >= 2``) and the
    pattern move (``n_local >= 3``)."""

    name: ClassVar[str] = "improved"
    Params: ClassVar[type] = Params
    State: ClassVar[type] = State

    def default_local(self) -> int:
        return max(1, self.n_pop // 2)

    @property
    def split(self) -> _Local:
        n = self.local
        sur, pat = (1 if n >= 2 else 0), (1 if n >= 3 else 0)
        return _Local(n - sur - pat, sur, pat)

    @property
    def n_gauss(self) -> int:
        return (self.split.gauss + 1) // 2  # mirrored pairs

    def tell_init(self, x, f, v, aux, problem: Problem, params) -> State:
        """The evaluated chaotic population; identity shape, step size ``sigma``, the archive
        (the population sorted, ``inf``-padded), a zero path."""
        i = best_index(f, v)
        d, dtype = problem.dim, problem.dtype
        zero = jnp.zeros((), jnp.int32)
        k = archive_size(d, self.n_pop)
        order = jnp.argsort(f, stable=True)
        pad = k - self.n_pop
        archive_x = jnp.concatenate([x[order], jnp.broadcast_to(x[i], (pad, d))])
        archive_f = jnp.concatenate([f[order], jnp.full((pad,), jnp.inf, f.dtype)])
        return State(
            x, f, v, x[i], f[i], v[i], zero, zero, jnp.asarray(self.n_pop, jnp.int32), jnp.zeros((), bool),
            jnp.eye(d, dtype=dtype), params.sigma, archive_x, archive_f,
            jnp.zeros((d,), dtype), jnp.full((d,), jnp.nan, dtype), aux, take_rows(aux, i),
        )  # fmt: skip

    def ask(self, rnd: Draws, state: State, problem: Problem, params) -> Ask:
        """The ``n_pop`` global candidates (vaccinated with ``P_i``) and the ``n_local`` local
        ones (all vaccinated; see the module docstring)."""
        x = self._global(rnd, state, problem, params)
        xp = self._local(rnd, state, problem)
        mask = jnp.concatenate([rnd.vacc < params.P_i, jnp.ones((self.local, 1), bool)])
        return Ask(jnp.concatenate([x, xp]), mask)

    def tell(self, state: State, x_all, f_all, v_all, aux_all, graded: bool, problem: Problem, params) -> State:
        """(mu + lambda) selection and the local model's update (:meth:`_update`)."""
        x, xp = x_all[: self.n_pop], x_all[self.n_pop :]
        return self._update(state, problem, params, x, xp, f_all, v_all, aux_all, graded)

    def _global(self, rnd: Draws, state: State, problem: Problem, params):
        """The paper's interval model on the elites' bounding box (uniform while nothing feasible
        is known) and chaos substitution."""
        lower, upper, n_int, n_pop = problem.lower, problem.upper, self.n_intervals, self.n_pop
        t = (state.gen + 1).astype(lower.dtype)
        elite = elite_mask(state.f, params.p_e)
        m_lo, m_hi = model_box(state.x, elite, lower, upper, n_int)
        p = interval_probabilities(state.x, elite, m_lo, m_hi, n_int)
        known = jnp.isfinite(state.best_f)  # else the elites carry no information
        m_lo, m_hi = jnp.where(known, m_lo, lower), jnp.where(known, m_hi, upper)
        p = jnp.where(known, p, 1.0 / n_int)
        x = _sample_intervals(rnd.sample, p, m_lo, m_hi)
        p_new = interval_probabilities(x, jnp.ones((n_pop,), lower.dtype), lower, upper, n_int)
        low = interval_entropy(p_new) < diversity_threshold(t, self.n_gen, n_int, params.A, params.B)
        x, _ = _chaos_substitution(rnd.chosen, rnd.gene, x, low, lower, upper, params.P_a, params.p_c,
                                   params.mu)  # fmt: skip
        return x

    def _local(self, rnd: Draws, state: State, problem: Problem):
        """The local candidates: Gaussian-model samples, the surrogate step, the pattern move
        (projected)."""
        lower, upper = problem.lower, problem.upper
        n_g, n_sur, n_pat = self.split
        xp = _gaussian_model_sample(rnd.gauss, state.best_x, state.cov, state.scale, lower, upper, n_g)
        if n_sur:
            xs = surrogate_step(state.archive_x, state.archive_f, state.best_x,
                                SURROGATE_RADIUS * state.scale, lower, upper)  # fmt: skip
            # an infeasible surrogate step last generation: backtrack toward the best instead
            back = state.best_x + BACKTRACK * (state.probe - state.best_x)
            xs = jnp.where(jnp.all(jnp.isfinite(state.probe)), back, xs)
            xp = jnp.concatenate([xp, xs[None]])
        if n_pat:
            xq = jnp.clip(state.best_x + PATTERN * state.path * (upper - lower), lower, upper)
            xp = jnp.concatenate([xp, xq[None]])
        if problem.projection is not None:  # system information (see :class:`phjax.eda.Projection`)
            xp = self._project(problem.projection, state, xp)
        return xp

    def _project(self, proj, state: State, xp):
        """The surrogate step and the pattern move moved onto the constraints they violate, and
        the vertex in place of the last Gaussian sample after an improving generation: one call
        of the problem's projection for all rows."""
        n_g = self.split.gauss
        first = n_g - 1 if (proj.vertex and n_g >= 1) else n_g
        if first >= self.local:
            return xp
        rows = xp[first:]
        vertex = jnp.zeros((rows.shape[0],), bool)
        if first < n_g:  # the vertex row starts at the best
            rows, vertex = rows.at[0].set(state.best_x), vertex.at[0].set(True)
        moved = proj.project(proj.anchor_of(state.best_x, state.best_aux), rows, vertex)
        if first < n_g:  # from an unchanged best the vertex would repeat a known point
            moved = moved.at[0].set(jnp.where(state.stall == 0, moved[0], xp[first]))
        return xp.at[first:].set(moved)

    def _update(self, state: State, problem: Problem, params, x, xp, f_all, v_all, aux_all, graded) -> State:
        """(mu + lambda) selection, the archive, the success rule, the shape and the path."""
        lower, upper, n_pop = problem.lower, problem.upper, self.n_pop
        n_g, n_sur, n_pat = self.split
        dtype = lower.dtype
        fp, vp = f_all[n_pop:], v_all[n_pop:]
        probe = state.probe
        if n_sur:
            row = self.local - n_pat - 1  # the surrogate candidate as evaluated
            probe = jnp.where(jnp.isfinite(fp[row]), jnp.full_like(probe, jnp.nan), xp[row])

        # the n_pop best of the old and the new individuals (graded: Deb's rules)
        x_pool = jnp.concatenate([state.x, x, xp])
        f_pool = jnp.concatenate([state.f, f_all])
        v_pool = jnp.concatenate([state.v, v_all])
        order = jnp.lexsort((v_pool, f_pool)) if graded else jnp.argsort(f_pool, stable=True)
        x, f, v = x_pool[order[:n_pop]], f_pool[order[:n_pop]], v_pool[order[:n_pop]]
        aux_pool = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), state.aux, aux_all)
        aux = take_rows(aux_pool, order[:n_pop])
        k = state.archive_f.shape[0]
        a_pool_x = jnp.concatenate([state.archive_x, x_pool[n_pop:]])
        a_pool_f = jnp.concatenate([state.archive_f, f_all])
        a_order = jnp.argsort(a_pool_f, stable=True)[:k]
        archive_x, archive_f = a_pool_x[a_order], a_pool_f[a_order]
        best_x, best_f, best_v = x[0], f[0], v[0]

        none_before = ~jnp.isfinite(state.best_f)  # nothing feasible known before this generation
        success = fp < state.best_f
        if graded:  # while none is feasible: a success is a feasible or a less violating candidate
            success = success | (none_before & (jnp.isfinite(fp) | (vp < state.best_v)))
        rate = jnp.mean(success.astype(dtype))
        # while nothing feasible is known the model widens instead of collapsing, unless the
        # violation grades the search (then the rule follows it toward the feasible set)
        guided = jnp.isfinite(best_f) | (graded & jnp.isfinite(best_v))
        scale = jnp.where(guided, success_rule(state.scale, rate, params.shrink),
                          jnp.minimum(state.scale / params.shrink, 1.0))  # fmt: skip
        cov = elite_shape(archive_x, archive_f, best_x, lower, upper, min(k, max(6, n_pop)),
                          state.cov, RIDGE)  # fmt: skip
        step_b = (best_x - state.best_x) / (upper - lower)
        ok_step = jnp.isfinite(best_f) & jnp.isfinite(state.best_f) & (best_f < state.best_f)
        improved = best_f < state.best_f
        if graded:  # a less violating best while none is feasible is an improvement too
            less = ~jnp.isfinite(best_f) & (best_v < state.best_v)
            ok_step = ok_step | (less & jnp.isfinite(state.best_v))
            improved = improved | less
        path = jnp.where(ok_step, step_b, 0.5 * state.path)
        cov = rank_one_update(cov, path, RANK_ONE)

        stall_count = jnp.where(improved, 0, state.stall + 1).astype(jnp.int32)
        gen = state.gen + 1
        return State(x, f, v, best_x, best_f, best_v, gen, stall_count,
                     state.n_evals + n_pop + self.local, self.stopped(gen, stall_count, best_f),
                     cov, scale, archive_x, archive_f, path, probe, aux, take_rows(aux, 0))  # fmt: skip
