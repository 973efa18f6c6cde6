"""``phjax replan CONFIG.toml --out DIR``: online re-planning around a moving obstacle.

Config layout: see ``configs/paper_sim2.toml``.  The obstacle is given as in the paper, by its
state at detection: the UAV's ``detect_point`` (projected onto the nominal path), the
line-of-sight angle ``los_deg`` (from the UAV heading or the x axis) at the detect distance, its
speed and heading.  Writes ``DIR/replan.json`` (time-stamped samples ``t, x, y, heading,
curvature``; obstacle track; events; minimum clearance; maximum curvature; a study of the
dependence on the obstacle heading and kappa_max), ``DIR/replan.png`` (like Fig. 12) and
``DIR/replan.gif``.  Exit 0 when the flown path is feasible, 1 otherwise.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from phjax.config import SEED, Field, load_config

SCHEMA = {
    "scenario": {
        "start": Field("pose"),
        "goal": Field("pose"),
        "speed": Field(float, 50.0, lambda v: v > 0, "must be > 0"),
        "detect_distance": Field(float, 100.0, lambda v: v > 0, "must be > 0"),
        "safety_radius": Field(float, 5.0, lambda v: v >= 0, "must be >= 0"),
        "kappa_max": Field(float, 0.02, lambda v: v > 0, "must be > 0"),
    },
    "obstacle": {
        "detect_point": Field("point"),
        "radius": Field(float, 20.0, lambda v: v >= 0, "must be >= 0"),
        "speed": Field(float, 40.0, lambda v: v >= 0, "must be >= 0"),
        "heading": Field(float, 0.0),
        "los": Field(float, 0.0),
        "los_reference": Field(str, "heading", lambda v: v in ("heading", "east"), "must be 'heading' or 'east'"),
    },
    "optimizer": {
        "n_pop": Field(int, 10, lambda v: v >= 2, "must be >= 2"),
        "n_gen": Field(int, 10, lambda v: v >= 1, "must be >= 1"),
        "turn_order": Field(str, "behind", lambda v: v in ("behind", "smallest"), "must be 'behind' or 'smallest'"),
        "variant": Field(str, "improved", lambda v: v in ("paper", "improved"), "must be 'paper' or 'improved'"),
        "seed": SEED,
    },
    "study": {
        "headings_deg": Field("floats", None),
        "kappa_max": Field("floats", None, lambda v: all(k > 0 for k in v), "must all be > 0"),
    },
    "output": {
        "dt": Field(float, 0.1, lambda v: v > 0, "must be > 0"),
        "gif": Field(bool, True),
        "frames": Field(int, 30, lambda v: v >= 2, "must be >= 2"),
    },
}


def add_parser(subparsers):
    p = subparsers.add_parser("replan", help="online re-planning around a moving obstacle")
    p.add_argument("config", help="TOML config (see configs/paper_sim2.toml)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--no-study", action="store_true", help="skip the heading / kappa_max study")
    p.set_defaults(func=run)


def scenario(cfg, kappa_max=None, heading=None):
    """Nominal plan and the obstacle (at time 0) for a config; returns a dict of pieces."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from phjax import obstacles as ob
    from phjax import ph, planner

    sc, oc = cfg["scenario"], cfg["obstacle"]
    kmax = sc["kappa_max"] if kappa_max is None else kappa_max
    heading = oc["heading"] if heading is None else heading
    key_plan, key_replan = jax.random.split(jax.random.key(cfg["optimizer"]["seed"]))
    start, goal = jnp.asarray(sc["start"]), jnp.asarray(sc["goal"])
    nominal = planner.plan(start, goal, kmax, key_plan, variant=cfg["optimizer"]["variant"]).curve
    t = np.asarray(jnp.linspace(0.0, 1.0, 4001))  # host values: indexing them launches nothing
    d = np.linalg.norm(np.asarray(ph.evaluate(nominal, t)) - np.asarray(oc["detect_point"]), axis=-1)
    i = int(np.argmin(d))
    lo, hi = float(t[max(i - 1, 0)]), float(t[min(i + 1, 4000)])
    for _ in range(40):  # golden-free bisection on the derivative sign of the distance
        m = 0.5 * (lo + hi)
        f = lambda x: float(np.linalg.norm(np.asarray(ph.evaluate(nominal, x)) - oc["detect_point"]))  # noqa: E731
        lo, hi = (m, hi) if f(m + 1e-9) < f(m - 1e-9) else (lo, m)
    t_d = 0.5 * (lo + hi)
    p_d = np.asarray(ph.evaluate(nominal, t_d))
    head_d = float(ph.tangent_angle(nominal, t_d))
    tau_d = float(ph.arc_length_at(nominal, t_d)) / sc["speed"]
    los = oc["los"] + (head_d if oc["los_reference"] == "heading" else 0.0)
    c_d = p_d + sc["detect_distance"] * np.array([math.cos(los), math.sin(los)])
    v_o = oc["speed"] * np.array([math.cos(heading), math.sin(heading)])
    obstacle = ob.obstacle(c_d - v_o * tau_d, oc["radius"], v_o)
    return dict(
        nominal=nominal,
        obstacle=obstacle,
        key=key_replan,
        kappa_max=kmax,
        detect_offset=float(np.linalg.norm(p_d - oc["detect_point"])),
        start=start,
        goal=goal,
    )


def _one(cfg, kappa_max=None, heading=None):
    from phjax import replanning as rp

    s = scenario(cfg, kappa_max, heading)
    sc, opt = cfg["scenario"], cfg["optimizer"]
    res = rp.replan(
        s["start"], s["goal"], s["obstacle"], speed=sc["speed"], detect_distance=sc["detect_distance"],
        safety_radius=sc["safety_radius"], kappa_max=s["kappa_max"], key=s["key"], nominal=s["nominal"],
        n_pop=opt["n_pop"], n_gen=opt["n_gen"], turn_order=opt["turn_order"], variant=opt["variant"],
    )  # fmt: skip
    return s, res


def _summary(res):
    import numpy as np

    from phjax import replanning as rp

    ip = np.asarray(res.interrupt_point)
    return {
        "status": rp.STATUS[int(res.status)],
        "detect_time": float(res.detect_time),
        "detect_point": np.asarray(res.detect_point).tolist(),
        "detect_heading_deg": math.degrees(float(res.detect_heading)),
        "avoidance_needed": bool(res.needed),
        "cpa_conflict": bool(res.cpa_conflict),
        "path_conflict": bool(res.path_conflict),
        "turn_angle_deg": math.degrees(float(res.turn_angle)),
        "flown_turn_deg": math.degrees(float(res.flown_turn)),
        "interrupt_point": None if not np.all(np.isfinite(ip)) else ip.tolist(),
        "curvature_continuous": np.asarray(res.curvature_continuous).tolist(),
        "join_curvature_gap": np.asarray(res.join_curvature_gap).tolist(),
        "min_clearance": float(res.min_clearance),
        "max_curvature": float(res.max_curvature),
        "feasible": bool(res.feasible),
    }


def run(args) -> int:
    cfg = load_config(args.config, SCHEMA)  # checked before the (slow) imports
    import numpy as np

    from phjax import ph
    from phjax import replanning as rp
    from phjax.plot import replan as rplot
    from phjax.progress import compile_notice, iterate

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with compile_notice("the nominal planner and the re-planner", prefix="phjax replan"):
        s, res = _one(cfg)
    sc = cfg["scenario"]
    samples = rp.flown_samples(res, sc["speed"], cfg["output"]["dt"])
    o = s["obstacle"]
    track = np.asarray(o.center)[None] + np.outer(samples[:, 0], np.asarray(o.velocity))
    summary = _summary(res)
    report = {
        "config": str(args.config),
        "turn_order": cfg["optimizer"]["turn_order"],
        "events": summary,
        "detect_point_offset_from_config": s["detect_offset"],
        "paper": {"interrupt_point": [215.0, 200.0], "turn_angle_deg": 76.4},
        "samples_columns": ["t", "x", "y", "heading", "curvature"],
        "samples": samples.tolist(),
        "obstacle": {
            "radius": float(o.radius),
            "velocity": np.asarray(o.velocity).tolist(),
            "track_columns": ["t", "x", "y"],
            "track": np.column_stack([samples[:, 0], track]).tolist(),
        },
        "min_clearance": summary["min_clearance"],
        "max_curvature": summary["max_curvature"],
    }
    if not args.no_study:
        study = []
        cases = [(math.radians(h), km) for h in cfg["study"]["headings_deg"] or []
                 for km in cfg["study"]["kappa_max"] or [sc["kappa_max"]]]  # fmt: skip
        for hd, km in iterate(cases, "phjax replan: heading / kappa_max study", "cases", interval=2.0):
            _, r = _one(cfg, km, hd)
            row = _summary(r)
            row.update(obstacle_heading_deg=math.degrees(hd), kappa_max=km)
            study.append(row)
        report["study"] = study
    (out / "replan.json").write_text(json.dumps(report, indent=1))
    nominal_xy = np.asarray(ph.evaluate(s["nominal"], np.linspace(0, 1, 200)))
    events = {
        "detect_point": summary["detect_point"],
        "interrupt_point": summary["interrupt_point"],
        "detect_time": summary["detect_time"],
        "min_clearance": summary["min_clearance"],
    }
    fig = rplot.encounter(samples, nominal_xy, np.asarray(o.center), np.asarray(o.velocity), float(o.radius), events,
                          safety_radius=sc["safety_radius"])
    fig.savefig(out / "replan.png", dpi=120)
    if cfg["output"]["gif"]:
        rplot.encounter_animation(
            samples,
            np.asarray(o.center),
            np.asarray(o.velocity),
            float(o.radius),
            out / "replan.gif",
            frames=cfg["output"]["frames"],
            safety_radius=sc["safety_radius"],
        )
    print(json.dumps(summary, indent=1))
    return 0 if summary["feasible"] else 1
