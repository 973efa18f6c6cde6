r"""Spatial planning: curvature-, torsion- and climb-bounded PH quintic paths through the problem
interface (:class:`phjax.eda.Problem`).

For a start and goal pose ``(x, y, z, heading, flight_path_angle)`` the genes are
``(eps0, eps1, phi0, phi2)``: the tangent lengths in the paper's box ``[d/15, 2d/3]`` (``d`` the 3D
distance) and the two free angles of the spatial Hermite family (:func:`phjax.spatial.hermite`)
in ``[-pi/2, 3pi/2]``, a full turn with the planar members ``0`` and ``pi`` inside.  The cost is
:func:`phjax.objective.path_cost` (``J = lam1 s + lam2 E``, eq. 19) subject to
``max kappa <= kappa_max``, ``gamma_min <= gamma(t) <= gamma_max`` and optionally
``max |tau| <= torsion_max``; every constraint is graded in the violation ``v`` so that the
improved EDA's feasibility rules walk toward a small feasible set.  The planar planner's vaccine
and end-curvature projection are closed forms of the planar construction and have no spatial
counterpart here, so the spatial problem has neither hook.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import eda
from phjax import objective as obj
from phjax._entry import entry_point, one_problem
from phjax.spatial import _geometry as G

__all__ = ["SpatialPlanResult", "SpatialConstraints", "SpatialSettings", "plan", "plan_one", "spatial_problem",
           "constraint_violation", "PHI_LOW", "PHI_HIGH"]

#: Box of the free angles (radians): a full turn, with the planar members 0 and pi inside.
PHI_LOW, PHI_HIGH = -0.5 * math.pi, 1.5 * math.pi


class SpatialConstraints(NamedTuple):
    """Numeric bounds of a spatial plan (arrays: a batch of problems may differ in each).

    Attributes:
      kappa_max: curvature bound (1/length unit).
      gamma_min, gamma_max: climb (flight-path) angle bounds (radians).
      torsion_max: ``max |tau|`` bound; ``+inf`` when not bounded.
    """

    kappa_max: jax.Array
    gamma_min: jax.Array
    gamma_max: jax.Array
    torsion_max: jax.Array


class SpatialPlanResult(NamedTuple):
    """Result of :func:`plan`; every field has the problems' batch shape ``B`` in front.

    Attributes:
      eps: ``B + (2,)`` tangent lengths ``(eps0, eps1)``.  phi: ``B + (2,)`` free angles ``(phi0, phi2)``.
      curve: :class:`phjax.spatial.SpatialPHQuintic` with batch ``B``.
      J: ``B`` objective ``lam1 s + lam2 E`` (``inf`` when infeasible).
      length, max_curvature, max_torsion, energy: ``B`` measures of ``curve``.
      climb_range: ``B + (2,)`` ``(min, max)`` climb angle along ``curve`` (radians).
      feasible: ``B`` bool: every bound met.
      history_f: ``B + (n_gen + 1,)`` best ``J`` per generation.
      history_x: ``B + (n_gen + 1, n_pop, 4)`` the populations (genes ``eps0, eps1, phi0, phi2``).
      n_evals: ``B`` fitness evaluations.  start, goal: ``B + (5,)`` the poses.
      objective: the :class:`phjax.ObjectiveParams` (``lam1, lam2, kappa_max``).
      constraints: the :class:`SpatialConstraints`.
    """

    eps: jax.Array
    phi: jax.Array
    curve: G.SpatialPHQuintic
    J: jax.Array
    length: jax.Array
    max_curvature: jax.Array
    max_torsion: jax.Array
    climb_range: jax.Array
    energy: jax.Array
    feasible: jax.Array
    history_f: jax.Array
    history_x: jax.Array
    n_evals: jax.Array
    start: jax.Array
    goal: jax.Array
    objective: obj.ObjectiveParams
    constraints: SpatialConstraints

    def to_dict(self) -> dict:
        """Every field as plain values (NumPy arrays, 0-d as Python numbers), ``curve`` as its
        ``control_points (B, 6, 3)`` and ``valid``; :func:`phjax.jsonable` makes it JSON-ready."""
        from phjax import _results

        out = _results.plain(self._replace(curve=None))
        out["curve"] = {"control_points": np.asarray(G.control_points(self.curve)),
                        "valid": _results.plain(self.curve.valid)}  # fmt: skip
        return out


@dataclasses.dataclass(frozen=True)
class SpatialSettings:
    """Static settings of a spatial plan (a jit static argument).

    Attributes:
      algorithm: the EDA (:func:`phjax.eda.make`).
      torsion: the torsion is bounded (formed in the fitness).
      bounds: the eps box as fractions of ``d``.
    """

    algorithm: eda.Algorithm
    torsion: bool = False
    bounds: tuple[float, float] = (obj.EPS_LOW, obj.EPS_HIGH)


def _evaluate(start, goal, x, objective: obj.ObjectiveParams, cons: SpatialConstraints, torsion: bool):
    """``(J, v, metrics)`` of genes ``x (n, 4)``: the cost where every bound holds (else ``inf``)
    and the summed violation: relative curvature (and torsion) excess plus climb excess in
    radians (``inf`` for an invalid curve)."""
    c = G.from_poses_unchecked(start, goal, x[..., 0], x[..., 1], x[..., 2], x[..., 3])
    m = G.metrics_unchecked(c, torsion=torsion)
    raw = obj.path_cost(m.length, m.energy, objective)
    v = constraint_violation(m, cons, torsion)
    ok = m.valid & jnp.isfinite(raw) & jnp.isfinite(v)
    feasible = ok & (v == 0)
    return jnp.where(feasible, raw, jnp.inf), jnp.where(ok, v, jnp.inf), m


def constraint_violation(m: G.SpatialMetrics, cons: SpatialConstraints, torsion: bool = False) -> jax.Array:
    r"""The graded violation of the bounds by curves of measures ``m``: the relative curvature
    excess :math:`\max(\kappa_{max}(c)/\kappa_{max} - 1, 0)`, the climb excess in radians on both
    sides and, with ``torsion``, the relative torsion excess; 0 exactly when every bound holds."""
    v = (jnp.maximum(m.max_curvature / cons.kappa_max - 1.0, 0.0) + jnp.maximum(cons.gamma_min - m.climb_min, 0.0)
         + jnp.maximum(m.climb_max - cons.gamma_max, 0.0))  # fmt: skip
    if torsion:
        v = v + jnp.maximum(m.max_torsion / cons.torsion_max - 1.0, 0.0)
    return v


def spatial_problem(start, goal, objective: obj.ObjectiveParams, cons: SpatialConstraints,
                    settings: SpatialSettings) -> eda.Problem:  # fmt: skip
    """The spatial planning problem of one pose pair (``start``, ``goal`` of shape ``(5,)``;
    traceable) as an :class:`phjax.eda.Problem` over ``(eps0, eps1, phi0, phi2)``; the fitness
    returns the curve measures as auxiliary data."""
    d = jnp.sqrt(jnp.sum((goal[:3] - start[:3]) ** 2))
    b0, b1 = settings.bounds
    lower = jnp.stack([b0 * d, b0 * d, jnp.asarray(PHI_LOW, d.dtype), jnp.asarray(PHI_LOW, d.dtype)])
    upper = jnp.stack([b1 * d, b1 * d, jnp.asarray(PHI_HIGH, d.dtype), jnp.asarray(PHI_HIGH, d.dtype)])

    def fitness(x):
        J, v, m = _evaluate(start, goal, x, objective, cons, settings.torsion)
        return J, v, m

    return eda.Problem(lower, upper, fitness)


def plan_one(start, goal, key, objective: obj.ObjectiveParams, cons: SpatialConstraints, params,
             settings: SpatialSettings) -> SpatialPlanResult:  # fmt: skip
    """Plan one problem (poses of shape ``(5,)``); unchecked and traceable (:func:`plan` vmaps it)."""
    problem = spatial_problem(start, goal, objective, cons, settings)
    res = eda.minimize(key, problem, settings.algorithm, params, predraw=False)
    x = res.x
    curve = G.from_poses_unchecked(start, goal, x[0], x[1], x[2], x[3])
    m = res.aux
    if not settings.torsion:  # the torsion was not formed in the search: measure the result's
        m = m._replace(max_torsion=G.max_abs_torsion_unchecked(curve))
    feasible = res.feasible & jnp.isfinite(res.f)
    return SpatialPlanResult(
        x[:2], x[2:], curve, jnp.where(feasible, res.f, jnp.inf), m.length, m.max_curvature, m.max_torsion,
        jnp.stack([m.climb_min, m.climb_max]), m.energy, feasible, res.history_f, res.history_x, res.n_evals,
        start, goal, objective, cons,
    )  # fmt: skip


@entry_point(static_argnames=("settings", "batch", "split_key"), latency_bound=one_problem)
def _plan_batch(start, goal, weights, key, params, *, settings: SpatialSettings, batch, split_key):
    """Broadcast to ``batch``, derive the keys, vmap :func:`plan_one`, reshape back: one compiled
    call.  ``weights``: ``(..., 7)`` = ``lam1, lam2, kappa_max, gamma_min, gamma_max, torsion_max``
    and a spare column."""
    dtype = start.dtype
    size = math.prod(batch)
    flat = lambda x, tail: jnp.broadcast_to(jnp.asarray(x, dtype), batch + tail).reshape((size,) + tail)  # noqa: E731
    if split_key:
        keys = key[None] if batch == () else jax.random.split(key, size)
    else:
        keys = key.reshape((size,) + (() if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key.shape[-1:]))
    w = flat(weights, (6,))
    objective = obj.ObjectiveParams(w[:, 0], w[:, 1], w[:, 2])
    cons = SpatialConstraints(w[:, 2], w[:, 3], w[:, 4], w[:, 5])
    params = eda.EDAParams(*(jnp.asarray(p, dtype) for p in params))

    def one(s, g, k, o, c):
        return plan_one(s, g, k, o, c, params, settings)

    out = jax.vmap(one)(flat(start, (5,)), flat(goal, (5,)), keys, objective, cons)
    return jax.tree.map(lambda a: a.reshape(batch + a.shape[1:]), out)


def plan(
    start,
    goal,
    *,
    kappa_max,
    climb=(-math.pi / 2, math.pi / 2),
    torsion_max=None,
    key=None,
    seed: int | None = None,
    params: eda.EDAParams | None = None,
    lam1=0.008,
    lam2=40.0,
    n_pop: int = 20,
    n_gen: int = 20,
    n_intervals: int = 10,
    n_local: int | None = None,
    stall: int | None = None,
    variant: str = eda.DEFAULT_VARIANT,
    bounds: tuple[float, float] = (obj.EPS_LOW, obj.EPS_HIGH),
) -> SpatialPlanResult:
    r"""Plan curvature-, climb- and (optionally) torsion-bounded spatial PH quintic paths.

    Minimises :math:`J = \lambda_1 s + \lambda_2 E` (:func:`phjax.objective.path_cost`) over
    ``(eps0, eps1, phi0, phi2)`` (module docstring) subject to :math:`\max\kappa \le \kappa_{max}`,
    :math:`\gamma_{min} \le \gamma(t) \le \gamma_{max}` and :math:`\max|\tau| \le \tau_{max}`,
    with the extrema of :func:`phjax.spatial.metrics`.  The whole batch is one compiled call.

    Args:
      start, goal: ``(..., 5)`` poses ``(x, y, z, heading, flight_path_angle)`` (radians); leading
        axes broadcast to ``B``.
      kappa_max: curvature bound (> 0), scalar or broadcastable to ``B``.
      climb: ``(gamma_min, gamma_max)`` climb-angle bounds in radians, ``-pi/2 <= gamma_min < gamma_max
        <= pi/2``, scalars or broadcastable to ``B``; the poses' own flight-path angles must lie inside.
      torsion_max: optional ``max |tau|`` bound (> 0), scalar or broadcastable to ``B``.
      key / seed: PRNG key (default ``jax.random.key(0)``), one key (split over ``B``) or a key
        array of shape ``B``; or an integer ``seed``.
      params: :class:`phjax.EDAParams`.  lam1, lam2: the objective's weights (>= 0).
      n_pop, n_gen, n_intervals, n_local, stall, variant: the EDA (:func:`phjax.eda.make`); the
        default population and generations are twice the planar planner's (four genes, not two).
      bounds: the eps box as fractions of ``d = |p_f - p_s|`` (3D distance).

    Returns:
      :class:`SpatialPlanResult` with batch shape ``B``; a plan reported feasible meets every bound.

    Example:
      >>> r = plan([0., 0., 0., 0., 0.], [400., 300., 60., 1.57, 0.1], kappa_max=0.01, climb=(-0.2, 0.2))
      >>> bool(r.feasible), r.phi.shape
      (True, (2,))
    """
    key = V.prng_key(key, seed)
    params = eda.EDAParams() if params is None else params
    if not isinstance(params, eda.EDAParams):
        raise ValueError(f"params must be an EDAParams, got {type(params).__name__}")
    algorithm = _algorithm(variant, n_pop, n_gen, n_intervals, n_local, stall)
    start = V.as_float_host("start", start)
    goal = V.as_float_host("goal", goal, start.dtype)
    dtype = start.dtype
    for name, x in (("start", start), ("goal", goal)):
        V.check_trailing(name, x, 5)
        V.check_finite(name, x)
    try:
        climb_lo, climb_hi = climb
    except (TypeError, ValueError):
        raise ValueError(f"climb must be a pair (gamma_min, gamma_max) in radians, got {climb!r}") from None
    fields = {"kappa_max": kappa_max, "lam1": lam1, "lam2": lam2, "climb[0]": climb_lo, "climb[1]": climb_hi,
              "torsion_max": math.inf if torsion_max is None else torsion_max}  # fmt: skip
    vals = {k: V.as_float_host(k, v, dtype) for k, v in fields.items()}
    V.check_positive("kappa_max", vals["kappa_max"])
    V.check_nonnegative("lam1", vals["lam1"])
    V.check_nonnegative("lam2", vals["lam2"])
    V.check_positive("torsion_max", vals["torsion_max"], allow_inf=torsion_max is None)
    _check_climb(start, goal, vals["climb[0]"], vals["climb[1]"])
    b0, b1 = (float(b) for b in bounds)
    if not (0 < b0 < b1 and np.isfinite(b1)):
        raise ValueError(f"bounds must satisfy 0 < bounds[0] < bounds[1], got {bounds!r}")
    algorithm.check_params(params)
    try:
        batch = tuple(np.broadcast_shapes(start.shape[:-1], goal.shape[:-1], *(np.shape(v) for v in vals.values())))
    except ValueError:
        raise ValueError(f"start, goal and the bounds' batch shapes must broadcast, got start {start.shape[:-1]}, "
                         f"goal {goal.shape[:-1]}, "
                         + ", ".join(f"{k} {np.shape(v)}" for k, v in vals.items())) from None  # fmt: skip
    if V.is_concrete(start) and V.is_concrete(goal):
        same = np.all(np.asarray(start)[..., :3] == np.asarray(goal)[..., :3], axis=-1)
        if np.any(same):
            raise ValueError(f"start and goal positions must differ, both are {np.asarray(start)[..., :3][same]}")
    if key is None:
        key = jax.random.key(0)
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    key_shape = tuple(key.shape if typed else key.shape[:-1])
    if key_shape != () and key_shape != batch:
        raise ValueError(f"key must be one key or a key array of shape {batch}, got {key_shape}")
    order = ("lam1", "lam2", "kappa_max", "climb[0]", "climb[1]", "torsion_max")
    weights = jnp.stack(jnp.broadcast_arrays(*(jnp.asarray(vals[k], dtype) for k in order)), axis=-1)
    settings = SpatialSettings(algorithm, torsion_max is not None, (b0, b1))
    packed = tuple(jnp.asarray(p, dtype) for p in params)
    return _plan_batch(start, goal, weights, key, packed, settings=settings, batch=batch, split_key=key_shape == ())


def _check_climb(start, goal, lo, hi) -> None:
    """ValueError naming ``climb`` when the bounds are out of order or outside [-pi/2, pi/2], or a
    pose's flight-path angle lies outside them (no path can then meet them)."""
    if not all(V.is_concrete(x) for x in (start, goal, lo, hi)):
        return
    lo_, hi_ = np.asarray(lo), np.asarray(hi)
    half = math.pi / 2 + 1e-12
    if np.any(lo_ >= hi_) or np.any(lo_ < -half) or np.any(hi_ > half):
        raise ValueError(f"climb must satisfy -pi/2 <= gamma_min < gamma_max <= pi/2, got ({lo_}, {hi_})")
    for name, pose in (("start", start), ("goal", goal)):
        g = np.asarray(pose)[..., 4]
        if np.any(g < lo_ - 1e-12) or np.any(g > hi_ + 1e-12):
            raise ValueError(f"{name} flight-path angle {g} lies outside climb ({lo_}, {hi_}): no path can meet it")


@lru_cache(maxsize=64)
def _algorithm(variant, n_pop, n_gen, n_intervals, n_local, stall) -> eda.Algorithm:
    return eda.make(variant, n_pop=n_pop, n_gen=n_gen, n_intervals=n_intervals, n_local=n_local, stall=stall)
