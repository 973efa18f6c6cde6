"""Poses in, samples out: a path as arrays of x, y, heading, curvature and arc length.

:func:`path_samples` takes a plan result, a curve, or poses (with tangent lengths and a branch, or
planned on the spot) and returns :class:`PathSamples` at equal arc-length steps, computed with the
public kernels of :mod:`phjax.ph` (:func:`~phjax.ph.param_at_length`, :func:`~phjax.ph.evaluate`,
:func:`~phjax.ph.tangent_angle`, :func:`~phjax.ph.curvature`).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import ph

__all__ = ["PathSamples", "path_samples"]

#: Branch selectors of :func:`phjax.ph.select` accepted as ``branch``.
SELECTORS = ("energy", "rotation", "length")


class PathSamples(NamedTuple):
    """Samples of a path at equal arc-length steps, NumPy arrays of shape ``batch + (n,)``.

    Attributes:
      x, y: position (m).  heading: tangent angle (rad, in (-pi, pi], from the x axis).
      curvature: signed curvature (1/m, positive turning left).  s: arc length from the start (m),
        ``0`` to the path length.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    s: np.ndarray

    def to_dict(self) -> dict:
        """The five arrays by name."""
        return self._asdict()

    def to_pandas(self):
        """A ``pandas.DataFrame`` with columns x, y, heading, curvature, s; a batch adds one
        index level per batch axis.  ``ImportError`` without pandas."""
        from phjax import _results

        batch = self.s.shape[:-1]
        cols = {k: np.asarray(v).reshape(-1) for k, v in self._asdict().items()}
        df = _results.dataframe(cols)
        if batch:
            import pandas as pd

            names = [*(f"path_{i}" for i in range(len(batch))), "sample"]
            df.index = pd.MultiIndex.from_tuples(list(np.ndindex(*batch, self.s.shape[-1])), names=names)
        else:
            df.index.name = "sample"
        return df


@partial(jax.jit, static_argnames=("n",))
def _sample(curves: ph.PHQuintic, n: int):
    """Samples of a flat batch ``(b,)`` of curves at ``n`` equal arc-length steps."""

    def one(c):
        s = jnp.linspace(0.0, 1.0, n, dtype=c.dtype) * ph.arc_length(c)
        t = ph.param_at_length(c, s)
        xy = ph.evaluate(c, t)
        return xy[:, 0], xy[:, 1], ph.tangent_angle(c, t), ph.curvature(c, t), s

    return jax.vmap(one)(curves)


def _curve_of(source, goal, eps, branch, kappa_max, plan_kwargs) -> ph.PHQuintic:
    from phjax.planner import PlanResult

    given = isinstance(source, (PlanResult, ph.PHQuintic))
    if given and (goal is not None or eps is not None or plan_kwargs):
        raise ValueError("give a PlanResult or a PHQuintic alone, or start and goal poses (with eps or plan options)")
    if isinstance(source, PlanResult):
        return source.curve
    if isinstance(source, ph.PHQuintic):
        return source
    if goal is None:
        raise ValueError(f"goal is required with a start pose (or pass a PlanResult or PHQuintic), got {source!r}")
    if eps is None:
        from phjax.planner import plan

        return plan(source, goal, kappa_max, **plan_kwargs).curve
    if plan_kwargs:
        raise ValueError(f"plan options {sorted(plan_kwargs)} have no use with eps given (nothing is planned)")
    eps = jnp.asarray(eps)
    if eps.shape[-1:] != (2,):
        raise ValueError(f"eps must be (eps0, eps1), shape (..., 2), got shape {tuple(eps.shape)}")
    curves = ph.from_poses(source, goal, eps[..., 0], eps[..., 1])
    if isinstance(branch, str):
        if branch not in SELECTORS:
            raise ValueError(f"branch must be an index 0-3 (phjax.BRANCHES) or one of {SELECTORS}, got {branch!r}")
        return ph.select(curves, by=branch)
    if isinstance(branch, bool) or not isinstance(branch, (int, np.integer)) or not 0 <= branch < 4:
        raise ValueError(f"branch must be an index 0-3 (phjax.BRANCHES) or one of {SELECTORS}, got {branch!r}")
    return ph.take_branch(curves, jnp.full(curves.batch_shape[:-1], int(branch)))


def path_samples(source, goal=None, eps=None, *, n: int = 200, branch="energy", kappa_max=0.02,
                 **plan_kwargs) -> PathSamples:  # fmt: skip
    """``n`` samples of a path at equal arc-length steps, both ends included.

    The path is ``source.curve`` of a :class:`phjax.PlanResult`, a :class:`phjax.PHQuintic`
    (one or a batch), or built from poses: ``path_samples(start, goal, eps=(eps0, eps1),
    branch=...)`` takes that branch of :func:`phjax.from_poses` (an index into
    :data:`phjax.BRANCHES`, or ``"energy"`` / ``"rotation"`` / ``"length"`` for
    :func:`phjax.ph.select`'s choice; default the minimum-energy branch), and
    ``path_samples(start, goal, kappa_max=..., **plan_kwargs)`` plans it with :func:`phjax.plan`.

    Args:
      source: a PlanResult, a PHQuintic, or the start pose(s) ``(..., 3)``.
      goal: the goal pose(s), with a start pose.  eps: ``(..., 2)`` tangent lengths, or None to plan.
      n: number of samples (>= 2).  branch: see above.
      kappa_max, plan_kwargs: for :func:`phjax.plan` (``seed=``, ``variant=``, ...).

    Returns:
      :class:`PathSamples`, arrays of shape ``batch + (n,)`` (NaN for an invalid curve).

    Example:
      >>> p = path_samples([0.0, 0.0, 0.0], [300.0, 100.0, 0.0], eps=(100.0, 100.0), n=5)
      >>> p.s.shape, float(p.x[0]), float(p.x[-1])
      ((5,), 0.0, 300.0)
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    curve = _curve_of(source, goal, eps, branch, kappa_max, plan_kwargs)
    batch = curve.batch_shape
    flat = jax.tree.map(lambda a: a.reshape((-1,) + a.shape[len(batch) :]), curve)
    out = _sample(flat, int(n))
    return PathSamples(*(np.asarray(a).reshape(batch + (int(n),)) for a in out))
