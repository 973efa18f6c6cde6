"""``phjax plan CONFIG`` for a 3D scenario: a spatial PH path with curvature, climb-angle and
(optionally) torsion bounds (:func:`phjax.spatial.plan`).

    phjax plan configs/climb3d.toml --out out/climb3d

A config is 3D when its ``[problem]`` poses have five numbers ``[x, y, z, heading, flight_path_angle]``
(radians; ``start_deg`` / ``goal_deg`` take the two angles in degrees) or it names ``climb`` /
``climb_deg`` or ``torsion_max``.  Writes ``result.json`` and ``path3d.png`` (the path in 3D with
its ground track) and ``profiles.png`` (altitude, curvature, torsion and climb angle against arc
length, bounds dashed).
"""

from __future__ import annotations

import math
import time

from phjax.commands import _obstacles
from phjax.commands import _outputs as O
from phjax.commands.plan import SCHEMA as PLAN_SCHEMA
from phjax.commands.plan import export_options as plan_export_options
from phjax.config import SEED, Field, climb_field, names_3d, parse_config, read_toml

_pos = dict(check=lambda v: v > 0, why="must be > 0")

SCHEMA = {
    "title": Field(str, None),
    "seed": SEED,
    "problem": {
        "start": Field("pose3d"),
        "goal": Field("pose3d"),
        "kappa_max": Field(float, 0.02, **_pos),
        "climb": climb_field([-math.pi / 2, math.pi / 2]),
        "torsion_max": Field(float, None, **_pos),
    },
    "objective": PLAN_SCHEMA["objective"],
    "eda": {
        "n_pop": Field(int, 20, check=lambda v: v >= 2, why="must be >= 2"),
        "n_gen": Field(int, 20, check=lambda v: v >= 1, why="must be >= 1"),
        "variant": Field(
            str, "improved", check=lambda v: v in ("paper", "improved"), why="must be 'paper' or 'improved'"
        ),
    },
    # the mission export, as for a planar plan (waypoints at their own altitudes)
    "export": PLAN_SCHEMA["export"],
}


def is_3d(data: dict) -> bool:
    """Whether a raw (parsed TOML) plan config describes a 3D problem."""
    return names_3d(data, "problem", markers=("climb", "climb_deg", "torsion_max"))


def load(path) -> tuple[dict, str]:
    data = read_toml(path)
    _obstacles.refuse_3d(data, "plan")
    return parse_config(data, SCHEMA), str(path)


def run(args) -> int:
    import jax
    import numpy as np

    from phjax import spatial as S
    from phjax.progress import compile_notice

    cfg, source = load(args.config)
    export = plan_export_options(cfg["export"], args)
    seed = cfg["seed"] if args.seed is None else args.seed
    if not SEED.check(seed):
        raise ValueError(f"--seed {SEED.why}, got {seed}")
    prob, objective, e = cfg["problem"], cfg["objective"], dict(cfg["eda"])
    if args.n_gen is not None:
        if args.n_gen < 1:
            raise ValueError(f"--n-gen must be >= 1, got {args.n_gen}")
        e["n_gen"] = args.n_gen
    O.progress(f"phjax plan (3D): {source}: N = {e['n_pop']}, G = {e['n_gen']}, variant {e['variant']}, seed {seed}")
    t0 = time.perf_counter()
    with compile_notice("the spatial planner for 1 problem", prefix="  phjax plan"):
        res = S.plan(prob["start"], prob["goal"], kappa_max=prob["kappa_max"], climb=tuple(prob["climb"]),
                     torsion_max=prob["torsion_max"], key=jax.random.key(seed), lam1=objective["lam1"],
                     lam2=objective["lam2"], n_pop=e["n_pop"], n_gen=e["n_gen"], variant=e["variant"])  # fmt: skip
        res.J.block_until_ready()
    wall = time.perf_counter() - t0
    hist = O.report_history(res.history_f, res.n_evals, wall)
    cl = np.asarray(res.climb_range)
    report = {
        "config": source,
        "title": cfg["title"],
        "seed": seed,
        "problem": prob,
        "objective": objective,
        "eda": e,
        "export": None,
        "result": {
            "eps": np.asarray(res.eps).tolist(),
            "phi": np.asarray(res.phi).tolist(),
            "J": float(res.J),
            "length": float(res.length),
            "max_curvature": float(res.max_curvature),
            "max_torsion": float(res.max_torsion),
            "climb_range": cl.tolist(),
            "climb_range_deg": np.degrees(cl).tolist(),
            "energy": float(res.energy),
            "feasible": bool(res.feasible),
            "control_points": np.asarray(S.control_points(res.curve)).tolist(),
            "history_f": hist,
            "n_evals": int(res.n_evals),
            "wall_s": wall,
        },
    }
    figures = None
    if not args.no_figures:
        from phjax.plot import spatial as P

        def figures():
            return {"path3d.png": P.path3d(res, title=cfg["title"]), "profiles.png": P.profiles(res)}

    path = O.write_outputs(args.out, report, figures)
    if export is not None:
        O.export_outputs(res.curve, bool(res.feasible), args.out, export, report, path)
    r = report["result"]
    print(
        f"eps = ({r['eps'][0]:.2f}, {r['eps'][1]:.2f})  phi = ({r['phi'][0]:.3f}, {r['phi'][1]:.3f})  "
        f"J = {r['J']:.6f}  s = {r['length']:.2f}  max kappa = {r['max_curvature']:.5f}  "
        f"climb = [{r['climb_range_deg'][0]:.1f}, {r['climb_range_deg'][1]:.1f}] deg  feasible = {r['feasible']}"
    )
    return 0
