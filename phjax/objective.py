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
from phjax import eda, ph
from phjax import obstacles as _obstacles
from phjax._entry import entry_point

__all__ = [
    "ObjectiveParams",
    "candidate_fitness",
    "branch_objective",
    "best_branch",
    "chosen_branches",
    "all_branches",
    "evaluate",
    "eps_bounds",
    "fitness_function",
    "planning_problem",
    "clearance_constraint",
    "PlanObstacles",
    "obstacle_clearance",
    "clearance_deficit",
    "constraint_violation",
    "curvature_violation",
    "boundary_vaccine",
    "end_curvature_projection",
    "end_curvature_branches",
    "check_objective_params",
    "path_cost",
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


def path_cost(length, energy, params: ObjectiveParams):
    r"""The planning cost :math:`J = \lambda_1 s + \lambda_2 E` (eq. 19), ``+inf`` where it is not
    finite.  The one place this formula is written; every capability (planner, re-planner's
    segments, fleet, sweep) scores its paths with it.

    Args:
      length, energy: arc length ``s`` and bending energy ``E`` (any shape).
      params: :class:`ObjectiveParams`; ``lam1`` and ``lam2`` broadcast against ``length``.
    """
    length = jnp.asarray(length)
    lam1 = jnp.asarray(params.lam1, length.dtype)
    lam2 = jnp.asarray(params.lam2, length.dtype)
    raw = lam1 * length + lam2 * energy
    return jnp.where(jnp.isfinite(raw), raw, jnp.inf)


class PlanObstacles(NamedTuple):
    """The circular obstacles of one planning problem, as data (arrays, traced or not).

    The UAV leaves the start at time 0 and flies at constant ``speed``; obstacle ``k`` is at
    ``center[k] + velocity[k] * tau`` at time ``tau`` (:func:`phjax.obstacles.closest_approach`).
    A plain 3-tuple ``(center, radius, clearance)`` is a set of static circles.

    Attributes:
      center: ``(K, 2)`` centres at time 0.
      radius: ``(K,)`` radii.
      clearance: ``()`` required clearance from every circle (the safety radius ``R_s``).
      velocity: ``(K, 2)`` velocities, or None (static).
      speed: ``()`` UAV speed, or None: no time model, only static obstacles (``+inf`` likewise).
    """

    center: jax.Array
    radius: jax.Array
    clearance: jax.Array
    velocity: jax.Array | None = None
    speed: jax.Array | None = None


def obstacle_clearance(curves: ph.PHQuintic, obstacles: PlanObstacles):
    """Smallest clearance of ``curves`` (batch ``B``) over the problem's obstacles, shape ``B``.

    :func:`phjax.obstacles.min_flight_clearance` of a flight from time 0 at ``obstacles.speed``.
    Without a time model (``speed`` None or not finite) a static set is measured as is and a
    non-zero velocity gives ``-inf`` (the flag of an unmeasurable flight: never feasible, never NaN).
    """
    obstacles = PlanObstacles(*obstacles)
    dtype = curves.dtype
    center = jnp.asarray(obstacles.center, dtype)
    velocity = jnp.zeros_like(center) if obstacles.velocity is None else jnp.asarray(obstacles.velocity, dtype)
    speed = jnp.asarray(jnp.inf if obstacles.speed is None else obstacles.speed, dtype)
    timed = jnp.isfinite(speed) & (speed > 0)
    obs = _obstacles.Obstacle(center, jnp.asarray(obstacles.radius, dtype), velocity)
    cl = _obstacles.min_flight_clearance(curves, obs, jnp.where(timed, speed, 1.0))
    return jnp.where(~timed & jnp.any(velocity != 0), -jnp.inf, cl)


def clearance_deficit(clearance, required, scale):
    r"""The graded obstacle violation :math:`\max(c_{req} - c, 0) / L`: how far ``clearance`` falls
    short of ``required``, in units of the problem's length scale ``scale`` (the start-goal
    distance ``d``), so that it adds to the relative curvature excess.  ``inf`` for ``clearance =
    -inf`` (an invalid curve); the one place this formula is written."""
    return jnp.maximum(required - clearance, 0.0) / scale


class _Eval(NamedTuple):
    J: jax.Array  # (..., 4) objective per branch, inf when infeasible
    raw: jax.Array  # (..., 4) objective per branch ignoring feasibility
    feasible: jax.Array  # (..., 4)
    metrics: ph.CurveMetrics  # (..., 4)
    curves: ph.PHQuintic  # (..., 4)
    clearance: jax.Array | None = None  # (..., 4) smallest obstacle clearance (with obstacles)
    deficit: jax.Array | None = None  # (..., 4) clearance_deficit (with obstacles)


def _side_conditions(curves, start, goal, obstacles, constraint, shape):
    """``(ok, clearance, deficit)`` per branch: the clearance from the obstacles (``>= required``)
    and the extra ``constraint`` mask, ANDed (``ok``, shape ``shape``); ``clearance`` and its
    :func:`clearance_deficit` (scale ``d = |p_s p_f|``) are None without obstacles."""
    ok = jnp.ones(shape, bool)
    cl = deficit = None
    if obstacles is not None:
        obstacles = PlanObstacles(*obstacles)
        cl = obstacle_clearance(curves, obstacles)
        required = jnp.asarray(obstacles.clearance, start.dtype)
        d = jnp.hypot(goal[..., 0] - start[..., 0], goal[..., 1] - start[..., 1])[..., None]
        deficit = clearance_deficit(cl, required, d)
        ok = ok & (cl >= required)
    if constraint is not None:
        ok = ok & jnp.broadcast_to(jnp.asarray(constraint(curves), bool), shape)
    return ok, cl, deficit


def branch_objective(start, goal, eps, params: ObjectiveParams, constraint=None, small: bool = False,
                     obstacles=None) -> _Eval:  # fmt: skip
    """Objective and feasibility of all four branches (unchecked, traceable).

    Args:
      start, goal: ``(..., 3)`` poses ``(x, y, heading rad)``.
      eps: ``(..., 2)`` tangent lengths ``(eps0, eps1)``.
      params: :class:`ObjectiveParams` (leaves broadcast against the batch).
      constraint: optional ``curves -> bool (..., 4)`` mask, ANDed with the curvature bound.
      small: evaluate with ``phjax.ph.metrics(..., small=True)`` (same measures, unrolled loops: faster
        for a few curves per call, see :data:`phjax.ph.SMALL_BATCH`).
      obstacles: optional :class:`PlanObstacles` shared by the batch: a branch is feasible only if
        :func:`obstacle_clearance` ``>= obstacles.clearance``; its :func:`clearance_deficit`
        (scale ``d = |p_s p_f|``) grades the violation (:func:`constraint_violation`).

    Returns:
      ``_Eval(J, raw, feasible, metrics, curves, clearance, deficit)``, each with batch shape
      ``(..., 4)`` (the last two None without obstacles).
    """
    eps = jnp.asarray(eps)
    start = jnp.asarray(start, eps.dtype)
    goal = jnp.asarray(goal, eps.dtype)
    curves = ph.from_poses(start, goal, eps[..., 0], eps[..., 1])
    m = ph.metrics(curves, small=small)
    weights = ObjectiveParams(*(jnp.asarray(w, eps.dtype)[..., None] for w in params))
    kmax = weights.kappa_max
    raw = path_cost(m.length, m.energy, weights)
    others, cl, deficit = _side_conditions(curves, start, goal, obstacles, constraint, raw.shape)
    feas = m.valid & (m.max_curvature <= kmax) & jnp.isfinite(raw) & others
    J = jnp.where(feas, raw, jnp.inf)
    return _Eval(J, raw, feas, m, curves, cl, deficit)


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
    metrics = jax.tree.map(lambda a: _take(a, branch), ev.metrics)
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


#: Relative margin, in units of the machine epsilon, by which the screened fitness shrinks
#: :func:`phjax.ph.abs_curvature_lower_bound` before it rules a branch out: the bound is one of
#: the certified maximum's own terms, and the margin keeps the ruling safe whatever the
#: compiler's rounding of that term in another fusion.
SCREEN_MARGIN = 8.0


def screened_objective(start, goal, eps, params: ObjectiveParams, constraint=None, obstacles=None):
    r"""``(J, v, branch, metrics, clearance)`` of candidates ``eps`` (``clearance`` the chosen
    branch's, None without obstacles), equal to :func:`best_branch` and
    :func:`constraint_violation` of :func:`branch_objective` bit for bit, with the certified
    maximum curvature computed only for the branches whose answer depends on it.

    Everything but the maximum curvature (length, energy, clearance, the ``constraint``) comes from
    :func:`phjax.ph.screening_metrics` for all four branches; its iteration-free lower bound ``L``
    of the maximum rules out a branch with ``L > kappa_max``.  Then, per candidate:

    1. ``p``, the branch of smallest raw ``J`` that ``L`` does not rule out (else the branch of
       smallest violation bound), gets its certified maximum (one branch in four).  If it is
       feasible it is the chosen branch: every branch of smaller ``J`` is ruled out, so
       ``J``, ``v = 0``, the branch and its measures are those of the full evaluation.
    2. Otherwise the other branches that can decide the result get theirs
       (:func:`phjax.ph.max_curvature_where`, gathered over the whole batch): those ``L`` does
       not rule out (they may be feasible), those whose violation bound ``max(L / kappa_max - 1,
       0) + deficit`` is at most ``p``'s violation (they may give the smallest), and the branch
       of smallest raw ``J`` (its measures describe an infeasible candidate).  A branch left out
       cannot change ``J``, ``v`` or the branch, so the result is again the full one.

    In the planner's populations about three candidates in four are settled by step 1, so the
    root chain runs on about a third of the branches.
    """
    eps = jnp.asarray(eps)
    start = jnp.asarray(start, eps.dtype)
    goal = jnp.asarray(goal, eps.dtype)
    curves = ph.from_poses(start, goal, eps[..., 0], eps[..., 1])
    m = ph.screening_metrics(curves)
    weights = ObjectiveParams(*(jnp.asarray(w, eps.dtype)[..., None] for w in params))
    kmax = weights.kappa_max
    raw = path_cost(m.length, m.energy, weights)
    others, cl, deficit = _side_conditions(curves, start, goal, obstacles, constraint, raw.shape)
    lower = m.max_curvature * (1.0 - SCREEN_MARGIN * float(jnp.finfo(eps.dtype).eps))
    base = m.valid & jnp.isfinite(raw)
    possible = base & others & (lower <= kmax)
    bound = jnp.maximum(lower / kmax - 1.0, 0.0) + (0.0 if deficit is None else deficit)
    bound_ok = base & jnp.isfinite(bound)

    # 1. the most promising branch of each candidate
    p = jnp.where(jnp.any(possible, axis=-1), jnp.argmin(jnp.where(possible, raw, jnp.inf), axis=-1),
                  jnp.argmin(jnp.where(bound_ok, bound, jnp.inf), axis=-1))  # fmt: skip
    k_p = ph.max_curvature(ph.take_branch(curves, p))
    is_p = jnp.arange(4) == p[..., None]
    kappa = jnp.where(is_p, k_p[..., None], jnp.inf)
    feasible_p = _take(possible, p) & (k_p <= kmax[..., 0])
    excess_p = jnp.maximum(k_p / kmax[..., 0] - 1.0, 0.0) + (0.0 if deficit is None else _take(deficit, p))
    v_p = jnp.where(_take(base, p) & jnp.isfinite(excess_p), excess_p, jnp.inf)

    # 2. the branches that can still decide an unsettled candidate
    best_raw = jnp.argmin(raw, axis=-1)
    need = (~feasible_p[..., None] & ~is_p
            & (possible | (bound_ok & (bound <= v_p[..., None])) | (jnp.arange(4) == best_raw[..., None])))  # fmt: skip
    kappa = jnp.where(need, ph.max_curvature_where(curves, need), kappa)

    metrics = m._replace(max_curvature=kappa)
    feas = base & (kappa <= kmax) & others
    ev = _Eval(jnp.where(feas, raw, jnp.inf), raw, feas, metrics, curves, None, deficit)
    J, _, branch, met, _ = best_branch(ev)
    return J, constraint_violation(ev, params), branch, met, None if cl is None else _take(cl, branch)


def fitness_function(start, goal, params: ObjectiveParams, constraint=None, small: bool = False,
                     graded: bool = False, aux: bool = False, obstacles=None) -> Callable:  # fmt: skip
    """``eps (n_pop, 2) -> J (n_pop,)`` for one problem (what :func:`phjax.eda.minimize` takes).

    With ``graded`` it returns ``(J, v)``: ``v`` (:func:`constraint_violation`: the curvature
    excess plus, with ``obstacles``, the clearance deficit) ranks the infeasible candidates, so
    that ``variant="improved"`` can walk toward a feasible set too small for its samples to hit
    and out of the obstacles (Deb's feasibility rules).  With ``aux`` it returns
    ``(J, v or None, (branch, metrics))``: the chosen branch and its
    :class:`phjax.ph.CurveMetrics` as the fitness's auxiliary data (:class:`phjax.eda.Problem`),
    which the optimiser returns for its best, so the planner does not evaluate it again; with
    ``obstacles`` the aux is ``(branch, metrics, clearance)``, the chosen branch's clearance.
    ``obstacles``: None or a :class:`PlanObstacles` (:func:`branch_objective`).  Unless ``small``
    the values come from :func:`screened_objective` (the same bits, the root chain of the
    certified curvature only where it decides).
    """

    def fitness(eps):
        if small:  # a few curves: the full evaluation (gathering would cost more than it saves)
            ev = branch_objective(start, goal, eps, params, constraint, small, obstacles)
            J, _, branch, metrics, _ = best_branch(ev)
            v = constraint_violation(ev, params)
            clearance = None if ev.clearance is None else _take(ev.clearance, branch)
        else:
            J, v, branch, metrics, clearance = screened_objective(start, goal, eps, params, constraint, obstacles)
        v = v if graded else None
        if aux:
            extra = () if clearance is None else (clearance,)
            return J, v, (branch, metrics, *extra)
        return (J, v) if graded else J

    return fitness


def _take(per_branch, branch):
    """The entry of ``per_branch (..., 4)`` at ``branch (...)``."""
    return jnp.take_along_axis(per_branch, branch[..., None], axis=-1)[..., 0]


def clearance_constraint(centers, radii, clearance, constraint=None) -> Callable:
    """``curves (..., 4) -> bool (..., 4)``: clear of static circles by ``clearance``, and ``constraint``.

    A branch passes when :func:`phjax.obstacles.min_clearance` over the ``K`` circles
    ``centers (K, 2)``, ``radii (K,)`` is ``>= clearance`` (paper constraint 3 with
    ``clearance = R_s``) and, if given, the extra ``constraint`` holds.  A feasibility mask, not
    graded, for composing a ``constraint`` callable; the planner takes obstacles as data
    (:class:`PlanObstacles`, graded by :func:`clearance_deficit`) instead.
    """

    def clear(curves):
        ok = _obstacles.min_clearance(curves, centers, radii) >= clearance
        return ok if constraint is None else ok & jnp.asarray(constraint(curves), bool)

    return clear


def planning_problem(start, goal, params: ObjectiveParams, *, bounds=(EPS_LOW, EPS_HIGH), constraint=None,
                     obstacles=None, small: bool = False, graded: bool = True, vaccine: bool = True,
                     projection: bool = False) -> eda.Problem:  # fmt: skip
    """The single-UAV planning problem as an :class:`phjax.eda.Problem` (one problem: ``start``,
    ``goal`` of shape ``(3,)``; traceable).

    The box is :func:`eps_bounds` (``bounds`` as fractions of ``d``), the fitness
    :func:`fitness_function` (``graded``: with the curvature excess ``v``; the chosen branch and
    its measures as auxiliary data), the vaccine
    :func:`boundary_vaccine` and, with ``projection``, :func:`end_curvature_projection`.
    ``obstacles`` is None or a :class:`PlanObstacles` (or ``(centers (K, 2), radii (K,),
    clearance ())``: static circles), arrays traced or not: the feasibility then also requires
    the clearance, and ``graded`` grades its deficit (:func:`constraint_violation`).
    """
    obstacles = None if obstacles is None else PlanObstacles(*obstacles)
    lower, upper = eps_bounds(start, goal, *bounds)
    fitness = fitness_function(start, goal, params, constraint, small, graded=graded, aux=True, obstacles=obstacles)
    vac = boundary_vaccine(start, goal, params, lower, upper) if vaccine else None
    proj = end_curvature_projection(start, goal, params, lower, upper) if projection else None
    return eda.Problem(lower, upper, fitness, vac, proj)


def constraint_violation(ev, params: ObjectiveParams):
    r"""Constraint violation of candidates from their :func:`branch_objective` result ``ev``.

    The smallest violation over the four branches of the relative curvature excess
    :math:`\max(0, \max|\kappa_b| / \kappa_{max} - 1)` plus, with obstacles, the branch's
    :func:`clearance_deficit`, over the branches that are valid curves with a finite objective
    and violation (``inf`` when none is); 0 for a feasible candidate.  An extra ``constraint``
    callable is not graded: a branch within the bounds that fails it counts 0.

    Returns:
      ``(...)`` violation ``>= 0``.
    """
    kmax = jnp.asarray(params.kappa_max, ev.J.dtype)[..., None]
    excess = jnp.maximum(ev.metrics.max_curvature / kmax - 1.0, 0.0)
    if ev.deficit is not None:
        excess = excess + ev.deficit
    ok = ev.metrics.valid & jnp.isfinite(ev.raw) & jnp.isfinite(excess)
    v = jnp.min(jnp.where(ok, excess, jnp.inf), axis=-1)
    return jnp.where(jnp.any(ev.feasible, axis=-1), 0.0, v)


#: The former name of :func:`constraint_violation` (without obstacles, the curvature excess).
curvature_violation = constraint_violation


def end_curvature_branches(start, goal, eps, branch=None):
    """Signed ``(kappa(0), kappa(1))`` of the four branches for ``eps (..., 2)``, each ``(..., 4)``
    (order :data:`phjax.ph.BRANCHES`), NaN where the curve is invalid; with ``branch`` (an index
    into :data:`phjax.ph.BRANCHES`, traced or not) that branch's alone, each ``(..., 1)``.

    Closed forms of the preimage at the ends (:func:`phjax.ph.hermite_branch_parts`,
    :func:`phjax.ph.end_curvature_parts`): a few complex square roots per branch, no curve
    sampling, so the vaccine and the projection's Newton steps (with their Jacobian) stay small
    for the compiler as well as at run time.
    """
    eps = jnp.asarray(eps)
    st = jnp.asarray(start, eps.dtype)
    gl = jnp.asarray(goal, eps.dtype)
    w0x, w0y, w1x, w1y, w2x, w2y, ok = ph.hermite_branch_parts(st, gl, eps[..., 1], branch=branch)(eps[..., 0, None])
    k0 = ph.end_curvature_parts(w0x, w0y, w1x, w1y, ok)
    k1 = -ph.end_curvature_parts(w2x, w2y, w1x, w1y, ok)
    return k0, k1


def boundary_vaccine(start, goal, params: ObjectiveParams, lower, upper, max_factor: float = 2.0):
    r"""The vaccine from system information (Sec. 2.3, 6)): raise ``eps`` at a violating end.

    The curvature at each end of each of the four branches is a closed form of ``eps``
    (:func:`end_curvature_branches`, no search), so it is cheap system information.  When
    **every** branch has :math:`|\kappa| > \kappa_{max}` at the start (end), the candidate is
    certainly infeasible and the end curvature of a PH quintic falls as its tangent leg grows
    (roughly :math:`|\kappa(0)| \propto 1/\varepsilon_0^2` for a fixed turn), so the vaccine scales
    ``eps0`` (``eps1``) by :math:`\min(\sqrt{\min_b|\kappa_b|/\kappa_{max}},\ \text{max\_factor})`
    and clips to the box.  Other genes are left unchanged, so a vaccinated ``eps`` is never
    smaller than the original (tested).

    Returns:
      ``vaccine(eps (n, 2)) -> eps' (n, 2)``.
    """

    def vaccine(eps):
        k_end = jnp.stack(end_curvature_branches(start, goal, eps), axis=-1)  # (n, 4, 2)
        k_end = jnp.where(jnp.isfinite(k_end), jnp.abs(k_end), 0.0)  # invalid curves: NaN
        k_min = jnp.min(k_end, axis=-2)  # (n, 2): the most lenient branch at each end
        kmax = jnp.asarray(params.kappa_max, eps.dtype)[..., None]
        factor = jnp.clip(jnp.sqrt(k_min / kmax), 1.0, max_factor)
        return jnp.clip(eps * factor, lower, upper)

    return vaccine


#: Relative margin inside ``kappa_max`` at which :func:`end_curvature_projection` aims, by
#: ``dtype.itemsize >= 8``: more than the rounding bound of the certified maximum curvature at an
#: end point (a few ulps, times the ratio of the largest preimage coefficient to ``|w|`` there).
PROJECTION_MARGIN = {True: 2.0**-36, False: 2.0**-12}


def end_curvature_projection(start, goal, params: ObjectiveParams, lower, upper, steps: int = 8):
    r"""System information for ``variant="improved"``: the closed-form end curvatures.

    On the branch that is best at the current best ``x_b`` (the anchor,
    :func:`branch_objective`), the curvatures :math:`\kappa(0), \kappa(1)` are closed forms of
    ``eps`` (:func:`end_curvature_branches`).  A constrained optimum of eq. (19) usually has one
    or both of them at the bound, and there the EDA's surrogate (Newton) step and pattern move
    overshoot into the infeasible set.  ``project`` moves such a step back onto the bounds it
    violates (``steps`` Newton steps on :math:`|\kappa(0)| = \kappa_{max}` and/or
    :math:`|\kappa(1)| = \kappa_{max}`, the minimum-norm step for one bound, the 2 x 2 step for
    both, clipped to the box); a vertex row goes to the point where both bind.  Neither counts as
    an evaluation of the objective (no curve sampling, as for the vaccine); a step that is not
    finite leaves the point where it is.  The rows move together (a ``vmap`` of one Newton
    loop, on the anchor branch alone): one copy of the Newton step and its Jacobian for the
    compiler, and one loop's kernels per generation at run time.

    Returns:
      :class:`phjax.eda.Projection` for one problem (``start``, ``goal`` of shape ``(3,)``).
    """
    kmax = jnp.asarray(params.kappa_max)

    def ends(e, b):  # (kappa(0), kappa(1)) of branch b at e (2,): that branch alone
        return jnp.concatenate(end_curvature_branches(start, goal, e, branch=b))

    def anchor(xb, aux):  # the branch the best uses: from the fitness's aux, or evaluated
        if aux is not None:
            return aux[0]
        ev = branch_objective(start, goal, xb, params, small=True)
        return jnp.where(jnp.any(ev.feasible), jnp.argmin(ev.J), jnp.argmin(ev.raw))

    def newton(x, b, k_x, active):  # k_x: ends(x, b)
        # aim just inside the bound: the certified maximum curvature (phjax.ph.max_curvature) is
        # an upper bound that exceeds kappa_max by a few ulps at a point exactly on it
        k = kmax.astype(x.dtype) * (1.0 - PROJECTION_MARGIN[x.dtype.itemsize >= 8])
        target = jnp.sign(k_x) * k

        def step(_, e):  # one Newton step; a loop, not unrolled: one copy of the Jacobian to compile
            r = jnp.where(active, ends(e, b) - target, 0.0)
            jm = jax.jacfwd(ends)(e, b)
            det = jm[0, 0] * jm[1, 1] - jm[0, 1] * jm[1, 0]
            ok = jnp.isfinite(det) & (det != 0)
            both = jnp.stack([jm[1, 1] * r[0] - jm[0, 1] * r[1], jm[0, 0] * r[1] - jm[1, 0] * r[0]])
            both = both / jnp.where(ok, det, 1.0)
            g = jnp.where(active[0], jm[0], jm[1])
            one = jnp.where(active[0], r[0], r[1]) * g / jnp.maximum(jnp.sum(g * g), jnp.finfo(x.dtype).tiny)
            step = jnp.where(jnp.all(active), both, one)
            good = jnp.all(jnp.isfinite(step)) & jnp.any(active) & (ok | ~jnp.all(active))
            return jnp.where(good, jnp.clip(e - step, lower, upper), e)

        return jax.lax.fori_loop(0, steps, step, x)

    def project(b, x, vertex):
        def row(xr, vr):  # the rows move together (vmapped): one Newton loop for all of them
            k_x = ends(xr, b)
            return newton(xr, b, k_x, vr | (jnp.abs(k_x) > kmax.astype(xr.dtype)))

        return jax.vmap(row)(x, vertex)

    return eda.Projection(project, anchor)


def _describe_pose(x) -> str:  # pragma: no cover - used in messages
    return np.array2string(np.asarray(x), precision=4, separator=", ")


@entry_point
def all_branches(start, goal, eps, params: ObjectiveParams):
    """:func:`branch_objective` (no extra constraint) as one compiled call, an entry point whose
    program is kept with the compilation cache."""
    return branch_objective(start, goal, eps, params)


_best_branch = jax.jit(best_branch)


def chosen_branches(start, goal, eps, params: ObjectiveParams):
    """:func:`best_branch` of :func:`all_branches`: ``(J, feasible, branch, metrics, curve)`` of
    candidates ``eps (..., 2)``, e.g. a generation of a plan for its figures.  It runs
    :func:`all_branches`' compiled program (one per shape of ``eps``), so ``phjax plan`` evaluates
    a generation and the paper's printed ``eps`` (padded to a generation's shape) with one
    program, and the reduction over the branches as a small one of its own."""
    return _best_branch(all_branches(start, goal, eps, params))


#: :func:`candidate_fitness` compiled once per shape: a whole population ``(n_pop, 2)`` (or any
#: batch) times the four branches in one call, e.g. ``evaluate(start, goal, eps, params)``.
evaluate = jax.jit(candidate_fitness, static_argnames=("constraint",))
