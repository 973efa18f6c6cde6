"""``phjax curve``: the four PH quintics between two poses, as a figure and a JSON report.

Poses and eps come from flags or from a TOML file (``configs/curve_fig3.toml``)::

    phjax curve configs/curve_fig3.toml --out out/
    phjax curve --start 0 0 30 --goal 600 800 120 --eps 200 200 --degrees --out out/

Writes ``curve.png`` (paths, and curvature against arc length, as the paper's Figs 1-6) and
``curve.json`` (per branch: control points, length, max |curvature|, bending energy, rotation
index; and which branch each selection rule picks).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from phjax.config import Field, load_config

SCHEMA = {
    "start": Field("pose"),
    "goal": Field("pose"),
    "eps0": Field(float, check=lambda v: v > 0, why="must be > 0"),
    "eps1": Field(float, check=lambda v: v > 0, why="must be > 0"),
    "kappa_max": Field(float, None, check=lambda v: v > 0, why="must be > 0"),
    "title": Field(str, None),
}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "curve",
        help="the four PH quintic branches between two poses (figure + JSON)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", nargs="?", help="TOML file with start, goal, eps0, eps1 (headings in radians, "
                   "or start_deg/goal_deg)")
    p.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "HEADING"))
    p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "HEADING"))
    p.add_argument("--eps", nargs=2, type=float, metavar=("EPS0", "EPS1"),
                   help="tangent lengths = control-polygon legs |p1-p0|, |p5-p4|")
    p.add_argument("--degrees", action="store_true", help="headings given on the command line are in degrees")
    p.add_argument("--kappa-max", type=float, default=None, help="draw this curvature bound")
    p.add_argument("--out", default="out/curve", help="output directory (default: out/curve)")
    p.set_defaults(func=run)


def _settings(args) -> dict:
    if args.config:
        cfg = load_config(args.config, SCHEMA)
    else:
        cfg = {"kappa_max": None, "title": None}
    if args.start is not None:
        cfg["start"] = list(args.start)
    if args.goal is not None:
        cfg["goal"] = list(args.goal)
    if args.eps is not None:
        cfg["eps0"], cfg["eps1"] = args.eps
    if args.kappa_max is not None:
        cfg["kappa_max"] = args.kappa_max
    for key in ("start", "goal"):
        if key not in cfg:
            raise ValueError(f"{key} is required (give a config file or --{key})")
        if args.degrees and getattr(args, key) is not None:
            cfg[key][2] = math.radians(cfg[key][2])
    for key in ("eps0", "eps1"):
        if key not in cfg:
            raise ValueError(f"{key} is required (give a config file or --eps)")
        if not (cfg[key] > 0 and math.isfinite(cfg[key])):
            raise ValueError(f"{key} must be positive and finite, got {cfg[key]}")
    k = cfg["kappa_max"]
    if k is not None and not (k > 0 and math.isfinite(k)):
        raise ValueError(f"--kappa-max must be positive and finite, got {k}")
    return cfg


def run(args) -> int:
    import jax.numpy as jnp
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import phjax as P
    from phjax.plot import curves as plot_curves
    from phjax.progress import compile_notice

    cfg = _settings(args)
    start = jnp.asarray(cfg["start"])
    goal = jnp.asarray(cfg["goal"])
    with compile_notice("the four PH quintic branches and their metrics", prefix="phjax curve"):
        c = P.from_poses(start, goal, cfg["eps0"], cfg["eps1"])
        m = P.metrics(c)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    picks = {
        by: int(np.argmin(np.asarray(score)))
        for by, score in (("energy", m.energy), ("rotation", m.rotation_index), ("length", m.length))
    }
    report = {
        "start": cfg["start"],
        "goal": cfg["goal"],
        "eps0": cfg["eps0"],
        "eps1": cfg["eps1"],
        "eps_meaning": "control-polygon leg |p1-p0| (r'(0) = 5 eps0 (cos, sin))",
        "branch_order": "(sign of w2, sign of the root in w1): (+,+), (+,-), (-,+), (-,-)",
        "selected": picks,
        "branches": [
            {
                "index": b,
                "control_points": np.asarray(P.control_points(c)[b]).tolist(),
                "length": float(m.length[b]),
                "max_curvature": float(m.max_curvature[b]),
                "bending_energy": float(m.energy[b]),
                "rotation_index": float(m.rotation_index[b]),
                **({"feasible": bool(m.max_curvature[b] <= cfg["kappa_max"])} if cfg["kappa_max"] else {}),
            }
            for b in range(4)
        ],
    }
    (out / "curve.json").write_text(json.dumps(report, indent=2))
    fig = plot_curves.branches(c, highlight="energy", kappa_max=cfg["kappa_max"], title=cfg["title"])
    fig.savefig(out / "curve.png", dpi=110, bbox_inches="tight")
    b = picks["energy"]
    print(
        f"minimum-energy branch {b}: length {m.length[b]:.4f}, max |kappa| {m.max_curvature[b]:.6f}, "
        f"energy {m.energy[b]:.6g}, rotation index {m.rotation_index[b]:.4f}"
    )
    print(f"wrote {out / 'curve.json'} and {out / 'curve.png'}")
    return 0
