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

__all__ = ["Problem", "Projection", "evaluate_fitness", "check_problem"]


class Projection(NamedTuple):
    """System information for the local candidates of the improved variant (problem-specific,
    e.g. :func:`phjax.objective.end_curvature_projection`); pure JAX callables on one point.

    Attributes:
      onto: ``(x_best (D,), x (D,)) -> x' (D,)``: moves a model step ``x`` (the surrogate step
        and the pattern move) onto the constraints it is known to violate, as seen from the best.
      vertex: ``x_best (D,) -> x' (D,)`` or None: a candidate where all those constraints bind
        at once; it takes the place of the last Gaussian sample after a generation in which the
        best improved (or the first), since from an unchanged best it would repeat a known point.
    """

    onto: Callable
    vertex: Callable | None = None


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Problem:
    """A box-constrained minimisation problem (a pytree: the bounds are its leaves).

    Attributes:
      lower, upper: ``(D,)`` box, ``lower < upper``.
      fitness: pure JAX callable ``x (n, D) -> (f (n,), v (n,))``: the objective (``+inf`` =
        infeasible, NaN read as ``+inf``) and the constraint violation ``v >= 0`` (ignored
        where ``f`` is finite, NaN read as ``+inf``).  It may return ``f`` alone: then the
        infeasible individuals are not ranked among themselves.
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
    out = fitness(x)
    graded = isinstance(out, tuple)
    if graded and len(out) != 2:
        raise ValueError(f"fitness must return f or (f, v), got a tuple of {len(out)}")
    f, v = out if graded else (out, None)
    f = jnp.asarray(f)
    if f.shape != x.shape[:1]:
        raise ValueError(f"fitness must map (n_pop, D) -> (n_pop,), got output shape {f.shape}")
    f = f.astype(x.dtype)
    f = jnp.where(jnp.isnan(f), jnp.inf, f)  # a NaN is never a best
    if not graded:
        return f, jnp.zeros(f.shape, x.dtype), False
    v = jnp.asarray(v)
    if v.shape != f.shape:
        raise ValueError(f"fitness must return a violation v of shape {f.shape}, got {v.shape}")
    v = jnp.where(jnp.isnan(v), jnp.inf, jnp.maximum(v.astype(x.dtype), 0.0))
    return f, jnp.where(jnp.isfinite(f), 0.0, v), True


def best_index(f, v):
    """The fittest individual; while none is feasible, the least violating (the first one when
    the fitness does not grade: ``v`` is all zeros)."""
    i = jnp.argmin(f)
    return jnp.where(jnp.isfinite(f[i]), i, jnp.argmin(v))
