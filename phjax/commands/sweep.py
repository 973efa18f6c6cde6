"""``phjax sweep CONFIG.toml --out DIR``: run a parameter sweep from a config file.

Config layout (see ``configs/sweep_table1.toml``)::

    [problem]            # one problem, or lists `starts`/`goals` (optionally *_deg)
    start_deg = [0, 0, 0]
    goal_deg = [600, 800, 120]

    [grid]               # each parameter a number (fixed) or a list (an axis)
    theta_s_deg = [0, 30, 60, 90, 120, 150]
    eps = [0.0666667, 0.1, 0.2]        # or eps_range = [start, stop, num]
    relative = true
    kappa_max = 0.02

    [run]
    mode = "grid"        # or "list" (zip the lists)
    chunk_size = 16384
    store = true
    progress = true
    by = "energy"

A sweep of optimised plans names the planner as its point function: ``[run] point = "plan"``,
no ``eps`` (it is optimised); the axes are the headings, ``kappa_max``, ``lambda1``, ``lambda2``
(default the paper's 0.008 and 40), ``distance`` (the goal moved along the start-goal line) and
the numeric EDA parameters (``p_e``, ``A``, ``B``, ``P_a``, ``p_c``, ``P_i``, ``p_u``, ``sigma``,
``mu``, ``shrink``); the EDA's sizes go in a ``[plan]`` table (``n_pop``, ``n_gen``,
``n_intervals``, ``stall``, ``variant``, ``vaccine``, ``seed``; see ``configs/sweep_plans.toml``)
and the fields are :data:`phjax.sweeps.PLAN_FIELDS`; the figure is a heat map of ``J``.

Obstacles (see ``configs/sweep_obstacle.toml``) are an ``[obstacles]`` table: ``center = [x, y]``
or ``centers = [[x, y], ...]``, ``radius`` or ``radii``, optionally ``velocity`` or
``velocities``, ``clearance`` (default 0) and ``speed`` (the UAV's, required when one moves);
the grid keys ``obstacle_x``, ``obstacle_y`` move the first circle.  Every point then reports the
field ``clearance`` and counts it in ``feasible`` (:func:`phjax.sweeps.sweep`); the heat map is
drawn over the obstacle position when both are axes (``J`` for plans, else ``clearance``).

A 3D sweep (see ``configs/sweep3d.toml``) has poses of five numbers ``[x, y, z, heading,
flight_path_angle]`` (``*_deg``: the two angles in degrees) and evaluates
:func:`phjax.sweeps.spatial_pose_metrics` (fields :data:`phjax.sweeps.SPATIAL_FIELDS`); its
further grid keys are :data:`phjax.sweeps.SPATIAL_AXES` (``phi0``, ``phi2``, ``gamma_s``,
``gamma_f``, ``gamma_min``, ``gamma_max``, each also as ``*_deg``); ``[problem] climb_deg =
[gamma_min, gamma_max]`` fixes the climb bounds instead.  A sweep of plans is planar.

A ``*_range`` has at most :data:`MAX_AXIS` (10**6) points and the whole grid at most
:data:`MAX_POINTS` (10**8), checked before anything is allocated.

Writes ``DIR/sweep.npz``, ``DIR/sweep.csv``, ``DIR/summary.json`` and (two or more axes)
``DIR/sweep.png``, a heat map of the max curvature.  Every finished chunk is kept in
``DIR/chunks/`` (:mod:`phjax._chunkstore`): running the same command again skips the chunks
already written (a killed sweep resumes), and a changed config is refused there.
``--workers N`` runs the chunks on a local Dask cluster of N processes, ``--scheduler ADDRESS``
on an existing cluster (``docs/cluster.md``); the results are the same bit for bit.
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path

from phjax.commands import _obstacles
from phjax.config import SEED, Field, climb_field, names_3d, parse_config, read_toml

_GRID_KEYS = ("theta_s", "theta_f", "eps0", "eps1", "eps", "kappa_max", "lambda1", "lambda2", "obstacle_x",
              "obstacle_y")  # fmt: skip
#: Grid keys that move the first obstacle of the ``[obstacles]`` table.
_OBSTACLE_AXES = ("obstacle_x", "obstacle_y")
#: Grid keys of a sweep of plans (``[run] point = "plan"``) beyond the common ones: the
#: start-goal distance and the numeric EDA parameters (:data:`phjax.sweeps.PLAN_AXES`).
_PLAN_KEYS = ("distance", "p_e", "A", "B", "P_a", "p_c", "P_i", "p_u", "sigma", "mu", "shrink")
_ALL_KEYS = _GRID_KEYS + _PLAN_KEYS
_ANGLES = ("theta_s", "theta_f")
#: Grid keys of a 3D sweep beyond the common ones (:data:`phjax.sweeps.SPATIAL_AXES`), all angles.
_SPATIAL_KEYS = ("phi0", "phi2", "gamma_s", "gamma_f", "gamma_min", "gamma_max")
#: Bounds checked before anything is allocated: points of one ``*_range`` axis, and of the grid.
MAX_AXIS = 10**6
MAX_POINTS = 10**8

SCHEMA = {
    "problem": {
        "start": Field("pose", None),
        "goal": Field("pose", None),
        "starts": Field("poses", None),
        "goals": Field("poses", None),
    },
    "grid": {
        **{k: Field("floats", None) for k in _ALL_KEYS},
        "relative": Field(bool, False),
    },
    "obstacles": _obstacles.SCHEMA,
    "plan": {
        "n_pop": Field(int, 10, lambda v: v >= 2, "must be >= 2"),
        "n_gen": Field(int, 10, lambda v: v >= 1, "must be >= 1"),
        "n_intervals": Field(int, 10, lambda v: v >= 1, "must be >= 1"),
        "stall": Field(int, 0, lambda v: v >= 0, "must be >= 0 (0: none)"),
        "variant": Field(str, "improved", lambda v: v in ("improved", "paper"), 'must be "improved" or "paper"'),
        "vaccine": Field(bool, True),
        "seed": SEED,
    },
    "run": {
        "mode": Field(str, "grid", lambda v: v in ("grid", "list"), 'must be "grid" or "list"'),
        "chunk_size": Field(int, 16384, lambda v: v > 0, "must be positive"),
        "store": Field(bool, True),
        "progress": Field(bool, True),
        "by": Field(
            str,
            "energy",
            lambda v: v in ("energy", "rotation", "length"),
            'must be "energy", "rotation" or "length"',
        ),
        "csv": Field(bool, True),
        "point": Field(str, "metrics", lambda v: v in ("metrics", "plan"), 'must be "metrics" or "plan"'),
    },
}


#: The schema of a 3D sweep: poses of five numbers, the climb bounds, the spatial grid keys.
SCHEMA_3D = {
    **SCHEMA,
    "problem": {
        "start": Field("pose3d", None),
        "goal": Field("pose3d", None),
        "starts": Field("poses3d", None),
        "goals": Field("poses3d", None),
        "climb": climb_field(None),
    },
    "grid": {**SCHEMA["grid"], **{k: Field("floats", None) for k in _SPATIAL_KEYS}},
}


def is_3d(data: dict) -> bool:
    """Whether a raw (parsed TOML) sweep config describes 3D poses: ``[problem]`` names ``climb`` /
    ``climb_deg`` or its first pose has five numbers."""
    return names_3d(data, "problem", poses=("start", "goal", "starts", "goals"))


def _prepare_grid(grid: dict, spatial: bool = False) -> tuple[dict, set]:
    """Numbers -> 1-element lists (remembering them as scalars); `*_deg`; `*_range` -> lists.
    ``spatial``: the keys of a 3D sweep are allowed too (all angles)."""
    if not isinstance(grid, dict):
        raise ValueError(f"grid must be a table, got {grid!r}")
    keys = _ALL_KEYS + (_SPATIAL_KEYS if spatial else ())
    angles = _ANGLES + (_SPATIAL_KEYS if spatial else ())
    out, scalars = {}, set()
    for key, val in grid.items():
        base, factor = key, 1.0
        if key.endswith("_range"):
            base = key[: -len("_range")]
            deg = base.endswith("_deg")
            if deg:
                base = base[: -len("_deg")]
            if base not in keys:
                allowed = ", ".join(keys)
                raise ValueError(f"unknown key 'grid.{key}' (allowed here: {allowed})")
            if (
                not isinstance(val, list)
                or len(val) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in val)
                or not isinstance(val[2], int)
            ):
                raise ValueError(f"grid.{key} must be [start, stop, num] with an integer num, got {val!r}")
            if val[2] < 1:
                raise ValueError(f"grid.{key} is an empty range (num = {val[2]})")
            if val[2] > MAX_AXIS:
                raise ValueError(f"grid.{key} asks for {val[2]} points; at most {MAX_AXIS} per axis")
            n = val[2]
            step = (val[1] - val[0]) / (n - 1) if n > 1 else 0.0
            vals = [val[0] + i * step for i in range(n)]
            if base in out:
                raise ValueError(f"give grid.{base} once (also given as grid.{key})")
            out[base] = [math.radians(v) for v in vals] if deg else vals
            continue
        if key.endswith("_deg") and key[: -len("_deg")] in angles:
            base, factor = key[: -len("_deg")], math.pi / 180.0
            if base in grid:
                raise ValueError(f"give either grid.{base} or grid.{key}, not both")
        if base in keys:
            if isinstance(val, (int, float)) and not isinstance(val, bool):
                scalars.add(base)
                val = [val]
            if isinstance(val, list) and len(val) == 0:
                raise ValueError(f"grid.{key} is an empty range")
            if factor != 1.0:
                if not isinstance(val, list) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in val
                ):
                    raise ValueError(f"grid.{key} must be a number or a list of numbers, got {val!r}")
                val = [v * factor for v in val]
            if base in out:
                raise ValueError(f"give grid.{base} once")
            out[base] = val
        else:
            out[key] = val  # parse_config reports unknown keys
    return out, scalars


def _check_size(data: dict) -> None:
    """Refuse a grid of more than :data:`MAX_POINTS` points from the sizes alone (a ``*_range``'s
    ``num``, a list's length), before any ``*_range`` is expanded; the sizes are checked again,
    with the types, once the config is parsed."""
    grid, run = data["grid"], data.get("run", {})
    if not isinstance(grid, dict) or not isinstance(run, dict):
        return  # parse_config names it
    sizes = []
    for key, val in grid.items():
        if key.endswith("_range") and isinstance(val, list) and len(val) == 3 and type(val[2]) is int:
            if val[2] > MAX_AXIS:
                return  # _prepare_grid names the axis before it expands anything
            sizes.append(val[2])
        elif isinstance(val, list) and key != "relative":
            sizes.append(len(val))
    problem = data.get("problem", {})
    starts = problem.get("starts") if isinstance(problem, dict) else None
    sizes.append(len(starts) if isinstance(starts, list) else 1)
    sizes = [n for n in sizes if n > 0]  # an empty axis is reported as such later
    total = math.prod(sizes) if run.get("mode", "grid") == "grid" else max(sizes)
    if total > MAX_POINTS:
        raise ValueError(f"the grid has {total} points ({' x '.join(map(str, sizes))}); at most {MAX_POINTS}")


def _check_climb(kwargs: dict, climb, scalars: set, raw_grid) -> None:
    """The flight-path angles of a 3D sweep: ``gamma_s``, ``gamma_f``, ``gamma_min`` and
    ``gamma_max`` within +-90 deg and every ``gamma_min`` below every ``gamma_max``; ``[problem]
    climb`` sets the two bounds (ValueError naming the key as written, the value in its unit)."""

    def values(k):
        v = kwargs.get(k)
        return [] if v is None else [v] if k in scalars else list(v)

    def written(k, v):
        deg = isinstance(raw_grid, dict) and any(f"{k}_deg{r}" in raw_grid for r in ("", "_range"))
        return (f"grid.{k}_deg", f"{math.degrees(v):g}") if deg else (f"grid.{k}", f"{v!r}")

    if climb is not None:
        given = [k for k in ("gamma_min", "gamma_max") if k in kwargs]
        if given:
            raise ValueError(f"give either problem.climb or grid.{given[0]}, not both")
        kwargs["gamma_min"], kwargs["gamma_max"] = climb
        scalars.update(("gamma_min", "gamma_max"))
    for k in ("gamma_s", "gamma_f", "gamma_min", "gamma_max"):
        for v in values(k):
            if abs(v) > math.pi / 2 + 1e-12:
                name, shown = written(k, v)
                raise ValueError(f"{name} must be within [-90, 90] deg, got {shown}")
    lows, highs = values("gamma_min"), values("gamma_max")
    if lows and highs and max(lows) >= min(highs):
        (lo_name, lo), (hi_name, hi) = written("gamma_min", max(lows)), written("gamma_max", min(highs))
        raise ValueError(f"{lo_name} must lie below {hi_name} at every grid point, got {lo_name} = {lo} >= "
                         f"{hi_name} = {hi}")  # fmt: skip


def config_to_kwargs(data: dict) -> tuple[dict, bool]:
    """Check a parsed TOML dict; return :func:`phjax.sweeps.sweep` kwargs and ``run.csv``."""
    if not isinstance(data, dict):
        raise ValueError("config must be a table")
    data = dict(data)
    spatial = is_3d(data)
    raw_grid = data.get("grid", {})
    scalars: set = set()
    if "grid" in data:
        _check_size(data)
        data["grid"], scalars = _prepare_grid(data["grid"], spatial)
    cfg = parse_config(data, SCHEMA_3D if spatial else SCHEMA)
    prob, grid, run = cfg["problem"], cfg["grid"], cfg["run"]
    if (prob["start"] is None) == (prob["starts"] is None):
        raise ValueError("give exactly one of problem.start and problem.starts")
    if (prob["goal"] is None) == (prob["goals"] is None):
        raise ValueError("give exactly one of problem.goal and problem.goals")
    start = prob["start"] if prob["start"] is not None else prob["starts"]
    goal = prob["goal"] if prob["goal"] is not None else prob["goals"]
    kwargs = {"start": start, "goal": goal}
    plan = run["point"] == "plan"
    if "plan" in data and not plan:
        raise ValueError('the [plan] table needs [run] point = "plan"')
    if spatial and run["point"] == "plan":
        raise ValueError('run.point = "plan" is a sweep of planar plans; a 3D sweep evaluates metrics')
    if spatial:
        _obstacles.refuse_3d(data, "sweep")
    for k in _OBSTACLE_AXES:
        if grid[k] is not None and "obstacles" not in data:
            raise ValueError(f"grid.{k} moves the first obstacle: it needs an [obstacles] table")
    if "obstacles" in data:
        kwargs.update(_obstacles.parse(cfg["obstacles"]))
    for k in _ALL_KEYS + (_SPATIAL_KEYS if spatial else ()):
        v = grid[k]
        if v is not None:
            if k in _PLAN_KEYS and not plan:
                raise ValueError(f'grid.{k} is an axis of a sweep of plans only ([run] point = "plan")')
            if k in ("eps", "eps0", "eps1") and plan:
                raise ValueError(f'grid.{k}: a sweep of plans optimises eps (drop it, or use point = "metrics")')
            kwargs[k] = v[0] if k in scalars else v
    if plan:
        for k, lo, what in (
            ("kappa_max", 0.0, "positive"),
            ("distance", 0.0, "positive"),
            ("lambda1", None, "finite and >= 0"),
            ("lambda2", None, "finite and >= 0"),
        ):
            vals = [kwargs[k]] if k in scalars else kwargs.get(k, [])
            bad = [v for v in vals if not math.isfinite(v) or (v <= lo if lo is not None else v < 0)]
            if bad:
                raise ValueError(f"grid.{k} must be {what}, got {bad[0]!r}")
        kwargs.setdefault("kappa_max", 0.02)
        kwargs.setdefault("lambda1", 0.008)  # the paper's weights (as phjax.plan)
        kwargs.setdefault("lambda2", 40.0)
        scalars = scalars | {k for k in ("kappa_max", "lambda1", "lambda2") if not isinstance(kwargs[k], list)}
    else:
        if "eps" in kwargs and ("eps0" in kwargs or "eps1" in kwargs):
            raise ValueError("give either grid.eps or grid.eps0 and grid.eps1, not both")
        if "eps" not in kwargs and ("eps0" not in kwargs or "eps1" not in kwargs):
            raise ValueError("grid.eps (or both grid.eps0 and grid.eps1) is required")
        for k in ("eps", "eps0", "eps1"):
            if k in kwargs and any(v <= 0 for v in ([kwargs[k]] if k in scalars else kwargs[k])):
                raise ValueError(f"grid.{k} must be positive, got {kwargs[k]!r}")
    if spatial:
        _check_climb(kwargs, prob["climb"], scalars, raw_grid)
    sizes = [len(v) for k, v in kwargs.items() if k in _ALL_KEYS + _SPATIAL_KEYS and k not in scalars]
    sizes.append(len(start) if prob["starts"] is not None else 1)
    total = math.prod(sizes) if run["mode"] == "grid" else max(sizes)
    if total > MAX_POINTS:
        raise ValueError(f"the grid has {total} points ({' x '.join(map(str, sizes))}); at most {MAX_POINTS}")
    kwargs.update(
        relative=grid["relative"],
        grid=run["mode"] == "grid",
        chunk_size=run["chunk_size"],
        store=run["store"],
        progress=run["progress"],
        by=run["by"],
    )
    if plan:
        from phjax.sweeps import plan_point

        extra = {k: kwargs.pop(k) for k in _PLAN_KEYS if k in kwargs}
        if extra:
            kwargs["extra"] = extra
        pl = cfg["plan"]
        kwargs["point_fn"] = plan_point(n_pop=pl["n_pop"], n_gen=pl["n_gen"], n_intervals=pl["n_intervals"],
                                        stall=pl["stall"] or None, variant=pl["variant"], vaccine=pl["vaccine"],
                                        seed=pl["seed"])  # fmt: skip
        del kwargs["relative"], kwargs["by"]
    return kwargs, run["csv"]


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="evaluate PH paths over a parameter grid from a TOML config",
        description="Run a parameter sweep (problems x eps x kappa_max ...) from CONFIG.toml.",
    )
    p.add_argument("config", help="TOML config file (see configs/sweep_table1.toml)")
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_arguments(p)
    p.set_defaults(func=run)


def add_cluster_arguments(p) -> None:
    """``--workers N`` / ``--scheduler ADDRESS`` / ``--connect-timeout S`` (the Dask executor)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="run the chunks on a local Dask cluster of N worker processes (needs phjax[cluster])",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the chunks on the Dask cluster of this scheduler, e.g. tcp://host:8786 (docs/cluster.md)",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="seconds to wait for the scheduler or the workers (default 30)",
    )


def cluster_executor(args):
    """The :func:`phjax.distributed.executor` context of the parsed ``args`` (ValueError without
    the ``cluster`` extra, naming it)."""
    from phjax import distributed

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be a positive integer, got {args.workers}")
    if args.workers is not None or args.scheduler is not None:
        try:
            distributed.require_dask()
        except ImportError as exc:
            raise ValueError(str(exc)) from exc
    return distributed.executor(args.workers, args.scheduler, timeout=args.connect_timeout)


def run(args) -> int:
    import numpy as np

    from phjax.progress import compile_notice
    from phjax.sweeps import sweep

    kwargs, want_csv = config_to_kwargs(read_toml(args.config))
    if args.no_progress:
        kwargs["progress"] = False
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "sweep.csv" if want_csv else None
    with cluster_executor(args) as executor:
        notice = compile_notice("the sweep's chunk function", prefix="phjax sweep")
        with notice if executor is None else contextlib.nullcontext():
            result = sweep(**kwargs, csv=csv_path, executor=executor, chunks=out / "chunks")
    if result.data:
        result.to_npz(out / "sweep.npz")
        if len(_long(result)) >= 2:
            from phjax.plot.sweep import heatmap

            field = "J" if "J" in result.data else "clearance" if "clearance" in result.data else "max_curvature"
            axes = {"x": "obstacle_x", "y": "obstacle_y"} if set(_OBSTACLE_AXES) <= set(_long(result)) else {}
            title = None
            if np.shape(result.starts)[-1] == 5:  # the angles of a 3D sweep's axes are drawn in radians
                n = result.summary
                title = f"{field} (angles in rad), {n['n_feasible']} of {n['n_points']} points feasible"
            eps_unit = "fraction of d" if kwargs.get("relative") else "m"
            heatmap(result, field, title=title, eps_unit=eps_unit, log=field != "clearance",
                    **axes).savefig(out / "sweep.png", dpi=100)  # fmt: skip
    summary = {"axes": list(result.axes), "shape": list(result.shape), **result.summary}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    sizes = dict(zip(result.axes, result.shape, strict=True))
    print(f"sweep: {result.summary['n_points']} points, axes {sizes}")
    if "n_feasible" in result.summary:
        print(f"sweep: {result.summary['n_feasible']} feasible")
    print(f"sweep: wrote {', '.join(sorted(p.name for p in out.iterdir()))} to {out}")
    return 0


def _long(result) -> list[str]:
    """The axes of ``result`` longer than 1."""
    return [ax for ax, n in zip(result.axes, result.shape, strict=True) if n > 1]


def _jsonable(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)
