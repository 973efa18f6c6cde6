"""``phjax fleet CONFIG.toml --out DIR``: plan several UAVs with certified separation.

Config layout (see ``configs/fleet_converge3.toml``, ``configs/fleet_swap8.toml``)::

    [fleet]
    mode = "simultaneous"          # or "free"
    kappa_max = 0.02               # 1/m
    safety_radius = 5.0            # m
    v_min = 12.0                   # m/s
    v_max = 20.0
    lam1 = 0.008
    lam2 = 40.0
    starts_deg = [[x, y, heading_deg], ...]    # or starts = [...] in radians
    goals_deg = [[x, y, heading_deg], ...]

    [obstacles]                    # optional circles (center / radius for one)
    centers = [[x, y], ...]        # at time 0, when the UAVs leave their starts
    radii = [r, ...]               # or radius = r for all
    velocities = [[vx, vy], ...]   # optional, m/s (or velocity = [vx, vy] for all); zero: static

    [optimizer]
    n_pop = 40
    n_gen = 40
    variant = "improved"           # or "paper"
    seed = 0
    n_samples = 64                 # time steps of the separation check while optimising
    n_check = 512                  # time steps of the final certified check

    [output]
    n_times = 101                  # time-stamped samples per UAV in the JSON
    gif = true
    frames = 40

A 3D fleet (see ``configs/fleet3d.toml``) has poses of five numbers ``[x, y, z, heading,
flight_path_angle]`` (``starts_deg`` / ``goals_deg``: the two angles in degrees) and optionally
``climb_deg = [gamma_min, gamma_max]`` (or ``climb`` in radians) in ``[fleet]``; it has no
obstacles and no animation.

The ``[obstacles]`` table is the one of ``phjax plan`` and ``phjax sweep``
(:mod:`phjax.commands._obstacles`) without ``clearance`` and ``speed``: the clearance is
``fleet.safety_radius`` and each UAV flies at its own planned speed.  A moving obstacle is kept
``R_s`` away from every UAV at every instant of that UAV's flight.

Writes ``DIR/fleet.json`` (per UAV: time-stamped samples, speed, arrival time, obstacle
clearance; the minimum pairwise separation and its certified bound; the obstacles),
``DIR/fleet.png`` and ``DIR/fleet.gif`` (3D:
``fleet.png`` has the paths with their ground tracks, altitude and separation against time).
Exit code 0 when the fleet is feasible, 1 when it is not (the files are written either way and
say so).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from phjax.commands import _obstacles
from phjax.config import SEED, Field, climb_field, names_3d, parse_config, read_toml

_pos = (lambda v: v > 0, "must be positive")
_nonneg = (lambda v: v >= 0, "must be non-negative")

SCHEMA = {
    "fleet": {
        "mode": Field(
            str, "free", lambda v: v in ("free", "simultaneous"), 'must be "free" or "simultaneous"'
        ),
        "kappa_max": Field(float, 0.02, *_pos),
        "safety_radius": Field(float, 5.0, *_nonneg),
        "v_min": Field(float, 10.0, *_pos),
        "v_max": Field(float, 20.0, *_pos),
        "lam1": Field(float, 0.008, *_nonneg),
        "lam2": Field(float, 40.0, *_nonneg),
        "starts": Field("poses"),
        "goals": Field("poses"),
    },
    # circles the fleet avoids, static or moving: phjax/commands/_obstacles.py (shared with plan, sweep)
    "obstacles": _obstacles.CIRCLES,
    "optimizer": {
        "n_pop": Field(int, 40, *_pos),
        "n_gen": Field(int, 40, *_pos),
        "variant": Field(
            str, "improved", lambda v: v in ("paper", "improved"), 'must be "paper" or "improved"'
        ),
        "seed": SEED,
        "n_samples": Field(int, 64, *_pos),
        "n_check": Field(int, 512, *_pos),
    },
    "output": {
        "n_times": Field(int, 101, lambda v: v >= 2, "must be at least 2"),
        "gif": Field(bool, True),
        "frames": Field(int, 40, lambda v: v >= 2, "must be at least 2"),
    },
}


#: The schema of a 3D fleet: poses of five numbers and the climb bounds.
SCHEMA_3D = {
    **SCHEMA,
    "fleet": {
        **SCHEMA["fleet"],
        "starts": Field("poses3d"),
        "goals": Field("poses3d"),
        "climb": climb_field(None),
    },
}


def is_3d(data: dict) -> bool:
    """Whether a raw (parsed TOML) fleet config describes a 3D fleet: it names ``climb`` /
    ``climb_deg`` or its first pose has five numbers."""
    return names_3d(data, "fleet", poses=("starts", "goals"))


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "fleet",
        help="plan several UAVs with safe separation (free or simultaneous arrival)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("config", help="TOML config file")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    p.set_defaults(func=run)


def load(path) -> dict:
    """Read and check a fleet config (planar or 3D, :func:`is_3d`); ``ValueError`` names the bad key.
    ``cfg["obstacles"]`` is None without an ``[obstacles]`` table, else one :class:`phjax.Obstacle`
    of its circles (:func:`phjax.commands._obstacles.circles`)."""
    data = read_toml(path)
    spatial = is_3d(data)
    cfg = parse_config(data, SCHEMA_3D if spatial else SCHEMA)
    f = cfg["fleet"]
    if spatial and "obstacles" in data:
        raise ValueError("obstacles: a 3D fleet has no obstacles (they are planar circles); drop [obstacles]")
    if spatial and f["climb"] is not None:
        _check_poses_in_climb(data["fleet"], f)
    if len(f["starts"]) != len(f["goals"]):
        raise ValueError(
            f"fleet.starts and fleet.goals must list the same number of UAVs, "
            f"got {len(f['starts'])} and {len(f['goals'])}"
        )
    if f["v_min"] > f["v_max"]:
        raise ValueError(f"fleet.v_min must be <= fleet.v_max, got {f['v_min']} > {f['v_max']}")
    cfg["obstacles"] = _obstacles.circles(cfg["obstacles"]) if "obstacles" in data else None
    return cfg


def _check_poses_in_climb(raw: dict, f: dict) -> None:
    """Every pose's flight-path angle within ``fleet.climb``, or a ValueError naming the pose as
    written (no path can start or end outside the bounds)."""
    lo, hi = f["climb"]
    for name in ("starts", "goals"):
        key = name if name in raw else name + "_deg"
        for k, pose in enumerate(f[name]):
            if not lo - 1e-12 <= pose[4] <= hi + 1e-12:
                raise ValueError(f"fleet.{key}[{k}] has a flight-path angle outside fleet.climb "
                                 f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg, got {raw[key][k]!r}")  # fmt: skip


def plan_from_config(cfg: dict):
    """Run :func:`phjax.plan_fleet` on a checked config."""
    import jax

    from phjax.fleet import plan_fleet

    f, opt = cfg["fleet"], cfg["optimizer"]
    return plan_fleet(
        f["starts"],
        f["goals"],
        kappa_max=f["kappa_max"],
        safety_radius=f["safety_radius"],
        v_min=f["v_min"],
        v_max=f["v_max"],
        mode=f["mode"],
        obstacles=cfg["obstacles"],
        key=jax.random.PRNGKey(opt["seed"]),
        lam1=f["lam1"],
        lam2=f["lam2"],
        n_pop=opt["n_pop"],
        n_gen=opt["n_gen"],
        variant=opt["variant"],
        n_samples=opt["n_samples"],
        n_check=opt["n_check"],
        climb=f.get("climb"),
    )


def _f(x) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def summary(result, n_times: int = 101) -> dict:
    """JSON-ready dict: fleet figures and per-UAV time-stamped samples (non-finite -> null)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from phjax.fleet import _per_uav_states, spatial_points

    ev = result.evaluation
    m = int(result.start.shape[0])
    spatial = result.phi is not None
    uavs = []
    # per-UAV time stamps t_i = T_i * u on a common u grid: one batched, compiled call
    u = np.linspace(0.0, 1.0, n_times)
    t_all = np.asarray(ev.arrival_time)[:, None] * u[None, :]
    times = jnp.asarray(t_all, result.curves.dtype)
    if spatial:
        xyz = np.asarray(jax.jit(spatial_points)(result.curves, ev.speed, times))
    else:
        st_all = _per_uav_states(result.curves, ev.speed, times)
    for i in range(m):
        t_i = t_all[i]
        if spatial:
            samples = {"t_s": t_i.tolist(), "x_m": xyz[i, :, 0].tolist(), "y_m": xyz[i, :, 1].tolist(),
                       "z_m": xyz[i, :, 2].tolist()}  # fmt: skip
        else:
            st = jax.tree.map(lambda a, i=i: a[i][None], st_all)
            samples = {
                "t_s": [float(v) for v in t_i],
                "x_m": [float(v) for v in np.asarray(st.xy[0, :, 0])],
                "y_m": [float(v) for v in np.asarray(st.xy[0, :, 1])],
                "heading_rad": [float(v) for v in np.asarray(st.heading[0])],
                "curvature": [float(v) for v in np.asarray(st.curvature[0])],
            }
        uav = {
            "index": i,
            "start": [float(v) for v in np.asarray(result.start[i])],
            "goal": [float(v) for v in np.asarray(result.goal[i])],
            "eps": [float(v) for v in np.asarray(result.eps[i])],
            "branch": int(ev.branch[i]),
            "length_m": _f(ev.length[i]),
            "max_curvature": _f(ev.max_curvature[i]),
            "energy": _f(ev.energy[i]),
            "J": _f(ev.J[i]),
            "speed_mps": _f(ev.speed[i]),
            "arrival_time_s": _f(ev.arrival_time[i]),
            "curvature_ok": bool(ev.curvature_ok[i]),
            "obstacle_clearance_m": _f(ev.obstacle_clearance[i]),
            "samples": samples,
        }
        if spatial:
            climb_range = np.asarray(ev.climb_range[i])
            uav.update(phi=np.asarray(result.phi[i]).tolist(), climb_range_deg=np.degrees(climb_range).tolist())
        uavs.append(uav)
    return {
        "mode": result.mode,
        "n_uavs": m,
        "feasible": bool(result.feasible),
        "constraints": {
            "curvature_ok": bool(np.all(np.asarray(ev.curvature_ok))),
            "separation_ok": bool(ev.separation_ok),
            "obstacle_ok": bool(ev.obstacle_ok),
            "timing_ok": bool(ev.timing_ok),
        },
        "cost": _f(result.cost),
        "common_arrival_time_s": _f(ev.common_time) if result.mode == "simultaneous" else None,
        "safety_radius_m": float(result.params.safety_radius),
        "kappa_max": float(result.params.kappa_max),
        "v_min_mps": float(result.params.v_min),
        "v_max_mps": float(result.params.v_max),
        "min_separation_m": _f(result.min_separation),
        "min_separation_bound_m": _f(result.min_separation_bound),
        "closest_pair": [int(v) for v in np.asarray(result.closest_pair)],
        "n_evals": int(result.n_evals),
        "dimension": 3 if spatial else 2,
        # the circles at time 0 and their velocities (m/s), null without obstacles
        "obstacles": _obstacles_json(result),
        "uavs": uavs,
    }


def _obstacles_json(result) -> dict | None:
    import numpy as np

    if np.shape(result.centers)[0] == 0:
        return None
    vel = np.zeros(np.shape(result.centers)) if result.velocities is None else np.asarray(result.velocities)
    return {"centers": np.asarray(result.centers).tolist(), "radii": np.asarray(result.radii).tolist(),
            "velocities": vel.tolist()}  # fmt: skip


def run(args) -> int:
    cfg = load(args.config)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from phjax.progress import bar, compile_notice

    spatial = "climb" in cfg["fleet"]  # only the 3D schema has it
    gif = cfg["output"]["gif"] and not args.no_gif and not spatial  # the animation is planar
    m = len(cfg["fleet"]["starts"])
    with bar(4 if gif else 3, f"phjax fleet: {m} UAVs", "steps", interval=0.0) as steps:
        with compile_notice(f"the fleet planner for {m} UAVs", prefix="phjax fleet"):
            result = plan_from_config(cfg)
        steps.update(1)
        with compile_notice("the fleet's time-stamped samples", prefix="phjax fleet"):
            data = summary(result, cfg["output"]["n_times"])
        if spatial:
            climb = cfg["fleet"]["climb"]
            data["climb_deg"] = None if climb is None else [math.degrees(g) for g in climb]
        (out / "fleet.json").write_text(json.dumps(data, indent=1))
        steps.update(2)

        import matplotlib.pyplot as plt

        from phjax.plot import fleet as fplot

        if spatial:
            from phjax.plot.spatial import fleet3d

            fig = fleet3d(result)
        else:
            fig = fplot.paths(result)
        fig.savefig(out / "fleet.png", dpi=100)
        plt.close(fig)
        steps.update(3)
        if gif:
            fplot.animate(result, out / "fleet.gif", frames=cfg["output"]["frames"])
            steps.update(4)
    status = "feasible" if data["feasible"] else "INFEASIBLE"
    if spatial:
        lo = min(u["climb_range_deg"][0] for u in data["uavs"])
        hi = max(u["climb_range_deg"][1] for u in data["uavs"])
        status += f", climb [{lo:.1f}, {hi:.1f}] deg"
    print(
        f"{'3D ' if spatial else ''}fleet of {data['n_uavs']} ({data['mode']}): {status}, cost {data['cost']:.4g}, "
        f"min separation {data['min_separation_m']} m (certified >= "
        f"{data['min_separation_bound_m']} m, need {2 * data['safety_radius_m']} m); wrote {out}"
    )
    return 0 if data["feasible"] else 1
