r"""Several UAVs at once: safe separation and (optionally) simultaneous arrival.

Problem
-------
``M`` UAVs fly PH quintics from start poses to goal poses (``(x, y, heading rad)``), with a common
curvature bound :math:`\kappa_{max}`, a safety radius :math:`R_s`, speed bounds
:math:`[V_{min}, V_{max}]` and shared circular obstacles, static or moving at constant velocity.
UAV ``i`` flies its path at a constant speed :math:`V_i`, so its position at time :math:`\tau` is
:math:`r_i(s_i^{-1}(V_i \tau))` (exact arc-length parametrisation, :mod:`phjax.timing`); after its
arrival time :math:`T_i = S_i / V_i` it holds its goal position (conservative: it stays an
obstacle).

Two modes:

* ``"free"``: every UAV flies at :math:`V_{max}` and arrives at :math:`T_i = S_i / V_{max}`.
* ``"simultaneous"`` (Shanmugavel, Tsourdos, Zbikowski & White 2006): all arrive at one time ``T``.
  With :math:`V_i = S_i / T` the speed bounds hold iff
  :math:`T \in \bigcap_i [S_i/V_{max},\ S_i/V_{min}] = [\max_i S_i/V_{max},\ \min_i S_i/V_{min}]`.
  phjax takes the earliest common time :math:`T = \max_i S_i / V_{max}` (the longest path is
  flown at :math:`V_{max}`); when the interval is empty
  (:math:`\max S_i/V_{max} > \min S_i/V_{min}`, path lengths
  too unequal) the fleet is infeasible.  The optimiser controls the tangent lengths and so the path
  lengths, which is how it equalises them.

Constraints (all must hold for ``feasible``):

* curvature: :math:`\max_t|\kappa_i(t)| \le \kappa_{max}` for every UAV (paper's constraint);
* separation: the safety circles of UAVs ``i`` and ``j`` never intersect at equal times,
  :math:`|x_i(\tau) - x_j(\tau)| \ge 2 R_s` for all :math:`\tau`;
* obstacles: every UAV's safety circle stays outside every obstacle during its own flight.
  Obstacle ``k`` is at :math:`c_k + v_k \tau` at time :math:`\tau` (:math:`v_k = 0`: static) and
  UAV ``i`` passes :math:`r_i(t)` at :math:`\tau = s_i(t)/V_i`, so the constraint is
  :math:`\min_t |r_i(t) - c_k - v_k s_i(t)/V_i| - \rho_k \ge R_s` over its flight
  :math:`[0, T_i]` (not while it holds its goal), computed at the UAV's speed by
  :func:`phjax.obstacles.min_flight_clearance` (root-polished, exact to rounding); for a static
  obstacle it is :math:`\min_t |r_i(t) - c_k| - \rho_k`, whatever the speed;
* timing (simultaneous mode): the interval above is non-empty.

Certified separation between samples
------------------------------------
All UAVs are sampled at common times (a uniform grid on :math:`[0, \max_i T_i]` merged with every
arrival time, so no step straddles an arrival).  On each step of length ``h`` the relative position
is replaced by its chord and the chord's closest point of approach (CPA) is exact:
:math:`s^* = \mathrm{clip}(-d_0\cdot\Delta/|\Delta|^2, 0, 1)`, :math:`d_{min} = |d_0 + s^*\Delta|`
(``PH_NOTES.md``).  Flying at constant speed,
:math:`|\ddot x_i| = V_i^2|\kappa_i| \le V_i^2 \kappa_i^{max}`,
so by the Peano-kernel bound of linear interpolation the true relative position is within
:math:`h^2 (V_i^2\kappa_i^{max} + V_j^2\kappa_j^{max}) / 8` of the chord.  Subtracting it gives a
**certified lower bound** on the true minimum distance (``min_separation_bound``); a fleet is
called separated only when that bound is :math:`\ge 2R_s`, so a returned ``feasible`` fleet cannot
intrude between samples (tested against dense sampling).

Formulation of the optimisation
-------------------------------
One EDA (:func:`phjax.eda.minimize`) over all ``2M`` tangent lengths
:math:`(\varepsilon_{0,i}, \varepsilon_{1,i})`, each in the paper's box :math:`[d_i/15, 2d_i/3]`.
The population ``(n_pop, 2M)`` is evaluated in one batched call: ``n_pop x M x 4`` PH quintics,
metrics, time sampling and all ``M(M-1)/2`` pairwise CPAs.  Each UAV uses its best feasible branch
(:func:`phjax.objective.best_branch`).  The fleet cost is :math:`\sum_i J_i`,
:math:`J_i = \lambda_1 S_i + \lambda_2 E_i` (paper eq. 19, :func:`phjax.objective.path_cost`).
:func:`fleet_problem` hands the EDA the pair ``(f, v)``: ``f`` the fleet cost of a feasible fleet
(``+inf`` otherwise) and ``v`` the summed, scaled constraint violation (curvature excess,
separation and clearance deficits, timing gap).  The EDA's feasibility rules then rank every safe
fleet above every unsafe one while still grading the unsafe ones, which lets it find the feasible
region from an infeasible start.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import eda, objective, ph, timing
from phjax import obstacles as _obstacles
from phjax._entry import entry_point
from phjax.objective import EPS_HIGH, EPS_LOW, ObjectiveParams

__all__ = [
    "MODES",
    "FleetParams",
    "FleetEval",
    "FleetResult",
    "segment_closest_approach",
    "certified_min_distance",
    "evaluate_fleet",
    "fleet_problem",
    "fleet_times",
    "fleet_states",
    "plan_fleet",
]

MODES = ("free", "simultaneous")


class FleetParams(NamedTuple):
    """Numeric parameters of a fleet problem (floats or arrays, so they can be vmapped).

    Attributes:
      lam1, lam2: weights of length and bending energy in each ``J_i`` (paper eq. 19).
      kappa_max: common curvature bound (1/m).
      safety_radius: ``R_s`` (m); UAV centres must stay ``2 R_s`` apart.
      v_min, v_max: speed bounds (m/s).
    """

    lam1: float | jax.Array = 0.008
    lam2: float | jax.Array = 40.0
    kappa_max: float | jax.Array = 0.02
    safety_radius: float | jax.Array = 5.0
    v_min: float | jax.Array = 10.0
    v_max: float | jax.Array = 20.0


class FleetEval(NamedTuple):
    """Evaluation of one fleet candidate (fields ``(M,)`` per UAV, ``(P,)`` per pair, or scalar)."""

    fitness: jax.Array  # () sum of J_i when feasible, +inf otherwise (the EDA objective)
    cost: jax.Array  # () sum of J_i (raw, ignoring feasibility)
    feasible: jax.Array  # () bool
    violation: jax.Array  # () >= 0, 0 when feasible
    J: jax.Array  # (M,) raw J of the chosen branch
    branch: jax.Array  # (M,) int
    length: jax.Array  # (M,)
    max_curvature: jax.Array  # (M,)
    energy: jax.Array  # (M,)
    speed: jax.Array  # (M,)
    arrival_time: jax.Array  # (M,)
    common_time: jax.Array  # () T of simultaneous mode (max arrival in free mode)
    pair_separation: jax.Array  # (P,) min over sampled chords (CPA), no bound subtracted
    pair_separation_bound: jax.Array  # (P,) certified lower bound of the true minimum distance
    obstacle_clearance: jax.Array  # (M,) min over the flight of |r - c(tau)| - rho (inf if no obstacles)
    curvature_ok: jax.Array  # (M,) bool
    separation_ok: jax.Array  # () bool
    obstacle_ok: jax.Array  # () bool
    timing_ok: jax.Array  # () bool
    climb_range: jax.Array | None = None  # (M, 2) min, max flight-path angle (rad); 3D fleets only


def _pairs(m: int):
    i, j = np.triu_indices(m, k=1)
    return jnp.asarray(i, jnp.int32), jnp.asarray(j, jnp.int32)


def segment_closest_approach(p, q):
    r"""Closest approach to the origin of the segments ``p -> q`` (exact, linear motion).

    ``s* = clip(-p.(q-p)/|q-p|^2, 0, 1)``, distance ``|p + s*(q - p)|`` (CPA, ``PH_NOTES.md``).

    Args:
      p, q: ``(..., n)`` end points in any dimension ``n`` (e.g. relative positions at two
        consecutive times, planar or 3D).

    Returns:
      ``(...)`` minimum distance over the segment.
    """
    delta = q - p
    dd = jnp.sum(delta * delta, axis=-1)
    s = jnp.where(dd > 0, -jnp.sum(p * delta, axis=-1) / jnp.where(dd > 0, dd, 1.0), 0.0)
    s = jnp.clip(s, 0.0, 1.0)
    return jnp.linalg.norm(p + s[..., None] * delta, axis=-1)


def certified_min_distance(rel, times, accel):
    r"""Sampled and certified minimum of ``|d(tau)|`` for a relative trajectory ``d``.

    Between samples ``d`` is within :math:`h^2 a / 8` of its chord when :math:`|\ddot d| \le a`
    (linear interpolation error), so ``min_k CPA_k - h_k^2 a / 8`` is a lower bound on the true
    minimum.

    Args:
      rel: ``(..., K, n)`` relative positions at ``times`` (any dimension ``n``).
      times: ``(K,)`` non-decreasing sample times.
      accel: ``(...)`` bound on ``|d''|``.

    Returns:
      ``(sampled, bound)``, each ``(...)``: the chord CPA minimum and the certified lower bound.
    """
    cpa = segment_closest_approach(rel[..., :-1, :], rel[..., 1:, :])
    h = jnp.diff(times)
    err = (h * h / 8.0) * jnp.asarray(accel)[..., None]
    return jnp.min(cpa, axis=-1), jnp.min(cpa - err, axis=-1)


def fleet_times(arrival_time, n_samples: int):
    """Common sample times: ``n_samples`` uniform steps on ``[0, max T_i]`` merged with all ``T_i``.

    Returns ``(n_samples + 1 + M,)`` sorted times (duplicates give zero-length steps).
    """
    t_end = jnp.max(arrival_time)
    grid = t_end * jnp.linspace(0.0, 1.0, n_samples + 1, dtype=arrival_time.dtype)
    return jnp.sort(jnp.concatenate([grid, arrival_time]))


def _speeds(length, params: FleetParams, mode: str):
    """Speeds, arrival times, common time and timing feasibility (see module docstring)."""
    vmin = jnp.asarray(params.v_min, length.dtype)
    vmax = jnp.asarray(params.v_max, length.dtype)
    if mode == "free":
        speed = jnp.broadcast_to(vmax, length.shape)
        arrival = length / speed
        return speed, arrival, jnp.max(arrival), jnp.asarray(True), jnp.zeros((), length.dtype)
    t_lo = jnp.max(length) / vmax
    t_hi = jnp.min(length) / vmin
    ok = t_lo <= t_hi
    common = t_lo
    speed = jnp.clip(length / common, vmin, vmax)
    arrival = length / speed
    gap = jnp.maximum(t_lo - t_hi, 0.0) / t_lo
    return speed, arrival, common, ok, gap


def _separation(points, times, accel, safety_radius, scale):
    """``(sampled (P,), bound (P,), deficit, ok)`` of all pairs of ``points (M, K, n)`` sampled at
    ``times (K,)`` with ``|x_i''| <= accel[i]`` (:func:`certified_min_distance`); the deficit is
    the summed shortfall of the bound under ``2 R_s`` over ``scale``."""
    m = points.shape[0]
    if m < 2:
        zero = jnp.zeros((0,), points.dtype)
        return zero, zero, jnp.zeros((), points.dtype), jnp.asarray(True)
    i, j = _pairs(m)
    sep, sep_lb = certified_min_distance(points[i] - points[j], times, accel[i] + accel[j])
    need = 2.0 * safety_radius
    return sep, sep_lb, jnp.sum(jnp.maximum(need - sep_lb, 0.0)) / scale, jnp.all(sep_lb >= need)


def _assess(paths: dict, points_at, params: FleetParams, clearance_at, scale, mode: str, n_samples: int) -> FleetEval:
    """The fleet stages common to every geometry: speeds and arrival (``mode``), the common
    sample times, the certified separation of ``points_at(speed, times) (M, K, n)``, the
    obstacle clearances ``clearance_at(speed) (M,)`` (each UAV at its own speed) and the
    feasibility, violation and fitness.  ``paths``: per-UAV
    ``J, branch, length, max_curvature, energy, valid, ok`` (its own bounds met) and ``excess``
    (their graded violation, finite)."""
    dtype = paths["length"].dtype
    speed, arrival, common, timing_ok, gap = _speeds(paths["length"], params, mode)
    times = fleet_times(arrival, n_samples)
    kmax = paths["max_curvature"]
    accel = speed * speed * jnp.where(jnp.isfinite(kmax), kmax, 0.0)  # (M,) bound on |x_i''|
    rs = jnp.asarray(params.safety_radius, dtype)
    sep, sep_lb, sep_def, sep_ok = _separation(points_at(speed, times), times, accel, rs, scale)
    clearance = clearance_at(speed)
    obs_def = jnp.sum(jnp.where(jnp.isfinite(clearance), jnp.maximum(rs - clearance, 0.0), 0.0)) / scale
    obs_ok = jnp.all(clearance >= rs)
    all_valid = jnp.all(paths["valid"])
    violation = jnp.sum(paths["excess"]) + sep_def + obs_def + gap
    violation = jnp.where(all_valid & jnp.isfinite(violation), violation, jnp.inf)
    feasible = all_valid & jnp.all(paths["ok"]) & sep_ok & obs_ok & timing_ok
    violation = jnp.where(feasible, 0.0, jnp.maximum(violation, jnp.finfo(dtype).tiny))
    cost = jnp.sum(paths["J"])
    fit = jnp.where(feasible & jnp.isfinite(cost), cost, jnp.inf)
    return FleetEval(fit, cost, feasible, violation, paths["J"], paths["branch"], paths["length"], kmax,
                     paths["energy"], speed, arrival, common, sep, sep_lb, clearance, paths["ok"], sep_ok, obs_ok,
                     timing_ok, paths.get("climb_range"))  # fmt: skip


def _planar_paths(start, goal, eps, params: FleetParams):
    """The per-UAV paths of a planar fleet (each UAV's best feasible branch) and their curves."""
    weights = ObjectiveParams(params.lam1, params.lam2, params.kappa_max)
    _, curv_ok, branch, met, curves = objective.best_branch(objective.branch_objective(start, goal, eps, weights))
    excess = jnp.maximum(met.max_curvature / jnp.asarray(params.kappa_max, eps.dtype) - 1.0, 0.0)
    paths = {"J": objective.path_cost(met.length, met.energy, weights), "branch": branch, "length": met.length,
             "max_curvature": met.max_curvature, "energy": met.energy, "valid": met.valid, "ok": curv_ok,
             "excess": jnp.where(jnp.isfinite(excess), excess, 1e6)}  # fmt: skip
    return paths, curves


def _spatial_constraints(params: FleetParams, climb, dtype):
    from phjax import spatial

    inf = jnp.asarray(jnp.inf, dtype)
    return spatial.SpatialConstraints(jnp.asarray(params.kappa_max, dtype), jnp.asarray(climb[0], dtype),
                                      jnp.asarray(climb[1], dtype), inf)  # fmt: skip


def _spatial_paths(start, goal, genes, params: FleetParams, climb):
    """The per-UAV paths of a 3D fleet (genes ``(M, 4)`` = ``eps0, eps1, phi0, phi2``) and their
    curves; the bounds are the spatial planner's (:func:`phjax.spatial.constraint_violation`)."""
    from phjax import spatial

    curves = spatial.from_poses_unchecked(start, goal, genes[:, 0], genes[:, 1], genes[:, 2], genes[:, 3])
    met = spatial.metrics_unchecked(curves, torsion=False)
    v = spatial.constraint_violation(met, _spatial_constraints(params, climb, genes.dtype))
    weights = ObjectiveParams(params.lam1, params.lam2, params.kappa_max)
    paths = {"J": objective.path_cost(met.length, met.energy, weights),
             "branch": jnp.zeros(genes.shape[:1], jnp.int32), "length": met.length,
             "max_curvature": met.max_curvature, "energy": met.energy, "valid": met.valid, "ok": met.valid & (v == 0),
             "excess": jnp.where(jnp.isfinite(v), v, 1e6),
             "climb_range": jnp.stack([met.climb_min, met.climb_max], axis=-1)}  # fmt: skip
    return paths, curves


def spatial_points(curves, speed, times):
    """Positions ``(M, K, 3)`` at ``times`` of spatial curves (batch ``(M,)``) flown from ``r(0)``
    at constant ``speed (M,)``, holding the goal after arrival (exact arc length:
    :func:`phjax.spatial.param_at_length`); the 3D counterpart of :func:`phjax.timing.state_at_time`.
    ``times``: ``(K,)`` common to all UAVs or ``(M, K)``, row ``i`` for UAV ``i``."""
    from phjax import spatial

    times = jnp.broadcast_to(times, jnp.shape(speed) + jnp.shape(times)[-1:])

    def one(c, v, t):
        return spatial.evaluate(c, spatial.param_at_length(c, v * t))

    return jax.vmap(one)(curves, speed, times)


def _width(start) -> int:
    """Genes per UAV: ``(eps0, eps1)`` for planar poses ``(M, 3)``, ``(eps0, eps1, phi0, phi2)``
    for 3D poses ``(M, 5)`` (static: read from the shape)."""
    return 2 if start.shape[-1] == 3 else 4


def _fleet_paths(start, goal, genes, params, climb):
    if _width(start) == 2:
        return _planar_paths(start, goal, genes, params)
    return _spatial_paths(start, goal, genes, params, climb)


def evaluate_fleet(
    start,
    goal,
    eps,
    params: FleetParams,
    centers,
    radii,
    velocities=None,
    *,
    mode: str = "free",
    n_samples: int = 64,
    climb=(-0.5 * np.pi, 0.5 * np.pi),
) -> FleetEval:
    r"""Evaluate one fleet candidate: paths, speeds, certified separation, feasibility, fitness.

    Traceable (no Python checks); ``vmap`` over a population.  Planar poses ``(M, 3)`` take the
    genes ``(eps0, eps1)`` per UAV (each UAV's best feasible branch); 3D poses ``(M, 5)``
    ``(x, y, z, heading, flight_path_angle)`` take ``(eps0, eps1, phi0, phi2)``
    (:func:`phjax.spatial.from_poses`), with the climb bounds ``climb`` and separation in 3D.

    Args:
      start, goal: ``(M, 3)`` or ``(M, 5)`` poses.
      eps: ``(M, 2)`` tangent lengths ``(eps0, eps1)`` per UAV, or ``(M, 4)`` genes for 3D poses.
      params: :class:`FleetParams`.
      centers, radii: ``(K, 2)``, ``(K,)`` circular obstacles at time 0 (``K`` may be 0; planar
        only).
      velocities: ``(K, 2)`` obstacle velocities (m/s), or None: static (zeros).  UAV ``i``'s
        clearance is measured at its own flight time, flying at its speed ``V_i`` from time 0
        (:func:`phjax.objective.obstacle_clearance`).
      mode: ``"free"`` or ``"simultaneous"`` (static).
      n_samples: uniform time steps of the separation check (static).
      climb: ``(gamma_min, gamma_max)`` flight-path angle bounds (radians) of a 3D fleet.

    Returns:
      :class:`FleetEval`.
    """
    paths, curves = _fleet_paths(start, goal, eps, params, climb)
    if _width(start) == 2:
        scale = jnp.mean(jnp.hypot(goal[:, 0] - start[:, 0], goal[:, 1] - start[:, 1]))

        def clearance_at(speed):  # (M,), inf when K = 0; UAV i at its own speed, from time 0
            obs = objective.PlanObstacles(centers, radii, params.safety_radius, velocities, speed)
            return objective.obstacle_clearance(curves, obs)

        def points_at(speed, times):
            return timing.state_at_time(curves, speed, times).xy
    else:
        scale = jnp.mean(jnp.linalg.norm(goal[:, :3] - start[:, :3], axis=-1))

        def clearance_at(speed):
            return jnp.full(start.shape[:1], jnp.inf, eps.dtype)

        def points_at(speed, times):
            return spatial_points(curves, speed, times)

    return _assess(paths, points_at, params, clearance_at, scale, mode, n_samples)


def fleet_problem(start, goal, params: FleetParams, centers, radii, velocities=None, *, mode="free", n_samples=64,
                  climb=(-0.5 * np.pi, 0.5 * np.pi)) -> eda.Problem:  # fmt: skip
    """The fleet as an :class:`phjax.eda.Problem` over the flat genes ``x (2M,)`` (planar poses:
    each UAV's ``eps0, eps1``) or ``x (4M,)`` (3D poses: ``eps0, eps1, phi0, phi2``).

    The box is each UAV's ``[d_i/15, 2 d_i/3]^2`` (``d_i`` its 2D or 3D distance), and for 3D
    ``[PHI_LOW, PHI_HIGH]^2`` (:data:`phjax.spatial.PHI_LOW`); the fitness is ``(sum_i J_i, v)``
    with ``v`` the summed, scaled constraint violation (:func:`evaluate_fleet`), ``+inf`` cost for
    an infeasible fleet, so the EDA's feasibility rules rank every safe fleet above every unsafe one.
    ``centers``, ``radii``, ``velocities``: the obstacles, as :func:`evaluate_fleet` takes them.
    """
    m, width = start.shape[0], _width(start)
    if width == 2:
        d = jnp.hypot(goal[:, 0] - start[:, 0], goal[:, 1] - start[:, 1])
        lower, upper = jnp.repeat(d * EPS_LOW, 2), jnp.repeat(d * EPS_HIGH, 2)
    else:
        from phjax import spatial

        d = jnp.linalg.norm(goal[:, :3] - start[:, :3], axis=-1)
        lo, hi = jnp.full_like(d, spatial.PHI_LOW), jnp.full_like(d, spatial.PHI_HIGH)
        lower = jnp.stack([d * EPS_LOW, d * EPS_LOW, lo, lo], axis=-1).reshape(-1)
        upper = jnp.stack([d * EPS_HIGH, d * EPS_HIGH, hi, hi], axis=-1).reshape(-1)

    def one(e):
        return evaluate_fleet(start, goal, e.reshape(m, width), params, centers, radii, velocities, mode=mode,
                              n_samples=n_samples, climb=climb)  # fmt: skip

    def fitness(x):
        ev = jax.vmap(one)(x)
        return ev.fitness, ev.violation

    return eda.Problem(lower, upper, fitness)


class FleetResult(NamedTuple):
    """Result of :func:`plan_fleet`.

    Attributes:
      curves: :class:`phjax.PHQuintic`, batch ``(M,)``, the chosen branch per UAV; for 3D poses
        a :class:`phjax.spatial.SpatialPHQuintic`.
      eps: ``(M, 2)`` tangent lengths.
      evaluation: :class:`FleetEval` of the returned fleet at the check resolution (per-UAV
        speeds, arrival times, lengths, curvature, energy, pairwise and obstacle bounds, flags).
      feasible: ``()`` bool: curvature, certified separation, obstacle clearance and timing all met.
      cost: ``()`` sum of ``J_i``.
      min_separation: ``()`` smallest pairwise distance over the sampled chords (``inf`` for M = 1).
      min_separation_bound: ``()`` certified lower bound of the true smallest pairwise distance.
      closest_pair: ``(2,)`` indices of the pair attaining ``min_separation_bound``.
      history_f: EDA best fitness per generation (ranking value, see module docstring).
      n_evals: number of fleet evaluations.
      mode: ``"free"`` or ``"simultaneous"``.
      params: the :class:`FleetParams` used.
      start, goal: ``(M, 3)`` (or ``(M, 5)``) poses; centers, radii: obstacles (at time 0).
      phi: ``(M, 2)`` free angles ``(phi0, phi2)`` of a 3D fleet (None for a planar one).
      velocities: ``(K, 2)`` obstacle velocities (zeros: static).
    """

    curves: ph.PHQuintic
    eps: jax.Array
    evaluation: FleetEval
    feasible: jax.Array
    cost: jax.Array
    min_separation: jax.Array
    min_separation_bound: jax.Array
    closest_pair: jax.Array
    history_f: jax.Array
    n_evals: jax.Array
    mode: str
    params: FleetParams
    start: jax.Array
    goal: jax.Array
    centers: jax.Array
    radii: jax.Array
    phi: jax.Array | None = None
    velocities: jax.Array | None = None

    @property
    def speed(self):
        return self.evaluation.speed

    @property
    def arrival_time(self):
        return self.evaluation.arrival_time

    def to_dict(self) -> dict:
        """Every field as plain values: NumPy arrays (0-d as Python numbers), ``curves`` as their
        ``control_points`` and ``valid``, ``evaluation`` and ``params`` as dicts.
        :func:`phjax.jsonable` turns the arrays into lists for ``json.dumps``."""
        from phjax import _results

        return _results.plain(self)

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one row per UAV: poses, ``eps0``, ``eps1`` and the
        per-UAV measures of ``evaluation`` (``J``, ``branch``, ``length``, ``max_curvature``,
        ``energy``, ``speed``, ``arrival_time``, ``obstacle_clearance``, ``curvature_ok``).
        ``ImportError`` without pandas."""
        from phjax import _results

        ev = self.evaluation
        eps = np.asarray(self.eps)
        fields = {"start": self.start, "goal": self.goal, "eps0": eps[:, 0], "eps1": eps[:, 1]}
        fields.update({k: getattr(ev, k) for k in ("J", "branch", "length", "max_curvature", "energy", "speed",
                                                    "arrival_time", "obstacle_clearance", "curvature_ok")})  # fmt: skip
        if self.phi is not None:
            phi = np.asarray(self.phi)
            fields.update(phi0=phi[:, 0], phi2=phi[:, 1])
        planar = np.shape(self.start)[-1] == 3
        pose = ("x", "y", "heading") if planar else ("x", "y", "z", "heading", "flight_path_angle")
        return _results.dataframe(_results.columns(fields, 1, {"start": pose, "goal": pose}), "uav")


@jax.jit
def _per_uav_states(curves, speed, times):
    """States at per-UAV times ``(M, K)`` (row ``i`` for UAV ``i``)."""
    return jax.vmap(timing.state_at_time)(curves, speed, times)


def fleet_states(result: FleetResult, times) -> timing.FlightState:
    """Flight states of all UAVs at common ``times``: fields ``(M, len(times))`` (``xy`` adds 2).

    Times past a UAV's arrival hold its goal state.  Compiled once per ``times`` shape.
    """
    times = jnp.asarray(times, result.curves.dtype)
    return timing.state_at_time(result.curves, result.evaluation.speed, times)  # jitted


@entry_point(static_argnames=("mode", "algorithm", "n_samples", "n_check"))
def _plan(start, goal, params, centers, radii, velocities, climb, key, eda_params, *, mode, algorithm, n_samples,
          n_check):  # fmt: skip
    m = start.shape[0]
    problem = fleet_problem(start, goal, params, centers, radii, velocities, mode=mode, n_samples=n_samples,
                            climb=climb)  # fmt: skip
    res = eda.minimize(key, problem, algorithm, eda_params)
    genes = res.x.reshape(m, _width(start))
    ev = evaluate_fleet(start, goal, genes, params, centers, radii, velocities, mode=mode, n_samples=n_check,
                        climb=climb)  # fmt: skip
    curves = _fleet_paths(start, goal, genes, params, climb)[1]
    return curves, genes, ev, res.history_f, res.n_evals


def _check_obstacles(obstacles, dtype):
    """The checked ``(centers (K, 2), radii (K,), velocities (K, 2))`` of ``None``, one batch
    :class:`phjax.Obstacle` (``center (K, 2)``, ``radius (K,)``, ``velocity (K, 2)``), a list of
    ``Obstacle``s (or objects with ``center`` and ``radius``, and optionally ``velocity``), or
    ``(centers, radii)`` (static) or ``(centers, radii, velocities)``; host values stay on the host
    (a bad input costs no compilation).  A ValueError names the field and the value."""
    if isinstance(obstacles, _obstacles.Obstacle):  # checked first: a NamedTuple is a tuple too
        centers, radii, velocities = _obstacles.flight_arrays(obstacles, dtype, "obstacles")
        if centers.ndim != 2:
            raise ValueError(f"obstacles.center must have shape (K, 2) or (2,) (one obstacle set per fleet), "
                             f"got {tuple(np.shape(obstacles.center))}")  # fmt: skip
        return centers, radii, velocities
    if obstacles is None or (isinstance(obstacles, (list, tuple)) and len(obstacles) == 0):
        return np.zeros((0, 2), dtype), np.zeros((0,), dtype), np.zeros((0, 2), dtype)
    velocities = None
    if isinstance(obstacles, (list, tuple)) and all(hasattr(o, "radius") for o in obstacles):
        for k, o in enumerate(obstacles):
            vel = getattr(o, "velocity", None)
            if np.shape(o.center) != (2,) or np.shape(o.radius) != () or (vel is not None and np.shape(vel) != (2,)):
                raise ValueError(f"obstacles[{k}] must be one circle (center (2,), radius (), velocity (2,)), got "
                                 f"center {np.shape(o.center)}, radius {np.shape(o.radius)} and velocity "
                                 f"{np.shape(vel)}")  # fmt: skip
        centers = [V.as_float_host(f"obstacles[{k}].center", o.center, dtype) for k, o in enumerate(obstacles)]
        radii = [V.as_float_host(f"obstacles[{k}].radius", o.radius, dtype) for k, o in enumerate(obstacles)]
        velocities = [np.zeros(2, dtype) if getattr(o, "velocity", None) is None
                      else V.as_float_host(f"obstacles[{k}].velocity", o.velocity, dtype)
                      for k, o in enumerate(obstacles)]  # fmt: skip
    elif isinstance(obstacles, (list, tuple)) and len(obstacles) in (2, 3):
        centers, radii, *rest = obstacles
        velocities = rest[0] if rest else None
    else:
        raise ValueError(
            "obstacles must be None, an Obstacle, a list of Obstacle objects, a (centers, radii) pair or a "
            f"(centers, radii, velocities) triple, got {obstacles!r}"
        )
    centers = V.as_float_host("obstacles.centers", centers, dtype)
    radii = V.as_float_host("obstacles.radii", radii, dtype)
    if centers.ndim != 2 or centers.shape[-1] != 2:
        raise ValueError(f"obstacles.centers must have shape (K, 2), got {tuple(centers.shape)}")
    if radii.shape != (centers.shape[0],):
        raise ValueError(
            f"obstacles.radii must have shape ({centers.shape[0]},) to match the centers, "
            f"got {tuple(radii.shape)}"
        )
    velocities = np.zeros_like(centers) if velocities is None else V.as_float_host(
        "obstacles.velocities", velocities, dtype)  # fmt: skip
    if velocities.shape != centers.shape:
        raise ValueError(f"obstacles.velocities must have shape {tuple(centers.shape)} to match the centers, "
                         f"got {tuple(velocities.shape)}")  # fmt: skip
    V.check_finite("obstacles.centers", centers)
    V.check_nonnegative("obstacles.radii", radii)
    V.check_finite("obstacles.velocities", velocities)
    return centers, radii, velocities


def _check_climb(climb, spatial: bool, starts, goals, dtype):
    """The climb bounds ``(gamma_min, gamma_max)`` of a 3D fleet (default the vertical
    half-circle), or a ValueError naming ``climb``: given for a planar fleet, out of order, outside
    ``[-pi/2, pi/2]``, or not holding a pose's flight-path angle."""
    if not spatial:
        if climb is not None:
            raise ValueError(f"climb is a bound of 3D fleets (poses (M, 5)), got climb={climb!r} for planar poses")
        return np.asarray([-0.5 * np.pi, 0.5 * np.pi], dtype)
    if climb is None:
        climb = (-0.5 * np.pi, 0.5 * np.pi)
    arr = V.as_float_host("climb", climb, dtype)
    V.check_finite("climb", arr)
    half = 0.5 * np.pi + 1e-12
    if arr.shape != (2,) or not (-half <= arr[0] < arr[1] <= half):
        raise ValueError(f"climb must be (gamma_min, gamma_max) in radians with -pi/2 <= gamma_min < gamma_max "
                         f"<= pi/2, got {climb!r}")  # fmt: skip
    for name, poses in (("starts", starts), ("goals", goals)):
        g = np.asarray(poses)[:, 4]
        bad = (g < arr[0] - 1e-12) | (g > arr[1] + 1e-12)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ValueError(f"{name}[{k}] flight-path angle {g[k]!r} lies outside climb ({arr[0]!r}, {arr[1]!r}): "
                             "no path can meet it")  # fmt: skip
    return arr


def plan_fleet(
    starts,
    goals,
    *,
    kappa_max=0.02,
    safety_radius=5.0,
    v_min=10.0,
    v_max=20.0,
    mode: str = "free",
    obstacles=None,
    key=None,
    lam1=0.008,
    lam2=40.0,
    eda_params=None,
    n_pop: int = 40,
    n_gen: int = 40,
    n_intervals: int | None = None,
    variant: str = eda.DEFAULT_VARIANT,
    n_samples: int = 64,
    n_check: int = 512,
    seed: int | None = None,
    climb=None,
) -> FleetResult:
    r"""Plan ``M`` curvature-bounded PH paths with certified pairwise separation.

    One EDA over the ``2M`` tangent lengths minimises :math:`\sum_i J_i` (paper eq. 19) subject to
    :math:`\kappa_i \le \kappa_{max}`, pairwise separation :math:`\ge 2R_s` at equal times,
    obstacle clearance :math:`\ge R_s` (each UAV at its own flight time) and, in
    ``"simultaneous"`` mode, a common arrival time with speeds in :math:`[V_{min}, V_{max}]`
    (module docstring for the formulation and the certificate).
    The returned fleet is re-evaluated with ``n_check`` time steps; ``feasible`` is ``False``
    whenever any constraint is not certified, so an unsafe fleet is never reported as safe.

    With 3D poses ``(x, y, z, heading, flight_path_angle)`` each UAV flies a spatial PH quintic
    (:func:`phjax.spatial.from_poses`; genes ``eps0, eps1, phi0, phi2``), the separation is
    certified in 3D, ``kappa_max`` bounds the 3D curvature and ``climb`` the flight-path angle
    along every path (:func:`phjax.spatial.plan`'s bounds); there are no obstacles.

    Args:
      starts, goals: ``(M, 3)`` poses ``(x, y, heading rad)`` or ``(M, 5)`` poses
        ``(x, y, z, heading rad, flight_path_angle rad)``.
      kappa_max: curvature bound (1/m), > 0.
      safety_radius: ``R_s`` (m), >= 0.
      v_min, v_max: speed bounds (m/s), ``0 < v_min <= v_max``.
      mode: ``"free"`` (all at ``v_max``) or ``"simultaneous"``.
      obstacles: ``None``, one :class:`phjax.Obstacle` of ``K`` circles (``center (K, 2)``,
        ``radius (K,)``, ``velocity (K, 2)``: :func:`phjax.obstacles.obstacle`), a list of
        objects with ``center``, ``radius`` and optionally ``velocity`` (e.g.
        :class:`phjax.Obstacle`), a pair ``(centers (K, 2), radii (K,))`` (static) or a triple
        ``(centers, radii, velocities (K, 2))``.  Obstacle ``k`` moves at constant velocity
        (m/s; zero: static) from ``center[k]`` at time 0, when every UAV leaves its start; UAV
        ``i`` must keep ``R_s`` from it at every instant of its own flight, at its own speed
        ``V_i`` (``v_max`` in ``"free"`` mode, ``S_i / T`` in ``"simultaneous"`` mode), to its
        arrival ``T_i`` (:func:`phjax.obstacles.min_flight_clearance`, exact).  The obstacles are
        data: new positions or velocities reuse the compiled planner.
      key: one ``jax.random`` key (default ``PRNGKey(0)``).  seed: an integer in
        ``[0, 2**32 - 1]`` instead of ``key`` (``seed=3`` is ``key=jax.random.key(3)``; give one
        of the two).
      lam1, lam2: weights of length and bending energy.
      eda_params: :class:`phjax.EDAParams` (default ``EDAParams()``).
      n_pop, n_gen, n_intervals: EDA sizes (static).
      variant: EDA variant, ``"improved"`` (default: Gaussian-model + surrogate local search, better in ``2M``
        dimensions) or ``"paper"`` (see :func:`phjax.eda.minimize`).
      n_samples: time steps of the separation check inside the optimiser (static).
      n_check: time steps of the final check of the returned fleet (static).
      climb: ``(gamma_min, gamma_max)`` flight-path angle bounds (radians) of a 3D fleet
        (default ``(-pi/2, pi/2)``: none); the poses' own angles must lie inside.

    Returns:
      :class:`FleetResult`.

    Example:
      >>> import math
      >>> r = plan_fleet([[0, 0, 0], [0, 50, 0]], [[300, 0, 0], [300, 50, 0]], n_pop=10, n_gen=5)
      >>> bool(r.feasible)
      True
    """
    key = V.prng_key(key, seed)
    V.check_single_key(key)
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if variant not in eda.VARIANTS:
        raise ValueError(f"variant must be one of {eda.VARIANTS}, got {variant!r}")
    for name, val in (
        ("n_pop", n_pop),
        ("n_gen", n_gen),
        ("n_samples", n_samples),
        ("n_check", n_check),
    ):
        if not isinstance(val, int) or isinstance(val, bool) or val < 1:
            raise ValueError(f"{name} must be a positive integer, got {val!r}")
    dtype = jnp.result_type(float)
    starts = V.as_float_host("starts", starts, dtype)  # checked on the host, moved once checked
    goals = V.as_float_host("goals", goals, dtype)
    for name, arr in (("starts", starts), ("goals", goals)):
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[-1] not in (3, 5):
            raise ValueError(f"{name} must have shape (M, 3) (x, y, heading) or (M, 5) (x, y, z, heading, "
                             f"flight_path_angle) with M >= 1, got shape {tuple(arr.shape)}: "
                             f"{np.asarray(arr).tolist()}")  # fmt: skip
        V.check_finite(name, arr)
    if starts.shape != goals.shape:
        raise ValueError(
            f"starts and goals must have the same shape (M, 3) or (M, 5), got {tuple(starts.shape)} and "
            f"{tuple(goals.shape)}"
        )
    spatial = starts.shape[-1] == 5
    npos = 3 if spatial else 2
    same = np.all(np.asarray(starts)[:, :npos] == np.asarray(goals)[:, :npos], axis=-1)
    if np.any(same):
        k = int(np.argmax(same))
        raise ValueError(
            f"starts[{k}] and goals[{k}] positions must differ, "
            f"both are {np.asarray(starts)[k, :npos]}"
        )
    climb_range = _check_climb(climb, spatial, starts, goals, dtype)
    scalars = {}
    for name, val in (
        ("kappa_max", kappa_max),
        ("safety_radius", safety_radius),
        ("v_min", v_min),
        ("v_max", v_max),
        ("lam1", lam1),
        ("lam2", lam2),
    ):
        arr = V.as_float_host(name, val, dtype)
        if arr.ndim != 0:
            raise ValueError(f"{name} must be a scalar, got shape {tuple(arr.shape)}")
        scalars[name] = arr
    V.check_positive("kappa_max", scalars["kappa_max"])
    V.check_nonnegative("safety_radius", scalars["safety_radius"])
    V.check_positive("v_min", scalars["v_min"])
    V.check_positive("v_max", scalars["v_max"])
    V.check_nonnegative("lam1", scalars["lam1"])
    V.check_nonnegative("lam2", scalars["lam2"])
    if float(scalars["v_min"]) > float(scalars["v_max"]):
        raise ValueError(f"v_min must be <= v_max, got v_min={float(v_min)}, v_max={float(v_max)}")
    centers, radii, velocities = _check_obstacles(obstacles, dtype)
    if spatial and centers.shape[0] > 0:
        raise ValueError(f"obstacles must be None for a 3D fleet (the obstacles are planar circles), got "
                         f"{centers.shape[0]} obstacles")  # fmt: skip
    if key is None:
        key = jax.random.PRNGKey(0)
    if eda_params is None:
        eda_params = eda.EDAParams()
    elif not hasattr(eda_params, "_fields"):
        raise ValueError(f"eda_params must be an EDAParams, got {type(eda_params).__name__}")
    else:
        for name, v in zip(eda_params._fields, eda_params, strict=True):
            V.as_float_host(f"eda_params.{name}", v, dtype)
    kw = {} if n_intervals is None else {"n_intervals": n_intervals}
    algorithm = eda.make(variant, n_pop=n_pop, n_gen=n_gen, **kw)
    algorithm.check_params(eda_params)
    starts, goals, centers, radii, velocities = (jnp.asarray(x, dtype) for x in (starts, goals, centers, radii,
                                                                            velocities))  # fmt: skip
    scalars = {k: jnp.asarray(v, dtype) for k, v in scalars.items()}
    params = FleetParams(
        scalars["lam1"],
        scalars["lam2"],
        scalars["kappa_max"],
        scalars["safety_radius"],
        scalars["v_min"],
        scalars["v_max"],
    )
    curves, genes, ev, hist, n_evals = _plan(starts, goals, params, centers, radii, velocities,
                                             jnp.asarray(climb_range, dtype),
                                             key, eda_params, mode=mode, algorithm=algorithm, n_samples=n_samples,
                                             n_check=n_check)  # fmt: skip
    eps, phi = genes[:, :2], (genes[:, 2:] if spatial else None)
    m = starts.shape[0]
    if m > 1:
        k = int(jnp.argmin(ev.pair_separation_bound))
        i, j = (np.asarray(a) for a in _pairs(m))
        pair = jnp.asarray([i[k], j[k]])
        sep, sep_lb = jnp.min(ev.pair_separation), jnp.min(ev.pair_separation_bound)
    else:
        pair = jnp.asarray([0, 0])
        sep = sep_lb = jnp.asarray(jnp.inf, dtype)
    return FleetResult(
        curves,
        eps,
        ev,
        ev.feasible,
        ev.cost,
        sep,
        sep_lb,
        pair,
        hist,
        n_evals,
        mode,
        params,
        starts,
        goals,
        centers,
        radii,
        phi,
        velocities,
    )
