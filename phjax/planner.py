r"""Single-UAV planning: the improved EDA (:mod:`phjax.eda`) on the objective.

For a start and goal pose, search the tangent lengths :math:`(\varepsilon_0, \varepsilon_1)` in
the paper's box :math:`[d/15, 2d/3]^2` (Sec. 2.3, 2)) that minimise
:math:`J = \lambda_1 s + \lambda_2 E` (eq. 19) subject to :math:`\max|\kappa| \le \kappa_{max}`,
with the boundary-curvature vaccine (Sec. 2.3, 6)).  One compiled call plans a whole batch of
problems (``vmap`` over problems and keys), and the same key gives the same plan bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache, lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import eda, ph
from phjax import objective as obj
from phjax import obstacles as _obstacles
from phjax._entry import entry_point, one_problem

__all__ = ["PlanResult", "PlanSettings", "plan", "plan_one", "check_obstacles"]


class PlanResult(NamedTuple):
    """Result of :func:`plan`; every field has the problems' batch shape ``B`` in front.

    Attributes:
      eps: ``B + (2,)`` optimised tangent lengths ``(eps0, eps1)`` (control-polygon legs).
      curve: :class:`phjax.PHQuintic` with batch ``B``: the chosen branch for ``eps``.
      branch: ``B`` index of that branch in :data:`phjax.ph.BRANCHES`.
      J: ``B`` objective ``lam1 s + lam2 E`` recomputed from ``eps`` (``inf`` when infeasible).
      length, max_curvature, energy: ``B`` measures of ``curve`` (reported also when infeasible).
      feasible: ``B`` bool: a branch with ``max |kappa| <= kappa_max`` (and the obstacle
        clearance, and ``constraint``) exists.
      history_f: ``B + (n_gen + 1,)`` best ``J`` after initialisation and after each generation.
      history_x: ``B + (n_gen + 1, n_pop, 2)`` the population of each generation.
      n_evals: ``B`` fitness evaluations spent.
      start, goal: ``B + (3,)`` the poses.  objective: the :class:`ObjectiveParams` used.
      clearance: ``B`` smallest clearance of ``curve`` from the obstacles along the flight
        (:func:`phjax.objective.obstacle_clearance`); ``+inf`` without obstacles.
    """

    eps: jax.Array
    curve: ph.PHQuintic
    branch: jax.Array
    J: jax.Array
    length: jax.Array
    max_curvature: jax.Array
    energy: jax.Array
    feasible: jax.Array
    history_f: jax.Array
    history_x: jax.Array
    n_evals: jax.Array
    start: jax.Array
    goal: jax.Array
    objective: obj.ObjectiveParams
    clearance: jax.Array

    def to_dict(self) -> dict:
        """Every field as plain values: NumPy arrays (0-d as Python numbers), ``curve`` as its
        ``control_points`` and ``valid``, ``objective`` as a dict.  :func:`phjax.jsonable` turns
        the arrays into lists for ``json.dumps``."""
        from phjax import _results

        return _results.plain(self)

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one row per problem (the batch flattened, C order): poses,
        ``eps0``, ``eps1``, ``branch``, ``J``, ``length``, ``max_curvature``, ``energy``,
        ``feasible``, ``clearance``, ``n_evals`` and the objective's weights.  ``ImportError`` without pandas."""
        from phjax import _results

        batch = np.shape(self.J)
        eps = np.asarray(self.eps)
        fields = {"start": self.start, "goal": self.goal, "eps0": eps[..., 0], "eps1": eps[..., 1]}
        fields.update({k: getattr(self, k) for k in ("branch", "J", "length", "max_curvature", "energy",
                                                      "feasible", "clearance", "n_evals")})  # fmt: skip
        fields.update({k: np.broadcast_to(np.asarray(v), batch) for k, v in self.objective._asdict().items()})
        pose = ("x", "y", "heading")
        cols = _results.columns(fields, len(batch), {"start": pose, "goal": pose})
        return _results.dataframe(cols, "problem")


@dataclasses.dataclass(frozen=True)
class PlanSettings:
    """The static settings of a plan, built once per call of :func:`plan` (a jit static argument).

    Attributes:
      algorithm: the EDA (:func:`phjax.eda.make`: variant and sizes).
      vaccine: use the boundary-curvature vaccine (and, for the improved variant, the
        end-curvature projection).
      constraint: optional ``curves (..., 4) -> bool`` extra feasibility.
      bounds: the box as fractions of ``d``.
    """

    algorithm: eda.Algorithm
    vaccine: bool = True
    constraint: object = None
    bounds: tuple[float, float] = (obj.EPS_LOW, obj.EPS_HIGH)

    def problem(self, start, goal, objective: obj.ObjectiveParams, small: bool, obstacles=None) -> eda.Problem:
        """The planning problem of one pose pair (:func:`phjax.objective.planning_problem`);
        ``obstacles`` is None or a :class:`phjax.objective.PlanObstacles`, data (traced)."""
        improved = self.algorithm.name == "improved"
        # the improved variant ranks infeasible candidates by their violation, curvature excess plus
        # clearance shortfall (Deb's rules), and projects its local steps onto the end-curvature
        # bounds; the paper's ranks by J
        return obj.planning_problem(start, goal, objective, bounds=self.bounds, constraint=self.constraint,
                                    obstacles=obstacles, small=small, graded=improved, vaccine=self.vaccine,
                                    projection=self.vaccine and improved)  # fmt: skip


def plan_one(start, goal, key, objective: obj.ObjectiveParams, params, settings: PlanSettings,
             small: bool = False, obstacles=None) -> PlanResult:  # fmt: skip
    """Plan one problem (``start``, ``goal`` of shape ``(3,)``); unchecked and traceable.

    ``obstacles``: None or a :class:`phjax.objective.PlanObstacles` (or ``(centers (K, 2), radii
    (K,), clearance ())``: static circles), data: a branch closer than ``clearance`` to an
    obstacle along the flight is infeasible, and the shortfall grades the violation.

    :func:`plan` validates its input and vmaps this over the batch.  ``small`` evaluates the
    curves with unrolled loops (:func:`phjax.ph.metrics`); :func:`plan` sets it when the whole
    batch is a few problems.
    """
    obstacles = None if obstacles is None else obj.PlanObstacles(*obstacles)
    problem = settings.problem(start, goal, objective, small, obstacles)
    res = eda.minimize(key, problem, settings.algorithm, params, predraw=small)
    branch, m = res.aux[:2]  # the best's branch and measures as the optimiser evaluated them
    curve = ph.take_branch(ph.from_poses(start, goal, res.x[0], res.x[1]), branch)
    feasible = res.feasible & (m.max_curvature <= objective.kappa_max)
    if obstacles is None:
        clearance = jnp.full((), jnp.inf, res.f.dtype)
    else:  # the best's clearance as the fitness measured it
        clearance = res.aux[2]
        feasible = feasible & (clearance >= obstacles.clearance)
    return PlanResult(
        res.x, curve, branch, jnp.where(feasible, res.f, jnp.inf), m.length, m.max_curvature,
        m.energy, feasible, res.history_f, res.history_x, res.n_evals, start, goal, objective, clearance,
    )  # fmt: skip


@entry_point(static_argnames=("settings", "batch", "split_key"), latency_bound=one_problem)
def _plan_batch(start, goal, weights, key, params, obstacles=None, *, settings: PlanSettings, batch, split_key):
    """Broadcast to ``batch``, derive the keys, vmap :func:`plan_one` (one problem: call it),
    reshape back: one compiled call, so a warm :func:`plan` pays a single dispatch (the boundary
    checks run on the host).

    ``weights`` is ``(kappa_max, lam1, lam2)`` or, from host values, one array ``(..., 3)`` of
    them; ``params`` the :class:`phjax.EDAParams` fields or, for plain numbers, one array of
    them: every argument is a transfer of its own (see :func:`plan`).  With ``goal=None``,
    ``start`` is one problem's host values in one vector (:func:`_host_fast`).  ``obstacles``:
    None or ``(centers S + (K, 2), radii S + (K,), clearance, velocities S + (K, 2), speed)``,
    ``S`` and the shapes of ``clearance`` and ``speed`` broadcasting to ``batch``: traced, so new
    obstacle positions and velocities reuse the compiled program (``K`` is a shape)."""
    if goal is None:  # one problem, every host value in one vector (see :func:`_host_fast`)
        start, goal, weights, params = start[0:3], start[3:6], start[6:9], start[9:]
    dtype = start.dtype
    kappa_max, lam1, lam2 = weights if isinstance(weights, tuple) else (weights[..., i] for i in range(3))
    size = math.prod(batch)
    flat = lambda x, tail: jnp.broadcast_to(jnp.asarray(x, dtype), batch + tail).reshape((size,) + tail)  # noqa: E731
    if split_key:
        keys = key[None] if batch == () else jax.random.split(key, size)
    else:
        typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
        keys = key.reshape((size,) + (() if typed else key.shape[-1:]))
    objective = obj.ObjectiveParams(flat(lam1, ()), flat(lam2, ()), flat(kappa_max, ()))
    params = eda.EDAParams(*(jnp.asarray(p, dtype) for p in params))

    # a few problems: unrolled curve measures (same values; the loops' fixed cost dominates there)
    small = size * 2 * settings.algorithm.n_pop * 4 <= ph.SMALL_BATCH

    if obstacles is not None:
        centers, radii, clearance, velocity, speed = obstacles
        k = centers.shape[-2]
        obstacles = obj.PlanObstacles(flat(centers, (k, 2)), flat(radii, (k,)), flat(clearance, ()),
                                      flat(velocity, (k, 2)), flat(speed, ()))  # fmt: skip

    def one(s, g, k, o, circles):
        return plan_one(s, g, k, o, params, settings, small=small, obstacles=circles)

    args = (flat(start, (3,)), flat(goal, (3,)), keys, objective, obstacles)
    if size == 1:  # one problem: traced without a batch axis (vmap's batching of every loop
        # and branch is most of a single plan's tracing time)
        out = jax.tree.map(lambda a: a[None], one(*jax.tree.map(lambda a: a[0], args)))
    else:
        out = jax.vmap(one)(*args)
    return jax.tree.map(lambda a: a.reshape(batch + a.shape[1:]), out)


def plan(
    start,
    goal,
    kappa_max=0.02,
    key=None,
    params: eda.EDAParams | None = None,
    *,
    lam1=0.008,
    lam2=40.0,
    n_pop: int = 10,
    n_gen: int = 10,
    n_intervals: int = 10,
    stall: int | None = None,
    variant: str = eda.DEFAULT_VARIANT,
    n_local: int | None = None,
    vaccine: bool = True,
    constraint=None,
    obstacles=None,
    clearance=0.0,
    speed=None,
    bounds: tuple[float, float] = (obj.EPS_LOW, obj.EPS_HIGH),
    seed: int | None = None,
) -> PlanResult:
    r"""Plan curvature-constrained PH quintic paths from ``start`` to ``goal`` (improved EDA).

    Minimises :math:`J = \lambda_1 s + \lambda_2 E` (eq. 19) over
    :math:`\varepsilon \in [b_0 d, b_1 d]^2` (default ``[d/15, 2d/3]``, Sec. 2.3, 2)) subject to
    :math:`\max|\kappa| \le \kappa_{max}`, each candidate scored by its best feasible branch
    (:func:`phjax.objective.candidate_fitness`).  The whole batch is one compiled call.

    Args:
      start, goal: ``(..., 3)`` poses ``(x, y, heading rad)``; leading axes broadcast to ``B``.
      kappa_max: curvature bound, scalar or broadcastable to ``B`` (> 0).
      key: PRNG key (default ``jax.random.key(0)``); a single key is split over ``B``, or pass a
        key array of shape ``B``.  The same key gives the same result bit for bit.
      seed: an integer in ``[0, 2**32 - 1]`` instead of ``key``: ``seed=3`` is
        ``key=jax.random.key(3)`` (give one of the two; an integer passed as ``key`` is a
        ``ValueError`` that suggests ``seed=``).
      params: :class:`phjax.EDAParams` (paper defaults).
      lam1, lam2: objective weights (>= 0; paper 0.008 and 40), scalars or broadcastable to ``B``.
      n_pop, n_gen, n_intervals, stall, n_local: the EDA's static sizes and stall stop
        (:class:`phjax.eda.Algorithm`).
      variant: ``"improved"`` (default: the best measured, ``docs/eda.md``) or ``"paper"`` (the
        paper's EDA, faithful; what the simulation-1 config names).
      vaccine: use the boundary-curvature vaccine (:func:`phjax.objective.boundary_vaccine`).
      obstacles: optional circles, static or moving, a :class:`phjax.Obstacle`
        (:func:`phjax.obstacles.obstacle`) with ``center`` ``(..., K, 2)`` (or ``(2,)``),
        ``radius`` ``(..., K)`` (or ``()``) and ``velocity`` ``(..., K, 2)`` (or ``(2,)``; zero:
        static).  Obstacle ``k`` is at ``center + velocity * tau`` at time ``tau``, the UAV at the
        point it reaches at ``tau`` flying from ``start`` at time 0 at ``speed``; a branch is
        feasible only if its smallest clearance along the flight
        (:func:`phjax.obstacles.min_flight_clearance`, exact) is ``>= clearance``, and the
        improved EDA grades the shortfall (:func:`phjax.objective.clearance_deficit`), so its
        search is pulled out of the obstacles.  They are data: new positions or velocities
        reuse the compiled planner (``K`` is a shape), and leading axes broadcast against the
        problems' batch (1000 obstacle positions for one start and goal are one call).
      clearance: the required clearance from every circle (the safety radius ``R_s``; finite,
        >= 0), scalar or broadcastable to ``B``.
      speed: the UAV's constant speed (finite, > 0), scalar or broadcastable to ``B``; required
        when an obstacle moves (irrelevant for static ones).
      constraint: optional ``curves (..., 4) -> bool (..., 4)`` extra feasibility.  The slow path:
        a static argument, so each new callable (a new lambda, a closure over new obstacle
        positions) compiles the planner again, and its failures are not graded; use
        ``obstacles=`` for circles.
      bounds: the box as fractions of ``d = |p_s p_f|``.

    Returns:
      :class:`PlanResult` with batch shape ``B``.  ``feasible=False`` when no candidate met the
      constraints; a curve that violates ``kappa_max`` is never reported feasible.

    Example:
      >>> r = plan([0.0, 0.0, 0.5236], [200.0, 500.0, 3.927], kappa_max=0.02)
      >>> bool(r.feasible), r.eps.shape
      (True, (2,))
    """
    key = V.prng_key(key, seed)
    if type(vaccine) is not bool:
        V.check_bool("vaccine", vaccine)
    if constraint is not None and not callable(constraint):
        raise ValueError(f"constraint must be None or a callable curves -> bool, got {constraint!r}")
    params = _DEFAULT_PARAMS if params is None else _as_eda_params(params)
    algorithm = _algorithm(variant, n_pop, n_gen, n_intervals, n_local, stall)
    general = obstacles is not None or speed is not None
    host = None if general else _host_fast(start, goal, kappa_max, lam1, lam2, params, bounds, algorithm, key)
    if host is not None:  # one problem of plain host values: checked here, one transfer
        args, batch = (host, None, None, _default_key() if key is None else key, None), ()
    else:
        args, batch = _host_general(start, goal, kappa_max, lam1, lam2, params, bounds, algorithm, key,
                                    obstacles, clearance, speed)  # fmt: skip
    key = args[3]
    settings = _settings(algorithm, bool(vaccine), constraint, tuple(float(b) for b in bounds))
    return _plan_batch(*args, settings=settings, batch=batch, split_key=_key_shape(key.dtype, key.shape) == ())


@lru_cache(maxsize=64)
def _algorithm(variant, n_pop, n_gen, n_intervals, n_local, stall) -> eda.Algorithm:
    """:func:`phjax.eda.make`, memoised (it raises on a bad size, so a bad one is never cached)."""
    return eda.make(variant, n_pop=n_pop, n_gen=n_gen, n_intervals=n_intervals, n_local=n_local, stall=stall)


@lru_cache(maxsize=64)
def _settings(algorithm, vaccine, constraint, bounds) -> PlanSettings:
    """One :class:`PlanSettings` object per distinct setting (a cheap static-argument hash)."""
    return PlanSettings(algorithm, vaccine, constraint, bounds)


def _as_eda_params(params):
    """Any parameter object with the EDA fields as :class:`phjax.EDAParams` (missing fields take
    their defaults); anything else is left for the checks to name."""
    if isinstance(params, eda.EDAParams) or not hasattr(params, "_fields"):
        return params
    return eda.EDAParams(**{f: getattr(params, f) for f in params._fields if f in eda.EDAParams._fields})


def _host_general(start, goal, kappa_max, lam1, lam2, params, bounds, algorithm, key, obstacles=None,
                  clearance=0.0, speed=None):  # fmt: skip
    """The boundary checks of :func:`plan` for any input (batches, JAX arrays, tracers): raise a
    ValueError naming the field, else return ``(start, goal, weights, key, params, obstacles)``
    for :func:`_plan_batch` and the batch shape (``obstacles``: None or ``(centers, radii,
    clearance, velocities, speed)``, :func:`check_obstacles`)."""
    start = V.as_float_host("start", start)
    goal = V.as_float_host("goal", goal, start.dtype)
    dtype = start.dtype
    for name, x in (("start", start), ("goal", goal)):
        V.check_trailing(name, x, 3)
        V.check_finite(name, x)
    kappa_max = V.as_float_host("kappa_max", kappa_max, dtype)
    lam1 = V.as_float_host("lam1", lam1, dtype)
    lam2 = V.as_float_host("lam2", lam2, dtype)
    V.check_positive("kappa_max", kappa_max)
    V.check_nonnegative("lam1", lam1)
    V.check_nonnegative("lam2", lam2)
    _check_bounds(bounds)
    if not isinstance(params, eda.EDAParams):
        raise ValueError(f"params must be an EDAParams, got {type(params).__name__}")
    plain = all(isinstance(p, (int, float)) for p in params)
    if plain:  # plain numbers: check each setting once
        _check_params(algorithm, tuple(params))
    else:
        for name, p in zip(params._fields, params, strict=True):
            V.as_float_host(f"params.{name}", p, dtype)
        algorithm.check_params(params)
    V.check_broadcast({"start": start.shape[:-1], "goal": goal.shape[:-1]})
    if V.is_concrete(start) and V.is_concrete(goal):
        same = np.all(np.asarray(start)[..., :2] == np.asarray(goal)[..., :2], axis=-1)
        if np.any(same):
            both = np.asarray(start)[..., :2][same]
            raise ValueError(f"start and goal positions must differ, both are {both}")

    circles = check_obstacles(obstacles, clearance, speed, dtype)
    shapes = {"start": start.shape[:-1], "goal": goal.shape[:-1], "kappa_max": kappa_max.shape,
              "lam1": lam1.shape, "lam2": lam2.shape}  # fmt: skip
    if circles is not None:
        shapes.update({"obstacles.center": circles[0].shape[:-2], "clearance": circles[2].shape,
                       "speed": circles[4].shape})  # fmt: skip
    batch = V.check_broadcast(shapes)
    if math.prod(batch) == 0:
        got = ", ".join(f"{k} {tuple(v)}" for k, v in shapes.items())
        raise ValueError(f"plan needs at least one problem, got the empty batch {batch} ({got})")
    if key is None:
        key = _default_key()
    elif not isinstance(key, jax.Array):
        key = jnp.asarray(key)
    key_shape = _key_shape(key.dtype, key.shape)
    if key_shape != () and tuple(key_shape) != batch:
        raise ValueError(f"key must be one key or a key array of shape {batch}, got {key_shape}")
    # host values travel packed: one transfer for the three weights, one for the EDA parameters
    if all(isinstance(x, np.ndarray) for x in (kappa_max, lam1, lam2)):
        w = (kappa_max, lam1, lam2)
        same = kappa_max.ndim == lam1.ndim == lam2.ndim == 0
        weights = np.array(w, dtype) if same else np.stack(np.broadcast_arrays(*w), axis=-1)
    else:
        weights = (kappa_max, lam1, lam2)
    packed = np.asarray(tuple(params), dtype) if plain else tuple(params)
    return (start, goal, weights, key, packed, circles), batch


def check_obstacles(obstacles, clearance, speed=None, dtype=None):
    """The checked obstacle data of :func:`plan` and :func:`phjax.sweep`: None, or ``(centers
    S + (K, 2), radii S + (K,), clearance, velocities S + (K, 2), speed)``
    (:func:`phjax.obstacles.flight_arrays`; ``clearance`` finite and >= 0; ``speed`` finite and
    > 0, required when a concrete velocity is non-zero; without it ``+inf``: no time model,
    :func:`phjax.objective.obstacle_clearance`).  A ``ValueError`` names the field."""
    if obstacles is None:
        if speed is not None:
            raise ValueError(f"speed is the UAV speed along moving obstacles; give obstacles= with it, got "
                             f"speed={speed!r} and no obstacles")  # fmt: skip
        return None
    clearance = V.as_float_host("clearance", clearance, dtype)
    V.check_nonnegative("clearance", clearance)
    centers, radii, velocity = _obstacles.flight_arrays(obstacles, dtype, "obstacles")
    if speed is None:
        if V.is_concrete(velocity) and np.any(np.asarray(velocity) != 0):
            raise ValueError(f"speed is required with moving obstacles (the UAV's constant speed, > 0), got "
                             f"speed=None and obstacles.velocity {V._describe(velocity)}")  # fmt: skip
        speed = np.asarray(np.inf, dtype)
    else:
        speed = V.as_float_host("speed", speed, dtype)
        V.check_positive("speed", speed)
    return centers, radii, clearance, velocity, speed


def _check_bounds(bounds) -> None:
    """``bounds``: two numbers ``0 < b0 < b1`` (finite), fractions of ``d``."""
    try:
        ok = len(bounds) == 2 and not any(isinstance(b, (str, bytes, bool)) for b in bounds)
        b0, b1 = (float(b) for b in bounds) if ok else (math.nan, math.nan)
    except (TypeError, ValueError):
        b0 = b1 = math.nan
    if not (0 < b0 < b1 and math.isfinite(b1)):
        raise ValueError(f"bounds must be two numbers 0 < bounds[0] < bounds[1] (fractions of d), got {bounds!r}")


_DEFAULT_PARAMS = eda.EDAParams()
_NUMBER = (float, int)


def _host_fast(start, goal, kappa_max, lam1, lam2, params, bounds, algorithm, key):
    """The checked host values of ONE problem given as plain host values (poses as NumPy arrays
    of shape ``(3,)`` or sequences of 3 numbers; weights, bounds and parameters as numbers) in one
    vector ``[start, goal, kappa_max, lam1, lam2, *params]`` of the planning dtype, else None.

    The same conversion and checks as the general path of :func:`plan`, on Python floats (NumPy
    calls are what a warm single plan's host side costs).  Anything unusual -- other types, batch
    axes, a failing check -- returns None and takes the general path, which raises its errors.
    """
    if not (type(kappa_max) in _NUMBER and type(lam1) in _NUMBER and type(lam2) in _NUMBER):
        return None
    if type(params) is not eda.EDAParams or not all(type(p) in _NUMBER for p in params):
        return None
    if key is not None and not (isinstance(key, jax.Array) and _key_shape(key.dtype, key.shape) == ()):
        return None
    dtype = _pose_dtype(start)
    if dtype is None or _pose_dtype(goal) is None:
        return None
    try:
        b0, b1 = (float(b) for b in bounds)
        host = np.array((*start, *goal, kappa_max, lam1, lam2, *params), dtype)
    except (TypeError, ValueError):
        return None
    if host.shape != (9 + len(params),):
        return None
    v = host.tolist()
    limit = _range_limit(host.dtype)  # as V.check_finite: within the range the geometry carries
    finite = all(math.isfinite(x) and abs(x) <= limit for x in v[:9]) and math.isfinite(b1)
    if not (finite and v[6] > 0 and v[7] >= 0 and v[8] >= 0 and v[0:2] != v[3:5] and 0 < b0 < b1):
        return None
    try:
        _check_params(algorithm, tuple(params))
    except (TypeError, ValueError):
        return None
    return host


@lru_cache(maxsize=4)
def _range_limit(dtype):
    return float(np.finfo(dtype).max) * V.RANGE_MARGIN


def _pose_dtype(x):
    """The planning dtype of a pose given as a float NumPy array of shape ``(3,)`` or a list or
    tuple of 3 plain numbers (as :func:`phjax._validate.as_float_host` converts it), else None."""
    if type(x) is np.ndarray:
        return V._canonical(x.dtype, jax.config.jax_enable_x64) if x.shape == (3,) and x.dtype.kind == "f" else None
    if type(x) in (list, tuple) and len(x) == 3 and all(type(c) in _NUMBER for c in x):
        return V._canonical(np.dtype(float), jax.config.jax_enable_x64)
    return None


@lru_cache(maxsize=16)
def _key_shape(dtype, shape):
    """The batch shape of a key array (a typed key, or raw ``uint32`` data with a trailing 2)."""
    return shape if jnp.issubdtype(dtype, jax.dtypes.prng_key) else shape[:-1]


@lru_cache(maxsize=256)
def _check_params(algorithm, values):
    """The algorithm's parameter checks for plain-number :class:`phjax.EDAParams` values, memoised
    (it raises, so a bad setting is never cached)."""
    algorithm.check_params(eda.EDAParams(*values))


@cache
def _default_key():
    with jax.ensure_compile_time_eval():  # concrete even when plan is called under jit
        return jax.random.key(0)
