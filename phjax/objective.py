r"""The planning objective of Zhang, Yang & Zhou (2014), eq. (19), with the curvature constraint.

A candidate is the pair of tangent lengths :math:`\varepsilon = (\varepsilon_0, \varepsilon_1)`
(control-polygon legs, see :func:`phjax.ph.from_poses`).  For each of the four PH quintics that
join the two poses with these tangent lengths

.. math::  J = \lambda_1 s + \lambda_2 E, \quad \text{s.t.}\ \max_t |\kappa(t)| \le \kappa_{max},

with ``s`` the exact arc length (eq. 1) and ``E`` the bending energy :math:`\int\kappa^2 ds`
(eq. 17).  The candidate's fitness is the smallest ``J`` among its **feasible** branches (valid
curve, curvature bound met, optional extra ``constraint`` met).  A candidate with no feasible
branch has fitness ``+inf`` (documented, never NaN), so every infeasible candidate ranks below every
feasible one.  The paper's defaults are ``lam1 = 0.008``, ``lam2 = 40``.

Everything is batch-agnostic: ``candidate_fitness`` evaluates a whole population (any leading
axes) times the four branches in one fused, jit-compilable call.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import ph

__all__ = [
    "ObjectiveParams",
    "candidate_fitness",
    "branch_objective",
    "best_branch",
    "evaluate",
    "eps_bounds",
    "fitness_function",
    "boundary_vaccine",
    "check_objective_params",
    "EPS_LOW",
    "EPS_HIGH",
]

#: Tangent-length bounds of the gene coding (Sec. 2.3, 2)) as fractions of ``d = |p_s p_f|``.
EPS_LOW = 1.0 / 15.0
EPS_HIGH = 2.0 / 3.0


class ObjectiveParams(NamedTuple):
    """Numeric parameters of the objective (vmappable: floats or arrays).

    Attributes:
      lam1: weight of the arc length ``s`` (paper: 0.008).
      lam2: weight of the bending energy ``E`` (paper: 40).
      kappa_max: curvature bound ``max |kappa| <= kappa_max`` (paper simulation 1: 0.02).
    """

    lam1: float | jax.Array = 0.008
    lam2: float | jax.Array = 40.0
    kappa_max: float | jax.Array = 0.02


_DEFAULT_PARAMS = ObjectiveParams()


def check_objective_params(params: ObjectiveParams) -> None:
    """ValueError naming the field: negative weights, ``kappa_max <= 0`` (concrete values only)."""
    if not isinstance(params, ObjectiveParams):
        raise ValueError(f"params must be an ObjectiveParams, got {type(params).__name__}")
    V.check_nonnegative("lam1", params.lam1)
    V.check_nonnegative("lam2", params.lam2)
    V.check_positive("kappa_max", params.kappa_max)


class _Eval(NamedTuple):
    J: jax.Array  # (..., 4) objective per branch, inf when infeasible
    raw: jax.Array  # (..., 4) objective per branch ignoring feasibility
    feasible: jax.Array  # (..., 4)
    metrics: ph.CurveMetrics  # (..., 4)
    curves: ph.PHQuintic  # (..., 4)


def branch_objective(start, goal, eps, params: ObjectiveParams, constraint=None, small: bool = False) -> _Eval:
    """Objective and feasibility of all four branches (unchecked, traceable).

    Args:
      start, goal: ``(..., 3)`` poses ``(x, y, heading rad)``.
      eps: ``(..., 2)`` tangent lengths ``(eps0, eps1)``.
      params: :class:`ObjectiveParams` (leaves broadcast against the batch).
      constraint: optional ``curves -> bool (..., 4)`` mask, ANDed with the curvature bound.
      small: evaluate with :func:`phjax.ph._metrics_small` (same measures, unrolled loops: faster
        for a few curves per call, see :data:`phjax.ph.SMALL_BATCH`).

    Returns:
      ``_Eval(J, raw, feasible, metrics, curves)``, each with batch shape ``(..., 4)``.
    """
    eps = jnp.asarray(eps)
    start = jnp.asarray(start, eps.dtype)
    goal = jnp.asarray(goal, eps.dtype)
    curves = ph._from_poses(start, goal, eps[..., 0], eps[..., 1])
    m = ph._metrics_small(curves) if small else ph.metrics(curves)
    lam1 = jnp.asarray(params.lam1, eps.dtype)[..., None]
    lam2 = jnp.asarray(params.lam2, eps.dtype)[..., None]
    kmax = jnp.asarray(params.kappa_max, eps.dtype)[..., None]
    raw = lam1 * m.length + lam2 * m.energy
    raw = jnp.where(jnp.isfinite(raw), raw, jnp.inf)
    feas = m.valid & (m.max_curvature <= kmax) & jnp.isfinite(raw)
    if constraint is not None:
        extra = jnp.asarray(constraint(curves), bool)
        feas = feas & jnp.broadcast_to(extra, feas.shape)
    J = jnp.where(feas, raw, jnp.inf)
    return _Eval(J, raw, feas, m, curves)


def candidate_fitness(start, goal, eps, params: ObjectiveParams = _DEFAULT_PARAMS, constraint=None,
                      small: bool = False):
    r"""Fitness of candidates ``eps``: the best feasible branch's ``J = lam1 s + lam2 E`` (eq. 19).

    Traceable (jit/vmap) and batch-agnostic: one call evaluates a population ``(n_pop, 2)``
    times four branches.  An infeasible candidate (no branch is a valid curve with
    ``max |kappa| <= kappa_max`` and, if given, ``constraint``) has ``J = +inf``,
    ``feasible = False``, and ``branch``/``metrics`` describe the branch of smallest unconstrained
    ``J`` (so a caller can see by how much it fails).

    Args:
      start, goal: ``(..., 3)`` poses, broadcast against ``eps[..., 0]``.
      eps: ``(..., 2)`` tangent lengths (control-polygon legs).
      params: :class:`ObjectiveParams`.
      constraint: optional callable ``curves (..., 4) -> bool (..., 4)`` (e.g. obstacle clearance).
      small: see :func:`branch_objective`.

    Returns:
      ``(J, feasible, branch, metrics)``: ``J`` ``(...)`` float, ``feasible`` ``(...)`` bool,
      ``branch`` ``(...)`` int index into :data:`phjax.ph.BRANCHES`, ``metrics`` a
      :class:`phjax.ph.CurveMetrics` of the chosen branch, each field ``(...)``.

    Example:
      >>> J, ok, b, m = candidate_fitness([0., 0., 0.5236], [200., 500., 3.927], [97.3, 98.2])
    """
    return best_branch(branch_objective(start, goal, eps, params, constraint, small))[:4]


def best_branch(ev):
    """Reduce a :func:`branch_objective` result over the branch axis.

    Returns:
      ``(J, feasible, branch, metrics, curve)`` as :func:`candidate_fitness`, plus the chosen
      :class:`phjax.PHQuintic` (batch ``(...)``).
    """
    feasible = jnp.any(ev.feasible, axis=-1)
    best_feasible = jnp.argmin(ev.J, axis=-1)
    best_raw = jnp.argmin(ev.raw, axis=-1)
    branch = jnp.where(feasible, best_feasible, best_raw)
    J = jnp.where(feasible, jnp.min(ev.J, axis=-1), jnp.inf)
    take = lambda a: jnp.take_along_axis(a, branch[..., None], axis=-1)[..., 0]  # noqa: E731
    metrics = jax.tree.map(take, ev.metrics)
    return J, feasible, branch, metrics, ph.take_branch(ev.curves, branch)


def eps_bounds(start, goal, low: float = EPS_LOW, high: float = EPS_HIGH):
    """The paper's search box ``eps in [d/15, 2d/3]`` per locus, ``d = |p_s p_f|``.

    Returns:
      ``(lower, upper)``, each ``(..., 2)``.
    """
    start = jnp.asarray(start)
    goal = jnp.asarray(goal, start.dtype)
    d = jnp.hypot(goal[..., 0] - start[..., 0], goal[..., 1] - start[..., 1])
    lower = jnp.stack([d * low, d * low], axis=-1)
    upper = jnp.stack([d * high, d * high], axis=-1)
    return lower, upper


def fitness_function(start, goal, params: ObjectiveParams, constraint=None, small: bool = False) -> Callable:
    """``eps (n_pop, 2) -> J (n_pop,)`` for one problem (what :func:`phjax.eda.minimize` takes)."""

    def fitness(eps):
        return candidate_fitness(start, goal, eps, params, constraint, small)[0]

    return fitness


def boundary_vaccine(start, goal, params: ObjectiveParams, lower, upper, max_factor: float = 2.0):
    r"""The vaccine from system information (Sec. 2.3, 6)): raise ``eps`` at a violating end.

    The curvature at each end of each of the four branches is a closed form of the curve's
    coefficients (no search), so it is cheap system information.  When **every** branch has
    :math:`|\kappa| > \kappa_{max}` at the start (end), the candidate is certainly infeasible and
    the end curvature of a PH quintic falls as its tangent leg grows (roughly
    :math:`|\kappa(0)| \propto 1/\varepsilon_0^2` for a fixed turn), so the vaccine scales
    ``eps0`` (``eps1``) by :math:`\min(\sqrt{\min_b|\kappa_b|/\kappa_{max}},\ \text{max\_factor})`
    and clips to the box.  Other genes are left unchanged, so a vaccinated ``eps`` is never
    smaller than the original (tested).

    Returns:
      ``vaccine(eps (n, 2)) -> eps' (n, 2)``.
    """

    def vaccine(eps):
        st = jnp.asarray(start, eps.dtype)
        gl = jnp.asarray(goal, eps.dtype)
        curves = ph._from_poses(st, gl, eps[..., 0], eps[..., 1])
        # kappa = 2 n / sigma^2 at t = 0 and t = 1 from the power-basis coefficients (closed form)
        n, sig = ph._curv_polys(curves)
        n1, s1 = sum(n), sum(sig)
        k_end = jnp.stack([2.0 * n[0] / (sig[0] * sig[0]), 2.0 * n1 / (s1 * s1)], axis=-1)  # (n, 4, 2)
        k_end = jnp.where(jnp.isfinite(k_end) & curves.valid[..., None], jnp.abs(k_end), 0.0)
        k_min = jnp.min(k_end, axis=-2)  # (n, 2): the most lenient branch at each end
        kmax = jnp.asarray(params.kappa_max, eps.dtype)[..., None]
        factor = jnp.clip(jnp.sqrt(k_min / kmax), 1.0, max_factor)
        return jnp.clip(eps * factor, lower, upper)

    return vaccine


def _describe_pose(x) -> str:  # pragma: no cover - used in messages
    return np.array2string(np.asarray(x), precision=4, separator=", ")


#: :func:`candidate_fitness` compiled once per shape: a whole population ``(n_pop, 2)`` (or any
#: batch) times the four branches in one call, e.g. ``evaluate(start, goal, eps, params)``.
evaluate = jax.jit(candidate_fitness, static_argnames=("constraint",))
