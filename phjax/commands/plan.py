"""``phjax plan``: plan one curvature-constrained PH path with the improved EDA (Figs 9-11).

    phjax plan                                  # the embedded default: the paper's simulation 1
    phjax plan configs/paper_sim1.toml --out out/plan --seed 3

Writes ``result.json`` (eps, J, length, max |curvature|, energy, feasibility, the best fitness per
generation, the paper's printed values next to phjax's) and the paper's figures:
``fig9_trajectories.png`` (the last generation's trajectories), ``fig10_curvature.png``
(their curvature against arc length) and ``fig11_fitness.png`` (best fitness per generation).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from importlib import resources
from pathlib import Path

from phjax.config import Field, parse_config, read_toml

_pos = dict(check=lambda v: v > 0, why="must be > 0")
_prob = dict(check=lambda v: 0 <= v <= 1, why="must be in [0, 1]")

SCHEMA = {
    "title": Field(str, None),
    "seed": Field(int, 0),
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
    "paper": {
        "eps": Field("point", None),
        "length": Field(float, None),
        "max_curvature": Field(float, None),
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
    p.add_argument("--export-home", default=None, metavar="LAT,LON,ALT",
                   help="also write mission.plan (QGroundControl) and mission.waypoints (QGC WPL 110), "
                        "the local origin at this WGS-84 position (degrees, degrees, m AMSL); x = east, y = north")
    p.add_argument("--export-altitude", type=float, default=50.0, help="mission altitude above home, m (default 50)")
    p.add_argument("--export-spacing", type=float, default=10.0,
                   help="largest arc length between exported waypoints, m (default 10)")
    p.add_argument("--export-speed", type=float, default=None, help="ground speed for a DO_CHANGE_SPEED item, m/s")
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


def load(path: str | None) -> tuple[dict, str]:
    """Read and check a plan config; ``None`` reads the embedded default."""
    if path is None:
        ref = resources.files("phjax") / "data" / DEFAULT_CONFIG
        with resources.as_file(ref) as real:
            return parse_config(read_toml(real), SCHEMA), f"(embedded) phjax/data/{DEFAULT_CONFIG}"
    return parse_config(read_toml(path), SCHEMA), str(path)


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run(args) -> int:
    import jax
    import numpy as np

    from phjax import eda
    from phjax.planner import plan
    from phjax.progress import compile_notice

    cfg, source = load(args.config)
    home = _parse_home(args.export_home) if args.export_home is not None else None
    seed = cfg["seed"] if args.seed is None else args.seed
    e = dict(cfg["eda"])
    if args.n_gen is not None:
        if args.n_gen < 1:
            raise ValueError(f"--n-gen must be >= 1, got {args.n_gen}")
        e["n_gen"] = args.n_gen
    params = eda.EDAParams(*(e[name] for name in eda.EDAParams._fields))
    prob, objective = cfg["problem"], cfg["objective"]
    kw = dict(n_pop=e["n_pop"], n_gen=e["n_gen"], n_intervals=e["n_intervals"],
              stall=e["stall"] or None, variant=e["variant"])
    _progress(f"phjax plan: {source}: N = {kw['n_pop']}, G = {kw['n_gen']}, "
              f"variant {kw['variant']}, seed {seed}")
    t0 = time.perf_counter()
    with compile_notice("the planner for 1 problem", prefix="  phjax plan"):
        res = plan(prob["start"], prob["goal"], prob["kappa_max"], jax.random.key(seed), params,
                   lam1=objective["lam1"], lam2=objective["lam2"], **kw)
        res.J.block_until_ready()
    wall = time.perf_counter() - t0
    hist = np.asarray(res.history_f)
    for g, f in enumerate(hist):
        _progress(f"  generation {g:3d}: best J = {f:.6f}")
    _progress(f"  done in {wall:.2f} s ({int(res.n_evals)} fitness evaluations)")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import jax.numpy as jnp

    from phjax import ph

    d = math.hypot(prob["goal"][0] - prob["start"][0], prob["goal"][1] - prob["start"][1])
    report = {
        "config": source,
        "title": cfg["title"],
        "seed": seed,
        "problem": prob,
        "objective": objective,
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
            "branch": int(res.branch),
            "control_points": np.asarray(ph.control_points(res.curve)).tolist(),
            "history_f": [float(v) for v in hist],
            "last_generation_eps": np.asarray(res.history_x[-1]).tolist(),
            "n_evals": int(res.n_evals),
            "wall_s": wall,
        },
        "paper": cfg["paper"],
    }
    if cfg["paper"]["eps"] is not None:
        # the paper's printed eps, evaluated on the printed problem (all four branches)
        from phjax.objective import ObjectiveParams, branch_objective

        op = ObjectiveParams(objective["lam1"], objective["lam2"], prob["kappa_max"])
        with compile_notice("the objective for the paper's printed eps", prefix="  phjax plan"):
            ev = branch_objective(jnp.asarray(prob["start"]), jnp.asarray(prob["goal"]),
                                  jnp.asarray(cfg["paper"]["eps"]), op)
        report["paper_eps_on_printed_problem"] = {
            "length": np.asarray(ev.metrics.length).tolist(),
            "max_curvature": np.asarray(ev.metrics.max_curvature).tolist(),
            "energy": np.asarray(ev.metrics.energy).tolist(),
            "J": np.asarray(ev.raw).tolist(),
            "feasible": np.asarray(ev.feasible).tolist(),
        }
    path = out / "result.json"
    path.write_text(json.dumps(report, indent=2, default=float))
    _progress(f"  wrote {path}")
    if not args.no_figures:
        from phjax.plot import planner as P

        figs = {
            "fig9_trajectories.png": P.trajectories(res, title=cfg["title"]),
            "fig10_curvature.png": P.curvature_profiles(res),
            "fig11_fitness.png": P.fitness_history(res),
        }
        for name, fig in figs.items():
            fig.savefig(out / name, dpi=120)
            _progress(f"  wrote {out / name}")
    if home is not None:
        if not bool(res.feasible):
            _progress("  note: the planned path is infeasible; exporting it anyway")
        from phjax.export import write_mission

        for f in write_mission(res.curve, out, home, args.export_altitude, args.export_spacing,
                               args.export_speed):
            _progress(f"  wrote {f}")
    r = report["result"]
    print(f"eps = ({r['eps'][0]:.2f}, {r['eps'][1]:.2f})  J = {r['J']:.6f}  s = {r['length']:.2f}  "
          f"max|kappa| = {r['max_curvature']:.5f}  feasible = {r['feasible']}")
    return 0
