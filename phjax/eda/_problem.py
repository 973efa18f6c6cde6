"""The problem interface: the only way a capability talks to the optimiser.

A :class:`Problem` is a box ``[lower, upper]`` and a fitness ``x (n, D) -> (f (n,), v (n,))``
(``f`` the objective, ``+inf`` where infeasible; ``v >= 0`` the constraint violation that ranks
the infeasible individuals), with two optional hooks of system information: a ``vaccine`` that
moves certainly infeasible individuals, and a :class:`Projection` for the local steps of the
improved variant.  The optimiser knows nothing else about the problem.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V

__all__ = ["Problem", "Projection", "evaluate_fitness", "evaluate_with_aux", "check_problem"]


class Projection(NamedTuple):
    """System information for the local candidates of the improved variant (problem-specific,
    e.g. :func:`phjax.objective.end_curvature_projection`); pure JAX callables.

    Attributes:
      project: ``(anchor, x (k, D), vertex (k,) bool) -> x' (k, D)``: moves each model step
        ``x[j]`` (the surrogate step and the pattern move) onto the constraints it is known to
        violate, as seen from the best; a row with ``vertex[j]`` (started at the best) becomes
        instead a candidate where all those constraints bind at once.  One call for all rows, so
        the problem's projection is compiled once per generation.
      anchor: optional ``(x_best (D,), aux_best) -> anchor``: what ``project`` needs to know of
        the best (e.g. its branch, from the fitness's ``aux``), computed once per generation;
        None: the anchor is ``x_best`` itself.
      vertex: ``project`` proposes vertices.  The vertex takes the place of the last Gaussian
        sample after a generation in which the best improved (or the first), since from an
        unchanged best it would repeat a known point.
    """

    project: Callable
    anchor: Callable | None = None
    vertex: bool = True

    def anchor_of(self, x_best, aux_best=None):
        """The anchor of the best (:attr:`anchor`, or ``x_best`` itself)."""
        return x_best if self.anchor is None else self.anchor(x_best, aux_best)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Problem:
    """A box-constrained minimisation problem (a pytree: the bounds are its leaves).

    Attributes:
      lower, upper: ``(D,)`` box, ``lower < upper``.
      fitness: pure JAX callable ``x (n, D) -> (f (n,), v (n,))``: the objective (``+inf`` =
        infeasible, NaN read as ``+inf``) and the constraint violation ``v >= 0`` (ignored
        where ``f`` is finite, NaN read as ``+inf``).  It may return ``f`` alone: then the
        infeasible individuals are not ranked among themselves.  It may return
        ``(f, v, aux)`` (``v`` None: not graded): ``aux`` a pytree of arrays ``(n, ...)`` that the optimiser carries
        with each individual, opaque to it; the best's ``aux`` is in the result (e.g. the
        planner's chosen branch and curve measures, so nothing is evaluated twice) and is the
        second argument of the :class:`Projection` anchor.
      vaccine: optional ``x (n, D) -> x' (n, D)``: a proposal from system information (Sec. 2.3,
        6)) that moves certainly infeasible individuals.
      projection: optional :class:`Projection` (used by the improved variant).

    Example:
      >>> import jax.numpy as jnp
      >>> p = Problem(jnp.zeros(2), jnp.ones(2), lambda x: jnp.sum((x - 0.3) ** 2, axis=-1))
    """

    lower: jax.Array
    upper: jax.Array
    fitness: Callable = dataclasses.field(metadata=dict(static=True))
    vaccine: Callable | None = dataclasses.field(default=None, metadata=dict(static=True))
    projection: Projection | None = dataclasses.field(default=None, metadata=dict(static=True))

    @property
    def dim(self) -> int:
        return self.lower.shape[-1]

    @property
    def dtype(self):
        return self.lower.dtype

    def replace(self, **changes) -> Problem:
        return dataclasses.replace(self, **changes)

    def evaluate(self, x):
        """``(f, v)`` of candidates ``x (n, D)`` as the optimisers see them: the objective (NaN
        -> ``+inf``, ``+inf`` = infeasible) and the violation (0 where ``f`` is finite; zeros when
        the fitness does not grade).  No vaccine, no clipping to the box: the entry point for
        another optimiser's ask/tell loop (``benchmarks/evosax_cmaes.py``); traceable.

        Example:
          >>> import jax.numpy as jnp
          >>> p = Problem(jnp.zeros(2), jnp.ones(2), lambda x: jnp.sum((x - 0.3) ** 2, axis=-1))
          >>> f, v = p.evaluate(jnp.full((1, 2), 0.3))
          >>> float(f[0]), float(v[0])
          (0.0, 0.0)
        """
        f, v, _ = evaluate_fitness(self.fitness, jnp.asarray(x, self.dtype))
        return f, v


def check_problem(problem: Problem) -> Problem:
    """The problem with float bounds (``upper`` in ``lower``'s dtype), or a ValueError naming the
    field: not a Problem, bounds not ``(D,)``, not finite, or empty (concrete values only)."""
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be an eda.Problem, got {type(problem).__name__}")
    if not callable(problem.fitness):
        raise ValueError(f"problem.fitness must be callable, got {problem.fitness!r}")
    lower = V.as_float_array("lower", problem.lower)
    upper = V.as_float_array("upper", problem.upper, lower.dtype)
    if lower.ndim != 1 or lower.shape[0] < 1:
        raise ValueError(f"lower must have shape (D,) with D >= 1, got shape {tuple(lower.shape)}")
    if upper.shape != lower.shape:
        raise ValueError(
            f"upper must have the shape of lower {tuple(lower.shape)}, got {tuple(upper.shape)}"
        )
    V.check_finite("lower", lower)
    V.check_finite("upper", upper)
    if V.is_concrete(lower) and V.is_concrete(upper) and np.any(np.asarray(upper) <= np.asarray(lower)):
        raise ValueError(
            "bounds must be non-empty (lower < upper), got "
            f"lower={np.asarray(lower)}, upper={np.asarray(upper)}"
        )
    return problem.replace(lower=lower, upper=upper)


def evaluate_fitness(fitness: Callable, x):
    """``(f, v, graded)``: the fitness (NaN -> inf), the violation (0 where ``f`` is finite, NaN ->
    inf; zeros when ``fitness`` returns ``f`` alone) and whether ``fitness`` graded (static)."""
    f, v, _, graded = evaluate_with_aux(fitness, x)
    return f, v, graded


def evaluate_with_aux(fitness: Callable, x):
    """``(f, v, aux, graded)`` as :func:`evaluate_fitness`, with the fitness's auxiliary data
    ``aux`` (None when it returns ``f`` or ``(f, v)``)."""
    out = fitness(x)
    graded = isinstance(out, tuple)
    if graded and len(out) not in (2, 3):
        raise ValueError(f"fitness must return f or (f, v) (or (f, v, aux)), got a tuple of {len(out)}")
    f, v, aux = (*out, None)[:3] if graded else (out, None, None)
    graded = v is not None  # (f, None, aux): auxiliary data without a grading
    n = x.shape[0]
    for leaf in jax.tree.leaves(aux):
        if jnp.ndim(leaf) < 1 or jnp.shape(leaf)[0] != n:
            raise ValueError(
                f"fitness must return f or (f, v) (or (f, v, aux) with every aux leaf of shape ({n}, ...)), "
                f"got an aux leaf of shape {jnp.shape(leaf)}"
            )
    f = jnp.asarray(f)
    if f.shape != x.shape[:1]:
        raise ValueError(f"fitness must map (n_pop, D) -> (n_pop,), got output shape {f.shape}")
    f = f.astype(x.dtype)
    f = jnp.where(jnp.isnan(f), jnp.inf, f)  # a NaN is never a best
    if not graded:
        return f, jnp.zeros(f.shape, x.dtype), aux, False
    v = jnp.asarray(v)
    if v.shape != f.shape:
        raise ValueError(f"fitness must return a violation v of shape {f.shape}, got {v.shape}")
    v = jnp.where(jnp.isnan(v), jnp.inf, jnp.maximum(v.astype(x.dtype), 0.0))
    return f, jnp.where(jnp.isfinite(f), 0.0, v), aux, True


def best_index(f, v):
    """The fittest individual; while none is feasible, the least violating (the first one when
    the fitness does not grade: ``v`` is all zeros)."""
    i = jnp.argmin(f)
    return jnp.where(jnp.isfinite(f[i]), i, jnp.argmin(v))
