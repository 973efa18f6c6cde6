r"""The operators of the paper's EDA (Zhang, Yang & Zhou 2014, Sec. 2.3), each a pure function.

Every random operator has a twin that takes its random numbers already drawn (``_name``), so a
whole generation's numbers can be drawn at once (:func:`phjax.eda.draw`) and a run reproduced bit
for bit whichever way they were drawn.  The choices made where the paper is ambiguous are listed
in ``docs/eda.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp

__all__ = [
    "logistic_map",
    "chaotic_sequence",
    "chaotic_init",
    "elite_mask",
    "interval_index",
    "interval_probabilities",
    "sample_intervals",
    "interval_entropy",
    "diversity_threshold",
    "chaos_substitution",
    "vaccinate",
    "gaussian_perturbation",
]


def logistic_map(r, mu):
    r"""One step of the logistic map :math:`r_{d+1} = \mu r_d (1 - r_d)` (eq. 20)."""
    return mu * r * (1.0 - r)


def chaotic_sequence(key, shape, length: int, mu, dtype=None):
    r"""``length`` successive logistic-map iterates ``r_1..r_length`` per entry of ``shape``.

    Seeds ``r_0 ~ U(0, 1)`` from ``key``.  For ``3.56 < mu <= 4`` the sequence is chaotic; all
    iterates lie in ``(0, mu/4]``.

    Returns:
      ``(length,) + shape`` array.
    """
    dtype = dtype or jnp.result_type(float)
    return _chaotic_sequence(jax.random.uniform(key, shape, dtype), length, mu)


def _chaotic_sequence(u, length: int, mu):
    """:func:`chaotic_sequence` from its uniforms ``u`` in ``[0, 1)``: ``r_0 = 1e-3 + (1 - 2e-3) u``."""
    r0 = 1e-3 + (1.0 - 2e-3) * u
    mu = jnp.asarray(mu, u.dtype)

    def body(r, _):
        r = logistic_map(r, mu)
        return r, r

    _, seq = jax.lax.scan(body, r0, None, length=length, unroll=True)  # short: no loop overhead
    return seq


def chaotic_init(key, lower, upper, n_pop: int, mu):
    r"""Chaotic initial population (eqs 20-21).

    :math:`X_{ij} = x_{j,min} + (x_{j,max} - x_{j,min}) r_{i+1}`.

    One logistic sequence per locus ``j``; individual ``i`` takes its iterate ``i + 1``.

    Returns:
      ``(n_pop, D)`` population.
    """
    r = chaotic_sequence(key, lower.shape, n_pop, mu, lower.dtype)
    return lower + (upper - lower) * r


def elite_mask(f, p_e):
    """Elite individuals: the ``max(1, p_e N)`` best by fitness, ties to the lower index.

    Infeasible individuals (``f = inf``) are elites only when no individual is feasible.

    Args:
      f: ``(N,)`` fitness.  p_e: elite fraction.

    Returns:
      ``(N,)`` bool.
    """
    n = f.shape[0]
    # stable rank by pairwise comparison: N^2 compares in one fused op, cheaper on a CPU than a
    # sort and a scatter at population sizes
    i = jnp.arange(n)
    before = (f[None, :] < f[:, None]) | ((f[None, :] == f[:, None]) & (i[None, :] < i[:, None]))
    rank = jnp.sum(before, axis=1)
    n_elite = jnp.maximum(1.0, jnp.asarray(p_e, f.dtype) * n)
    elite = rank.astype(f.dtype) < n_elite
    finite = jnp.isfinite(f)
    return jnp.where(jnp.any(finite), elite & finite, elite)


def interval_index(x, lower, upper, n_intervals: int):
    """Index ``k`` in ``0..n-1`` of the equal-span interval of the box that holds ``x``."""
    u = (x - lower) / (upper - lower)
    return jnp.clip(jnp.floor(u * n_intervals), 0, n_intervals - 1).astype(jnp.int32)


def interval_probabilities(x, weights, lower, upper, n_intervals: int):
    r"""Interval histogram model (eq. 22).

    ``p_jk`` is the weighted share of individuals in interval ``k`` of locus ``j``.

    Normalised by the total weight (the number of elites for a 0/1 ``weights``), so each locus
    sums to 1.

    Args:
      x: ``(N, D)`` individuals.  weights: ``(N,)`` (e.g. :func:`elite_mask`).
      lower, upper: ``(D,)`` box.

    Returns:
      ``(D, n_intervals)`` probabilities.
    """
    k = interval_index(x, lower, upper, n_intervals)  # (N, D)
    w = jnp.asarray(weights, x.dtype)
    hit = k[..., None] == jnp.arange(n_intervals, dtype=k.dtype)  # (N, D, n)
    counts = jnp.sum(jnp.where(hit, w[:, None, None], 0.0), axis=0)
    return counts / jnp.maximum(jnp.sum(w), jnp.finfo(x.dtype).tiny)


def sample_intervals(key, p, lower, upper, n_pop: int):
    r"""Sample ``n_pop`` individuals by interval, the cumulative rule after eq. 22: one random
    number :math:`p^j \in (0, 1]` per gene selects interval ``s + 1`` where
    :math:`\sum_{k \le s} p_{jk} < p^j \le \sum_{k \le s+1} p_{jk}` (an interval of zero
    probability is never selected), then a uniform value inside it.

    Args:
      p: ``(D, n)`` interval probabilities.  lower, upper: ``(D,)`` box of the intervals.

    Returns:
      ``(n_pop, D)``.
    """
    return _sample_intervals(jax.random.uniform(key, (2, n_pop, p.shape[0]), p.dtype), p, lower, upper)


def _sample_intervals(u, p, lower, upper):
    """:func:`sample_intervals` with its uniforms ``u (2, n_pop, D)`` drawn."""
    n = p.shape[1]
    cdf = jnp.cumsum(p, axis=-1)  # (D, n)
    # p^j in (0, 1], scaled by the total so rounding in the sum never selects past the last
    # interval of positive probability
    pj = (1.0 - u[0]) * cdf[:, -1]
    k = jnp.sum(cdf[None] < pj[..., None], axis=-1)  # number of cumulative sums below p^j
    k = jnp.minimum(k, n - 1)
    width = (upper - lower) / n
    return lower + (k.astype(p.dtype) + u[1]) * width


def interval_entropy(p):
    r"""Interval information entropy per locus (eq. 23).

    :math:`H_j = -\sum_k p_{jk}\log p_{jk}`, with ``0 log 0 = 0``.

    Args:
      p: ``(D, n)``.  Returns: ``(D,)`` in ``[0, log n]``.
    """
    safe = jnp.where(p > 0, p, 1.0)
    return -jnp.sum(jnp.where(p > 0, p * jnp.log(safe), 0.0), axis=-1)


def diversity_threshold(t, n_gen: int, n_intervals: int, A, B):
    r"""Diversity threshold :math:`\varphi(t) = A \log(n)\, e^{-B t / G}` (eq. 24)."""
    return A * math.log(n_intervals) * jnp.exp(-B * t / n_gen)


def chaos_substitution(key, x, low_diversity, lower, upper, P_a, p_c, mu):
    """Chaos substitution of low-diversity genes (Sec. 2.3, 5b).

    Each individual is selected with probability ``P_a``; in a selected individual each gene of a
    low-diversity locus is replaced, with probability ``p_c``, by one logistic step (eq. 20) of the
    gene normalised to ``(0, 1)``, mapped back to the box.

    Args:
      x: ``(N, D)``.  low_diversity: ``(D,)`` bool.

    Returns:
      ``(x_new (N, D), replaced (N, D) bool)``.
    """
    key_a, key_c = jax.random.split(key)
    n, d = x.shape
    u_a = jax.random.uniform(key_a, (n, 1), x.dtype)
    u_c = jax.random.uniform(key_c, (n, d), x.dtype)
    return _chaos_substitution(u_a, u_c, x, low_diversity, lower, upper, P_a, p_c, mu)


def _chaos_substitution(u_a, u_c, x, low_diversity, lower, upper, P_a, p_c, mu):
    """:func:`chaos_substitution` with its uniforms ``u_a (N, 1)``, ``u_c (N, D)`` drawn."""
    replace = (u_a < P_a) & (u_c < p_c) & low_diversity[None, :]
    r = jnp.clip((x - lower) / (upper - lower), 1e-6, 1.0 - 1e-6)
    x_chaos = lower + (upper - lower) * logistic_map(r, mu)
    return jnp.where(replace, x_chaos, x), replace


def vaccinate(key, x, vaccine: Callable | None, prob):
    """Replace each individual by ``vaccine(x)`` with probability ``prob`` (Sec. 2.3, 6)).

    Returns ``x`` unchanged when ``vaccine`` is None.
    """
    if vaccine is None:
        return x
    return _vaccinate(jax.random.uniform(key, (x.shape[0], 1), x.dtype), x, vaccine, prob)


def _vaccinate(u, x, vaccine, prob):
    """:func:`vaccinate` with its uniforms ``u (N, 1)`` drawn."""
    if vaccine is None:
        return x
    return jnp.where(u < prob, vaccine(x), x)


def gaussian_perturbation(key, x_best, scale, lower, upper, n: int = 1):
    r"""``n`` Gaussian perturbations of the best individual (eq. 25):
    :math:`x'_{b,j} = x_{b,j} + N(0, (\sigma (upper_j - lower_j))^2)`, clipped to the box.

    Args:
      x_best: ``(D,)``.  scale: ``sigma`` in units of the box width.

    Returns:
      ``(n, D)``.
    """
    z = jax.random.normal(key, (n,) + x_best.shape, x_best.dtype)
    return _gaussian_perturbation(z, x_best, scale, lower, upper)


def _gaussian_perturbation(z, x_best, scale, lower, upper):
    """:func:`gaussian_perturbation` with its normals ``z (n, D)`` drawn."""
    return jnp.clip(x_best + z * scale * (upper - lower), lower, upper)
