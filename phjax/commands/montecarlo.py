"""``phjax montecarlo CONFIG.toml --out DIR``: a Monte-Carlo study of re-planning encounters.

Config layout (see ``configs/montecarlo.toml``)::

    [mission]                       # the nominal path (planned by phjax.plan) and the bounds
    start_deg = [0, 0, 0]
    goal_deg = [600, 0, 0]
    kappa_max = 0.02
    safety_radius = 5.0

    [encounters]                    # each a [lo, hi] range, drawn uniformly per encounter
    n = 1000
    seed = 0
    speed = [50, 50]                # UAV speed (m/s)
    detect_distance = [100, 100]    # sensor range S_t (m)
    detect_at = [0.05, 0.5]         # curve parameter of the detection point on the nominal path
    bearing_deg = [-60, 60]         # obstacle bearing from the UAV heading at detection
    radius = [5, 25]                # obstacle radius (m)
    obstacle_speed = [0, 45]        # (m/s)
    obstacle_heading_deg = [-180, 180]   # from the UAV heading

    [replan]                        # phjax.replanning.replan_at
    n_pop = 10
    n_gen = 10
    stall = 0                       # 0: none
    turn_order = "behind"
    variant = "improved"

    [run]
    chunk_size = 256
    progress = true

Writes ``DIR/montecarlo.npz`` (per-encounter draws and outcomes), ``DIR/montecarlo.csv``,
``DIR/summary.json`` (:func:`phjax.montecarlo.statistics`) and ``DIR/montecarlo.png``; every
finished chunk is kept in ``DIR/chunks/`` (a rerun resumes; a changed config is refused).
``--workers N`` / ``--scheduler ADDRESS`` run the chunks on Dask (``docs/cluster.md``).
Exit 0, also when some encounters have no feasible avoidance (they are counted).
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path

from phjax.commands.sweep import add_cluster_arguments, cluster_executor
from phjax.config import SEED, Field, load_config


def _range(lo=None, nonneg=False, positive=False):
    def ok(v):
        if v[0] > v[1]:
            return False
        if positive and v[0] <= 0:
            return False
        return not (nonneg and v[0] < 0)

    why = "must be [lo, hi] with lo <= hi" + (" and lo > 0" if positive else " and lo >= 0" if nonneg else "")
    return Field("point", lo, ok, why)


SCHEMA = {
    "mission": {
        "start": Field("pose", [0.0, 0.0, 0.0]),
        "goal": Field("pose", [600.0, 0.0, 0.0]),
        "kappa_max": Field(float, 0.02, lambda v: v > 0, "must be > 0"),
        "safety_radius": Field(float, 5.0, lambda v: v >= 0, "must be >= 0"),
    },
    "encounters": {
        "n": Field(int, 1000, lambda v: 1 <= v <= 10**8, "must be in [1, 10**8]"),
        "seed": SEED,
        "speed": _range([50.0, 50.0], positive=True),
        "detect_distance": _range([100.0, 100.0], positive=True),
        "detect_at": Field("point", [0.05, 0.5], lambda v: 0 <= v[0] <= v[1] <= 1, "must be [lo, hi] in [0, 1]"),
        "bearing_deg": _range([-60.0, 60.0]),
        "radius": _range([5.0, 25.0], nonneg=True),
        "obstacle_speed": _range([0.0, 45.0], nonneg=True),
        "obstacle_heading_deg": _range([-180.0, 180.0]),
    },
    "replan": {
        "n_pop": Field(int, 10, lambda v: v >= 2, "must be >= 2"),
        "n_gen": Field(int, 10, lambda v: v >= 1, "must be >= 1"),
        "stall": Field(int, 0, lambda v: v >= 0, "must be >= 0 (0: none)"),
        "turn_order": Field(str, "behind", lambda v: v in ("behind", "smallest"), 'must be "behind" or "smallest"'),
        "variant": Field(str, "improved", lambda v: v in ("improved", "paper"), 'must be "improved" or "paper"'),
    },
    "run": {
        "chunk_size": Field(int, 256, lambda v: v > 0, "must be positive"),
        "progress": Field(bool, True),
    },
}


def config_to_encounters(cfg: dict):
    """A parsed config -> (:class:`phjax.montecarlo.Encounters`, run settings)."""
    from phjax.montecarlo import Encounters

    m, e, r = cfg["mission"], cfg["encounters"], cfg["replan"]
    deg = lambda v: (math.radians(v[0]), math.radians(v[1]))  # noqa: E731
    enc = Encounters(
        start=tuple(m["start"]), goal=tuple(m["goal"]), n=e["n"], seed=e["seed"], kappa_max=m["kappa_max"],
        safety_radius=m["safety_radius"], speed=tuple(e["speed"]), detect_distance=tuple(e["detect_distance"]),
        detect_at=tuple(e["detect_at"]), bearing=deg(e["bearing_deg"]), radius=tuple(e["radius"]),
        obstacle_speed=tuple(e["obstacle_speed"]), obstacle_heading=deg(e["obstacle_heading_deg"]),
        n_pop=r["n_pop"], n_gen=r["n_gen"], stall=r["stall"] or None, turn_order=r["turn_order"],
        variant=r["variant"],
    )  # fmt: skip
    return enc.check(), cfg["run"]


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "montecarlo",
        help="Monte-Carlo study of re-planning around random moving obstacles",
        description="Fly the nominal path of CONFIG.toml past random moving obstacles, re-planning each time.",
    )
    p.add_argument("config", help="TOML config file (see configs/montecarlo.toml)")
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from phjax import montecarlo
    from phjax.progress import compile_notice

    enc, settings = config_to_encounters(load_config(args.config, SCHEMA))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = settings["progress"] and not args.no_progress
    with cluster_executor(args) as executor:
        notice = compile_notice("the batched re-planner", prefix="phjax montecarlo")
        with notice if executor is None else contextlib.nullcontext():
            result = montecarlo.run(enc, chunk_size=settings["chunk_size"], executor=executor,
                                    chunks=out / "chunks", progress=progress)  # fmt: skip
    result.to_npz(out / "montecarlo.npz")
    result.to_csv(out / "montecarlo.csv")
    (out / "summary.json").write_text(json.dumps(result.summary, indent=2))
    montecarlo.figure(result).savefig(out / "montecarlo.png", dpi=80)
    s = result.summary
    print(f"montecarlo: {s['n']} encounters, avoidance needed in {s['needed']}, avoided {s['avoided']}, "
          f"no feasible avoidance {s['no_feasible_avoidance']} ({s['no_feasible_share_of_needed']:.3f} of needed), "
          f"emergency overlaps {s['overlap']}")  # fmt: skip
    print(f"montecarlo: flown paths (avoided or clear): collisions {s['collisions']}, safety violations "
          f"{s['safety_violations']}, curvature violations {s['curvature_violations']}")  # fmt: skip
    print(f"montecarlo: wrote {', '.join(sorted(p.name for p in out.iterdir()))} to {out}")
    return 0
