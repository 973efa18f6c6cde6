r"""Parameter sweeps: many PH problems x parameters in batched, compiled, chunked calls.

A sweep evaluates a *point function* -- by default :func:`pose_metrics`, the measures of the
paper's minimum-energy PH quintic for one pose pair and one ``(eps0, eps1)`` -- on every point of
an outer-product grid (or a zipped list) of named parameter axes:

* ``problem``: pairs of poses ``start[i], goal[i]`` (always present; length 1 for one problem),
* ``theta_s``, ``theta_f``: headings (radians) overriding those of the poses,
* ``eps0``, ``eps1`` or the tied ``eps`` (``eps0 = eps1``): control-polygon legs (m), or fractions
  of ``d = |P0 P5|`` with ``relative=True`` (the paper's Table 1 and Fig. 7),
* ``kappa_max``, ``lambda1``, ``lambda2``: the curvature bound and the weights of eq. (19),
* ``obstacle_x``, ``obstacle_y``: the centre of the first of the ``obstacles`` (m),
* any further keyword of a user-supplied point function (``extra=``).

Obstacles (static or moving circles, :class:`phjax.Obstacle`) are data of the sweep: every point
function sees them, reports the smallest ``clearance`` along the flight and counts it in
``feasible``; a new obstacle position, or a grid of them, reuses the compiled chunk.

A parameter given as a scalar is held fixed; a 1-D sequence makes it an axis.  The flat grid is
processed ``chunk_size`` points at a time by one compiled function (the grid coordinates of a
chunk are computed *inside* it from the flat index, so no full-size input is ever built); the
chunk results are copied into the result arrays (``store=True``), streamed to a CSV file, and/or
folded into running reductions (min / max / argmin per field and a feasible count), so with
``store=False`` peak memory is bounded by the chunk whatever the grid size.

When several devices are visible (GPUs, TPU cores, forced host devices, or hosts joined with
``jax.distributed``) every chunk is spread over all of them along a one-axis device mesh with a
:class:`jax.sharding.NamedSharding`; the user's code does not change, and results equal the
single-device ones.

Example:
  >>> import math
  >>> r = sweep([0, 0, 0], [600, 800, 2 * math.pi / 3],
  ...           theta_s=[0.0, math.pi / 6], eps=[1 / 15, 1 / 10], relative=True)
  >>> r.axes, r.shape
  (('problem', 'theta_s', 'eps'), (1, 2, 2))
"""

from __future__ import annotations

import concurrent.futures
import csv
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import ph
from phjax import progress as _progress
from phjax import runtime as _runtime
from phjax._chunkstore import ChunkStore, run_chunks
from phjax._entry import _stable, _Unstable, entry_point
from phjax.objective import ObjectiveParams, PlanObstacles, obstacle_clearance, path_cost

__all__ = ["SweepResult", "sweep", "pose_metrics", "spatial_pose_metrics", "PlanPoint", "plan_point", "AXES", "FIELDS",
           "PLAN_FIELDS", "PLAN_AXES", "SPATIAL_AXES", "SPATIAL_FIELDS", "OBSTACLE_FIELD"]

#: Built-in parameter axes, in the order they appear in a result.
AXES = ("problem", "theta_s", "theta_f", "eps0", "eps1", "eps", "kappa_max", "lambda1", "lambda2", "obstacle_x",
        "obstacle_y")  # fmt: skip

#: The extra field of every point function when the sweep has obstacles: the smallest clearance of
#: the point's path from them along the flight (:func:`phjax.objective.obstacle_clearance`, m).
OBSTACLE_FIELD = "clearance"

#: The keys under which a sweep's obstacle data travel among the fixed parameters (traced).
_OBSTACLE_KEYS = ("obstacles.center", "obstacles.radius", "obstacles.clearance", "obstacles.velocity",
                  "obstacles.speed")  # fmt: skip

#: Fields returned by :func:`pose_metrics`.
FIELDS = (
    "length",
    "max_curvature",
    "energy",
    "rotation_index",
    "objective",
    "branch",
    "valid",
    "feasible",
)

_SELECT = {"energy": 2, "rotation": 3, "length": 0}  # index into CurveMetrics


def pose_metrics(
    start,
    goal,
    eps0,
    eps1,
    kappa_max,
    lambda1,
    lambda2,
    *,
    relative: bool = False,
    by: str = "energy",
    obstacles: PlanObstacles | None = None,
) -> dict[str, jax.Array]:
    r"""Measures of the selected PH quintic joining two poses (one point of a sweep).

    Builds the four Hermite interpolants (paper eqs. 3-16, corrected, see ``docs/errata.md``),
    picks one by ``by`` (the paper: minimum bending energy :math:`E=\int\kappa^2\sigma\,dt`,
    eq. 17) and returns its exact length (eq. 1), max :math:`|\kappa|` (eq. 18), energy, absolute
    rotation index, the objective :math:`J = \lambda_1 s + \lambda_2 E` (eq. 19) and
    ``feasible = valid & (max|kappa| <= kappa_max)`` (constraint 1).  ``objective`` is ``+inf``
    where infeasible.

    Args:
      start, goal: ``(3,)`` poses ``(x, y, heading)``.
      eps0, eps1: scalars, control-polygon legs ``|p1-p0|``, ``|p5-p4|`` (fractions of
        ``d = |P0 P5|`` when ``relative``).
      kappa_max, lambda1, lambda2: scalars.
      relative: eps given as fractions of ``d`` (static).
      by: ``"energy"``, ``"rotation"`` or ``"length"`` (static).
      obstacles: optional :class:`phjax.objective.PlanObstacles` (data): the selected branch's
        smallest ``clearance`` along the flight is reported, and ``feasible`` also requires it
        ``>= obstacles.clearance`` (the branch is still selected by ``by``).

    Returns:
      dict of scalars, keys :data:`FIELDS` (and ``clearance`` with obstacles); ``branch`` is the
      index into :data:`phjax.ph.BRANCHES`.
    """
    if relative:
        d = jnp.hypot(goal[0] - start[0], goal[1] - start[1])
        eps0, eps1 = eps0 * d, eps1 * d
    c = ph.from_poses(start, goal, eps0, eps1)
    m = ph.metrics(c)
    score = m[_SELECT[by]]
    k = jnp.argmin(score)
    pick = lambda a: a[k]  # noqa: E731
    valid = pick(m.valid)
    kmax = pick(m.max_curvature)
    length, energy = pick(m.length), pick(m.energy)
    feasible = valid & (kmax <= kappa_max)
    out = {}
    if obstacles is not None:
        out[OBSTACLE_FIELD] = obstacle_clearance(ph.take_branch(c, k), obstacles)
        feasible = feasible & (out[OBSTACLE_FIELD] >= obstacles.clearance)
    cost = path_cost(length, energy, ObjectiveParams(lambda1, lambda2, kappa_max))
    objective = jnp.where(feasible, cost, jnp.inf)
    return {
        "length": length,
        "max_curvature": kmax,
        "energy": energy,
        "rotation_index": pick(m.rotation_index),
        "objective": objective,
        "branch": k.astype(jnp.int32),
        "valid": valid,
        "feasible": feasible,
        **out,
    }


#: Further axes of a sweep over 3D poses ``(x, y, z, heading, flight_path_angle)``: the free
#: angles of the spatial family, the flight-path angles overriding the poses', the climb bounds.
SPATIAL_AXES = ("phi0", "phi2", "gamma_s", "gamma_f", "gamma_min", "gamma_max")

#: Fields returned by :func:`spatial_pose_metrics`.
SPATIAL_FIELDS = ("length", "max_curvature", "max_torsion", "climb_min", "climb_max", "energy", "objective", "valid",
                  "feasible")  # fmt: skip


def spatial_pose_metrics(start, goal, eps0, eps1, phi0, phi2, kappa_max, lambda1, lambda2, gamma_min, gamma_max, *,
                         relative: bool = False) -> dict[str, jax.Array]:  # fmt: skip
    r"""Measures of the spatial PH quintic joining two 3D poses (one point of a 3D sweep).

    :func:`phjax.spatial.from_poses` with ``(eps0, eps1, phi0, phi2)``, then
    :func:`phjax.spatial.metrics`: exact length, max curvature, max :math:`|	au|`, the climb
    range, bending energy; the objective :math:`J = \lambda_1 s + \lambda_2 E` (eq. 19) and
    ``feasible = valid & max kappa <= kappa_max & gamma_min <= gamma(t) <= gamma_max``
    (:func:`phjax.spatial.plan`'s bounds without torsion).  ``objective`` is ``+inf`` where infeasible.

    Args:
      start, goal: ``(5,)`` poses ``(x, y, z, heading, flight_path_angle)``.
      eps0, eps1: scalars (fractions of the 3D distance ``d`` when ``relative``).
      phi0, phi2: the free angles (radians).
      kappa_max, lambda1, lambda2, gamma_min, gamma_max: scalars (angles in radians).
      relative: eps given as fractions of ``d`` (static).

    Returns:
      dict of scalars, keys :data:`SPATIAL_FIELDS`.
    """
    from phjax import spatial

    if relative:
        d = jnp.sqrt(jnp.sum((goal[:3] - start[:3]) ** 2))
        eps0, eps1 = eps0 * d, eps1 * d
    m = spatial.metrics(spatial.from_poses_unchecked(start, goal, eps0, eps1, phi0, phi2))
    feasible = m.valid & (m.max_curvature <= kappa_max) & (m.climb_min >= gamma_min) & (m.climb_max <= gamma_max)
    cost = path_cost(m.length, m.energy, ObjectiveParams(lambda1, lambda2, kappa_max))
    return {"length": m.length, "max_curvature": m.max_curvature, "max_torsion": m.max_torsion,
            "climb_min": m.climb_min, "climb_max": m.climb_max, "energy": m.energy,
            "objective": jnp.where(feasible, cost, jnp.inf), "valid": m.valid, "feasible": feasible}  # fmt: skip


#: Fields returned by :class:`PlanPoint` (one optimised plan per point).
PLAN_FIELDS = ("J", "length", "max_curvature", "energy", "eps0", "eps1", "branch", "feasible", "n_evals")
#: Extra axes a plan sweep understands (``extra=``): the start-goal distance and the numeric
#: parameters of the EDA (:class:`phjax.EDAParams`).
PLAN_AXES = ("distance", "p_e", "A", "B", "P_a", "p_c", "P_i", "p_u", "sigma", "mu", "shrink")


@dataclass(frozen=True)
class PlanPoint:
    r"""Point function of a sweep of optimised plans: :func:`phjax.planner.plan_one` at each point.

    Each point is one EDA run minimising :math:`J = \lambda_1 s + \lambda_2 E` (eq. 19) under
    :math:`\max|\kappa| \le \kappa_{max}`, with the key ``fold_in(key(seed), flat index)``: a
    point's plan depends on its index only, never on the chunking or the executor, and equals
    :func:`phjax.plan` with that key.  A whole chunk is one vmapped, compiled call.  Build it with
    :func:`plan_point`.

    Call arguments (scalars; traced): ``start, goal`` ``(3,)``, ``kappa_max``, ``lambda1``,
    ``lambda2``, ``index`` and optionally ``distance`` (the goal moved along the start-goal line
    to this distance from the start), ``obstacles`` (a :class:`phjax.objective.PlanObstacles`,
    as in :func:`phjax.plan`) and any :class:`phjax.EDAParams` field.

    Returns:
      dict of scalars, keys :data:`PLAN_FIELDS` (and ``clearance`` with obstacles; ``J`` is
      ``+inf`` where infeasible).
    """

    settings: Any
    seed: int = 0
    needs_index = True  # class attribute: the sweep passes the flat index

    def __call__(self, start, goal, kappa_max, lambda1, lambda2, index, distance=None, obstacles=None,
                 **eda_params):  # fmt: skip
        from phjax import eda
        from phjax import objective as obj
        from phjax.planner import plan_one

        dtype = start.dtype
        if distance is not None:
            d = goal[:2] - start[:2]
            goal = goal.at[:2].set(start[:2] + distance * d / jnp.hypot(d[0], d[1]))
        key = jax.random.fold_in(jax.random.key(self.seed), index)
        params = eda.EDAParams(**{k: jnp.asarray(eda_params.get(k, v), dtype)
                                  for k, v in eda.EDAParams()._asdict().items()})  # fmt: skip
        objective = obj.ObjectiveParams(jnp.asarray(lambda1, dtype), jnp.asarray(lambda2, dtype),
                                        jnp.asarray(kappa_max, dtype))  # fmt: skip
        r = plan_one(start, goal, key, objective, params, self.settings, obstacles=obstacles)
        out = {"J": r.J, "length": r.length, "max_curvature": r.max_curvature, "energy": r.energy,
               "eps0": r.eps[0], "eps1": r.eps[1], "branch": r.branch.astype(jnp.int32), "feasible": r.feasible,
               "n_evals": r.n_evals.astype(jnp.int32)}  # fmt: skip
        if obstacles is not None:
            out[OBSTACLE_FIELD] = r.clearance
        return out


def plan_point(*, n_pop: int = 10, n_gen: int = 10, n_intervals: int = 10, stall: int | None = None,
               variant: str | None = None, n_local: int | None = None, vaccine: bool = True,
               seed: int = 0) -> PlanPoint:  # fmt: skip
    """A checked :class:`PlanPoint`: ``sweep(..., point_fn=plan_point(n_gen=20), kappa_max=[...])``.

    Args:
      n_pop, n_gen, n_intervals, stall, n_local, variant: the EDA (as in :func:`phjax.plan`).
      vaccine: the boundary-curvature vaccine.
      seed: integer seed of the per-point keys.
    """
    from phjax import eda
    from phjax import planner as pl

    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    variant = eda.DEFAULT_VARIANT if variant is None else variant
    if variant not in eda.VARIANTS:
        raise ValueError(f"variant must be one of {eda.VARIANTS}, got {variant!r}")
    algorithm = pl._algorithm(variant, n_pop, n_gen, n_intervals, n_local, stall)
    settings = pl._settings(algorithm, bool(vaccine), None, (pl.obj.EPS_LOW, pl.obj.EPS_HIGH))
    return PlanPoint(settings, seed)


# ---------------------------------------------------------------------------------------------
# result


@dataclass(frozen=True)
class SweepResult:
    """Results of :func:`sweep`, arrays with named axes.

    Attributes:
      axes: axis names, in order (``"case"`` alone for a zipped list sweep).
      coords: per axis its coordinate values; ``"problem"`` holds the problem index, with the
        poses in ``starts``/``goals``; a list sweep has one coordinate array per parameter.
      data: field -> array of shape :attr:`shape` (empty when run with ``store=False``).
      summary: field -> ``{"min", "max", "argmin"}`` over all points (``argmin`` a dict of
        coordinates); plus ``"n_points"`` and, if present, ``"n_feasible"``.
      starts, goals: ``(P, 3)`` problem poses.
      fixed: the parameters held fixed (not axes).
      shape: grid shape.
    """

    axes: tuple[str, ...]
    coords: dict[str, np.ndarray]
    data: dict[str, np.ndarray]
    summary: dict[str, Any]
    starts: np.ndarray
    goals: np.ndarray
    fixed: dict[str, Any] = field(default_factory=dict)
    shape: tuple[int, ...] = ()

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.data:
            raise KeyError(
                f"no field {name!r} stored (fields: {sorted(self.data)}; run with store=True)"
            )
        return self.data[name]

    def to_npz(self, path: str | Path) -> Path:
        """Write ``data`` (one array per field), ``coord_<axis>`` arrays, poses and axis names."""
        path = Path(path)
        arrays = {f"coord_{k}": np.asarray(v) for k, v in self.coords.items()}
        arrays.update({k: np.asarray(v) for k, v in self.data.items()})
        arrays["axes"] = np.asarray(self.axes)
        arrays["starts"], arrays["goals"] = self.starts, self.goals
        np.savez_compressed(path, **arrays)
        return path

    def to_dict(self) -> dict:
        """Every field as plain values: ``axes`` and ``shape`` as lists, ``coords``, ``data``,
        ``summary``, ``fixed`` as dicts of NumPy arrays / Python numbers, the poses as arrays.
        :func:`phjax.jsonable` turns the arrays into lists for ``json.dumps``."""
        from phjax import _results

        return {"axes": list(self.axes), "shape": list(self.shape), "coords": _results.plain(self.coords),
                "data": _results.plain(self.data), "summary": _results.plain(self.summary),
                "starts": np.asarray(self.starts), "goals": np.asarray(self.goals),
                "fixed": _results.plain(self.fixed)}  # fmt: skip

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one row per grid point: the columns of :meth:`to_csv`
        (coordinates, the problem's poses, then the fields).  Needs stored data; ``ImportError``
        without pandas."""
        from phjax import _results

        if not self.data:
            raise ValueError("to_pandas needs stored data; run with store=True")
        flat = np.arange(int(np.prod(self.shape)))
        cols = _coord_columns(self, flat)
        cols.update({k: np.asarray(v).reshape(-1) for k, v in self.data.items()})
        return _results.dataframe(cols, "point")

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per grid point: coordinates (and the problem's poses) then the fields."""
        if not self.data:
            raise ValueError("to_csv needs stored data; run with store=True or pass csv= to sweep")
        path = Path(path)
        n = int(np.prod(self.shape))
        with path.open("w", newline="") as fh:
            writer = _CsvWriter(fh, self, list(self.data))
            writer.write(np.arange(n), {k: np.asarray(v).reshape(-1) for k, v in self.data.items()})
        return path


def _coord_columns(r: SweepResult, flat: np.ndarray) -> dict[str, np.ndarray]:
    """The coordinate columns of the grid points ``flat`` (flat indices): per axis its value, and
    for ``problem`` the index and the poses, for a zipped list ``case`` and each parameter."""
    idx = np.unravel_index(flat, r.shape)
    cols: dict[str, np.ndarray] = {}
    for ax, ii in zip(r.axes, idx, strict=True):
        if ax == "problem":
            cols["problem"] = ii
            parts = ("x", "y", "theta") if np.shape(r.starts)[-1] == 3 else ("x", "y", "z", "heading", "gamma")
            for name, poses in (("start", r.starts), ("goal", r.goals)):
                for j, part in enumerate(parts):
                    cols[f"{name}_{part}"] = np.asarray(poses)[ii, j]
        elif ax == "case":
            cols["case"] = ii
            cols.update({k: np.asarray(v)[ii] for k, v in r.coords.items() if k != "case"})
        else:
            cols[ax] = np.asarray(r.coords[ax])[ii]
    return cols


class _CsvWriter:
    """Streams rows ``coords..., fields...`` chunk by chunk."""

    def __init__(self, fh, result_like: SweepResult, fields: list[str]):
        self.fh, self.r, self.fields = fh, result_like, fields
        self.w = csv.writer(fh)
        self.w.writerow(list(_coord_columns(result_like, np.zeros(0, int))) + fields)

    def write(self, flat: np.ndarray, values: Mapping[str, np.ndarray]) -> None:
        cols = list(_coord_columns(self.r, flat).values())
        cols += [np.asarray(values[f]) for f in self.fields]
        rows = np.stack([np.asarray(c, dtype=object) for c in cols], axis=1)
        self.w.writerows(rows.tolist())


# ---------------------------------------------------------------------------------------------
# running


def _mesh():
    devices = jax.devices()
    if len(devices) <= 1:
        return None
    return jax.sharding.Mesh(np.asarray(devices), ("batch",))


def _point(params: dict, point_fn, relative, by):
    obstacles = params.pop("obstacles", None)
    if point_fn is None and params["start"].shape[-1] == 5:
        return spatial_pose_metrics(**params, relative=relative)
    if point_fn is None:
        return pose_metrics(
            params["start"], params["goal"], params["eps0"], params["eps1"],
            params["kappa_max"], params["lambda1"], params["lambda2"], relative=relative, by=by,
            obstacles=obstacles,
        )
    return point_fn(**params) if obstacles is None else point_fn(**params, obstacles=obstacles)


def _point_obstacles(p: dict) -> None:
    """Replace the sweep's obstacle data among the parameters ``p`` (:data:`_OBSTACLE_KEYS`) by one
    :class:`phjax.objective.PlanObstacles` under ``"obstacles"``, the first centre moved to the
    point's ``obstacle_x``, ``obstacle_y``."""
    if _OBSTACLE_KEYS[0] not in p:
        return
    center, radius, clearance, velocity, speed = (p.pop(k) for k in _OBSTACLE_KEYS)
    for name, j in (("obstacle_x", 0), ("obstacle_y", 1)):
        if name in p:
            center = center.at[0, j].set(p.pop(name))
    p["obstacles"] = PlanObstacles(center, radius, clearance, velocity, speed)


@entry_point(static_argnames=("shape", "names", "point_fn", "relative", "by", "zipped"))
def _chunk(flat, axis_values, fixed, *, shape, names, point_fn, relative, by, zipped):
    """Evaluate the point function at flat grid indices ``flat`` (``(C,)``, maybe sharded)."""
    total = math.prod(shape)
    flat = jnp.minimum(flat, total - 1)  # padding beyond the grid repeats the last point

    def one(i):
        if zipped:
            idx = {n: i for n in names}
        else:
            parts = jnp.unravel_index(i, shape)
            idx = dict(zip(names, parts, strict=True))
        p = dict(fixed)
        for n in names:
            if n == "problem":
                p["start"] = axis_values["starts"][idx[n]]
                p["goal"] = axis_values["goals"][idx[n]]
            else:
                p[n] = axis_values[n][idx[n]]
        if "eps" in p:
            e = p.pop("eps")
            p["eps0"] = p["eps1"] = e
        heading = 2 if p["start"].shape[-1] == 3 else 3  # (x, y, heading) or (x, y, z, heading, gamma)
        for name, pose, k in (("theta_s", "start", heading), ("theta_f", "goal", heading), ("gamma_s", "start", 4),
                              ("gamma_f", "goal", 4)):  # fmt: skip
            if name in p:
                p[pose] = p[pose].at[k].set(p.pop(name))
        _point_obstacles(p)
        if getattr(point_fn, "needs_index", False):
            p["index"] = i
        return _point(p, point_fn, relative, by)

    return jax.vmap(one)(flat)


def _sweep_obstacles(obstacles, clearance, speed, obstacle_x, obstacle_y, width: int, dtype) -> dict:
    """The checked obstacle data of :func:`sweep` as fixed parameters (:data:`_OBSTACLE_KEYS`;
    empty without obstacles), or a ValueError naming the argument."""
    from phjax.planner import check_obstacles

    if obstacles is None:
        given = [(k, v) for k, v in (("clearance", clearance), ("speed", speed), ("obstacle_x", obstacle_x),
                                     ("obstacle_y", obstacle_y)) if v is not None]  # fmt: skip
        if given:
            raise ValueError(f"{given[0][0]} needs obstacles= (a phjax.Obstacle), got {given[0][0]}={given[0][1]!r} "
                             "and no obstacles")  # fmt: skip
        return {}
    if width != 3:
        raise ValueError("obstacles are circles in the plane: a sweep with obstacles needs planar poses "
                         "(x, y, heading)")  # fmt: skip
    data = check_obstacles(obstacles, 0.0 if clearance is None else clearance, speed, dtype)
    centers = data[0]
    if centers.ndim != 2:
        raise ValueError(f"obstacles.center must have shape (K, 2) or (2,) in a sweep (sweep positions with "
                         f"obstacle_x, obstacle_y), got shape {tuple(np.shape(obstacles.center))}")  # fmt: skip
    for name, x in (("clearance", data[2]), ("speed", data[4])):
        if np.ndim(x) != 0:
            raise ValueError(f"{name} must be a number in a sweep, got shape {tuple(np.shape(x))}")
    if centers.shape[0] == 0 and (obstacle_x is not None or obstacle_y is not None):
        name = "obstacle_x" if obstacle_x is not None else "obstacle_y"
        raise ValueError(f"{name} moves the first obstacle, but obstacles has none (center of shape (0, 2))")
    return {k: jax.device_put(np.asarray(v)) for k, v in zip(_OBSTACLE_KEYS, data, strict=True)}


def _as_axis(name: str, x, dtype):
    """Scalar -> (False, scalar array); 1-D -> (True, array). Names the key on bad input."""
    arr = V.as_float_host(name, x, dtype)  # checked on the host, then moved: no compilation
    if name != "kappa_max":  # kappa_max = inf means "unconstrained"
        V.check_finite(name, arr)
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence, got shape {tuple(arr.shape)}")
    if arr.ndim == 1 and arr.shape[0] == 0:
        raise ValueError(f"{name} must not be an empty range")
    return arr.ndim == 1, jax.device_put(arr) if isinstance(arr, np.ndarray) else arr


def sweep(
    start,
    goal,
    *,
    eps0=None,
    eps1=None,
    eps=None,
    theta_s=None,
    theta_f=None,
    kappa_max=math.inf,
    lambda1=1.0,
    lambda2=1.0,
    obstacles=None,
    clearance=None,
    speed=None,
    obstacle_x=None,
    obstacle_y=None,
    relative: bool = False,
    by: str = "energy",
    phi0=None,
    phi2=None,
    gamma_s=None,
    gamma_f=None,
    gamma_min=None,
    gamma_max=None,
    point_fn: Callable[..., Mapping[str, jax.Array]] | None = None,
    extra: Mapping[str, Any] | None = None,
    grid: bool = True,
    chunk_size: int = 16384,
    store: bool = True,
    csv: str | Path | None = None,
    progress: bool | Callable[[int, int], None] = False,
    dtype=None,
    executor: concurrent.futures.Executor | None = None,
    chunks: str | Path | None = None,
) -> SweepResult:
    r"""Evaluate PH measures over a grid (or list) of problems and parameters, in chunks.

    The default point function is :func:`pose_metrics` (the paper's min-energy branch, its
    length, max curvature, energy, eq. (19) objective and feasibility).  Shapes of the result:
    one axis per non-scalar parameter, in the order of :data:`AXES` then ``extra``.

    With 3D poses ``(x, y, z, heading, flight_path_angle)`` the point function is
    :func:`spatial_pose_metrics` (fields :data:`SPATIAL_FIELDS`; ``by`` does not apply: the
    spatial family is parametrised by ``phi0, phi2`` instead of branches), with the further axes
    :data:`SPATIAL_AXES`.

    Args:
      start, goal: ``(3,)`` or ``(P, 3)`` poses ``(x, y, heading rad)`` (broadcast to ``(P, 3)``),
        or ``(5,)`` / ``(P, 5)`` poses ``(x, y, z, heading, flight_path_angle)``; axis ``problem``.
      eps0, eps1, eps: tangent lengths (m, or fractions of ``d`` with ``relative``), scalar or 1-D.
        Give ``eps`` (ties ``eps0 = eps1``) or ``eps0`` and ``eps1``.
      theta_s, theta_f: headings (rad) overriding the poses' headings, scalar or 1-D.
      kappa_max, lambda1, lambda2: curvature bound (> 0, ``inf`` for none) and eq. (19) weights
        (finite, >= 0), scalar or 1-D; with ``point_fn`` these are not checked.
      obstacles: optional circles of a planar sweep, static or moving, a :class:`phjax.Obstacle`
        of ``K`` circles (``center`` ``(K, 2)`` or ``(2,)``, as in :func:`phjax.plan`, no batch
        axes: sweep positions with ``obstacle_x``, ``obstacle_y``).  Data, not a static argument:
        the point function gets them (``obstacles=``, a :class:`phjax.objective.PlanObstacles`),
        adds the field ``clearance`` (smallest along the flight) and ``feasible`` requires it
        ``>= clearance``.  A new set of the same ``K`` reuses the compiled chunk.
      clearance: the required clearance (the safety radius, m; finite, >= 0; default 0), a number.
      speed: the UAV speed (m/s, > 0), a number; required when an obstacle moves.
      obstacle_x, obstacle_y: the centre of the first obstacle (m), scalar or 1-D: a grid of
        obstacle positions (1000 of them in one chunk are one compiled call).
      relative: eps are fractions of ``d = |P0 P5|``.
      by: branch selection, ``"energy"`` | ``"rotation"`` | ``"length"``.
      phi0, phi2: free angles of a 3D sweep (radians, default 0), scalar or 1-D.
      gamma_s, gamma_f: flight-path angles (rad) overriding the 3D poses', scalar or 1-D.
      gamma_min, gamma_max: climb bounds of a 3D sweep's feasibility (rad, default ``-pi/2``,
        ``pi/2``), scalar or 1-D.
      point_fn: replaces :func:`pose_metrics`; called (vmapped, jitted) with keyword scalars
        ``start, goal`` ((3,) each), ``eps0, eps1, kappa_max, lambda1, lambda2`` and the ``extra``
        names; returns a dict of scalars.  Must be hashable (a module-level function).
      extra: more named parameters (scalar or 1-D) for ``point_fn``.
      grid: outer product of the axes (True) or a zipped list (False: all 1-D parameters have
        one common length, the single axis ``case``).
      chunk_size: points per compiled call (bounds peak memory); rounded up to a multiple of the
        device count.
      store: keep full result arrays (else only ``summary`` and the CSV stream).
      csv: stream rows to this CSV file as chunks finish.
      progress: ``True`` shows a progress bar on stderr (:func:`phjax.progress.bar`); a callable
        is called as ``progress(done, total)`` after each chunk.
      dtype: floating dtype (default: float64 if x64 is enabled, else float32).
      executor: run the chunks as tasks on this :class:`concurrent.futures.Executor` (a process
        pool with the ``"spawn"`` context, ``dask.distributed.Client.get_executor()``); None runs
        them here, sharded over the local devices.  The result is the same bit for bit (the
        chunks are pure functions of the inputs and their index range, merged in index order);
        ``point_fn`` must then be picklable.  Each worker compiles the chunk program once, or
        loads it from the persistent compilation cache of this process (``docs/cluster.md``).
      chunks: a directory keeping every finished chunk (:class:`phjax._chunkstore.ChunkStore`):
        a rerun with the same inputs loads the verified chunks instead of computing them,
        recomputes damaged ones and refuses a directory of a different sweep (``ValueError``
        naming the differences).  :func:`phjax.distributed.read_chunks` reads it while it runs.

    Returns:
      :class:`SweepResult`.
    """
    if by not in _SELECT:
        raise ValueError(f"by must be one of {sorted(_SELECT)}, got {by!r}")
    if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    for name, flag in (("relative", relative), ("grid", grid), ("store", store)):
        V.check_bool(name, flag)
    if eps is not None and (eps0 is not None or eps1 is not None):
        raise ValueError("give either eps (eps0 = eps1) or eps0 and eps1, not both")
    if point_fn is None and eps is None and (eps0 is None or eps1 is None):
        raise ValueError("eps0 and eps1 (or eps) are required")
    try:
        dtype = jnp.dtype(dtype) if dtype is not None else jnp.result_type(float)
    except TypeError as exc:
        raise ValueError(f"dtype must be a floating dtype such as 'float32', got {dtype!r}") from exc
    if not jnp.issubdtype(dtype, jnp.floating):
        raise ValueError(f"dtype must be floating, got {dtype}")

    # the poses are checked as host values (a bad one costs no compilation), then moved once
    starts = np.asarray(V.as_float_host("start", start, dtype))
    goals = np.asarray(V.as_float_host("goal", goal, dtype))
    for name, poses in (("start", starts), ("goal", goals)):
        if poses.ndim < 1 or poses.shape[-1] not in (3, 5):
            raise ValueError(f"{name} must have shape (..., 3) (x, y, heading) or (..., 5) (x, y, z, heading, "
                             f"flight_path_angle), got shape {poses.shape}: {poses.tolist()}")  # fmt: skip
    if starts.shape[-1] != goals.shape[-1]:
        raise ValueError(f"start and goal must both be planar (3 numbers) or both 3D (5 numbers), got shapes "
                         f"{starts.shape} and {goals.shape}")  # fmt: skip
    V.check_finite("start", starts)
    V.check_finite("goal", goals)
    width = starts.shape[-1]
    if starts.ndim > 2 or goals.ndim > 2:
        raise ValueError(
            f"start and goal must be ({width},) or (P, {width}), got {starts.shape}, {goals.shape}"
        )
    try:
        starts, goals = np.broadcast_arrays(np.atleast_2d(starts), np.atleast_2d(goals))
    except ValueError as exc:
        raise ValueError(
            f"start and goal must broadcast, got {starts.shape}, {goals.shape}"
        ) from exc
    if starts.shape[0] == 0:
        raise ValueError(f"start and goal must hold at least one pose, got shapes {starts.shape}, {goals.shape}")
    npos = 2 if width == 3 else 3
    same = np.all(starts[:, :npos] == goals[:, :npos], axis=-1)
    if np.any(same):
        k = int(np.argmax(same))
        raise ValueError(f"start and goal positions must differ for every problem, problem {k} has both at "
                         f"{starts[k, :npos].tolist()}")  # fmt: skip
    starts, goals = jax.device_put(starts), jax.device_put(goals)

    obstacle_data = _sweep_obstacles(obstacles, clearance, speed, obstacle_x, obstacle_y, width, dtype)
    named: dict[str, Any] = {
        "theta_s": theta_s, "theta_f": theta_f, "eps0": eps0, "eps1": eps1, "eps": eps,
        "kappa_max": kappa_max, "lambda1": lambda1, "lambda2": lambda2, "obstacle_x": obstacle_x,
        "obstacle_y": obstacle_y,
    }
    spatial_named = {"phi0": phi0, "phi2": phi2, "gamma_s": gamma_s, "gamma_f": gamma_f, "gamma_min": gamma_min,
                     "gamma_max": gamma_max}  # fmt: skip
    if width == 3:
        given = [k for k, v in spatial_named.items() if v is not None]
        if given:
            raise ValueError(f"{given[0]} is a parameter of 3D sweeps (poses of 5 numbers), got {given[0]}="
                             f"{spatial_named[given[0]]!r} with planar poses")  # fmt: skip
    else:
        if point_fn is None:  # the defaults of spatial_pose_metrics
            for k, v in (("phi0", 0.0), ("phi2", 0.0), ("gamma_min", -0.5 * math.pi), ("gamma_max", 0.5 * math.pi)):
                if spatial_named[k] is None:
                    spatial_named[k] = v
        named.update(spatial_named)
    if extra:
        for k in extra:
            if k in named or k in ("problem", "start", "goal", "case"):
                raise ValueError(f"extra parameter {k!r} clashes with a built-in name")
        named.update(extra)
    axis_values: dict[str, jax.Array] = {"starts": starts, "goals": goals}
    fixed: dict[str, jax.Array] = {}
    names = ["problem"] if (grid or starts.shape[0] > 1) else []
    lengths = [starts.shape[0]] if names else []
    if not names:
        fixed["start"], fixed["goal"] = starts[0], goals[0]
    fixed.update(obstacle_data)
    for k, v in named.items():
        if v is None:
            continue
        is_axis, arr = _as_axis(k, v, dtype)
        if k in ("eps0", "eps1", "eps") and point_fn is None:
            V.check_positive(k, arr)
        elif k == "kappa_max" and point_fn is None:  # inf: unconstrained; <= 0 or NaN: never feasible
            V.check_positive(k, arr, allow_inf=True)
        elif k in ("lambda1", "lambda2") and point_fn is None:  # a negative weight gives J < 0
            V.check_nonnegative(k, arr)
        if is_axis:
            names.append(k)
            lengths.append(int(arr.shape[0]))
            axis_values[k] = arr
        else:
            fixed[k] = arr
    if not grid:
        if len(set(lengths)) > 1:
            raise ValueError(
                "a list sweep (grid=False) needs every 1-D parameter to have the same length, got "
                + ", ".join(f"{n}: {m}" for n, m in zip(names, lengths, strict=True))
            )
        n_case = lengths[0] if lengths else 1
        shape = (n_case,)
        axes = ("case",)
        coords = {"case": np.arange(n_case)}
        for n in names:
            coords[n] = np.arange(n_case) if n == "problem" else np.asarray(axis_values[n])
    else:
        shape = tuple(lengths)
        axes = tuple(names)
        coords = {
            n: (np.arange(starts.shape[0]) if n == "problem" else np.asarray(axis_values[n]))
            for n in names
        }
    if not names:  # everything fixed: one point
        names, shape = ["case"], (1,)
    total = math.prod(shape)
    if total >= 2**31 and not jax.config.jax_enable_x64:
        raise ValueError(
            f"a grid of {total} points needs 64-bit indices: enable x64 (phjax --x64, or "
            "jax.config.update('jax_enable_x64', True))"
        )

    chunk = min(chunk_size, total)  # boundaries depend on chunk_size and total only
    kwargs = dict(
        shape=shape, names=tuple(names), point_fn=point_fn, relative=bool(relative), by=by,
        zipped=not grid,
    )
    if "case" in names:  # single fixed point
        kwargs["names"] = ()
        kwargs["zipped"] = True

    template = SweepResult(axes, coords, {}, {}, np.asarray(starts), np.asarray(goals),
                           {k: np.asarray(v) for k, v in fixed.items()}, shape)
    task = _SweepTask(
        {k: np.asarray(v) for k, v in axis_values.items()}, {k: np.asarray(v) for k, v in fixed.items()},
        kwargs, chunk, total, bool(jax.config.jax_enable_x64), _runtime.compilation_cache_dir(),
    )  # fmt: skip
    chunk_store = None
    if chunks is not None:
        chunk_store = ChunkStore(chunks, task.config(str(dtype)), total, chunk)
    data: dict[str, np.ndarray] = {}
    summary: dict[str, Any] = {"n_points": total}
    best: dict[str, list] = {}
    bar = progress if callable(progress) else _progress.bar(total, "sweep", "pts", enabled=bool(progress))
    fh = open(csv, "w", newline="") if csv is not None else None  # noqa: SIM115
    writer = None

    def consume(i0, out):
        nonlocal data, writer
        n = len(next(iter(out.values())))
        if store:
            if not data:
                data = {k: np.empty(total, dtype=v.dtype) for k, v in out.items()}
            for k, v in out.items():
                data[k][i0 : i0 + n] = v
        for k, v in out.items():
            _reduce(best, k, v, i0)
        if fh is not None:
            if writer is None:
                writer = _CsvWriter(fh, template, list(out))
            writer.write(np.arange(i0, i0 + n, dtype=np.int64), out)
        bar(i0 + n, total)

    try:
        run_chunks(task if executor is not None else task.local, total, chunk, consume,
                   executor=executor, store=chunk_store)  # fmt: skip
    finally:
        if fh is not None:
            fh.close()
    for k, (lo, lo_at, hi, _count) in best.items():
        summary[k] = {"min": lo, "max": hi, "argmin": _coords_of(template, lo_at)}
        if k == "feasible":
            summary["n_feasible"] = int(best[k][3])
    data = {k: v.reshape(shape) for k, v in data.items()}
    return SweepResult(axes, coords, data, summary, template.starts, template.goals,
                       template.fixed, shape)


def _setup_worker(x64: bool, cache_dir: str | None) -> None:
    """Match this process's JAX settings to the driver's (x64 flag, compilation cache); a no-op
    in the driver itself."""
    if bool(jax.config.jax_enable_x64) != x64:
        jax.config.update("jax_enable_x64", x64)
    if cache_dir is not None and _runtime.compilation_cache_dir() != cache_dir:
        _runtime.enable_compilation_cache(cache_dir)


def _describe(fn) -> str | None:
    """A stable name of a point function for the config hash."""
    if fn is None:
        return None
    try:
        return _stable(fn)
    except _Unstable:
        return f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', type(fn).__qualname__)}"


@dataclass(frozen=True)
class _SweepTask:
    """One sweep's chunk task: ``task(i0)`` evaluates the points ``[i0, i0 + chunk)`` (a pure
    function of the inputs and ``i0``; picklable, so it runs in any worker process)."""

    axis_values: dict
    fixed: dict
    kwargs: dict
    chunk: int
    total: int
    x64: bool
    cache_dir: str | None

    def config(self, dtype: str) -> dict:
        """The inputs that determine the results (hashed by the chunk store)."""
        kw = dict(self.kwargs, point_fn=_describe(self.kwargs["point_fn"]))
        return {"kind": "sweep", "dtype": dtype, "axis_values": self.axis_values, "fixed": self.fixed, **kw}

    def __call__(self, i0: int) -> dict[str, np.ndarray]:
        _setup_worker(self.x64, self.cache_dir)
        return self.local(i0)

    def local(self, i0: int) -> dict[str, np.ndarray]:
        mesh = _mesh()
        n_dev = 1 if mesh is None else mesh.size
        size = -(-self.chunk // n_dev) * n_dev  # padding repeats the last point
        flat = _put(np.arange(i0, i0 + size, dtype=np.int64), mesh)
        axis_values = {k: jnp.asarray(v) for k, v in self.axis_values.items()}
        fixed = {k: jnp.asarray(v) for k, v in self.fixed.items()}
        out = _to_host(_chunk(flat, axis_values, fixed, **self.kwargs))
        n = min(self.chunk, self.total - i0)
        return {k: v[:n] for k, v in out.items()}


def _put(host_idx: np.ndarray, mesh):
    idx = host_idx.astype(np.int64 if jax.config.jax_enable_x64 else np.int32)
    if mesh is None:
        return jnp.asarray(idx)
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    # make_array_from_callback also works when the mesh spans several hosts (jax.distributed):
    # each process supplies only the shards of its own devices.
    return jax.make_array_from_callback(idx.shape, sharding, lambda sl: idx[sl])


def _to_host(out) -> dict[str, np.ndarray]:
    if jax.process_count() > 1:  # pragma: no cover - needs several hosts
        from jax.experimental import multihost_utils

        out = multihost_utils.process_allgather(out, tiled=True)
    return {k: np.asarray(v) for k, v in out.items()}


def _reduce(best: dict, k: str, v: np.ndarray, i0: int) -> None:
    if v.size == 0:
        return
    vv = v.astype(np.float64) if v.dtype != np.bool_ else v.astype(np.int64)
    j = int(np.argmin(vv))
    lo, hi = vv[j], vv.max()
    cnt = int(np.sum(v)) if v.dtype == np.bool_ else 0
    if k not in best:
        best[k] = [lo, i0 + j, hi, cnt]
        return
    b = best[k]
    if lo < b[0]:
        b[0], b[1] = lo, i0 + j
    b[2] = max(b[2], hi)
    b[3] += cnt


def _coords_of(r: SweepResult, flat: int) -> dict[str, Any]:
    idx = np.unravel_index(int(flat), r.shape)
    out: dict[str, Any] = {}
    for ax, i in zip(r.axes, idx, strict=True):
        if ax == "case":
            out["case"] = int(i)
            for k, v in r.coords.items():
                if k != "case":
                    out[k] = np.asarray(v)[i].item()
        elif ax == "problem":
            out["problem"] = int(i)
        else:
            out[ax] = np.asarray(r.coords[ax])[i].item()
    return out
