"""Benchmark: warm planning time of ``phjax.plan_fleet`` and its growth with the fleet size.

Problem: M UAVs on a circle of radius max(100, 12.5 M) m swap with the diametrically opposite one
through the common centre (the ``configs/fleet_swap8.toml`` roundabout, scaled), free arrival,
R_s = 5 m,
kappa_max = 0.02, EDA n_pop = n_gen = 40 ("improved"), 64 time steps in the optimiser's
separation check and 512 in the final check.

Baseline, in the same run: the same EDA run independently per UAV (``jax.vmap`` of
:func:`phjax.eda.minimize` over the M single-UAV problems, no coupling, no separation check).  The
ratio fleet / independent is the price of the coupling (2M-dimensional search plus the
``M(M-1)/2`` pairwise certified CPA checks).  Times are warm (compiled) medians of ``--repeat``
calls with fresh keys; compile time is reported separately.

Usage: ``python benchmarks/fleet.py [--sizes 2 4 8 16 32] [--repeat 3] [--x64] [--json OUT]``
(``--json`` writes the figures as rows for ``benchmarks/run_all.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time


def swap_problem(m, np):
    rc = max(100.0, 12.5 * m)
    dl = math.radians(30.0)
    phi = 2 * np.pi * np.arange(m) / m
    start = np.stack([rc * np.cos(phi), rc * np.sin(phi), phi + np.pi - dl], -1)
    goal = np.stack([-rc * np.cos(phi), -rc * np.sin(phi), phi + np.pi + dl], -1)
    return start, goal


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[2, 4, 8, 16, 32])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n-pop", type=int, default=40)
    ap.add_argument("--n-gen", type=int, default=40)
    ap.add_argument("--x64", action="store_true")
    ap.add_argument("--json", default=None, metavar="OUT", help="write the figures as a list of rows to OUT")
    args = ap.parse_args()

    import jax

    if args.x64:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from phjax import eda, objective
    from phjax.fleet import plan_fleet

    kw = dict(
        kappa_max=0.02, safety_radius=5.0, v_min=10.0, v_max=20.0, mode="free",
        n_pop=args.n_pop, n_gen=args.n_gen, n_samples=64, n_check=512,
    )

    @jax.jit
    def independent(start, goal, keys):
        params = objective.ObjectiveParams(0.008, 40.0, 0.02)

        def one(s, g, k):
            problem = objective.planning_problem(s, g, params, graded=False, vaccine=False)
            return eda.minimize(k, problem, eda.make("improved", n_pop=args.n_pop, n_gen=args.n_gen)).f

        return jax.vmap(one)(start, goal, keys)

    def timed(fn, *a, **k):
        t = time.perf_counter()
        out = fn(*a, **k)
        jax.block_until_ready(out)
        return time.perf_counter() - t, out

    dev = jax.devices()[0]
    print(f"# phjax.plan_fleet benchmark on {dev.platform} ({dev.device_kind}), "
          f"{'float64' if args.x64 else 'float32'}, n_pop={args.n_pop}, n_gen={args.n_gen}")
    print(f"{'M':>3} {'pairs':>5} {'compile_s':>9} {'fleet_ms':>9} {'indep_ms':>9} "
          f"{'fleet/indep':>11} {'vs_M=2':>7} {'feasible':>8} {'min_sep_bound_m':>15}")
    base = None
    rows = []
    for m in args.sizes:
        start, goal = swap_problem(m, np)
        start_j, goal_j = jnp.asarray(start), jnp.asarray(goal)
        t_compile, res = timed(plan_fleet, start, goal, key=jax.random.PRNGKey(0), **kw)
        fleet_t = []
        for r in range(args.repeat):
            t, res = timed(plan_fleet, start, goal, key=jax.random.PRNGKey(r + 1), **kw)
            fleet_t.append(t)
        timed(independent, start_j, goal_j, jax.random.split(jax.random.PRNGKey(0), m))
        ind_t = []
        for r in range(args.repeat):
            keys = jax.random.split(jax.random.PRNGKey(r + 1), m)
            ind_t.append(timed(independent, start_j, goal_j, keys)[0])
        tf, ti = statistics.median(fleet_t), statistics.median(ind_t)
        base = tf if base is None else base
        print(f"{m:>3} {m * (m - 1) // 2:>5} {t_compile:>9.1f} {1e3 * tf:>9.1f} {1e3 * ti:>9.1f} "
              f"{tf / ti:>11.2f} {tf / base:>7.2f} {str(bool(res.feasible)):>8} "
              f"{float(res.min_separation_bound):>15.2f}", flush=True)
        rows.append(dict(what=f"{m} UAVs, warm plan_fleet, median of {args.repeat}", value=1e3 * tf, unit="ms",
                         baseline=1e3 * ti, baseline_what=f"{m} independent single-UAV EDAs (vmap)"))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
