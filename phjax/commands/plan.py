"""``phjax plan``: plan one curvature-constrained PH path with the improved EDA (Figs 9-11).

    phjax plan                                  # the embedded default: the paper's simulation 1
    phjax plan configs/paper_sim1.toml --out out/plan --seed 3

Writes ``result.json`` (eps, J, length, max |curvature|, energy, feasibility, the best fitness per
generation, the paper's printed values next to phjax's) and the paper's figures:
``fig9_trajectories.png`` (the last generation's trajectories), ``fig10_curvature.png``
(their curvature against arc length) and ``fig11_fitness.png`` (best fitness per generation).

With an ``[obstacles]`` table (``configs/plan_obstacle.toml``; the keys of ``phjax sweep``'s:
``center``/``centers``, ``radius``/``radii``, ``velocity``/``velocities``, ``clearance``,
``speed``; :mod:`phjax.commands._obstacles`) it plans around the circles (``phjax.plan(...,
obstacles=, clearance=, speed=)``); ``result.json`` records them and ``result.clearance``, and
fig9 draws them with their clearance rings.

With ``--export-home LAT,LON,ALT`` (or the config's ``[export] home``) it also writes
``mission.plan`` and ``mission.waypoints`` for the vehicle (``--vehicle``, ``--export-speed``,
``--max-bank-deg`` ...; :mod:`phjax.export`).  A path the vehicle cannot fly at that speed is
refused (exit 2, the numbers on one line) unless ``--fit-speed`` lowers the speed.
"""

from __future__ import annotations

import argparse
import math
import time
from importlib import resources
from pathlib import Path

from phjax.commands import _obstacles
from phjax.config import SEED, Field, parse_config, read_toml

_pos = dict(check=lambda v: v > 0, why="must be > 0")
# phjax.export.VEHICLES and MISSION_ENDS, spelled out: importing phjax.export would load NumPy
# when the parser is built (tests/test_export.py checks that the two agree)
VEHICLES = ("fixed-wing", "multirotor")
MISSION_ENDS = ("land", "loiter", "return")
_prob = dict(check=lambda v: 0 <= v <= 1, why="must be in [0, 1]")

SCHEMA = {
    "title": Field(str, None),
    "seed": SEED,
    "problem": {
        "start": Field("pose"),
        "goal": Field("pose"),
        "kappa_max": Field(float, 0.02, **_pos),
    },
    "objective": {
        "lam1": Field(float, 0.008, check=lambda v: v >= 0, why="must be >= 0"),
        "lam2": Field(float, 40.0, check=lambda v: v >= 0, why="must be >= 0"),
    },
    "eda": {
        "n_pop": Field(int, 10, check=lambda v: v >= 2, why="must be >= 2"),
        "n_gen": Field(int, 10, check=lambda v: v >= 1, why="must be >= 1"),
        "n_intervals": Field(int, 10, check=lambda v: v >= 2, why="must be >= 2"),
        "stall": Field(int, 0, check=lambda v: v >= 0, why="must be >= 0 (0: no stall stop)"),
        "variant": Field(str, "improved", check=lambda v: v in ("paper", "improved"),
                         why="must be 'paper' or 'improved'"),
        "p_e": Field(float, 1.0 / 3.0, **_prob),
        "A": Field(float, 0.8, check=lambda v: 0 < v < 1, why="must be in (0, 1)"),
        "B": Field(float, 0.8, **_pos),
        "P_a": Field(float, 0.6, **_prob),
        "p_c": Field(float, 0.5, **_prob),
        "P_i": Field(float, 0.5, **_prob),
        "p_u": Field(float, 0.6, **_prob),
        "sigma": Field(float, 0.1, check=lambda v: v >= 0, why="must be >= 0"),
        "mu": Field(float, 3.6, check=lambda v: 0 < v <= 4, why="must be in (0, 4]"),
        "shrink": Field(float, 0.7, check=lambda v: 0 < v <= 1, why="must be in (0, 1]"),
    },
    # circles to plan around (phjax.plan's obstacles=, clearance=, speed=): phjax/commands/_obstacles.py
    "obstacles": _obstacles.SCHEMA,
    "paper": {
        "eps": Field("point", None),
        "length": Field(float, None),
        "max_curvature": Field(float, None),
    },
    # the mission export (phjax.export.build_mission); the command-line flags override these
    "export": {
        "home": Field("floats", None, check=lambda v: len(v) == 3, why="must be [latitude, longitude, altitude]"),
        "altitude": Field(float, 50.0, **_pos),
        "vehicle": Field(str, "fixed-wing", check=lambda v: v in VEHICLES, why=f"must be one of {VEHICLES}"),
        "speed": Field(float, None, **_pos),
        "max_bank_deg": Field(float, None, check=lambda v: 0 < v < 90, why="must be in (0, 90) degrees"),
        "max_lateral_accel": Field(float, None, **_pos),
        "max_climb_deg": Field(float, None, check=lambda v: 0 < v < 90, why="must be in (0, 90) degrees"),
        "fit_speed": Field(bool, False),
        "mission_end": Field(str, "return", check=lambda v: v in MISSION_ENDS, why=f"must be one of {MISSION_ENDS}"),
        "loiter_to_alt": Field(bool, False),
        "takeoff_altitude": Field(float, None, **_pos),
        "spacing": Field(float, None, **_pos),
        "chord_tolerance": Field(float, 1.0, **_pos),
        "acceptance_radius": Field(float, None, **_pos),
    },
}

DEFAULT_CONFIG = "paper_sim1.toml"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "plan",
        help="plan one PH path with the improved EDA (paper simulation 1, Figs 9-11)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", nargs="?", default=None,
                   help="TOML config (default: the embedded phjax/data/paper_sim1.toml)")
    p.add_argument("--out", default="out/plan", help="output directory (default: out/plan)")
    p.add_argument("--seed", type=int, default=None, help="PRNG seed (overrides the config's seed)")
    p.add_argument("--n-gen", type=int, default=None, help="generations G (overrides eda.n_gen)")
    p.add_argument("--no-figures", action="store_true", help="write result.json only")
    x = p.add_argument_group("mission export", "write mission.plan (QGroundControl) and mission.waypoints "
                             "(QGC WPL 110) that the vehicle can fly; each flag overrides the config's [export] key")
    x.add_argument("--export-home", default=None, metavar="LAT,LON,ALT",
                   help="export, with the planning frame's origin at this WGS-84 position (degrees, degrees, "
                        "m AMSL); x = east, y = north")
    x.add_argument("--vehicle", choices=VEHICLES, default=None, help="vehicle kind (default fixed-wing)")
    x.add_argument("--export-speed", type=float, metavar="M/S", default=None,
                   help="flight speed, m/s (default 15 fixed wing, 5 multirotor)")
    x.add_argument("--max-bank-deg", type=float, metavar="DEG", default=None,
                   help="largest bank / tilt angle, degrees (default 30)")
    x.add_argument("--max-lateral-accel", type=float, metavar="M/S2", default=None,
                   help="largest lateral acceleration, m/s^2 (instead of --max-bank-deg)")
    x.add_argument("--max-climb-deg", type=float, metavar="DEG", default=None,
                   help="steepest climb or descent of a 3D path, degrees (default: not checked)")
    x.add_argument("--fit-speed", action="store_true", default=None,
                   help="lower the speed to sqrt(g tan(bank) / max|kappa|) when the path is too curved for it "
                        "(default: refuse, exit 2)")
    x.add_argument("--mission-end", choices=MISSION_ENDS, default=None,
                   help="after the goal: land there, loiter there, or return to launch (default return)")
    x.add_argument("--loiter-to-alt", action="store_true", default=None,
                   help="fixed wing: a loiter-to-altitude circle tangent to the start pose after the takeoff")
    x.add_argument("--takeoff-altitude", type=float, metavar="M", default=None, help="takeoff altitude above home, m")
    x.add_argument("--export-altitude", type=float, metavar="M", default=None,
                   help="mission altitude above home, m (default 50; a 3D path flies at its own z above home)")
    x.add_argument("--export-spacing", type=float, metavar="M", default=None,
                   help="largest arc length between waypoints, m (default: chord error <= --chord-tolerance; "
                        "never under 1 s of flight)")
    x.add_argument("--chord-tolerance", type=float, metavar="M", default=None,
                   help="chord error allowed, m (default 1)")
    x.add_argument("--acceptance-radius", type=float, metavar="M", default=None,
                   help="waypoint acceptance radius, m (default from speed and turn radius)")
    p.set_defaults(func=run)


def _parse_home(text: str) -> tuple[float, float, float]:
    from phjax.export import _check_home

    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError(f"--export-home must be LAT,LON,ALT (three numbers), got {text!r}")
    try:
        vals = tuple(float(v) for v in parts)
    except ValueError as exc:
        raise ValueError(f"--export-home must be LAT,LON,ALT (three numbers), got {text!r}") from exc
    return _check_home(vals)


_FLAGS = {  # [export] key -> argparse destination
    "home": "export_home", "altitude": "export_altitude", "vehicle": "vehicle", "speed": "export_speed",
    "max_bank_deg": "max_bank_deg", "max_lateral_accel": "max_lateral_accel", "max_climb_deg": "max_climb_deg",
    "fit_speed": "fit_speed",
    "mission_end": "mission_end", "loiter_to_alt": "loiter_to_alt", "takeoff_altitude": "takeoff_altitude",
    "spacing": "export_spacing", "chord_tolerance": "chord_tolerance", "acceptance_radius": "acceptance_radius",
}  # fmt: skip


def export_options(cfg_export: dict, args) -> dict | None:
    """The :func:`phjax.export.build_mission` options from the config's ``[export]`` table and the
    flags (a flag wins); None when no home is given (no export).  Checks the vehicle now, so a
    bad option fails before the plan is computed."""
    from phjax.export import Vehicle

    opts = dict(cfg_export)
    for key, dest in _FLAGS.items():
        value = getattr(args, dest, None)
        if value is not None:
            opts[key] = _parse_home(value) if key == "home" else value
    home = opts.pop("home")
    if home is None:
        return None
    from phjax.export import _check_home, check_options

    opts["home"] = _check_home(home)
    check_options(opts["altitude"], opts["takeoff_altitude"], opts["spacing"], opts["chord_tolerance"],
                  acceptance_radius=opts["acceptance_radius"])  # fmt: skip
    vehicle = Vehicle(opts.pop("vehicle"), opts.pop("speed"), opts.pop("max_bank_deg"), opts.pop("max_lateral_accel"),
                      opts.pop("max_climb_deg"))  # fmt: skip
    opts["vehicle"] = vehicle
    if opts["loiter_to_alt"] and vehicle.kind != "fixed-wing":
        raise ValueError(f"--loiter-to-alt is for a fixed wing, the vehicle is a {vehicle.kind}")
    return opts


def _mission_report(mission) -> dict:
    """What ``result.json`` records of the exported mission."""
    v, f, lay = mission.vehicle, mission.flyability, mission.layout
    return {
        "files": [str(p) for p in mission.paths],
        "vehicle": v.kind,
        "speed": v.speed,
        "requested_speed": mission.requested_speed,
        "max_bank_deg": v.max_bank_deg,
        "max_lateral_accel": v.max_lateral_accel,
        "lateral_accel": f.lateral_accel,
        "lateral_accel_limit": f.lateral_accel_limit,
        "min_turn_radius": v.min_turn_radius,
        "items": [it.command for it in mission.items],
        "spacing": lay.spacing,
        "chord_error": lay.chord_error,
        "acceptance_radius": lay.acceptance_radius,
    }


def load(path: str | None) -> tuple[dict, str]:
    """Read and check a plan config; ``None`` reads the embedded default.  ``cfg["obstacles"]`` is
    None without an ``[obstacles]`` table, else the :func:`phjax.plan` kwargs ``obstacles``,
    ``clearance`` (and ``speed``) of :func:`phjax.commands._obstacles.parse`."""
    if path is None:
        ref = resources.files("phjax") / "data" / DEFAULT_CONFIG
        with resources.as_file(ref) as real:
            data, source = read_toml(real), f"(embedded) phjax/data/{DEFAULT_CONFIG}"
    else:
        data, source = read_toml(path), str(path)
    cfg = parse_config(data, SCHEMA)
    cfg["obstacles"] = _obstacles.parse(cfg["obstacles"]) if "obstacles" in data else None
    return cfg, source


def run(args) -> int:
    if args.config is not None:
        from phjax.commands import plan3d

        if plan3d.is_3d(read_toml(args.config)):  # a 3D scenario: phjax.spatial.plan
            return plan3d.run(args)
    import jax
    import numpy as np

    from phjax import eda
    from phjax.commands import _outputs as O
    from phjax.planner import plan
    from phjax.progress import compile_notice

    cfg, source = load(args.config)
    export = export_options(cfg["export"], args)
    seed = cfg["seed"] if args.seed is None else args.seed
    if not SEED.check(seed):
        raise ValueError(f"--seed {SEED.why}, got {seed}")
    e = dict(cfg["eda"])
    if args.n_gen is not None:
        if args.n_gen < 1:
            raise ValueError(f"--n-gen must be >= 1, got {args.n_gen}")
        e["n_gen"] = args.n_gen
    params = eda.EDAParams(*(e[name] for name in eda.EDAParams._fields))
    prob, objective = cfg["problem"], cfg["objective"]
    from phjax import _validate as V

    for name in ("start", "goal"):  # a value beyond the dtype (1e300 in float32) is named, without a warning
        V.as_float_host(f"problem.{name}", prob[name])
    kw = dict(n_pop=e["n_pop"], n_gen=e["n_gen"], n_intervals=e["n_intervals"],
              stall=e["stall"] or None, variant=e["variant"])  # fmt: skip
    obstacles = cfg["obstacles"]
    O.progress(f"phjax plan: {source}: N = {kw['n_pop']}, G = {kw['n_gen']}, "
              f"variant {kw['variant']}, seed {seed}"
              + ("" if obstacles is None else f", {len(obstacles['obstacles'].radius)} obstacle(s)"))  # fmt: skip
    t0 = time.perf_counter()
    with compile_notice("the planner for 1 problem", prefix="  phjax plan"):
        res = plan(prob["start"], prob["goal"], prob["kappa_max"], jax.random.key(seed), params,
                   lam1=objective["lam1"], lam2=objective["lam2"], **kw, **(obstacles or {}))  # fmt: skip
        res.J.block_until_ready()
    wall = time.perf_counter() - t0
    hist = O.report_history(res.history_f, res.n_evals, wall)
    out = Path(args.out)
    import jax.numpy as jnp

    from phjax import ph

    d = math.hypot(prob["goal"][0] - prob["start"][0], prob["goal"][1] - prob["start"][1])
    report = {
        "config": source,
        "title": cfg["title"],
        "seed": seed,
        "problem": prob,
        "objective": objective,
        "obstacles": None if obstacles is None else _obstacles.report(obstacles),
        "eda": {**e, "stall": e["stall"] or None},
        "distance": d,
        "bounds": [d / 15.0, 2.0 * d / 3.0],
        "result": {
            "eps": [float(v) for v in np.asarray(res.eps)],
            "J": float(res.J),
            "length": float(res.length),
            "max_curvature": float(res.max_curvature),
            "energy": float(res.energy),
            "feasible": bool(res.feasible),
            # the smallest clearance from the obstacles along the flight (null without obstacles)
            "clearance": None if obstacles is None else float(res.clearance),
            "branch": int(res.branch),
            "control_points": np.asarray(ph.control_points(res.curve)).tolist(),
            "history_f": hist,
            "last_generation_eps": np.asarray(res.history_x[-1]).tolist(),
            "n_evals": int(res.n_evals),
            "wall_s": wall,
        },
        "paper": cfg["paper"],
        "export": None,
    }
    if cfg["paper"]["eps"] is not None:
        # the paper's printed eps, evaluated on the printed problem (all four branches)
        from phjax.objective import ObjectiveParams, all_branches

        # as the figures evaluate the last generation (phjax.objective.chosen_branches): the same
        # dtypes, and the printed eps repeated to a generation's shape, so one program serves both
        dtype = res.history_x.dtype
        op = ObjectiveParams(*(jnp.asarray(v, dtype) for v in (objective["lam1"], objective["lam2"],
                                                                prob["kappa_max"])))  # fmt: skip
        eps = jnp.broadcast_to(jnp.asarray(cfg["paper"]["eps"], dtype), res.history_x.shape[1:])
        with compile_notice("the objective for the paper's printed eps", prefix="  phjax plan"):
            ev = all_branches(jnp.asarray(prob["start"], dtype), jnp.asarray(prob["goal"], dtype), eps, op)
        ev = jax.tree.map(lambda a: np.asarray(a)[0], ev)  # on the host: no programs
        report["paper_eps_on_printed_problem"] = {
            "length": np.asarray(ev.metrics.length).tolist(),
            "max_curvature": np.asarray(ev.metrics.max_curvature).tolist(),
            "energy": np.asarray(ev.metrics.energy).tolist(),
            "J": np.asarray(ev.raw).tolist(),
            "feasible": np.asarray(ev.feasible).tolist(),
        }
    figures = None
    if not args.no_figures:
        from phjax.plot import planner as P

        def figures():
            return {"fig9_trajectories.png": P.trajectories(res, title=cfg["title"], **(obstacles or {})),
                    "fig10_curvature.png": P.curvature_profiles(res),
                    "fig11_fitness.png": P.fitness_history(res)}  # fmt: skip

    path = O.write_outputs(out, report, figures)
    if export is not None:
        O.export_outputs(res.curve, bool(res.feasible), out, export, report, path)
    r = report["result"]
    print(f"eps = ({r['eps'][0]:.2f}, {r['eps'][1]:.2f})  J = {r['J']:.6f}  s = {r['length']:.2f}  "
          f"max|kappa| = {r['max_curvature']:.5f}  feasible = {r['feasible']}"
          + ("" if obstacles is None else f"  clearance = {r['clearance']:.2f}"))  # fmt: skip
    return 0
