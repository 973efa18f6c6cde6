"""Monte-Carlo benchmark of online re-planning: random encounters, batched.

    python benchmarks/replan.py --n 1000 [--x64]

Each encounter: nominal straight PH path (0,0,0) -> (600,0,0) at V = 50 m/s, detection at a random
point of its first half; the obstacle sits at distance S_t = 100 m on a random bearing within
+-60 deg of the heading with a random radius in [5, 25] m and a random velocity of speed up to
0.9 V on a random heading.  Reports: share needing avoidance, share avoided, share with no
feasible avoidance (reported, not hidden), collisions (distance < R_o) and safety violations
(clearance < R_s) of the flown paths (exact closest approach), curvature violations, the
clearance distribution, and the warm compute time per re-plan (by outcome: avoided, clear, no
feasible avoidance) against a single planner call (phjax.planner.plan) measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--x64", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-pop", type=int, default=10, help="EDA population per candidate turn")
    ap.add_argument("--n-gen", type=int, default=10, help="EDA generations per candidate turn")
    ap.add_argument("--stall", type=int, default=-1, help="EDA stall stop per candidate turn (-1: the default)")
    ap.add_argument("--cpu-threads", type=int, default=None, help="pin to N cores first (phjax.limit_cpu_threads)")
    ap.add_argument("--variant", default=None, choices=("improved", "paper"),
                    help="EDA variant of each candidate turn (default: phjax's)")
    ap.add_argument("--turn-order", default=None, choices=("smallest", "behind"),
                    help="replan_at turn_order (default: phjax's)")
    a = ap.parse_args()
    if a.cpu_threads is not None:
        from phjax.runtime import limit_cpu_threads

        limit_cpu_threads(a.cpu_threads)
    if a.x64:
        jax.config.update("jax_enable_x64", True)
    from phjax import ph, planner
    from phjax import replanning as rp
    from phjax.progress import compile_notice, iterate

    V, S_t, R_s, kmax = 50.0, 100.0, 5.0, 0.02
    start, goal = jnp.array([0.0, 0.0, 0.0]), jnp.array([600.0, 0.0, 0.0])
    nominal = ph.select(ph._from_poses(start, goal, jnp.asarray(120.0), jnp.asarray(120.0)))
    n = a.n
    t_d, tau_d, obs = rp.random_encounters(nominal, n, a.seed, V, S_t)
    dt = nominal.dtype
    params = rp.ReplanParams(jnp.asarray(V, dt), jnp.asarray(R_s, dt))
    keys = jax.random.split(jax.random.key(a.seed), n)
    sizes = dict(n_pop=a.n_pop, n_gen=a.n_gen)
    if a.stall != -1:
        sizes["stall"] = a.stall if a.stall > 0 else None
    if a.turn_order is not None:
        sizes["turn_order"] = a.turn_order
    if a.variant is not None:
        sizes["variant"] = a.variant
    run = jax.jit(jax.vmap(lambda t, tau, o, k: rp.replan_at(nominal, t, tau, o, k, params, **sizes)))
    args = (t_d, tau_d, obs, keys)
    t0 = time.perf_counter()
    with compile_notice(f"the batched re-planner for {n} encounters", prefix="replan benchmark"):
        res = jax.block_until_ready(run(*args))
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = jax.block_until_ready(run(*args))
    batch_s = time.perf_counter() - t0
    one = jax.jit(lambda t, tau, o, k: rp.replan_at(nominal, t, tau, o, k, params, **sizes))
    pick = lambda i: jax.tree.map(lambda x: x[i], args)  # noqa: E731
    t0 = time.perf_counter()
    jax.block_until_ready(one(*pick(0)))
    compile1_s = time.perf_counter() - t0
    status = np.asarray(res.status)
    singles = {}  # warm single re-plan time by outcome (an avoidance costs far more than a clear check)
    for code in iterate((rp.AVOIDED, rp.CLEAR, rp.NO_AVOIDANCE), "single re-plan timings", "outcomes", interval=0):
        times = []
        for i in np.flatnonzero(status == code)[:20]:
            a_i = jax.block_until_ready(pick(int(i)))
            t0 = time.perf_counter()
            jax.block_until_ready(one(*a_i))
            times.append(time.perf_counter() - t0)
        singles[code] = times
    planner.plan(start, goal, kmax, jax.random.key(0))
    plans = []
    for i in range(20):
        t0 = time.perf_counter()
        jax.block_until_ready(planner.plan(start, goal, kmax, jax.random.key(i)).curve)
        plans.append(time.perf_counter() - t0)
    plan_s = float(np.median(plans))

    st = np.asarray(res.status)
    needed = np.asarray(res.needed)
    avoided = st == rp.AVOIDED
    none = st == rp.NO_AVOIDANCE
    cl = np.asarray(res.min_clearance)
    kap = np.asarray(res.max_curvature)
    stall = sizes.get("stall", rp.REPLAN_STALL)
    order = sizes.get("turn_order", rp.TURN_ORDER)
    print(f"encounters: {n}  (dtype {dt}, EDA n_pop {a.n_pop}, n_gen {a.n_gen}, stall {stall} per candidate turn, "
          f"turn order {order!r})")
    print(
        f"avoidance needed: {needed.mean():.3f}  avoided: {avoided.sum()}  "
        f"no feasible avoidance: {none.sum()} ({none.sum() / max(needed.sum(), 1):.3f} of needed)  "
        f"overlap at detection: {(st == rp.OVERLAP).sum()}"
    )
    ok = avoided | (st == rp.CLEAR)
    print(f"collisions (clearance < 0) where an avoidance was found or none needed: {(cl[ok] < 0).sum()}")
    print(f"safety violations (clearance < R_s - 1e-6) there: {(cl[ok] < R_s - 1e-6).sum()}")
    print(f"curvature violations (> kappa_max) there: {(kap[ok] > kmax * (1 + 1e-9)).sum()}")
    cc = np.asarray(res.curvature_continuous)[avoided]
    print(
        f"curvature continuous (avoided): detection join {cc[:, 0].mean():.3f}, interrupt join "
        f"{cc[:, 1].mean():.3f}, both {cc.all(-1).mean():.3f}"
    )
    q = np.percentile(cl[avoided], [0, 5, 25, 50, 75, 95, 100]) if avoided.any() else []
    print("clearance of avoided encounters, percentiles 0/5/25/50/75/95/100:", np.round(q, 3))
    print(f"compile: batched {compile_s:.1f} s, single {compile1_s:.1f} s")
    print(f"batch of {n}: {batch_s:.2f} s = {1e3 * batch_s / n:.2f} ms/replan")
    print(f"single planner.plan warm: median {1e3 * plan_s:.2f} ms, min {1e3 * min(plans):.2f} ms")
    for code, times in singles.items():
        if times:
            med = float(np.median(times))
            print(
                f"single replan warm, {rp.STATUS[code]!r} ({len(times)} calls): median {1e3 * med:.2f} ms, "
                f"min {1e3 * min(times):.2f} ms, ratio to plan {med / plan_s:.2f}"
            )
    print(f"batched replan/plan = {batch_s / n / plan_s:.2f}")

if __name__ == "__main__":
    main()
